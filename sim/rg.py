"""Explicit reference governor (RG) of Sihite et al., section III-A, eqs. 4-6.

The RG replaces a nominal (desired) reference ``x_r`` by an applied reference
``x_w`` that keeps a constraint vector ``h_w = h_r(q_d, q̇_d, x_w) >= 0``
satisfied while staying as close to ``x_r`` as it can.  Here it is written
for any constraint function: the caller supplies ``h(x) -> (m,)`` (with the
ROM state ``q_d, q̇_d`` closed over) and optionally its Jacobian
``dh/dx -> (m, n)``; without one a forward-difference Jacobian is used.  In
the walking controller ``x`` is the 12 leg joint references ``q_k`` and ``h``
stacks each stance foot's friction pyramid (see ``friction_pyramid_margins``).

Update law (paper eqs. 4-6), with ``e = x_r - x_w``::

    ẋ_w = v_r + v_t + v_n
    v_r = α̂_r e
    v_n = α̂_n Σ_k r_k r_kᵀ e
    v_t = Σ_k α̂_t n_k n_kᵀ e

    α̂_r = α_r  if min(h_w) >= 0 or min(h_r) >= 0, else 0
    α̂_t = α_t  if min(h_w) >= 0 or min(h_r) <  0, else 0
    α̂_n = +α_n if min(h_w) <= min(h_r) < 0
          -α_n if min(h_r) <  min(h_w) < 0
          0    otherwise

where ``h_r = h(x_r)``, ``C_r`` stacks the gradients (rows of ``dh/dx`` at
``x_w``) of the violated constraints and ``N_r = null(C_r) = [n_1 .. n_n]``.

Readings of what the paper leaves open (documented choices):

* ``r_k`` is never defined.  We read it as the orthonormal basis of the
  rowspace of ``C_r`` -- the constraint normals, the orthogonal complement
  of ``N_r``.  Then ``Σ r_k r_kᵀ e`` is the part of the error that points
  through the violated constraints and ``v_n`` moves ``x_w`` along the
  constraint normals: towards ``x_r`` when ``x_w`` is the more violated of
  the two (this raises ``h``) and away from it when ``x_r`` is (also
  raising ``h``), i.e. onto the boundary ``h_w = 0``, as the paper says.
* ``P`` of the Lyapunov function ``V = eᵀ P e`` is taken diagonal; the law is
  applied in the scaled coordinates ``z = P^{1/2} x`` so "closest" means
  closest in the P-metric.  ``P = I`` by default.
* The paper's law is continuous-time.  Followed literally with a time
  step, ``x_w`` chatters across ``h_w = 0``: inside, ``v_r`` pushes it out;
  outside, ``v_n`` pushes it back.  The motion this chattering averages to
  (its Filippov sliding mode) is the tangential part.  We integrate that
  sliding mode directly:  a constraint counts as *violated* when it is
  already negative **or** when the forward-Euler step would make it negative
  (linearised, ``h_i + dt·∇h_i·ẋ_w < 0``).  While ``x_w`` is feasible the
  normal component of ``v_r`` through those constraints is dropped, so ``x_w``
  stops at the boundary and slides along it.  The active set is grown until
  the linearised step violates nothing new.
* ``v_n`` when ``x_w`` is infeasible.  Eq. 5's ``±α_n r_k r_kᵀ e`` reaches
  the boundary only if ``h`` falls monotonically from ``x_w`` towards ``x_r``
  along the normals.  In closed loop ``x_w`` is usually made infeasible by the
  ROM state moving, not by the reference, and then the sign rule can push
  ``x_w`` the wrong way (a runaway we saw in the walking loop).  By default
  (``restore_normal``) ``v_n`` is therefore the Gauss-Newton step onto
  ``h = 0`` within span{r_k}: ``v_n = α_n R (C_r R)^+ (-h_violated)``, which
  does what the paper says ``v_n`` is for ("drives x_w into the boundary"),
  capped at the speed of eq. 5's ``v_n`` (``α_n |Σ r_k r_kᵀ e|``).
  ``restore_normal=False`` keeps eq. 5 literally.
* Discrete-time safeguard, so a feasible ``x_w`` never becomes infeasible
  through the RG's own step (curvature of ``h``): after the step, up to two
  Gauss-Newton corrections onto ``h = 0`` of the constraints that went
  negative, each no longer than the step itself, then the step is halved
  until ``h >= 0`` (at worst ``x_w`` is held).  The ROM state moving under a fixed ``x_w`` can still make ``h_w``
  negative; the paper's ``v_n`` (and ``v_r`` when ``x_r`` is feasible) then
  bring it back.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from mmplan.errors import ConfigError, ModelError

ConstraintFn = Callable[[np.ndarray], np.ndarray]
JacobianFn = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class RGGains:
    """Rates of eq. 6 (1/s) and the discrete-time safeguard settings."""

    # the rates have no defaults here: simulation.rg (mmplan.config_sim) owns them
    alpha_r: float  # 1/s, direct convergence to x_r
    alpha_t: float  # 1/s, sliding along the boundary (nullspace of violated rows)
    alpha_n: float  # 1/s, return onto the boundary along the constraint normals
    max_halvings: int = 12  # step halvings before x_w is held
    fd_step: float = 1e-6  # forward-difference step for the Jacobian (units of x)
    feasibility_tol: float = 1e-9  # units of h: h >= -tol counts as satisfied (absorbs round-off on h = 0)
    restore_normal: bool = True  # infeasible x_w: v_n is the Gauss-Newton step onto h = 0 (False: eq. 5 literally)

    def __post_init__(self) -> None:
        for name in ("alpha_r", "alpha_t", "alpha_n"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"reference governor: {name} = {value!r}: must be a finite rate >= 0 (1/s)")
        if self.max_halvings < 0:
            raise ConfigError(f"reference governor: max_halvings = {self.max_halvings!r}: must be >= 0")
        if not self.feasibility_tol >= 0:
            raise ConfigError(f"reference governor: feasibility_tol = {self.feasibility_tol!r}: must be >= 0")
        if not self.fd_step > 0:
            raise ConfigError(f"reference governor: fd_step = {self.fd_step!r}: must be > 0")


@dataclass(frozen=True)
class RGStep:
    """One RG update: the new applied reference and what decided it."""

    x_w: np.ndarray  # applied reference after the step
    h_w: np.ndarray  # h at the new x_w
    h_r: np.ndarray  # h at the desired x_r
    violated: np.ndarray  # (m,) bool, rows that formed C_r this step
    alpha_hat: tuple[float, float, float]  # (α̂_r, α̂_t, α̂_n) as applied
    step_scale: float  # fraction of the Euler step kept by the safeguard (1 = full)


def finite_difference_jacobian(h: ConstraintFn, x: np.ndarray, step: float = 1e-6, h0: Optional[np.ndarray] = None) -> np.ndarray:
    """Forward-difference ``dh/dx`` (m, n) at ``x``."""
    x = np.asarray(x, dtype=float)
    base = np.asarray(h(x), dtype=float) if h0 is None else h0
    jac = np.empty((base.size, x.size))
    for j in range(x.size):
        xp = x.copy()
        xp[j] += step
        jac[:, j] = (np.asarray(h(xp), dtype=float) - base) / step
    return jac


def _row_and_null_space(rows: np.ndarray, n: int, rtol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal bases (n, r) of the rowspace and (n, n-r) of the nullspace of ``rows``."""
    if rows.shape[0] == 0:
        return np.zeros((n, 0)), np.eye(n)
    _, s, vt = np.linalg.svd(rows, full_matrices=True)
    rank = int(np.sum(s > rtol * max(s[0], 1e-300))) if s.size else 0
    return vt[:rank].T, vt[rank:].T


