"""mmplan: energy-optimal walk/fly planning and tracking for legged-aerial robots.

    import mmplan
    experiment = mmplan.load_experiment("configs/env_a.yaml")
    result = mmplan.plan(experiment)            # one query
    planner = mmplan.MultiModalPlanner.from_experiment(experiment)
    planner.query(experiment.start, experiment.goal)   # many queries, one roadmap

The planner (and with it OMPL) loads on first use, so ``mmplan.sim`` and the
configuration work without importing OMPL.
"""

from mmplan.config import Experiment, load_experiment
from mmplan.errors import ConfigError, MmplanError, WorldError
from mmplan.modes import Mode

_LAZY = {
    "MultiModalPlanner": "mmplan.planner",
    "plan": "mmplan.planner",
    "PlanResult": "mmplan.result",
    "Waypoint": "mmplan.result",
}

__all__ = ["ConfigError", "Experiment", "MmplanError", "Mode", "WorldError", "load_experiment", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'mmplan' has no attribute {name!r}")
