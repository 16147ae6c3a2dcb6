"""The OMPL objective answers with the energy model's numbers (kills costs/objective.py's mutants).

motionCost is the symmetric roadmap weight (the planner's subclass that takes it
from the edge table is tested in tests/statespaces/test_edge_table.py); the heuristic is heuristic_J;
states cost nothing and the objective is symmetric (PRM relies on both).
"""

import numpy as np
import pytest

from mmplan.config import CostConfig
from mmplan.costs.energy import EnergyModel, edge_weights_J, heuristic_J
from mmplan.costs.objective import EnergyObjective
from mmplan.modes import Mode
from tests.ompl_states import open_world_space, state_at

MODEL = EnergyModel.from_config(CostConfig())
A, B, C = (1.0, 2.0, 0.0), (4.0, 6.0, 2.0), (7.0, 1.0, 3.0)


@pytest.fixture(scope="module")
def space():
    return open_world_space()


def test_motion_cost_and_heuristic_are_the_energy_models(space):
    sp, si = space
    objective = EnergyObjective(si, MODEL)
    for (p, mp), (q, mq) in [((A, Mode.WALK), (B, Mode.FLY)), ((B, Mode.FLY), (C, Mode.FLY)), ((A, Mode.WALK), ((3.0, 5.0, 0.0), Mode.WALK))]:
        s1, s2 = state_at(sp, p, mp), state_at(sp, q, mq)
        want = edge_weights_J(MODEL, np.array(p), [mp.index], np.array(q), [mq.index])[0]
        assert objective.motionCost(s1, s2).value() == pytest.approx(want, rel=1e-12)
        assert objective.motionCost(s2, s1).value() == pytest.approx(want, rel=1e-12)
        h = heuristic_J(MODEL, p, mp.index, q, mq.index)
        assert objective.motionCostHeuristic(s1, s2).value() == pytest.approx(h, rel=1e-12)
        assert h > 0
    assert objective.stateCost(state_at(sp, A, Mode.WALK)).value() == 0.0
    assert objective.isSymmetric() is True
