"""Cases the random trials of test_path_pricer_incremental.py do not reach, written to kill mutants of
the incremental pricing (``costs.energy.PathPricer``, ``_Profile.moved``, ``_priced_flight``): each
price a pricer gives after earlier ones must be the price from scratch, bit for bit."""

import math

import numpy as np
import pytest

from mmplan.config import CostConfig, FlightProfileConfig
from mmplan.costs import energy
from mmplan.costs.energy import EnergyModel, PathPricer, path_energy
from mmplan.modes import Mode

W, F = Mode.WALK.index, Mode.FLY.index
DIRECTIONS = [(np.array(d, float) - 1.0) / np.linalg.norm(np.array(d, float) - 1.0) for d in np.ndindex(3, 3, 3) if d != (1, 1, 1)]
_PROFILE = FlightProfileConfig(accel_mps2=0.8, takeoff_height_m=0.3, approach_height_m=0.4, corner_min_frac=0.25, yaw_rate_radps=0.15)
MODELS = {
    profiled: EnergyModel.from_config(
        CostConfig(
            turn_J_per_rad=40.0, turn_in_place_rad=0.3, walk_run_J=5.0, takeoff_J=20.0, landing_J=70.0, climb_J_per_m=9.0,
            flight_profile=_PROFILE if profiled else None,
        )
    )
    for profiled in (False, True)
}
PROFILED = MODELS[True]


def test_a_point_moved_to_exactly_a_micrometre_from_its_neighbour_is_dropped_as_from_scratch():
    """The profile drops a point within 1e-6 m of the one before it, 1e-6 m included: a trial that
    puts a point exactly there is priced without it, as path_energy prices it."""
    pts = [[-2.0, 0.0, 1.5], [0.0, 0.0, 1.0], [2.0, 1.0, 2.0], [4.0, 0.0, 1.0]]
    ms = [F, F, F, F]
    pricer = PathPricer(PROFILED)
    assert pricer.flight(pts, ms) == energy._flight(PROFILED, pts, ms)
    moved = [pts[0], pts[1], [1e-6, 0.0, 1.0], pts[3]]
    assert energy.math.dist(moved[2], moved[1]) == 1e-6
    got = pricer.flight(moved, ms)
    assert got == energy._flight(PROFILED, moved, ms)
    # the point is dropped: the same flight time as the polyline without it
    assert got.fly_s == energy.profile_time_s([pts[0], moved[1], pts[3]], PROFILED.config.flight_speed_mps, 0.8, 0.25)


def _random_path(rng, n: int, pattern: int) -> tuple[np.ndarray, np.ndarray]:
    p = np.column_stack([np.cumsum(rng.uniform(-1.5, 1.5, (n, 2)), axis=0), rng.uniform(0.0, 2.5, n)])
    if pattern == 0:
        m = rng.integers(0, 2, n)
    elif pattern == 1:  # a take-off, a flight and a landing
        m = np.full(n, F)
        m[0] = m[-1] = W
    elif pattern == 2:  # a take-off to a goal in the air
        m = np.full(n, F)
        m[0] = W
    else:  # walk, fly, walk
        m = np.full(n, W)
        m[n // 3 : 2 * n // 3 + 1] = F
    p[m == W, 2] = np.round(p[m == W, 2])  # walks on level tops
    return p, m


def _moved(rng, p: np.ndarray) -> np.ndarray:
    """One waypoint, two (neighbours or not) or three to five moved, by 1e-8 to 2 m each, sometimes vertically;
    or one put on its neighbour."""
    q = p.copy()
    n = len(q)
    if rng.uniform() < 0.1:
        ks = sorted(rng.choice(n, size=min(n, int(rng.integers(3, 6))), replace=False))
    else:
        k = int(rng.integers(0, n))
        ks = [k] if k == n - 1 or rng.uniform() < 0.6 else [k, k + 1]
        if rng.uniform() < 0.15:
            ks = sorted({k, int(rng.integers(0, n))})
    if rng.uniform() < 0.05:
        q[ks[0]] = q[ks[0] - 1] if ks[0] > 0 else q[1]
        return q
    for k in ks:
        d = np.array([0.0, 0.0, rng.choice([-1.0, 1.0])]) if rng.uniform() < 0.2 else DIRECTIONS[int(rng.integers(0, len(DIRECTIONS)))]
        q[k] = q[k] + 10.0 ** rng.uniform(-8.0, math.log10(2.0)) * d
    return q


@pytest.mark.parametrize("profiled", [False, True])
def test_one_pricer_prices_paths_of_every_length_under_moves_of_any_number_of_waypoints_as_path_energy(profiled):
    """Paths of 2 to 15 waypoints (the short ones are where a wrong set of moved waypoints still looks
    like a trial move), mixed modes, moves of one to five waypoints: every total as path_energy's."""
    model = MODELS[profiled]
    rng = np.random.default_rng(11)
    for case in range(40):
        pricer = PathPricer(model)
        p, m = _random_path(rng, int(rng.integers(2, 16)), case % 4)
        for _ in range(60):
            q = _moved(rng, p)
            heading_in = None if rng.uniform() < 0.5 else float(rng.uniform(-math.pi, math.pi))
            assert pricer.total_J(q.tolist(), m.tolist(), heading_in) == path_energy(model, q, m, heading_in).total_J, (q.tolist(), m.tolist())
            if rng.uniform() < 0.3:
                p = q


def test_one_pricer_prices_windows_of_one_length_with_different_modes_each_by_its_own_modes():
    """Refinement prices windows of several runs with one pricer: one of the same length and points but
    other modes is another path, never the last one priced again."""
    rng = np.random.default_rng(4)
    p, _ = _random_path(rng, 6, 0)
    p[:, 2] = 0.0
    patterns = [[W, W, F, F, W, W], [W, F, F, W, W, W], [W, W, W, F, F, W], [W, W, W, W, W, W]]
    for model in MODELS.values():
        pricer = PathPricer(model)
        for _ in range(5):
            q = _moved(rng, p)
            for m in patterns:
                for points in (p, q):
                    assert pricer.total_J(points.tolist(), m) == path_energy(model, points, np.array(m)).total_J


def test_a_waypoint_shared_by_two_runs_moved_along_its_walk_edge_reprices_the_run_it_starts():
    """A take-off point moved along the walk edge before it (a lattice direction along an axis-aligned
    edge: the heading into the flight is unchanged), and a landing point moved along the walk edge
    after it, change the flight too: priced as path_energy prices them."""
    p = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [4.0, 0.0, 0.0], [5.0, 1.0, 2.0], [7.0, 1.0, 2.5], [9.0, 0.0, 0.0], [11.0, 0.0, 0.0], [13.0, 0.0, 0.0]])
    m = [W, W, W, F, F, W, W, W]
    for model in MODELS.values():
        for k, shift in ((2, [0.5, 0.0, 0.0]), (2, [-0.5, 0.0, 0.0]), (5, [0.5, 0.0, 0.0]), (5, [-0.5, 0.0, 0.0])):
            pricer = PathPricer(model)
            assert pricer.total_J(p.tolist(), m) == path_energy(model, p, np.array(m)).total_J
            q = p.copy()
            q[k] += shift
            assert pricer.total_J(q.tolist(), m) == path_energy(model, q, np.array(m)).total_J, (k, shift)


