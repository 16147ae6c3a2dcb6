"""The RG-limited gait per friction: how fast the walker with the reference governor trots and turns
on a surface of kinetic coefficient mu_c without leaving its pyramid or slipping.

For each mu_c, trot trials on a flat surface of that friction (mu_s = mu_c / 0.9, the model's
ratio), from standing, through the tracking run's own walking controller (``WalkController``, RG on):

* the **speed** is the fastest of ``speeds`` whose straight trot, a stop from it *and* an arc at
  that speed turning at the heading controller's correction rate (the smallest positive of
  ``yaw_rates``) hold: every loaded gait-stance foot inside its mu_c pyramid
  (``simulation.cone_tolerance_N``), no stance foot faster than ``simulation.slip_speed_mps``, and
  the trial reaching 90% of the commanded speed and yaw rate.  The stop (``brake_trial``) walks to a
  final target as the tracking run does (``unicycle_command`` braking at
  ``simulation.walk.brake_mps2``, the gait ended on arrival) and must come to a stand;
* the **turn rate** the largest of ``yaw_rates`` an arc at that speed holds (the tracking
  controller caps its turn while walking there at it; in place it turns at
  ``simulation.walk.yaw_rate_max_radps``);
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
from mmplan.sim.control_walk import WalkController, unicycle_command
from mmplan.sim.rg import friction_cone_margin_N
from mmplan.sim.rom_params import X, ground_point_xy

TRIAL_S = 4.0  # s, each trial: the speed ramp (1 s at 0.3 m/s^2) then steady walking
BRAKE_STEADY_S = 1.5  # s, a stop trial trots this long at its speed before it brakes
STOP_SETTLE_S = 0.3  # s, a stop trial ends this long after the robot stands still
STOPPED_MPS = 0.03  # m/s, standing on four feet and slower than this is at a stand (the state machine's test)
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
    energy_per_m_J: float  # over the second half (nan for a stop)
    rg_active_fraction: float
    stop: bool = False  # a stop trial (brake_trial): speed_mps is the fastest over a gait cycle before braking
    stopped: bool = True  # a stop trial came to a stand in its time

    def holds(self, sim_cfg: SimulationConfig) -> bool:
        return (
            self.violations == 0
            and self.max_slip_mps <= sim_cfg.slip_speed_mps
            and self.speed_mps >= HOLD_FRACTION * self.speed_cmd_mps
            and abs(self.yaw_rate_radps) >= HOLD_FRACTION * abs(self.yaw_rate_cmd_radps)
            and self.stopped
        )


@dataclass(frozen=True)
class GaitLimit:
    mu_kinetic: float
    walkable: bool
    speed_mps: float  # 0 when not walkable
    yaw_rate_radps: float
    energy_per_m_J: float  # nan when not walkable


class _Walker:
    """The walking controller and the ROM on a flat surface of one friction, with the pyramid and
    slip bookkeeping of a trial (the tracking run's, on the gait-stance feet)."""

    def __init__(self, model_cfg: ModelConfig, sim_cfg: SimulationConfig, mu_kinetic: float, power_model: Optional[PowerModelConfig]):
        from mmplan.sim.tracking import build_rom

        ground = ((0.0, (-FIELD_M, -FIELD_M, FIELD_M, FIELD_M)),)
        mu_s = mu_kinetic * model_cfg.ground.mu_s / model_cfg.ground.mu_c
        self.rom = rom = build_rom(model_cfg, sim_cfg, ground, power_model, friction=((mu_s, mu_kinetic),))
        self.cfg = sim_cfg.model_copy(update={"rg": sim_cfg.rg.model_copy(update={"enabled": True})})
        self.mu_kinetic = mu_kinetic
        self.dt = 1.0 / self.cfg.control_rate_Hz
        self.n_sub = int(round(self.dt / rom.dt))
        self.x, self.u = rom.standing_state()
        self.wc = WalkController(rom, self.cfg, ground, self.dt)
        self.wc.reset(0.0, self.x, self.u[:12])
        self.wc.start_gait(0.0)
        self.ground_prev = ground_point_xy(rom.outputs(self.x, self.u)["foot_W"], self.x)
        self.violations, self.worst, self.slip, self.rg_steps, self.k = 0, np.inf, 0.0, 0, 0

    def step(self, v_mps: float, w_radps: float) -> float:
        """One control period at the commanded speed and yaw rate; returns its energy (J)."""
        rom, cfg, dt = self.rom, self.cfg, self.dt
        q, qd, info = self.wc.step(self.k * dt, self.x, v_mps, w_radps, rom.outputs(self.x, self.u)["grf_N"])
        self.u = np.concatenate([q, qd, np.zeros(4)])
        if info.period is not None:
            self.x, e = info.period.x_next, info.period.energy_J
        else:
            self.x, e = rom.advance_with_energy(self.x, self.u, self.n_sub)
        self.rg_steps += int(info.rg_active)
        o = rom.outputs(self.x, self.u)
        grf, feet = o["grf_N"], o["foot_W"]
        stance = (grf[:, 2] > cfg.contact_force_N) & info.stance
        if stance.any():
            m = friction_cone_margin_N(grf[stance], self.mu_kinetic)
            self.violations += int(np.sum(m < -cfg.cone_tolerance_N))
            self.worst = min(self.worst, float(m.min()))
            s = np.linalg.norm((ground_point_xy(feet, self.x) - self.ground_prev) / dt, axis=1)
            self.slip = max(self.slip, float(s[stance].max()))
        self.ground_prev = ground_point_xy(feet, self.x)
        self.k += 1
        return float(e[rom.energy_columns[0]])


def trot_trial(
    model_cfg: ModelConfig, sim_cfg: SimulationConfig, mu_kinetic: float, speed_mps: float, yaw_rate_radps: float,
    duration_s: float = TRIAL_S, power_model: Optional[PowerModelConfig] = None,
) -> Trial:
    """One trial: standing on a flat surface of friction (mu_c / 0.9, mu_c), trot at the commanded
    forward speed and yaw rate (the speed ramped as the tracking run ramps it) with the RG on."""
    w = _Walker(model_cfg, sim_cfg, mu_kinetic, power_model)
    K = int(round(duration_s / w.dt))
    xs = np.empty((K, X.body.stop))
    energy = np.zeros(K)
    for k in range(K):
        energy[k] = w.step(speed_mps, yaw_rate_radps)
        xs[k] = w.x[X.body]
    half = K // 2
    t_half = (K - half) * w.dt
    path_m = float(np.sum(np.linalg.norm(np.diff(xs[half:, :2], axis=0), axis=1)))
    return Trial(
        mu_kinetic, speed_mps, yaw_rate_radps, w.violations, w.worst, w.slip,
        path_m / t_half, float(xs[-1, 5] - xs[half, 5]) / t_half,
        float(energy[half:].sum()) / path_m if path_m > 0 else float("nan"), w.rg_steps / K,
    )


def brake_trial(
    model_cfg: ModelConfig, sim_cfg: SimulationConfig, mu_kinetic: float, speed_mps: float, power_model: Optional[PowerModelConfig] = None,
) -> Trial:
    """A stop: from standing, trot straight at ``speed_mps`` toward a final target placed so that it
    trots ``BRAKE_STEADY_S`` at that speed before braking; the command is the tracking run's for a
    walk segment's last waypoint (``unicycle_command``, braking at ``simulation.walk.brake_mps2``,
    the goal's tolerance), and on arrival the gait is ended.  The trial lasts until the robot has
    stood still for ``STOP_SETTLE_S`` (or the time a stop should take, twice over)."""
    w = _Walker(model_cfg, sim_cfg, mu_kinetic, power_model)
    wc_cfg, cfg = w.cfg.walk, w.cfg
    tol_m = cfg.walk_stop_tolerance_m  # the state machine's for the last waypoint
    ramp_s, brake_s = speed_mps / wc_cfg.accel_mps2, speed_mps / wc_cfg.brake_mps2
    target = np.array([0.5 * speed_mps * ramp_s + speed_mps * BRAKE_STEADY_S + 0.5 * speed_mps * brake_s + 0.5 * tol_m, 0.0])
    K = int(round(2.0 * (ramp_s + BRAKE_STEADY_S + brake_s + 1.0) / w.dt))
    cycle = int(round(wc_cfg.gait_period_s / w.dt))
    xy = np.empty((K, 2))
    still, braking_from, stopped = 0, K, False
    for k in range(K):
        cmd = unicycle_command(
            w.x[0:2], float(w.x[5]), target, speed_mps, wc_cfg.yaw_rate_max_radps, wc_cfg.heading_kp, wc_cfg.turn_in_place_rad,
            tol_m, stop_at_target=True, decel_mps2=wc_cfg.brake_mps2,
        )
        if cmd.v_mps < HOLD_FRACTION * speed_mps:  # (the heading's wobble trims cos(err) by far less)
            braking_from = min(braking_from, k)
        if cmd.reached:
            w.wc.request_stop()
        w.step(cmd.v_mps, cmd.yaw_rate_radps)
        xy[k] = w.x[0:2]
        still = still + 1 if (w.wc.standing and float(np.linalg.norm(w.x[6:8])) < STOPPED_MPS) else 0
        if still * w.dt >= STOP_SETTLE_S:
            stopped = True
            break
    n = min(k + 1, braking_from)
    # the fastest it trotted before braking, over a gait cycle (the trot's speed ripples within one)
    reached = max((float(np.linalg.norm(xy[j + cycle] - xy[j])) / (cycle * w.dt) for j in range(n - cycle)), default=0.0)
    return Trial(mu_kinetic, speed_mps, 0.0, w.violations, w.worst, w.slip, reached, 0.0, float("nan"), w.rg_steps / (k + 1), stop=True, stopped=stopped)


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

    def stop(v: float) -> Trial:
        t = brake_trial(model_cfg, sim_cfg, mu_kinetic, v, power_model)
        trials.append(t)
        return t

    correction = min(w for w in yaw_rates if w > 0)
    for v in sorted(speeds, reverse=True):
        straight = run(v, 0.0)
        if not straight.holds(sim_cfg) or not stop(v).holds(sim_cfg) or not run(v, correction).holds(sim_cfg):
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
