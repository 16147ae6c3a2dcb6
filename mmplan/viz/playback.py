"""Robot motion to animate: kinematic playback of a planned path, or a simulated trajectory.

Both produce :class:`RobotFrames`, uniformly sampled poses of the body
(centre, ZYX Euler angles in W) and the twelve leg joints, which
:mod:`mmplan.viz.scene` turns into a meshcat animation.

Kinematic playback (no dynamics): the robot turns in place to face its next
waypoint, walks at ``costs.walk_speed_mps`` with a trotting leg swing,
transforms in place over ``costs.transition_time_s`` (crouch onto the landing
gear, hips rotate the legs out, legs set to flight length), flies straight at
``costs.flight_speed_mps``, lands and transforms back.  A segment with a
fly end is flown (take-off from, or landing on, its walk end).  During a
transformation the frames report the mode being left; the mode switches when
the transformation completes.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from mmplan.config import Experiment
from mmplan.errors import MmplanError
from mmplan.modes import Mode
from mmplan.viz.robot import LEG_NAMES, RobotGeometry, joints_from_foot_B, leg_pose, rot_rpy, transition_pose

TURN_RATE_RADPS = 1.5  # yaw rate of the in-place turns of the kinematic playback
STRIDE_M = 0.25  # distance walked per trot cycle
SWING_LIFT_M = 0.04  # leg shortening at mid-swing
DEFAULT_FPS = 12.0
MAX_FRAMES = 6000  # keeps pages small (about 1 kB per frame): the frame rate drops for very long paths
_TROT_PHASE = {"FL": 0.0, "HR": 0.0, "FR": math.pi, "HL": math.pi}  # diagonal pairs


@dataclass(frozen=True)
class RobotFrames:
    """Uniformly sampled robot poses to animate."""

    t_s: np.ndarray  # (T,) s, from 0, uniform spacing 1 / fps
    p_WB: np.ndarray  # (T, 3) m, body centre in W
    rpy_WB: np.ndarray  # (T, 3) rad, roll, pitch, yaw (ZYX) of B in W
    q_legs: np.ndarray  # (T, 4, 3) per leg FL, FR, HL, HR: phi rad, psi rad, l m
    modes: tuple[Mode, ...]  # (T,) locomotion mode at each frame
    fps: float
    source: str  # "kinematic" or "simulation"

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1]) if len(self.t_s) else 0.0


@dataclass(frozen=True)
class _Phase:
    duration_s: float
    # local time (s) -> (base point in W, yaw, legs (4, 3), body height above base, mode)
    at: Callable[[float], tuple[np.ndarray, float, np.ndarray, float, Mode]]
    kind: str  # "turn", "walk", "fly", "walk_to_fly", "fly_to_walk", "hold"


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _heading(p0: np.ndarray, p1: np.ndarray, fallback: float) -> float:
    d = p1[:2] - p0[:2]
    if float(np.hypot(d[0], d[1])) < 1e-6:
        return fallback
    return math.atan2(float(d[1]), float(d[0]))


def _trot_legs(geom: RobotGeometry, distance_m: float) -> np.ndarray:
    """Trot: diagonal pairs alternate; stance feet stay on the ground, swing feet lift.

    The sagittal swing amplitude makes a stance foot sweep half a stride
    under the body, so the stance feet barely slip.
    """
    q = leg_pose(Mode.WALK, geom)
    height = geom.body_height_m(Mode.WALK)
    amplitude = math.asin(min(STRIDE_M / (4.0 * geom.walk_leg_length_m), 0.5))
    cycle = 2.0 * math.pi * distance_m / STRIDE_M
    for i, leg in enumerate(LEG_NAMES):
        phase = cycle + _TROT_PHASE[leg]
        psi = -amplitude * math.sin(phase)
        q[i, 1] = psi
        length = height / (math.cos(q[i, 0]) * math.cos(psi))  # foot on the ground plane
        q[i, 2] = length - SWING_LIFT_M * max(0.0, math.cos(phase))  # the swinging leg lifts
    return q


def _phases(experiment: Experiment, waypoints: Sequence[Any], geom: RobotGeometry) -> list[_Phase]:
    costs = experiment.costs
    if not waypoints:
        raise MmplanError("playback needs at least one waypoint")
    pts = [np.asarray(w.position, dtype=float).reshape(3) for w in waypoints]
    modes = [Mode(w.mode) for w in waypoints]
    phases: list[_Phase] = []
    mode = modes[0]
    yaw = float(waypoints[0].yaw)

    def hold(p: np.ndarray, y: float, m: Mode, duration: float, kind: str = "hold") -> _Phase:
        q, h = leg_pose(m, geom), geom.body_height_m(m)
        return _Phase(duration, lambda t, p=p, y=y, m=m, q=q, h=h: (p, y, q, h, m), kind)

    def turn(p: np.ndarray, y0: float, y1: float, m: Mode) -> _Phase | None:
        dy = _wrap(y1 - y0)
        if abs(dy) < 1e-3:
            return None
        dur = abs(dy) / TURN_RATE_RADPS
        q, h = leg_pose(m, geom), geom.body_height_m(m)
        return _Phase(dur, lambda t, p=p, q=q, h=h: (p, y0 + dy * min(t / dur, 1.0), q, h, m), "turn")

    def transform(p: np.ndarray, y: float, to_fly: bool) -> _Phase:
        dur = max(costs.transition_time_s, 1e-3)

        def at(t: float) -> tuple[np.ndarray, float, np.ndarray, float, Mode]:
            s = min(max(t / dur, 0.0), 1.0)
            q, h = transition_pose(s if to_fly else 1.0 - s, geom)
            m = Mode.FLY if (to_fly and s >= 1.0) or (not to_fly and s < 1.0) else Mode.WALK
            return p, y, q, h, m

        return _Phase(dur, at, "walk_to_fly" if to_fly else "fly_to_walk")

    def move(p0: np.ndarray, p1: np.ndarray, y: float, m: Mode) -> _Phase | None:
        dist = float(np.linalg.norm(p1 - p0))
        if dist < 1e-9:
            return None
        speed = costs.walk_speed_mps if m is Mode.WALK else costs.flight_speed_mps
        dur = dist / speed

        def at(t: float) -> tuple[np.ndarray, float, np.ndarray, float, Mode]:
            u = min(max(t / dur, 0.0), 1.0)
            if m is Mode.WALK:
                return p0 + (p1 - p0) * u, y, _trot_legs(geom, dist * u), geom.body_height_m(m), m
            return p0 + (p1 - p0) * u, y, leg_pose(m, geom), geom.body_height_m(m), m

        return _Phase(dur, at, m.value)

    phases.append(hold(pts[0], yaw, mode, 0.5))
    for i in range(len(pts) - 1):
        seg_mode = Mode.FLY if Mode.FLY in (modes[i], modes[i + 1]) else Mode.WALK
        if seg_mode is Mode.FLY and mode is Mode.WALK:
            phases.append(transform(pts[i], yaw, to_fly=True))
            mode = Mode.FLY
        new_yaw = _heading(pts[i], pts[i + 1], yaw)
        for ph in (turn(pts[i], yaw, new_yaw, mode), move(pts[i], pts[i + 1], new_yaw, seg_mode)):
            if ph is not None:
                phases.append(ph)
        yaw = new_yaw
        if modes[i + 1] is Mode.WALK and mode is Mode.FLY:
            phases.append(transform(pts[i + 1], yaw, to_fly=False))
            mode = Mode.WALK
    last = turn(pts[-1], yaw, float(waypoints[-1].yaw), mode)
    if last is not None:
        phases.append(last)
        yaw = float(waypoints[-1].yaw)
    phases.append(hold(pts[-1], yaw, mode, 1.0))
    return phases


def _frames_from_samples(t_s, p, rpy, q, modes, fps, source) -> RobotFrames:
    return RobotFrames(
        t_s=np.asarray(t_s, dtype=float),
        p_WB=np.asarray(p, dtype=float),
        rpy_WB=np.asarray(rpy, dtype=float),
        q_legs=np.asarray(q, dtype=float),
        modes=tuple(modes),
        fps=float(fps),
        source=source,
    )


def kinematic_playback(
    experiment: Experiment, waypoints: Sequence[Any], geom: RobotGeometry, fps: float = DEFAULT_FPS
) -> RobotFrames:
    """Sample the walk / transform / fly / land timeline of a planned path at ``fps``."""
    phases = _phases(experiment, waypoints, geom)
    total = sum(ph.duration_s for ph in phases)
    fps = min(fps, MAX_FRAMES / max(total, 1e-9))
    n = int(math.floor(total * fps)) + 1
    t_s = np.arange(n) / fps
    ends = np.cumsum([ph.duration_s for ph in phases])
    starts = ends - np.array([ph.duration_s for ph in phases])
    p = np.zeros((n, 3))
    rpy = np.zeros((n, 3))
    q = np.zeros((n, 4, 3))
    modes: list[Mode] = []
    k = 0
    for j, t in enumerate(t_s):
        while k < len(phases) - 1 and t > ends[k]:
            k += 1
        base, yaw, legs, height, mode = phases[k].at(float(t - starts[k]))
        p[j] = base + np.array([0.0, 0.0, height])
        rpy[j, 2] = yaw
        q[j] = legs
        modes.append(mode)
    rpy[:, 2] = np.unwrap(rpy[:, 2])
    return _frames_from_samples(t_s, p, rpy, q, modes, fps, "kinematic")


def _optional(record: Any, name: str) -> Any:
    if isinstance(record, Mapping) or hasattr(record, "keys") and hasattr(record, "__getitem__"):
        return np.asarray(record[name]) if name in record.keys() else None
    value = getattr(record, name, None)
    return None if value is None else np.asarray(value)


def _field(record: Any, name: str) -> np.ndarray:
    value = _optional(record, name)
    if value is None:
        raise MmplanError(f"trajectory has no '{name}' (expected t_s, x, mode and q_k, or phase and base_W)")
    return value


def _mode_of(value: Any) -> Mode:
    if isinstance(value, Mode):
        return value
    if isinstance(value, (str, np.str_)):
        return Mode(str(value))
    return Mode.from_index(int(value))


def _phase_names(record: Any) -> list[str]:
    names = _optional(record, "phase_names")
    if names is not None:
        return [str(n) for n in names]
    from mmplan.sim.state_machine import PHASES  # the simulator's phase order (TrajectoryRecord.phase indexes it)

    return [p.value for p in PHASES]


def load_trajectory(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a simulated trajectory written by ``mmplan simulate`` (``trajectory.npz``)."""
    try:
        with np.load(Path(path), allow_pickle=False) as data:
            record = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise MmplanError(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:
        raise MmplanError(f"{path}: not a trajectory .npz ({exc})") from None
    for name in ("t_s", "x", "mode"):
        if name not in record:
            raise MmplanError(f"{path}: no '{name}' array (expected a trajectory written by mmplan simulate)")
    return record


def legs_from_phases(record: Any, geom: RobotGeometry) -> np.ndarray:
    """(T, 12) leg joints for a simulated record that stores no ``q_k``.

    The simulator's record (``mmplan.sim.tracking.TrajectoryRecord``) has the
    body state, the phase of its state machine, the base point (feet /
    landing-gear height) and which feet are in stance (``gait_stance``, the
    controller's flags, else ``stance``, measured contacts), but not the joints.
    Walking (``walk``, ``done``): each foot under its hip on the base plane,
    lifted while it swings.  ``to_air`` / ``to_ground``: the transformation
    sequence by progress through the phase.  ``fly`` / ``land``: legs folded out.
    """
    t = _field(record, "t_s").astype(float).reshape(-1)
    x = _field(record, "x").astype(float)
    phase_idx = _field(record, "phase").astype(int).reshape(-1)
    base = _field(record, "base_W").astype(float).reshape(-1, 3)
    stance = _optional(record, "gait_stance")  # the walking controller's stance flags, else measured contacts
    if stance is None:
        stance = _optional(record, "stance")
    names = _phase_names(record)
    phases = [names[i] for i in phase_idx]
    T = len(t)
    q = np.zeros((T, 4, 3))
    fly_pose = leg_pose(Mode.FLY, geom)
    k = 0
    while k < T:  # runs of one phase
        end = k
        while end + 1 < T and phases[end + 1] == phases[k]:
            end += 1
        span = max(t[end] - t[k], 1e-9)
        for j in range(k, end + 1):
            ph = phases[j]
            if ph in ("to_air", "to_ground"):
                s = (t[j] - t[k]) / span if end > k else 1.0
                q[j] = transition_pose(s if ph == "to_air" else 1.0 - s, geom)[0]
            elif ph in ("fly", "land"):
                q[j] = fly_pose
            else:
                R = rot_rpy(*x[j, 3:6])
                for i, leg in enumerate(LEG_NAMES):
                    hip_W = x[j, :3] + R @ geom.hip_B(leg)
                    lift = 0.0 if stance is None or bool(stance[j, i]) else SWING_LIFT_M
                    foot_W = np.array([hip_W[0], hip_W[1], base[j, 2] + lift])
                    q[j, i] = joints_from_foot_B(leg, R.T @ (foot_W - x[j, :3]), geom)
        k = end + 1
    return q.reshape(T, 12)


def trajectory_playback(trajectory: Any, fps: float = DEFAULT_FPS, geom: RobotGeometry | None = None) -> RobotFrames:
    """Resample a simulated trajectory to ``fps``.

    Accepts a mapping (e.g. ``np.load("trajectory.npz")``) or an object (the
    simulator's ``TrajectoryRecord``) with ``t_s`` (T,), ``x`` (T, 12) =
    [p_b, (roll, pitch, yaw), p_b dot, theta_b dot] (p_b the body centre in W)
    and ``mode`` (T,), plus either ``q_k`` (T, 12) = (phi, psi, l) for legs
    FL, FR, HL, HR, or ``phase`` and ``base_W`` (then the legs come from
    :func:`legs_from_phases`, which needs ``geom``).
    """
    t = _field(trajectory, "t_s").astype(float).reshape(-1)
    x = _field(trajectory, "x").astype(float)
    mode_raw = _field(trajectory, "mode").reshape(-1)
    T = len(t)
    if T < 1 or x.shape[0] != T or len(mode_raw) != T:
        raise MmplanError(f"trajectory arrays disagree in length: t_s {T}, x {x.shape[0]}, mode {len(mode_raw)}")
    q_k = _optional(trajectory, "q_k")
    if q_k is None:
        if _optional(trajectory, "phase") is None:
            raise MmplanError("trajectory has no 'q_k' (nor 'phase' and 'base_W' to rebuild the legs from)")
        if geom is None:
            raise MmplanError("trajectory has no 'q_k': pass the robot geometry to rebuild the legs")
        q_k = legs_from_phases(trajectory, geom)
    q_k = np.asarray(q_k, dtype=float)
    if q_k.shape[0] != T:
        raise MmplanError(f"trajectory arrays disagree in length: t_s {T}, q_k {q_k.shape[0]}")
    if x.ndim != 2 or x.shape[1] < 6 or q_k.ndim != 2 or q_k.shape[1] != 12:
        raise MmplanError(f"trajectory shapes: x must be (T, 12) and q_k (T, 12), got {x.shape} and {q_k.shape}")
    if np.any(np.diff(t) < 0):
        raise MmplanError("trajectory t_s must be non-decreasing")
    t = t - t[0]
    duration = float(t[-1])
    fps = min(fps, MAX_FRAMES / max(duration, 1e-9))
    n = int(math.floor(duration * fps)) + 1
    t_out = np.arange(n) / fps
    cols = np.column_stack([x[:, :3], np.unwrap(x[:, 3:6], axis=0), q_k])
    res = np.column_stack([np.interp(t_out, t, cols[:, c]) for c in range(cols.shape[1])]) if T > 1 else np.repeat(cols, n, axis=0)
    idx = np.clip(np.searchsorted(t, t_out, side="right") - 1, 0, T - 1)
    modes = [_mode_of(mode_raw[i]) for i in idx]
    return _frames_from_samples(t_out, res[:, :3], res[:, 3:6], res[:, 6:].reshape(n, 4, 3), modes, fps, "simulation")


def static_frame(position_W: np.ndarray, yaw_rad: float, mode: Mode, geom: RobotGeometry) -> RobotFrames:
    """A single pose (the start, when there is no path to play)."""
    p = np.asarray(position_W, dtype=float).reshape(3) + np.array([0.0, 0.0, geom.body_height_m(mode)])
    return _frames_from_samples([0.0], [p], [[0.0, 0.0, yaw_rad]], [leg_pose(mode, geom)], [mode], DEFAULT_FPS, "static")
