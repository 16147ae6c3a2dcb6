"""The ROM's vectors: named slices of the state, the input and the run-time parameter vector.

``pack_params`` flattens a :class:`ModelConfig`, the power model's actuator
data and the walkable surfaces into the parameter vector every compiled
function takes (so one library serves every configuration); ``P``, ``X`` and
``U`` name its entries and those of the state ``x`` (20,) and the input ``u``
(28,) -- see ``sim.rom`` for their meaning.  ``E`` names the rows of the ROM's
power vector (and the columns of every energy array), and ``energy_columns``
is the one place that says which of them a power-model kind integrates.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from mmplan.config_model import ModelConfig
from mmplan.config_power import PowerModelConfig, PowerModelKind
from mmplan.errors import ConfigError, ModelError
from mmplan.sim.power_model import joint_params

LEG_NAMES: tuple[str, str, str, str] = ("FL", "FR", "HL", "HR")
LEG_SIDE: tuple[int, int, int, int] = (1, -1, 1, -1)  # +1 left, -1 right
NX_BODY = 12  # the rigid body's state (q_d, qdot_d)
NX = 20  # with the feet's bristle deflections
NU = 28


def leg(s: slice, i: int) -> slice:
    """Leg ``i``'s 3-vector within a slice of four 3-vectors (per leg, in LEG_NAMES order)."""
    return slice(s.start + 3 * i, s.start + 3 * i + 3)


class X:
    """Named slices of the state x (20,)."""

    pos = slice(0, 3)  # m, body COM, world
    theta = slice(3, 6)  # rad, (roll, pitch, yaw) ZYX
    q = slice(0, 6)  # generalised coordinates q_d
    vel = slice(6, 9)  # m/s
    theta_dot = slice(9, 12)  # rad/s
    qd = slice(6, 12)
    body = slice(0, NX_BODY)  # the rigid body: (q_d, qdot_d)
    bristle = slice(12, 20)  # m, each foot's bristle deflection (z_x, z_y) along world x and y, LEG_NAMES order


class U:
    """Named slices of the input u (28,)."""

    q = slice(0, 12)  # joint references q_k, per leg (phi, psi, l)
    qd = slice(12, 24)  # their rates
    thrust = slice(24, 28)  # N, rotor thrust commands


class P:
    """Named entries of the run-time parameter vector (``pack_params``)."""

    mass = 0
    inertia = slice(1, 4)
    g = 4
    hips = slice(5, 17)  # four 3-vectors, body frame
    d_t = 17
    skids = slice(18, 30)  # four 3-vectors, body frame
    ground = slice(30, 38)  # k_p, k_d, mu_s, mu_c, v_s, mu_v, v_reg, max_pen
    k_tau = 38
    t_max = 39
    spin = slice(40, 44)
    dt = 44
    cos_lim = 45
    fom = 46
    rho = 47
    area = 48
    lmin = 49
    lmax = 50
    actuator = slice(51, 58)  # JointActuatorParams in field order: k_t, N, R, eta_g, eta_r, thigh, shank
    drive_eff = 58  # rotor drive efficiency eta_motor eta_ESC
    bristle = slice(59, 62)  # breakaway deflection (m), damping sigma_1 / sigma_0 (s), tau_relax (s): the feet's bristles (sim.rom_model)
    surfaces = 62  # then five entries a surface: z, xmin, ymin, xmax, ymax; then two a surface: mu_s, mu_c (``friction``)


def ground_point_xy(foot_W: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(..., 4, 2) xy of each foot's point on the ground: the foot (..., 4, 3) less its bristle
    deflection in the state x (..., NX).  This point moves only when the foot slides: the slip
    speed is its speed, not the foot's, whose pad also deflects elastically (at most
    ``ground.bristle_breakaway_m``, 60 um at the defaults) while it holds."""
    return foot_W[..., :2] - x[..., X.bristle].reshape(*x.shape[:-1], 4, 2)


def friction_base(n_surf: int) -> int:
    """Index of the first surface's (mu_s, mu_c) in the parameter vector of ``n_surf`` surfaces."""
    return P.surfaces + 5 * n_surf


def n_params(n_surf: int) -> int:
    return P.surfaces + 7 * n_surf


