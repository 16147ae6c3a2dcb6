"""What path refinement promises, checked on a hand-made path (written to kill mmplan/refine.py's mutants).

The world is 16 x 10 m with a 2 m wall across it at x = 8; the hand path
walks with detours, takes off, flies over the wall with a detour and lands.
The promises (module doc of mmplan/refine.py), each checked independently of
the refiner's own loop:
- the result is valid, starts and ends where the input does, keeps the mode
  sequence and costs strictly less;
- it is a local optimum: no valid shortcut is cheaper, and no valid compass
  move (26 lattice directions, the 8 horizontal ones for walk waypoints) of
  the last step length tried lowers the energy;
- one sweep moves each interior waypoint at most once, by the initial step,
  to the cheapest valid improvement;
- the budget: ``max_checks`` edge checks, or ``time_s``, then the path stays as it is.
"""

import itertools

import numpy as np
import pytest

from mmplan.config import CostConfig, RobotConfig, WorldConfig
from mmplan.costs.energy import EnergyModel, path_energy
from mmplan.modes import Mode
from mmplan.refine import PathRefiner, RefineSettings
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.validity import edge_rejection, state_is_valid
from mmplan.world import World

WORLD = World(
    WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [16, 10, 6]}, "boxes": [{"center": [8, 5, 1], "size": [1, 10, 2]}]}),
    RobotConfig().safety_margin_m,
)
SHAPE = RobotShape.from_config(RobotConfig())
ENERGY = EnergyModel.from_config(CostConfig())
MODES = (Mode.WALK, Mode.FLY)
W, F = Mode.WALK.index, Mode.FLY.index
PATH = np.array(
    [
        [2.0, 5.0, 0.0],
        [3.0, 3.5, 0.0],
        [4.5, 6.0, 0.0],
        [6.0, 5.0, 0.0],  # take off
        [6.5, 4.0, 3.0],
        [9.0, 6.5, 3.4],
        [10.5, 5.0, 0.0],  # land
        [12.0, 7.0, 0.0],
        [14.0, 5.0, 0.0],
    ]
)
MODES_OF_PATH = np.array([W, W, W, W, F, F, W, W, W])


def _energy(p, m):
    return path_energy(ENERGY, p, m).total_J


def _edge_ok(a, ma, b, mb):
    return edge_rejection(WORLD, SHAPE, np.inf, MODES, a, Mode.from_index(ma), b, Mode.from_index(mb)) is None


def _valid(p, m):
    return all(state_is_valid(WORLD, SHAPE, p[i], Mode.from_index(m[i])) for i in range(len(p))) and all(
        _edge_ok(p[i], m[i], p[i + 1], m[i + 1]) for i in range(len(p) - 1)
    )


def _runs(m):
    return [int(x) for i, x in enumerate(m) if i == 0 or x != m[i - 1]]


def _directions(mode):
    d = np.array([v for v in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(v)])
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    return d[d[:, 2] == 0.0] if mode == W else d


def _refiner(**settings):
    return PathRefiner(WORLD, SHAPE, ENERGY, MODES, RefineSettings(**settings))


def test_the_hand_path_is_valid_and_detours():
    assert _valid(PATH, MODES_OF_PATH)
    assert len(_directions(W)) == 8 and len(_directions(F)) == 26


def test_refinement_keeps_the_ends_and_modes_and_lowers_the_energy():
    p, m = _refiner().refine(PATH, MODES_OF_PATH)
    assert p[0].tolist() == PATH[0].tolist() and p[-1].tolist() == PATH[-1].tolist()
    assert _runs(m.tolist()) == _runs(MODES_OF_PATH.tolist())
    assert _valid(p, m)
    assert _energy(p, m) < 0.9 * _energy(PATH, MODES_OF_PATH)
    # the input arrays are left as they were
    assert PATH[1].tolist() == [3.0, 3.5, 0.0]


def _last_step(settings):
    s = settings.initial_step_m
    while s / 2.0 >= settings.min_step_m:
        s /= 2.0
    return s


