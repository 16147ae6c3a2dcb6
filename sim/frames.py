"""Small frame helpers shared by the controllers (pure numpy).

Conventions follow the ROM: body frame x forward, y left, z up; Euler angles
θ_b = (roll, pitch, yaw) in ZYX order, R_WB = R_z(yaw) R_y(pitch) R_x(roll).
"""

from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

Surface = tuple[float, tuple[float, float, float, float]]  # (z_m, (xmin, ymin, xmax, ymax))
_EYE3 = np.eye(3)


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def R_WB(theta: Sequence[float]) -> np.ndarray:
    """Body-to-world rotation of ZYX Euler angles (roll, pitch, yaw)."""
    roll, pitch, yaw = theta
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def R_WB_batch(theta: np.ndarray) -> np.ndarray:
    """``R_WB`` of K angle triples (K, 3) -> (K, 3, 3)."""
    r, p, y = theta[:, 0], theta[:, 1], theta[:, 2]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack(
        [
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=-1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=-1),
            np.stack([-sp, cp * sr, cp * cr], axis=-1),
        ],
        axis=1,
    )


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-π, π)."""
    return float((a + np.pi) % (2.0 * np.pi) - np.pi)


def euler_rates_to_omega_B(theta: Sequence[float], theta_dot: Sequence[float]) -> np.ndarray:
    """Body angular velocity ω_B (rad/s) from ZYX Euler angles and their rates."""
    roll, pitch, _ = theta
    dr, dp, dy = theta_dot
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    return np.array([dr - sp * dy, cr * dp + sr * cp * dy, -sr * dp + cr * cp * dy])


def surface_height_m(surfaces: Iterable[Surface], x: float, y: float, z_max: float = np.inf) -> float:
    """Top of the highest surface under (x, y) not above ``z_max`` (-inf if none)."""
    best = -np.inf
    for z, (x0, y0, x1, y1) in surfaces:
        if x0 <= x <= x1 and y0 <= y <= y1 and z <= z_max and z > best:
            best = z
    return float(best)


def box_corners(center: np.ndarray, half: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Eight corners (8, 3) of an oriented box."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    return center + (signs * half) @ R.T


def obb_aabb_penetration_m(center: np.ndarray, half: np.ndarray, R: np.ndarray, box_center: np.ndarray, box_half: np.ndarray) -> np.ndarray:
    """Separating-axis penetration depth (m) of an oriented box into each axis-aligned box.

    ``box_center``/``box_half`` are (n, 3).  Returns (n,): the smallest overlap
    over the 15 SAT axes -- positive means the boxes intersect by that much,
    zero or negative means they are apart (or only touch).
    """
    return obb_aabb_penetration_batch_m(np.asarray(center, float)[None], np.asarray(half, float)[None], np.asarray(R, float)[None], box_center, box_half)[0]


def obb_aabb_penetration_batch_m(center: np.ndarray, half: np.ndarray, R: np.ndarray, box_center: np.ndarray, box_half: np.ndarray) -> np.ndarray:
    """``obb_aabb_penetration_m`` for K poses at once: center, half (K, 3), R (K, 3, 3) -> (K, n)."""
    box_center = np.atleast_2d(box_center)
    box_half = np.atleast_2d(box_half)
    K = center.shape[0]
    # the 9 edge-edge axes e_i x R[:, j], written out (a loop of np.cross cost 300 µs a pose)
    a, b, c = R[:, 0, :], R[:, 1, :], R[:, 2, :]  # (K, 3): components of the three body axes R[:, j]
    z = np.zeros_like(a)
    cross = np.concatenate([np.stack([z, -c, b], axis=-1), np.stack([c, z, -a], axis=-1), np.stack([-b, a, z], axis=-1)], axis=1)
    norms = np.sqrt(np.einsum("kij,kij->ki", cross, cross))  # (K, 9)
    keep = norms > 1e-9  # a body axis parallel to a world axis gives no separating axis
    cross = cross / np.where(keep, norms, 1.0)[..., None]
    axes = np.concatenate([np.broadcast_to(_EYE3, (K, 3, 3)), np.swapaxes(R, 1, 2), cross], axis=1)  # (K, 15, 3)
    # projection radii
    r_obb = np.einsum("kaj,kj->ka", np.abs(axes @ R), half)  # (K, 15)
    r_aabb = np.abs(axes) @ box_half.T  # (K, 15, n)
    dist = np.abs(axes @ np.swapaxes(box_center[None] - center[:, None, :], 1, 2))  # (K, 15, n)
    overlap = r_obb[..., None] + r_aabb - dist
    overlap[:, 6:, :] = np.where(keep[..., None], overlap[:, 6:, :], np.inf)
    return overlap.min(axis=1)
