"""The power model (sim/power_model.py, mmplan/config_power.py): closed forms, numpy = CasADi, gradients, modes, bad input."""

import math

import casadi as ca
import numpy as np
import pytest
from pydantic import ValidationError

from mmplan.config_model import ModelConfig, RotorConfig
from mmplan.config_power import JointActuatorConfig, PowerModelConfig, RotorDriveConfig
from mmplan.errors import ConfigError
from mmplan.sim import power_model as pm
from mmplan.sim.rom import ReducedOrderModel

MODEL = ModelConfig()
# simple numbers for hand computations: k_t N eta_g = 0.01 * 100 * 0.5 = 0.5 N m/A
HAND = pm.JointActuatorParams(
    torque_constant_Nm_per_A=0.01, gear_ratio=100.0, winding_resistance_ohm=2.0, gear_efficiency=0.5,
    regeneration_efficiency=0.0, thigh_m=0.2, shank_m=0.25,
)


def _random_joint_point(rng):
    tau = rng.uniform(-5, 5, 12)
    qdot = rng.uniform(-4, 4, 12)
    ell = rng.uniform(0.08, 0.43, 4)
    return tau, qdot, ell


def _random_params(rng):
    return pm.JointActuatorParams(
        rng.uniform(0.005, 0.05), rng.uniform(10, 400), rng.uniform(0.2, 8), rng.uniform(0.5, 1.0),
        rng.uniform(0, 1), rng.uniform(0.1, 0.3), rng.uniform(0.1, 0.3),
    )


# -- closed forms ------------------------------------------------------------------


def test_hip_joint_hand_case():
    tau = np.zeros(12)
    qdot = np.zeros(12)
    tau[0], qdot[0] = 2.0, 3.0  # FL phi: 6 W of output power
    ell = np.full(4, 0.35)
    # current 2 / 0.5 = 4 A, copper 16 * 2 = 32 W; shaft 6 / 0.5 = 12 W
    assert pm.joint_electrical_power_W(tau, qdot, ell, HAND) == pytest.approx(44.0, rel=1e-12)
    qdot[0] = -3.0  # braking, nothing recovered: copper only
    assert pm.joint_electrical_power_W(tau, qdot, ell, HAND) == pytest.approx(32.0, rel=1e-12)
    half = HAND._replace(regeneration_efficiency=0.5)  # recovers 0.5 * 0.5 * 6 = 1.5 W
    assert pm.joint_electrical_power_W(tau, qdot, ell, half) == pytest.approx(30.5, rel=1e-12)


def test_knee_lever_is_dl_dgamma_of_the_two_segment_leg():
    a, b = 0.2, 0.25
    gamma = np.linspace(0.3, 3.0, 25)  # interior knee angle
    ell = np.sqrt(a * a + b * b - 2 * a * b * np.cos(gamma))
    h = 1e-6
    dl_dgamma = (np.sqrt(a * a + b * b - 2 * a * b * np.cos(gamma + h)) - np.sqrt(a * a + b * b - 2 * a * b * np.cos(gamma - h))) / (2 * h)
    np.testing.assert_allclose(pm.knee_lever_sq_m2(ell, a, b), dl_dgamma**2, rtol=1e-7)
    # right-angle knee with equal segments: r = a^2 / (a sqrt 2) = a / sqrt 2
    assert pm.knee_lever_sq_m2(0.2 * math.sqrt(2), 0.2, 0.2) == pytest.approx(0.02, rel=1e-12)
    # straight or fully folded leg: the links carry the load, the knee nothing
    np.testing.assert_allclose(pm.knee_lever_sq_m2(np.array([a + b, b - a, a + b + 0.01]), a, b), 0.0, atol=1e-15)


def test_holding_torque_pays_copper_loss_at_zero_speed():
    """Standing: each knee holds m g / 4; no motion, yet the windings dissipate i^2 R, whatever eta_r."""
    act = pm.joint_params(JointActuatorConfig(), MODEL)
    force_N = MODEL.mass_kg * MODEL.gravity_mps2 / 4
    tau = np.zeros(12)
    tau[2::3] = -force_N
    ell = np.full(4, 0.35)
    thigh, shank = pm.knee_segments_m(MODEL)
    gamma = math.acos((thigh**2 + shank**2 - 0.35**2) / (2 * thigh * shank))
    knee_Nm = force_N * thigh * shank * math.sin(gamma) / 0.35
    k = act.torque_constant_Nm_per_A * act.gear_ratio * act.gear_efficiency
    expected = 4 * (knee_Nm / k) ** 2 * act.winding_resistance_ohm
    for regen in (0.0, 1.0):
        p = pm.joint_electrical_power_W(tau, np.zeros(12), ell, act._replace(regeneration_efficiency=regen))
        assert p == pytest.approx(expected, rel=1e-12)
    assert expected > 1.0  # W: a real cost, not round-off
    assert pm.joint_mechanical_positive_power_W(tau, np.zeros(12)) == 0.0


