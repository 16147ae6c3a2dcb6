"""Static friction at the ground contact: a loaded foot holds below mu_s N and slides above it.

Two foot contacts hold static friction (``model.ground.foot_contact``): eq. 3 regularised
well below v_s (``sign_velocity_mps`` 1e-4 m/s = v_s / 10, the model's own; the tracking
run's default 1e-3 m/s does not hold, see ``simulation.friction_sign_velocity_mps``), and the
elasto-plastic bristle (``sim.rom_model._foot_force``), a spring of sigma_0 f_z below
breakaway that holds with no sliding at all (the feet move by the bristles' deflection, tens
of micrometres, and stop).  A push between mu_c N and mu_s N is held with under 1 mm/s of
creep, one above mu_s N slides at the kinetic coefficient.  Each result is also run at half
the integration step: it must not depend on the step.
"""

from __future__ import annotations

import numpy as np
import pytest

from mmplan.config_model import GroundConfig, ModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.sim.rom_params import LEG_SIDE, U
from mmplan.sim.tracking import build_rom

GROUND = ((0.0, (-20.0, -20.0, 20.0, 20.0)),)
CREEP_MPS = 1e-3  # the bound on a held foot
DT_S = ModelConfig().dt_s
CONTACTS = ("regularised", "bristle")
NO_OVERRIDE = SimulationConfig(friction_sign_velocity_mps=None)  # the model's own regularisation (1e-4 m/s)


def _model(contact: str, dt_s: float = DT_S) -> ModelConfig:
    return ModelConfig(dt_s=dt_s, ground=GroundConfig(foot_contact=contact))


def _rom(contact: str, dt_s: float):
    return build_rom(_model(contact, dt_s), NO_OVERRIDE, GROUND)


def _push(rom, force_N: float, hold_s: float = 1.0):
    """Standing on four feet, the two left thrusters (thrust along +y with the legs down) push
    sideways with ``force_N`` in all, ramped over 1 s, then held for ``hold_s``.

    The push also rolls the body onto its left feet (the right ones keep about 1 N of 10.8 N).
    A quasi-static ramp: ramped over 0.2 s it rocks the body on its lightly damped bristles
    (``model.ground.bristle_damping_s``), the near-unloaded feet move faster than v_s = 1 mm/s,
    their Stribeck peak falls and a 0.57 m g push breaks away (docs/simulation.md).

    Returns (foot speed over the hold, m/s, worst foot; body y-velocity at the end; y-acceleration
    of the body over the second half of the hold)."""
    assert LEG_SIDE[0] == LEG_SIDE[2] == 1
    x, u = rom.standing_state()
    x = rom.advance(x, u, int(round(0.3 / rom.dt)))
    u = u.copy()
    thrust = U.thrust.start
    for k in range(1, 101):
        u[thrust + 0] = u[thrust + 2] = force_N / 2 * k / 100
        x = rom.advance(x, u, int(round(0.01 / rom.dt)))
    feet0 = rom.foot_from_joints(x, u[U.q])
    half = int(round(hold_s / 2 / rom.dt))
    x_mid = rom.advance(x, u, half)
    x_end = rom.advance(x_mid, u, half)
    feet1 = rom.foot_from_joints(x_end, u[U.q])
    creep = float(np.max(np.linalg.norm(feet1[:, :2] - feet0[:, :2], axis=1)) / hold_s)
    accel = float((x_end[7] - x_mid[7]) / (hold_s / 2))
    return creep, float(x_end[7]), accel


@pytest.mark.parametrize("contact", CONTACTS)
@pytest.mark.parametrize("dt_s", [DT_S, DT_S / 2])
def test_a_push_between_kinetic_and_static_friction_holds_the_loaded_feet(dt_s, contact):
    rom = _rom(contact, dt_s)
    g = rom.cfg.ground
    weight = rom.mass_kg * rom.gravity_mps2
    mu = 0.5 * (g.mu_c + g.mu_s)  # 0.57: above the kinetic coefficient, below the static one
    creep, v_end, _ = _push(rom, mu * weight)
    assert creep <= CREEP_MPS
    assert abs(v_end) <= CREEP_MPS


