"""The power model wired into the compiled ROM: its five power rows, the energy columns by kind."""

from __future__ import annotations

import numpy as np
import pytest

from mmplan.config import CostConfig
from mmplan.config_model import ModelConfig
from mmplan.config_power import PowerModelConfig
from mmplan.errors import ConfigError
from mmplan.sim import power_model as pm
from mmplan.sim.rom import ReducedOrderModel
from mmplan.sim.rom_params import E, energy_columns

MODEL = ModelConfig()
# a non-default actuator and drive, so that a parameter the ROM ignored (or a default baked
# into the compiled code) would show
ACTUATOR = {"torque_constant_Nm_per_A": 9e-3, "gear_ratio": 200.0, "winding_resistance_ohm": 3.1, "gear_efficiency": 0.8,
            "regeneration_efficiency": 0.4}
ELECTRICAL = PowerModelConfig(kind="electrical", joint=ACTUATOR, rotor_drive={"motor_efficiency": 0.7, "esc_efficiency": 0.9})


@pytest.fixture(scope="module")
def rom():
    return ReducedOrderModel(MODEL, power_model=ELECTRICAL)


def random_states(rom, n: int, seed: int = 3):
    """Standing-like states with the feet near the ground, random joint motion and thrusts (some zero)."""
    rng = np.random.default_rng(seed)
    x0, u0 = rom.standing_state()
    for k in range(n):
        x = x0.copy()
        x[2] += rng.uniform(-0.03, 0.02)
        x[3:6] += rng.normal(0, 0.05, 3)
        x[6:12] = rng.normal(0, 0.3, 6)
        u = u0.copy()
        u[0:12] += rng.normal(0, 0.05, 12)
        u[12:24] = rng.normal(0, 1.0, 12)
        u[24:28] = 0.0 if k % 4 == 0 else rng.uniform(0, 15, 4)
        yield x, u


def test_compiled_power_rows_equal_the_power_model(rom):
    act = pm.joint_params(ELECTRICAL.joint, MODEL)
    rp = pm.rotor_params(MODEL.rotor, ELECTRICAL.rotor_drive)
    n_loaded = 0
    for x, u in random_states(rom, 40):
        out = rom.outputs(x, u)
        tau, qdot, thrust = out["joint_torque_Nm"], u[12:24], out["thrust_N"]
        n_loaded += bool(np.any(out["in_contact"]))
        ell = pm.leg_lengths_m(u[0:12])
        p = out["power_W"]
        assert p.shape == (E.size,)
        assert p[E.joint_electrical] == pytest.approx(pm.joint_electrical_power_W(tau, qdot, ell, act), rel=1e-10, abs=1e-9)
        assert p[E.rotor_electrical] == pytest.approx(pm.rotor_electrical_power_W(thrust, rp), rel=1e-12, abs=1e-12)
        assert p[E.joint_mechanical_positive] == pytest.approx(pm.joint_mechanical_positive_power_W(tau, qdot), rel=1e-12, abs=1e-12)
        assert p[E.rotor_shaft] == pytest.approx(pm.rotor_shaft_power_W(thrust, rp), rel=1e-12, abs=1e-12)
        assert p[E.joint_net] == pytest.approx(float(np.sum(tau * qdot)), rel=1e-12, abs=1e-9)
        assert out["joint_power_electrical_W"] == p[E.joint_electrical] and out["thrust_power_electrical_W"] == p[E.rotor_electrical]
        assert out["joint_power_W"] == p[E.joint_mechanical_positive] and out["thrust_power_W"] == p[E.rotor_shaft]
    assert n_loaded > 20  # the joints carried ground forces, not only thrust


