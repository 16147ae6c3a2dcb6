"""One RG step in closed form, branch by branch (written to kill sim/rg.py's mutants).

Every case is the half-plane h(x) = 1 - x0 (gradient (-1, 0)) in 2-D, with
the three rates different (α_r = 10, α_t = 20, α_n = 40 /s) and dt = 1 ms,
so each term of eqs. 4-6 moves x_w by its own amount; the expected x_w is
worked out by hand from the module's update law.  The safeguard cases use
a constraint the linearisation cannot see (a cliff with zero gradient).
"""

import numpy as np
import pytest

from mmplan.errors import ConfigError, ModelError
from mmplan.sim.rg import ReferenceGovernor, RGGains, alpha_hat, finite_difference_jacobian, rg_velocity

DT = 1e-3
GAINS = RGGains(alpha_r=10.0, alpha_t=20.0, alpha_n=40.0)


def plane(x):  # x0 <= 1
    return np.array([1.0 - x[0]])


def plane_jac(x):
    return np.array([[-1.0, 0.0]])


def step(x_w, x_r, gains=GAINS, h=plane, jac=plane_jac, p_diag=None):
    return ReferenceGovernor(gains, p_diag).step(np.array(x_w, float), np.array(x_r, float), h, DT, jac)


def test_inside_with_nothing_active_it_moves_at_alpha_r_plus_alpha_t():
    # no violated row: N_r = I, so v_r + v_t = (α_r + α_t) e and v_n = 0
    out = step([0.0, 0.0], [0.5, 0.3])
    assert out.x_w == pytest.approx([0.015, 0.009], abs=1e-15)
    assert out.h_w == pytest.approx([0.985]) and out.h_r == pytest.approx([0.5])
    assert out.alpha_hat == (10.0, 20.0, 0.0) and out.step_scale == 1.0 and not out.violated.any()


def test_on_the_boundary_it_slides_along_it():
    out = step([1.0, 0.0], [2.0, 0.5])  # x_r outside: the normal part of e is dropped
    assert out.x_w == pytest.approx([1.0, 0.015], abs=1e-15)
    assert out.violated.tolist() == [True] and out.step_scale == 1.0
    assert out.alpha_hat == (10.0, 20.0, 0.0)


def test_a_step_that_would_overshoot_lands_on_the_boundary():
    # full step: x0 += 30 * 1.01 * dt = 0.0303 > 0.01 of room; the normal motion is cut to exactly the room
    out = step([0.99, 0.0], [2.0, 0.5])
    assert out.x_w == pytest.approx([1.0, 0.015], abs=1e-12)
    assert abs(out.h_w[0]) < 1e-12 and out.violated.tolist() == [True]


def test_boundary_round_off_within_the_tolerance_counts_as_on_it():
    # h_w = -5e-10 >= -tol: the feasible branch (slide), not the infeasible one (which would also move x0)
    out = step([1.0 + 5e-10, 0.0], [2.0, 0.5])
    assert out.x_w[0] == pytest.approx(1.0 + 5e-10, abs=1e-13) and out.x_w[1] == pytest.approx(0.015)
    assert out.alpha_hat == (10.0, 20.0, 0.0)
    # 2e-9 outside is outside: α̂_r = 0 (x_r is violated too), α̂_n = -α_n (x_r the more violated)
    assert step([1.0 + 2e-9, 0.0], [2.0, 0.5]).alpha_hat == (0.0, 20.0, -40.0)
    # the tolerance is a setting: zero tolerance makes the same round-off infeasible
    strict = RGGains(10.0, 20.0, 40.0, feasibility_tol=0.0)
    assert step([1.0 + 5e-10, 0.0], [2.0, 0.5], gains=strict).alpha_hat == (0.0, 20.0, -40.0)


def test_outside_with_a_feasible_reference_it_goes_straight_there():
    out = step([1.5, 0.0], [0.0, 0.0])  # α̂ = (α_r, 0, 0): x_w += α_r e dt
    assert out.x_w == pytest.approx([1.485, 0.0], abs=1e-15)
    assert out.h_w == pytest.approx([-0.485]) and out.step_scale == 1.0
    assert out.alpha_hat == (10.0, 0.0, 0.0) and out.violated.tolist() == [True]