def alpha_hat(min_h_w: float, min_h_r: float, gains: RGGains) -> tuple[float, float, float]:
    """The switching scalars (α̂_r, α̂_t, α̂_n) of eq. 6."""
    a_r = gains.alpha_r if (min_h_w >= 0 or min_h_r >= 0) else 0.0
    a_t = gains.alpha_t if (min_h_w >= 0 or min_h_r < 0) else 0.0
    if min_h_w <= min_h_r < 0:
        a_n = gains.alpha_n
    elif min_h_r < min_h_w < 0:
        a_n = -gains.alpha_n
    else:
        a_n = 0.0
    return a_r, a_t, a_n


def rg_velocity(
    e: np.ndarray,
    h_w: np.ndarray,
    h_r: np.ndarray,
    jac_w: np.ndarray,
    dt_s: float,
    gains: RGGains,
) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float]]:
    """ẋ_w of eqs. 4-6 (sliding-mode reading, see module doc) in the scaled coordinates.

    ``e = x_r - x_w``; ``jac_w`` is dh/dx at x_w.  Returns (ẋ_w, violated rows, α̂).
    """
    n = e.size
    min_h_w, min_h_r = float(np.min(h_w)), float(np.min(h_r))
    a_r, a_t, a_n = alpha_hat(min_h_w, min_h_r, gains)
    feasible_w = min_h_w >= 0
    violated = h_w < 0
    xdot = np.zeros(n)
    for _ in range(h_w.size + 1):
        rows = jac_w[violated]
        norms = np.linalg.norm(rows, axis=1, keepdims=True)
        rows = rows / np.where(norms > 0, norms, 1.0)
        range_basis, null_basis = _row_and_null_space(rows, n)
        e_t = null_basis @ (null_basis.T @ e)
        e_n = range_basis @ (range_basis.T @ e)
        if feasible_w and violated.any():
            # x_w is against the boundary: the paper's chattering averages to sliding along it
            # (v_r + v_t projected on N_r) plus the normal motion that lands on h = 0 this step.
            jac_a = jac_w[violated]
            y = np.linalg.lstsq(jac_a @ range_basis, -h_w[violated] / dt_s, rcond=None)[0]
            xdot = (a_r + a_t) * e_t + range_basis @ y
        elif feasible_w or not gains.restore_normal:
            xdot = a_r * e + a_t * e_t + a_n * e_n  # eq. 5 as written
        else:
            # x_w infeasible: v_n as the Gauss-Newton step onto h = 0 in span{r_k} (see module doc)
            jac_v = jac_w[violated]
            y = np.linalg.lstsq(jac_v @ range_basis, -h_w[violated], rcond=None)[0]
            v_n = abs(a_n) * (range_basis @ y)
            # no faster than eq. 5's v_n would move (a weak gradient must not fling x_w away)
            cap = abs(a_n) * float(np.linalg.norm(e_n))
            norm = float(np.linalg.norm(v_n))
            if norm > cap:
                v_n *= cap / norm
            xdot = a_r * e + a_t * e_t + v_n
        if not feasible_w:
            break
        predicted = h_w + dt_s * (jac_w @ xdot)
        newly = (predicted < 0) & ~violated
        if not newly.any():
            break
        violated = violated | newly
    return xdot, violated, (a_r, a_t, a_n)