def test_datasheet_stall_point_is_reproduced():
    """At the XM430-W350's stall torque 4.1 N m the model draws its stall current 2.3 A, i.e. 12 V * 2.3 A."""
    c = JointActuatorConfig()
    act = pm.joint_params(c, MODEL)
    tau = np.zeros(12)
    tau[0] = 4.1
    p = pm.joint_electrical_power_W(tau, np.zeros(12), np.full(4, 0.35), act)
    assert p == pytest.approx(2.3**2 * c.winding_resistance_ohm, rel=0.01)
    assert p == pytest.approx(12.0 * 2.3, rel=0.01)


def test_full_regeneration_returns_exactly_the_negative_work():
    rng = np.random.default_rng(3)
    tau, qdot, ell = _random_joint_point(rng)
    act = _random_params(rng)._replace(regeneration_efficiency=1.0, gear_efficiency=1.0)
    copper = pm.joint_copper_loss_each_W(tau, ell, act)
    assert pm.joint_electrical_power_W(tau, qdot, ell, act) == pytest.approx(float(np.sum(tau * qdot + copper)), rel=1e-12)
    none = act._replace(regeneration_efficiency=0.0)
    lost = -np.sum(np.minimum(tau * qdot, 0))
    assert lost > 0
    assert pm.joint_electrical_power_W(tau, qdot, ell, none) - pm.joint_electrical_power_W(tau, qdot, ell, act) == pytest.approx(lost, rel=1e-12)


def test_mechanical_mode_is_positive_work_only():
    rng = np.random.default_rng(4)
    mech = PowerModelConfig(kind="mechanical")
    other_actuator = PowerModelConfig(kind="mechanical", joint=JointActuatorConfig(winding_resistance_ohm=50.0))
    for _ in range(5):
        tau, qdot, ell = _random_joint_point(rng)
        expected = sum(max(t * w, 0.0) for t, w in zip(tau, qdot))
        assert pm.joint_power_W(tau, qdot, ell, mech, MODEL) == pytest.approx(expected, rel=1e-12)
        assert pm.joint_power_W(tau, qdot, ell, other_actuator, MODEL) == pytest.approx(expected, rel=1e-12)
        assert pm.joint_power_W(tau, qdot, ell, PowerModelConfig(), MODEL) > expected


def test_default_is_electrical_and_a_bare_kind_selects_the_mode():
    assert PowerModelConfig().kind == "electrical"
    assert PowerModelConfig.model_validate("mechanical") == PowerModelConfig(kind="mechanical")
    full = PowerModelConfig.model_validate({"kind": "electrical", "joint": {"regeneration_efficiency": 0.5}})
    assert full.joint.regeneration_efficiency == 0.5 and full.joint.gear_ratio == JointActuatorConfig().gear_ratio


# -- rotors -------------------------------------------------------------------------


def test_hover_power_closed_form_and_rom_agreement():
    drive = RotorDriveConfig()
    rp = pm.rotor_params(MODEL.rotor, drive)
    t = MODEL.mass_kg * MODEL.gravity_mps2 / 4
    shaft = 4 * t**1.5 / (0.6 * math.sqrt(2 * 1.225 * math.pi * 0.127**2))
    assert pm.rotor_shaft_power_W(np.full(4, t), rp) == pytest.approx(shaft, rel=1e-12)
    assert pm.rotor_electrical_power_W(np.full(4, t), rp) == pytest.approx(shaft / (0.8 * 0.95), rel=1e-12)
    # the mechanical setting is what the ROM integrates today
    rom = ReducedOrderModel(MODEL)
    thrusts = np.array([0.0, 3.0, 10.79, 25.0])
    assert pm.rotor_power_W(thrusts, PowerModelConfig(kind="mechanical"), MODEL) == pytest.approx(float(np.sum(rom.rotor_power_W(thrusts))), rel=1e-12)


