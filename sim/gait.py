"""Reference gaits for the ROM: trot (closed loop, compiled), transformations, hover.

These are the gaits the cost calibration (``costs/calibrate.py``) and the
real-time benchmark run; the walking controller the tracking stack uses lives
elsewhere (``sim/control*.py``).

Trot (body-frame references, PD through leg lengths, compiled with the model)
---------------------------------------------------------------------------
Diagonal pairs (FL, HR) and (FR, HL) swing half a period ``T`` apart; a swing
lasts ``(1 - duty) T``.  The desired speed ``v(t)`` is 0 for ``settle_s``, then
ramps linearly to ``speed_mps`` over ``ramp_s``.  In the *body* frame a stance
foot sweeps backward from ``hip_x + a`` to ``hip_x - a``, ``a = v duty T / 2``, at
``-v`` (so a foot that holds on the ground pushes the body forward at ``v``); a
swing foot returns along a cubic Hermite curve whose end velocities are
``-v`` (no slip at touch-down) and lifts by ``16 h s^2 (1 - s)^2``.  Feet are
commanded flat in the body frame (``hip_z - body_height``), so whenever four
feet are down the stiff ground levels the body and holds its height; with
diagonal support the body can only roll about the support line, and the
two-foot phases ((1 - duty) T = 0.16 s by default) are short against the
falling time sqrt(h/g) = 0.19 s.  An optional PD through the leg lengths moves
every foot's vertical reference by

    dz_i = -(kp_z e_z + kd_z zdot) - (kp_att roll + kd_att rolldot) y_i + (kp_att pitch + kd_att pitchdot) x_i

(planar in the hip coordinates, so four stance feet never fight each other;
the defaults are 0 because the ground already does this job).  Joint
references come from the leg inverse kinematics; their rates are the exact
derivative of the references along the motion (time and body-position
dependence; the rate terms' own derivative, which needs accelerations, is
left out).  The controller runs every ``control_period_s`` inside the
compiled rollout (``rom.trot_rollout``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mmplan.config_model import HoverConfig, TransitionConfig, TrotGaitConfig
from mmplan.errors import ModelError
from mmplan.sim.rom_params import LEG_SIDE, NU

if TYPE_CHECKING:
    from mmplan.sim.rom import ReducedOrderModel

# swing-phase offset of each leg (FL, FR, HL, HR) as a fraction of the period
TROT_OFFSETS = (0.0, 0.5, 0.5, 0.0)
N_GAIT_PARAMS = 12


@dataclass(frozen=True)
class Schedule:
    """Control times ``t_s`` (K,), inputs ``U`` (K, 28), control period ``period_s``."""

    t_s: np.ndarray
    U: np.ndarray
    period_s: float

    def steps_per_input(self, dt_s: float) -> int:
        n = self.period_s / dt_s
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise ModelError(f"control period {self.period_s} s is not a whole number of integration steps of {dt_s} s")
        return int(round(n))


def pack_gait(g: TrotGaitConfig, stand_sink_m: float) -> np.ndarray:
    """Run-time parameter vector of the compiled trot controller."""
    return np.array(
        [g.speed_mps, g.period_s, g.duty_factor, g.step_height_m, g.body_height_m, g.settle_s, g.ramp_s,
         g.kp_z, g.kd_z, g.kp_att, g.kd_att, stand_sink_m],
        dtype=float,
    )


def trot_controller_sx(ca, t, x, G, hips, lmin, lmax):
    """Symbolic trot law u(t, x) (28,) for the model's hips (list of 3-vectors)."""
    v_max, T, beta, h_step, h_body, settle, ramp, kp_z, kd_z, kp_att, kd_att, sink = (G[k] for k in range(12))
    def refs(tt, xx):
        """body-frame foot references (list of 4 SX 3-vectors) at time tt, state xx"""
        tau_ = ca.fmax(tt - settle, 0)
        v_ = ca.if_else(tau_ < ramp, v_max * tau_ / ca.fmax(ramp, 1e-12), v_max)
        a = v_ * beta * T / 2
        t_sw = (1 - beta) * T
        zc = -(kp_z * (xx[2] - (h_body - sink)) + kd_z * xx[8])
        feet = []
        for i, off in enumerate(TROT_OFFSETS):
            rel = tt - settle - off * T
            ph = rel - T * ca.floor(rel / T)  # time into the cycle, swing first
            started = rel >= 0
            swing = ca.logic_and(started, ph < t_sw)
            s = ca.fmin(ca.fmax(ph / t_sw, 0), 1)
            # Hermite from -a to +a with end slopes -v t_sw (per unit s)
            m_end = -v_ * t_sw
            h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
            x_sw = h00 * (-a) + h10 * m_end + h01 * a + h11 * m_end
            s_st = ca.fmin(ca.fmax((ph - t_sw) / (beta * T), 0), 1)
            x_st = a - 2 * a * s_st
            x_st = ca.if_else(started, x_st, 0)
            dx = ca.if_else(swing, x_sw, x_st)
            lift = ca.if_else(swing, h_step * 16 * s**2 * (1 - s) ** 2, 0)
            hx, hy = hips[i][0], hips[i][1]
            dz = zc - (kp_att * xx[3] + kd_att * xx[9]) * hy + (kp_att * xx[4] + kd_att * xx[10]) * hx
            feet.append(ca.vertcat(hx + dx, hy, hips[i][2] - h_body + lift + dz))
        return feet

    def ik(feet):
        q = []
        for i, f in enumerate(feet):
            d = f - hips[i]
            ell = ca.fmin(ca.fmax(ca.norm_2(d), lmin), lmax)
            psi = ca.atan2(-d[0], ca.sqrt(d[1] ** 2 + d[2] ** 2))
            phi = ca.atan2(d[1], -d[2])
            q += [phi, psi, ell]
        return ca.vertcat(*q)

    q = ik(refs(t, x))
    # rate along the motion: d/dt at fixed x plus position dependence times velocity
    dq_dt = ca.jacobian(q, t)
    dq_dx = ca.jacobian(q, x[0:6])
    qd = dq_dt + dq_dx @ x[6:12]
    return ca.vertcat(q, qd, ca.SX.zeros(4))


