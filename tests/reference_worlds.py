"""Worlds several test modules check against: one definition each."""

from mmplan.config import WorldConfig

# four boxes, two of them walkable (rims under a margin): the validity tests and the world's
# batch-vs-fcl twin both sweep edges through it
FOUR_BOXES = WorldConfig.model_validate(
    {
        "bounds": {"min": [0, 0, 0], "max": [12, 12, 6]},
        "boxes": [
            {"center": [6, 6, 1.5], "size": [1, 8, 3]},
            {"center": [9.5, 9.5, 0.75], "size": [3, 3, 1.5], "walkable": True},
            {"center": [3, 9, 2.5], "size": [2, 2, 1]},
            {"center": [3, 3, 0.4], "size": [2, 1, 0.8], "walkable": True},
        ],
    }
)
