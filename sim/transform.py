"""Legged <-> aerial transformations: set joint routines in fixed time (paper Fig. 7B/C).

Legged -> aerial ("raising the legs vertically upwards relative to the body,
which effectively crouches the robot until the landing gear touches the
floor, then ... the hip joints rotation and leg length adjustment to the UAV
configuration"):

1. crouch   (``transition.crouch_s``):  each foot moves straight up in the body
   frame to ``crouch_leg_length_m`` below its hip; the body sinks onto its
   landing skids and the feet leave the ground;
2. settle   (``settle_s``);
3. reorient (``reorient_s``): hip frontal angles to ±``fly_phi`` (legs out
   sideways, thrust axes up), hip sagittal to the UAV tilt, at crouch length
   (the feet stay above the skids: z = -l cos φ > skid depth);
4. extend   (``extend_s``):   leg length to ``flight_leg_length_m``;
5. settle; then the flight controller takes off.

Aerial -> legged is the reverse after landing: retract, reorient to the
ground, stand up (feet straight under the hips, body lifted to standing
height), settle.

The timings and lengths come from the ROM's ``ModelConfig.transition`` so the
simulated transformation is the one the cost calibration measured.  Each
routine is a function of time only: cosine-blended joint (or body-frame
foot) interpolation, with q̇ its exact derivative.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from mmplan.sim.control_fly import uav_joints


def _blend(s):
    """Cosine blend 0→1 over s ∈ [0, 1] and its derivative (s a number or an array)."""
    s = np.clip(s, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * s), 0.5 * np.pi * np.sin(np.pi * s)


@dataclass(frozen=True)
class Phase:
    name: str
    duration_s: float
    q_of: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]  # s in [0, 1] (shape S) -> (q_k, dq/ds), shape S + (12,)


class Routine:
    """A fixed-time sequence of joint phases."""

    def __init__(self, name: str, phases: list[Phase]):
        self.name = name
        self.phases = phases
        self.duration_s = float(sum(p.duration_s for p in phases))

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, str]:
        """(q_k, q̇_k, phase name) at time t_s since the routine started."""
        t = min(max(t_s, 0.0), self.duration_s)
        for p in self.phases:
            if t <= p.duration_s or p is self.phases[-1]:
                s = t / p.duration_s if p.duration_s > 0 else 1.0
                q, dq = p.q_of(min(s, 1.0))
                qd = dq / p.duration_s if (p.duration_s > 0 and t_s < self.duration_s) else np.zeros_like(dq)
                return q, qd, p.name
            t -= p.duration_s
        raise AssertionError("unreachable")

    def at_many(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``at`` for K times at once: (q_k (K, 12), q̇_k (K, 12))."""
        t_s = np.asarray(t_s, dtype=float)
        left = np.clip(t_s, 0.0, self.duration_s)  # time into the current phase, as ``at`` subtracts it
        q_out, qd_out = np.zeros((t_s.size, 12)), np.zeros((t_s.size, 12))
        todo = np.ones(t_s.size, dtype=bool)
        for p in self.phases:
            here = todo & ((left <= p.duration_s) | (p is self.phases[-1]))
            if here.any():
                s = left[here] / p.duration_s if p.duration_s > 0 else np.ones(int(here.sum()))
                q, dq = p.q_of(np.minimum(s, 1.0))
                qd = dq / p.duration_s if p.duration_s > 0 else np.zeros_like(dq)
                qd[t_s[here] >= self.duration_s] = 0.0
                q_out[here], qd_out[here] = q, qd
            todo &= ~here
            left = left - p.duration_s
        return q_out, qd_out

    def done(self, t_s: float) -> bool:
        return t_s >= self.duration_s


def _joint_phase(name: str, duration: float, q0: np.ndarray, q1: np.ndarray) -> Phase:
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)

    def q_of(s):
        b, db = _blend(s)
        return q0 + (q1 - q0) * np.asarray(b)[..., None], (q1 - q0) * np.asarray(db)[..., None]

    return Phase(name, duration, q_of)


def _hold(name: str, duration: float, q: np.ndarray) -> Phase:
    q = np.asarray(q, float)
    return Phase(name, duration, lambda s: (np.broadcast_to(q, np.shape(s) + q.shape).copy(), np.zeros(np.shape(s) + q.shape)))


def _foot_phase(name: str, duration: float, rom, feet0_B: np.ndarray, feet1_B: np.ndarray, q_ref: np.ndarray) -> Phase:
    """Body-frame straight-line foot motion (legs 'raised vertically'), joints by inverse kinematics."""
    f0, f1 = np.asarray(feet0_B, float), np.asarray(feet1_B, float)
    eps = 1e-4

    def q_at(s) -> np.ndarray:
        b, _ = _blend(s)
        return rom.joints_from_foot_body(f0 + (f1 - f0) * np.asarray(b)[..., None, None])

    def q_of(s):
        q = q_at(s)
        hi, lo = np.minimum(np.asarray(s) + eps, 1.0), np.maximum(np.asarray(s) - eps, 0.0)
        dq = (q_at(hi) - q_at(lo)) / (hi - lo)[..., None]
        return q, dq

    return Phase(name, duration, q_of)


def fly_configuration(rom, fly_phi_rad: float, fly_psi_rad: float = 0.0) -> np.ndarray:
    """q_k of the UAV configuration for this model."""
    return uav_joints(fly_phi_rad, rom.cfg.transition.flight_leg_length_m, fly_psi_rad)


def legged_to_aerial(rom, q_start: np.ndarray, fly_phi_rad: float, fly_psi_rad: float = 0.0) -> Routine:
    tr = rom.cfg.transition
    feet0 = rom.foot_body(q_start)
    feet1 = feet0.copy()
    feet1[:, 2] = rom.hips_body[:, 2] - tr.crouch_leg_length_m  # straight up in the body frame
    q_crouch = rom.joints_from_foot_body(feet1)
    q_fly = fly_configuration(rom, fly_phi_rad, fly_psi_rad)
    q_out = q_fly.copy()
    q_out[2::3] = tr.crouch_leg_length_m
    return Routine(
        "legged_to_aerial",
        [
            _foot_phase("crouch", tr.crouch_s, rom, feet0, feet1, q_start),
            _hold("settle", tr.settle_s, q_crouch),
            _joint_phase("reorient", tr.reorient_s, q_crouch, q_out),
            _joint_phase("extend", tr.extend_s, q_out, q_fly),
            _hold("settle", tr.settle_s, q_fly),
        ],
    )


def aerial_to_legged(rom, q_start: np.ndarray, stand_height_m: float) -> Routine:
    tr = rom.cfg.transition
    q_in = np.asarray(q_start, float).copy()
    q_in[2::3] = tr.crouch_leg_length_m
    feet_c = rom.hips_body.copy()
    feet_c[:, 2] -= tr.crouch_leg_length_m
    q_down = rom.joints_from_foot_body(feet_c)
    pen = rom.mass_kg * rom.gravity_mps2 / (4 * rom.cfg.ground.k_p_N_per_m)
    feet_s = rom.hips_body.copy()
    feet_s[:, 2] = -stand_height_m - pen
    q_stand = rom.joints_from_foot_body(feet_s)
    return Routine(
        "aerial_to_legged",
        [
            _joint_phase("retract", tr.extend_s, q_start, q_in),
            _joint_phase("reorient", tr.reorient_s, q_in, q_down),
            _hold("settle", tr.settle_s, q_down),
            _foot_phase("stand", tr.crouch_s, rom, feet_c, feet_s, q_down),
            _hold("settle", tr.settle_s, q_stand),
        ],
    )