class E:
    """Rows of the ROM's power vector (W) and columns of its energy arrays (J), see ``sim.power_model``."""

    joint_mechanical_positive = 0  # sum_k max(tau_k qdot_k, 0), the paper's P_j
    joint_net = 1  # sum_k tau_k qdot_k (all negative work recovered)
    rotor_shaft = 2  # momentum theory with FM
    joint_electrical = 3  # gearbox, copper losses, regeneration efficiency
    rotor_electrical = 4  # shaft power / drive efficiency
    size = 5


def energy_columns(kind: PowerModelKind) -> tuple[int, int]:
    """(joint column, rotor column) of the energy arrays that the power model ``kind`` integrates."""
    if kind == "mechanical":
        return E.joint_mechanical_positive, E.rotor_shaft
    if kind == "electrical":
        return E.joint_electrical, E.rotor_electrical
    raise ConfigError(f"power model kind = {kind!r}: expected 'electrical' or 'mechanical'")


def layout(cls) -> list:
    """(name, value) of a slice class, for cache keys."""
    return sorted((k, repr(v)) for k, v in vars(cls).items() if not k.startswith("__"))


N_BASE_PARAMS = P.surfaces  # length of the parameter vector before the surfaces
SURFACE_BUCKETS = (2, 8, 32, 64)  # compiled variants by surface count (the ground plus a platform share one)
BIG = 1e9

Surface = tuple[float, tuple[float, float, float, float]]
Friction = tuple[float, float]  # (mu_s, mu_c) of one surface
GROUND: tuple[Surface, ...] = ((0.0, (-math.inf, -math.inf, math.inf, math.inf)),)


def pack_params(
    cfg: ModelConfig, power: PowerModelConfig, surfaces: Sequence[Surface], n_surf: int, friction: Sequence[Friction] = ()
) -> np.ndarray:
    """Flatten the model configuration, the actuator data, the surfaces and their friction (default:
    the model's ``ground.mu_s`` / ``mu_c`` for every surface) into the run-time parameter vector."""
    act = joint_params(power.joint, cfg)  # refuses a leg length range the knee linkage cannot make (sim.power_model)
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
        *(float(v) for v in act),
        power.rotor_drive.drive_efficiency,
        g.bristle_breakaway_m,
        g.bristle_damping_s,
        g.bristle_relax_s,
    ]
    if len(base) != N_BASE_PARAMS:  # the layout P and this list are edited together
        raise ModelError(f"parameter vector has {len(base)} base entries, the layout P expects {N_BASE_PARAMS}")
    surf = []
    for z, (x0, y0, x1, y1) in surfaces:
        surf += [z, max(x0, -BIG), max(y0, -BIG), min(x1, BIG), min(y1, BIG)]
    for _ in range(n_surf - len(surfaces)):
        surf += [-BIG, BIG, BIG, -BIG, -BIG]  # never under anything
    mu = [c for pair in friction for c in pair] + [g.mu_s, g.mu_c] * (n_surf - len(friction))
    return np.asarray(base + surf + mu, dtype=float)


def validate_friction(friction, n_surfaces: int) -> tuple[Friction, ...]:
    """One (mu_s, mu_c) a surface, 0 < mu_c <= mu_s, or () for the model's everywhere."""
    if friction is None:
        return ()
    out = []
    for k, f in enumerate(friction):
        try:
            mu_s, mu_c = (float(v) for v in f)
        except (TypeError, ValueError):
            raise ConfigError(f"surface {k} friction: expected (mu_s, mu_c), got {f!r}") from None
        if not (math.isfinite(mu_s) and math.isfinite(mu_c) and 0 < mu_c <= mu_s):
            raise ConfigError(f"surface {k} friction: (mu_s, mu_c) = {(mu_s, mu_c)}: need 0 < mu_c <= mu_s, both finite")
        out.append((mu_s, mu_c))
    if out and len(out) != n_surfaces:
        raise ConfigError(f"friction: {len(out)} (mu_s, mu_c) pairs for {n_surfaces} surfaces")
    return tuple(out)


def validate_surfaces(surfaces: Sequence[Surface]) -> tuple[Surface, ...]:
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
