"""A reference trot for the ROM (closed loop, compiled with the model), and the UAV leg pose.

The real-time benchmark (``benchmarks/rom_realtime.py``) and the ROM's convergence tests run
this trot; the planner's costs come from the tracking stack instead (``costs/calibrate.py``:
the walking controller with the RG in ``sim/control_walk.py``, its transformations and the
flight controller).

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
from typing import TYPE_CHECKING

import numpy as np

from mmplan.config_model import TrotGaitConfig
from mmplan.sim.rom_params import LEG_SIDE

if TYPE_CHECKING:
    from mmplan.sim.rom import ReducedOrderModel

# swing-phase offset of each leg (FL, FR, HL, HR) as a fraction of the period
TROT_OFFSETS = (0.0, 0.5, 0.5, 0.0)
N_GAIT_PARAMS = 12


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
# the UAV configuration
# ---------------------------------------------------------------------------


def aerial_joints(rom: ReducedOrderModel, flight_leg_length_m: float) -> np.ndarray:
    """Joint coordinates (12,) of the quadrotor configuration: legs folded out, phi = +-90 deg."""
    q = np.zeros(12)
    for i in range(4):
        q[3 * i] = LEG_SIDE[i] * math.pi / 2
        q[3 * i + 2] = flight_leg_length_m
    return q