def test_outside_the_normal_motion_is_the_gauss_newton_step_onto_the_boundary():
    # x_r more violated (α̂_n = -α_n): v_n = α_n R (C R)^+ (-h_w) = 40 * (-0.5, 0); v_t = 20 * (0, 1)
    out = step([1.5, 0.0], [3.0, 1.0])
    assert out.x_w == pytest.approx([1.48, 0.02], abs=1e-15)
    assert out.alpha_hat == (0.0, 20.0, -40.0)
    # eq. 5 literally (restore_normal=False): v_n = -α_n e_n = -40 * (1.5, 0)
    literal = RGGains(10.0, 20.0, 40.0, restore_normal=False)
    assert step([1.5, 0.0], [3.0, 1.0], gains=literal).x_w == pytest.approx([1.44, 0.02], abs=1e-15)


def test_the_gauss_newton_normal_motion_is_capped_at_the_speed_of_eq_5():
    # x_w more violated (α̂_n = +α_n): the Gauss-Newton v_n would be 40 * (-2, 0), eq. 5's speed is 40 * 1.5
    out = step([3.0, 0.0], [1.5, 1.0])
    assert out.alpha_hat == (0.0, 20.0, 40.0)
    assert out.x_w == pytest.approx([2.94, 0.02], abs=1e-15)
    # under the cap the step is the Gauss-Newton one: 40 * (-0.25, 0), eq. 5's speed is 40 * 0.5
    assert step([1.25, 0.0], [1.75, 1.0]).x_w == pytest.approx([1.24, 0.02], abs=1e-15)


def test_p_weighting_scales_the_step_per_coordinate():
    # z = sqrt(P) x: far from the boundary the step in x is the same (α_r + α_t) e whatever P
    assert step([0.0, 0.0], [0.5, 0.3], p_diag=np.array([4.0, 9.0])).x_w == pytest.approx([0.015, 0.009], abs=1e-15)
    # on the boundary too: the slide is along x1, the wall's normal is x0
    assert step([1.0, 0.0], [2.0, 0.5], p_diag=np.array([4.0, 9.0])).x_w == pytest.approx([1.0, 0.015], abs=1e-15)


def cliff(x):  # feasible for x0 < 0.5, with no gradient to warn of the edge
    return np.array([1.0 if x[0] < 0.5 else -1.0])


def flat(x):
    return np.zeros((1, 2))


def test_the_safeguard_halves_a_step_that_would_leave_the_set():
    # full step 0.03 m in x0 from 0.49 crosses the cliff; half (0.015) too; a quarter (0.0075) does not
    out = step([0.49, 0.0], [1.49, 0.0], h=cliff, jac=flat)
    assert out.step_scale == 0.25 and out.x_w == pytest.approx([0.4975, 0.0], abs=1e-15)
    assert out.h_w.tolist() == [1.0]


def test_the_safeguard_tries_twelve_halvings_then_holds_x_w():
    # 1e-5 m of room: 0.03 * 2**-12 = 7.3e-6 m fits, 0.03 * 2**-11 does not
    out = step([0.5 - 1e-5, 0.0], [1.49, 0.0], h=cliff, jac=flat)
    assert out.step_scale == 2.0**-12
    # 5e-6 m of room: nothing fits within 12 halvings, x_w is held where it was
    x_w = np.array([0.5 - 5e-6, 0.0])
    out = ReferenceGovernor(GAINS).step(x_w, np.array([1.49, 0.0]), cliff, DT, flat)
    assert out.step_scale == 0.0 and out.x_w.tolist() == x_w.tolist() and out.h_w.tolist() == [1.0]
    assert out.x_w is not x_w  # the caller's array is not handed back
    # a 13th halving is a setting
    more = RGGains(10.0, 20.0, 40.0, max_halvings=13)
    assert ReferenceGovernor(more).step(x_w, np.array([1.49, 0.0]), cliff, DT, flat).step_scale == 2.0**-13
    none = RGGains(10.0, 20.0, 40.0, max_halvings=0)
    assert ReferenceGovernor(none).step(np.array([0.49, 0.0]), np.array([1.49, 0.0]), cliff, DT, flat).step_scale == 0.0