def test_rotor_power_is_zero_at_no_thrust_and_increasing():
    rp = pm.rotor_params(RotorConfig(), RotorDriveConfig())
    t = np.linspace(0.0, 30.0, 301)
    p = pm.rotor_shaft_power_each_W(t, rp)
    assert p[0] == 0.0
    assert np.all(np.diff(p) > 0)
    assert pm.rotor_shaft_power_each_W(np.array([-2.0]), rp)[0] == 0.0
    cfg = PowerModelConfig()
    four = np.tile(t[:, None], (1, 4))
    assert np.all(np.diff(pm.rotor_power_W(four, cfg, MODEL)) > 0)


def test_leg_lengths_are_the_l_of_each_leg():
    _, u = ReducedOrderModel(MODEL).standing_state()
    q_k = u[:12].copy()
    q_k[2::3] = [0.30, 0.31, 0.32, 0.33]
    np.testing.assert_array_equal(pm.leg_lengths_m(q_k), [0.30, 0.31, 0.32, 0.33])
    np.testing.assert_array_equal(pm.leg_lengths_m(np.stack([q_k, q_k])), [[0.30, 0.31, 0.32, 0.33]] * 2)
    sym = ca.SX.sym("q", 12)
    np.testing.assert_array_equal(np.asarray(ca.Function("l", [sym], [pm.leg_lengths_m(sym)])(q_k)).ravel(), [0.30, 0.31, 0.32, 0.33])


# -- numpy and CasADi are the same functions ---------------------------------------------------


def _joint_casadi_function(sym=ca.SX):
    tau, qdot, ell = sym.sym("tau", 12), sym.sym("qdot", 12), sym.sym("l", 4)
    par = sym.sym("par", len(pm.JointActuatorParams._fields))
    act = pm.JointActuatorParams.from_vector(par)
    each = pm.joint_electrical_power_each_W(tau, qdot, ell, act)
    total = pm.joint_electrical_power_W(tau, qdot, ell, act)
    mech = pm.joint_mechanical_positive_power_W(tau, qdot)
    z = ca.vertcat(tau, qdot, ell)
    return ca.Function("jp", [tau, qdot, ell, par], [each, total, mech, ca.gradient(total, z)])


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_joint_power_numpy_equals_casadi(sym):
    fn = _joint_casadi_function(sym)
    rng = np.random.default_rng(0)
    for _ in range(20):
        tau, qdot, ell = _random_joint_point(rng)
        act = _random_params(rng)
        each, total, mech, _ = fn(tau, qdot, ell, list(act))
        np.testing.assert_allclose(np.asarray(each).ravel(), pm.joint_electrical_power_each_W(tau, qdot, ell, act), rtol=1e-12, atol=1e-12)
        assert float(total) == pytest.approx(pm.joint_electrical_power_W(tau, qdot, ell, act), rel=1e-12)
        assert float(mech) == pytest.approx(pm.joint_mechanical_positive_power_W(tau, qdot), rel=1e-12)


def test_numpy_batches_equal_single_points():
    rng = np.random.default_rng(1)
    pts = [_random_joint_point(rng) for _ in range(6)]
    tau, qdot, ell = (np.stack(c) for c in zip(*pts))
    act = _random_params(rng)
    batch = pm.joint_electrical_power_W(tau, qdot, ell, act)
    assert batch.shape == (6,)
    np.testing.assert_allclose(batch, [pm.joint_electrical_power_W(*p, act) for p in pts], rtol=1e-14)
    thrust = rng.uniform(0, 20, (6, 4))
    rp = pm.rotor_params(RotorConfig(), RotorDriveConfig())
    np.testing.assert_allclose(pm.rotor_electrical_power_W(thrust, rp), [pm.rotor_electrical_power_W(t, rp) for t in thrust], rtol=1e-14)


def test_joint_power_casadi_gradient_matches_finite_differences():
    fn = _joint_casadi_function()
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(5):
        tau, qdot, ell = _random_joint_point(rng)
        act = _random_params(rng)
        assert np.min(np.abs(tau * qdot)) > 1e3 * h * 10  # the +-h steps never cross the kink of max(p, 0)
        z = np.concatenate([tau, qdot, ell])
        grad = np.asarray(fn(tau, qdot, ell, list(act))[3]).ravel()

        def f(zz):
            return pm.joint_electrical_power_W(zz[:12], zz[12:24], zz[24:], act)

        fd = np.array([(f(z + h * e) - f(z - h * e)) / (2 * h) for e in np.eye(z.size)])
        # round-off of the central difference scales with |P| / h
        np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-8 * np.max(np.abs(fd)))


