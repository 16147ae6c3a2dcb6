"""Reduced-order model (ROM) of a legged-aerial quadruped, in CasADi.

Paper section II: one rigid body (all mass) with four massless 3-DOF virtual
legs; each leg carries a thruster at a fixed distance along it.

API (the control code relies on exactly this)
----------------------------------------------
``from mmplan.sim.rom import ReducedOrderModel, LEG_NAMES`` with
``LEG_NAMES = ("FL", "FR", "HL", "HR")``.

* state ``x`` (12,): ``[p_b (3, m), theta_b = (roll, pitch, yaw) ZYX (3, rad),
  pdot_b (3, m/s), thetadot_b (3, rad/s)]``; ``R(theta) = Rz(yaw) Ry(pitch) Rx(roll)``
  maps body to world.
* input ``u`` (28,): ``[q_k (12): per leg (phi, psi, l) in LEG_NAMES order,
  qdot_k (12), thrust_N (4, per leg, along the thrust axis, clamped to
  [0, rotor.max_thrust_N])]``.
* ``rom = ReducedOrderModel(model_cfg, surfaces=((0.0, (-inf, -inf, inf, inf)),))``;
  each surface is ``(z_m, (xmin, ymin, xmax, ymax))``: a flat walkable top.
* ``rom.dt`` integration step (s); ``rom.advance(x, u, n_steps) -> x_next``
  (zero-order hold of ``u``, compiled C, a few tens of microseconds a call);
  ``rom.advance_with_energy`` also returns the energies of that interval.
* ``rom.rollout(x0, U, steps_per_input) -> Rollout`` runs a whole input
  schedule in compiled chunks.
* ``rom.outputs(x, u) -> dict`` of numpy arrays: ``foot_W`` (4,3), ``grf_N``
  (4,3) ground force on each foot (world), ``in_contact`` (4,) bool,
  ``joint_torque_Nm`` (12,), ``joint_power_W`` (scalar, see Energy),
  ``thrust_power_W`` (scalar), ``thruster_W`` (4,3), plus ``joint_power_net_W``,
  ``joint_power_each_W`` (12,), ``skid_grf_N`` (4,3), ``hip_W`` (4,3),
  ``thrust_N`` (4,), ``accel`` (6,) = qddot_d.
* ``rom.hip_W(x)`` (4,3); ``rom.foot_from_joints(x, q_k)`` (4,3) world feet;
  ``rom.joints_from_foot_body(p_foot_body (4,3)) -> q_k (12,)`` inverse kinematics.
* ``rom.mass_kg``, ``rom.inertia`` (3,3); ``rom.standing_state(height_m=None) -> (x0, u0)``.
* ``rom.mass_matrix(x)``, ``rom.bias(x)`` (M and h), ``rom.xdot(x, u)``.

Kinematics
----------
Leg direction ``e(phi, psi) = R_x(phi) R_y(psi) (-z) = [-sin psi, sin phi cos psi,
-cos phi cos psi]``: phi > 0 swings the foot to +y (outward for left legs),
psi > 0 swings it backward.  Foot ``r_f = hip + l e``, thruster
``r_t = hip + d_t e`` (body frame).  Hip sagittal axis ``a = R_x(phi) y``;
thrust direction ``t = s a`` with s = +1 for left legs, -1 for right legs, so
thrust points outward with the legs down and upward with the legs folded out
(phi = +-90 deg, the quadrotor configuration).

Dynamics (Euler-Lagrange, derived symbolically here)
----------------------------------------------------
``q_d = [p_b, theta_b]``; body angular velocity ``w_b = T(theta) thetadot`` (closed form, equal to
``vee(R^T dR/dt)``, which the tests check);
``L = 1/2 m |pdot|^2 + 1/2 w_b^T I w_b - m g z``;
``M = d2L/dqdot2``, ``h = d/dq(dL/dqdot) qdot - dL/dq``,
``M qddot + h = sum_i u_g,i + u_t,i + u_tau,i + sum_skids u_s,j`` with
``u_g,i = (d p_f,i / d q_d)^T f_g,i`` and ``u_t,i = (d p_t,i / d q_d)^T f_t,i``
(paper eqs. 1-2), ``u_tau,i = (d w_b / d thetadot)^T tau_b,i`` for the rotor
reaction torque ``tau_b,i = -spin_i k_tau T_i t_i``.  Landing skids are extra
contact points fixed to the body (the body rests on them while the legs
reorient).

Ground (paper eq. 3), per contact point and the surface under it
----------------------------------------------------------------
penetration ``d = z_surface - p_z``; ``u_z = max(0, k_p d - k_d pdot_z)`` if
``d > 0`` else 0; ``u_x = -(mu_c + (mu_s - mu_c) exp(-pdot_x^2/v_s^2)) u_z
sgn(pdot_x) - mu_v pdot_x`` (and the same along y), with ``sgn(v) ~
tanh(v / v_reg)`` (``ground.sign_velocity_mps``; 0 = exact sign).  The surface
under a point is the highest one whose xy rectangle contains it and whose top
is at most ``ground.max_penetration_m`` above it.

Integration
-----------
The friction slope ``mu N / v_reg`` acting on the small effective mass of a
foot (body mass plus the rotational inertia seen through a 0.35 m lever,
about 0.3 kg) makes the system stiff: explicit RK4 would need dt <~ 1e-5 s for
``v_reg = 1e-4 m/s``, and a linearisation about a sliding velocity (slope ~ 0)
lets a step jump through v = 0 and chatter.  The default is therefore the
L-stable, second-order linearly implicit Rosenbrock method ROS2 (Verwer,
Spee, Blom & Hundsdorfer 1999, gamma = 1 + 1/sqrt 2) used as a W-method:
``W k1 = f(x)``, ``W k2 = f(x + dt k1) - 2 k1``, ``x+ = x + dt (3 k1 + k2) / 2``
with ``W = I - gamma dt J`` and ``J = [[0, I], [M^-1 K_c, M^-1 D_c]]`` built
from the contact terms only (``K_c = sum J_c^T df/dp J_c``, ``D_c = sum J_c^T
df/dv J_c``), where the friction entry of ``df/dv`` is the *secant* slope
``f(v)/v``: friction then acts as an implicit damper and a step can never
overshoot through v = 0 (the ROS2 stability function is positive for real
negative arguments).  The 12x12 solve reduces to one 6x6 solve
``(M - gamma dt D_c - gamma^2 dt^2 K_c) k_v = M r_v + gamma dt K_c r_q``.
Default dt = 2.5e-4 s; halving it changes a 5 s trot by 3.7 mm (position),
3.8 mrad (attitude) and 0.7 % (joint energy) (tests/sim/test_rom_convergence.py:
tolerances 5 mm, 5 mrad, 3 %).  ``integrator: lie`` (linearly implicit Euler,
first order, one function evaluation per step) and ``rk4`` (explicit; only for
tiny dt) are available.  Every function is generated as C, compiled with gcc
once and cached under ``$MMPLAN_CACHE_DIR`` (default ``~/.cache/mmplan``)
keyed by a hash of the model-building source code, the CasADi version, the compiler
flags and the number of surfaces; the model parameters are a run-time input,
so one library serves every configuration (first build about 15 s).  With
``MMPLAN_ROM_NO_COMPILE=1`` or without gcc the same functions run in CasADi's
virtual machine (slower, same results).

Closed-loop trot: ``rom.trot_rollout(x0, gait_cfg, duration_s)`` runs the
trot controller of sim/gait.py inside the compiled code (controller every
``gait.control_period_s``), ``rom.trot_input(t, x, gait_cfg)`` evaluates it.

Energy
------
Massless legs are in static equilibrium, so the actuator torques are
``tau = -(J_f^T f_g + J_t^T f_t + J_w^T tau_r)`` (leg Jacobians in the body
frame, w.r.t. (phi, psi, l)).  ``joint_power_W = sum_k max(tau_k qdot_k, 0)``:
positive mechanical work only; negative work is *lost* (servos do not
regenerate), which makes the integral the paper's ``int P_j dt`` a lower bound
on electrical energy.  ``joint_power_net_W = sum_k tau_k qdot_k`` (recovered)
is also reported.  Thruster power from momentum theory with a figure of merit:
``P_t = sum_i T_i^1.5 / (FM sqrt(2 rho A))``.

Singularity
-----------
ZYX angles are singular at pitch = +-90 deg.  A step that starts beyond
``pitch_limit_rad`` leaves the state unchanged (compiled code cannot raise),
and the Python side raises :class:`mmplan.errors.ModelError` naming the time
and pitch.  Non-finite states raise too.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import subprocess
import sys
import tempfile
import threading
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from mmplan.config_model import ModelConfig
from mmplan.errors import ConfigError, ModelError

LEG_NAMES: tuple[str, str, str, str] = ("FL", "FR", "HL", "HR")
LEG_SIDE: tuple[int, int, int, int] = (1, -1, 1, -1)  # +1 left, -1 right
NX = 12
NU = 28
# index of each entry of the run-time parameter vector (see pack_params)
_I = {"m": 0, "inertia": 1, "g": 4, "hips": 5, "d_t": 17, "skids": 18, "k_p": 30, "k_d": 31, "mu_s": 32,
      "mu_c": 33, "v_s": 34, "mu_v": 35, "v_reg": 36, "max_pen": 37, "k_tau": 38, "t_max": 39, "spin": 40,
      "dt": 44, "cos_lim": 45, "fom": 46, "rho": 47, "area": 48, "lmin": 49, "lmax": 50}
P_INDEX = _I  # named entries of the parameter vector, for the compiled controllers
N_BASE_PARAMS = 51  # length of the parameter vector before the surfaces
SURFACE_BUCKETS = (2, 8, 32, 64)  # compiled variants by surface count (the ground plus a platform share one)
ADV_CHUNKS = (200, 100, 50, 20, 10, 8, 5, 4, 2, 1)
SEQ_LEN = 500  # integration steps per compiled rollout call
TROT_CTRL_STEPS = (1, 2, 4, 5, 8, 10)  # integration steps per control period the compiled trot supports (ZOH)
TROT_SEQ = 200  # control periods per compiled trot call
_BIG = 1e9

Surface = tuple[float, tuple[float, float, float, float]]
GROUND: tuple[Surface, ...] = ((0.0, (-math.inf, -math.inf, math.inf, math.inf)),)


# ---------------------------------------------------------------------------
# parameters
# ---------------------------------------------------------------------------


def pack_params(cfg: ModelConfig, surfaces: Sequence[Surface], n_surf: int) -> np.ndarray:
    """Flatten the model configuration and surfaces into the run-time parameter vector."""
    g, r = cfg.ground, cfg.rotor
    area = math.pi * (r.diameter_m / 2.0) ** 2
    base = [
        cfg.mass_kg,
        *cfg.inertia_kgm2,
        cfg.gravity_mps2,
        *[c for hip in cfg.hips_m for c in hip],
        cfg.thruster_distance_m,
        *[c for s in cfg.skids_m for c in s],
        g.k_p_N_per_m,
        g.k_d_N_s_per_m,
        g.mu_s,
        g.mu_c,
        g.v_s_mps,
        g.mu_v_N_s_per_m,
        g.sign_velocity_mps,
        g.max_penetration_m,
        r.torque_per_thrust_m,
        r.max_thrust_N,
        *[float(s) for s in r.spin],
        cfg.dt_s,
        math.cos(cfg.pitch_limit_rad),
        r.figure_of_merit,
        r.air_density_kg_per_m3,
        area,
        cfg.leg_length_min_m,
        cfg.leg_length_max_m,
    ]
    assert len(base) == N_BASE_PARAMS, len(base)
    surf = []
    for z, (x0, y0, x1, y1) in surfaces:
        surf += [z, max(x0, -_BIG), max(y0, -_BIG), min(x1, _BIG), min(y1, _BIG)]
    for _ in range(n_surf - len(surfaces)):
        surf += [-_BIG, _BIG, _BIG, -_BIG, -_BIG]  # never under anything
    return np.asarray(base + surf, dtype=float)


def _validate_surfaces(surfaces: Sequence[Surface]) -> tuple[Surface, ...]:
    out = []
    for k, s in enumerate(surfaces):
        try:
            z, (x0, y0, x1, y1) = s
            z, x0, y0, x1, y1 = (float(v) for v in (z, x0, y0, x1, y1))
        except (TypeError, ValueError):
            raise ConfigError(f"surface {k}: expected (z_m, (xmin, ymin, xmax, ymax)), got {s!r}") from None
        if not math.isfinite(z):
            raise ConfigError(f"surface {k}: height z = {z} must be finite")
        if not (x1 > x0 and y1 > y0) or any(math.isnan(v) for v in (x0, y0, x1, y1)):
            raise ConfigError(f"surface {k}: rectangle {(x0, y0, x1, y1)} needs xmin < xmax and ymin < ymax")
        out.append((z, (x0, y0, x1, y1)))
    if len(out) > SURFACE_BUCKETS[-1]:
        raise ConfigError(f"at most {SURFACE_BUCKETS[-1]} surfaces, got {len(out)}")
    return tuple(out)


# ---------------------------------------------------------------------------
# symbolic model
# ---------------------------------------------------------------------------


def _rot_zyx(ca, th):
    """R = Rz(yaw) Ry(pitch) Rx(roll), body -> world."""
    r, p, y = th[0], th[1], th[2]
    cr, sr, cp, sp, cy, sy = ca.cos(r), ca.sin(r), ca.cos(p), ca.sin(p), ca.cos(y), ca.sin(y)
    Rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, cr, -sr), ca.horzcat(0, sr, cr))
    Ry = ca.vertcat(ca.horzcat(cp, 0, sp), ca.horzcat(0, 1, 0), ca.horzcat(-sp, 0, cp))
    Rz = ca.vertcat(ca.horzcat(cy, -sy, 0), ca.horzcat(sy, cy, 0), ca.horzcat(0, 0, 1))
    return Rz @ Ry @ Rx


def _leg_dir(ca, phi, psi):
    """e = R_x(phi) R_y(psi) (-z)."""
    return ca.vertcat(-ca.sin(psi), ca.sin(phi) * ca.cos(psi), -ca.cos(phi) * ca.cos(psi))


def _ground_force(ca, p, v, P, n_surf):
    """Ground reaction force (world) on a contact point at p moving at v (paper eq. 3).

    Returns (f (3,), touching, df/dp (3,3), df/dv (3,3)); the derivatives feed
    the integrator's approximate Jacobian.
    """
    k_p, k_d, mu_s, mu_c, v_s, mu_v, v_reg, max_pen = (P[_I["k_p"] + i] for i in range(8))
    z_eff = -_BIG
    base = N_BASE_PARAMS
    for s in range(n_surf):
        z_s, x0, y0, x1, y1 = (P[base + 5 * s + j] for j in range(5))
        cand = ca.logic_and(
            ca.logic_and(ca.logic_and(p[0] >= x0, p[0] <= x1), ca.logic_and(p[1] >= y0, p[1] <= y1)),
            p[2] >= z_s - max_pen,
        )
        z_eff = ca.fmax(z_eff, ca.if_else(cand, z_s, -_BIG)) if s else ca.if_else(cand, z_s, -_BIG)
    pen = z_eff - p[2]
    touching = pen > 0
    fz_raw = k_p * pen - k_d * v[2]
    pushing = ca.logic_and(touching, fz_raw > 0)
    fz = ca.if_else(pushing, fz_raw, 0)
    visc = ca.if_else(touching, mu_v, 0)
    inv_vreg = 1.0 / ca.fmax(v_reg, 1e-300)

    def fric(w):
        """friction along one axis, d/dfz and d/dw"""
        # off the ground the force is 0 anyway; a zero argument makes exp/tanh cheap there
        w = ca.if_else(touching, w, 0)
        ex = ca.exp(-(w**2) / v_s**2)
        mu = mu_c + (mu_s - mu_c) * ex
        th = ca.tanh(w * inv_vreg)
        sg = ca.if_else(v_reg > 0, th, ca.sign(w))
        f = -mu * fz * sg - visc * w
        df_dfz = -mu * sg
        # secant slope f/w (not the tangent): the linearly implicit step then treats
        # friction as an implicit damper and never overshoots through v = 0.
        wr = w * inv_vreg
        sg_over_w = ca.if_else(
            v_reg > 0, ca.if_else(ca.fabs(wr) < 1e-4, 1 - wr**2 / 3, th / ca.if_else(wr == 0, 1, wr)) * inv_vreg, 0
        )
        df_dw = -fz * mu * sg_over_w - visc
        return f, df_dfz, df_dw

    fx, dfx_dfz, dfx_dvx = fric(v[0])
    fy, dfy_dfz, dfy_dvy = fric(v[1])
    dfz_dpz = ca.if_else(pushing, -k_p, 0)
    dfz_dvz = ca.if_else(pushing, -k_d, 0)
    Z = 0
    dfdp = ca.vertcat(
        ca.horzcat(Z, Z, dfx_dfz * dfz_dpz), ca.horzcat(Z, Z, dfy_dfz * dfz_dpz), ca.horzcat(Z, Z, dfz_dpz)
    )
    dfdv = ca.vertcat(
        ca.horzcat(dfx_dvx, Z, dfx_dfz * dfz_dvz), ca.horzcat(Z, dfy_dvy, dfy_dfz * dfz_dvz), ca.horzcat(Z, Z, dfz_dvz)
    )
    return ca.vertcat(fx, fy, fz), touching, dfdp, dfdv


def _build_symbolic(n_surf: int, integrator: str):
    """All SX functions of the model for ``n_surf`` surfaces (parameters are inputs).

    M and h come from the Lagrangian by symbolic differentiation.  Contact and
    thruster points enter through their position Jacobians ``dp/dq_d = [I,
    (dR/dtheta_k) r]`` (so ``dpdot/dqdot_d`` of eq. 2; tests compare it with
    ``ca.jacobian``).
    """
    import casadi as ca

    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    P = ca.SX.sym("p", N_BASE_PARAMS + 5 * n_surf)
    m, Ixx, Iyy, Izz, g = P[0], P[1], P[2], P[3], P[4]
    hips = [ca.vertcat(P[5 + 3 * i], P[6 + 3 * i], P[7 + 3 * i]) for i in range(4)]
    d_t = P[_I["d_t"]]
    skids = [ca.vertcat(P[18 + 3 * i], P[19 + 3 * i], P[20 + 3 * i]) for i in range(4)]
    k_tau, t_max = P[_I["k_tau"]], P[_I["t_max"]]
    spin = [P[_I["spin"] + i] for i in range(4)]
    dt, cos_lim, fom, rho, area = (P[_I[k]] for k in ("dt", "cos_lim", "fom", "rho", "area"))
    q, qd = x[0:6], x[6:12]
    pos, th = q[0:3], q[3:6]
    pd, thd = qd[0:3], qd[3:6]
    R = _rot_zyx(ca, th)
    dR = [ca.jacobian(ca.vec(R), th[k]).reshape((3, 3)) for k in range(3)]  # dR/dtheta_k
    # body angular velocity w_b = T(theta) thetadot in closed form; the same as
    # vee(R^T dR/dt) (checked by fns["rom_wb"] in the tests) with a far smaller graph
    w_b = ca.vertcat(
        thd[0] - ca.sin(th[1]) * thd[2],
        ca.cos(th[0]) * thd[1] + ca.sin(th[0]) * ca.cos(th[1]) * thd[2],
        -ca.sin(th[0]) * thd[1] + ca.cos(th[0]) * ca.cos(th[1]) * thd[2],
    )
    Rdot = dR[0] * thd[0] + dR[1] * thd[1] + dR[2] * thd[2]
    Wsk = R.T @ Rdot
    w_b_from_R = ca.vertcat(Wsk[2, 1], Wsk[0, 2], Wsk[1, 0])
    inertia = ca.diag(ca.vertcat(Ixx, Iyy, Izz))
    kinetic = 0.5 * m * ca.dot(pd, pd) + 0.5 * ca.dot(w_b, inertia @ w_b)
    lag = kinetic - m * g * pos[2]
    dL_dqd = ca.gradient(lag, qd)
    M = ca.jacobian(dL_dqd, qd)
    h = ca.jacobian(dL_dqd, q) @ qd - ca.gradient(lag, q)
    dw_dthd = ca.jacobian(w_b, thd)
    I3 = ca.SX.eye(3)

    def point(r_b):
        """world position, dp/dq_d (3x6) of a body-fixed point r_b"""
        J = ca.horzcat(I3, dR[0] @ r_b, dR[1] @ r_b, dR[2] @ r_b)
        return pos + R @ r_b, J

    gen = ca.SX.zeros(6)
    K_c = ca.SX.zeros(6, 6)  # sum J^T df/dp J  (contact stiffness)
    D_c = ca.SX.zeros(6, 6)  # sum J^T df/dv J  (contact damping, friction slope)
    feet, grfs, contact, taus, thr_pos, thrusts, jp_each, skid_f = [], [], [], [], [], [], [], []
    jac_check = []
    for i in range(4):
        qk = u[3 * i : 3 * i + 3]
        qkd = u[12 + 3 * i : 15 + 3 * i]
        phi, psi, ell = qk[0], qk[1], qk[2]
        thrust = ca.fmin(ca.fmax(u[24 + i], 0), t_max)
        e = _leg_dir(ca, phi, psi)
        # de/dphi, de/dpsi
        e_phi = ca.vertcat(0, ca.cos(phi) * ca.cos(psi), ca.sin(phi) * ca.cos(psi))
        e_psi = ca.vertcat(-ca.cos(psi), -ca.sin(phi) * ca.sin(psi), ca.cos(phi) * ca.sin(psi))
        r_f = hips[i] + ell * e
        r_t = hips[i] + d_t * e
        J_fk = ca.horzcat(ell * e_phi, ell * e_psi, e)
        J_tk = ca.horzcat(d_t * e_phi, d_t * e_psi, ca.SX.zeros(3))
        p_f, J_f = point(r_f)
        v_f = J_f @ qd + R @ (J_fk @ qkd)
        f_g, touching, dfdp, dfdv = _ground_force(ca, p_f, v_f, P, n_surf)
        gen += J_f.T @ f_g
        K_c += J_f.T @ dfdp @ J_f
        D_c += J_f.T @ dfdv @ J_f
        a_sag = ca.vertcat(0, ca.cos(phi), ca.sin(phi))
        t_b = LEG_SIDE[i] * a_sag
        f_t_b = thrust * t_b
        p_t, J_t = point(r_t)
        gen += J_t.T @ (R @ f_t_b)
        tau_r_b = -spin[i] * k_tau * thrust * t_b
        gen[3:6] += dw_dthd.T @ tau_r_b
        J_wk = ca.horzcat(ca.vertcat(1, 0, 0), a_sag, ca.vertcat(0, 0, 0))
        tau = -(J_fk.T @ (R.T @ f_g) + J_tk.T @ f_t_b + J_wk.T @ tau_r_b)
        feet.append(p_f)
        jac_check.append((J_f, ca.jacobian(p_f, q), J_t, ca.jacobian(p_t, q)))
        grfs.append(f_g)
        contact.append(touching)
        taus.append(tau)
        thr_pos.append(p_t)
        thrusts.append(thrust)
        jp_each.append(tau * qkd)
    for j in range(4):
        p_s, J_s = point(skids[j])
        f_s, _, dfdp, dfdv = _ground_force(ca, p_s, J_s @ qd, P, n_surf)
        gen += J_s.T @ f_s
        K_c += J_s.T @ dfdp @ J_s
        D_c += J_s.T @ dfdv @ J_s
        skid_f.append(f_s)

    qdd = ca.solve(M, gen - h)
    xdot = ca.vertcat(qd, qdd)
    jp = ca.vertcat(*jp_each)
    p_joint_pos = ca.sum1(ca.fmax(jp, 0))
    p_joint_net = ca.sum1(jp)
    k_ind = 1.0 / (fom * ca.sqrt(2 * rho * area))
    p_thrust = sum(k_ind * t * ca.sqrt(t) for t in thrusts)
    power = ca.vertcat(p_joint_pos, p_joint_net, p_thrust)

    def fun(name, ins, outs, *names):
        outs = [ca.densify(ca.cse(o)) for o in outs]
        return ca.Function(name, ins, outs, *names)

    f_fun = fun("rom_f", [x, u, P], [xdot])
    fns = {"rom_f": f_fun}
    fns["rom_mh"] = fun("rom_mh", [x, P], [M, h])
    fns["rom_out"] = fun(
        "rom_out",
        [x, u, P],
        [
            ca.horzcat(*feet),
            ca.horzcat(*grfs),
            ca.vertcat(*contact),
            ca.vertcat(*taus),
            power,
            ca.horzcat(*thr_pos),
            ca.horzcat(*skid_f),
            ca.horzcat(*[pos + R @ hp for hp in hips]),
            jp,
            ca.vertcat(*thrusts),
            qdd,
        ],
        ["x", "u", "p"],
        ["foot", "grf", "contact", "tau", "power", "thruster", "skid", "hip", "jp", "thrust", "qdd"],
    )
    fns["rom_W"] = fun("rom_W", [x, u, P], [M, K_c, D_c])
    fns["rom_wb"] = ca.Function("rom_wb", [x], [w_b, w_b_from_R])  # symbolic only (tests)
    # analytic point Jacobians [I, dR/dtheta_k r] against ca.jacobian (symbolic only, tests)
    fns["rom_jcheck"] = ca.Function(
        "rom_jcheck", [x, u, P], [ca.vertcat(*[a for a, _, c, _ in jac_check], *[c for _, _, c, _ in jac_check]),
                                   ca.vertcat(*[b for _, b, _, _ in jac_check], *[d for _, _, _, d in jac_check])]
    )

    # one integration step
    if integrator == "rk4":
        k1 = xdot
        k2 = f_fun(x + dt / 2 * k1, u, P)
        k3 = f_fun(x + dt / 2 * k2, u, P)
        k4 = f_fun(x + dt * k3, u, P)
        x_new = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    else:
        # ROS2 as a W-method: J ~ [[0, I], [M^-1 K_c, M^-1 D_c]] (contact terms, the stiff part).
        gam = 1.0 + 1.0 / math.sqrt(2.0)
        S = M - gam * dt * D_c - (gam * dt) ** 2 * K_c

        def wsolve(r):
            rq, rv = r[0:6], r[6:12]
            kv = ca.solve(S, M @ rv + gam * dt * (K_c @ rq))
            return ca.vertcat(rq + gam * dt * kv, kv)

        if integrator == "ros2":
            k1 = wsolve(xdot)
            k2 = wsolve(f_fun(x + dt * k1, u, P) - 2 * k1)
            x_new = x + dt * (1.5 * k1 + 0.5 * k2)
        else:  # linearly implicit Euler: W k = f(x) with gamma = 1
            gam = 1.0
            S = M - dt * D_c - dt**2 * K_c
            x_new = x + dt * wsolve(xdot)
    ok = ca.cos(th[1]) > cos_lim
    x_next = ca.if_else(ok, x_new, x)
    step = fun("rom_step", [x, u, P], [x_next, power])
    fns["rom_step"] = step

    # compiled chunks with u and p held: x_next and energy over the chunk
    X0 = ca.MX.sym("x", NX)
    U0 = ca.MX.sym("u", NU)
    P0 = ca.MX.sym("p", P.shape[0])
    for n in ADV_CHUNKS:
        acc = step.mapaccum(f"rom_acc{n}", n)
        Xs, PW = acc(X0, ca.repmat(U0, 1, n), ca.repmat(P0, 1, n))
        fns[f"rom_adv{n}"] = ca.Function(f"rom_adv{n}", [X0, U0, P0], [Xs[:, n - 1], (PW @ ca.DM.ones(n, 1)) * P0[_I["dt"]]])
    Us = ca.MX.sym("U", NU, SEQ_LEN)
    acc = step.mapaccum("rom_accseq", SEQ_LEN)
    Xs, PW = acc(X0, Us, ca.repmat(P0, 1, SEQ_LEN))
    fns["rom_seq"] = ca.Function("rom_seq", [X0, Us, P0], [Xs, PW])

    # closed-loop trot (sim/gait.py), controller every n_ctrl steps (ZOH); z = [x; t]
    from mmplan.sim.gait import N_GAIT_PARAMS, trot_controller_sx

    G = ca.SX.sym("g", N_GAIT_PARAMS)
    t = ca.SX.sym("t")
    u_tr = trot_controller_sx(ca, t, x, G, hips, P[_I["lmin"]], P[_I["lmax"]])
    fns["rom_trot_u"] = fun("rom_trot_u", [t, x, P, G], [u_tr])
    u_fun = fns["rom_trot_u"]
    for n_ctrl in TROT_CTRL_STEPS:
        adv = fns[f"rom_adv{n_ctrl}"]
        zs = ca.MX.sym("z", NX + 1)
        Ps = ca.MX.sym("p", P.shape[0])
        Gs = ca.MX.sym("g", N_GAIT_PARAMS)
        u_mx = u_fun(zs[NX], zs[0:NX], Ps, Gs)
        xn, en = adv(zs[0:NX], u_mx, Ps)
        tstep = ca.Function(f"rom_trot_period{n_ctrl}", [zs, Ps, Gs], [ca.vertcat(xn, zs[NX] + n_ctrl * Ps[_I["dt"]]), en])
        Z0 = ca.MX.sym("z", NX + 1)
        G0 = ca.MX.sym("g", N_GAIT_PARAMS)
        acc = tstep.mapaccum(f"rom_acctrot{n_ctrl}", TROT_SEQ)
        Zs, PW = acc(Z0, ca.repmat(P0, 1, TROT_SEQ), ca.repmat(G0, 1, TROT_SEQ))
        fns[f"rom_trot_seq{n_ctrl}"] = ca.Function(f"rom_trot_seq{n_ctrl}", [Z0, P0, G0], [Zs, PW])
    return fns


# ---------------------------------------------------------------------------
# compilation cache
# ---------------------------------------------------------------------------

_LIB_LOCK = threading.Lock()
_LIBS: dict[tuple[int, str, bool], dict] = {}


def cache_dir() -> Path:
    """Directory of compiled model libraries (``$MMPLAN_CACHE_DIR`` or ``~/.cache/mmplan``)."""
    env = os.environ.get("MMPLAN_CACHE_DIR")
    if env:
        return Path(env)
    home = Path.home() / ".cache" / "mmplan"
    try:
        home.mkdir(parents=True, exist_ok=True)
        if os.access(home, os.W_OK):
            return home
    except OSError:
        pass
    return Path(tempfile.gettempdir()) / "mmplan-cache"


def source_key(n_surf: int, integrator: str) -> str:
    import casadi as ca

    import inspect

    from mmplan.sim import gait

    h = hashlib.sha256()
    for fn in (_rot_zyx, _leg_dir, _ground_force, _build_symbolic, gait.trot_controller_sx):
        h.update(inspect.getsource(fn).encode())
    h.update(repr((_I, N_BASE_PARAMS, gait.N_GAIT_PARAMS, ADV_CHUNKS, SEQ_LEN, TROT_CTRL_STEPS, TROT_SEQ, LEG_SIDE, gait.TROT_OFFSETS, _BIG)).encode())
    h.update(repr(_FUNCTION_NAMES).encode())
    h.update(f"{ca.__version__}|{n_surf}|{integrator}|{sys.platform}|{' '.join(cflags())}".encode())
    return h.hexdigest()[:16]


_FUNCTION_NAMES = ["rom_f", "rom_mh", "rom_out", "rom_W", "rom_step", "rom_seq", "rom_trot_u"] + [f"rom_trot_seq{n}" for n in TROT_CTRL_STEPS] + [f"rom_adv{n}" for n in ADV_CHUNKS]


def cflags() -> list[str]:
    """Compiler flags (``$MMPLAN_ROM_CFLAGS``, default ``-O2``; no -ffast-math: NaN checks must work)."""
    return os.environ.get("MMPLAN_ROM_CFLAGS", "-O2").split()


@dataclass(frozen=True)
class CompileUnit:
    """Functions to generate as one C file and compile into one shared library."""

    fns: dict
    names: tuple[str, ...]
    so_path: Path
    flags: tuple[str, ...]


def compile_units(units: Sequence[CompileUnit]) -> list[bool]:
    """Generate every unit's C and compile the units concurrently (one gcc each: the machine's
    cores share the first build); each library lands atomically at its ``so_path`` and stale
    builds sharing its prefix are removed.  False for a unit gcc could not build (with a warning)."""
    import casadi as ca

    ok = []
    with contextlib.ExitStack() as stack:
        jobs = []
        for unit in units:
            unit.so_path.parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(dir=unit.so_path.parent)))
            cg = ca.CodeGenerator("gen.c", {"with_header": False})
            for key in unit.names:
                cg.add(unit.fns[key])
            cg.generate(str(tmp) + os.sep)
            cmd = ["gcc", *unit.flags, "-fPIC", "-shared", str(tmp / "gen.c"), "-o", str(tmp / "gen.so"), "-lm"]
            try:
                jobs.append((unit, tmp, subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)))
            except OSError as exc:
                jobs.append((unit, tmp, exc))
        for unit, tmp, job in jobs:
            if isinstance(job, OSError):
                err = str(job)
            else:
                try:
                    _, stderr = job.communicate(timeout=900)
                    err = "" if job.returncode == 0 else stderr.decode(errors="replace")[-300:]
                except subprocess.TimeoutExpired:
                    job.kill()
                    err = "gcc timed out"
            if err:
                warnings.warn(f"mmplan: compiling generated C failed ({err}); using the CasADi VM (slower)")
                ok.append(False)
                continue
            os.replace(tmp / "gen.so", unit.so_path)  # atomic: concurrent builders never see a half-written file
            prefix = unit.so_path.name.rsplit("_", 1)[0] + "_"
            for old in unit.so_path.parent.glob(prefix + "*.so"):  # stale builds of older sources
                if old != unit.so_path:
                    try:
                        old.unlink()
                    except OSError:
                        pass
            ok.append(True)
    return ok


def library_path(n_surf: int, integrator: str) -> Path:
    return cache_dir() / f"rom_{integrator}_s{n_surf}_{source_key(n_surf, integrator)}.so"


def pending_unit(n_surf: int, integrator: str) -> Optional[CompileUnit]:
    """The model library's compile unit if it still has to be built (so another build can run it alongside)."""
    if os.environ.get("MMPLAN_ROM_NO_COMPILE") == "1" or (n_surf, integrator, False) in _LIBS:
        return None
    so_path = library_path(n_surf, integrator)
    if so_path.exists():
        return None
    return CompileUnit(_build_symbolic(n_surf, integrator), tuple(_FUNCTION_NAMES), so_path, tuple(cflags()))


