"""Husky Carbon drawn from primitives: poses, not pixels.

Pure kinematics (numpy only): the body box, landing-gear skids, four legs as
two equal links (thigh, shank) whose hip-to-foot distance is the ROM leg
length ``l``, and a propeller disc outside each knee.  Everything here is
expressed in the body frame B (x forward, y left, z up, origin at the body
centre) or the world frame W; meshcat is not imported.

Leg joints follow the reduced-order model of the paper (Sec. II): for leg
``i`` the foot relative to its hip is ``R_x(phi) R_y(psi) [0, 0, -l]``:
``phi`` is the hip frontal angle (positive swings the foot towards +y),
``psi`` the hip sagittal angle, ``l`` the leg length.  Left legs fold out
with ``phi = +pi/2``, right legs with ``phi = -pi/2``; the propeller axis is
the leg's lateral axis, so it points sideways when walking and vertically
once the legs are folded out (aerial mode).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mmplan.config import RobotConfig
from mmplan.modes import Mode
from mmplan.sim.frames import R_WB, rot_x, rot_y

LEG_NAMES: tuple[str, ...] = ("FL", "FR", "HL", "HR")  # order of the ROM's q_k: front/hind, left/right
LEFT_SIGN: dict[str, float] = {"FL": 1.0, "FR": -1.0, "HL": 1.0, "HR": -1.0}
FRONT_SIGN: dict[str, float] = {"FL": 1.0, "FR": 1.0, "HL": -1.0, "HR": -1.0}

# Colours (0xRRGGBB) of the robot parts; the body colour is what the
# screenshot test looks for.
BODY_COLOR = 0xFFD000
LEG_COLOR = 0x3A3A3A
GEAR_COLOR = 0x2A2A2A
PROP_COLOR = 0x141414

PROP_RADIUS_M = 0.10  # drawn under the 10-inch (0.127 m) rotors so the legged pose fits its collision box
PROP_THICKNESS_M = 0.012
PROP_OFFSET_M = 0.03  # from the knee along the leg's outward lateral axis
LINK_RADIUS_M = 0.022
TRANSITION_PHASES = (0.4, 0.8)  # crouch until s=0.4, rotate hips until s=0.8, then set leg length


@dataclass(frozen=True)
class RobotGeometry:
    """Dimensions of the drawn robot, derived from the collision boxes per mode."""

    body_size_m: tuple[float, float, float]  # length, width, height of the body box
    hip_x_m: float  # |x| of the hips in B
    hip_y_m: float  # |y| of the hips in B
    link_m: float  # thigh = shank length; the leg length l is at most 2 * link_m
    gear_height_m: float  # landing skids below the body bottom
    walk_leg_length_m: float  # l while standing
    walk_phi_rad: float  # |phi| while standing (feet splayed to the walk footprint)
    fly_leg_length_m: float  # l in aerial mode (legs horizontal)

    @property
    def rest_height_m(self) -> float:
        """Body-centre height above the feet plane when resting on the landing gear."""
        return self.gear_height_m + self.body_size_m[2] / 2.0

    @property
    def crouch_leg_length_m(self) -> float:
        """Leg length at which the gear touches the ground with the feet still down."""
        return self.rest_height_m / math.cos(self.walk_phi_rad)

    def body_height_m(self, mode: Mode) -> float:
        """Body-centre height above the base point (the feet plane) in a mode's nominal pose."""
        if mode is Mode.WALK:
            return self.walk_leg_length_m * math.cos(self.walk_phi_rad)
        return self.rest_height_m

    def hip_B(self, leg: str) -> np.ndarray:
        return np.array([FRONT_SIGN[leg] * self.hip_x_m, LEFT_SIGN[leg] * self.hip_y_m, 0.0])


def geometry_from_config(robot: RobotConfig) -> RobotGeometry:
    """Scale the drawing so each mode's pose fits its collision box (walk and fly sizes)."""
    walk_len, walk_wid, walk_h = robot.walk.size
    fly_len, fly_wid, fly_h = robot.fly.size
    body = (0.62 * walk_len, 0.5 * walk_wid, min(0.12, 0.3 * walk_h))
    hip_x = 0.36 * body[0]
    hip_y = 0.5 * body[1]
    gear = min(0.06, 0.25 * fly_h)
    walk_l = max(walk_h - body[2] / 2.0 - 0.01, 1e-3)
    foot_y = 0.45 * walk_wid  # feet just inside the walk footprint
    walk_phi = math.atan2(max(foot_y - hip_y, 0.0), walk_l)
    walk_l = walk_l / math.cos(walk_phi)  # body top stays at the walk height
    # Aerial mode: feet reach 90 % of the half span; the props must fit too.
    fly_l = max(0.9 * fly_wid / 2.0 - hip_y, 1e-3)
    link = 0.52 * max(walk_l, fly_l) + 1e-3
    return RobotGeometry(
        body_size_m=body,
        hip_x_m=hip_x,
        hip_y_m=hip_y,
        link_m=link,
        gear_height_m=gear,
        walk_leg_length_m=walk_l,
        walk_phi_rad=walk_phi,
        fly_leg_length_m=fly_l,
    )