@pytest.mark.parametrize("wet_factor", [1.0, 1.7])
def test_walk_trials_over_surfaces_are_priced_as_from_scratch_and_at_each_surfaces_price(wet_factor):
    """A pricer skips splitting walk edges only where every surface walks alike: with a slower patch
    its walk trials pay the patch (and equal path_energy bit for bit); with all alike they pay the length."""
    import dataclasses

    from mmplan.world import FrictionRegion

    regions = (FrictionRegion("ground", 0.0, (-10.0, -10.0), (10.0, 10.0), 0.6, 0.5), FrictionRegion("wet", 0.0, (1.0, -1.0), (3.0, 1.0), 0.3, 0.2, True, wet_factor))
    model = dataclasses.replace(PROFILED, walk_regions=regions)
    pts = [[0.0, 0.0, 0.0], [2.0, 0.2, 0.0], [4.0, 0.0, 0.0], [5.0, 1.0, 1.0], [6.0, 0.0, 0.0]]
    ms = [W, W, W, F, W]
    pricer, plain = PathPricer(model), PathPricer(dataclasses.replace(PROFILED, walk_regions=()))
    for d in DIRECTIONS:
        trial = [p[:] for p in pts]
        trial[1] = [pts[1][0] + 0.3 * d[0], pts[1][1] + 0.3 * d[1], 0.0]
        want = path_energy(model, np.array(trial), np.array(ms)).total_J
        assert pricer.total_J(trial, ms) == want
        alike = plain.total_J(trial, ms)
        assert (alike == want) if wet_factor == 1.0 else (want > alike)


@pytest.mark.parametrize("seed", [0, 1])
def test_trials_of_a_path_that_starts_with_a_vertical_climb_are_priced_as_from_scratch(seed):
    """A path that starts in the air with a vertical edge (no heading) faces its first horizontal
    edge: a trial moving a later waypoint of the flight, with a walk after its landing, must take
    that edge's new heading (not the window's) for the start, as path_energy does."""
    rng = np.random.default_rng(seed)
    for _ in range(40):
        pts = [[0.0, 0.0, 1.0], [0.0, 0.0, 1.0 + rng.uniform(0.5, 2)], [rng.uniform(1, 3), rng.uniform(-1, 1), 2.0], [rng.uniform(3, 5), rng.uniform(-1, 1), 1.5], [6.0, 1.0, 0.0], [7.0, 3.0, 0.0]]
        ms = [F, F, F, F, W, W]
        pricer = PathPricer(PROFILED)
        assert pricer.total_J(pts, ms) == path_energy(PROFILED, np.array(pts), np.array(ms)).total_J
        for _ in range(8):
            q = [list(p) for p in pts]
            k = int(rng.integers(2, 4))
            q[k][0] += rng.uniform(-0.5, 0.5)
            q[k][1] += rng.uniform(-0.5, 0.5)
            assert pricer.total_J(q, ms) == path_energy(PROFILED, np.array(q), np.array(ms)).total_J, (pts, q)