def disk(x):  # |x| <= 1
    return np.array([1.0 - x @ x])


def disk_jac(x):
    return np.array([-2.0 * x])


@pytest.mark.parametrize("jac", [disk_jac, None])
def test_curvature_is_corrected_by_gauss_newton_not_by_halving(jac):
    # sliding on the circle, the linearised step leaves the disk (curvature); the Gauss-Newton
    # corrections put it back on h = 0, so the full step is kept
    rg = ReferenceGovernor(RGGains(alpha_r=10, alpha_t=10, alpha_n=20))
    x_w, x_r = np.array([1.0, 0.0]), np.array([-2.0, 2.0])
    for _ in range(300):
        out = rg.step(x_w, x_r, disk, DT, jac)
        assert out.step_scale == 1.0 and out.h_w[0] >= -1e-9
        x_w = out.x_w
    assert abs(disk(x_w)[0]) < 1e-9 and x_w[1] > 0.5  # on the circle, well round it


def test_two_identical_constraints_slide_like_one():
    # rank 1: the duplicated wall must not freeze x_w (a rank of 2 would leave no nullspace)
    h = lambda x: np.array([1.0 - x[0], 1.0 - x[0]])  # noqa: E731
    j = lambda x: np.array([[-1.0, 0.0], [-1.0, 0.0]])  # noqa: E731
    assert step([1.0, 0.0], [2.0, 0.5], h=h, jac=j).x_w == pytest.approx([1.0, 0.015], abs=1e-15)


def test_rg_velocity_reports_the_grown_active_set():
    # row 0 active now, row 1 (x1 <= 0.01) only after the step: both end up in C_r, the slide stops
    h_w, h_r = np.array([0.0, 0.01]), np.array([-1.0, -0.49])
    jac = np.array([[-1.0, 0.0], [0.0, -1.0]])
    xdot, violated, a = rg_velocity(np.array([1.0, 0.5]), h_w, h_r, jac, DT, GAINS)
    assert violated.tolist() == [True, True] and a == (10.0, 20.0, 0.0)
    assert xdot == pytest.approx([0.0, 10.0])  # exactly onto x1 = 0.01 this step (0.01 / dt), no further


def test_alpha_hat_at_the_switching_boundaries():
    g = RGGains(alpha_r=1.0, alpha_t=2.0, alpha_n=3.0)
    assert alpha_hat(0.0, -0.5, g) == (1.0, 2.0, 0.0)  # on the boundary counts as feasible
    assert alpha_hat(-0.5, 0.0, g) == (1.0, 0.0, 0.0)
    assert alpha_hat(-0.5, -0.5, g) == (0.0, 2.0, 3.0)  # equally violated: towards x_r
    assert alpha_hat(0.0, 0.0, g) == (1.0, 2.0, 0.0)


def test_finite_difference_jacobian_steps_forward_and_reuses_h0():
    h = lambda x: np.array([x[0] ** 2, 3.0 * x[1]])  # noqa: E731
    jac = finite_difference_jacobian(h, [1.0, 2.0], step=1e-3)
    assert np.allclose(jac, [[2.001, 0.0], [0.0, 3.0]], rtol=0, atol=1e-9)  # forward difference: 2 + step
    # a given h0 is the base value (not recomputed)
    assert np.allclose(finite_difference_jacobian(h, [1.0, 2.0], step=1e-3, h0=np.array([0.0, 6.0])), [[1002.001, 1000.0], [0.0, 3.0]], rtol=0, atol=1e-6)
    # the governor's default step is 1e-6 (units of x)
    rg = ReferenceGovernor(GAINS)
    assert rg.gains.fd_step == 1e-6
    out_fd = rg.step(np.array([0.0, 0.0]), np.array([0.5, 0.3]), plane, DT)
    assert out_fd.x_w == pytest.approx([0.015, 0.009], abs=1e-12)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"alpha_r": -1.0}, "alpha_r = -1.0"),
        ({"alpha_n": float("nan")}, "alpha_n = nan"),
        ({"alpha_t": float("inf")}, "alpha_t = inf"),
        ({"max_halvings": -1}, "max_halvings = -1"),
        ({"feasibility_tol": -1e-12}, "feasibility_tol = -1e-12"),
        ({"feasibility_tol": float("nan")}, "feasibility_tol = nan"),
        ({"fd_step": 0.0}, "fd_step = 0.0"),
        ({"fd_step": float("nan")}, "fd_step = nan"),
    ],
)
def test_bad_gains_name_the_field_and_value(kwargs, field):
    args = {"alpha_r": 1.0, "alpha_t": 1.0, "alpha_n": 1.0, **kwargs}
    with pytest.raises(ConfigError, match=f"^reference governor: {field}: must be"):
        RGGains(**args)


