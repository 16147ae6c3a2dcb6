"""The control period compiled: lookahead of the walking controller, flight law, blocks of periods.

At 500 Hz a Python control loop spends its time crossing into CasADi and in
numpy on 3-vectors, not in the model.  This module builds, as generated C
cached like the ROM's library (``sim.rom``: same cache folder, keyed by the
source of everything that goes in, the ROM's own key and the number of
integration steps per control period), the functions the tracking loop
calls once per control period -- or once per block of ``BLOCK`` periods
where the phase's logic allows:

``ctl_walk``   one walking period for a candidate applied planar pose: inverse
               kinematics of the four foot references (``q_k``, ``q̇_k`` as the
               difference over the period), the ROM over the period, and the
               friction pyramid (``sim.rg.pyramid_faces``) of every foot's
               force at its end -- the RG's constraint ``h`` and, when the
               governor passes the nominal reference, the step itself;
``ctl_walk_j`` ``dh/dpose`` of the same by automatic differentiation (the RG's
               Jacobian; it used to be forward differences, 3 more periods);
``ctl_fly``    one period of the flight controller (``FlightController``);
``ctl_fly_block``   ``BLOCK`` flight periods along a precomputed reference;
``ctl_open_block``  ``BLOCK`` periods of a given input schedule (the
               transformations: joint routines in fixed time).

Every period function also returns the period's energies (J, the five columns
of ``sim.rom_params.E``: joint positive work, joint net work, rotor shaft,
joint electrical, rotor electrical) and the ``Sample`` vector of the outputs at
its end (``SAMPLE``).  Without gcc (or with
``MMPLAN_ROM_NO_COMPILE=1``) the same functions run in CasADi's VM.
"""

from __future__ import annotations

import inspect
import hashlib
import math
import os
import threading
import numpy as np

from mmplan.sim import rg as rg_module
from mmplan.sim.rom_codegen import CompileUnit, cache_dir, cflags, compile_units, pending_unit, source_key, symbolic_functions
from mmplan.sim.rom_params import NU, NX, P, U, friction_base, layout, leg

BLOCK = 250  # control periods per block call (0.5 s at 500 Hz)
MAX_GAIT_ROWS = 8  # rows of simulation.walk.friction_gait the compiled walking block carries (the config allows no more)


class _Slices:
    """Named slices of the per-period sample vector (outputs of the ROM at the period's end)."""

    foot_W: slice = slice(0, 12)  # (4, 3) foot by foot: foot positions, world
    grf_N: slice = slice(12, 24)  # (4, 3): ground force on each foot, world
    skid_grf_N: slice = slice(24, 36)  # (4, 3): ground force on each landing skid
    thrust_N: slice = slice(36, 40)  # (4,): applied (clamped) rotor thrusts
    power_W: slice = slice(40, 45)  # (5,): the ROM's power vector, rows sim.rom_params.E
    size: int = 45


SAMPLE = _Slices


class _FlightSlices:
    """Named entries of the flight controller's parameter vector and of one reference sample."""

    kp_pos: int = 0
    kd_pos: int = 1
    a_max: int = 2  # m/s^2, horizontal acceleration limit g·tan(max_tilt)
    kp_att: int = 3
    kd_att: int = 4
    kp_yaw: int = 5
    kd_yaw: int = 6
    t_max: int = 7
    mass: int = 8
    g: int = 9
    inertia: slice = slice(10, 13)
    a_inv: slice = slice(13, 29)  # (4, 4) allocation inverse, column-major
    q_uav: slice = slice(29, 41)
    size: int = 41
    # reference sample
    ref_p: slice = slice(0, 3)
    ref_v: slice = slice(3, 6)
    ref_a: slice = slice(6, 9)
    ref_yaw: int = 9
    ref_scale: int = 10  # thrust scale (ramp-off after touchdown)
    ref_size: int = 11


FLY = _FlightSlices


class _WalkStateSlices:
    """Named slices of the walking controller's state vector (``WalkController.pack_state``)."""

    stance: slice = slice(0, 4)  # 1.0 for a stance leg
    anchor: slice = slice(4, 16)  # stance foot points, world, foot by foot
    liftoff: slice = slice(16, 28)  # where each swing started
    touchdown: slice = slice(28, 40)  # swing targets
    swing_t0: slice = slice(40, 44)  # s, start of each swing
    pen: slice = slice(44, 48)  # m, per-leg spring compression of the load ramp
    q: slice = slice(48, 60)  # applied joint references
    p_des: slice = slice(60, 63)  # desired body position
    pose: slice = slice(63, 66)  # applied planar pose (x, y, yaw)
    v_w: slice = slice(66, 69)  # applied (RG) sweep rate
    yaw_des: int = 69
    v_des: slice = slice(70, 72)  # desired planar velocity, world
    v_cmd: int = 72  # ramped forward speed command
    landing: slice = slice(73, 77)  # 1.0 for a leg landing ("soft" touchdown)
    load_rate: slice = slice(77, 81)  # m/s, each leg's load rate
    unload_rate: slice = slice(81, 85)  # m/s, the shedding rate ("soft" touchdown)
    size: int = 85