def model_functions(n_surf: int, integrator: str) -> dict:
    """Compiled (cached) CasADi functions of the model; built and compiled on first use.

    ``MMPLAN_ROM_NO_COMPILE=1`` gives the uncompiled SX functions (CasADi VM).
    """
    import casadi as ca

    use_vm = os.environ.get("MMPLAN_ROM_NO_COMPILE") == "1"
    key = (n_surf, integrator, use_vm)
    with _LIB_LOCK:
        if key in _LIBS:
            return _LIBS[key]
        fns: Optional[dict] = None
        if use_vm:
            fns = _build_symbolic(n_surf, integrator)
        else:
            so_path = library_path(n_surf, integrator)
            if not so_path.exists():
                sym = _build_symbolic(n_surf, integrator)
                if not compile_units([CompileUnit(sym, tuple(_FUNCTION_NAMES), so_path, tuple(cflags()))])[0]:
                    fns = sym
            if fns is None:
                fns = {k: ca.external(k, str(so_path)) for k in _FUNCTION_NAMES}
        _LIBS[key] = fns
        return fns


def symbolic_functions(n_surf: int = 2, integrator: str = "ros2") -> dict:
    """The uncompiled SX functions (for tests: Jacobians, comparison with the compiled code)."""
    return _build_symbolic(n_surf, integrator)