def test_rotor_power_numpy_equals_casadi_and_gradient():
    t_sym = ca.SX.sym("t", 4)
    par = ca.SX.sym("rp", len(pm.RotorParams._fields))
    rp_sym = pm.RotorParams.from_vector(par)
    p = pm.rotor_electrical_power_W(t_sym, rp_sym)
    fn = ca.Function("rp", [t_sym, par], [p, ca.gradient(p, t_sym)])
    rp = pm.rotor_params(RotorConfig(), RotorDriveConfig())
    rng = np.random.default_rng(5)
    h = 1e-6
    for _ in range(10):
        t = rng.uniform(0.5, 30.0, 4)
        val, grad = fn(t, list(rp))
        assert float(val) == pytest.approx(pm.rotor_electrical_power_W(t, rp), rel=1e-12)
        fd = [(pm.rotor_electrical_power_W(t + h * e, rp) - pm.rotor_electrical_power_W(t - h * e, rp)) / (2 * h) for e in np.eye(4)]
        np.testing.assert_allclose(np.asarray(grad).ravel(), fd, rtol=1e-6)
    # at zero thrust the derivative 1.5 sqrt(T) is 0, not 0/0
    _, g0 = fn(np.zeros(4), list(rp))
    np.testing.assert_array_equal(np.asarray(g0).ravel(), np.zeros(4))


# -- bad parameters ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "cls, field, value",
    [
        (JointActuatorConfig, "torque_constant_Nm_per_A", 0.0),
        (JointActuatorConfig, "torque_constant_Nm_per_A", math.inf),
        (JointActuatorConfig, "winding_resistance_ohm", math.nan),
        (JointActuatorConfig, "winding_resistance_ohm", -1.0),
        (JointActuatorConfig, "gear_ratio", 0.5),
        (JointActuatorConfig, "gear_efficiency", 1.5),
        (JointActuatorConfig, "regeneration_efficiency", -0.1),
        (JointActuatorConfig, "regeneration_efficiency", "0.5"),
        (JointActuatorConfig, "gear_efficiency", True),
        (RotorDriveConfig, "motor_efficiency", 0.0),
        (RotorDriveConfig, "esc_efficiency", 1.01),
        (PowerModelConfig, "kind", "thermal"),
    ],
)
def test_bad_parameters_are_refused_naming_the_field(cls, field, value):
    with pytest.raises(ValidationError) as info:
        cls(**{field: value})
    errors = info.value.errors()
    assert len(errors) == 1
    assert errors[0]["loc"] == (field,)


def test_bad_nested_value_gives_one_line_naming_the_field():
    from mmplan.config_base import format_validation_error

    with pytest.raises(ValidationError) as info:
        PowerModelConfig.model_validate({"joint": {"gear_efficiency": 1.5}})
    line = format_validation_error(info.value, "power.yaml", PowerModelConfig)
    assert "\n" not in line
    assert line.startswith("power.yaml: joint.gear_efficiency = 1.5: ")
    with pytest.raises(ValidationError) as info:
        PowerModelConfig.model_validate("thermal")
    assert info.value.errors()[0]["loc"] == ("kind",)


def test_unknown_field_is_refused():
    with pytest.raises(ValidationError) as info:
        PowerModelConfig.model_validate({"joint": {"torque_constant": 0.01}})
    assert info.value.errors()[0]["loc"] == ("joint", "torque_constant")
    assert info.value.errors()[0]["type"] == "extra_forbidden"


def test_configs_are_frozen():
    with pytest.raises(ValidationError):
        PowerModelConfig().kind = "mechanical"


def test_leg_that_no_thigh_and_shank_can_make_is_refused():
    # thigh 0.1 m, shank 0.35 m: the shortest leg is 0.25 m, above leg_length_min_m = 0.05 m
    with pytest.raises(ConfigError) as info:
        pm.knee_segments_m(ModelConfig(thruster_distance_m=0.1))
    msg = str(info.value)
    assert "\n" not in msg and "leg_length_min_m = 0.05" in msg
    assert pm.knee_segments_m(MODEL) == (0.2, pytest.approx(0.25))
