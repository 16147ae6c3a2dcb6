"""Locomotion modes, named once so nothing downstream uses bare 0/1."""

from enum import Enum


class Mode(str, Enum):
    """How the robot moves along an edge or stands at a node."""

    WALK = "walk"
    FLY = "fly"

    @property
    def index(self) -> int:
        """Value stored in OMPL's DiscreteStateSpace (walk = 0, fly = 1)."""
        return 0 if self is Mode.WALK else 1

    @staticmethod
    def from_index(value: int) -> "Mode":
        return Mode.WALK if int(value) == 0 else Mode.FLY
