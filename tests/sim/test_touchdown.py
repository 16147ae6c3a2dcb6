"""The walking controller's touchdown (simulation.walk.touchdown): how fast a landing foot meets the
ground, and whether the trot then holds the wet floor's pyramid with the feet's bristle contact."""

from __future__ import annotations

import numpy as np
import pytest

from mmplan.config_model import ModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.errors import ModelError
from mmplan.sim.control_walk import WalkController
from mmplan.sim.friction_gait import trot_trial
from mmplan.sim.tracking import build_rom

WET_MU = (0.25, 0.2)  # env_d's wet floor: (mu_s, mu_c)


def _configs(touchdown: str) -> tuple[ModelConfig, SimulationConfig]:
    model = ModelConfig()
    model = model.model_copy(update={"ground": model.ground.model_copy(update={"foot_contact": "bristle"})})
    sim = SimulationConfig()
    sim = sim.model_copy(update={"walk": sim.walk.model_copy(update={"touchdown": touchdown})})
    return model, sim


def _touchdown_speeds_mps(touchdown: str, speed_mps: float = 0.2, duration_s: float = 1.5) -> np.ndarray:
    """Downward speed of each foot over the control period in which it first presses on the ground
    after a swing, trotting from standing on the wet floor (RG on)."""
    model, sim = _configs(touchdown)
    ground = ((0.0, (-20.0, -20.0, 20.0, 20.0)),)
    rom = build_rom(model, sim, ground, friction=(WET_MU,))
    dt = 1.0 / sim.control_rate_Hz
    wc = WalkController(rom, sim, ground, dt)
    x, u = rom.standing_state()
    wc.reset(0.0, x, u[:12])
    wc.start_gait(0.0)
    o = rom.outputs(x, u)
    feet_z, fz = o["foot_W"][:, 2].copy(), o["grf_N"][:, 2].copy()
    airborne = np.zeros(4, dtype=bool)
    speeds = []
    for k in range(int(round(duration_s / dt))):
        q, qd, info = wc.step(k * dt, x, speed_mps, 0.0, o["grf_N"])
        x = info.period.x_next
        o = rom.outputs(x, np.concatenate([q, qd, np.zeros(4)]))
        z_new, fz_new = o["foot_W"][:, 2], o["grf_N"][:, 2]
        airborne |= ~info.stance & (fz_new <= 0.0)
        landed = airborne & (fz_new > 0.0) & (fz <= 0.0)
        speeds += list((feet_z[landed] - z_new[landed]) / dt)
        airborne &= ~landed
        feet_z, fz = z_new.copy(), fz_new.copy()
    return np.array(speeds)


def test_a_soft_touchdown_meets_the_ground_slowly():
    soft = _touchdown_speeds_mps("soft")
    hard = _touchdown_speeds_mps("clearance")
    assert len(soft) >= 12 and len(hard) >= 12  # every landing of 1.5 s of trot counted
    assert soft.max() < 0.05  # touchdown_speed_mps = 0.02 plus the body's motion
    assert hard.min() > 0.1  # the clearance touchdown: the load ramp plus the body sinking onto the foot


@pytest.mark.parametrize("speed_mps", [0.1, 0.2])
def test_with_bristles_the_soft_touchdown_holds_the_wet_floor_pyramid(speed_mps):
    """The acceptance of issue 14 item 1 on a cheap case: a trot from standing on mu_c = 0.2 with the
    RG on stays inside the mu_c pyramid (1 mN) with no stance foot over 0.02 m/s; the clearance
    touchdown does not."""
    model, sim = _configs("soft")
    soft = trot_trial(model, sim, WET_MU[1], speed_mps, 0.0)
    assert soft.violations == 0 and soft.max_slip_mps <= sim.slip_speed_mps
    assert soft.speed_mps >= 0.9 * speed_mps  # and it still walks at the commanded speed
    model, sim = _configs("clearance")
    hard = trot_trial(model, sim, WET_MU[1], speed_mps, 0.0)
    assert hard.violations > 0


@pytest.mark.parametrize("speed_mps, yaw_rate_radps", [(0.15, 0.15), (0.3, 0.3)])
def test_a_trot_from_standing_on_the_wet_floor_holds_its_pyramid_from_the_first_step(speed_mps, yaw_rate_radps):
    """Issue 14 item 1 on the start from standing: an arc trotted from standing on mu_c = 0.2 (RG on,
    bristles, soft touchdown) stays inside the mu_c pyramid (1 mN) through the first handover and
    after, with no stance foot over 0.02 m/s.  Without the balance term the body leans about the
    supporting diagonal in the first two-foot stance and the first landing leaves the pyramid."""
    model, sim = _configs("soft")
    trial = trot_trial(model, sim, WET_MU[1], speed_mps, yaw_rate_radps)
    assert trial.violations == 0 and trial.min_margin_N > 0.0 and trial.max_slip_mps <= sim.slip_speed_mps
    assert trial.speed_mps >= 0.9 * speed_mps and trial.yaw_rate_radps >= 0.9 * yaw_rate_radps
    unbalanced = sim.model_copy(update={"walk": sim.walk.model_copy(update={"balance_gain_per_s": 0.0})})
    assert trot_trial(model, unbalanced, WET_MU[1], speed_mps, yaw_rate_radps).violations > 0


def test_the_touchdown_lead_must_leave_most_of_the_swing():
    model, sim = _configs("soft")
    sim = sim.model_copy(update={"walk": sim.walk.model_copy(update={"touchdown_lead_s": 0.08})})
    ground = ((0.0, (-1.0, -1.0, 1.0, 1.0)),)
    rom = build_rom(model, sim, ground)
    with pytest.raises(ModelError, match="touchdown_lead_s = 0.08 s"):
        WalkController(rom, sim, ground, 1.0 / sim.control_rate_Hz)