@pytest.mark.parametrize("settings", [RefineSettings(), RefineSettings(initial_step_m=0.4, min_step_m=0.1)])
def test_the_refined_path_is_a_local_optimum(settings):
    refiner = PathRefiner(WORLD, SHAPE, ENERGY, MODES, settings)
    p_short, m = refiner.shortcut(PATH, MODES_OF_PATH)
    p = refiner.local_moves(p_short, m)
    assert refiner.checks_left > 0  # the budget did not stop it
    energy = _energy(p, m)
    step = _last_step(settings)
    for k in range(1, len(p) - 1):
        for d in _directions(m[k]):
            trial = p.copy()
            trial[k] = p[k] + step * d
            if (
                state_is_valid(WORLD, SHAPE, trial[k], Mode.from_index(m[k]))
                and _edge_ok(trial[k - 1], m[k - 1], trial[k], m[k])
                and _edge_ok(trial[k], m[k], trial[k + 1], m[k + 1])
            ):
                assert _energy(trial, m) >= energy - 1e-9, (k, d)
    # and a step twice as long was tried too: the search did not stop early
    assert step * 2.0 <= settings.initial_step_m + 1e-12
    # the final shortcut pass leaves no cheaper valid shortcut
    p2, m2 = refiner.refine(PATH, MODES_OF_PATH)
    for i in range(len(p2)):
        for j in range(i + 2, len(p2)):
            direct = _energy(p2[[i, j]], m2[[i, j]])
            if direct < _energy(p2[i : j + 1], m2[i : j + 1]):
                assert not _edge_ok(p2[i], m2[i], p2[j], m2[j]), (i, j)


def test_shortcut_jumps_to_the_farthest_valid_cheaper_waypoint():
    p, m = _refiner().shortcut(PATH, MODES_OF_PATH)
    # the walk detours go; the take-off point cannot be skipped (the wall), nor the landing point
    kept = [PATH.tolist().index(q) for q in p.tolist()]
    assert kept[0] == 0 and kept[-1] == len(PATH) - 1
    assert m.tolist() == MODES_OF_PATH[kept].tolist()
    for a, b in zip(kept, kept[1:]):
        assert _edge_ok(PATH[a], MODES_OF_PATH[a], PATH[b], MODES_OF_PATH[b])
        # no later waypoint beyond b was reachable from a by a valid, cheaper edge
        for c in range(b + 1, len(PATH)):
            cheaper = _energy(PATH[[a, c]], MODES_OF_PATH[[a, c]]) < _energy(PATH[a : c + 1], MODES_OF_PATH[a : c + 1])
            assert not (cheaper and _edge_ok(PATH[a], MODES_OF_PATH[a], PATH[c], MODES_OF_PATH[c])), (a, c)
    assert 1 not in kept and 2 not in kept  # the walking detours
    assert len(kept) < len(PATH)


def test_one_sweep_moves_each_waypoint_once_by_the_initial_step_to_the_cheapest_valid_improvement():
    p0, m = _refiner().shortcut(PATH, MODES_OF_PATH)
    for step in (0.5, 0.3):
        refiner = _refiner(initial_step_m=step, max_sweeps=1)
        p = refiner.local_moves(p0, m)
        assert p0 is not p and p[0].tolist() == p0[0].tolist() and p[-1].tolist() == p0[-1].tolist()
        moved = 0
        for k in range(1, len(p) - 1):
            dist = np.linalg.norm(p[k] - p0[k])
            assert dist == pytest.approx(0.0, abs=1e-12) or dist == pytest.approx(step, rel=1e-12), (k, dist)
            if m[k] == W:
                assert p[k][2] == p0[k][2]  # walk waypoints stay on their surface
            if dist > 0:
                moved += 1
                # the cheapest valid improvement, given the waypoints before it as already moved
                best = None
                for d in _directions(m[k]):
                    trial = np.concatenate([p[:k], [p0[k] + step * d], p0[k + 1 :]])
                    if (
                        state_is_valid(WORLD, SHAPE, trial[k], Mode.from_index(m[k]))
                        and _edge_ok(trial[k - 1], m[k - 1], trial[k], m[k])
                        and _edge_ok(trial[k], m[k], trial[k + 1], m[k + 1])
                    ):
                        e = _energy(trial[k - 1 : k + 2], m[k - 1 : k + 2])
                        best = e if best is None else min(best, e)
                assert _energy(np.concatenate([p[: k + 1], p0[k + 1 :]])[k - 1 : k + 2], m[k - 1 : k + 2]) == pytest.approx(best, rel=1e-12)
        assert moved >= 2


