"""The one power model: battery power of the joints and rotors of the reduced-order model.

Pure functions of numpy arrays *and* of CasADi SX/MX expressions (the same
code builds the compiled ROM's power outputs and the Python-side checks).
Numpy inputs: joints on the last axis, ``tau_k``/``qdot_k`` (..., 12) in the
ROM's order (per leg FL, FR, HL, HR: phi, psi, l), ``leg_length_m`` (..., 4),
``thrust_N`` (..., 4).  CasADi inputs: column vectors (12, 1), (4, 1), (4, 1).
Actuator parameters come as :class:`JointActuatorParams` /
:class:`RotorParams`, whose fields are floats or CasADi symbols (so the
compiled ROM can keep them a run-time input); build them from the
configuration with :func:`joint_params` / :func:`rotor_params`.

Joints (``PowerModelConfig.kind == "electrical"``), per joint k
---------------------------------------------------------------
Generalised joint force ``tau_k`` (N m for the hip angles phi, psi; N for
the leg length l) and speed ``qdot_k`` (rad/s; m/s), mechanical output power
``p_k = tau_k qdot_k`` (W).  The actuator's output torque ``tau_out,k`` is
``tau_k`` for the hips and ``tau_k r(l)`` for the length: a knee motor drives
l through a thigh a and shank b, with lever ``r = dl/dgamma = a b sin(gamma) / l``
(gamma the interior knee angle, ``l^2 = a^2 + b^2 - 2 a b cos gamma``), so

    r(l)^2 = ((a + b)^2 - l^2) (l^2 - (a - b)^2) / (4 l^2)          [m^2/rad^2]

(rational in l: smooth, no square root; zero at full extension and full
fold, where the load runs through the straight links).  Motor current
``i_k = tau_out,k / (k_t N eta_g)`` and battery power

    P_k = max(p_k, 0) / eta_g + eta_r eta_g min(p_k, 0) + i_k^2 R      [W]

k_t torque constant (N m/A), N gear ratio, R winding resistance (Ohm), eta_g
gear efficiency, eta_r regeneration efficiency.  Driving, this is exactly
``V i`` of a DC motor (back-EMF power ``k_t N omega i = p / eta_g`` plus copper
loss).  Braking, the current is charged as if driving (``tau / (k_t N eta_g)``
rather than ``tau eta_g / (k_t N)``) and the copper loss is paid in full
instead of being covered by the braking work: an upper bound, the
conservative choice for a planner's cost.  eta_r = 0 (default): negative work
is lost, copper losses are always paid; eta_r = 1 and eta_g = 1 give
``P_k = p_k + i_k^2 R`` (all negative work returned, nothing else).

Joints (``kind == "mechanical"``, the paper's setting)
------------------------------------------------------
``P_j = sum_k max(tau_k qdot_k, 0)``: positive mechanical work of massless
legs, a lower bound on what any actuator draws.

Rotors
------
Shaft power by actuator-disk momentum theory with a figure of merit FM
(Leishman, *Principles of Helicopter Aerodynamics*, ch. 2-3), per rotor
``P_shaft,i = T_i^1.5 / (FM sqrt(2 rho A))`` (thrust T_i >= 0 in N, air density
rho, disk area A); electrical ``P_i = P_shaft,i / eta_d`` with the drive
efficiency eta_d = eta_motor eta_ESC.  ``mechanical`` keeps the shaft power.
The compiled ROM builds its power outputs from these functions
(``sim.rom_model``; rows named by ``sim.rom_params.E``).

Why max() stays exact
---------------------
``max(p, 0)`` is ``ca.fmax`` in CasADi: exact, piecewise linear, with a
one-sided derivative at p = 0 only.  A smoothed max would charge power at
rest (``softplus(0) > 0``) and bias every integral; the ROM differentiates
only its contact forces for the integrator's Jacobian, never the power, and a
gradient-based user sees a kink on the measure-zero set p = 0.  ``T^1.5`` is
written as ``if_else(T > 0, k T sqrt(T), 0)`` in CasADi: the ROM's arithmetic
(bit-identical energies), with the derivative 1.5 k sqrt(T) = 0 at T = 0 where
the bare form ``T sqrt(T)`` would give 0/0.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from mmplan.config_model import ModelConfig, RotorConfig
from mmplan.config_power import JointActuatorConfig, PowerModelConfig, RotorDriveConfig
from mmplan.errors import ConfigError

N_LEGS = 4
JOINTS_PER_LEG = 3  # phi (hip frontal), psi (hip sagittal), l (leg length, knee-driven)
LENGTH_COORD = 2  # index of l within a leg's (phi, psi, l)


class JointActuatorParams(NamedTuple):
    """Actuator constants as numbers or CasADi symbols (see :class:`JointActuatorConfig`)."""

    torque_constant_Nm_per_A: Any
    gear_ratio: Any
    winding_resistance_ohm: Any
    gear_efficiency: Any
    regeneration_efficiency: Any
    thigh_m: Any
    shank_m: Any

    @classmethod
    def from_vector(cls, v) -> "JointActuatorParams":
        """From the first ``len(JointActuatorParams._fields)`` entries of a parameter vector (e.g. an SX slice)."""
        return cls(*(v[i] for i in range(len(cls._fields))))


class RotorParams(NamedTuple):
    """Rotor constants as numbers or CasADi symbols."""

    figure_of_merit: Any
    air_density_kg_per_m3: Any
    disk_area_m2: Any
    drive_efficiency: Any

    @classmethod
    def from_vector(cls, v) -> "RotorParams":
        return cls(*(v[i] for i in range(len(cls._fields))))


def knee_segments_m(model: ModelConfig) -> tuple[float, float]:
    """(thigh, shank) of the two-segment leg behind the ROM's leg length.

    The thruster sits at the knee (``thruster_distance_m`` is the thigh) and
    the longest leg is thigh plus shank; the shortest reachable leg is then
    |shank - thigh|, which the model's ``leg_length_min_m`` must not undercut.
    """
    thigh = float(model.thruster_distance_m)
    shank = float(model.leg_length_max_m) - thigh
    if shank <= 0:
        raise ConfigError(
            f"model.leg_length_max_m = {model.leg_length_max_m} must exceed model.thruster_distance_m = {thigh} (the thigh)"
        )
    if model.leg_length_min_m < abs(shank - thigh) - 1e-12:
        raise ConfigError(
            f"model.leg_length_min_m = {model.leg_length_min_m} is below the shortest leg a {thigh} m thigh and "
            f"{shank} m shank can make ({abs(shank - thigh):.4g} m)"
        )
    return thigh, shank


def joint_params(actuator: JointActuatorConfig, model: ModelConfig) -> JointActuatorParams:
    """Numeric actuator constants of the configuration, with the knee linkage of ``model``."""
    thigh, shank = knee_segments_m(model)
    return JointActuatorParams(
        actuator.torque_constant_Nm_per_A,
        actuator.gear_ratio,
        actuator.winding_resistance_ohm,
        actuator.gear_efficiency,
        actuator.regeneration_efficiency,
        thigh,
        shank,
    )


def rotor_params(rotor: RotorConfig, drive: RotorDriveConfig) -> RotorParams:
    """Numeric rotor constants (disk area from the diameter)."""
    return RotorParams(
        rotor.figure_of_merit, rotor.air_density_kg_per_m3, math.pi * (rotor.diameter_m / 2.0) ** 2, drive.drive_efficiency
    )


# -- backend ---------------------------------------------------------------------


def _is_casadi(*xs) -> bool:
    return any(type(x).__module__.startswith("casadi") for x in xs)


def _fmax0(x):
    if _is_casadi(x):
        import casadi as ca

        return ca.fmax(x, 0)
    return np.maximum(x, 0.0)


def _fmin0(x):
    if _is_casadi(x):
        import casadi as ca

        return ca.fmin(x, 0)
    return np.minimum(x, 0.0)


def _sum(x):
    """Sum over joints / rotors: the column of a CasADi vector, the last axis of an array."""
    if _is_casadi(x):
        import casadi as ca

        return ca.sum1(x)
    return np.sum(x, axis=-1)


def _as_array(x) -> Any:
    return x if _is_casadi(x) else np.asarray(x, dtype=float)


# -- joints -----------------------------------------------------------------------


def leg_lengths_m(q_k):
    """The four leg lengths l out of the ROM's joint coordinates q_k (..., 12) or (12, 1)."""
    q_k = _as_array(q_k)
    return q_k[LENGTH_COORD :: JOINTS_PER_LEG] if _is_casadi(q_k) else q_k[..., LENGTH_COORD :: JOINTS_PER_LEG]


