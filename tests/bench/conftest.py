"""A small walled world for grid and sweep tests (fast: a few thousand lattice nodes)."""

from pathlib import Path

import pytest
import yaml

from mmplan.config import experiment_from_dict

ROOT = Path(__file__).resolve().parents[2]

SMALL = {
    "name": "small",
    "world": {
        "bounds": {"min": [0, 0, 0], "max": [6, 6, 3]},
        "boxes": [
            {"name": "wall", "center": [3.0, 3.0, 0.5], "size": [0.5, 6.0, 1.0]},
            {"name": "ledge", "center": [4.75, 1.25, 0.25], "size": [1.5, 1.5, 0.5], "walkable": True},
        ],
    },
    "start": {"position": [1.0, 1.0, 0.0], "mode": "walk"},
    "goal": {"position": [5.0, 5.0, 0.0], "mode": "walk"},
    "planner": {"walk_nodes": 60, "fly_nodes": 60, "radius": 2.0, "seed": 0},
}


@pytest.fixture
def small_experiment():
    return experiment_from_dict(SMALL, "small.yaml")


@pytest.fixture
def small_yaml(tmp_path) -> Path:
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(SMALL))
    return path


def _write_spec(tmp_path: Path, base: Path, walk_nodes, seeds, name="t") -> Path:
    spec = {
        "name": name,
        "base": str(base),
        "grid": {"planner.walk_nodes": list(walk_nodes)},
        "tie": {"planner.fly_nodes": "planner.walk_nodes"},
        "seeds": seeds,
    }
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


@pytest.fixture
def write_spec():
    """write_spec(tmp_path, base, walk_nodes, seeds) -> path of a spec crossing N_w = N_f with seeds."""
    return _write_spec
