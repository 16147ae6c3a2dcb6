"""Cost calibration on the tracking stack (costs/calibrate.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from mmplan.config import CostConfig
from mmplan.config_model import ModelConfig
from mmplan.config_power import PowerModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.costs.calibrate import COST_KEYS, DEFAULT_TABLE, calibrate_costs, format_report, run_calibration, write_cost_table
from mmplan.costs.energy import EnergyModel, segment_energies_J
from mmplan.errors import ConfigError
from mmplan.sim.control_fly import CORNER_MIN_FRAC, corner_lateral_accel_mps2


@pytest.fixture(scope="module")
def report():
    return calibrate_costs(ModelConfig(), SimulationConfig())


@pytest.fixture(scope="module")
def mechanical():
    return calibrate_costs(ModelConfig(), SimulationConfig(), PowerModelConfig(kind="mechanical"))


def test_keys_are_exactly_the_cost_config_fields(report, tmp_path):
    assert set(COST_KEYS) | {"power_model"} == set(CostConfig.model_fields)
    path = write_cost_table(report, tmp_path / "table.yaml")
    table = yaml.safe_load(path.read_text())
    assert list(table) == [*COST_KEYS, "power_model"]
    cfg = CostConfig(**table)
    assert cfg.source.startswith("calibrated on the tracking stack (electrical power): ")
    assert cfg.walk_power_W == pytest.approx(report.costs.walk_power_W, rel=1e-5)
    assert cfg.power_model == report.power_model == CostConfig().power_model
    assert cfg.power_model.kind == "electrical"  # the default


def test_the_fitted_model_reproduces_every_mission(report):
    """The cost model with the calibrated terms prices each canonical mission's segments as the
    tracking stack spent them: the fit is a model of the controllers, not a set of free numbers."""
    model = EnergyModel.from_config(report.costs)
    for m in report.missions:
        pos = np.array([w.position for w in m.waypoints])
        modes = np.array([w.mode.index for w in m.waypoints])
        planned = segment_energies_J(model, pos, modes)
        assert len(planned) == len(m.energy_by_segment_J), m.name
        for e_plan, e_sim in zip(planned, m.energy_by_segment_J):
            assert e_plan == pytest.approx(e_sim, rel=0.04), m.name


def test_walking_terms_come_from_the_tracking_walker(report):
    c = report.costs
    assert c.walk_speed_mps == ModelConfig().gait.speed_mps
    short, long = report.mission("walk_short"), report.mission("walk_long")
    assert report.cost_of_walking_J_per_m == pytest.approx((long.energy_by_segment_J[0] - short.energy_by_segment_J[0]) / 2.5, rel=1e-9)
    assert c.walk_run_J >= 0 and c.turn_J_per_rad > 0
    assert c.turn_in_place_rad == SimulationConfig().walk.turn_in_place_rad
    # a turn costs about what walking during its duration costs: yaw rate 0.6 rad/s at ~walking power
    assert 0.5 < c.turn_J_per_rad * 0.6 / c.walk_power_W < 2.0
    # walking is far cheaper than flying per metre (the premise of the paper)
    assert report.cost_of_walking_J_per_m < 0.2 * c.hover_power_W / c.flight_speed_mps


def test_flight_terms_come_from_the_flight_controller(report):
    c = report.costs
    assert c.flight_profile.accel_mps2 == SimulationConfig().fly.accel_mps2
    assert c.flight_profile.takeoff_height_m == c.flight_profile.approach_height_m == SimulationConfig().fly.takeoff_height_m
    assert c.flight_profile.corner_min_frac == CORNER_MIN_FRAC
    assert c.flight_profile.lateral_accel_mps2 == corner_lateral_accel_mps2(SimulationConfig().fly, ModelConfig().gravity_mps2)
    # flight power: the rotors near hover plus the hips holding the thrust moment
    assert report.hover_ideal_power_W < c.hover_power_W < 1.1 * report.hover_ideal_power_W
    # landing (settling, a 0.3 m descent at 0.3 m/s, thrust ramp-off) costs about a second of flight
    landing = report.transition_cost_J + c.landing_J
    takeoff = report.transition_cost_J + c.takeoff_J
    assert 0.7 * c.hover_power_W < landing < 1.5 * c.hover_power_W
    assert 0 < takeoff < landing
    # the rotor power depends on thrust alone: climbing at cruise speed costs far less than m g per metre
    assert 0 <= c.climb_J_per_m < 0.5 * c.mass_kg * c.gravity_mps2


def test_the_power_model_changes_what_is_integrated_never_the_motion(report, mechanical):
    for a, b in zip(report.missions, mechanical.missions):
        assert a.name == b.name and a.sim_time_s == b.sim_time_s and a.time_by_segment_s == b.time_by_segment_s
    drive = PowerModelConfig().rotor_drive.drive_efficiency
    assert mechanical.costs.hover_power_W == pytest.approx(report.costs.hover_power_W * drive, rel=0.05)
    # copper losses: walking costs many times the positive mechanical work
    assert report.costs.walk_power_W > 5 * mechanical.costs.walk_power_W
    assert mechanical.costs.power_model.kind == "mechanical" and "(mechanical power)" in mechanical.costs.source


def test_report_explains_every_number(report):
    text = format_report(report)
    for key in COST_KEYS:
        if key != "source":
            assert key in text
            assert report.explanation[key]
    for m in report.missions:
        assert f"mission {m.name}" in text
    assert "J/m" in text and "J/rad" in text


def test_committed_table_matches_a_fresh_calibration(report, tmp_path):
    committed = yaml.safe_load(DEFAULT_TABLE.read_text())
    fresh = yaml.safe_load(write_cost_table(report, tmp_path / "t.yaml").read_text())
    assert set(committed) == set(fresh)
    for key in COST_KEYS:
        if key == "source":
            continue
        if isinstance(fresh[key], dict):
            assert committed[key] == fresh[key], key
        else:
            assert committed[key] == pytest.approx(fresh[key], rel=1e-3, abs=1e-6), key
    assert committed["power_model"] == fresh["power_model"]


def test_run_calibration_writes_where_asked_and_refuses_a_non_model(tmp_path, report):
    out = tmp_path / "sub" / "costs.yaml"
    lines = []
    rep = run_calibration(ModelConfig(), out, progress=lines.append)
    assert yaml.safe_load(out.read_text())["hover_power_W"] == pytest.approx(rep.costs.hover_power_W, rel=1e-5)
    assert rep.costs == report.costs  # deterministic: the same missions, the same numbers
    assert len(lines) == len(rep.missions) and all(line.startswith("calibration mission ") for line in lines)
    with pytest.raises(ConfigError):
        calibrate_costs({"mass_kg": 4.4})


def test_turn_cost_is_per_radian_beyond_the_walked_through_angle(report):
    c = report.costs
    for name, angle in (("turn_90", math.pi / 2), ("turn_150", 5 * math.pi / 6)):
        extra = report.mission(name).energy_by_segment_J[0] - report.mission("walk_long").energy_by_segment_J[0]
        assert extra == pytest.approx(c.turn_J_per_rad * angle, rel=0.15), name
