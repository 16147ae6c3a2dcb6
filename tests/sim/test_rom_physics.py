"""Physics of the reduced-order model (sim/rom.py) against closed-form and independent results."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mmplan.config_model import GroundConfig, ModelConfig
from mmplan.errors import ConfigError, ModelError
from mmplan.sim.rom import ReducedOrderModel
from mmplan.sim.rom_codegen import symbolic_functions
from mmplan.sim.rom_model import BRISTLE_ELASTIC_FRAC
from mmplan.sim.rom_params import LEG_NAMES, LEG_SIDE, NX, X

CFG = ModelConfig()


@pytest.fixture(scope="module")
def rom() -> ReducedOrderModel:
    return ReducedOrderModel(CFG)


BRISTLE_CFG = ModelConfig(ground=GroundConfig(foot_contact="bristle"))  # the default, named for the tests that need it
REGULARISED_CFG = ModelConfig(ground=GroundConfig(foot_contact="regularised"))


@pytest.fixture(scope="module")
def bristle_rom() -> ReducedOrderModel:
    return ReducedOrderModel(BRISTLE_CFG)


@pytest.fixture(scope="module")
def regularised_rom() -> ReducedOrderModel:
    return ReducedOrderModel(REGULARISED_CFG)


def _air_state(z: float = 5.0) -> np.ndarray:
    x = np.zeros(NX)
    x[2] = z
    return x


def _legs_down(rom: ReducedOrderModel) -> np.ndarray:
    return rom.standing_state()[1]


def _rot(th):
    r, p, y = th
    Rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    Ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    Rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx, Rz, Ry


def _E_world(th):
    """omega_world = E(theta) thetadot for ZYX angles (independent of the CasADi derivation)."""
    _, Rz, Ry = _rot(th)
    return np.column_stack([Rz @ Ry @ np.array([1.0, 0, 0]), Rz @ np.array([0, 1.0, 0]), np.array([0, 0, 1.0])])


def test_api_shape(rom):
    assert LEG_NAMES == ("FL", "FR", "HL", "HR")
    x0, u0 = rom.standing_state()
    assert x0.shape == (NX,) and u0.shape == (28,)
    out = rom.outputs(x0, u0)
    for key, shape in [("foot_W", (4, 3)), ("grf_N", (4, 3)), ("in_contact", (4,)), ("joint_torque_Nm", (12,)), ("thruster_W", (4, 3))]:
        assert out[key].shape == shape, key
    assert out["in_contact"].dtype == bool and out["in_contact"].all()
    assert isinstance(out["joint_power_W"], float) and isinstance(out["thrust_power_W"], float)
    assert rom.hip_W(x0).shape == (4, 3)
    assert rom.inertia.shape == (3, 3) and rom.mass_kg == CFG.mass_kg


def test_free_fall_matches_half_g_t_squared(rom):
    x0 = _air_state(5.0)
    x0[6] = 0.3  # horizontal drift is unaffected
    u = _legs_down(rom)
    n = int(round(0.8 / rom.dt))
    x = rom.advance(x0, u, n)
    t = n * rom.dt
    assert x[2] == pytest.approx(5.0 - 0.5 * CFG.gravity_mps2 * t**2, abs=1e-9)
    assert x[8] == pytest.approx(-CFG.gravity_mps2 * t, abs=1e-9)
    assert x[0] == pytest.approx(0.3 * t, abs=1e-12)


def test_torque_free_tumbling_conserves_energy_and_momentum(rom):
    x0 = _air_state(50.0)
    x0[3:6] = [0.2, -0.1, 0.4]
    w_b0 = np.array([0.8, -0.6, 4.0])  # mostly about the major axis: pitch stays away from 90 deg
    R0, _, _ = _rot(x0[3:6])
    x0[9:12] = np.linalg.solve(_E_world(x0[3:6]), R0 @ w_b0)
    u = _legs_down(rom)
    I = rom.inertia

    def invariants(x):
        R, _, _ = _rot(x[3:6])
        w_W = _E_world(x[3:6]) @ x[9:12]
        w_b = R.T @ w_W
        return 0.5 * w_b @ I @ w_b, R @ I @ w_b

    ke0, L0 = invariants(x0)
    x = x0
    worst_ke, worst_L = 0.0, 0.0
    for _ in range(10):
        x = rom.advance(x, u, int(round(0.2 / rom.dt)))
        ke, L = invariants(x)
        worst_ke = max(worst_ke, abs(ke - ke0) / ke0)
        worst_L = max(worst_L, np.linalg.norm(L - L0) / np.linalg.norm(L0))
    assert worst_ke < 1e-5 and worst_L < 1e-5
    assert np.abs(x[3:5] - x0[3:5]).max() > 0.05  # it really tumbled


def test_standing_settles_with_weight_on_the_feet(rom):
    x0, u0 = rom.standing_state()
    x0 = x0.copy()
    x0[2] += 0.01  # dropped from 1 cm
    x0[9] = 0.3
    x = rom.advance(x0, u0, int(round(1.5 / rom.dt)))
    out = rom.outputs(x, u0)
    assert out["grf_N"][:, 2].sum() == pytest.approx(CFG.mass_kg * CFG.gravity_mps2, rel=1e-3)
    assert np.abs(x[6:12]).max() < 3e-3  # from 0.3 rad/s: a slow creep-damped sway remains
    assert abs(x[2] - CFG.stand_leg_length_m) < 2e-3
    assert out["in_contact"].all()
    assert np.abs(out["skid_grf_N"]).max() == 0.0


def _pushed(rom: ReducedOrderModel, force_N: float, seconds: float = 1.0):
    """Standing body pushed along +y by the two left thrusters (pointing +y with the legs down).

    Returns body states and world foot positions at 11 instants over ``seconds``.
    """
    x0, u = rom.standing_state()
    x = rom.advance(x0, u, int(round(0.3 / rom.dt)))
    u = u.copy()
    assert LEG_SIDE[0] == LEG_SIDE[2] == 1
    # ramp the push up over 1 s: quasi-static (a faster ramp rocks the body on the feet's lightly
    # damped bristles and can break the static friction of the nearly unloaded right feet)
    for k in range(1, 101):
        u[24 + 0] = u[24 + 2] = force_N / 2 * k / 100  # FL, HL
        x = rom.advance(x, u, int(round(0.01 / rom.dt)))
    xs = [x]
    for _ in range(10):
        xs.append(rom.advance(xs[-1], u, int(round(seconds / 10 / rom.dt))))
    feet = np.array([rom.foot_from_joints(x, u[:12]) for x in xs])
    return np.array(xs), feet


@pytest.mark.parametrize("fraction", [0.5, 0.95])
def test_push_below_static_friction_stays_put(rom, fraction):
    """Below mu_s m g the feet hold (0.95 mu_s is above mu_c: held by the bristles' static friction).

    The body itself leans elastically on the ground springs (a few mm), so the
    test looks at the feet: they creep by well under a millimetre per second.
    """
    weight = CFG.mass_kg * CFG.gravity_mps2
    xs, feet = _pushed(rom, fraction * CFG.ground.mu_s * weight)
    slide = np.abs(feet[-1, :, 0:2] - feet[2, :, 0:2]).max()  # over the last 0.8 s
    assert slide < 2e-4
    assert np.abs(xs[-1, 6:9]).max() < 1e-3


def test_push_above_static_friction_slides_with_kinetic_coefficient(rom):
    weight = CFG.mass_kg * CFG.gravity_mps2
    force = 1.3 * CFG.ground.mu_s * weight
    xs, feet = _pushed(rom, force, seconds=1.0)
    # mean acceleration over the last half second (sliding fast, v >> v_s)
    v0, v1 = xs[5, 7], xs[10, 7]
    a_meas = (v1 - v0) / 0.5
    v_mean = 0.5 * (v0 + v1)
    a_expect = (force - CFG.ground.mu_c * weight - 4 * CFG.ground.mu_v_N_s_per_m * v_mean) / CFG.mass_kg
    assert v0 > 100 * CFG.ground.v_s_mps
    assert a_meas == pytest.approx(a_expect, rel=0.03)
    # and clearly not the static coefficient ((mu_s - mu_c) g = 0.59 m/s^2 apart)
    a_static = (force - CFG.ground.mu_s * weight - 4 * CFG.ground.mu_v_N_s_per_m * v_mean) / CFG.mass_kg
    assert abs(a_meas - a_static) > 0.4
    assert np.abs(feet[-1, :, 1] - feet[0, :, 1]).min() > 0.3  # every foot slid


def _random_states(rng, n):
    for _ in range(n):
        x = np.zeros(NX)
        x[0:2] = rng.uniform(-1, 1, 2)
        x[2] = CFG.stand_leg_length_m + rng.uniform(-0.01, 0.004)
        x[3:6] = rng.uniform(-0.3, 0.3, 3)
        x[6:12] = rng.uniform(-0.5, 0.5, 6)
        x[X.bristle] = rng.uniform(-1, 1, 8) * CFG.ground.bristle_breakaway_m
        q = np.zeros(12)
        for i in range(4):
            q[3 * i : 3 * i + 3] = [rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(0.3, 0.4)]
        u = np.concatenate([q, rng.uniform(-0.5, 0.5, 12), rng.uniform(0, 12, 4)])
        yield x, u


def test_mass_matrix_symmetric_positive_definite(rom):
    rng = np.random.default_rng(1)
    for x, _ in _random_states(rng, 20):
        x[4] = rng.uniform(-1.4, 1.4)
        M = rom.mass_matrix(x)
        assert np.allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M).min() > 0
        # closed form: blkdiag(m I, E_b^T I E_b), E_b = R^T E_world
        R, _, _ = _rot(x[3:6])
        Eb = R.T @ _E_world(x[3:6])
        assert np.allclose(M[:3, :3], CFG.mass_kg * np.eye(3))
        assert np.allclose(M[3:, 3:], Eb.T @ rom.inertia @ Eb, atol=1e-12)


def test_dynamics_match_newton_euler(rom):
    """qddot from the Euler-Lagrange model equals Newton-Euler with the same contact forces."""
    rng = np.random.default_rng(2)
    k_tau = CFG.rotor.torque_per_thrust_m
    checked_contacts = 0
    for x, u in _random_states(rng, 25):
        out = rom.outputs(x, u)
        R, _, _ = _rot(x[3:6])
        p_b = x[0:3]
        force = np.array([0, 0, -CFG.mass_kg * CFG.gravity_mps2])
        torque = np.zeros(3)
        for i in range(4):
            force += out["grf_N"][i]
            torque += np.cross(out["foot_W"][i] - p_b, out["grf_N"][i])
            phi = u[3 * i]
            t_W = R @ (LEG_SIDE[i] * np.array([0, math.cos(phi), math.sin(phi)]))
            f_t = out["thrust_N"][i] * t_W
            force += f_t
            torque += np.cross(out["thruster_W"][i] - p_b, f_t)
            torque += -CFG.rotor.spin[i] * k_tau * out["thrust_N"][i] * t_W
        skids_W = p_b + np.asarray(CFG.skids_m) @ R.T
        for j in range(4):
            force += out["skid_grf_N"][j]
            torque += np.cross(skids_W[j] - p_b, out["skid_grf_N"][j])
        checked_contacts += int(out["in_contact"].sum())
        acc_lin = force / CFG.mass_kg
        E = _E_world(x[3:6])
        w_W = E @ x[9:12]
        I_W = R @ rom.inertia @ R.T
        wdot_W = np.linalg.solve(I_W, torque - np.cross(w_W, I_W @ w_W))
        eps = 1e-6
        Edot = (_E_world(x[3:6] + eps * x[9:12]) - _E_world(x[3:6] - eps * x[9:12])) / (2 * eps)
        thdd = np.linalg.solve(E, wdot_W - Edot @ x[9:12])
        xd = rom.xdot(x, u)
        assert np.allclose(xd[6:9], acc_lin, rtol=1e-9, atol=1e-8)
        assert np.allclose(xd[9:12], thdd, rtol=1e-6, atol=1e-6)
        assert np.allclose(out["accel"], xd[6:12])
    assert checked_contacts > 20


def _foot_velocity_contact_and_normal_force(rom, g, x, u, p_foot_W, i):
    """Foot i's velocity (finite difference of its position along the motion), whether it is on
    the surface, and the normal spring-damper force eq. 3 gives it."""
    h = 1e-7
    xp, xm = x.copy(), x.copy()
    xp[0:6] += h * x[6:12]
    xm[0:6] -= h * x[6:12]
    v = (rom.foot_from_joints(xp, u[:12])[i] - rom.foot_from_joints(xm, u[:12])[i]) / (2 * h)
    pen = -p_foot_W[2]
    on = 0 < pen <= g.max_penetration_m  # deeper than that the foot is not on this surface
    fz = max(g.k_p_N_per_m * pen - g.k_d_N_s_per_m * v[2], 0.0) if on else 0.0
    return v, on, fz


def test_ground_force_is_paper_eq3(regularised_rom):
    """The regularised feet (model.ground.foot_contact: regularised, the bristles' alternative): normal
    spring-damper never pulling; Stribeck friction along x and y (eq. 3, sgn ~ tanh(v/v_reg))."""
    rom = regularised_rom
    g = REGULARISED_CFG.ground
    rng = np.random.default_rng(3)
    for x, u in _random_states(rng, 30):
        u[12:24] = 0.0
        out = rom.outputs(x, u)
        assert np.all(rom.xdot(x, u)[X.bristle] == 0.0)  # no bristles with the regularised contact
        for i in range(4):
            v, on, fz = _foot_velocity_contact_and_normal_force(rom, g, x, u, out["foot_W"][i], i)

            def fr(w):
                mu = g.mu_c + (g.mu_s - g.mu_c) * math.exp(-(w**2) / g.v_s_mps**2)
                return -mu * fz * math.tanh(w / g.sign_velocity_mps) - (g.mu_v_N_s_per_m * w if on else 0.0)

            expect = np.array([fr(v[0]), fr(v[1]), fz])
            assert np.allclose(out["grf_N"][i], expect, rtol=1e-5, atol=1e-5)
            assert out["grf_N"][i][2] >= 0
            assert out["in_contact"][i] == on


def test_ground_force_with_the_feet_on_bristles(bristle_rom):
    """foot_contact: bristle -- at the feet the elasto-plastic bristle law of
    ``sim.rom_model._foot_force``, whose steady sliding force is eq. 3's Stribeck friction."""
    rom = bristle_rom
    g = BRISTLE_CFG.ground
    s0, beta = g.mu_s / g.bristle_breakaway_m, BRISTLE_ELASTIC_FRAC  # sigma_0 on the model's surface
    s1 = s0 * g.bristle_damping_s
    rng = np.random.default_rng(3)
    for x, u in _random_states(rng, 30):
        u[12:24] = 0.0
        out = rom.outputs(x, u)
        xd = rom.xdot(x, u)
        for i in range(4):
            v, on, fz = _foot_velocity_contact_and_normal_force(rom, g, x, u, out["foot_W"][i], i)
            expect = [0.0, 0.0, fz]
            for a in range(2):
                w, z = v[a], x[X.bristle][2 * i + a]
                mu = g.mu_c + (g.mu_s - g.mu_c) * math.exp(-(w**2) / g.v_s_mps**2)
                r = min(max((s0 * abs(z) / mu - beta) / (1 - beta), 0.0), 1.0)
                alpha = r * r * (3 - 2 * r)
                zd = w - alpha * s0 * z * max(w * math.copysign(1.0, z), 0.0) / mu if fz > 0 else -z / g.bristle_relax_s
                assert xd[X.bristle][2 * i + a] == pytest.approx(zd, rel=1e-5, abs=1e-7)
                expect[a] = -fz * (s0 * z + s1 * zd) - (g.mu_v_N_s_per_m * w if on else 0.0)
            assert np.allclose(out["grf_N"][i], expect, rtol=1e-5, atol=1e-5)
            assert out["grf_N"][i][2] >= 0
            assert out["in_contact"][i] == on


def test_skids_keep_the_regularised_eq3(rom):
    """The landing skids (no bristles): eq. 3 with sgn ~ tanh(v / v_reg)."""
    g = CFG.ground
    rng = np.random.default_rng(8)
    from mmplan.sim.gait import aerial_joints

    checked = 0
    for x, _ in _random_states(rng, 30):
        x[2] = 0.12 + rng.uniform(-0.01, 0.002)  # low enough for the skids to touch
        u = np.concatenate([aerial_joints(rom, 0.25), np.zeros(12), np.zeros(4)])
        out = rom.outputs(x, u)
        R, _, _ = _rot(x[3:6])
        E = _E_world(x[3:6])
        for j, r_b in enumerate(np.asarray(CFG.skids_m)):
            p = x[0:3] + R @ r_b
            v = x[6:9] + np.cross(E @ x[9:12], R @ r_b)
            pen = -p[2]
            on = 0 < pen <= g.max_penetration_m
            fz = max(g.k_p_N_per_m * pen - g.k_d_N_s_per_m * v[2], 0.0) if on else 0.0

            def fr(w):
                mu = g.mu_c + (g.mu_s - g.mu_c) * math.exp(-(w**2) / g.v_s_mps**2)
                return -mu * fz * math.tanh(w / g.sign_velocity_mps) - (g.mu_v_N_s_per_m * w if on else 0.0)

            assert np.allclose(out["skid_grf_N"][j], [fr(v[0]), fr(v[1]), fz], rtol=1e-5, atol=1e-5)
            checked += fz > 0
    assert checked > 10


@pytest.mark.parametrize("contact", ["regularised", "bristle"])
def test_jacobian_matches_finite_differences(contact):
    import casadi as ca

    rom = ReducedOrderModel(ModelConfig(ground=GroundConfig(foot_contact=contact)))
    fns = symbolic_functions(rom.n_surf, CFG.integrator, contact)
    f = fns["rom_f"]
    xs = ca.SX.sym("x", NX)
    us = ca.SX.sym("u", 28)
    ps = ca.SX.sym("p", rom.params.size)
    jac = ca.Function("f_jacobian", [xs, us, ps], [ca.jacobian(f(xs, us, ps), ca.vertcat(xs, us))])
    rng = np.random.default_rng(4)
    for x, u in _random_states(rng, 8):
        x[2] = 2.0  # in the air with thrust: smooth dynamics everywhere
        J = np.array(jac(x, u, rom.params))
        z0 = np.concatenate([x, u])
        fd = np.zeros_like(J)
        h = 1e-6
        for k in range(NX + 28):
            zp, zm = z0.copy(), z0.copy()
            zp[k] += h
            zm[k] -= h
            fd[:, k] = (rom.xdot(zp[:NX], zp[NX:]) - rom.xdot(zm[:NX], zm[NX:])) / (2 * h)
        assert np.allclose(J, fd, rtol=1e-5, atol=1e-5)
        # the compiled C and the symbolic model agree
        assert np.allclose(np.array(f(x, u, rom.params)).ravel(), rom.xdot(x, u), rtol=1e-12, atol=1e-12)


def test_pitch_singularity_raises_model_error(rom):
    x = _air_state(100.0)
    x[10] = 6.0  # pitching at 6 rad/s: reaches 85 deg in about 0.25 s
    u = _legs_down(rom)
    with pytest.raises(ModelError, match="singular"):
        rom.advance(x, u, int(round(1.0 / rom.dt)))
    x2 = _air_state(100.0)
    x2[4] = math.radians(89.0)
    with pytest.raises(ModelError, match="pitch"):
        rom.advance(x2, u, 1)
    U = np.tile(u, (100, 1))
    with pytest.raises(ModelError, match=r"t = 0\.\d+ s"):
        rom.rollout(x, U, int(round(0.01 / rom.dt)))


def test_inverse_kinematics_round_trip(rom):
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = np.zeros(12)
        for i in range(4):
            q[3 * i : 3 * i + 3] = [rng.uniform(-1.5, 1.5), rng.uniform(-1.2, 1.2), rng.uniform(0.06, 0.44)]
        back = rom.joints_from_foot_body(rom.foot_body(q))
        assert np.allclose(back, q, atol=1e-12)
    x, u = rom.standing_state()
    assert np.allclose(rom.foot_from_joints(x, u[:12]), rom.outputs(x, u)["foot_W"])


def test_platform_surface_supports_feet_only_inside_its_rectangle():
    platform = (0.5, (-1.0, -1.0, 1.0, 1.0))
    rom = ReducedOrderModel(CFG, surfaces=((0.0, (-math.inf, -math.inf, math.inf, math.inf)), platform))
    x0, u0 = rom.standing_state()
    assert x0[2] == pytest.approx(0.5 + CFG.stand_leg_length_m)
    x = rom.advance(x0, u0, int(round(0.5 / rom.dt)))
    assert rom.outputs(x, u0)["grf_N"][:, 2].sum() == pytest.approx(CFG.mass_kg * CFG.gravity_mps2, rel=1e-3)
    # the same stance beside the platform stands on the ground
    side = x0.copy()
    side[0] = 3.0
    side[2] = CFG.stand_leg_length_m
    x = rom.advance(side, u0, int(round(0.5 / rom.dt)))
    assert abs(x[2] - CFG.stand_leg_length_m) < 2e-3
    with pytest.raises(ConfigError):
        ReducedOrderModel(CFG, surfaces=((0.0, (1.0, 0.0, -1.0, 1.0)),))


def test_hover_thrust_balances_gravity_and_power_is_momentum_theory():
    rom = ReducedOrderModel(CFG)
    from mmplan.sim.gait import aerial_joints

    u = np.concatenate([aerial_joints(rom, 0.25), np.zeros(12), np.full(4, rom.hover_thrust_N())])
    x = _air_state(2.0)
    xd = rom.xdot(x, u)
    assert np.allclose(xd[6:12], 0.0, atol=1e-9)
    out = rom.outputs(x, u)
    r = CFG.rotor
    area = math.pi * (r.diameter_m / 2) ** 2
    t = rom.hover_thrust_N()
    assert out["thrust_power_W"] == pytest.approx(4 * t**1.5 / (r.figure_of_merit * math.sqrt(2 * r.air_density_kg_per_m3 * area)))
    assert out["joint_power_W"] == 0.0


def test_angular_velocity_is_vee_of_RT_Rdot():
    fns = symbolic_functions()
    rng = np.random.default_rng(6)
    for _ in range(20):
        x = rng.uniform(-1.2, 1.2, NX)
        w, w_R = (np.array(v).ravel() for v in fns["rom_wb"](x))
        assert np.allclose(w, w_R, atol=1e-12)


def test_generalized_force_jacobians_are_dpdot_dqdot(rom):
    """u_g = (d pdot_f / d qdot_d)^T f_g: the analytic point Jacobians equal CasADi's jacobian."""
    fns = symbolic_functions(rom.n_surf, CFG.integrator)
    rng = np.random.default_rng(7)
    for x, u in _random_states(rng, 10):
        mine, ref = (np.array(v) for v in fns["rom_jcheck"](x, u, rom.params))
        assert mine.shape == (24, 6)
        assert np.allclose(mine, ref, atol=1e-12)