def test_actuator_data_reach_the_compiled_model():
    """Same state, two actuators: the electrical joint power follows the configuration, the mechanical rows do not move."""
    default = ReducedOrderModel(MODEL, power_model=PowerModelConfig(kind="electrical"))
    other = ReducedOrderModel(MODEL, power_model=ELECTRICAL)
    x, u = next(random_states(default, 2, seed=5))
    u[24:28] = 5.0
    a, b = default.outputs(x, u)["power_W"], other.outputs(x, u)["power_W"]
    assert a[E.joint_electrical] != pytest.approx(b[E.joint_electrical], rel=1e-3)
    assert b[E.rotor_electrical] == pytest.approx(b[E.rotor_shaft] / (0.7 * 0.9), rel=1e-12)
    for row in (E.joint_mechanical_positive, E.joint_net, E.rotor_shaft):
        assert a[row] == b[row]


def test_energy_arrays_have_the_five_columns_and_the_kind_picks_two():
    mech = ReducedOrderModel(MODEL, power_model=PowerModelConfig(kind="mechanical"))
    elec = ReducedOrderModel(MODEL, power_model=PowerModelConfig(kind="electrical"))
    x0, u0 = mech.standing_state()
    u0[24:28] = 3.0
    xm, em = mech.advance_with_energy(x0, u0, 50)
    xe, ee = elec.advance_with_energy(x0, u0, 50)
    assert em.shape == ee.shape == (E.size,)
    np.testing.assert_array_equal(xm, xe)  # the kind selects columns, it never changes the dynamics
    np.testing.assert_array_equal(em[[E.joint_mechanical_positive, E.joint_net, E.rotor_shaft]],
                                  ee[[E.joint_mechanical_positive, E.joint_net, E.rotor_shaft]])
    assert mech.total_energy_J(em) == em[E.joint_mechanical_positive] + em[E.rotor_shaft]
    assert elec.total_energy_J(ee) == ee[E.joint_electrical] + ee[E.rotor_electrical]
    ro = elec.rollout(x0, np.tile(u0, (3, 1)), 10)
    assert ro.energy_J.shape == (3, E.size)
    assert energy_columns("mechanical") == mech.energy_columns and energy_columns("electrical") == elec.energy_columns


def test_standing_still_costs_copper_loss_only_electrically():
    """Holding the body up does no mechanical work but draws winding current."""
    rom = ReducedOrderModel(MODEL, power_model=PowerModelConfig(kind="electrical"))
    x0, u0 = rom.standing_state()
    x = rom.advance(x0, u0, 500)  # settle onto the springs
    x1, e = rom.advance_with_energy(x, u0, 500)
    seconds = 500 * rom.dt
    assert e[E.joint_mechanical_positive] == 0.0 and e[E.rotor_shaft] == 0.0 == e[E.rotor_electrical]
    out = rom.outputs(x1, u0)
    act = pm.joint_params(rom.power_model.joint, MODEL)
    copper_W = float(np.sum(pm.joint_copper_loss_each_W(out["joint_torque_Nm"], pm.leg_lengths_m(u0[0:12]), act)))
    assert copper_W > 1.0  # about 4.4 kg on four knees
    assert e[E.joint_electrical] / seconds == pytest.approx(copper_W, rel=1e-3)


def test_the_cost_config_owns_the_default_kind():
    assert CostConfig().power_model.kind == "electrical"  # the default since the tracking-stack calibration prices the table electrically
    assert PowerModelConfig().kind == "electrical"
    assert ReducedOrderModel(MODEL).power_model == CostConfig().power_model
    with pytest.raises(ConfigError, match="PowerModelConfig"):
        ReducedOrderModel(MODEL, power_model="electrical")
    with pytest.raises(ConfigError, match="kind"):
        energy_columns("thermal")


def test_a_leg_range_the_knee_linkage_cannot_make_is_refused_in_one_line():
    """The electrical rows need the two-segment leg, so the ROM refuses its geometry whatever the kind."""
    short = ModelConfig(leg_length_min_m=0.03)  # thigh 0.20 m, shank 0.25 m: the shortest leg is 0.05 m
    for kind in ("mechanical", "electrical"):
        with pytest.raises(ConfigError, match=r"model\.leg_length_min_m = 0\.03") as err:
            ReducedOrderModel(short, power_model=PowerModelConfig(kind=kind))
        assert "\n" not in str(err.value)
