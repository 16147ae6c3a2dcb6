"""Reference governor (paper eqs. 4-6) on small constructed cases."""

import numpy as np
import pytest

from mmplan.errors import ConfigError
from mmplan.sim.rg import (
    ReferenceGovernor,
    RGGains,
    alpha_hat,
    finite_difference_jacobian,
    friction_cone_margin_N,
    friction_pyramid_margins,
)

DT = 1e-3


def run(rg, x_w, x_r, h, jac=None, steps=3000):
    xs, hs = [np.array(x_w, float)], [np.min(h(np.asarray(x_w, float)))]
    for _ in range(steps):
        out = rg.step(xs[-1], np.asarray(x_r, float), h, DT, jac)
        xs.append(out.x_w)
        hs.append(float(np.min(out.h_w)))
    return np.array(xs), np.array(hs)


def half_plane(x):  # x0 <= 1
    return np.array([1.0 - x[0]])


def half_plane_jac(x):
    return np.array([[-1.0, 0.0]])


def disk(x):  # |x| <= 1
    return np.array([1.0 - x @ x])


def test_converges_to_feasible_reference():
    rg = ReferenceGovernor(RGGains(alpha_r=10, alpha_t=10, alpha_n=20))
    xs, hs = run(rg, [0.0, 0.0], [0.5, -0.7], half_plane, half_plane_jac, steps=1000)
    assert np.allclose(xs[-1], [0.5, -0.7], atol=1e-6)
    assert hs.min() >= -1e-9
    # monotone decrease of V = |x_r - x_w|^2
    v = np.sum((xs - [0.5, -0.7]) ** 2, axis=1)
    assert np.all(np.diff(v) <= 1e-15)


def test_stops_at_boundary_and_slides_along_it():
    rg = ReferenceGovernor(RGGains(alpha_r=10, alpha_t=10, alpha_n=20))
    xs, hs = run(rg, [0.0, 0.0], [2.0, 3.0], half_plane, half_plane_jac, steps=1500)
    assert hs.min() >= -1e-9  # never crosses (tolerance 1e-9)
    # reaches the boundary x0 = 1 and keeps moving along it to the closest feasible point (1, 3)
    hit = np.flatnonzero(xs[:, 0] >= 1.0 - 1e-9)
    assert hit.size > 0
    first = hit[0]
    assert xs[first, 1] < 2.9  # it hit the wall before finishing the y motion ...
    assert np.all(xs[first:, 0] >= 1.0 - 1e-9)  # ... stayed on it ...
    assert np.all(np.diff(xs[first:, 1]) >= -1e-12)  # ... and slid monotonically
    assert np.allclose(xs[-1], [1.0, 3.0], atol=1e-5)


def test_slides_on_curved_boundary_to_closest_point_fd_jacobian():
    rg = ReferenceGovernor(RGGains(alpha_r=10, alpha_t=10, alpha_n=20))
    x_r = np.array([-2.0, 2.0])
    xs, hs = run(rg, [0.9, 0.0], x_r, disk, None, steps=3000)
    assert hs.min() >= -1e-9
    assert np.allclose(xs[-1], x_r / np.linalg.norm(x_r), atol=2e-3)


def test_p_weighting_changes_the_closest_point():
    """Under V = eᵀPe the fixed point is the P-closest feasible point on x0 + x1 <= 1."""
    h = lambda x: np.array([1.0 - x[0] - x[1]])  # noqa: E731
    rg = ReferenceGovernor(RGGains(alpha_r=10, alpha_t=10, alpha_n=20), p_diag=np.array([1.0, 4.0]))
    xs, hs = run(rg, [0.0, 0.0], [2.0, 2.0], h, None, steps=4000)
    # minimise (2-a)^2 + 4(2-b)^2 s.t. a + b = 1: 2-a = 4(2-b) -> a = -0.4, b = 1.4 (P = I would give 0.5, 0.5)
    assert hs.min() >= -1e-9
    assert np.allclose(xs[-1], [-0.4, 1.4], atol=1e-3)


