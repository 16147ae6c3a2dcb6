"""A trial move of refinement changes a point or two of a flight: ``PathPricer`` prices it from the
last flight of the same shape, re-profiling only the edges, corners and speeds the move reaches.
Every price must still be the one from scratch, bit for bit (the refined path depends on it)."""

import math

import numpy as np
import pytest

from mmplan.config import CostConfig, FlightProfileConfig
from mmplan.costs import energy
from mmplan.costs.energy import EnergyModel, PathPricer, path_energy
from mmplan.modes import Mode

W, F = Mode.WALK.index, Mode.FLY.index
DIRECTIONS = [(np.array(d, float) - 1.0) / np.linalg.norm(np.array(d, float) - 1.0) for d in np.ndindex(3, 3, 3) if d != (1, 1, 1)]


def _model(profiled: bool, accel_mps2: float = 0.8, lateral_accel_mps2: float | None = None) -> EnergyModel:
    prof = FlightProfileConfig(
        accel_mps2=accel_mps2, takeoff_height_m=0.3, approach_height_m=0.4, corner_min_frac=0.25, yaw_rate_radps=0.15, lateral_accel_mps2=lateral_accel_mps2,
    ) if profiled else None
    return EnergyModel.from_config(CostConfig(turn_J_per_rad=40.0, turn_in_place_rad=0.3, walk_run_J=5.0, takeoff_J=20.0, landing_J=70.0, climb_J_per_m=9.0, flight_profile=prof))


def _random_flight(rng) -> tuple[np.ndarray, list]:
    """A flight of 2-24 points: from the ground or the air, to the ground or the air, with vertical and repeated points."""
    n = int(rng.integers(2, 25))
    p = np.column_stack([np.cumsum(rng.uniform(-2.0, 2.0, (n, 2)), axis=0), rng.uniform(0.0, 3.0, n)])
    for i in range(1, n):
        if rng.uniform() < 0.1:
            p[i, :2] = p[i - 1, :2]  # a vertical edge
        if rng.uniform() < 0.03:
            p[i] = p[i - 1]  # a repeated point (the profile drops it)
    ms = [F] * n
    if n > 2:
        ms[0] = W if rng.uniform() < 0.7 else F
        ms[-1] = W if rng.uniform() < 0.7 else F
    return p, ms


def _trial(rng, p: np.ndarray) -> np.ndarray:
    """One or two consecutive points moved together along a lattice direction, by 1e-8 to 2 m, or onto a neighbour."""
    q = p.copy()
    k = int(rng.integers(0, len(q)))
    ks = [k] if k == len(q) - 1 or rng.uniform() < 0.6 else [k, k + 1]
    if rng.uniform() < 0.05:
        q[k] = q[k - 1] if k > 0 else q[1]
        return q
    step = 10.0 ** rng.uniform(-8.0, math.log10(2.0))
    for i in ks:
        q[i] = q[i] + step * DIRECTIONS[int(rng.integers(0, len(DIRECTIONS)))]
    return q


@pytest.mark.parametrize(("profiled", "lateral_accel_mps2"), [(False, None), (True, None), (True, 1.5)])
def test_a_flight_priced_from_the_last_one_of_its_shape_is_the_flight_priced_from_scratch(profiled, lateral_accel_mps2, monkeypatch):
    """With the lateral bound a corner's speed depends on both its edges' lengths too: a moved point
    changes the corners at it and at its two neighbours."""
    model = _model(profiled, lateral_accel_mps2=lateral_accel_mps2)
    from_scratch = [0]
    profile_of = energy._Profile.of

    def counted(*args):
        from_scratch[0] += 1
        return profile_of(*args)

    monkeypatch.setattr(energy._Profile, "of", staticmethod(counted))
    rng = np.random.default_rng(5)
    priced = 0
    for _ in range(40):
        pricer = PathPricer(model)
        p, ms = _random_flight(rng)
        for _ in range(30):
            q = _trial(rng, p)
            got = pricer.flight(q.tolist(), ms)
            assert got == energy._flight(model, q.tolist(), ms), (q.tolist(), ms)
            priced += 1
            if rng.uniform() < 0.3:  # an accepted move: later trials start from it
                p = q
    assert priced == 1200
    if profiled:  # most trials were profiled from the last flight, not from scratch (each check above runs _flight once)
        assert from_scratch[0] - priced < priced / 4


@pytest.mark.parametrize("lateral_accel_mps2", [None, 0.5])
def test_moves_that_reach_the_whole_profile_still_price_as_from_scratch(lateral_accel_mps2):
    """Short edges and a low acceleration: the speed a move changes at one corner carries through both passes to the ends."""
    model = _model(True, accel_mps2=0.05, lateral_accel_mps2=lateral_accel_mps2)
    rng = np.random.default_rng(8)
    pricer = PathPricer(model)
    p = np.column_stack([np.linspace(0.0, 3.0, 16), 0.1 * rng.uniform(-1, 1, 16), np.full(16, 1.0)])
    ms = [W] + [F] * 14 + [W]
    for _ in range(200):
        q = _trial(rng, p)
        assert pricer.flight(q.tolist(), ms) == energy._flight(model, q.tolist(), ms)
        p = q if rng.uniform() < 0.5 else p


@pytest.mark.parametrize("lateral_accel_mps2", [None, 1.5])
def test_paths_of_several_flights_price_as_path_energy_under_trial_moves(lateral_accel_mps2):
    """Flights with walks between them, priced as refinement prices them: every total and heading as path_energy's."""
    model = _model(True, lateral_accel_mps2=lateral_accel_mps2)
    rng = np.random.default_rng(3)
    for _ in range(10):
        pricer = PathPricer(model)
        n = int(rng.integers(6, 14))
        p = np.column_stack([np.cumsum(rng.uniform(-1.5, 1.5, (n, 2)), axis=0), rng.uniform(0.0, 2.0, n)])
        m = rng.integers(0, 2, n)
        for _ in range(40):
            q = _trial(rng, p)
            heading_in = None if rng.uniform() < 0.5 else float(rng.uniform(-math.pi, math.pi))
            assert pricer.total_J(q.tolist(), m.tolist(), heading_in) == path_energy(model, q, m, heading_in).total_J
            p = q if rng.uniform() < 0.3 else p