class ReferenceGovernor:
    """Stateless stepping of the applied reference ``x_w`` towards ``x_r`` under ``h(x) >= 0``.

    ``p_diag`` is the diagonal of P in V = (x_r - x_w)ᵀ P (x_r - x_w) (default all ones).
    """

    def __init__(self, gains: RGGains, p_diag: Optional[np.ndarray] = None):
        self.gains = gains
        self.p_diag = None if p_diag is None else np.asarray(p_diag, dtype=float)
        if self.p_diag is not None and not np.all(self.p_diag > 0):
            raise ConfigError(f"reference governor: p_diag = {self.p_diag.tolist()}: every weight must be > 0")

    def step(
        self,
        x_w: np.ndarray,
        x_r: np.ndarray,
        h: ConstraintFn,
        dt_s: float,
        jac: Optional[JacobianFn] = None,
    ) -> RGStep:
        """Advance ``x_w`` by one step of ``dt_s`` seconds. ``h``/``jac`` take unscaled x."""
        if not dt_s > 0:
            raise ConfigError(f"reference governor: dt_s = {dt_s!r}: must be > 0 (s)")
        x_w = np.asarray(x_w, dtype=float)
        x_r = np.asarray(x_r, dtype=float)
        if x_w.shape != x_r.shape or x_w.ndim != 1:
            raise ModelError(f"reference governor: x_w shape {x_w.shape} and x_r shape {x_r.shape} must be equal 1-D")
        w = np.ones_like(x_w) if self.p_diag is None else np.sqrt(self.p_diag)
        if w.shape != x_w.shape:
            raise ConfigError(f"reference governor: p_diag has {w.size} weights, reference has {x_w.size} entries")

        h_w = np.asarray(h(x_w), dtype=float)
        h_r = np.asarray(h(x_r), dtype=float)
        if not (np.all(np.isfinite(h_w)) and np.all(np.isfinite(h_r))):
            raise ModelError(f"reference governor: constraint function returned non-finite values h_w={h_w}, h_r={h_r}")
        jac_x = np.asarray(jac(x_w), dtype=float) if jac is not None else finite_difference_jacobian(h, x_w, self.gains.fd_step, h_w)
        jac_z = jac_x / w  # dh/dz with z = w * x
        e_z = w * (x_r - x_w)
        tol = self.gains.feasibility_tol
        h_w_eff = np.where(h_w >= -tol, np.maximum(h_w, 0.0), h_w)  # round-off on h = 0 is "on the boundary"
        zdot, violated, a_hat = rg_velocity(e_z, h_w_eff, h_r, jac_z, dt_s, self.gains)
        dx = dt_s * zdot / w

        if float(np.min(h_w)) < -self.gains.feasibility_tol:
            x_new = x_w + dx
            return RGStep(x_new, np.asarray(h(x_new), dtype=float), h_r, violated, a_hat, 1.0)

        # Feasible start: never leave the feasible set through our own step.
        scale = 1.0
        for _ in range(self.gains.max_halvings + 1):
            x_new = self._restore(x_w + scale * dx, h, jac, w, scale * float(np.linalg.norm(w * dx)))
            h_new = np.asarray(h(x_new), dtype=float)
            if float(np.min(h_new)) >= -self.gains.feasibility_tol:
                return RGStep(x_new, h_new, h_r, violated, a_hat, scale)
            scale *= 0.5
        return RGStep(x_w.copy(), h_w, h_r, violated, a_hat, 0.0)

    def _restore(self, x: np.ndarray, h: ConstraintFn, jac: Optional[JacobianFn], w: np.ndarray, limit: float) -> np.ndarray:
        """Up to two Gauss-Newton steps putting the negative constraints back on h = 0, each no
        longer (P-metric, weights ``w``) than ``limit``, the RG step it corrects: a correction is a
        local fix of the step's curvature error, and where the gradient is weak or the pyramid
        strongly nonlinear an unbounded one flung x_w to yaw rates of 10^3 rad/s (the halving
        below then takes over)."""
        for _ in range(2):
            hx = np.asarray(h(x), dtype=float)
            bad = hx < 0
            if not bad.any() or float(np.min(hx)) >= -self.gains.feasibility_tol:
                return x
            j = np.asarray(jac(x), dtype=float) if jac is not None else finite_difference_jacobian(h, x, self.gains.fd_step, hx)
            delta = -np.linalg.pinv(j[bad]) @ hx[bad]
            norm = float(np.linalg.norm(w * delta))
            if norm > limit:
                delta *= limit / norm
            x = x + delta
        return x


