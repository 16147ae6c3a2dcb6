"""mmplan: energy-optimal walk/fly planning and tracking for legged-aerial robots.

    import mmplan
    experiment = mmplan.load_experiment("configs/env_a.yaml")
    result = mmplan.plan(experiment)            # one query
    planner = mmplan.MultiModalPlanner.from_experiment(experiment)
    planner.query(experiment.start, experiment.goal)   # many queries, one roadmap
"""

from mmplan.config import Experiment, load_experiment
from mmplan.errors import ConfigError, MmplanError, WorldError
from mmplan.modes import Mode
from mmplan.planner import MultiModalPlanner, plan
from mmplan.result import PlanResult, Waypoint

__all__ = [
    "ConfigError",
    "Experiment",
    "MmplanError",
    "Mode",
    "MultiModalPlanner",
    "PlanResult",
    "Waypoint",
    "WorldError",
    "load_experiment",
    "plan",
]