def test_the_limits_themselves_are_valid_gains():
    g = RGGains(alpha_r=0.0, alpha_t=0.0, alpha_n=0.0, max_halvings=0, feasibility_tol=0.0, fd_step=1e-12)
    assert (g.alpha_r, g.max_halvings, g.feasibility_tol) == (0.0, 0, 0.0)
    assert RGGains(1.0, 1.0, 1.0).restore_normal is True


def test_bad_step_inputs_name_what_is_wrong():
    rg = ReferenceGovernor(GAINS)
    with pytest.raises(ConfigError, match=r"^reference governor: dt_s = 0\.0: must be > 0"):
        rg.step(np.zeros(2), np.ones(2), plane, 0.0, plane_jac)
    with pytest.raises(ModelError, match=r"^reference governor: x_w shape \(2,\) and x_r shape \(3,\)"):
        rg.step(np.zeros(2), np.ones(3), plane, DT, plane_jac)
    with pytest.raises(ModelError, match="^reference governor: x_w shape .* must be equal 1-D$"):
        rg.step(np.zeros((1, 2)), np.ones((1, 2)), plane, DT, plane_jac)
    with pytest.raises(ModelError, match="^reference governor: constraint function returned non-finite values"):
        rg.step(np.zeros(2), np.ones(2), lambda x: np.array([np.nan]), DT, plane_jac)
    with pytest.raises(ModelError, match="^reference governor: constraint function returned non-finite values"):
        rg.step(np.zeros(2), np.array([np.inf, 0.0]), lambda x: np.array([1.0 - x[0]]), DT, plane_jac)
    with pytest.raises(ConfigError, match="^reference governor: p_diag has 3 weights, reference has 2 entries$"):
        ReferenceGovernor(GAINS, p_diag=np.ones(3)).step(np.zeros(2), np.ones(2), plane, DT, plane_jac)
    with pytest.raises(ConfigError, match=r"^reference governor: p_diag = \[1\.0, 0\.0\]: every weight must be > 0$"):
        ReferenceGovernor(GAINS, p_diag=np.array([1.0, 0.0]))


def test_on_the_boundary_with_the_reference_inside_it_leaves_the_boundary():
    # h_w = 0 is not violated: x_w heads straight for x_r, it is not held on the wall
    out = step([1.0, 0.0], [0.0, 0.5])
    assert out.x_w == pytest.approx([0.97, 0.015], abs=1e-15) and not out.violated.any()


def test_constraints_in_very_different_units_both_block():
    # a corner: x0 <= 1 with gradient 2, x1 <= 1 with gradient 1e-12 (another unit); both rows are
    # normalised before the rank is decided, so neither is mistaken for round-off and x_w stays put
    jac = np.array([[-2.0, 0.0], [0.0, -1e-12]])
    xdot, violated, _ = rg_velocity(np.array([1.0, 1.0]), np.zeros(2), np.array([-2.0, -1e-12]), jac, DT, GAINS)
    assert violated.tolist() == [True, True]
    assert np.abs(xdot).max() < 1e-9