def test_the_step_halves_down_to_min_step():
    p0, m = _refiner().shortcut(PATH, MODES_OF_PATH)
    coarse = _refiner(initial_step_m=0.5, min_step_m=0.5).local_moves(p0, m)
    fine = _refiner(initial_step_m=0.5, min_step_m=0.05).local_moves(p0, m)
    # with min_step = initial step, every move is a multiple of 0.5 in lattice steps: never finer
    assert _energy(fine, m) < _energy(coarse, m) < _energy(p0, m)
    nothing = _refiner(initial_step_m=0.5, min_step_m=0.6).local_moves(p0, m)
    assert nothing.tolist() == p0.tolist()  # the first step is already below min_step


def test_a_spent_budget_leaves_the_path_as_it_is():
    p, m = _refiner(max_checks=0).refine(PATH, MODES_OF_PATH)
    assert p.tolist() == PATH.tolist() and m.tolist() == MODES_OF_PATH.tolist()
    p, m = _refiner(time_s=0.0).refine(PATH, MODES_OF_PATH)
    assert p.tolist() == PATH.tolist()
    # a budget of n checks: n are spent, and what was accepted before is kept
    refiner = _refiner(max_checks=3)
    p, m = refiner.refine(PATH, MODES_OF_PATH)
    assert refiner.checks_left == 0 and _valid(p, m) and _energy(p, m) <= _energy(PATH, MODES_OF_PATH)
    unlimited = _refiner(time_s=60.0)
    assert unlimited.refine(PATH, MODES_OF_PATH)[0].tolist() == _refiner().refine(PATH, MODES_OF_PATH)[0].tolist()


def test_each_refine_call_gets_a_fresh_budget():
    refiner = _refiner(max_checks=40)
    first = refiner.refine(PATH, MODES_OF_PATH)[0]
    assert refiner.refine(PATH, MODES_OF_PATH)[0].tolist() == first.tolist()
    assert refiner.checks_left == 0  # 40 checks do not finish this path, so each call spends them all
    assert first.tolist() != PATH.tolist()


OPEN = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [40, 140, 20]}}), 0.0)


def _open_refiner(**settings):
    return PathRefiner(OPEN, SHAPE, ENERGY, MODES, RefineSettings(**settings))


def _perpendicular(d):
    other = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(d, other)
    return u / np.linalg.norm(u)


@pytest.mark.parametrize("mode", [W, F])
def test_every_lattice_direction_is_tried(mode):
    # k sits one step (0.5 m) from the straight line a-b, along lattice direction d: one sweep puts it on the line
    for d in _directions(mode):
        q = np.array([20.0, 70.0, 0.0 if mode == W else 10.0])
        u = _perpendicular(d) if mode == F else np.array([-d[1], d[0], 0.0])
        p = np.array([q - 3.0 * u, q - 0.5 * d, q + 3.0 * u])
        m = np.array([mode] * 3)
        out = _open_refiner(max_sweeps=1).local_moves(p, m)
        assert out[1] == pytest.approx(q, abs=1e-12), d


def test_the_planners_refinement_steps_from_half_a_metre_for_at_most_200_sweeps():
    # the planner sets min_step_m, max_checks and time_s from its config; these two are RefineSettings' own
    a, k, b = [10.0, 10.0, 0.0], [20.0, 130.0, 0.0], [30.0, 10.0, 0.0]
    p, m = np.array([a, k, b]), np.array([W, W, W])
    # straight down the symmetry axis towards the line a-b, one initial step per sweep
    assert _open_refiner(max_sweeps=1).local_moves(p, m)[1].tolist() == [20.0, 129.5, 0.0]
    assert _open_refiner().local_moves(p, m)[1].tolist() == [20.0, 30.0, 0.0]  # 200 sweeps, 100 m
    assert _open_refiner(max_sweeps=400).local_moves(p, m)[1].tolist() == [20.0, 10.0, 0.0]


def test_the_default_budget_is_the_planners_default():
    from mmplan.config import PlannerConfig

    assert _refiner().checks_left == PlannerConfig.model_fields["refine_max_checks"].default == 20000


def test_settings_are_frozen():
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        RefineSettings().max_checks = 1


