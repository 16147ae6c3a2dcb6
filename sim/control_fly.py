"""Flight: a cascaded quadrotor controller on the four knee thrusters.

Paper section III-A: "The aerial mobility controller follows a typical
quadrotor flight controller scheme using two pairs of clockwise and
counter-clockwise rotating propellers to generate the yaw moment and
thrusts."  With the legs folded out (hip frontal angle ±90°) every thrust
axis is the body z axis; roll and pitch moments come from the thrust
differences across the rotor arms, the yaw moment from the rotors' reaction
torques (``rotor.spin``: diagonal pairs spin alike).

* position loop: ``a = a_ref + k_p (p_ref - p) + k_d (v_ref - v)``, tilt-limited;
* the force ``m (a + g e_z)`` gives the desired body z axis and, with the
  desired yaw, the desired attitude; the collective thrust is its projection
  on the current body z axis;
* attitude loop: PD on the ZYX angles (small-angle), torque ``I (k_p e - k_d θ̇)``;
* allocation: ``T = A⁻¹ [F, τ_x, τ_y, τ_z]`` with ``A`` identified from the
  ROM itself (generalised accelerations per newton of each rotor at level
  attitude), clipped to ``[0, T_max]``.

``PolylineReference`` turns a list of points into a time-parameterised
reference (trapezoidal speed, slowing at corners) for the position loop.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from mmplan.config_sim import FlightConfig
from mmplan.costs.energy import corner_speed_mps
from mmplan.errors import ModelError
from mmplan.sim.frames import R_WB, wrap_angle
from mmplan.sim.rom_params import NX, U, X

LEFT_LEGS = (0, 2)  # FL, HL: hip frontal +90° folds them out to +y
CORNER_MIN_FRAC = 0.25  # a sharp corner's slow-down goes no lower than this fraction of the cruise speed (the lateral bound may go lower; costs price it too)
YAW_RATE_RADPS = 0.5  # rad/s, the heading reference turns toward a flight edge at most this fast (costs price the landed heading)
HEADING_MIN_FRAC = 0.3  # the heading reference follows an edge only when this much of its direction is horizontal
# the share of the tilt-limited acceleration a corner's speed may ask for as centripetal acceleration: the
# polyline's feed-forward at a vertex is a one-period impulse the tilt clip truncates, so the feedback flies
# the turn.  Tracked on the ROM (default gains, 90 degree turns rounded by 12 chords, radius 5-30 cm), a
# share of 0.5 keeps the body within 0.03-0.12 m of the polyline, as a sharp 90 degree corner at the turning
# rule's speed (0.10 m); the whole acceleration leaves 0.05-0.29 m, no bound 0.29-0.37 m
CORNER_ACCEL_SHARE = 0.5


def uav_joints(phi_rad: float, leg_length_m: float, psi_rad: float = 0.0) -> np.ndarray:
    """q_k (12,) of the quadrotor configuration: legs folded out sideways."""
    q = np.zeros(12)
    for i in range(4):
        side = 1.0 if i in LEFT_LEGS else -1.0
        q[3 * i : 3 * i + 3] = (side * phi_rad, psi_rad, leg_length_m)
    return q


def allocation_matrix(rom, q_uav: np.ndarray) -> np.ndarray:
    """A (4,4): [collective F (N), τ_x, τ_y, τ_z (N m)] per newton of each rotor, from the ROM."""
    x = np.zeros(NX)
    x[2] = 100.0  # far above every surface: no contact
    u0 = np.concatenate([q_uav, np.zeros(12), np.zeros(4)])
    a0 = rom.xdot(x, u0)[6:12]
    B = np.zeros((4, 4))
    for i in range(4):
        u = u0.copy()
        u[U.thrust.start + i] = 1.0
        da = rom.xdot(x, u)[6:12] - a0
        B[:, i] = [da[2], da[3], da[4], da[5]]
    A = np.diag([rom.mass_kg, rom.inertia[0, 0], rom.inertia[1, 1], rom.inertia[2, 2]]) @ B
    if abs(np.linalg.det(A)) < 1e-12:
        raise ModelError("flight allocation: thrusts in the UAV configuration cannot produce collective thrust, roll, pitch and yaw")
    return A


@dataclass(frozen=True)
class FlightReference:
    p_W: np.ndarray  # m, COM position
    v_W: np.ndarray  # m/s
    a_W: np.ndarray  # m/s^2, feed-forward
    yaw: float  # rad


def tilt_limited_accel_mps2(fly: FlightConfig, gravity_mps2: float) -> float:
    """m/s^2, g·tan(``max_tilt_rad``): the horizontal acceleration the position loop is clipped to."""
    return gravity_mps2 * math.tan(fly.max_tilt_rad)


def corner_lateral_accel_mps2(fly: FlightConfig, gravity_mps2: float) -> float:
    """m/s^2, the centripetal acceleration the reference asks for at most at a corner
    (``costs.energy.corner_speed_mps``): ``CORNER_ACCEL_SHARE`` of the tilt-limited acceleration.
    The costs copy it into ``flight_profile.lateral_accel_mps2`` (``mmplan costs calibrate``)."""
    return CORNER_ACCEL_SHARE * tilt_limited_accel_mps2(fly, gravity_mps2)


class PolylineReference:
    """Moves a reference point along ``points`` (n, 3) at up to ``speed`` with trapezoidal ramps,
    passing each vertex at no more than ``costs.energy.corner_speed_mps`` (``lateral_accel_mps2``:
    ``corner_lateral_accel_mps2`` of the controller's settings, None for no lateral bound)."""

    def __init__(self, points: Sequence[np.ndarray], speed_mps: float, accel_mps2: float, lateral_accel_mps2: Optional[float], corner_min_frac: float = CORNER_MIN_FRAC):
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        keep = [0]
        for k in range(1, len(pts)):
            if np.linalg.norm(pts[k] - pts[keep[-1]]) > 1e-6:
                keep.append(k)
        self.points = pts[keep]
        seg = np.diff(self.points, axis=0)
        self.lengths = np.linalg.norm(seg, axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(self.lengths)])
        self.total_m = float(self.cum[-1])
        self.speed = float(speed_mps)
        self.accel = float(accel_mps2)
        # speed limit at each interior vertex: the corner rule the costs price flights with
        self.v_vertex = np.full(len(self.points), self.speed)
        self.v_vertex[0] = 0.0
        self.v_vertex[-1] = 0.0
        edges = seg.tolist()
        for k in range(1, len(self.points) - 1):
            self.v_vertex[k] = corner_speed_mps(edges[k - 1], edges[k], self.speed, corner_min_frac, lateral_accel_mps2)
        self._cum_list = [float(c) for c in self.cum]
        self._v2_list = [float(v) ** 2 for v in self.v_vertex]
        self.s = 0.0
        self.sdot = 0.0

    @property
    def done(self) -> bool:
        return self.s >= self.total_m - 1e-9

    def _limit(self, s: float) -> float:
        """Speed allowed at arc length s so every later vertex can be reached at its limit."""
        lim = self.speed
        # plain floats: this runs once a control period
        for cum, v2 in zip(self._cum_list, self._v2_list):
            if cum > s + 1e-9:
                lim = min(lim, math.sqrt(v2 + 2.0 * self.accel * (cum - s)))
        return lim

    def advance(self, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Step the reference; returns (p, v, tangent)."""
        if self.total_m <= 0:
            return self.points[-1].copy(), np.zeros(3), np.zeros(3)
        target = min(self._limit(self.s), self.sdot + self.accel * dt_s)
        self.sdot = max(0.0, target)
        self.s = min(self.total_m, self.s + self.sdot * dt_s)
        if self.s >= self.total_m - 1e-9:
            self.sdot = 0.0
        k = min(max(bisect.bisect_right(self._cum_list, self.s) - 1, 0), len(self.lengths) - 1)
        tangent = (self.points[k + 1] - self.points[k]) / self.lengths[k]
        p = self.points[k] + tangent * (self.s - self.cum[k])
        return p, tangent * self.sdot, tangent


class FlightController:
    """Position + attitude PD with thrust allocation to the four rotors."""

    def __init__(self, rom, cfg: FlightConfig, q_uav: np.ndarray):
        self.rom = rom
        self.cfg = cfg
        self.q_uav = np.asarray(q_uav, float)
        self.A = allocation_matrix(rom, self.q_uav)
        self.A_inv = np.linalg.inv(self.A)
        self.mass = float(rom.mass_kg)
        self.g = float(rom.gravity_mps2)
        self.I = np.diag(rom.inertia).astype(float)
        self.t_max = float(rom.cfg.rotor.max_thrust_N)

    def param_vector(self) -> np.ndarray:
        """The controller's gains and model data as the compiled law takes them (``sim.control_compiled.FLY``)."""
        from mmplan.sim.control_compiled import FLY

        c = self.cfg
        F = np.zeros(FLY.size)
        F[FLY.kp_pos], F[FLY.kd_pos], F[FLY.a_max] = c.kp_pos, c.kd_pos, tilt_limited_accel_mps2(c, self.g)
        F[FLY.kp_att], F[FLY.kd_att], F[FLY.kp_yaw], F[FLY.kd_yaw] = c.kp_att, c.kd_att, c.kp_yaw, c.kd_yaw
        F[FLY.t_max], F[FLY.mass], F[FLY.g] = self.t_max, self.mass, self.g
        F[FLY.inertia] = self.I
        F[FLY.a_inv] = self.A_inv.reshape(-1, order="F")
        F[FLY.q_uav] = self.q_uav
        return F

    def thrusts(self, x: np.ndarray, ref: FlightReference, thrust_scale: float = 1.0) -> np.ndarray:
        """Rotor thrusts (4,) in N for state x tracking ``ref`` (the reference path; the tracking
        loop runs the same law compiled, ``sim.control_compiled.fly_thrusts_sx``)."""
        c = self.cfg
        x = np.asarray(x, float)
        p, th, v, thd = x[X.pos], x[X.theta], x[X.vel], x[X.theta_dot]
        a = ref.a_W + c.kp_pos * (ref.p_W - p) + c.kd_pos * (ref.v_W - v)
        a_max = tilt_limited_accel_mps2(c, self.g)
        n = float(np.linalg.norm(a[:2]))
        if n > a_max:
            a[:2] *= a_max / n
        a[2] = max(a[2], -0.7 * self.g)
        f_W = self.mass * (a + np.array([0.0, 0.0, self.g]))
        z_b = f_W / np.linalg.norm(f_W)
        # roll and pitch in the frame of the current heading: a yaw lagging its reference must not turn the tilt
        x_c = np.array([np.cos(th[2]), np.sin(th[2]), 0.0])
        y_b = np.cross(z_b, x_c)
        y_b /= np.linalg.norm(y_b)
        x_b = np.cross(y_b, z_b)
        Rd = np.column_stack([x_b, y_b, z_b])
        roll_d = float(np.arctan2(Rd[2, 1], Rd[2, 2]))
        pitch_d = float(-np.arcsin(np.clip(Rd[2, 0], -1.0, 1.0)))
        yaw_d = float(ref.yaw)
        F = float(f_W @ R_WB(th)[:, 2]) * thrust_scale
        e = np.array([roll_d - th[0], pitch_d - th[1], wrap_angle(yaw_d - th[2])])
        kp = np.array([c.kp_att, c.kp_att, c.kp_yaw])
        kd = np.array([c.kd_att, c.kd_att, c.kd_yaw])
        tau = self.I * (kp * e - kd * thd)
        T = self.A_inv @ np.concatenate([[F], tau])
        return np.clip(T, 0.0, self.t_max)

    def hover_reference(self, p_W: np.ndarray, yaw: float) -> FlightReference:
        return FlightReference(np.asarray(p_W, float), np.zeros(3), np.zeros(3), float(yaw))


def yaw_toward(current: float, target: float, rate_radps: float, dt_s: float) -> float:
    """Rate-limited heading change."""
    d = wrap_angle(target - current)
    step = rate_radps * dt_s
    return current + float(np.clip(d, -step, step))


def fly_path_points(start_com_W: np.ndarray, base_points_W: Sequence[np.ndarray], com_offset_m: float, takeoff_m: float, approach_m: Optional[float]) -> np.ndarray:
    """COM path of a flight: vertical take-off, the planned fly waypoints, an approach above the landing point."""
    pts = [np.asarray(start_com_W, float)]
    pts.append(pts[0] + np.array([0.0, 0.0, takeoff_m]))
    com = [np.asarray(b, float) + np.array([0.0, 0.0, com_offset_m]) for b in base_points_W]
    if approach_m is not None and com:
        last = com[-1]
        com = com[:-1] + [last + np.array([0.0, 0.0, approach_m])]
    pts.extend(com)
    return np.array(pts)
