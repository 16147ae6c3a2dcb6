"""The lateral-acceleration bound on a flight's corner speed (``costs.energy.corner_speed_mps``): what
it binds on, and that the price and the flight controller's reference pass every vertex alike."""

import math

import numpy as np
import pytest

from mmplan.config import CostConfig, FlightProfileConfig
from mmplan.config_sim import FlightConfig
from mmplan.costs import energy
from mmplan.costs.energy import corner_speed_mps, flight_time_s
from mmplan.sim.control_fly import CORNER_ACCEL_SHARE, PolylineReference, corner_lateral_accel_mps2, tilt_limited_accel_mps2

A_LAT = corner_lateral_accel_mps2(FlightConfig(), 9.81)  # the default controller's: 1.79 m/s^2


def _rounded_corner(radius_m: float, n_edges: int) -> list:
    """A 90 degree turn in the x-y plane: 2 m in, a quarter circle of ``n_edges`` chords, 2 m out."""
    arc = [[2.0 + radius_m * math.sin(a), radius_m - radius_m * math.cos(a), 1.0] for a in np.linspace(0.0, math.pi / 2, n_edges + 1)]
    return [[0.0, 0.0, 1.0]] + arc + [[2.0 + radius_m, radius_m + 2.0, 1.0]]


def _caps(pts: list, lateral) -> list:
    seg = [[b[i] - a[i] for i in range(3)] for a, b in zip(pts[:-1], pts[1:])]
    return [corner_speed_mps(a, b, 1.0, 0.25, lateral) for a, b in zip(seg[:-1], seg[1:])]


def test_a_corner_may_ask_for_a_share_of_the_tilt_limited_acceleration():
    assert tilt_limited_accel_mps2(FlightConfig(max_tilt_rad=0.2), 9.81) == pytest.approx(9.81 * math.tan(0.2))
    assert 0.0 < CORNER_ACCEL_SHARE < 1.0
    assert A_LAT == pytest.approx(CORNER_ACCEL_SHARE * 9.81 * math.tan(0.35))


def test_the_bound_binds_on_a_finely_rounded_corner_not_on_a_sharp_corner_with_long_edges():
    sharp = [[0.0, 0.0, 1.0], [2.0, 0.0, 1.0], [2.0, 2.0, 1.0]]
    assert _caps(sharp, A_LAT) == _caps(sharp, None) == [0.5]  # 90 degrees: v·(1 − 1/2); the 1 m fillet allows 1.3 m/s
    fine = _rounded_corner(0.1, 12)  # 12 chords of 2.6 cm on a 0.1 m radius: 7.5 degrees each
    unbounded, bounded = _caps(fine, None), _caps(fine, A_LAT)
    assert min(unbounded[1:-1]) == pytest.approx(1.0 - math.radians(7.5) / math.pi)  # nearly full speed without the bound
    # on the arc the fillet is the circle's own radius, r·cos(θ/2): v = √(a_lat · r cos(θ/2))
    expected = math.sqrt(A_LAT * 0.1 * math.cos(math.radians(7.5) / 2))
    assert bounded[1:-1] == pytest.approx([expected] * 11, rel=1e-9)
    assert expected < 0.6
    # the same turn on a wide radius is not bound at its interior vertices
    wide = _caps(_rounded_corner(5.0, 12), A_LAT)
    assert wide[1:-1] == _caps(_rounded_corner(5.0, 12), None)[1:-1]


def test_a_straight_vertex_and_a_reversal():
    assert corner_speed_mps([1.0, 0.0, 0.0], [0.5, 0.0, 0.0], 1.0, 0.25, A_LAT) == 1.0  # θ = 0: no bound
    assert corner_speed_mps([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], 1.0, 0.25, A_LAT) < 1e-6  # θ = π: no fillet, stop


def test_a_finely_rounded_corner_is_priced_slower_than_without_the_bound():
    pts = np.array(_rounded_corner(0.1, 12))
    prof = FlightProfileConfig(accel_mps2=0.8, takeoff_height_m=0.3, approach_height_m=0.3, corner_min_frac=0.25)
    free = flight_time_s(CostConfig(flight_profile=prof), pts, False, False)
    bounded = flight_time_s(CostConfig(flight_profile=prof.model_copy(update={"lateral_accel_mps2": A_LAT})), pts, False, False)
    assert bounded > free + 0.4  # the 16 cm arc at 0.42 m/s and the ramps to and from it


@pytest.mark.parametrize("lateral", [None, A_LAT, 0.7])
def test_the_reference_passes_each_vertex_at_the_speed_the_price_caps_it(lateral):
    rng = np.random.default_rng(11)
    for _ in range(60):
        n = int(rng.integers(2, 20))
        scale = 10.0 ** rng.uniform(-2.0, 0.5, (n, 1))  # edges from centimetres to metres
        pts = np.cumsum(rng.uniform(-1.0, 1.0, (n, 3)) * scale, axis=0)
        if n > 3 and rng.uniform() < 0.3:
            pts[2] = pts[1] + 1e-3 * (pts[1] - pts[0])  # a near-straight vertex
        ref = PolylineReference(pts, 1.3, 0.8, lateral)
        profile = energy._Profile.of(energy._distinct(pts.tolist()), 1.3, 0.8, 0.25, lateral)
        assert ref.v_vertex.tolist() == profile.caps


def test_the_packaged_costs_carry_the_simulators_bound_and_a_missing_or_other_one_is_refused():
    from mmplan import load_experiment
    from mmplan.errors import ConfigError
    from tests.conftest import ROOT

    e = load_experiment(ROOT / "configs" / "env_a.yaml")
    assert e.costs.flight_profile.lateral_accel_mps2 == pytest.approx(corner_lateral_accel_mps2(e.simulation.fly, e.model.gravity_mps2), rel=1e-12)
    e.check_costs_match_model()
    for value in (None, 3.0):
        other = e.model_copy(update={"costs": e.costs.model_copy(update={"flight_profile": e.costs.flight_profile.model_copy(update={"lateral_accel_mps2": value})})})
        with pytest.raises(ConfigError, match=r"^costs\.flight_profile\.lateral_accel_mps2 = .* but sim\.control_fly\.corner_lateral_accel_mps2"):
            other.check_costs_match_model()
    tilted = e.model_copy(update={"simulation": e.simulation.model_copy(update={"fly": e.simulation.fly.model_copy(update={"max_tilt_rad": 0.3})})})
    with pytest.raises(ConfigError, match="lateral_accel_mps2"):
        tilted.check_costs_match_model()