class _WalkParamSlices:
    """Named entries of the walking block's constant parameters (``WalkController.block_params``)."""

    gait_t0: int = 0
    period: int = 1
    t_swing: int = 2
    t_stance: int = 3
    ramp_s: int = 4  # load ramp duration
    mg_over_kp: int = 5  # m, compression of one foot carrying the whole weight
    dt: int = 6
    accel: int = 7  # m/s^2, speed ramp
    h_stand: int = 8
    step_h: int = 9
    raibert: int = 10
    mu_rg: int = 11  # > 0: the RG's pyramid coefficient for every foot (simulation.rg.mu x mu_safety); 0: each foot's surface's
    contact_N: int = 12
    rg_on: int = 13
    target: slice = slice(14, 16)  # xy of the target waypoint
    final: int = 16  # 1.0: stop at this target
    tol: int = 17
    speed: int = 18
    w_max: int = 19
    heading_kp: int = 20
    turn_in_place: int = 21
    mu_safety: int = 22  # simulation.rg.mu_safety: with mu_rg = 0, the RG keeps |f_t| <= mu_safety mu_c(surface) f_z
    # simulation.walk.friction_gait (WalkController.nominal_gait): rows' mu_kinetic and speed_mps, their count
    gait_mu: slice = slice(23, 23 + MAX_GAIT_ROWS)
    gait_speed: slice = slice(23 + MAX_GAIT_ROWS, 23 + 2 * MAX_GAIT_ROWS)
    gait_rows: int = 23 + 2 * MAX_GAIT_ROWS
    soft: int = 24 + 2 * MAX_GAIT_ROWS  # 1.0: simulation.walk.touchdown "soft"
    lead_s: int = 25 + 2 * MAX_GAIT_ROWS  # s, the swing's motion ends this early (0 for "clearance")
    clearance: int = 26 + 2 * MAX_GAIT_ROWS  # m, the swing ends this far above the surface
    td_speed: int = 27 + 2 * MAX_GAIT_ROWS  # m/s, simulation.walk.touchdown_speed_mps
    balance: int = 28 + 2 * MAX_GAIT_ROWS  # 1/s, simulation.walk.balance_gain_per_s (0 for "clearance")
    brake: int = 29 + 2 * MAX_GAIT_ROWS  # m/s^2, simulation.walk.brake_mps2: the deceleration to a final target
    gait_yaw: slice = slice(30 + 2 * MAX_GAIT_ROWS, 30 + 3 * MAX_GAIT_ROWS)  # the rows' yaw_rate_radps
    size: int = 30 + 3 * MAX_GAIT_ROWS


WALK = _WalkStateSlices
WP = _WalkParamSlices
WALK_BLOCK = 50  # walking periods per block call (0.1 s): an RG step ends a block early, so keep it short
N_Z_WALK = NX + WALK.size + 4  # carried by the walking block: x, controller state, f_z of each foot
N_WALK_IN = 12 + 1 + 12 + 1 + 2  # foot targets (world, foot by foot), z_des, q_prev, dt, mu_rg, mu_safety (WP's)


def _wrap_sx(ca, a):
    """Angle wrapped to [-π, π), as ``sim.frames.wrap_angle``."""
    return a - 2 * math.pi * ca.floor((a + math.pi) / (2 * math.pi))


def walk_joints_sx(ca, pose, targets_W, z_des, q_prev, dt, hips, lmin, lmax):
    """(q_k, q̇_k) of all legs for the applied planar pose (x, y, yaw): every foot reference
    (world) expressed in the frame at (x, y, z_des, yaw), inverse kinematics as
    ``ReducedOrderModel.joints_from_foot_body``, phi and psi unwrapped next to ``q_prev``."""
    c, s = ca.cos(pose[2]), ca.sin(pose[2])
    q = []
    for i in range(4):
        w = targets_W[3 * i : 3 * i + 3] - ca.vertcat(pose[0], pose[1], z_des)
        fb = ca.vertcat(c * w[0] + s * w[1], -s * w[0] + c * w[1], w[2])  # R_z(yaw)^T w
        d = fb - hips[i]
        ell = ca.fmin(ca.fmax(ca.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2), lmin), lmax)
        psi = ca.atan2(-d[0], ca.sqrt(d[1] ** 2 + d[2] ** 2))
        phi = ca.atan2(d[1], -d[2])
        phi = q_prev[3 * i] + _wrap_sx(ca, phi - q_prev[3 * i])
        psi = q_prev[3 * i + 1] + _wrap_sx(ca, psi - q_prev[3 * i + 1])
        q += [phi, psi, ell]
    q = ca.vertcat(*q)
    return q, (q - q_prev) / dt