# ---------------------------------------------------------------------------
# transformations
# ---------------------------------------------------------------------------


def _smooth(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return 3 * s**2 - 2 * s**3


def _joint_path(rom: ReducedOrderModel, c: TransitionConfig, t: np.ndarray, stand_l: float, to_air: bool) -> np.ndarray:
    """Joint references (K, 12) of a transformation (legs straight, psi = 0).

    Legged -> aerial: l stand -> crouch (crouch_s), phi 0 -> +-90 deg
    (reorient_s), l crouch -> flight (extend_s), with ``settle_s`` holds at
    both ends.  Aerial -> legged runs the same path backwards in time.
    """
    total = 2 * c.settle_s + c.crouch_s + c.reorient_s + c.extend_s
    tt = t if to_air else total - t
    a = tt - c.settle_s
    s_crouch = _smooth(a / c.crouch_s)
    s_turn = _smooth((a - c.crouch_s) / c.reorient_s)
    s_ext = _smooth((a - c.crouch_s - c.reorient_s) / c.extend_s)
    ell = stand_l + (c.crouch_leg_length_m - stand_l) * s_crouch + (c.flight_leg_length_m - c.crouch_leg_length_m) * s_ext
    q = np.zeros((t.size, 12))
    for i in range(4):
        q[:, 3 * i] = LEG_SIDE[i] * (math.pi / 2) * s_turn
        q[:, 3 * i + 1] = 0.0
        q[:, 3 * i + 2] = ell
    return q


def transition_duration_s(c: TransitionConfig) -> float:
    """Length of one transformation sequence (s)."""
    return 2 * c.settle_s + c.crouch_s + c.reorient_s + c.extend_s


def transition_schedule(rom: ReducedOrderModel, c: TransitionConfig, to_air: bool) -> Schedule:
    """Inputs of the legged->aerial (``to_air``) or aerial->legged sequence; no thrust."""
    n = int(round(transition_duration_s(c) / c.control_period_s))
    t = np.arange(n) * c.control_period_s
    stand_l = rom.standing_state()[1][2]
    eps = 1e-5
    tm = t + 0.5 * c.control_period_s
    q = _joint_path(rom, c, tm, stand_l, to_air)
    qd = (_joint_path(rom, c, tm + eps, stand_l, to_air) - _joint_path(rom, c, tm - eps, stand_l, to_air)) / (2 * eps)
    U = np.zeros((n, NU))
    U[:, :12] = q
    U[:, 12:24] = qd
    return Schedule(t_s=t, U=U, period_s=c.control_period_s)


def resting_on_skids_state(rom: ReducedOrderModel) -> np.ndarray:
    """Body resting on its landing skids (static skid compression), at rest."""
    z0 = rom.surface_height(0.0, 0.0)
    skid_z = min(s[2] for s in rom.cfg.skids_m)
    pen = rom.mass_kg * rom.gravity_mps2 / (4 * rom.cfg.ground.k_p_N_per_m)
    x = np.zeros(12)
    x[2] = z0 - skid_z - pen
    return x


# ---------------------------------------------------------------------------
# hover
# ---------------------------------------------------------------------------


def aerial_joints(rom: ReducedOrderModel, flight_leg_length_m: float) -> np.ndarray:
    """Joint coordinates (12,) of the quadrotor configuration: legs folded out, phi = +-90 deg."""
    q = np.zeros(12)
    for i in range(4):
        q[3 * i] = LEG_SIDE[i] * math.pi / 2
        q[3 * i + 2] = flight_leg_length_m
    return q


def hover_thrusts_N(rom: ReducedOrderModel, h: HoverConfig, x: np.ndarray, z_ref_m: float, thrusters_body: np.ndarray) -> np.ndarray:
    """PD hover law: collective thrust from altitude, differential thrust from attitude.

    Desired body-frame wrench ``[F_z, tau_x, tau_y, tau_z]`` = ``m (g + kp_z e_z - kd_z zdot) / (cos r cos p)``
    and ``I (-kp_att theta - kd_att thetadot)``; mapped to the four rotor thrusts
    through the allocation matrix of the thruster positions (x_i, y_i) and the
    reaction-torque ratio (yaw), solved in least squares.
    """
    m, g = rom.mass_kg, rom.gravity_mps2
    roll, pitch = x[3], x[4]
    tilt = max(math.cos(roll) * math.cos(pitch), 0.3)
    fz = m * (g + h.kp_z * (z_ref_m - x[2]) - h.kd_z * x[8]) / tilt
    inertia = np.diag(rom.inertia)
    tau = inertia * (-h.kp_att * x[3:6] - h.kd_att * x[9:12])
    k_tau = rom.cfg.rotor.torque_per_thrust_m
    spin = np.asarray(rom.cfg.rotor.spin, dtype=float)
    A = np.vstack([np.ones(4), thrusters_body[:, 1], -thrusters_body[:, 0], -spin * k_tau])
    thrust = np.linalg.lstsq(A, np.array([fz, tau[0], tau[1], tau[2]]), rcond=None)[0]
    return np.clip(thrust, 0.0, rom.cfg.rotor.max_thrust_N)