def test_a_violated_constraint_without_gradient_does_not_stop_the_way_back():
    # x_w beyond the cliff, x_r feasible: v_r alone brings it back (no NaN from the zero row)
    out = step([0.6, 0.0], [0.0, 0.0], h=cliff, jac=flat)
    assert out.x_w == pytest.approx([0.594, 0.0], abs=1e-15) and out.alpha_hat == (10.0, 0.0, 0.0)


def test_the_default_forward_difference_step_is_a_micrometre():
    jac = finite_difference_jacobian(lambda x: x**2, np.array([1.0]))
    assert jac[0, 0] == pytest.approx(2.000001, abs=1e-8)  # (1 + 1e-6)^2 - 1 over 1e-6


def test_gains_and_steps_are_frozen():
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        GAINS.alpha_r = 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        step([0.0, 0.0], [0.5, 0.3]).step_scale = 0.5


def test_the_gauss_newton_correction_moves_only_the_constraints_that_went_negative():
    # beside the disk, a slack constraint 0.9 - 0.1 x1 (0.8 .. 0.9 on the way): the correction
    # must leave it alone, so every step is kept whole and the slide goes as far as on the disk alone
    h = lambda x: np.array([1.0 - x @ x, 0.9 - 0.1 * x[1]])  # noqa: E731
    j = lambda x: np.array([-2.0 * x, [0.0, -0.1]])  # noqa: E731
    rg = ReferenceGovernor(RGGains(alpha_r=10, alpha_t=10, alpha_n=20))
    x_w, x_r, alone = np.array([1.0, 0.0]), np.array([-2.0, 2.0]), np.array([1.0, 0.0])
    for _ in range(100):
        out = rg.step(x_w, x_r, h, DT, j)
        assert out.step_scale == 1.0
        x_w, alone = out.x_w, rg.step(alone, x_r, disk, DT, disk_jac).x_w
    assert x_w == pytest.approx(alone, abs=1e-9)


def root_cliff(x):  # feasible for x0 <= 0.5 with no gradient there; beyond, h = -sqrt(x0 - 0.5), ever steeper towards the edge
    return np.array([1.0 if x[0] <= 0.5 else -np.sqrt(x[0] - 0.5)])


def root_cliff_jac(x):
    return np.array([[0.0 if x[0] <= 0.5 else -0.5 / np.sqrt(x[0] - 0.5), 0.0]])


def test_a_gauss_newton_correction_is_no_longer_than_the_step_it_corrects():
    """The step 0.49 -> 0.52 lands 0.02 past the edge, where the Gauss-Newton step -h / h' = -2 (x0 - 0.5)
    is 0.04 long: unbounded it would throw x_w back to 0.48, behind where it started; bounded by
    the step's 0.03 it returns to 0.49 (h = 1, so no halving)."""
    out = step([0.49, 0.0], [1.49, 0.0], h=root_cliff, jac=root_cliff_jac)
    assert out.step_scale == 1.0 and out.x_w == pytest.approx([0.49, 0.0], abs=1e-12) and out.h_w.tolist() == [1.0]
    # a step that lands 0.005 past: the correction (0.01) fits within the step, x_w = 0.495
    out = step([0.475, 0.0], [1.475, 0.0], h=root_cliff, jac=root_cliff_jac)
    assert out.step_scale == 1.0 and out.x_w == pytest.approx([0.495, 0.0], abs=1e-12)
    # lengths in the P-metric: the step (0.03, 0.009) is |(0.03, 0.009)| = 0.0313 long with P = I,
    # so the 0.04 correction is cut to it; with P = diag(1, 100) the step is |(0.03, 0.09)| = 0.0949
    # long there and the correction, along x0, is kept whole
    out = step([0.49, 0.0], [1.49, 0.3], h=root_cliff, jac=root_cliff_jac)
    assert out.x_w == pytest.approx([0.52 - np.hypot(0.03, 0.009), 0.009], abs=1e-12)
    out = step([0.49, 0.0], [1.49, 0.3], h=root_cliff, jac=root_cliff_jac, p_diag=np.array([1.0, 100.0]))
    assert out.x_w == pytest.approx([0.48, 0.009], abs=1e-12)
