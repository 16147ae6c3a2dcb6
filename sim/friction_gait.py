"""The RG-limited gait per friction: how fast the walker with the reference governor trots and turns
on a surface of kinetic coefficient mu_c without leaving its pyramid or slipping.

For each mu_c, trot trials on a flat surface of that friction (mu_s = mu_c / 0.9, the model's
ratio), from standing, through the tracking run's own walking controller (``WalkController``, RG on):

* the **speed** is the fastest of ``speeds`` whose straight trot *and* an arc at that speed
  turning at the heading controller's correction rate (the smallest positive of ``yaw_rates``)
  hold: every loaded gait-stance foot inside its mu_c pyramid (``simulation.cone_tolerance_N``),
  no stance foot faster than ``simulation.slip_speed_mps``, and the trial reaching 90% of the
  commanded speed and yaw rate;
* the **turn rate** the largest of ``yaw_rates`` an arc at that speed holds (walking; the
  unicycle also turns in place at it);
* the **energy per metre** that of the straight trot at that speed (joint work of the
  experiment's power model kind, over the second half of the trial, per metre walked).

A surface where no speed holds is not walkable.  ``friction_gait_table`` returns the rows;
``benchmarks/friction_gait.py`` prints them and the YAML of ``simulation.walk.friction_gait``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from mmplan.config_model import ModelConfig
from mmplan.config_power import PowerModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.sim.control_walk import WalkController
from mmplan.sim.rg import friction_cone_margin_N
from mmplan.sim.rom_params import X, ground_point_xy

TRIAL_S = 4.0  # s, each trial: the speed ramp (1 s at 0.3 m/s^2) then steady walking
HOLD_FRACTION = 0.9  # a trial must reach this fraction of the commanded speed and yaw rate
FIELD_M = 50.0  # m, half-size of the trial surface


@dataclass(frozen=True)
class Trial:
    mu_kinetic: float
    speed_cmd_mps: float
    yaw_rate_cmd_radps: float
    violations: int  # loaded gait-stance samples outside the mu_c pyramid by more than the tolerance
    min_margin_N: float
    max_slip_mps: float
    speed_mps: float  # achieved, over the second half
    yaw_rate_radps: float  # achieved, over the second half
    energy_per_m_J: float  # over the second half
    rg_active_fraction: float

    def holds(self, sim_cfg: SimulationConfig) -> bool:
        return (
            self.violations == 0
            and self.max_slip_mps <= sim_cfg.slip_speed_mps
            and self.speed_mps >= HOLD_FRACTION * self.speed_cmd_mps
            and abs(self.yaw_rate_radps) >= HOLD_FRACTION * abs(self.yaw_rate_cmd_radps)
        )


@dataclass(frozen=True)
class GaitLimit:
    mu_kinetic: float
    walkable: bool
    speed_mps: float  # 0 when not walkable
    yaw_rate_radps: float
    energy_per_m_J: float  # nan when not walkable


def trot_trial(
    model_cfg: ModelConfig, sim_cfg: SimulationConfig, mu_kinetic: float, speed_mps: float, yaw_rate_radps: float,
    duration_s: float = TRIAL_S, power_model: Optional[PowerModelConfig] = None,
) -> Trial:
    """One trial: standing on a flat surface of friction (mu_c / 0.9, mu_c), trot at the commanded
    forward speed and yaw rate (the speed ramped as the tracking run ramps it) with the RG on."""
    from mmplan.sim.tracking import build_rom

    ground = ((0.0, (-FIELD_M, -FIELD_M, FIELD_M, FIELD_M)),)
    mu_s = mu_kinetic * model_cfg.ground.mu_s / model_cfg.ground.mu_c
    rom = build_rom(model_cfg, sim_cfg, ground, power_model, friction=((mu_s, mu_kinetic),))
    cfg = sim_cfg.model_copy(update={"rg": sim_cfg.rg.model_copy(update={"enabled": True})})
    dt = 1.0 / cfg.control_rate_Hz
    n_sub = int(round(dt / rom.dt))
    x, u = rom.standing_state()
    wc = WalkController(rom, cfg, ground, dt)
    wc.reset(0.0, x, u[:12])
    wc.start_gait(0.0)
    K = int(round(duration_s / dt))
    xs = np.empty((K, X.body.stop))
    energy = np.zeros(K)
    ground_prev = ground_point_xy(rom.outputs(x, u)["foot_W"], x)
    violations, worst, slip, rg_steps = 0, np.inf, 0.0, 0
    for k in range(K):
        q, qd, info = wc.step(k * dt, x, speed_mps, yaw_rate_radps, rom.outputs(x, u)["grf_N"])
        u = np.concatenate([q, qd, np.zeros(4)])
        if info.period is not None:
            x, e = info.period.x_next, info.period.energy_J
        else:
            x, e = rom.advance_with_energy(x, u, n_sub)
        energy[k] = e[rom.energy_columns[0]]
        rg_steps += int(info.rg_active)
        o = rom.outputs(x, u)
        grf, feet = o["grf_N"], o["foot_W"]
        stance = (grf[:, 2] > cfg.contact_force_N) & info.stance
        if stance.any():
            m = friction_cone_margin_N(grf[stance], mu_kinetic)
            violations += int(np.sum(m < -cfg.cone_tolerance_N))
            worst = min(worst, float(m.min()))
            s = np.linalg.norm((ground_point_xy(feet, x) - ground_prev) / dt, axis=1)
            slip = max(slip, float(s[stance].max()))
        ground_prev = ground_point_xy(feet, x)
        xs[k] = x[X.body]
    half = K // 2
    t_half = (K - half) * dt
    path_m = float(np.sum(np.linalg.norm(np.diff(xs[half:, :2], axis=0), axis=1)))
    return Trial(
        mu_kinetic, speed_mps, yaw_rate_radps, violations, worst, slip,
        path_m / t_half, float(xs[-1, 5] - xs[half, 5]) / t_half,
        float(energy[half:].sum()) / path_m if path_m > 0 else float("nan"), rg_steps / K,
    )


def gait_limit(
    model_cfg: ModelConfig, sim_cfg: SimulationConfig, mu_kinetic: float, speeds: Sequence[float], yaw_rates: Sequence[float],
    duration_s: float = TRIAL_S, power_model: Optional[PowerModelConfig] = None,
) -> tuple[GaitLimit, list[Trial]]:
    """The RG-limited gait on one friction (module doc), with the trials that decided it."""
    trials: list[Trial] = []

    def run(v: float, w: float) -> Trial:
        t = trot_trial(model_cfg, sim_cfg, mu_kinetic, v, w, duration_s, power_model)
        trials.append(t)
        return t

    correction = min(w for w in yaw_rates if w > 0)
    for v in sorted(speeds, reverse=True):
        straight = run(v, 0.0)
        if not straight.holds(sim_cfg) or not run(v, correction).holds(sim_cfg):
            continue
        turn = correction
        for w in sorted(w for w in yaw_rates if w > correction):
            if not run(v, w).holds(sim_cfg):
                break
            turn = w
        return GaitLimit(mu_kinetic, True, v, turn, straight.energy_per_m_J), trials
    return GaitLimit(mu_kinetic, False, 0.0, 0.0, float("nan")), trials


def friction_gait_table(
    model_cfg: ModelConfig, sim_cfg: SimulationConfig, mus: Sequence[float], speeds: Sequence[float], yaw_rates: Sequence[float],
    duration_s: float = TRIAL_S, power_model: Optional[PowerModelConfig] = None,
) -> list[GaitLimit]:
    """``gait_limit`` for every mu_c of ``mus`` (module doc)."""
    return [gait_limit(model_cfg, sim_cfg, mu, speeds, yaw_rates, duration_s, power_model)[0] for mu in mus]