@pytest.mark.parametrize("contact", CONTACTS)
@pytest.mark.parametrize("dt_s", [DT_S, DT_S / 2])
def test_a_push_above_static_friction_slides_at_the_kinetic_coefficient(dt_s, contact):
    rom = _rom(contact, dt_s)
    g = rom.cfg.ground
    weight = rom.mass_kg * rom.gravity_mps2
    force = 1.05 * g.mu_s * weight  # 5% above static friction
    creep, v_end, accel = _push(rom, force)
    assert creep > 100 * CREEP_MPS and v_end > 100 * g.v_s_mps  # every foot slides, fast
    expect = (force - g.mu_c * weight - 4 * g.mu_v_N_s_per_m * v_end) / rom.mass_kg
    assert accel == pytest.approx(expect, rel=0.05, abs=0.02)


@pytest.mark.parametrize("contact", CONTACTS)
def test_halving_the_step_changes_neither_the_hold_nor_the_slide(contact):
    """Convergence: the creep of a held push and the acceleration of a slide at dt and dt/2."""
    coarse, fine = _rom(contact, DT_S), _rom(contact, DT_S / 2)
    g = coarse.cfg.ground
    weight = coarse.mass_kg * coarse.gravity_mps2
    hold_c, _, _ = _push(coarse, 0.57 * weight)
    hold_f, _, _ = _push(fine, 0.57 * weight)
    assert abs(hold_c - hold_f) < 0.1 * CREEP_MPS
    _, _, a_c = _push(coarse, 1.05 * g.mu_s * weight)
    _, _, a_f = _push(fine, 1.05 * g.mu_s * weight)
    assert a_c == pytest.approx(a_f, rel=0.01)


def test_the_tracking_default_holds_static_friction_and_the_regularised_feet_there_do_not():
    """The tracking run's contact (bristle feet by default) holds the 0.57 m g push; the regularised
    feet, still available, at the tracking run's simulation.friction_sign_velocity_mps = 1e-3 m/s
    (= v_s) never exceed mu_c, so the same push slides them (docs/simulation.md)."""
    default = build_rom(ModelConfig(), SimulationConfig(), GROUND)
    assert ModelConfig().ground.foot_contact == "bristle"
    creep, _, _ = _push(default, 0.57 * default.mass_kg * default.gravity_mps2)
    assert creep < CREEP_MPS
    regularised = build_rom(_model("regularised"), SimulationConfig(), GROUND)
    creep, _, _ = _push(regularised, 0.57 * regularised.mass_kg * regularised.gravity_mps2)
    assert creep > 100 * CREEP_MPS


@pytest.mark.parametrize("contact", CONTACTS)
def test_each_surface_has_its_own_friction(contact):
    """A 0.3 m g push: held on the ground (mu_s 0.6), slides at mu_c = 0.1 on an ice patch listed after it."""
    ice = (0.12, 0.1)
    surfaces = ((0.0, (-20.0, -20.0, 20.0, 20.0)), (0.0, (-10.0, -10.0, 10.0, 10.0)))  # it slides about 1.5 m
    on_ice = build_rom(_model(contact), NO_OVERRIDE, surfaces, friction=((0.6, 0.54), ice))
    x0, u0 = on_ice.standing_state()
    feet = on_ice.foot_from_joints(x0, u0[U.q])
    assert np.all(on_ice.friction_under(feet)[1] == ice[1])  # the patch wins over the ground at equal height
    weight = on_ice.mass_kg * on_ice.gravity_mps2
    creep, v_end, accel = _push(on_ice, 0.3 * weight)
    g = on_ice.cfg.ground
    assert creep > 100 * CREEP_MPS
    assert accel == pytest.approx((0.3 * weight - ice[1] * weight - 4 * g.mu_v_N_s_per_m * v_end) / on_ice.mass_kg, rel=0.05)
    moved = build_rom(_model(contact), NO_OVERRIDE, ((0.0, (-20.0, -20.0, 20.0, 20.0)), (0.0, (5.0, 5.0, 6.0, 6.0))), friction=((0.6, 0.54), ice))
    assert _push(moved, 0.3 * weight)[0] <= CREEP_MPS  # the same push next to the patch: held