def fly_thrusts_sx(ca, x, ref, F):
    """Rotor thrusts (4,) of the cascaded flight controller (see ``sim.control_fly``)."""
    p, th, v, thd = x[0:3], x[3:6], x[6:9], x[9:12]
    g = F[FLY.g]
    a = ref[FLY.ref_a] + F[FLY.kp_pos] * (ref[FLY.ref_p] - p) + F[FLY.kd_pos] * (ref[FLY.ref_v] - v)
    n = ca.sqrt(a[0] ** 2 + a[1] ** 2)
    k = ca.if_else(n > F[FLY.a_max], F[FLY.a_max] / n, 1)
    a = ca.vertcat(a[0] * k, a[1] * k, ca.fmax(a[2], -0.7 * g))
    f_W = F[FLY.mass] * (a + ca.vertcat(0, 0, g))
    z_b = f_W / ca.norm_2(f_W)
    # roll and pitch in the frame of the current heading: a yaw lagging its reference must not turn the tilt
    x_c = ca.vertcat(ca.cos(th[2]), ca.sin(th[2]), 0)
    y_b = ca.cross(z_b, x_c)
    y_b = y_b / ca.norm_2(y_b)
    x_b = ca.cross(y_b, z_b)
    roll_d = ca.atan2(y_b[2], z_b[2])
    pitch_d = -ca.asin(ca.fmin(ca.fmax(x_b[2], -1), 1))
    yaw_d = ref[FLY.ref_yaw]
    cr, sr, cp, sp, cy, sy = ca.cos(th[0]), ca.sin(th[0]), ca.cos(th[1]), ca.sin(th[1]), ca.cos(th[2]), ca.sin(th[2])
    body_z = ca.vertcat(cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr)  # R_WB(θ)[:, 2]
    force = ca.dot(f_W, body_z) * ref[FLY.ref_scale]
    e = ca.vertcat(roll_d - th[0], pitch_d - th[1], _wrap_sx(ca, yaw_d - th[2]))
    kp = ca.vertcat(F[FLY.kp_att], F[FLY.kp_att], F[FLY.kp_yaw])
    kd = ca.vertcat(F[FLY.kd_att], F[FLY.kd_att], F[FLY.kd_yaw])
    tau = F[FLY.inertia] * (kp * e - kd * thd)
    T = ca.reshape(F[FLY.a_inv], 4, 4) @ ca.vertcat(force, tau)
    return ca.fmin(ca.fmax(T, 0), F[FLY.t_max])


def _surface_z_sx(ca, Pv, n_surf, px, py, z_hint):
    """``WalkController.surface_z``: the highest surface under (x, y) at most 5 cm above the hint,
    else the highest under it at all, else 0."""
    base = P.surfaces
    low = -1e8
    capped, anywhere = low, low
    for k in range(n_surf):
        z, x0, y0, x1, y1 = (Pv[base + 5 * k + j] for j in range(5))
        inside = ca.logic_and(ca.logic_and(px >= x0, px <= x1), ca.logic_and(py >= y0, py <= y1))
        anywhere = ca.fmax(anywhere, ca.if_else(inside, z, low))
        capped = ca.fmax(capped, ca.if_else(ca.logic_and(inside, z <= z_hint + 0.05), z, low))
    return ca.if_else(capped > low, capped, ca.if_else(anywhere > low, anywhere, 0))


def surface_mu_c_sx(ca, Pv, n_surf, p):
    """mu_c of the surface the ROM's ground model picks for the point ``p`` (``ReducedOrderModel.friction_under``):
    the highest containing it at most ``max_penetration_m`` above it, the later at equal height."""
    base, fbase, max_pen = P.surfaces, friction_base(n_surf), Pv[P.ground][7]
    z_best, mu = -1e30, Pv[P.ground][3]
    for k in range(n_surf):
        z, x0, y0, x1, y1 = (Pv[base + 5 * k + j] for j in range(5))
        inside = ca.logic_and(ca.logic_and(p[0] >= x0, p[0] <= x1), ca.logic_and(p[1] >= y0, p[1] <= y1))
        win = ca.logic_and(ca.logic_and(inside, p[2] >= z - max_pen), z >= z_best)
        mu = ca.if_else(win, Pv[fbase + 2 * k + 1], mu)
        z_best = ca.if_else(win, z, z_best)
    return mu