def test_shortcut_may_jump_straight_to_the_goal():
    zigzag = np.array([[2.0, 10.0, 0.0], [5.0, 14.0, 0.0], [9.0, 8.0, 0.0], [13.0, 15.0, 0.0], [18.0, 10.0, 0.0]])
    p, m = _open_refiner().shortcut(zigzag, np.array([W] * 5))
    assert p.tolist() == [zigzag[0].tolist(), zigzag[-1].tolist()] and m.tolist() == [W, W]
    # walking to a flight's end: one take-off edge straight to it
    mixed = np.array([W, W, F, F, F])
    lifted = zigzag + np.array([0.0, 0.0, 1.0]) * (mixed == F)[:, None]
    p, m = _open_refiner().shortcut(lifted, mixed)
    assert p.tolist() == [lifted[0].tolist(), lifted[-1].tolist()] and m.tolist() == [W, F]


def test_a_step_that_improves_nothing_is_halved():
    # k 0.1 m off the middle of a 20 m line: no 0.5 m move helps, the second sweep's 0.25 m diagonal does
    p = np.array([[10.0, 70.0, 0.0], [20.0, 70.1, 0.0], [30.0, 70.0, 0.0]])
    m = np.array([W, W, W])
    assert _open_refiner(max_sweeps=1).local_moves(p, m).tolist() == p.tolist()
    moved = _open_refiner(max_sweeps=2).local_moves(p, m)[1] - p[1]
    assert np.linalg.norm(moved) == pytest.approx(0.25, rel=1e-12) and moved[1] < 0


def test_the_take_off_point_moves_too():
    # walk a -> take-off k -> fly b: the edge after k is a flight, checked as one
    p = np.array([[10.0, 70.0, 0.0], [20.0, 72.0, 0.0], [30.0, 70.0, 5.0]])
    m = np.array([W, W, F])
    out = _open_refiner(max_sweeps=1).local_moves(p, m)
    assert np.linalg.norm(out[1] - p[1]) == pytest.approx(0.5, rel=1e-12) and out[1][2] == 0.0
    landing = _open_refiner(max_sweeps=1).local_moves(p[::-1].copy(), m[::-1].copy())
    assert np.linalg.norm(landing[1] - p[1]) == pytest.approx(0.5, rel=1e-12)


def test_one_sweep_with_turns_and_a_flight_profile_picks_the_move_that_lowers_the_whole_paths_energy():
    """With turns, walk starts and the flight controller's profile a move changes the neighbouring
    segments too (the walk after a landing turns from the heading the flight landed with): the
    refiner prices a window of the path, and its pick must be the best for the whole path."""
    from mmplan.config import FlightProfileConfig

    prof = FlightProfileConfig(accel_mps2=0.8, takeoff_height_m=0.3, approach_height_m=0.3, corner_min_frac=0.25, yaw_rate_radps=0.3)
    model = EnergyModel.from_config(CostConfig(turn_J_per_rad=60.0, turn_in_place_rad=0.2, walk_run_J=20.0, takeoff_J=50.0, landing_J=80.0, flight_profile=prof))

    def whole(p):
        return path_energy(model, p, MODES_OF_PATH).total_J

    for step in (0.5, 0.3):
        p0 = PATH.copy()
        p = PathRefiner(WORLD, SHAPE, model, MODES, RefineSettings(initial_step_m=step, max_sweeps=1)).local_moves(p0, MODES_OF_PATH)
        moved = 0
        for k in range(1, len(p) - 1):
            m = MODES_OF_PATH
            base = np.concatenate([p[:k], p0[k:]])
            best = whole(base)
            for d in _directions(m[k]):
                trial = base.copy()
                trial[k] = p0[k] + step * d
                if state_is_valid(WORLD, SHAPE, trial[k], Mode.from_index(m[k])) and _edge_ok(trial[k - 1], m[k - 1], trial[k], m[k]) and _edge_ok(trial[k], m[k], trial[k + 1], m[k + 1]):
                    best = min(best, whole(trial))
            assert whole(np.concatenate([p[: k + 1], p0[k + 1 :]])) == pytest.approx(best, rel=1e-12), k
            moved += bool(np.any(p[k] != p0[k]))
        assert moved >= 3


