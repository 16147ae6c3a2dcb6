"""The walk/fly state space: OMPL's SE3 compound with a discrete mode.

A state is (p_WB ∈ R³, R_WB ∈ SO(3), mode ∈ {walk, fly}).  Roll and pitch
are always zero — the yaw is the heading — so R_WB is a rotation about +z.

Distance is OMPL's weighted sum d = |Δp| + w_R·d_SO3 + w_m·|Δmode| with small
w_R and w_m: the roadmap's nearest neighbours are then ordered by position,
as the paper's ‖X_new − X‖ ≤ R, while states that differ only in heading
or mode stay at a positive distance (the state-space axioms hold).
"""

from __future__ import annotations

import math

import numpy as np
import ompl.base as ob

from mmplan.modes import Mode
from mmplan.world import World

ROTATION_WEIGHT = 1e-3
MODE_WEIGHT = 1e-3
# An upper bound of the non-positional part of the distance (SO3 distance ≤ π/2).
NON_POSITION_DISTANCE_MAX = ROTATION_WEIGHT * math.pi / 2 + MODE_WEIGHT


def make_state_space(world: World) -> ob.CompoundStateSpace:
    """SE3 (bounded by the world) × DiscreteStateSpace(walk=0, fly=1)."""
    se3 = ob.SE3StateSpace()
    bounds = ob.RealVectorBounds(3)
    for axis in range(3):
        bounds.setLow(axis, float(world.bounds_min_m[axis]))
        bounds.setHigh(axis, float(world.bounds_max_m[axis]))
    se3.setBounds(bounds)
    se3.setSubspaceWeight(1, ROTATION_WEIGHT)
    space = ob.CompoundStateSpace()
    space.addSubspace(se3, 1.0)
    space.addSubspace(ob.DiscreteStateSpace(Mode.WALK.index, Mode.FLY.index), MODE_WEIGHT)
    space.setName("WalkFlySE3")
    return space


def write_state(state, p_WB_m, yaw_rad: float, mode: Mode) -> None:
    """Fill an OMPL state from a base position, heading and mode."""
    state[0].setXYZ(float(p_WB_m[0]), float(p_WB_m[1]), float(p_WB_m[2]))
    state[0].rotation().setAxisAngle(0.0, 0.0, 1.0, float(yaw_rad))
    state[1].value = mode.index


def read_position(state) -> tuple[float, float, float]:
    se3 = state[0]
    return (se3.getX(), se3.getY(), se3.getZ())


def read_mode(state) -> Mode:
    return Mode.from_index(state[1].value)


def read_yaw(state) -> float:
    r = state[0].rotation()
    return 2.0 * math.atan2(r.z, r.w)


def read_state(state) -> tuple[np.ndarray, float, Mode]:
    return np.array(read_position(state)), read_yaw(state), read_mode(state)