class Buffered:
    """A CasADi function called through ``buffer()`` with preallocated numpy arrays.

    Buffers must be flat (1-D) contiguous arrays; results are returned as
    column-major views shaped like the function's outputs.
    """

    def __init__(self, fn):
        self.fn = fn
        self.buf, self.trigger = fn.buffer()
        for i in range(fn.n_in()):
            if not fn.sparsity_in(i).is_dense():
                raise ModelError(f"{fn.name()}: input {i} is not dense")
        for i in range(fn.n_out()):
            if not fn.sparsity_out(i).is_dense():
                raise ModelError(f"{fn.name()}: output {i} is not dense")
        self.args = [np.zeros(fn.sparsity_in(i).numel()) for i in range(fn.n_in())]
        self.res = [np.zeros(fn.sparsity_out(i).numel()) for i in range(fn.n_out())]
        self.shapes = [fn.sparsity_out(i).shape for i in range(fn.n_out())]
        self.const = None  # the parameter array last copied into the buffer (identity check)
        for i, a in enumerate(self.args):
            self.buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self.buf.set_res(i, memoryview(r))

    def __call__(self, *args):
        for a, v in zip(self.args, args):
            if v is None:  # keep the value already in the buffer (constant parameters)
                continue
            if isinstance(v, np.ndarray) and v.ndim > 1:
                v = v.reshape(-1, order="F")
            a[:] = v
        self.trigger()
        return [r.reshape(shp, order="F") for r, shp in zip(self.res, self.shapes)]