@pytest.mark.parametrize("accel, yaw_rate", [(0.3, 0.1), (0.8, 1.0)])
def test_with_turns_and_a_flight_profile_the_moved_path_is_a_local_optimum_of_its_whole_energy(accel, yaw_rate):
    """Each move is priced on a window of the path; the windows must hold every segment a move
    changes, so that no compass move at the last step length lowers the whole path's energy."""
    from mmplan.config import FlightProfileConfig

    prof = FlightProfileConfig(accel_mps2=accel, takeoff_height_m=0.3, approach_height_m=0.3, corner_min_frac=0.25, yaw_rate_radps=yaw_rate)
    model = EnergyModel.from_config(CostConfig(turn_J_per_rad=60.0, turn_in_place_rad=0.2, walk_run_J=20.0, flight_profile=prof))
    settings = RefineSettings()
    m = MODES_OF_PATH
    p = PathRefiner(WORLD, SHAPE, model, MODES, settings).local_moves(PATH.copy(), m)
    energy = path_energy(model, p, m).total_J
    assert energy < path_energy(model, PATH, m).total_J
    step = _last_step(settings)
    for k in range(1, len(p) - 1):
        for d in _directions(m[k]):
            trial = p.copy()
            trial[k] = p[k] + step * d
            if state_is_valid(WORLD, SHAPE, trial[k], Mode.from_index(m[k])) and _edge_ok(trial[k - 1], m[k - 1], trial[k], m[k]) and _edge_ok(trial[k], m[k], trial[k + 1], m[k + 1]):
                assert path_energy(model, trial, m).total_J >= energy - 1e-9, (k, d)


def _pillar_world(pillar: bool):
    boxes = [{"center": [18.5, 14.0, 5.0], "size": [3.0, 3.0, 10.0]}] if pillar else []
    return World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [40, 40, 20]}, "boxes": boxes}), RobotConfig().safety_margin_m)


@pytest.mark.parametrize("pillar, share", [(False, 0.45), (True, 0.3)])
def test_a_corner_cut_is_the_cheapest_valid_one_at_45_30_or_15_percent_of_the_shorter_edge(pillar, share):
    """A level flight turning 90 degrees at C: the cuts (two points a share s of the shorter edge back
    along each edge) shorten it more the larger s, so the 45 % cut wins in the open; a pillar inside
    the turn blocks that one's chord (and lets the 30 % one pass), so the 30 % cut wins there."""
    world = _pillar_world(pillar)
    a, c, b = np.array([5.0, 10.0, 5.0]), np.array([25.0, 10.0, 5.0]), np.array([25.0, 30.0, 5.0])
    p, m = np.array([a, c, b]), np.array([F, F, F])
    refiner = PathRefiner(world, SHAPE, ENERGY, MODES, RefineSettings())
    out = refiner.cut_corners(p, m)

    def valid(q, qm):
        return all(state_is_valid(world, SHAPE, x, Mode.from_index(k)) for x, k in zip(q, qm)) and all(
            edge_rejection(world, SHAPE, np.inf, MODES, q[i], Mode.from_index(qm[i]), q[i + 1], Mode.from_index(qm[i + 1])) is None for i in range(len(q) - 1)
        )

    shorter = min(np.linalg.norm(a - c), np.linalg.norm(b - c))
    candidates = []
    for s in (0.45, 0.3, 0.15):
        q = np.array([a, c + s * shorter * (a - c) / np.linalg.norm(a - c), c + s * shorter * (b - c) / np.linalg.norm(b - c), b])
        if valid(q, np.full(4, F)) and _energy(q, np.full(4, F)) < _energy(p, m):
            candidates.append((_energy(q, np.full(4, F)), s, q))
    best_energy, best_share, best = min(candidates, key=lambda t: t[0])
    assert best_share == share
    assert out is not None and out[1].tolist() == [F] * 4
    assert out[0] == pytest.approx(best, abs=1e-12) and valid(*out)


def test_the_budget_counts_distinct_edge_checks_an_edge_asked_again_is_free(monkeypatch):
    """``max_checks`` is a budget of distinct edge checks: an edge the refiner asks about again (a
    neighbour's trials meet the same points) is answered from memory, so no edge is checked twice
    and the budget spent is the number of distinct edges checked."""
    import mmplan.refine as refine

    asked = []
    plain = refine.edge_rejection

    def counted(world, shape, r, modes, a, ma, b, mb, **kw):
        asked.append((tuple(a), ma, tuple(b), mb))
        return plain(world, shape, r, modes, a, ma, b, mb, **kw)

    monkeypatch.setattr(refine, "edge_rejection", counted)
    refiner = _refiner(max_checks=5000)
    p, m = refiner.refine(PATH, MODES_OF_PATH)
    assert len(asked) == len(set(asked)) > 50
    assert refiner.checks_left == 5000 - len(asked)
    assert _valid(p, m) and _energy(p, m) < _energy(PATH, MODES_OF_PATH)


