"""The edge table and the roadmap objective: states by (position, mode), weights from the table."""

import numpy as np
import pytest

from mmplan.config import CostConfig
from mmplan.costs.energy import EnergyModel, edge_weights_J, heuristic_J
from mmplan.costs.objective import EnergyObjective
from mmplan.modes import Mode
from mmplan.statespaces.roadmap_objective import RoadmapObjective
from mmplan.statespaces.space import read_position, write_state
from mmplan.statespaces.validity import EdgeTable
from tests.ompl_states import open_world_space, state_at

MODEL = EnergyModel.from_config(CostConfig())
A, B, C = (1.0, 2.0, 0.0), (4.0, 6.0, 2.0), (7.0, 1.0, 3.0)
W, F = Mode.WALK.index, Mode.FLY.index


@pytest.fixture(scope="module")
def space():
    return open_world_space()


def _table():
    table = EdgeTable()
    table.add_states(np.array([A, B, C, A]), np.array([W, F, F, F]))  # id 3: a fly state at A's position
    table.add_edges(np.array([[0, 1], [3, 2]]), np.array([123.5, 77.0]))
    return table


def test_states_are_known_by_position_and_mode(space):
    sp, _ = space
    table = _table()
    a_walk, a_fly, b, c = state_at(sp, A, Mode.WALK), state_at(sp, A, Mode.FLY), state_at(sp, B, Mode.FLY), state_at(sp, C, Mode.FLY)
    assert (table.state_id(a_walk), table.state_id(a_fly), table.state_id(b), table.state_id(c)) == (0, 3, 1, 2)
    assert table.lookup(a_walk, b) is True and table.lookup(b, a_walk) is True and table.weight(b, a_walk) == 123.5
    assert table.lookup(a_fly, c) is True and table.weight(a_fly, c) == 77.0
    assert table.lookup(a_walk, c) is False and table.weight(a_walk, c) is None  # never screened: invalid
    assert table.lookup(a_fly, b) is False
    assert table.state_id(state_at(sp, C, Mode.WALK)) is None and table.lookup(state_at(sp, C, Mode.WALK), b) is None
    undecided = EdgeTable(decides=False)
    undecided.add_states(np.array([A, B]), np.array([W, F]))
    assert undecided.lookup(a_walk, b) is None  # fcl decides


def test_two_states_at_one_position_and_mode_share_edges_unless_the_first_is_hidden(space):
    sp, _ = space
    table = _table()
    table.add_states(np.array([B]), np.array([F]))  # id 4: B again
    assert table.state_id(state_at(sp, B, Mode.FLY)) == 1
    table.add_edges(np.array([[4, 2]]), np.array([5.0]))
    assert table.weight(state_at(sp, C, Mode.FLY), state_at(sp, B, Mode.FLY)) == 5.0  # stored under id 1
    table.hide(np.array([1, 4]))
    assert table.is_hidden(1) and table.hidden[4]
    table.add_states(np.array([B]), np.array([F]))  # id 5: a later query's B takes the key over
    assert table.state_id(state_at(sp, B, Mode.FLY)) == 5 and not table.is_hidden(5)


def test_bound_states_are_known_by_identity(space):
    sp, _ = space
    table = _table()
    s = state_at(sp, A, Mode.WALK)
    table.bind = True
    assert table.state_id(s) == 0
    table.bind = False
    write_state(s, B, 0.0, Mode.FLY)  # the same object now elsewhere: still id 0 (PRM never moves a milestone)
    assert table.state_id(s) == 0
    table.forget_objects()
    assert table.state_id(s) == 1


def test_roadmap_objective_takes_table_weights_and_keys_the_heuristic_by_mode(space):
    sp, si = space
    table = _table()
    objective = RoadmapObjective(si, MODEL, table)
    a, b, c = state_at(sp, A, Mode.WALK), state_at(sp, B, Mode.FLY), state_at(sp, C, Mode.FLY)
    assert objective.motionCost(a, b).value() == 123.5 and objective.motionCost(b, a).value() == 123.5  # the table's, whatever the model says
    want = edge_weights_J(MODEL, np.array(A), [W], np.array(C), [F])[0]
    assert objective.motionCost(a, c).value() == pytest.approx(want, rel=1e-12)  # not in the table: the model's
    goal = state_at(sp, C, Mode.FLY)
    h_walk = objective.motionCostHeuristic(a, goal).value()
    h_fly = objective.motionCostHeuristic(state_at(sp, A, Mode.FLY), goal).value()
    assert h_walk == pytest.approx(heuristic_J(MODEL, A, W, C, F)) and h_fly == pytest.approx(heuristic_J(MODEL, A, F, C, F)) and h_walk > h_fly
    plain = EnergyObjective(si, MODEL)
    assert plain.motionCostHeuristic(a, goal).value() == pytest.approx(h_walk) and plain.motionCostHeuristic(state_at(sp, A, Mode.FLY), goal).value() == pytest.approx(h_fly)