# ---------------------------------------------------------------------------
# the model object
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Rollout:
    """Result of :meth:`ReducedOrderModel.rollout`.

    ``t_s`` (K+1,) times of the input switches, ``x`` (K+1, 12) states there,
    ``energy_J`` (K, 3) energy per input interval: [joint positive work,
    joint net work, thruster energy].
    """

    t_s: np.ndarray
    x: np.ndarray
    energy_J: np.ndarray


def _rot_np(th: np.ndarray) -> np.ndarray:
    r, p, y = th
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


class ReducedOrderModel:
    """The ROM for one parameter set and one list of walkable surfaces (see module docstring)."""

    def __init__(self, model_cfg: ModelConfig, surfaces: Sequence[Surface] = GROUND):
        if not isinstance(model_cfg, ModelConfig):
            raise ConfigError(f"ReducedOrderModel needs a ModelConfig, got {type(model_cfg).__name__}")
        self.cfg = model_cfg
        self.surfaces = _validate_surfaces(surfaces)
        self.n_surf = next(b for b in SURFACE_BUCKETS if b >= max(len(self.surfaces), 1))
        self.params = pack_params(model_cfg, self.surfaces, self.n_surf)
        self.dt = float(model_cfg.dt_s)
        self.mass_kg = float(model_cfg.mass_kg)
        self.inertia = np.diag(np.asarray(model_cfg.inertia_kgm2, dtype=float))
        self.gravity_mps2 = float(model_cfg.gravity_mps2)
        self.hips_body = np.asarray(model_cfg.hips_m, dtype=float)
        self.pitch_limit_rad = float(model_cfg.pitch_limit_rad)
        self._fns: Optional[dict] = None
        self._buffered: dict[str, Buffered] = {}
        self.last_energy_J = np.zeros(3)
        self._chunk_plans: dict[int, tuple[int, ...]] = {}
        self._cos_limit = math.cos(self.pitch_limit_rad)

    # -- compiled functions (lazy) ------------------------------------------
    def _fn(self, name: str) -> Buffered:
        b = self._buffered.get(name)
        if b is None:
            if self._fns is None:
                self._fns = model_functions(self.n_surf, self.cfg.integrator)
            b = self._buffered[name] = Buffered(self._fns[name])
        return b

    # -- checks ---------------------------------------------------------------
    def check_state(self, x: np.ndarray, t_s: Optional[float] = None) -> None:
        pitch = x.item(4)
        if math.isfinite(x.sum().item()) and -self.pitch_limit_rad < pitch < self.pitch_limit_rad:
            return
        when = f" at t = {t_s:.4f} s" if t_s is not None else ""
        if not np.all(np.isfinite(x)):
            raise ModelError(f"ROM state became non-finite{when}: {np.array2string(x, precision=3)}")
        raise ModelError(
            f"pitch {math.degrees(pitch):.1f} deg{when} is beyond the limit +-{math.degrees(self.pitch_limit_rad):.1f} deg: "
            "ZYX Euler angles are singular at +-90 deg, the reduced-order model cannot continue"
        )

    @staticmethod
    def _as(v, n: int, what: str) -> np.ndarray:
        a = np.asarray(v, dtype=float).reshape(-1)
        if a.shape != (n,):
            raise ModelError(f"{what} must have {n} entries, got shape {np.shape(v)}")
        return a

    # -- dynamics -------------------------------------------------------------
    def xdot(self, x, u) -> np.ndarray:
        """State derivative f(x, u) (12,)."""
        x, u = self._as(x, NX, "x"), self._as(u, NU, "u")
        return self._fn("rom_f")(x, u, self.params)[0].reshape(-1).copy()

    def mass_matrix(self, x) -> np.ndarray:
        """M(q_d) (6,6)."""
        return self._fn("rom_mh")(self._as(x, NX, "x"), self.params)[0].copy()

    def bias(self, x) -> np.ndarray:
        """h(q_d, qdot_d) (6,): Coriolis, centrifugal and gravity terms."""
        return self._fn("rom_mh")(self._as(x, NX, "x"), self.params)[1].reshape(-1).copy()

    def _chunks(self, n: int) -> tuple[int, ...]:
        plan = self._chunk_plans.get(n)
        if plan is None:
            plan, left = [], n
            while left > 0:
                c = next(c for c in ADV_CHUNKS if c <= left)
                plan.append(c)
                left -= c
            plan = self._chunk_plans[n] = tuple(plan)
        return plan

    def advance_with_energy(self, x, u, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Integrate ``n_steps`` steps with ``u`` held; returns (x_next, energy_J (3,)).

        energy_J = [joint positive work, joint net work, thruster energy] over the interval.
        """
        x = np.array(x, dtype=float).reshape(-1)
        u = np.asarray(u, dtype=float).reshape(-1)
        if x.shape[0] != NX or u.shape[0] != NU:
            raise ModelError(f"x must have {NX} entries and u {NU}, got {np.shape(x)} and {np.shape(u)}")
        n = int(n_steps)
        if n < 0 or n != n_steps:
            raise ModelError(f"n_steps must be a non-negative integer, got {n_steps!r}")
        self.check_state(x)
        energy = np.zeros(3)
        for chunk in self._chunks(n):
            fn = self._fn(f"rom_adv{chunk}")
            if fn.const is not self.params:
                fn.const = self.params
                res = fn(x, u, self.params)
            else:
                res = fn(x, u, None)
            x = res[0].reshape(-1).copy()
            energy += res[1].reshape(-1)
        self.check_state(x)
        self.last_energy_J = energy
        return x, energy

    def advance(self, x, u, n_steps: int) -> np.ndarray:
        """Integrate ``n_steps`` integration steps with ``u`` held (zero-order hold)."""
        return self.advance_with_energy(x, u, n_steps)[0]

    def rollout(self, x0, U, steps_per_input: int, t0_s: float = 0.0) -> Rollout:
        """Run a schedule: row k of ``U`` (K, 28) is held for ``steps_per_input`` steps.

        Compiled in chunks of ``SEQ_LEN`` integration steps; raises ModelError
        (with the time) on a singular or non-finite state.
        """
        x = self._as(x0, NX, "x0").copy()
        U = np.asarray(U, dtype=float)
        if U.ndim != 2 or U.shape[1] != NU:
            raise ModelError(f"U must have shape (K, {NU}), got {U.shape}")
        s = int(steps_per_input)
        if s < 1:
            raise ModelError(f"steps_per_input must be >= 1, got {steps_per_input}")
        self.check_state(x, t0_s)
        K = U.shape[0]
        n_total = K * s
        fn = self._fn("rom_seq")
        xs = np.empty((K + 1, NX))
        xs[0] = x
        energy = np.zeros((K, 3))
        dt = self.dt
        done = 0
        while done < n_total:
            idx = np.arange(done, done + SEQ_LEN)
            rows = np.minimum(idx // s, K - 1)
            Xs, PW = fn(x, U[rows].T, self.params)
            n_valid = min(SEQ_LEN, n_total - done)
            steps = idx[:n_valid]
            np.add.at(energy, rows[:n_valid], PW[:, :n_valid].T * dt)
            ends = np.nonzero((steps + 1) % s == 0)[0]
            xs[(steps[ends] + 1) // s] = Xs[:, ends].T
            x_last = Xs[:, n_valid - 1].copy()
            bad = ~np.all(np.isfinite(Xs[:, :n_valid]), axis=0) | (np.abs(Xs[4, :n_valid]) >= self.pitch_limit_rad)
            if np.any(bad):
                k = int(np.argmax(bad))
                self.check_state(Xs[:, k].copy(), t0_s + (done + k + 1) * dt)
            x = x_last
            done += n_valid
        return Rollout(t_s=t0_s + np.arange(K + 1) * s * dt, x=xs, energy_J=energy)

    def trot_input(self, t_s: float, x, gait) -> np.ndarray:
        """The compiled trot controller's input u(t, x) (28,) for a TrotGaitConfig."""
        from mmplan.sim.gait import pack_gait

        return self._fn("rom_trot_u")(t_s, self._as(x, NX, "x"), self.params, pack_gait(gait, self.static_sink_m()))[0].reshape(-1).copy()

    def static_sink_m(self) -> float:
        """Spring compression of a foot carrying half the weight (two-foot support)."""
        return self.mass_kg * self.gravity_mps2 / (2 * self.cfg.ground.k_p_N_per_m)

    def trot_rollout(self, x0, gait, duration_s: float, t0_s: float = 0.0) -> Rollout:
        """Closed-loop trot (sim/gait.py) from ``x0`` for ``duration_s``, compiled end to end.

        The controller runs every ``gait.control_period_s`` (a whole number of
        integration steps in ``TROT_CTRL_STEPS``; zero-order hold); states are
        returned at those control instants and ``energy_J`` holds each control
        period's energies.
        """
        from mmplan.sim.gait import pack_gait

        x = self._as(x0, NX, "x0").copy()
        self.check_state(x, t0_s)
        gp = pack_gait(gait, self.static_sink_m())
        n_ctrl = int(round(gait.control_period_s / self.dt))
        if n_ctrl not in TROT_CTRL_STEPS or abs(n_ctrl * self.dt - gait.control_period_s) > 1e-9:
            raise ModelError(
                f"trot control period {gait.control_period_s} s must be {list(TROT_CTRL_STEPS)} integration steps of {self.dt} s"
            )
        K = int(round(duration_s / (self.dt * n_ctrl)))
        fn = self._fn(f"rom_trot_seq{n_ctrl}")
        z = np.concatenate([x, [t0_s]])
        xs = np.empty((K + 1, NX))
        ts = np.empty(K + 1)
        xs[0], ts[0] = x, t0_s
        energy = np.zeros((K, 3))
        done = 0
        while done < K:
            Zs, E = fn(z, self.params, gp)
            n = min(TROT_SEQ, K - done)
            bad = ~np.all(np.isfinite(Zs[:NX, :n]), axis=0) | (np.abs(Zs[4, :n]) >= self.pitch_limit_rad)
            if np.any(bad):
                k = int(np.argmax(bad))
                self.check_state(Zs[:NX, k].copy(), float(Zs[NX, k]))
            xs[done + 1 : done + 1 + n] = Zs[:NX, :n].T
            ts[done + 1 : done + 1 + n] = Zs[NX, :n]
            energy[done : done + n] = E[:, :n].T
            z = Zs[:, n - 1].copy()
            done += n
        return Rollout(t_s=ts, x=xs, energy_J=energy)

    # -- outputs and kinematics ----------------------------------------------
    def outputs(self, x, u) -> dict:
        """Forces, torques, powers and points at (x, u) (see module docstring)."""
        x, u = self._as(x, NX, "x"), self._as(u, NU, "u")
        r = self._fn("rom_out")(x, u, self.params)
        foot, grf, contact, tau, power, thr, skid, hip, jp, thrust, qdd = r
        return {
            "foot_W": foot.T.copy(),
            "grf_N": grf.T.copy(),
            "in_contact": contact.reshape(-1) > 0.5,
            "joint_torque_Nm": tau.reshape(-1).copy(),
            "joint_power_W": float(power[0, 0]),
            "joint_power_net_W": float(power[1, 0]),
            "thrust_power_W": float(power[2, 0]),
            "thruster_W": thr.T.copy(),
            "skid_grf_N": skid.T.copy(),
            "hip_W": hip.T.copy(),
            "joint_power_each_W": jp.reshape(-1).copy(),
            "thrust_N": thrust.reshape(-1).copy(),
            "accel": qdd.reshape(-1).copy(),
        }

    def rotation(self, x) -> np.ndarray:
        """Body-to-world rotation R(theta) (3,3)."""
        return _rot_np(self._as(x, NX, "x")[3:6])

    def hip_W(self, x) -> np.ndarray:
        """Hip positions in the world (4,3)."""
        x = self._as(x, NX, "x")
        return x[0:3] + self.hips_body @ _rot_np(x[3:6]).T

    def foot_body(self, q_k) -> np.ndarray:
        """Foot positions in the body frame (4,3) from joint coordinates (12,)."""
        q = self._as(q_k, 12, "q_k").reshape(4, 3)
        phi, psi, ell = q[:, 0], q[:, 1], q[:, 2]
        e = np.stack([-np.sin(psi), np.sin(phi) * np.cos(psi), -np.cos(phi) * np.cos(psi)], axis=1)
        return self.hips_body + ell[:, None] * e

    def foot_from_joints(self, x, q_k) -> np.ndarray:
        """Foot positions in the world (4,3) for body state x and joints q_k."""
        x = self._as(x, NX, "x")
        return x[0:3] + self.foot_body(q_k) @ _rot_np(x[3:6]).T

    def joints_from_foot_body(self, p_foot_body) -> np.ndarray:
        """Inverse kinematics: body-frame feet (4,3) -> q_k (12,) = per leg (phi, psi, l); (..., 4, 3) -> (..., 12).

        ``l = |d|``, ``psi = atan2(-d_x, sqrt(d_y^2 + d_z^2))``, ``phi = atan2(d_y, -d_z)``
        with ``d = p_foot - hip``; l is clamped to [leg_length_min_m, leg_length_max_m]
        (the direction is kept).
        """
        p = np.asarray(p_foot_body, dtype=float)
        if p.shape[-2:] != (4, 3):
            raise ModelError(f"p_foot_body must have shape (4, 3) (or (..., 4, 3)), got {p.shape}")
        d = p - self.hips_body
        ell = np.linalg.norm(d, axis=-1)
        psi = np.arctan2(-d[..., 0], np.hypot(d[..., 1], d[..., 2]))
        phi = np.arctan2(d[..., 1], -d[..., 2])
        ell = np.clip(ell, self.cfg.leg_length_min_m, self.cfg.leg_length_max_m)
        return np.stack([phi, psi, ell], axis=-1).reshape(*p.shape[:-2], 12)

    def standing_state(self, height_m: Optional[float] = None) -> tuple[np.ndarray, np.ndarray]:
        """Standing at rest on the surface under the origin: COM ``height_m`` above it.

        Feet straight under the hips; leg lengths include the static spring
        compression ``m g / (4 k_p)`` so the state is (up to the damper) an equilibrium.
        """
        h = self.cfg.stand_leg_length_m if height_m is None else float(height_m)
        z0 = self.surface_height(0.0, 0.0)
        pen = self.mass_kg * self.gravity_mps2 / (4 * self.cfg.ground.k_p_N_per_m)
        feet_b = self.hips_body.copy()
        feet_b[:, 2] = -h - pen
        q_k = self.joints_from_foot_body(feet_b)
        if np.any(np.abs(q_k[2::3] - np.linalg.norm(feet_b - self.hips_body, axis=1)) > 1e-12):
            raise ModelError(f"standing height {h} m needs legs outside [{self.cfg.leg_length_min_m}, {self.cfg.leg_length_max_m}] m")
        x0 = np.zeros(NX)
        x0[2] = z0 + h
        u0 = np.concatenate([q_k, np.zeros(12), np.zeros(4)])
        return x0, u0

    def surface_height(self, x_m: float, y_m: float) -> float:
        """Height of the highest surface whose rectangle contains (x, y) (-inf if none)."""
        zs = [z for z, (x0, y0, x1, y1) in self.surfaces if x0 <= x_m <= x1 and y0 <= y_m <= y1]
        return max(zs) if zs else -math.inf

    def hover_thrust_N(self) -> float:
        """Thrust per rotor that balances gravity with the legs folded out."""
        return self.mass_kg * self.gravity_mps2 / 4.0

    def rotor_power_W(self, thrust_N) -> np.ndarray:
        """Momentum-theory power T^1.5 / (FM sqrt(2 rho A)) of one rotor (elementwise)."""
        r = self.cfg.rotor
        area = math.pi * (r.diameter_m / 2) ** 2
        t = np.clip(np.asarray(thrust_N, dtype=float), 0.0, r.max_thrust_N)
        return t**1.5 / (r.figure_of_merit * math.sqrt(2 * r.air_density_kg_per_m3 * area))