def test_a_corner_cut_checks_its_take_off_and_landing_edges_with_the_modes_of_their_ends(monkeypatch):
    """Cutting a fly corner next to the take-off or landing point creates a take-off or landing edge:
    it is checked as that edge (the walk end walking, where the robot must have room to transform),
    each end with its mode in the path it would create.  An end checked in another mode is a check
    of another edge (on a valid path today's rules happen to answer the same), and the edge memo,
    keyed by the modes, can then charge the budget twice for one edge.  The hand path's flight has two corners: after the take-off point and before the landing
    point, both cut (cheaper, the cut points clear of the wall)."""
    import mmplan.refine as refine

    asked = []
    plain = refine.edge_rejection

    def counted(world, shape, r, modes, a, ma, b, mb, **kw):
        asked.append(((tuple(a), ma), (tuple(b), mb)))
        return plain(world, shape, r, modes, a, ma, b, mb, **kw)

    monkeypatch.setattr(refine, "edge_rejection", counted)
    cut = _refiner().cut_corners(PATH, MODES_OF_PATH)
    assert cut is not None and len(cut[0]) == len(PATH) + 2 and _valid(*cut)
    mode_of = {tuple(q): Mode.from_index(k) for q, k in zip(PATH.tolist(), MODES_OF_PATH)}
    ends = [end for pair in asked for end in pair]
    # every end is a waypoint of the path, in its mode, or a new cut point, flying
    assert all(mode is mode_of.get(point, Mode.FLY) for point, mode in ends), [e for e in ends if e[1] is not mode_of.get(e[0], Mode.FLY)]
    # both cuts' outer edges were checked: from the take-off point (3) and the fly waypoint 4
    # (the corner at 5 is cut first), and to the landing point (6)
    assert {point for point, _ in ends} >= {tuple(PATH[k]) for k in (3, 4, 6)}
    # over a whole refinement (moves, corner rounds) each point is asked in one mode only
    asked.clear()
    refine.PathRefiner(WORLD, SHAPE, ENERGY, MODES, RefineSettings()).refine(PATH, MODES_OF_PATH)
    modes_of_point = {}
    for point, mode in (end for pair in asked for end in pair):
        modes_of_point.setdefault(point, set()).add(mode)
    assert all(len(m) == 1 for m in modes_of_point.values())


def test_refine_is_shortcuts_moves_then_three_rounds_of_corner_cuts_each_followed_by_moves_from_a_quarter_step():
    """The documented order of the default refinement, composed here from its public steps: shortcut,
    local moves from the initial step, then up to three rounds of corner cuts, each followed by local
    moves from a quarter of the initial step, and a last shortcut pass.  With a flight profile the
    hand path's flight gets cut in every round (a fourth round would cut again, and restarting the
    moves from another step ends elsewhere), so the composition pins each stage."""
    from mmplan.config import FlightProfileConfig

    prof = FlightProfileConfig(accel_mps2=0.8, takeoff_height_m=0.3, approach_height_m=0.3, corner_min_frac=0.25, yaw_rate_radps=0.3)
    model = EnergyModel.from_config(CostConfig(turn_J_per_rad=60.0, turn_in_place_rad=0.2, walk_run_J=20.0, takeoff_J=50.0, landing_J=80.0, flight_profile=prof))
    steps = PathRefiner(WORLD, SHAPE, model, MODES, RefineSettings())
    p, m = steps.shortcut(PATH.copy(), MODES_OF_PATH)
    p = steps.local_moves(p, m, 0.5)
    rounds = 0
    for _ in range(3):
        cut = steps.cut_corners(p, m)
        if cut is None:
            break
        rounds += 1
        p, m = cut
        p = steps.local_moves(p, m, 0.5 / 4)
    assert rounds == 3 and steps.cut_corners(p, m) is not None  # a fourth round would still cut
    p, m = steps.shortcut(p, m)
    q, qm = PathRefiner(WORLD, SHAPE, model, MODES, RefineSettings()).refine(PATH.copy(), MODES_OF_PATH)
    assert qm.tolist() == m.tolist() and q.tolist() == p.tolist()
    assert _valid(q, qm) and path_energy(model, q, qm).total_J < path_energy(model, PATH, MODES_OF_PATH).total_J