def geometry_from_model(model: Any) -> RobotGeometry:
    """Drawing dimensions from the reduced-order model's parameters (``mmplan.config_model.ModelConfig``).

    Used when playing a simulated trajectory, so the drawn feet land where
    the ROM put them: hips, leg lengths and the landing-skid depth are the
    model's; feet stand under the hips (phi = 0).
    """
    hips = np.asarray(model.hips_m, dtype=float)
    skids = np.asarray(model.skids_m, dtype=float)
    hip_x, hip_y = float(np.max(np.abs(hips[:, 0]))), float(np.max(np.abs(hips[:, 1])))
    skid_depth = float(-np.min(skids[:, 2]))  # body COM above the skid contacts
    body_h = min(0.12, skid_depth)
    return RobotGeometry(
        body_size_m=(2.0 * hip_x + 0.04, 2.0 * hip_y, body_h),
        hip_x_m=hip_x,
        hip_y_m=hip_y,
        link_m=0.5 * float(model.leg_length_max_m) + 1e-3,
        gear_height_m=max(skid_depth - body_h / 2.0, 1e-3),
        walk_leg_length_m=float(model.stand_leg_length_m),
        walk_phi_rad=0.0,
        fly_leg_length_m=float(model.transition.flight_leg_length_m),
    )


def rot_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R_WB for ZYX Euler angles (yaw about z, then pitch about y, then roll about x)."""
    return R_WB((roll, pitch, yaw))


def transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def leg_pose(mode: Mode, geom: RobotGeometry) -> np.ndarray:
    """Nominal (4, 3) joint array [phi, psi, l] per leg FL, FR, HL, HR for a mode."""
    q = np.zeros((4, 3))
    for i, leg in enumerate(LEG_NAMES):
        if mode is Mode.WALK:
            q[i] = (LEFT_SIGN[leg] * geom.walk_phi_rad, 0.0, geom.walk_leg_length_m)
        else:
            q[i] = (LEFT_SIGN[leg] * math.pi / 2.0, 0.0, geom.fly_leg_length_m)
    return q


def _smooth(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


def transition_pose(s: float, geom: RobotGeometry) -> tuple[np.ndarray, float]:
    """Legs and body height at progress ``s`` in [0, 1] of the walk-to-fly transformation.

    The sequence of the paper (Sec. III-C): crouch until the landing gear
    touches the floor, rotate the hip frontal joints out to the aerial
    configuration, then set the leg length for flight.  The fly-to-walk
    transformation is the same path run backwards (``s`` from 1 to 0).
    Returns ``(q_legs (4, 3), body height above the feet plane in m)``.
    """
    s1, s2 = TRANSITION_PHASES
    q = leg_pose(Mode.WALK, geom)
    signs = np.array([LEFT_SIGN[leg] for leg in LEG_NAMES])
    l_walk, l_crouch, l_fly = geom.walk_leg_length_m, geom.crouch_leg_length_m, geom.fly_leg_length_m
    if s <= s1:
        u = _smooth(s / s1)
        length = l_walk + (l_crouch - l_walk) * u
        q[:, 2] = length
        return q, length * math.cos(geom.walk_phi_rad)
    if s <= s2:
        u = _smooth((s - s1) / (s2 - s1))
        q[:, 0] = signs * (geom.walk_phi_rad + (math.pi / 2.0 - geom.walk_phi_rad) * u)
        q[:, 2] = l_crouch
        return q, geom.rest_height_m
    u = _smooth((s - s2) / (1.0 - s2))
    q[:, 0] = signs * math.pi / 2.0
    q[:, 2] = l_crouch + (l_fly - l_crouch) * u
    return q, geom.rest_height_m


@dataclass(frozen=True)
class PartShape:
    """One primitive of the robot: what to draw, in its own frame."""

    name: str  # path below the robot node, e.g. "base/body", "FL/thigh"
    kind: str  # "box" (size = edge lengths) or "cylinder" (size = (radius, height, radius), axis +y)
    size_m: tuple[float, float, float]
    color: int
    opacity: float = 1.0


def part_shapes(geom: RobotGeometry) -> tuple[PartShape, ...]:
    """The primitives of the robot (constant shapes; only their poses change)."""
    bl, bw, bh = geom.body_size_m
    parts = [
        PartShape("base/body", "box", (bl, bw, bh), BODY_COLOR),
        PartShape("base/gear_left", "box", (0.8 * bl, 0.02, geom.gear_height_m), GEAR_COLOR),
        PartShape("base/gear_right", "box", (0.8 * bl, 0.02, geom.gear_height_m), GEAR_COLOR),
    ]
    for leg in LEG_NAMES:
        parts.append(PartShape(f"{leg}/thigh", "cylinder", (LINK_RADIUS_M, geom.link_m, LINK_RADIUS_M), LEG_COLOR))
        parts.append(PartShape(f"{leg}/shank", "cylinder", (LINK_RADIUS_M * 0.8, geom.link_m, LINK_RADIUS_M * 0.8), LEG_COLOR))
        parts.append(PartShape(f"{leg}/prop", "cylinder", (PROP_RADIUS_M, PROP_THICKNESS_M, PROP_RADIUS_M), PROP_COLOR, 0.8))
    return tuple(parts)


def static_part_transforms_B(geom: RobotGeometry) -> dict[str, np.ndarray]:
    """Poses in B of the parts rigidly attached to the body."""
    bh = geom.body_size_m[2]
    z_gear = -bh / 2.0 - geom.gear_height_m / 2.0
    y_gear = 0.3 * geom.body_size_m[1]
    return {
        "base/body": np.eye(4),
        "base/gear_left": transform(np.eye(3), np.array([0.0, y_gear, z_gear])),
        "base/gear_right": transform(np.eye(3), np.array([0.0, -y_gear, z_gear])),
    }


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """3-vector cross product (np.cross costs ~20x more on tiny arrays; it dominated page builds)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _link_frame(p0: np.ndarray, p1: np.ndarray, lateral: np.ndarray) -> np.ndarray:
    """Pose of a cylinder (axis +y) spanning p0 -> p1; its x axis is kept orthogonal to ``lateral``."""
    axis = p1 - p0
    y = axis / max(np.linalg.norm(axis), 1e-12)
    x = cross3(y, lateral)
    if np.linalg.norm(x) < 1e-9:
        x = cross3(y, np.array([0.0, 0.0, 1.0]))
        if np.linalg.norm(x) < 1e-9:
            x = np.array([1.0, 0.0, 0.0])
    x = x / np.linalg.norm(x)
    z = cross3(x, y)
    return transform(np.column_stack([x, y, z]), 0.5 * (p0 + p1))


