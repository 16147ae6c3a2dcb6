"""Cost calibration from the reduced-order model (costs/calibrate.py)."""

from __future__ import annotations

import math

import pytest
import yaml

from mmplan.config import CostConfig
from mmplan.config_model import ModelConfig, TrotGaitConfig
from mmplan.config_power import PowerModelConfig
from mmplan.costs.calibrate import (
    COST_KEYS,
    DEFAULT_TABLE,
    calibrate_costs,
    format_report,
    run_calibration,
    write_cost_table,
)
from mmplan.errors import ConfigError


@pytest.fixture(scope="module")
def report():
    return calibrate_costs(ModelConfig())


def test_keys_are_exactly_the_cost_config_fields(report, tmp_path):
    assert set(COST_KEYS) | {"power_model"} == set(CostConfig.model_fields)
    path = write_cost_table(report, tmp_path / "table.yaml")
    table = yaml.safe_load(path.read_text())
    assert list(table) == [*COST_KEYS, "power_model"]
    cfg = CostConfig(**table)
    assert cfg.source.startswith("calibrated from the reduced-order model: ")
    assert cfg.walk_power_W == pytest.approx(report.walk_power_W, rel=1e-5)
    assert cfg.power_model == report.power_model == CostConfig().power_model


def test_walking_numbers_come_from_a_real_trot(report):
    w = report.walk
    g = ModelConfig().gait
    assert w.speed_mps == pytest.approx(g.speed_mps, rel=0.1)
    assert report.walk_speed_mps == w.speed_mps
    assert w.distance_m == pytest.approx(w.speed_mps * (w.window_s[1] - w.window_s[0]))
    assert report.cost_of_walking_J_per_m == pytest.approx(w.cost_J_per_m, rel=1e-9)
    # positive work >= net work (negative work is lost, not recovered); both positive
    assert w.power_W > w.net_power_W > 0
    assert w.max_tilt_rad < 0.05
    # walking is far cheaper than flying per metre (the premise of the paper)
    assert report.cost_of_walking_J_per_m < 0.1 * report.hover_power_W / report.flight_speed_mps


def test_transition_energy_is_at_least_the_work_of_standing_up(report):
    m = ModelConfig()
    lift = report.to_ground.final_height_m - (-min(s[2] for s in m.skids_m))
    assert lift > 0.2
    assert report.to_ground.energy_J >= m.mass_kg * m.gravity_mps2 * lift * 0.95
    assert report.to_air.final_height_m < 0.13  # ended resting on the skids
    assert report.to_ground.final_height_m == pytest.approx(m.stand_leg_length_m, abs=0.005)
    energy = report.to_air.energy_J + report.to_ground.energy_J
    assert report.transition_cost_J == pytest.approx(energy / 2)
    assert report.transition_time_s == pytest.approx((report.to_air.duration_s + report.to_ground.duration_s) / 2)


def test_hover_power_is_momentum_theory_at_the_weight(report):
    m = ModelConfig()
    r = m.rotor
    area = math.pi * (r.diameter_m / 2) ** 2
    t = m.mass_kg * m.gravity_mps2 / 4
    ideal = 4 * t**1.5 / (r.figure_of_merit * math.sqrt(2 * r.air_density_kg_per_m3 * area))
    assert report.hover.ideal_power_W == pytest.approx(ideal)
    assert report.hover_power_W == pytest.approx(ideal, rel=0.01)
    assert report.hover_power_W >= ideal * 0.999  # correcting the tilt costs a little extra
    assert report.hover.final_tilt_rad < 1e-3 and abs(report.hover.height_error_m) < 1e-2


def test_costs_respond_to_the_model(report):
    heavy = calibrate_costs(ModelConfig(mass_kg=5.5, gait=TrotGaitConfig(speed_mps=0.25)))
    assert heavy.hover_power_W == pytest.approx(report.hover_power_W * (5.5 / 4.4) ** 1.5, rel=0.01)
    assert heavy.to_ground.energy_J > report.to_ground.energy_J
    assert heavy.walk_speed_mps == pytest.approx(0.25, rel=0.1)


def test_report_explains_every_number(report):
    text = format_report(report)
    for key in COST_KEYS:
        if key != "source":
            assert key in text
            assert report.explanation[key]
    assert "J/m" in text and "momentum" in text


def test_committed_table_matches_a_fresh_calibration(report, tmp_path):
    committed = yaml.safe_load(DEFAULT_TABLE.read_text())
    fresh = yaml.safe_load(write_cost_table(report, tmp_path / "t.yaml").read_text())
    for key in COST_KEYS:
        if key == "source":
            assert committed[key] == fresh[key]
        else:
            assert committed[key] == pytest.approx(fresh[key], rel=1e-3), key


def test_run_calibration_writes_where_asked(tmp_path):
    out = tmp_path / "sub" / "costs.yaml"
    rep = run_calibration(ModelConfig(), out)
    assert yaml.safe_load(out.read_text())["hover_power_W"] == pytest.approx(rep.hover_power_W, rel=1e-5)
    with pytest.raises(ConfigError):
        calibrate_costs({"mass_kg": 4.4})


def test_electrical_calibration_prices_the_same_motion_with_losses(report, tmp_path):
    power = PowerModelConfig(kind="electrical")
    elec = calibrate_costs(ModelConfig(), power_model=power)
    # the kind changes what is integrated, never the motion
    assert elec.walk_speed_mps == report.walk_speed_mps and elec.transition_time_s == report.transition_time_s
    assert elec.walk.net_power_W == report.walk.net_power_W
    assert elec.hover_power_W == pytest.approx(report.hover_power_W / power.rotor_drive.drive_efficiency, rel=1e-9)
    assert elec.hover.ideal_power_W == pytest.approx(report.hover.ideal_power_W / power.rotor_drive.drive_efficiency, rel=1e-12)
    # copper losses: walking and transforming cost several times the positive work
    assert elec.walk_power_W > 5 * report.walk_power_W
    assert elec.transition_power_W > 2 * report.transition_power_W
    assert elec.source.endswith(", electrical power model") and not report.source.endswith("power model")
    assert "power model: electrical" in format_report(elec)
    table = yaml.safe_load(write_cost_table(elec, tmp_path / "electrical.yaml").read_text())
    assert CostConfig(**table).power_model == power