def _single_step_case(seed):
    """Random walks and walk-fly-walks across the open world; the last case lands flying +x and walks
    off at about 80 degrees (the walk's first turn is priced from the heading the flight landed with)."""
    if seed == 8:
        p = np.array([[5.0, 70.0, 0.0], [10.0, 70.0, 4.0], [20.0, 70.0, 4.0], [22.0, 70.0, 0.0], [23.0, 76.0, 0.0], [30.0, 78.0, 0.0]])
        return p, np.array([W, F, F, W, W, W])
    rng = np.random.default_rng(seed)
    n = 4 + seed % 4
    p = np.column_stack([np.linspace(5.0, 35.0, n), 70.0 + rng.uniform(-6.0, 6.0, n), np.zeros(n)])
    m = np.full(n, W)
    if seed > 8:  # land on the last interior waypoint
        m[1 : n - 2] = F
        p[1 : n - 2, 2] = rng.uniform(2.0, 6.0, n - 3)
    elif seed >= 4:  # fly the middle
        m[2:4] = F
        p[2:4, 2] = rng.uniform(2.0, 6.0, 2)
    return p, m


@pytest.mark.parametrize("turn_J_per_rad", [60.0, 400.0])
@pytest.mark.parametrize("seed", range(13))
def test_at_a_single_step_length_the_moves_stop_only_at_a_local_optimum_of_that_step(seed, turn_J_per_rad):
    """With min_step = initial step there is one step length: the search sweeps until no waypoint's
    compass move at it lowers the whole path's energy.  A waypoint is skipped only while its stretch
    (the segments its move can change) and step are as at its last fruitless attempt, so a neighbour's
    move re-opens it; and the stretch is priced from the heading the robot arrives there with."""
    from mmplan.config import FlightProfileConfig

    prof = FlightProfileConfig(accel_mps2=0.8, takeoff_height_m=0.3, approach_height_m=0.3, corner_min_frac=0.25, yaw_rate_radps=0.3)
    model = EnergyModel.from_config(CostConfig(turn_J_per_rad=turn_J_per_rad, turn_in_place_rad=0.2, walk_run_J=20.0, flight_profile=prof))
    p, m = _single_step_case(seed)
    step = 0.5
    out = PathRefiner(OPEN, SHAPE, model, MODES, RefineSettings(initial_step_m=step, min_step_m=step, max_sweeps=1000)).local_moves(p, m)
    assert path_energy(model, out, m).total_J < path_energy(model, p, m).total_J
    assert _improving_moves(model, OPEN, out, m, step) == []


def _improving_moves(model, world, p, m, step):
    """The valid moves by ``step`` that lower the whole path's energy, as (moved waypoints, direction):
    each interior waypoint alone along its lattice directions, and each take-off or landing point
    together with its fly neighbour horizontally.  [] at a local optimum of that step."""
    energy = path_energy(model, p, m).total_J
    found = []

    def improves(trial, ks):
        return (
            all(state_is_valid(world, SHAPE, trial[i], Mode.from_index(m[i])) for i in ks)
            and all(
                edge_rejection(world, SHAPE, np.inf, MODES, trial[i], Mode.from_index(m[i]), trial[i + 1], Mode.from_index(m[i + 1])) is None
                for i in range(ks[0] - 1, ks[-1] + 1)
            )
            and path_energy(model, trial, m).total_J < energy - 1e-9
        )

    for k in range(1, len(p) - 1):
        for d in _directions(m[k]):
            trial = p.copy()
            trial[k] = p[k] + step * d
            if improves(trial, (k,)):
                found.append(((k,), tuple(d)))
    for k in range(1, len(p) - 2):
        if m[k] != m[k + 1]:
            for d in _directions(W):
                trial = p.copy()
                trial[k : k + 2] += step * d
                if improves(trial, (k, k + 1)):
                    found.append(((k, k + 1), tuple(d)))
    return found