def leg_points_B(leg: str, q_leg: np.ndarray, geom: RobotGeometry) -> dict[str, np.ndarray]:
    """Hip, knee and foot positions in B of one leg for joints (phi, psi, l)."""
    phi, psi, length = float(q_leg[0]), float(q_leg[1]), float(q_leg[2])
    length = min(max(length, 1e-4), 2.0 * geom.link_m - 1e-6)
    R_BL = rot_x(phi) @ rot_y(psi)  # leg frame L: -z along the leg, y lateral
    bend = math.sqrt(max(geom.link_m**2 - (length / 2.0) ** 2, 0.0))
    hip = geom.hip_B(leg)
    knee = hip + R_BL @ np.array([-bend, 0.0, -length / 2.0])  # knees point backwards
    foot = hip + R_BL @ np.array([0.0, 0.0, -length])
    return {"hip": hip, "knee": knee, "foot": foot, "R_BL": R_BL}


def joints_from_foot_B(leg: str, foot_B: np.ndarray, geom: RobotGeometry) -> np.ndarray:
    """Inverse kinematics: (phi, psi, l) that put the foot of ``leg`` at ``foot_B`` (body frame)."""
    d = np.asarray(foot_B, dtype=float) - geom.hip_B(leg)
    length = float(np.linalg.norm(d))
    if length < 1e-9:
        return np.array([0.0, 0.0, 0.0])
    psi = math.asin(max(-1.0, min(1.0, -d[0] / length)))
    phi = math.atan2(d[1], -d[2])
    return np.array([phi, psi, length])


def leg_part_transforms_B(q_legs: np.ndarray, geom: RobotGeometry) -> dict[str, np.ndarray]:
    """Poses in B of thigh, shank and propeller of every leg for (4, 3) joints."""
    out: dict[str, np.ndarray] = {}
    for i, leg in enumerate(LEG_NAMES):
        pts = leg_points_B(leg, q_legs[i], geom)
        R_BL = pts["R_BL"]
        lateral = R_BL[:, 1]
        out[f"{leg}/thigh"] = _link_frame(pts["hip"], pts["knee"], lateral)
        out[f"{leg}/shank"] = _link_frame(pts["knee"], pts["foot"], lateral)
        outward = LEFT_SIGN[leg] * lateral  # the side of the knee away from the body
        out[f"{leg}/prop"] = transform(R_BL, pts["knee"] + PROP_OFFSET_M * outward)
    return out


def part_transforms_W(T_WB: np.ndarray, q_legs: np.ndarray, geom: RobotGeometry) -> dict[str, np.ndarray]:
    """World poses of every part (for tests and for figures)."""
    local = {**static_part_transforms_B(geom), **leg_part_transforms_B(q_legs, geom)}
    return {name: T_WB @ T for name, T in local.items()}


def feet_W(T_WB: np.ndarray, q_legs: np.ndarray, geom: RobotGeometry) -> np.ndarray:
    """(4, 3) foot positions in W."""
    feet = [leg_points_B(leg, q_legs[i], geom)["foot"] for i, leg in enumerate(LEG_NAMES)]
    return np.array([T_WB[:3, :3] @ f + T_WB[:3, 3] for f in feet])