def knee_lever_sq_m2(leg_length_m, thigh_m, shank_m):
    """r(l)^2 = ((a + b)^2 - l^2)(l^2 - (a - b)^2) / (4 l^2), m^2 per rad^2, clamped at 0 outside [|a - b|, a + b]."""
    l2 = leg_length_m * leg_length_m
    num = ((thigh_m + shank_m) ** 2 - l2) * (l2 - (thigh_m - shank_m) ** 2)
    return _fmax0(num) / (4.0 * l2)


def output_torque_sq_Nm2(tau_k, leg_length_m, thigh_m, shank_m):
    """Squared actuator output torque per joint: tau^2 for the hips, (tau_l r(l))^2 for the knee."""
    tau_k, leg_length_m = _as_array(tau_k), _as_array(leg_length_m)
    lever_sq = knee_lever_sq_m2(leg_length_m, thigh_m, shank_m)
    if _is_casadi(tau_k, leg_length_m, lever_sq):
        import casadi as ca

        scale = ca.vertcat(*[e for i in range(N_LEGS) for e in (1, 1, lever_sq[i])])
        return tau_k * tau_k * scale
    ones = np.ones_like(lever_sq)
    scale = np.stack([ones, ones, lever_sq], axis=-1).reshape(np.shape(lever_sq)[:-1] + (N_LEGS * JOINTS_PER_LEG,))
    return tau_k * tau_k * scale


