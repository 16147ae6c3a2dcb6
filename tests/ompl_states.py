"""OMPL states for the objective and edge-table tests: an empty 10 x 10 x 5 m world's state space."""

import ompl.base as ob

from mmplan.config import WorldConfig
from mmplan.statespaces.space import make_state_space, write_state
from mmplan.world import World


def open_world_space():
    """(state space, SpaceInformation) of an empty world."""
    world = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 5]}}), 0.0)
    space = make_state_space(world)
    return space, ob.SpaceInformation(space)


def state_at(space, p, mode):
    """A new state of ``space`` at base point ``p`` (yaw 0.3 rad) in ``mode``."""
    s = space.allocState()
    write_state(s, p, 0.3, mode)
    return s