def pyramid_faces(fx, fy, fz, mu):
    """The five faces of one foot's friction pyramid, each >= 0 inside, in N:
    (μf_z - f_x, μf_z + f_x, μf_z - f_y, μf_z + f_y, f_z).

    Plain arithmetic, so numpy arrays and CasADi expressions alike: the walking controller's
    compiled lookahead (``sim.control_compiled``), the RG tests and the tracking check all use it.
    """
    return (mu * fz - fx, mu * fz + fx, mu * fz - fy, mu * fz + fy, fz)


def friction_pyramid_margins(grf_N: np.ndarray, in_contact: np.ndarray, mu: float) -> np.ndarray:
    """h of the paper for a set of feet: per stance foot the five ``pyramid_faces`` in N.

    ``grf_N`` (k, 3) are contact forces in the surface frame (z up).  Swing feet
    (``in_contact`` False) contribute no constraint: their rows are dropped, so
    the result has 5·(number of stance feet) entries.
    """
    grf_N = np.asarray(grf_N, dtype=float).reshape(-1, 3)
    f = grf_N[np.asarray(in_contact, dtype=bool).reshape(-1)]
    return np.stack(pyramid_faces(f[:, 0], f[:, 1], f[:, 2], mu), axis=1).reshape(-1)


def friction_cone_margin_N(grf_N: np.ndarray, mu: float) -> np.ndarray:
    """Per-foot worst pyramid face min(μf_z - |f_x|, μf_z - |f_y|, f_z) in N, shape grf_N.shape[:-1]."""
    grf_N = np.asarray(grf_N, dtype=float)
    faces = pyramid_faces(grf_N[..., 0], grf_N[..., 1], grf_N[..., 2], mu)
    return np.minimum.reduce(faces)