def joint_mechanical_power_each_W(tau_k, qdot_k):
    """p_k = tau_k qdot_k per joint (W): positive when the actuator does work."""
    return _as_array(tau_k) * _as_array(qdot_k)


def joint_mechanical_positive_power_W(tau_k, qdot_k):
    """The paper's P_j = sum_k max(tau_k qdot_k, 0) (W)."""
    return _sum(_fmax0(joint_mechanical_power_each_W(tau_k, qdot_k)))


def joint_copper_loss_each_W(tau_k, leg_length_m, act: JointActuatorParams):
    """Winding loss i_k^2 R with i_k = tau_out,k / (k_t N eta_g) per joint (W); paid at any speed."""
    k = act.torque_constant_Nm_per_A * act.gear_ratio * act.gear_efficiency
    return output_torque_sq_Nm2(tau_k, leg_length_m, act.thigh_m, act.shank_m) * (act.winding_resistance_ohm / (k * k))


def joint_electrical_power_each_W(tau_k, qdot_k, leg_length_m, act: JointActuatorParams):
    """P_k = max(p_k, 0)/eta_g + eta_r eta_g min(p_k, 0) + i_k^2 R per joint (W); see the module docstring."""
    p = joint_mechanical_power_each_W(tau_k, qdot_k)
    drive = _fmax0(p) / act.gear_efficiency + act.regeneration_efficiency * act.gear_efficiency * _fmin0(p)
    return drive + joint_copper_loss_each_W(tau_k, leg_length_m, act)


def joint_electrical_power_W(tau_k, qdot_k, leg_length_m, act: JointActuatorParams):
    """Battery power of all twelve joints (W)."""
    return _sum(joint_electrical_power_each_W(tau_k, qdot_k, leg_length_m, act))


# -- rotors -----------------------------------------------------------------------


def rotor_shaft_power_each_W(thrust_N, rp: RotorParams):
    """Momentum theory with FM: T^1.5 / (FM sqrt(2 rho A)) per rotor (W); negative thrust counts as 0.

    Evaluated as ``k T sqrt(T)`` with ``k = 1 / (FM sqrt(2 rho A))``, the arithmetic
    the ROM always used, so the mechanical energies stay bit for bit; in CasADi
    behind ``if_else(T > 0, ., 0)``, whose derivative at T = 0 is 0, not the 0/0 of
    d(T sqrt T)/dT.
    """
    t = _fmax0(_as_array(thrust_N))
    if _is_casadi(t, rp.figure_of_merit, rp.air_density_kg_per_m3, rp.disk_area_m2):
        import casadi as ca

        k = 1.0 / (rp.figure_of_merit * ca.sqrt(2 * rp.air_density_kg_per_m3 * rp.disk_area_m2))
        return ca.if_else(t > 0, k * t * ca.sqrt(t), 0)
    k = 1.0 / (rp.figure_of_merit * math.sqrt(2 * rp.air_density_kg_per_m3 * rp.disk_area_m2))
    return k * t * np.sqrt(t)


def rotor_shaft_power_W(thrust_N, rp: RotorParams):
    """Shaft power of all rotors (W)."""
    return _sum(rotor_shaft_power_each_W(thrust_N, rp))


def rotor_electrical_power_W(thrust_N, rp: RotorParams):
    """Battery power of all rotors: shaft power / (eta_motor eta_ESC) (W)."""
    return rotor_shaft_power_W(thrust_N, rp) / rp.drive_efficiency


# -- dispatch by PowerModelConfig.kind -------------------------------------------------


def joint_power_W(tau_k, qdot_k, leg_length_m, power: PowerModelConfig, model: ModelConfig):
    """Joint power the energy accounting integrates: electrical (default) or the paper's positive work."""
    if power.kind == "mechanical":
        return joint_mechanical_positive_power_W(tau_k, qdot_k)
    return joint_electrical_power_W(tau_k, qdot_k, leg_length_m, joint_params(power.joint, model))


def rotor_power_W(thrust_N, power: PowerModelConfig, model: ModelConfig):
    """Rotor power the energy accounting integrates: electrical (default) or shaft power."""
    rp = rotor_params(model.rotor, power.rotor_drive)
    if power.kind == "mechanical":
        return rotor_shaft_power_W(thrust_N, rp)
    return rotor_electrical_power_W(thrust_N, rp)
