from pathlib import Path

import pytest

from mmplan.config import experiment_from_dict, load_experiment

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
ENVIRONMENTS = ("env_a", "env_b", "env_c")

MINIMAL = {
    "world": {
        "bounds": {"min": [0, 0, 0], "max": [20, 20, 8]},
        "boxes": [
            {"center": [10, 10, 2], "size": [1, 12, 4]},
            {"center": [17, 17, 1], "size": [4, 4, 2], "walkable": True},
        ],
    },
    "start": {"position": [2, 2, 0], "mode": "walk"},
    "goal": {"position": [17, 17, 2], "mode": "walk"},
    "planner": {"walk_nodes": 300, "fly_nodes": 300, "radius": 4.0, "seed": 0},
}


@pytest.fixture
def minimal_experiment():
    return experiment_from_dict(MINIMAL, "minimal.yaml")


@pytest.fixture(params=ENVIRONMENTS)
def shipped_experiment(request):
    return load_experiment(CONFIGS / f"{request.param}.yaml")