def _pyramid_case(seed):
    """A linear contact model f = A x + b for one foot (3 forces from a 4-D reference)."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(3, 4))
    b = np.array([0.0, 0.0, 10.0])
    mu = 0.6

    def h(x):
        return friction_pyramid_margins((a @ x + b)[None, :], np.array([True]), mu)

    return h, rng


@pytest.mark.parametrize("seed", range(12))
def test_never_enters_violated_set_from_feasible_start(seed):
    h, rng = _pyramid_case(seed)
    rg = ReferenceGovernor(RGGains(alpha_r=30, alpha_t=30, alpha_n=60))
    x_w = np.zeros(4)  # f = (0, 0, 10): strictly inside
    x_r = rng.normal(scale=20.0, size=4)  # mostly far outside the pyramid
    xs, hs = run(rg, x_w, x_r, h, None, steps=600)
    assert hs.min() >= -1e-9
    if np.min(h(x_r)) >= 0:
        assert np.allclose(xs[-1], x_r, atol=1e-4)
    else:
        # ended on the boundary, closer to x_r than the start
        assert np.min(h(xs[-1])) < 1e-3
        assert np.linalg.norm(xs[-1] - x_r) < np.linalg.norm(x_w - x_r)


def test_infeasible_start_returns_to_boundary():
    """x_w starts outside (e.g. the ROM state moved): eq. 6's α̂_n brings it back onto h = 0."""
    rg = ReferenceGovernor(RGGains(alpha_r=10, alpha_t=10, alpha_n=20))
    # x_r more violated than x_w -> α̂_n = -α_n (move away from x_r along the normal)
    xs, hs = run(rg, [1.5, 0.0], [3.0, 1.0], half_plane, half_plane_jac, steps=1500)
    assert hs[0] < 0
    assert hs[-1] > -1e-3 and xs[-1][0] <= 1.0 + 1e-3
    assert abs(xs[-1][1] - 1.0) < 1e-3  # tangential part still converged
    # x_r feasible, x_w infeasible -> v_r alone drives it into the set
    xs, hs = run(rg, [1.5, 0.0], [0.0, 0.0], half_plane, half_plane_jac, steps=1500)
    assert hs[-1] >= 0 and np.allclose(xs[-1], 0.0, atol=1e-5)


def test_alpha_hat_switching_rules():
    g = RGGains(alpha_r=1.0, alpha_t=2.0, alpha_n=3.0)
    assert alpha_hat(0.5, 0.5, g) == (1.0, 2.0, 0.0)  # both feasible
    assert alpha_hat(0.5, -0.5, g) == (1.0, 2.0, 0.0)  # x_w feasible, x_r not
    assert alpha_hat(-0.5, 0.5, g) == (1.0, 0.0, 0.0)  # x_r feasible: go straight there
    assert alpha_hat(-0.9, -0.5, g) == (0.0, 2.0, 3.0)  # x_w more violated: towards x_r
    assert alpha_hat(-0.2, -0.5, g) == (0.0, 2.0, -3.0)  # x_r more violated: away from it


def test_finite_difference_jacobian_matches_analytic():
    x = np.array([0.3, -0.4])
    assert np.allclose(finite_difference_jacobian(disk, x), [[-0.6, 0.8]], atol=1e-5)


def test_pyramid_margins_and_cone_margin():
    grf = np.array([[1.0, -2.0, 10.0], [0.0, 0.0, 5.0], [9.0, 0.0, 10.0]])
    contact = np.array([True, False, True])
    h = friction_pyramid_margins(grf, contact, 0.5)
    assert h.shape == (10,)
    assert np.allclose(h[:5], [4.0, 6.0, 7.0, 3.0, 10.0])
    assert np.allclose(friction_cone_margin_N(grf, 0.5), [3.0, 2.5, -4.0])


def test_bad_gains_raise_config_error_naming_field():
    with pytest.raises(ConfigError, match="alpha_t"):
        RGGains(alpha_r=1.0, alpha_t=-1.0, alpha_n=1.0)