def walk_period_sx(ca, t, Z, Wp, Pv, n_surf, period):
    """One period of ``StateMachine._step_walk`` + ``WalkController.step`` with the gait running,
    no stop requested, the target not yet reached and (RG on) the nominal reference feasible --
    the cases Python is not needed for.  Returns (Z_next, energy, sample, flag): ``flag`` = 1
    where one of those assumptions fails, and that period must be run by Python instead."""
    from mmplan.sim.control_walk import DUTY, PAIR_A, SOFT_APPROACH_GAIN_PER_S, SOFT_LOAD_ACCEL_MPS2

    x, S, fz_prev = Z[0:NX], Z[NX : NX + WALK.size], Z[NX + WALK.size :]
    g = lambda k: Wp[k]  # noqa: E731
    dt = g(WP.dt)
    # unicycle command (sim.control_walk.unicycle_command)
    d = Wp[WP.target] - x[0:2]
    dist = ca.sqrt(d[0] ** 2 + d[1] ** 2)
    reached = dist <= g(WP.tol)
    err = _wrap_sx(ca, ca.atan2(d[1], d[0]) - x[5])
    # the trot's speed and turn rate while walking: model.gait.speed_mps and simulation.walk.yaw_rate_max_radps
    # or the friction_gait row of the slowest surface under the stance feet (WalkController.nominal_gait,
    # from the state at the period's start)
    mu = 1e9
    for i in range(4):
        mu_i = surface_mu_c_sx(ca, Pv, n_surf, S[WALK.anchor][3 * i : 3 * i + 3])
        mu = ca.if_else(S[WALK.stance][i] > 0.5, ca.fmin(mu, mu_i), mu)
    body = ca.vertcat(x[0], x[1], S[WALK.p_des][2] - g(WP.h_stand))
    mu = ca.if_else(mu > 1e8, surface_mu_c_sx(ca, Pv, n_surf, body), mu)
    speed, w_walk = Wp[WP.gait_speed][0], Wp[WP.gait_yaw][0]
    for k in range(1, MAX_GAIT_ROWS):
        use = ca.logic_and(k < g(WP.gait_rows), mu >= Wp[WP.gait_mu][k] - 1e-12)
        speed = ca.if_else(use, Wp[WP.gait_speed][k], speed)
        w_walk = ca.if_else(use, Wp[WP.gait_yaw][k], w_walk)
    in_place = ca.fabs(err) > g(WP.turn_in_place)
    w_lim = ca.if_else(in_place, g(WP.w_max), ca.fmin(g(WP.w_max), w_walk))
    w_cmd = ca.fmin(ca.fmax(g(WP.heading_kp) * err, -w_lim), w_lim)
    v = ca.fmin(g(WP.speed), speed) * ca.fmax(0, ca.cos(err))
    v = ca.if_else(g(WP.final) > 0.5, ca.fmin(v, ca.sqrt(2.0 * g(WP.brake) * ca.fmax(dist - 0.5 * g(WP.tol), 0))), v)
    v = ca.if_else(in_place, 0, v)
    # speed ramp, desired pose, anti-windup
    dv = g(WP.accel) * dt
    v_cmd = ca.fmin(ca.fmax(v, S[WALK.v_cmd] - dv), S[WALK.v_cmd] + dv)
    yaw_des = S[WALK.yaw_des] + w_cmd * dt
    v_des = v_cmd * ca.vertcat(ca.cos(yaw_des), ca.sin(yaw_des))
    p_xy = S[WALK.p_des][0:2] + v_des * dt
    e_xy = p_xy - x[0:2]
    n = ca.sqrt(e_xy[0] ** 2 + e_xy[1] ** 2)
    p_xy = ca.if_else(n > 0.05, x[0:2] + e_xy * (0.05 / n), p_xy)
    p_z = S[WALK.p_des][2]
    yerr = _wrap_sx(ca, yaw_des - x[5])
    yaw_des = ca.if_else(ca.fabs(yerr) > 0.15, x[5] + ca.sign(yerr) * 0.15, yaw_des)
    pose = S[WALK.pose]
    yerr_w = _wrap_sx(ca, pose[2] - x[5])
    pose = ca.vertcat(pose[0], pose[1], ca.if_else(ca.fabs(yerr_w) > 0.15, x[5] + ca.sign(yerr_w) * 0.15, pose[2]))
    hips = [Pv[leg(P.hips, i)] for i in range(4)]
    T, t_swing, t_stance = g(WP.period), g(WP.t_swing), g(WP.t_stance)
    soft, lead, clear = g(WP.soft) > 0.5, g(WP.lead_s), g(WP.clearance)

    def phase(tt, i):
        a = (tt - g(WP.gait_t0)) / T
        ph = a - ca.floor(a)
        if i in PAIR_A:
            return ph
        b = ph - 0.5
        return b - ca.floor(b)

    def touchdown(i, t_rem, z_ref):
        yaw_td = pose[2] + w_cmd * t_rem
        c, s_ = ca.cos(yaw_td), ca.sin(yaw_td)
        hx, hy = hips[i][0], hips[i][1]
        p_td = pose[0:2] + v_des * t_rem
        p_td = p_td + ca.vertcat(c * hx - s_ * hy, s_ * hx + c * hy)
        p_td = p_td + 0.5 * (t_stance + lead) * v_des + g(WP.raibert) * (x[6:8] - v_des)
        return ca.vertcat(p_td, _surface_z_sx(ca, Pv, n_surf, p_td[0], p_td[1], z_ref - g(WP.h_stand)))

    stance, anchor, liftoff, td_W, swing_t0, pen, landing = [], [], [], [], [], [], []
    t1 = t + dt
    for i in range(4):
        st = S[WALK.stance][i] > 0.5
        an, lo, td = S[WALK.anchor][3 * i : 3 * i + 3], S[WALK.liftoff][3 * i : 3 * i + 3], S[WALK.touchdown][3 * i : 3 * i + 3]
        t0, pe = S[WALK.swing_t0][i], S[WALK.pen][i]
        want = ca.logic_or(phase(t1, i) < DUTY, phase(t1, i) >= 1.0 - lead / T)
        lift = ca.logic_and(st, ca.logic_not(want))
        land = ca.logic_and(ca.logic_and(ca.logic_not(st), want), (t1 - t0) >= 0.5 * t_swing)
        lo = ca.if_else(lift, an - ca.vertcat(0, 0, pe), lo)
        t0 = ca.if_else(lift, t, t0)
        td = ca.if_else(lift, touchdown(i, t_swing - lead, p_z), td)
        an = ca.if_else(land, td, an)
        pe = ca.if_else(land, -clear, pe)
        stance.append(ca.if_else(lift, 0, ca.if_else(land, 1, S[WALK.stance][i])))
        landing.append(ca.if_else(land, ca.if_else(soft, 1, 0), S[WALK.landing][i]))
        anchor.append(an), liftoff.append(lo), td_W.append(td), swing_t0.append(t0), pen.append(pe)
    # "soft" touchdown: each landing leg's load rate (WalkController._update_landing), from the feet's
    # measured heights (the foot of the applied joints on the current body pose)
    ramp_s = g(WP.ramp_s)
    full = g(WP.mg_over_kp) / 2 / ramp_s
    touching = [fz_prev[i] >= g(WP.contact_N) for i in range(4)]
    cr, sr, cp, sp = ca.cos(x[3]), ca.sin(x[3]), ca.cos(x[4]), ca.sin(x[4])
    load_rate = []
    for i in range(4):
        phi, psi, ell = S[WALK.q][3 * i], S[WALK.q][3 * i + 1], S[WALK.q][3 * i + 2]
        r_b = hips[i] + ell * ca.vertcat(-ca.sin(psi), ca.sin(phi) * ca.cos(psi), -ca.cos(phi) * ca.cos(psi))
        h_m = x[2] - sp * r_b[0] + cp * sr * r_b[1] + cp * cr * r_b[2] - anchor[i][2]
        lr_prev = S[WALK.load_rate][i]
        landing[i] = ca.if_else(
            ca.logic_and(ca.logic_and(landing[i] > 0.5, stance[i] > 0.5), ca.logic_not(ca.logic_and(touching[i], lr_prev >= full))), 1, 0
        )
        approach = g(WP.td_speed) + SOFT_APPROACH_GAIN_PER_S * ca.fmax(h_m, 0.0)
        load_in = ca.fmin(lr_prev + SOFT_LOAD_ACCEL_MPS2 * dt, full)
        load_rate.append(ca.if_else(landing[i] > 0.5, ca.if_else(touching[i], load_in, approach), full))
    # load ramp (WalkController._update_load)
    loaded_ramp = []
    for i in range(4):
        a = DUTY - phase(t1, i)
        loaded_ramp.append(ca.logic_and(stance[i] > 0.5, (a - ca.floor(a)) * T > ramp_s + lead))
    n_loaded = ca.fmax(sum(ca.if_else(lr, 1, 0) for lr in loaded_ramp), 1)
    rate = g(WP.mg_over_kp) / 2 / ramp_s * dt
    in_air = sum(ca.if_else(ca.logic_and(landing[i] > 0.5, ca.logic_not(touching[i])), 1, 0) for i in range(4)) > 0
    unload_rate = [
        ca.if_else(soft, ca.if_else(in_air, 0, ca.fmin(S[WALK.unload_rate][i] + SOFT_LOAD_ACCEL_MPS2 * dt, full)), S[WALK.unload_rate][i])
        for i in range(4)
    ]
    down = [ca.if_else(soft, unload_rate[i] * dt, rate) for i in range(4)]
    pen = [
        pen[i] + ca.fmin(ca.fmax(ca.if_else(loaded_ramp[i], g(WP.mg_over_kp) / n_loaded, 0) - pen[i], -down[i]), load_rate[i] * dt)
        for i in range(4)
    ]
    p_z = _surface_z_sx(ca, Pv, n_surf, x[0], x[1], p_z - g(WP.h_stand)) + g(WP.h_stand)
    # swing feet on their cycloids, stance feet at their anchors (lowered by the load ramp)
    targets = []
    for i in range(4):
        s_ = ca.fmin((phase(t1, i) - DUTY) / (1.0 - DUTY - lead / T), 1.0)
        swing = stance[i] < 0.5
        td_W[i] = ca.if_else(ca.logic_and(swing, s_ < 0.7), touchdown(i, ca.fmax((t_swing - lead) * (1 - s_), 0.0), p_z), td_W[i])
        sc = ca.fmin(ca.fmax(s_, 0.0), 1.0)
        frac = sc - ca.sin(2 * math.pi * sc) / (2 * math.pi)
        lo, td = liftoff[i], td_W[i] + ca.vertcat(0, 0, clear)
        p_sw = lo + (td - lo) * frac
        p_sw = ca.vertcat(p_sw[0], p_sw[1], p_sw[2] + g(WP.step_h) * 0.5 * (1.0 - ca.cos(2 * math.pi * sc)))
        targets.append(ca.if_else(swing, p_sw, anchor[i] - ca.vertcat(0, 0, pen[i])))
    # the RG passes the nominal sweep when it is predicted feasible (else: flag, Python runs the RG)
    # balance (WalkController, sim.control_walk.lean_offset_m): the COM's offset over the feet that
    # the body's roll and pitch make, turned to the world
    h_com = x[2] - (p_z - g(WP.h_stand))
    lean_x, lean_y = h_com * x[4], -h_com * x[3]
    cy, sy = ca.cos(x[5]), ca.sin(x[5])
    lean = ca.vertcat(cy * lean_x - sy * lean_y, sy * lean_x + cy * lean_y)
    x_r = ca.vertcat(v_des + g(WP.balance) * lean, w_cmd)
    loaded = [ca.logic_and(stance[i] > 0.5, fz_prev[i] >= g(WP.contact_N)) for i in range(4)]
    any_loaded = ca.logic_or(ca.logic_or(loaded[0], loaded[1]), ca.logic_or(loaded[2], loaded[3]))
    rg_on = g(WP.rg_on) > 0.5
    v_w = ca.if_else(ca.logic_and(rg_on, ca.logic_not(any_loaded)), S[WALK.v_w], x_r)
    pose_w = pose + dt * v_w
    wvec = ca.vertcat(*targets, p_z, S[WALK.q], dt, g(WP.mu_rg), g(WP.mu_safety))
    h, u, x_next, energy, sample = period(x, pose_w, wvec, Pv)
    h_min = 1e9
    for i in range(4):
        h_min = ca.fmin(h_min, ca.if_else(loaded[i], ca.mmin(h[5 * i : 5 * i + 5]), 1e9))
    infeasible = ca.logic_and(ca.logic_and(rg_on, any_loaded), h_min < 0)
    flag = ca.if_else(ca.logic_or(reached, infeasible), 1, 0)
    S_next = ca.vertcat(
        ca.vertcat(*stance), *anchor, *liftoff, *td_W, *swing_t0, *pen, u[0:12],
        ca.vertcat(pose_w[0], pose_w[1], p_z), pose_w, v_w, pose_w[2], v_des, v_cmd,
        ca.vertcat(*landing), ca.vertcat(*load_rate), ca.vertcat(*unload_rate),
    )
    fz = ca.reshape(sample[SAMPLE.grf_N], 3, 4)[2, :].T
    return ca.vertcat(x_next, S_next, fz), energy, sample, flag


