"""The RG-limited gait per friction (sim.friction_gait) and the tracking trot's speed on each surface."""

from __future__ import annotations

import numpy as np
import pytest

from mmplan.config_model import ModelConfig
from mmplan.config_power import PowerModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.sim.control_walk import WalkController
from mmplan.sim.friction_gait import gait_limit
from mmplan.sim.tracking import build_rom


def test_a_good_surface_holds_the_full_trot_and_ice_holds_none():
    model, sim = ModelConfig(), SimulationConfig()
    good, trials = gait_limit(model, sim, 0.54, speeds=[0.3], yaw_rates=[0.15, 0.3], power_model=PowerModelConfig(kind="mechanical"))
    assert good.walkable and good.speed_mps == 0.3 and good.yaw_rate_radps == 0.3
    assert [t.stop for t in trials] == [False, True, False, False]  # straight, its stop, the two arcs
    assert all(t.violations == 0 and t.max_slip_mps <= sim.slip_speed_mps for t in trials)
    stop = trials[1]
    assert stop.stopped and stop.speed_mps >= 0.9 * 0.3  # it trotted at the speed, then came to a stand
    assert 2.0 < good.energy_per_m_J < 10.0  # joint work per metre of the tracking trot
    ice, trials = gait_limit(model, sim, 0.1, speeds=[0.1], yaw_rates=[0.15])
    assert not ice.walkable and ice.speed_mps == 0.0
    (straight,) = trials  # the straight trot already fails: no stop or arc is tried
    assert straight.violations > 0 or straight.max_slip_mps > sim.slip_speed_mps


def test_a_surface_that_holds_the_trot_but_not_its_stop_is_not_walkable():
    """mu_c 0.15: a straight trot at 0.1 m/s holds the pyramid, but braking from it to a stand (at
    simulation.walk.brake_mps2, as a walk segment ends) does not, so no speed is walkable there."""
    model, sim = ModelConfig(), SimulationConfig()
    lim, trials = gait_limit(model, sim, 0.15, speeds=[0.1], yaw_rates=[0.15])
    straight, stop = trials
    assert straight.holds(sim) and not straight.stop
    assert stop.stop and stop.violations > 0 and not stop.holds(sim)
    assert not lim.walkable


def test_the_tracking_trot_slows_to_the_calibrated_speed_and_turn_of_the_surface_under_its_feet():
    sim = SimulationConfig()
    ground = ((0.0, (-10.0, -10.0, 10.0, 10.0)), (0.0, (5.0, -10.0, 10.0, 10.0)))  # a wet patch for x >= 5 m
    rom = build_rom(ModelConfig(), sim, ground, friction=((0.6, 0.54), (0.19, 0.17)))
    wc = WalkController(rom, sim, ground, 1.0 / sim.control_rate_Hz)
    x, u = rom.standing_state()
    wc.reset(0.0, x, u[:12])
    # mu_c 0.54: the full trot, turning at the controller's limit
    assert wc.nominal_gait(x) == (ModelConfig().gait.speed_mps, sim.walk.yaw_rate_max_radps)
    x_wet = x.copy()
    x_wet[0] = 7.0
    wc.reset(0.0, x_wet, u[:12])
    row = sim.walk.gait_at(0.17)
    assert wc.nominal_gait(x_wet) == (row.speed_mps, row.yaw_rate_radps) == (0.2, 0.15)
    assert sim.walk.gait_at(0.16) is None and sim.walk.lowest_walkable_mu == 0.17
    assert sim.walk.gait_at(0.22).mu_kinetic == 0.2  # the row at or below a surface's mu_c


def test_friction_gait_rows_are_validated():
    from mmplan.errors import ConfigError

    with pytest.raises(ConfigError, match="mu_kinetic must be strictly ascending"):
        SimulationConfig(walk={"friction_gait": [{"mu_kinetic": 0.3, "speed_mps": 0.3, "yaw_rate_radps": 0.3, "energy_per_m_J": 3},
                                                 {"mu_kinetic": 0.2, "speed_mps": 0.2, "yaw_rate_radps": 0.1, "energy_per_m_J": 4}]})
    with pytest.raises(ConfigError, match="speed_mps"):
        SimulationConfig(walk={"friction_gait": [{"mu_kinetic": 0.3, "speed_mps": -1, "yaw_rate_radps": 0.3, "energy_per_m_J": 3}]})
    assert np.isclose(SimulationConfig().walk.friction_gait[-1].mu_kinetic, ModelConfig().ground.mu_c)


def test_the_braking_rate_is_validated():
    from mmplan.errors import ConfigError

    for bad in (0, -0.1):
        with pytest.raises(ConfigError, match="brake_mps2"):
            SimulationConfig(walk={"brake_mps2": bad})
    assert SimulationConfig().walk.brake_mps2 < SimulationConfig().walk.accel_mps2  # stops more gently than it starts
