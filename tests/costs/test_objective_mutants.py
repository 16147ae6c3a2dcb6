"""The OMPL objective answers with the energy model's numbers (kills costs/objective.py's mutants).

motionCost is the symmetric roadmap weight (the planner's subclass that takes it
from the edge table is tested in tests/statespaces/test_edge_table.py); the heuristic is heuristic_J;
states cost nothing and the objective is symmetric (PRM relies on both).
"""

import numpy as np
import ompl.base as ob
import pytest

from mmplan.config import CostConfig, WorldConfig
from mmplan.costs.energy import EnergyModel, edge_weights_J, heuristic_J
from mmplan.costs.objective import EnergyObjective
from mmplan.modes import Mode
from mmplan.statespaces.space import make_state_space, write_state
from mmplan.world import World

MODEL = EnergyModel.from_config(CostConfig())
A, B, C = (1.0, 2.0, 0.0), (4.0, 6.0, 2.0), (7.0, 1.0, 3.0)


@pytest.fixture(scope="module")
def space():
    world = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [10, 10, 5]}}), 0.0)
    space = make_state_space(world)
    return space, ob.SpaceInformation(space)


def _state(space, p, mode):
    s = space.allocState()
    write_state(s, p, 0.3, mode)
    return s


def test_motion_cost_and_heuristic_are_the_energy_models(space):
    sp, si = space
    objective = EnergyObjective(si, MODEL)
    for (p, mp), (q, mq) in [((A, Mode.WALK), (B, Mode.FLY)), ((B, Mode.FLY), (C, Mode.FLY)), ((A, Mode.WALK), ((3.0, 5.0, 0.0), Mode.WALK))]:
        s1, s2 = _state(sp, p, mp), _state(sp, q, mq)
        want = edge_weights_J(MODEL, np.array(p), [mp.index], np.array(q), [mq.index])[0]
        assert objective.motionCost(s1, s2).value() == pytest.approx(want, rel=1e-12)
        assert objective.motionCost(s2, s1).value() == pytest.approx(want, rel=1e-12)
        h = heuristic_J(MODEL, p, mp.index, q, mq.index)
        assert objective.motionCostHeuristic(s1, s2).value() == pytest.approx(h, rel=1e-12)
        assert h > 0
    assert objective.stateCost(_state(sp, A, Mode.WALK)).value() == 0.0
    assert objective.isSymmetric() is True
