"""Reduced-order model (ROM) of a legged-aerial quadruped, in CasADi.

Paper section II: one rigid body (all mass) with four massless 3-DOF virtual
legs; each leg carries a thruster at a fixed distance along it.

API (the control code relies on exactly this)
----------------------------------------------
``from mmplan.sim.rom import ReducedOrderModel`` (``LEG_NAMES`` from ``mmplan.sim.rom_params``) with
``LEG_NAMES = ("FL", "FR", "HL", "HR")``.

* state ``x`` (20,): ``[p_b (3, m), theta_b = (roll, pitch, yaw) ZYX (3, rad),
  pdot_b (3, m/s), thetadot_b (3, rad/s), z (8, m)]``; ``R(theta) = Rz(yaw) Ry(pitch) Rx(roll)``
  maps body to world; ``z`` is each foot's bristle deflection (z_x, z_y) along world x and y
  (``X.bristle``; the rigid body is ``X.body``, the first 12).
* input ``u`` (28,): ``[q_k (12): per leg (phi, psi, l) in LEG_NAMES order,
  qdot_k (12), thrust_N (4, per leg, along the thrust axis, clamped to
  [0, rotor.max_thrust_N])]``.
* ``rom = ReducedOrderModel(model_cfg, surfaces=((0.0, (-inf, -inf, inf, inf)),), power_model=None, friction=None)``;
  each surface is ``(z_m, (xmin, ymin, xmax, ymax))``: a flat walkable top; ``friction``
  one ``(mu_s, mu_c)`` a surface (None: the model's ``ground.mu_s`` / ``mu_c`` on all);
  ``power_model`` (:class:`PowerModelConfig`, default the experiment's default
  ``CostConfig().power_model``) gives the actuator data and the kind whose
  columns ``rom.energy_columns`` / ``rom.total_energy_J`` pick (see Energy).
* ``rom.dt`` integration step (s); ``rom.advance(x, u, n_steps) -> x_next``
  (zero-order hold of ``u``, compiled C, a few tens of microseconds a call);
  ``rom.advance_with_energy`` also returns the energies of that interval.
* ``rom.rollout(x0, U, steps_per_input) -> Rollout`` runs a whole input
  schedule in compiled chunks.
* ``rom.outputs(x, u) -> dict`` of numpy arrays: ``foot_W`` (4,3), ``grf_N``
  (4,3) ground force on each foot (world), ``in_contact`` (4,) bool,
  ``joint_torque_Nm`` (12,), ``joint_power_W`` (scalar, see Energy),
  ``thrust_power_W`` (scalar), ``joint_power_electrical_W``,
  ``thrust_power_electrical_W``, ``power_W`` (5,) all of them in ``E`` order,
  ``thruster_W`` (4,3), plus ``joint_power_net_W``,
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
``d > 0`` else 0.  Tangentially, at the landing skids, ``u_x = -(mu_c + (mu_s - mu_c)
exp(-pdot_x^2/v_s^2)) u_z sgn(pdot_x) - mu_v pdot_x`` (and the same along y), with
``sgn(v) ~ tanh(v / v_reg)`` (``ground.sign_velocity_mps``; 0 = exact sign), and at the
feet the same by default.  With ``ground.foot_contact: bristle`` (a compiled variant) the
same Stribeck curve is the sliding limit of an elasto-plastic bristle at each foot (a
state ``z`` per foot and axis, ``sim.rom_model._foot_force``): ``u_x = -u_z (sigma_0 z_x
+ sigma_1 dz_x/dt) - mu_v pdot_x``, a spring of stiffness ``sigma_0 u_z`` that holds any
force up to (nearly) ``mu_s u_z`` with no sliding, and eq. 3 with the exact sign once the
foot slides (``ground.bristle_*``).  Massless position-driven legs cannot absorb a
mismatch between stance feet; the bristle can (docs/simulation.md).  With the regularised
contact the bristle states stay 0.  The surface
under a point is the highest one whose xy rectangle contains it and whose top
is at most ``ground.max_penetration_m`` above it (the later one at equal
height, so a patch listed after the ground overrides it); mu_s and mu_c are
that surface's.

Integration
-----------
The friction slope ``mu N / v_reg`` of a skid, the bristle damping ``sigma_1 N`` and
the bristle's plastic rate at a sliding foot, acting on the small effective mass of a
foot (body mass plus the rotational inertia seen through a 0.35 m lever,
about 0.3 kg), make the system stiff: explicit RK4 would need dt <~ 1e-5 s for
``v_reg = 1e-4 m/s``, and a linearisation about a sliding velocity (slope ~ 0)
lets a step jump through v = 0 and chatter.  The default is therefore the
L-stable, second-order linearly implicit Rosenbrock method ROS2 (Verwer,
Spee, Blom & Hundsdorfer 1999, gamma = 1 + 1/sqrt 2) used as a W-method:
``W k1 = f(x)``, ``W k2 = f(x + dt k1) - 2 k1``, ``x+ = x + dt (3 k1 + k2) / 2``
with ``W = I - gamma dt J`` and ``J = [[0, I], [M^-1 K_c, M^-1 D_c]]`` built
from the contact terms only (``K_c = sum J_c^T df/dp J_c``, ``D_c = sum J_c^T
df/dv J_c``, and for the bristles ``B_c = sum J_f^T df/dz``, ``Phi_v = d(dz/dt)/dqdot``,
``phi_z = d(dz/dt)/dz``), where the skids' friction entry of ``df/dv`` is the *secant* slope
``f(v)/v``: friction then acts as an implicit damper and a step can never
overshoot through v = 0 (the ROS2 stability function is positive for real
negative arguments).  The 20x20 solve reduces to one 6x6 solve
``(M - gamma dt D_c - gamma^2 dt^2 (K_c + B_c D_z Phi_v)) k_v = M r_v + gamma dt (K_c r_q + B_c D_z r_z)``
with the diagonal ``D_z = (1 - gamma dt phi_z)^-1`` (``sim.rom_model``).
Default dt = 2.5e-4 s; halving it changes a 5 s trot by 3.7 mm (position),
3.8 mrad (attitude) and 0.7 % (joint energy), with the bristles by 0.36 mm, 0.65 mrad and
1.2 % (tests/sim/test_rom_convergence.py: tolerances 5 mm, 5 mrad, 3 %); on the bristles
a held push not at all (0.2 um/s creep either way) and a slide's acceleration by 1e-4
(tests/sim/test_contact.py).  ``integrator: lie`` (linearly implicit Euler,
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
``P_t = sum_i T_i^1.5 / (FM sqrt(2 rho A))``.  The electrical joint and rotor
powers of ``sim.power_model`` (actuator data in the parameter vector) are
computed alongside.  Every power vector and energy array has the five
columns of ``sim.rom_params.E``: [joint positive work, joint net work, rotor
shaft, joint electrical, rotor electrical]; ``energy_columns(kind)`` says
which joint and rotor column a power-model kind integrates.

Singularity
-----------
ZYX angles are singular at pitch = +-90 deg.  A step that starts beyond
``pitch_limit_rad`` leaves the state unchanged (compiled code cannot raise),
and the Python side raises :class:`mmplan.errors.ModelError` naming the time
and pitch.  Non-finite states raise too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from mmplan.config import CostConfig
from mmplan.config_model import ModelConfig
from mmplan.config_power import PowerModelConfig
from mmplan.errors import ConfigError, ModelError
from mmplan.sim import power_model as pm
from mmplan.sim.rom_codegen import Buffered, model_functions
from mmplan.sim.rom_model import ADV_CHUNKS, SEQ_LEN, TROT_CTRL_STEPS, TROT_SEQ
from mmplan.sim.rom_params import GROUND, NU, NX, SURFACE_BUCKETS, E, Friction, Surface, X, energy_columns, pack_params, validate_friction, validate_surfaces


@dataclass(frozen=True)
class Rollout:
    """Result of :meth:`ReducedOrderModel.rollout`.

    ``t_s`` (K+1,) times of the input switches, ``x`` (K+1, 20) states there,
    ``energy_J`` (K, 5) energy per input interval, columns ``E``: [joint positive
    work, joint net work, rotor shaft, joint electrical, rotor electrical].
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

    def __init__(
        self,
        model_cfg: ModelConfig,
        surfaces: Sequence[Surface] = GROUND,
        power_model: Optional[PowerModelConfig] = None,
        friction: Optional[Sequence[Friction]] = None,
    ):
        if not isinstance(model_cfg, ModelConfig):
            raise ConfigError(f"ReducedOrderModel needs a ModelConfig, got {type(model_cfg).__name__}")
        if power_model is None:
            power_model = CostConfig().power_model  # CostConfig owns the default kind
        if not isinstance(power_model, PowerModelConfig):
            raise ConfigError(f"ReducedOrderModel needs a PowerModelConfig, got {type(power_model).__name__}")
        self.cfg = model_cfg
        self.power_model = power_model
        self.energy_columns = energy_columns(power_model.kind)  # (joint, rotor) columns of every energy array
        self.surfaces = validate_surfaces(surfaces)
        self.friction = validate_friction(friction, len(self.surfaces))  # () : the model's everywhere
        self.n_surf = next(b for b in SURFACE_BUCKETS if b >= max(len(self.surfaces), 1))
        self.params = pack_params(model_cfg, power_model, self.surfaces, self.n_surf, self.friction)
        self.dt = float(model_cfg.dt_s)
        self.mass_kg = float(model_cfg.mass_kg)
        self.inertia = np.diag(np.asarray(model_cfg.inertia_kgm2, dtype=float))
        self.gravity_mps2 = float(model_cfg.gravity_mps2)
        self.hips_body = np.asarray(model_cfg.hips_m, dtype=float)
        self.pitch_limit_rad = float(model_cfg.pitch_limit_rad)
        self._fns: Optional[dict] = None
        self._buffered: dict[str, Buffered] = {}
        self.last_energy_J = np.zeros(E.size)
        self._chunk_plans: dict[int, tuple[int, ...]] = {}
        self._cos_limit = math.cos(self.pitch_limit_rad)

    # -- compiled functions (lazy) ------------------------------------------
    def _fn(self, name: str) -> Buffered:
        b = self._buffered.get(name)
        if b is None:
            if self._fns is None:
                self._fns = model_functions(self.n_surf, self.cfg.integrator, self.cfg.ground.foot_contact)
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
        """State derivative f(x, u) (20,)."""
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
        """Integrate ``n_steps`` steps with ``u`` held; returns (x_next, energy_J (5,)), columns ``E``, over the interval."""
        x = np.array(x, dtype=float).reshape(-1)
        u = np.asarray(u, dtype=float).reshape(-1)
        if x.shape[0] != NX or u.shape[0] != NU:
            raise ModelError(f"x must have {NX} entries and u {NU}, got {np.shape(x)} and {np.shape(u)}")
        n = int(n_steps)
        if n < 0 or n != n_steps:
            raise ModelError(f"n_steps must be a non-negative integer, got {n_steps!r}")
        self.check_state(x)
        energy = np.zeros(E.size)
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
        energy = np.zeros((K, E.size))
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
        energy = np.zeros((K, E.size))
        done = 0
        while done < K:
            Zs, En = fn(z, self.params, gp)
            n = min(TROT_SEQ, K - done)
            bad = ~np.all(np.isfinite(Zs[:NX, :n]), axis=0) | (np.abs(Zs[4, :n]) >= self.pitch_limit_rad)
            if np.any(bad):
                k = int(np.argmax(bad))
                self.check_state(Zs[:NX, k].copy(), float(Zs[NX, k]))
            xs[done + 1 : done + 1 + n] = Zs[:NX, :n].T
            ts[done + 1 : done + 1 + n] = Zs[NX, :n]
            energy[done : done + n] = En[:, :n].T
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
            "joint_power_W": float(power[E.joint_mechanical_positive, 0]),
            "joint_power_net_W": float(power[E.joint_net, 0]),
            "thrust_power_W": float(power[E.rotor_shaft, 0]),
            "joint_power_electrical_W": float(power[E.joint_electrical, 0]),
            "thrust_power_electrical_W": float(power[E.rotor_electrical, 0]),
            "power_W": power.reshape(-1).copy(),
            "thruster_W": thr.T.copy(),
            "skid_grf_N": skid.T.copy(),
            "hip_W": hip.T.copy(),
            "joint_power_each_W": jp.reshape(-1).copy(),
            "thrust_N": thrust.reshape(-1).copy(),
            "accel": qdd.reshape(-1).copy(),
        }

    def total_energy_J(self, energy_J: np.ndarray) -> np.ndarray:
        """Joint plus rotor energy of the power model's kind, over the last axis of an energy array (..., 5)."""
        j, r = self.energy_columns
        return energy_J[..., j] + energy_J[..., r]

    def rotation(self, x) -> np.ndarray:
        """Body-to-world rotation R(theta) (3,3)."""
        return _rot_np(self._as(x, NX, "x")[3:6])

    def hip_W(self, x) -> np.ndarray:
        """Hip positions in the world (4,3)."""
        x = self._as(x, NX, "x")
        return x[X.pos] + self.hips_body @ _rot_np(x[X.theta]).T

    def foot_body(self, q_k) -> np.ndarray:
        """Foot positions in the body frame (4,3) from joint coordinates (12,)."""
        q = self._as(q_k, 12, "q_k").reshape(4, 3)
        phi, psi, ell = q[:, 0], q[:, 1], q[:, 2]
        e = np.stack([-np.sin(psi), np.sin(phi) * np.cos(psi), -np.cos(phi) * np.cos(psi)], axis=1)
        return self.hips_body + ell[:, None] * e

    def foot_from_joints(self, x, q_k) -> np.ndarray:
        """Foot positions in the world (4,3) for body state x and joints q_k."""
        x = self._as(x, NX, "x")
        return x[X.pos] + self.foot_body(q_k) @ _rot_np(x[X.theta]).T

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

    def friction_under(self, points_W) -> tuple[np.ndarray, np.ndarray]:
        """(mu_s, mu_c) arrays (shape ``points_W.shape[:-1]``) of the surface the ground model picks
        for each point (..., 3): the highest containing it at most ``max_penetration_m`` above it,
        the later at equal height; the model's coefficients where no surface is under a point."""
        p = np.asarray(points_W, dtype=float)
        g = self.cfg.ground
        mu_s, mu_c = np.full(p.shape[:-1], g.mu_s), np.full(p.shape[:-1], g.mu_c)
        z_best = np.full(p.shape[:-1], -math.inf)
        for k, (z, (x0, y0, x1, y1)) in enumerate(self.surfaces):
            win = (p[..., 0] >= x0) & (p[..., 0] <= x1) & (p[..., 1] >= y0) & (p[..., 1] <= y1) & (p[..., 2] >= z - g.max_penetration_m) & (z >= z_best)
            if self.friction:
                mu_s, mu_c = np.where(win, self.friction[k][0], mu_s), np.where(win, self.friction[k][1], mu_c)
            z_best = np.where(win, z, z_best)
        return mu_s, mu_c

    def surface_height(self, x_m: float, y_m: float) -> float:
        """Height of the highest surface whose rectangle contains (x, y) (-inf if none)."""
        zs = [z for z, (x0, y0, x1, y1) in self.surfaces if x0 <= x_m <= x1 and y0 <= y_m <= y1]
        return max(zs) if zs else -math.inf

    def hover_thrust_N(self) -> float:
        """Thrust per rotor that balances gravity with the legs folded out."""
        return self.mass_kg * self.gravity_mps2 / 4.0

    def rotor_power_W(self, thrust_N) -> np.ndarray:
        """Momentum-theory shaft power T^1.5 / (FM sqrt(2 rho A)) of one rotor (elementwise, thrust clamped as the ROM does)."""
        t = np.clip(np.asarray(thrust_N, dtype=float), 0.0, self.cfg.rotor.max_thrust_N)
        return pm.rotor_shaft_power_each_W(t, pm.rotor_params(self.cfg.rotor, self.power_model.rotor_drive))