def _build(n_surf: int, integrator: str, contact: str, n_sub: int) -> dict:
    import casadi as ca

    sym = symbolic_functions(n_surf, integrator, contact)
    step, out_fn = sym["rom_step"], sym["rom_out"]
    n_p = step.sparsity_in(2).numel()
    x = ca.MX.sym("x", NX)
    u = ca.MX.sym("u", NU)
    Pv = ca.MX.sym("p", n_p)

    # one control period: n_sub integration steps with u held, then the sample at its end
    Xs, PW = step.mapaccum("ctl_acc", n_sub)(x, ca.repmat(u, 1, n_sub), ca.repmat(Pv, 1, n_sub))
    x_next = Xs[:, n_sub - 1]
    energy = (PW @ ca.DM.ones(n_sub, 1)) * Pv[P.dt]
    o = out_fn(x_next, u, Pv)
    foot, grf, power, skid, thrust = o[0], o[1], o[4], o[6], o[9]
    sample = ca.vertcat(ca.vec(foot), ca.vec(grf), ca.vec(skid), thrust, power)
    period = ca.Function("ctl_period", [x, u, Pv], [x_next, energy, sample])
    fns = {"ctl_period": period}

    # walking: candidate pose -> (h, u, x_next, energy, sample)
    pose = ca.MX.sym("pose", 3)
    Wi = ca.MX.sym("w", N_WALK_IN)
    targets, z_des, q_prev, dt_c, mu_fixed, mu_safety = Wi[0:12], Wi[12], Wi[13:25], Wi[25], Wi[26], Wi[27]
    hips = [Pv[leg(P.hips, i)] for i in range(4)]
    q, qd = walk_joints_sx(ca, pose, targets, z_des, q_prev, dt_c, hips, Pv[P.lmin], Pv[P.lmax])
    u_w = ca.vertcat(q, qd, ca.DM.zeros(4))
    xn, en, smp = period(x, u_w, Pv)
    f = ca.reshape(smp[SAMPLE.grf_N], 3, 4)
    feet = ca.reshape(smp[SAMPLE.foot_W], 3, 4)
    mus = [ca.if_else(mu_fixed > 0, mu_fixed, mu_safety * surface_mu_c_sx(ca, Pv, n_surf, feet[:, i])) for i in range(4)]
    h = ca.vertcat(*[ca.vertcat(*rg_module.pyramid_faces(f[0, i], f[1, i], f[2, i], mus[i])) for i in range(4)])
    fns["ctl_walk"] = ca.Function("ctl_walk", [x, pose, Wi, Pv], [h, u_w, xn, en, smp])
    fns["ctl_walk_j"] = ca.Function("ctl_walk_j", [x, pose, Wi, Pv], [h, ca.jacobian(h, pose)])
    Z = ca.MX.sym("z", N_Z_WALK)
    tk = ca.MX.sym("t")
    Wp = ca.MX.sym("wp", WP.size)
    Zn, en, smp, flag = walk_period_sx(ca, tk, Z, Wp, Pv, n_surf, fns["ctl_walk"])
    walk_acc = ca.Function("ctl_walk_k", [Z, tk, Wp, Pv], [Zn, ca.vertcat(en, smp, flag)]).mapaccum("ctl_walk_acc", WALK_BLOCK)
    Ts = ca.MX.sym("T", 1, WALK_BLOCK)
    Zb, Yb = walk_acc(Z, Ts, ca.repmat(Wp, 1, WALK_BLOCK), ca.repmat(Pv, 1, WALK_BLOCK))
    fns["ctl_walk_block"] = ca.Function("ctl_walk_block", [Z, Ts, Wp, Pv], [Zb, Yb])

    # flight: one period, and a block along a reference schedule
    F = ca.MX.sym("f", FLY.size)
    ref = ca.MX.sym("r", FLY.ref_size)
    T = fly_thrusts_sx(ca, x, ref, F)
    u_f = ca.vertcat(F[FLY.q_uav], ca.DM.zeros(12), T)
    xn, en, smp = period(x, u_f, Pv)
    fly = ca.Function("ctl_fly", [x, ref, F, Pv], [u_f, xn, en, smp])
    fns["ctl_fly"] = fly
    fly_acc = ca.Function("ctl_fly_k", [x, ref, F, Pv], [xn, ca.vertcat(en, smp)]).mapaccum("ctl_fly_acc", BLOCK)
    Rs = ca.MX.sym("R", FLY.ref_size, BLOCK)
    Xb, Yb = fly_acc(x, Rs, ca.repmat(F, 1, BLOCK), ca.repmat(Pv, 1, BLOCK))
    fns["ctl_fly_block"] = ca.Function("ctl_fly_block", [x, Rs, F, Pv], [Xb, Yb])

    # a given input schedule (transformations)
    xn, en, smp = period(x, u, Pv)
    open_acc = ca.Function("ctl_open_k", [x, u, Pv], [xn, ca.vertcat(en, smp)]).mapaccum("ctl_open_acc", BLOCK)
    Us = ca.MX.sym("U", NU, BLOCK)
    Xb, Yb = open_acc(x, Us, ca.repmat(Pv, 1, BLOCK))
    fns["ctl_open_block"] = ca.Function("ctl_open_block", [x, Us, Pv], [Xb, Yb])
    return fns