def test_the_roadmap_heuristic_follows_the_goal_it_is_asked_about(space):
    """A* queries one goal after another (and after the table changed): each answer is the heuristic to
    the goal asked about, never one remembered for an earlier goal."""
    sp, si = space
    table = _table()
    objective = RoadmapObjective(si, MODEL, table)
    a, b, c = state_at(sp, A, Mode.WALK), state_at(sp, B, Mode.FLY), state_at(sp, C, Mode.FLY)
    a_fly = state_at(sp, A, Mode.FLY)
    to_c, to_b = heuristic_J(MODEL, A, W, C, F), heuristic_J(MODEL, A, W, B, F)
    assert to_c != pytest.approx(to_b)
    for goal, want in ((c, to_c), (b, to_b), (c, to_c), (c, to_c), (b, to_b)):
        assert objective.motionCostHeuristic(a, goal).value() == pytest.approx(want, rel=1e-12)
        assert objective.motionCostHeuristic(a_fly, goal).value() == pytest.approx(heuristic_J(MODEL, A, F, read_position(goal), F), rel=1e-12)
    assert objective.motionCostHeuristic(b, b).value() == 0.0
    objective.clear_heuristic_cache()
    table.add_states(np.array([C]), np.array([W]))  # id 4: a walk state below C
    c_walk = state_at(sp, C, Mode.WALK)
    assert objective.motionCostHeuristic(a, c_walk).value() == pytest.approx(heuristic_J(MODEL, A, W, C, W), rel=1e-12)
    assert objective.motionCostHeuristic(a, c).value() == pytest.approx(to_c, rel=1e-12)
    outside = state_at(sp, (9.0, 9.0, 1.0), Mode.FLY)  # not in the table: the model's heuristic
    assert objective.motionCostHeuristic(outside, c).value() == pytest.approx(heuristic_J(MODEL, (9.0, 9.0, 1.0), F, C, F), rel=1e-12)
    assert objective.motionCostHeuristic(a, outside).value() == pytest.approx(heuristic_J(MODEL, A, W, (9.0, 9.0, 1.0), F), rel=1e-12)


def test_a_new_table_finds_states_by_position_until_told_to_bind(space):
    """Outside PRM's milestone phases (``bind`` off, as a table starts) a state object OMPL reuses for
    another state is found where it is now, not where it was first seen."""
    sp, _ = space
    table = _table()
    s = state_at(sp, A, Mode.WALK)
    assert table.state_id(s) == 0
    write_state(s, B, 0.0, Mode.FLY)
    assert table.state_id(s) == 1
    t = state_at(sp, C, Mode.FLY)
    assert table.lookup(state_at(sp, A, Mode.FLY), t) is True and table.weight(state_at(sp, A, Mode.FLY), t) == 77.0
    write_state(t, B, 0.0, Mode.FLY)
    assert table.lookup(state_at(sp, A, Mode.WALK), t) is True and table.weight(state_at(sp, A, Mode.WALK), t) == 123.5


@pytest.mark.parametrize("bind", [True, False])
def test_answers_in_any_order_of_calls_are_the_tables_edges(space, bind):
    """PRM asks ``lookup`` then ``weight`` for each candidate edge, A* asks weights in any order, and
    the planner drops the remembered objects between phases: every answer is the screened edge's
    (a reference dict by position and mode), whichever end comes first, and None for an unknown state."""
    sp, _ = space
    rng = np.random.default_rng(7)
    keys = [(tuple(map(float, rng.integers(0, 9, 3))), int(rng.integers(0, 2))) for _ in range(12)]
    keys = list(dict.fromkeys(keys))
    table = EdgeTable()
    table.add_states(np.array([k[0] for k in keys]), np.array([k[1] for k in keys]))
    pairs = np.array([(i, j) for i in range(len(keys)) for j in range(i + 1, len(keys)) if rng.uniform() < 0.4])
    weights = rng.uniform(1.0, 100.0, len(pairs))
    table.add_edges(pairs, weights)
    reference = {frozenset((keys[i], keys[j])): w for (i, j), w in zip(pairs.tolist(), weights.tolist())}
    states = [state_at(sp, p, Mode.from_index(m)) for p, m in keys]
    unknown = state_at(sp, (9.5, 9.5, 4.5), Mode.FLY)
    table.bind = bind
    for step in range(600):
        a, b = (states[k] for k in rng.choice(len(states), 2, replace=False))
        ka, kb = keys[states.index(a)], keys[states.index(b)]
        want = reference.get(frozenset((ka, kb)))
        if rng.uniform() < 0.5:
            assert table.lookup(a, b) is (want is not None)
        assert table.weight(a, b) == want and table.weight(b, a) == want
        if step % 50 == 0:
            assert table.lookup(a, unknown) is None and table.weight(a, unknown) is None and table.weight(unknown, b) is None
        if step % 97 == 0:
            table.forget_objects()
