"""One place that wires the walk/fly space into OMPL: SpaceInformation and PRM.

Used by the planner and by the planner comparison, so both run on the same
space, state validity checker, motion validator and objective.
"""

from __future__ import annotations

from typing import Iterable, Optional

import ompl.base as ob
import ompl.geometric as og

from mmplan.costs.objective import EnergyObjective
from mmplan.modes import Mode
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.sampler import NodeFeed, NodeSetSampler
from mmplan.statespaces.space import make_state_space
from mmplan.statespaces.validity import EdgeTable, MultiModalMotionValidator, WorldValidityChecker
from mmplan.world import World


def space_information(
    world: World, shape: RobotShape, radius_m: float, modes: Iterable[Mode], table: EdgeTable, feed: Optional[NodeFeed] = None
) -> tuple[ob.CompoundStateSpace, ob.SpaceInformation, MultiModalMotionValidator]:
    """Space, SpaceInformation (validity checker, motion validator with edge length limit ``radius_m``) and the validator.

    ``table`` answers edges between known nodes; ``feed`` (optional) is handed out by the valid-state sampler."""
    space = make_state_space(world)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(WorldValidityChecker(si, world, shape))
    validator = MultiModalMotionValidator(si, world, shape, radius_m, tuple(modes), table)
    si.setMotionValidator(validator)
    if feed is not None:
        si.setValidStateSamplerAllocator(lambda si_: NodeSetSampler(si_, feed))
    si.setup()
    return space, si, validator


def prm_planner(si: ob.SpaceInformation, objective: EnergyObjective, star: bool = False, k: int = 1):
    """OMPL PRM (k nearest neighbours) or PRM* on ``si``, set up with a problem definition carrying ``objective``."""
    pdef = ob.ProblemDefinition(si)
    pdef.setOptimizationObjective(objective)
    prm = og.PRMstar(si) if star else og.PRM(si)
    prm.setProblemDefinition(pdef)
    if not star:
        prm.setMaxNearestNeighbors(max(int(k), 1))
    prm.setup()
    return prm