@pytest.mark.parametrize(
    "path, modes",
    [
        # walk, take off at waypoint 2, hop over waypoint 3 and land at the goal
        ([[5.0, 65.0, 0.0], [12.5, 67.0, 0.0], [20.0, 74.0, 0.0], [27.5, 71.0, 4.0], [35.0, 65.0, 0.0]], [W, W, W, F, W]),
        # take off and land at interior waypoints around a one-waypoint flight
        ([[5.0, 74.0, 0.0], [12.5, 68.0, 0.0], [20.0, 66.0, 6.0], [27.5, 70.0, 0.0], [35.0, 70.0, 0.0]], [W, W, F, W, W]),
    ],
)
def test_the_take_off_point_of_a_one_waypoint_flight_moves_together_with_it(path, modes):
    """A take-off point before a flight of one waypoint has a joint move like any other: when no
    single move helps, it and its fly neighbour step together horizontally, so the search ends at
    a local optimum of those moves too (not only of the landing's)."""
    p, m = np.array(path), np.array(modes)
    step = 0.5
    out = PathRefiner(OPEN, SHAPE, ENERGY, MODES, RefineSettings(initial_step_m=step, min_step_m=step, max_sweeps=1000)).local_moves(p, m)
    assert _valid_in(OPEN, out, m) and path_energy(ENERGY, out, m).total_J < path_energy(ENERGY, p, m).total_J
    assert _improving_moves(ENERGY, OPEN, out, m, step) == []


@pytest.mark.parametrize(
    "path",
    [
        [[5.0, 67.0, 0.0], [11.0, 68.0, 0.0], [17.0, 74.0, 3.0], [23.0, 65.0, 2.0], [29.0, 71.0, 0.0], [35.0, 73.0, 0.0]],
        [[5.0, 71.0, 0.0], [11.0, 73.0, 0.0], [17.0, 69.0, 4.0], [23.0, 66.0, 2.0], [29.0, 66.0, 0.0], [35.0, 66.0, 0.0]],
    ],
)
def test_a_joint_move_that_improves_keeps_the_search_going_though_a_later_one_does_not(path):
    """Walk, take off at waypoint 1, fly two waypoints, land at waypoint 4: two joint moves per sweep
    (take-off, then landing).  A sweep whose take-off move improves but whose landing move does not
    has still improved the path, so the search carries on at the same step (here the only step)
    and ends at a local optimum of single and joint moves."""
    from mmplan.config import FlightProfileConfig

    prof = FlightProfileConfig(accel_mps2=0.8, takeoff_height_m=0.3, approach_height_m=0.3, corner_min_frac=0.25, yaw_rate_radps=0.3)
    model = EnergyModel.from_config(CostConfig(turn_J_per_rad=60.0, turn_in_place_rad=0.2, walk_run_J=20.0, flight_profile=prof))
    p, m = np.array(path), np.array([W, W, F, F, W, W])
    step = 0.5
    out = PathRefiner(OPEN, SHAPE, model, MODES, RefineSettings(initial_step_m=step, min_step_m=step, max_sweeps=1000)).local_moves(p, m)
    assert _valid_in(OPEN, out, m) and path_energy(model, out, m).total_J < path_energy(model, p, m).total_J
    assert _improving_moves(model, OPEN, out, m, step) == []


def _valid_in(world, p, m):
    return all(state_is_valid(world, SHAPE, p[i], Mode.from_index(m[i])) for i in range(len(p))) and all(
        edge_rejection(world, SHAPE, np.inf, MODES, p[i], Mode.from_index(m[i]), p[i + 1], Mode.from_index(m[i + 1])) is None for i in range(len(p) - 1)
    )


def test_a_path_with_no_fly_corner_to_cut_is_left_alone():
    """cut_corners answers None when there is no fly corner (a walk only)."""
    walk = np.array([[2.0, 10.0, 0.0], [5.0, 14.0, 0.0], [9.0, 8.0, 0.0]])
    assert _open_refiner().cut_corners(walk, np.array([W, W, W])) is None
    # so refinement stops its corner rounds: the result is that of no rounds at all
    assert _open_refiner().refine(walk, np.array([W, W, W]))[0].tolist() == _open_refiner(corner_rounds=0).refine(walk, np.array([W, W, W]))[0].tolist()
