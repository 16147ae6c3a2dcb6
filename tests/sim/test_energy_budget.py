"""The energy budget: planned energy per segment, the flight controller's profile, and the band."""

import numpy as np
import pytest

from mmplan.config import CostConfig
from mmplan.config_model import ModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.costs.energy import EnergyModel, path_energy
from mmplan.errors import ConfigError
from mmplan.modes import Mode
from mmplan.sim.energy_budget import budget_summary, controller_flight_time_s, energy_budget
from mmplan.sim.state_machine import waypoints_from_records, segments_of

COM_M = 0.1
DT = 0.002
WALK_MPS, FLY_MPS = ModelConfig().gait.speed_mps, ModelConfig().flight_speed_mps  # the controllers' speeds


def _plan():
    wps = [
        ([0.0, 0.0, 0.0], "walk"), ([2.0, 0.0, 0.0], "walk"), ([3.0, 0.0, 1.0], "fly"),
        ([6.0, 0.0, 1.0], "fly"), ([7.0, 0.0, 1.0], "walk"), ([8.0, 1.0, 1.0], "walk"),
    ]
    return waypoints_from_records([{"position": p, "yaw": 0.0, "mode": m} for p, m in wps])


def test_planned_segments_add_up_to_the_planners_energy():
    wps = _plan()
    model = EnergyModel.from_config(CostConfig())
    cost_model = model.to_dict()
    segs = segments_of(wps)
    budget = energy_budget(segs, cost_model, SimulationConfig(), WALK_MPS, FLY_MPS, COM_M, 0.3, [0.0] * 3, [0.0] * 3, [0.0] * 3, DT)
    pos = np.array([w.position for w in wps])
    modes = np.array([w.mode.index for w in wps])
    assert sum(s.planned_J for s in budget) == pytest.approx(path_energy(model, pos, modes).total_J, rel=1e-12)
    assert [s.transitions for s in budget] == [0, 2, 0]


def test_profile_is_the_planners_time_when_the_controller_can_fly_that_way():
    wps = _plan()
    fly = segments_of(wps)[1]
    length = sum(np.linalg.norm(b - a) for a, b in zip(fly.points[:-1], fly.points[1:]))
    settle = 0.3
    ideal = SimulationConfig(fly={"accel_mps2": 1e4, "takeoff_height_m": 0.0})
    # no climb-out or approach, (near) instant ramps: only the corner slow-downs and the thrust ramp remain
    t_ideal = controller_flight_time_s(fly, COM_M, ideal, 1.0, settle, DT, 9.81)
    assert t_ideal == pytest.approx(length / 1.0 + settle, abs=0.02)
    t_default = controller_flight_time_s(fly, COM_M, SimulationConfig(), FLY_MPS, settle, DT, 9.81)
    cfg = SimulationConfig().fly
    # the default adds at least the climb-out, the approach and the descent at descent speed
    assert t_default > length / FLY_MPS + 2 * cfg.takeoff_height_m / FLY_MPS + cfg.takeoff_height_m / cfg.descent_speed_mps


def test_band_and_ratios():
    wps = _plan()
    cost_model = EnergyModel.from_config(CostConfig()).to_dict()
    segs = segments_of(wps)
    cfg = SimulationConfig()
    first = energy_budget(segs, cost_model, cfg, WALK_MPS, FLY_MPS, COM_M, 0.3, [0.0] * 3, [0.0] * 3, [0.0] * 3, DT)
    profile = [s.profile_J for s in first]
    inside = budget_summary(energy_budget(segs, cost_model, cfg, WALK_MPS, FLY_MPS, COM_M, 0.3, [1.1 * e for e in profile], [1.0] * 3, [1.0] * 3, DT), 0.15)
    assert inside["simulated_over_profile"] == pytest.approx(1.1) and inside["within_band"]
    assert inside["profile_over_planned"] > 1.0  # the controller's flight takes longer than d / v_f
    lo, hi = inside["band_simulated_over_planned"]
    assert lo < inside["simulated_over_planned"] < hi
    outside = budget_summary(energy_budget(segs, cost_model, cfg, WALK_MPS, FLY_MPS, COM_M, 0.3, [1.2 * e for e in profile], [1.0] * 3, [1.0] * 3, DT), 0.15)
    assert not outside["within_band"]
    assert segs[1].mode is Mode.FLY


def test_cost_model_without_the_needed_keys_is_refused():
    with pytest.raises(ConfigError, match="hover_power_W"):
        energy_budget(segments_of(_plan()), {"walk_J_per_m": 1.0}, SimulationConfig(), WALK_MPS, FLY_MPS, COM_M, 0.3, [], [], [], DT)


@pytest.mark.slow
def test_env_a_simulates_within_5_percent_of_its_plan(tmp_path):
    """The acceptance of issue 10 on env A: the calibrated plan is a prediction the simulation confirms."""
    from mmplan.config import load_experiment
    from mmplan.planner import plan
    from mmplan.sim.tracking import simulate_experiment
    from tests.conftest import CONFIGS

    e = load_experiment(CONFIGS / "env_a.yaml")
    result = plan(e)
    rep = simulate_experiment(e, result, tmp_path, progress=False, figures=False)
    assert rep.reached and rep.power_model == "electrical"
    assert rep.energy_ratio == pytest.approx(1.0, abs=0.05)
    for s in rep.energy_budget["segments"]:
        assert s["simulated_J"] == pytest.approx(s["planned_J"], rel=0.10), s
    walk = rep.energy_budget["walk_J_per_m"]
    assert walk["planned"] == pytest.approx(walk["simulated"], rel=0.05)
    assert sum(s["planned_J"] for s in rep.energy_budget["segments"]) == pytest.approx(result.energy_J, rel=1e-12)
