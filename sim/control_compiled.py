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

Every period function also returns the period's energies ``[joint positive
work, joint net work, rotor energy]`` (J) and the ``Sample`` vector of the
outputs at its end (``SAMPLE``).  Without gcc (or with
``MMPLAN_ROM_NO_COMPILE=1``) the same functions run in CasADi's VM.
"""

from __future__ import annotations

import inspect
import hashlib
import math
import os
import threading
from typing import Optional

import numpy as np

from mmplan.sim import rg as rg_module
from mmplan.sim.rom import NU, NX, P_INDEX, cache_dir, compile_functions, model_functions, source_key, symbolic_functions

BLOCK = 250  # control periods per block call (0.5 s at 500 Hz)


class _Slices:
    """Named slices of the per-period sample vector (outputs of the ROM at the period's end)."""

    foot_W: slice = slice(0, 12)  # (4, 3) foot by foot: foot positions, world
    grf_N: slice = slice(12, 24)  # (4, 3): ground force on each foot, world
    skid_grf_N: slice = slice(24, 36)  # (4, 3): ground force on each landing skid
    thrust_N: slice = slice(36, 40)  # (4,): applied (clamped) rotor thrusts
    joint_power_W: int = 40  # positive joint power
    thrust_power_W: int = 41  # rotor power
    size: int = 42


SAMPLE = _Slices


class _InputSlices:
    """Named slices of the ROM input u (28,)."""

    q: slice = slice(0, 12)  # joint references q_k, per leg (phi, psi, l)
    qd: slice = slice(12, 24)  # their rates
    thrust: slice = slice(24, 28)  # rotor thrust commands (N)


U = _InputSlices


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
N_WALK_IN = 12 + 1 + 12 + 1 + 1  # foot targets (world, foot by foot), z_des, q_prev, dt, mu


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
    x_c = ca.vertcat(ca.cos(ref[FLY.ref_yaw]), ca.sin(ref[FLY.ref_yaw]), 0)
    y_b = ca.cross(z_b, x_c)
    y_b = y_b / ca.norm_2(y_b)
    x_b = ca.cross(y_b, z_b)
    roll_d = ca.atan2(y_b[2], z_b[2])
    pitch_d = -ca.asin(ca.fmin(ca.fmax(x_b[2], -1), 1))
    yaw_d = ca.atan2(x_b[1], x_b[0])
    cr, sr, cp, sp, cy, sy = ca.cos(th[0]), ca.sin(th[0]), ca.cos(th[1]), ca.sin(th[1]), ca.cos(th[2]), ca.sin(th[2])
    body_z = ca.vertcat(cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr)  # R_WB(θ)[:, 2]
    force = ca.dot(f_W, body_z) * ref[FLY.ref_scale]
    e = ca.vertcat(roll_d - th[0], pitch_d - th[1], _wrap_sx(ca, yaw_d - th[2]))
    kp = ca.vertcat(F[FLY.kp_att], F[FLY.kp_att], F[FLY.kp_yaw])
    kd = ca.vertcat(F[FLY.kd_att], F[FLY.kd_att], F[FLY.kd_yaw])
    tau = F[FLY.inertia] * (kp * e - kd * thd)
    T = ca.reshape(F[FLY.a_inv], 4, 4) @ ca.vertcat(force, tau)
    return ca.fmin(ca.fmax(T, 0), F[FLY.t_max])


def _build(n_surf: int, integrator: str, n_sub: int) -> dict:
    import casadi as ca

    sym = symbolic_functions(n_surf, integrator)
    step, out_fn = sym["rom_step"], sym["rom_out"]
    n_p = step.sparsity_in(2).numel()
    x = ca.MX.sym("x", NX)
    u = ca.MX.sym("u", NU)
    P = ca.MX.sym("p", n_p)

    # one control period: n_sub integration steps with u held, then the sample at its end
    Xs, PW = step.mapaccum("ctl_acc", n_sub)(x, ca.repmat(u, 1, n_sub), ca.repmat(P, 1, n_sub))
    x_next = Xs[:, n_sub - 1]
    energy = (PW @ ca.DM.ones(n_sub, 1)) * P[P_INDEX["dt"]]
    o = out_fn(x_next, u, P)
    foot, grf, power, skid, thrust = o[0], o[1], o[4], o[6], o[9]
    sample = ca.vertcat(ca.vec(foot), ca.vec(grf), ca.vec(skid), thrust, power[0], power[2])
    period = ca.Function("ctl_period", [x, u, P], [x_next, energy, sample])
    fns = {"ctl_period": period}

    # walking: candidate pose -> (h, u, x_next, energy, sample)
    pose = ca.MX.sym("pose", 3)
    Wi = ca.MX.sym("w", N_WALK_IN)
    targets, z_des, q_prev, dt_c, mu = Wi[0:12], Wi[12], Wi[13:25], Wi[25], Wi[26]
    hips = [P[P_INDEX["hips"] + 3 * i : P_INDEX["hips"] + 3 * i + 3] for i in range(4)]
    q, qd = walk_joints_sx(ca, pose, targets, z_des, q_prev, dt_c, hips, P[P_INDEX["lmin"]], P[P_INDEX["lmax"]])
    u_w = ca.vertcat(q, qd, ca.DM.zeros(4))
    xn, en, smp = period(x, u_w, P)
    f = ca.reshape(smp[SAMPLE.grf_N], 3, 4)
    h = ca.vertcat(*[ca.vertcat(*rg_module.pyramid_faces(f[0, i], f[1, i], f[2, i], mu)) for i in range(4)])
    fns["ctl_walk"] = ca.Function("ctl_walk", [x, pose, Wi, P], [h, u_w, xn, en, smp])
    fns["ctl_walk_j"] = ca.Function("ctl_walk_j", [x, pose, Wi, P], [h, ca.jacobian(h, pose)])

    # flight: one period, and a block along a reference schedule
    F = ca.MX.sym("f", FLY.size)
    ref = ca.MX.sym("r", FLY.ref_size)
    T = fly_thrusts_sx(ca, x, ref, F)
    u_f = ca.vertcat(F[FLY.q_uav], ca.DM.zeros(12), T)
    xn, en, smp = period(x, u_f, P)
    fly = ca.Function("ctl_fly", [x, ref, F, P], [u_f, xn, en, smp])
    fns["ctl_fly"] = fly
    fly_acc = ca.Function("ctl_fly_k", [x, ref, F, P], [xn, ca.vertcat(en, smp)]).mapaccum("ctl_fly_acc", BLOCK)
    Rs = ca.MX.sym("R", FLY.ref_size, BLOCK)
    Xb, Yb = fly_acc(x, Rs, ca.repmat(F, 1, BLOCK), ca.repmat(P, 1, BLOCK))
    fns["ctl_fly_block"] = ca.Function("ctl_fly_block", [x, Rs, F, P], [Xb, Yb])

    # a given input schedule (transformations)
    xn, en, smp = period(x, u, P)
    open_acc = ca.Function("ctl_open_k", [x, u, P], [xn, ca.vertcat(en, smp)]).mapaccum("ctl_open_acc", BLOCK)
    Us = ca.MX.sym("U", NU, BLOCK)
    Xb, Yb = open_acc(x, Us, ca.repmat(P, 1, BLOCK))
    fns["ctl_open_block"] = ca.Function("ctl_open_block", [x, Us, P], [Xb, Yb])
    return fns


NAMES = ("ctl_period", "ctl_walk", "ctl_walk_j", "ctl_fly", "ctl_fly_block", "ctl_open_block")
_LOCK = threading.Lock()
_LIBS: dict[tuple, dict] = {}


def _key(n_surf: int, integrator: str, n_sub: int) -> str:
    h = hashlib.sha256()
    for fn in (_wrap_sx, walk_joints_sx, fly_thrusts_sx, _build, rg_module.pyramid_faces):
        h.update(inspect.getsource(fn).encode())
    layouts = [sorted((k, repr(v)) for k, v in vars(c).items() if not k.startswith("__")) for c in (SAMPLE, FLY, U)]
    h.update(repr((layouts, N_WALK_IN, BLOCK, NAMES, n_sub)).encode())
    h.update(source_key(n_surf, integrator).encode())
    return h.hexdigest()[:16]


def control_functions(n_surf: int, integrator: str, n_sub: int) -> dict:
    """The compiled (cached) control functions for ``n_sub`` integration steps per control period."""
    import casadi as ca

    use_vm = os.environ.get("MMPLAN_ROM_NO_COMPILE") == "1"
    key = (n_surf, integrator, n_sub, use_vm)
    with _LOCK:
        if key in _LIBS:
            return _LIBS[key]
        fns: Optional[dict] = None
        if use_vm:
            fns = _build(n_surf, integrator, n_sub)
        else:
            so_path = cache_dir() / f"ctl_{integrator}_s{n_surf}_n{n_sub}_{_key(n_surf, integrator, n_sub)}.so"
            if not so_path.exists():
                sym = _build(n_surf, integrator, n_sub)
                if not compile_functions(sym, NAMES, so_path):
                    fns = sym
            if fns is None:
                fns = {k: ca.external(k, str(so_path)) for k in NAMES}
        _LIBS[key] = fns
        return fns


def unpack_sample(y: np.ndarray) -> dict:
    """The named outputs of sample vectors ``y`` (..., SAMPLE.size)."""
    lead = y.shape[:-1]
    return {
        "foot_W": y[..., SAMPLE.foot_W].reshape(*lead, 4, 3),
        "grf_N": y[..., SAMPLE.grf_N].reshape(*lead, 4, 3),
        "skid_grf_N": y[..., SAMPLE.skid_grf_N].reshape(*lead, 4, 3),
        "thrust_N": y[..., SAMPLE.thrust_N],
        "joint_power_W": y[..., SAMPLE.joint_power_W],
        "thrust_power_W": y[..., SAMPLE.thrust_power_W],
    }


def sample_of(outputs: dict) -> np.ndarray:
    """The sample vector of ``ReducedOrderModel.outputs`` (the reference path's periods)."""
    y = np.zeros(SAMPLE.size)
    y[SAMPLE.foot_W] = outputs["foot_W"].reshape(-1)
    y[SAMPLE.grf_N] = outputs["grf_N"].reshape(-1)
    y[SAMPLE.skid_grf_N] = outputs["skid_grf_N"].reshape(-1)
    y[SAMPLE.thrust_N] = outputs["thrust_N"]
    y[SAMPLE.joint_power_W] = outputs["joint_power_W"]
    y[SAMPLE.thrust_power_W] = outputs["thrust_power_W"]
    return y