JAC_CFLAGS = ("-O0",)  # the RG's Jacobian: -O2 takes minutes to compile 2.5 MB of C for a rarely called function
NAMES = ("ctl_period", "ctl_walk", "ctl_walk_j", "ctl_walk_block", "ctl_fly", "ctl_fly_block", "ctl_open_block")
_LOCK = threading.Lock()
_LIBS: dict[tuple, dict] = {}


def _key(n_surf: int, integrator: str, contact: str, n_sub: int) -> str:
    h = hashlib.sha256()
    from mmplan.sim import control_walk

    for fn in (_wrap_sx, walk_joints_sx, fly_thrusts_sx, _surface_z_sx, surface_mu_c_sx, walk_period_sx, _build, rg_module.pyramid_faces):
        h.update(inspect.getsource(fn).encode())
    layouts = [layout(c) for c in (SAMPLE, FLY, U, WALK, WP)]
    walk_constants = (control_walk.DUTY, control_walk.LOAD_RAMP, control_walk.PAIR_A, control_walk.SOFT_APPROACH_GAIN_PER_S, control_walk.SOFT_LOAD_ACCEL_MPS2)
    h.update(repr((layouts, walk_constants, N_WALK_IN, BLOCK, WALK_BLOCK, MAX_GAIT_ROWS, NAMES, n_sub, cflags(), JAC_CFLAGS)).encode())
    h.update(source_key(n_surf, integrator, contact).encode())
    return h.hexdigest()[:16]


