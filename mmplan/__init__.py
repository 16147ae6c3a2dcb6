"""mmplan: energy-optimal walk/fly planning and tracking for legged-aerial robots.

    import mmplan
    experiment = mmplan.load_experiment("configs/env_a.yaml")
    result = mmplan.plan(experiment)            # one query
    planner = mmplan.MultiModalPlanner.from_experiment(experiment)
    planner.query(experiment.start, mmplan.PoseConfig(position=(5, 5, 0)))   # many queries, one roadmap

The planner (and with it OMPL) loads on first use, so ``mmplan.sim`` and the
configuration work without importing OMPL.
"""

from mmplan.config import Experiment, PoseConfig, load_experiment
from mmplan.errors import ConfigError, MmplanError, WorldError
from mmplan.modes import Mode

try:
    from importlib.metadata import PackageNotFoundError, version

    __version__ = version("mmplan")
except PackageNotFoundError:  # run from a source tree that is not installed
    __version__ = "unknown"

_LAZY = {
    "MultiModalPlanner": "mmplan.planner",
    "plan": "mmplan.planner",
    "PlanResult": "mmplan.result",
    "Waypoint": "mmplan.result",
}

__all__ = ["ConfigError", "Experiment", "MmplanError", "Mode", "PoseConfig", "WorldError", "__version__", "load_experiment", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'mmplan' has no attribute {name!r}")