def control_functions(n_surf: int, integrator: str, contact: str, n_sub: int) -> dict:
    """The compiled (cached) control functions for ``n_sub`` integration steps per control period.

    First build: the RG's Jacobian (``ctl_walk_j``, 2.5 MB of C: the forward derivative of a whole
    period) compiles unoptimised (``JAC_CFLAGS``: 1.3 ms a call, and it is called only while the RG
    acts, about a hundred times in env A) in its own gcc, the other functions at the model's flags
    in another, and the model library too if it is missing -- all at once."""
    import casadi as ca

    use_vm = os.environ.get("MMPLAN_ROM_NO_COMPILE") == "1"
    key = (n_surf, integrator, contact, n_sub, use_vm)
    with _LOCK:
        if key in _LIBS:
            return _LIBS[key]
        if use_vm:
            _LIBS[key] = _build(n_surf, integrator, contact, n_sub)
            return _LIBS[key]
        tag = f"{integrator}_{contact}_s{n_surf}_n{n_sub}_{_key(n_surf, integrator, contact, n_sub)}"
        main = tuple(k for k in NAMES if k != "ctl_walk_j")
        paths = {main: cache_dir() / f"ctl_{tag}.so", ("ctl_walk_j",): cache_dir() / f"ctljac_{tag}.so"}
        if not all(p.exists() for p in paths.values()):
            sym = _build(n_surf, integrator, contact, n_sub)
            units = [CompileUnit(sym, main, paths[main], tuple(cflags())), CompileUnit(sym, ("ctl_walk_j",), paths[("ctl_walk_j",)], JAC_CFLAGS)]
            rom_unit = pending_unit(n_surf, integrator, contact)
            built = compile_units(units + ([rom_unit] if rom_unit is not None else []))
            if not all(built[:2]):
                _LIBS[key] = sym
                return sym
        _LIBS[key] = {k: ca.external(k, str(p)) for names, p in paths.items() for k in names}
        return _LIBS[key]


def unpack_sample(y: np.ndarray) -> dict:
    """The named outputs of sample vectors ``y`` (..., SAMPLE.size)."""
    lead = y.shape[:-1]
    return {
        "foot_W": y[..., SAMPLE.foot_W].reshape(*lead, 4, 3),
        "grf_N": y[..., SAMPLE.grf_N].reshape(*lead, 4, 3),
        "skid_grf_N": y[..., SAMPLE.skid_grf_N].reshape(*lead, 4, 3),
        "thrust_N": y[..., SAMPLE.thrust_N],
        "power_W": y[..., SAMPLE.power_W],
    }


def sample_of(outputs: dict) -> np.ndarray:
    """The sample vector of ``ReducedOrderModel.outputs`` (the reference path's periods)."""
    y = np.zeros(SAMPLE.size)
    y[SAMPLE.foot_W] = outputs["foot_W"].reshape(-1)
    y[SAMPLE.grf_N] = outputs["grf_N"].reshape(-1)
    y[SAMPLE.skid_grf_N] = outputs["skid_grf_N"].reshape(-1)
    y[SAMPLE.thrust_N] = outputs["thrust_N"]
    y[SAMPLE.power_W] = outputs["power_W"]
    return y
