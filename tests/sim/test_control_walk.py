"""Walking controller: unicycle command, gait helpers, and a short straight trot on the ROM."""

import numpy as np
import pytest

from mmplan.config_model import GroundConfig, ModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.sim.control_walk import WalkController, cycloid, unicycle_command
from mmplan.sim.rg import friction_cone_margin_N
from mmplan.sim.rom_params import ground_point_xy
from mmplan.sim.tracking import build_rom

GROUND = ((0.0, (-20.0, -20.0, 20.0, 20.0)),)


def test_unicycle_turns_in_place_before_walking():
    cmd = unicycle_command(np.zeros(2), 0.0, np.array([0.0, 2.0]), 0.3, 0.6, 1.5, 0.35, 0.1, True, 0.3)
    assert cmd.v_mps == 0.0 and cmd.yaw_rate_radps == pytest.approx(0.6)  # target at +90°: turn left, no forward
    cmd = unicycle_command(np.zeros(2), np.pi / 2, np.array([0.0, 2.0]), 0.3, 0.6, 1.5, 0.35, 0.1, True, 0.3)
    assert cmd.v_mps == pytest.approx(0.3) and abs(cmd.yaw_rate_radps) < 1e-9
    near = unicycle_command(np.zeros(2), 0.0, np.array([0.15, 0.0]), 0.3, 0.6, 1.5, 0.35, 0.1, True, 0.3)
    assert 0.0 < near.v_mps < 0.3  # braking to stop at a final target
    done = unicycle_command(np.zeros(2), 0.0, np.array([0.05, 0.0]), 0.3, 0.6, 1.5, 0.35, 0.1, True, 0.3)
    assert done.reached and done.v_mps == 0.0


def test_unicycle_caps_the_turn_while_walking_at_the_surfaces_rate_and_not_in_place():
    """walking_yaw_rate_max (the friction gait's turn rate for the surface under the feet) caps the
    heading correction while walking forward; turning in place keeps yaw_rate_max."""
    ahead = np.array([2.0, 0.6])  # 0.29 rad to the left: walked through (turn_in_place 0.35 rad)
    free = unicycle_command(np.zeros(2), 0.0, ahead, 0.3, 0.6, 1.5, 0.35, 0.1, True, 0.3)
    assert free.v_mps > 0.0 and free.yaw_rate_radps == pytest.approx(1.5 * np.arctan2(0.6, 2.0))
    capped = unicycle_command(np.zeros(2), 0.0, ahead, 0.3, 0.6, 1.5, 0.35, 0.1, True, 0.3, walking_yaw_rate_max=0.15)
    assert capped.v_mps == free.v_mps and capped.yaw_rate_radps == pytest.approx(0.15)
    in_place = unicycle_command(np.zeros(2), 0.0, np.array([0.0, 2.0]), 0.3, 0.6, 1.5, 0.35, 0.1, True, 0.3, walking_yaw_rate_max=0.15)
    assert in_place.v_mps == 0.0 and in_place.yaw_rate_radps == pytest.approx(0.6)


def test_cycloid_has_zero_slope_at_both_ends():
    assert cycloid(0.0) == (0.0, 0.0)
    f, d = cycloid(1.0)
    assert f == pytest.approx(1.0) and d == pytest.approx(0.0)
    assert cycloid(0.5)[0] == pytest.approx(0.5)


@pytest.fixture(scope="module")
def rom():
    return build_rom(ModelConfig(), SimulationConfig(), GROUND)


@pytest.mark.parametrize("rg_on", [True, False])
def test_trot_walks_straight_and_level(rom, rg_on):
    cfg = SimulationConfig(rg={"enabled": rg_on})
    dt = 1.0 / cfg.control_rate_Hz
    n = int(round(dt / rom.dt))
    x, u = rom.standing_state()
    wc = WalkController(rom, cfg, GROUND, dt)
    wc.reset(0.0, x, u[:12])
    wc.start_gait(0.0)
    t, margins = 0.0, []
    for _ in range(int(2.4 / dt)):
        q, qd, _ = wc.step(t, x, 0.3, 0.0, rom.outputs(x, u)["grf_N"])
        u = np.concatenate([q, qd, np.zeros(4)])
        x = rom.advance(x, u, n)
        t += dt
        grf = rom.outputs(x, u)["grf_N"]
        st = grf[:, 2] > cfg.contact_force_N
        margins.extend(friction_cone_margin_N(grf[st], rom.cfg.ground.mu_c))
    assert x[0] > 0.25  # ramps to 0.3 m/s within the first second
    assert abs(x[1]) < 0.05 and abs(x[5]) < 0.05
    assert abs(x[3]) < 0.05 and abs(x[4]) < 0.05
    assert abs(x[2] - 0.35) < 0.01
    # the nominal ramp is feasible: inside the pyramid (tolerance cone_tolerance_N) with or without the RG
    assert min(margins) > -cfg.cone_tolerance_N


def _velocity_step(rom, rg_on: bool, v_step: float = 0.1, w_step: float = 0.0, rg=None):
    """Standing on four feet, the nominal planar velocity (m/s) and yaw rate (rad/s) step for 0.1 s, then back to 0.

    ``rg``: the RG settings (default: the defaults), ``enabled`` set from ``rg_on``."""
    rg_cfg = (rg if rg is not None else SimulationConfig().rg).model_copy(update={"enabled": rg_on})
    cfg = SimulationConfig(rg=rg_cfg, walk={"accel_mps2": 100.0})  # an (infeasible) step, not a ramp
    dt = 1.0 / cfg.control_rate_Hz
    n = int(round(dt / rom.dt))
    x, u = rom.standing_state()
    wc = WalkController(rom, cfg, GROUND, dt)
    wc.reset(0.0, x, u[:12])
    ground_prev = ground_point_xy(rom.outputs(x, u)["foot_W"], x)
    violations, worst, slip = 0, np.inf, 0.0
    for k in range(int(0.3 / dt)):
        on = k * dt < 0.1
        q, qd, _ = wc.step(k * dt, x, v_step if on else 0.0, w_step if on else 0.0, rom.outputs(x, u)["grf_N"])
        u = np.concatenate([q, qd, np.zeros(4)])
        x = rom.advance(x, u, n)
        o = rom.outputs(x, u)
        st = o["grf_N"][:, 2] > cfg.contact_force_N
        m = friction_cone_margin_N(o["grf_N"][st], rom.cfg.ground.mu_c)
        violations += int(np.sum(m < -cfg.cone_tolerance_N))
        worst = min(worst, float(m.min()))
        ground = ground_point_xy(o["foot_W"], x)  # slip: the feet's points on the ground (sim.rom_params)
        s = np.linalg.norm((ground - ground_prev) / dt, axis=1)
        ground_prev = ground
        slip = max(slip, float(s[st].max()))
    return violations, worst, slip, x


def test_rg_keeps_the_feet_inside_the_pyramid_on_a_velocity_step(rom):
    """Ablation: the same step with the RG switched off slips and leaves the pyramid.  A 0.2 m/s
    step: at 0.1 m/s the bristle feet, ungoverned, leave the pyramid (4 samples) but slide at only
    0.021 m/s, where the regularised feet slid at over 0.06."""
    v_on, worst_on, slip_on, x_on = _velocity_step(rom, True, v_step=0.2)
    v_off, worst_off, slip_off, x_off = _velocity_step(rom, False, v_step=0.2)
    cfg = SimulationConfig()
    assert v_on == 0 and worst_on > 0.0  # inside, with margin (tolerance cone_tolerance_N = 1e-3 N)
    assert slip_on < cfg.slip_speed_mps
    assert v_off > 0 and worst_off < -cfg.cone_tolerance_N
    assert slip_off > 3 * cfg.slip_speed_mps
    assert abs(x_on[0] - x_off[0]) < 0.005  # the RG delays the motion, it does not cancel it


def test_rg_governs_the_yaw_rate_of_a_turn(rom):
    """The unicycle's turn command is a yaw-rate step (0.6 rad/s, its limit): the RG ramps it
    without slipping; the same step ungoverned slides the stance feet."""
    v_on, worst_on, slip_on, x_on = _velocity_step(rom, True, v_step=0.0, w_step=0.6)
    v_off, worst_off, slip_off, x_off = _velocity_step(rom, False, v_step=0.0, w_step=0.6)
    cfg = SimulationConfig()
    # governed: inside the pyramid with at least half the RG's safety band ((1 - mu_safety)·μ·f_z
    # of a foot carrying a quarter of the weight), and no slip
    band_N = (1.0 - cfg.rg.mu_safety) * rom.cfg.ground.mu_c * rom.mass_kg * rom.gravity_mps2 / 4.0
    assert v_on == 0 and worst_on > 0.5 * band_N and slip_on < cfg.slip_speed_mps
    # ungoverned: the same step leaves the pyramid and slides the feet
    assert v_off > 0 and worst_off < -cfg.cone_tolerance_N and slip_off > 3 * cfg.slip_speed_mps
    # the RG ramps the turn, it does not cancel it: both end at the commanded 0.6 rad/s x 0.1 s
    assert x_on[5] == pytest.approx(0.06, abs=2e-3) and abs(x_on[5] - x_off[5]) < 1e-3


@pytest.mark.parametrize("normal_step", ["gauss_newton", "eq5"])
def test_both_normal_steps_of_the_rg_govern_a_yaw_rate_step(rom, normal_step):
    """simulation.rg.normal_step picks how v_n returns an infeasible x_w (sim.rg): the Gauss-Newton
    step (default) or the paper's eq. 5 as written; either holds the unicycle's turn step."""
    cfg = SimulationConfig(rg={"normal_step": normal_step})
    wc = WalkController(rom, cfg, GROUND, 1.0 / cfg.control_rate_Hz)
    assert wc.rg.gains.restore_normal is (normal_step == "gauss_newton")
    violations, worst, slip, x = _velocity_step(rom, True, 0.0, 0.6, rg=cfg.rg)
    assert violations == 0 and worst > 0.0 and slip < cfg.slip_speed_mps
    assert x[5] == pytest.approx(0.06, abs=2e-3)


LOWEST_WALKABLE_MU = 0.2  # mu_c of env_d's lowest walkable surface, its wet floor (its ice, 0.1, holds no trot)


@pytest.mark.parametrize("contact", ["regularised", "bristle"])
@pytest.mark.parametrize("mu", [0.54, LOWEST_WALKABLE_MU])
def test_rg_holds_the_pyramid_on_a_grid_of_combined_speed_and_yaw_rate_steps(mu, contact):
    """From standing, the nominal forward speed and yaw rate step together (0.1 s, then back to 0), up
    to the controller's limits (model.gait.speed_mps, simulation.walk.yaw_rate_max_radps), on a
    surface of kinetic coefficient mu: the RG keeps every loaded foot inside its pyramid (1 mN) and
    no stance foot slips faster than 0.02 m/s, on either foot contact (on the bristles with the sweep
    slew of sim.control_walk.SWEEP_ACCEL_FRAC: at the regularised feet's it slid a foot at 0.03 m/s)."""
    cfg = SimulationConfig()
    rom = build_rom(ModelConfig(ground=GroundConfig(foot_contact=contact)), cfg, GROUND, friction=((mu / 0.9, mu),))
    v_max, w_max = ModelConfig().gait.speed_mps, cfg.walk.yaw_rate_max_radps
    failures = []
    for v in (v_max / 3, 2 * v_max / 3, v_max):
        for w in (0.0, w_max / 2, w_max, -w_max):
            violations, worst, slip, _ = _velocity_step(rom, True, v, w)
            if violations or slip > cfg.slip_speed_mps:
                failures.append((round(v, 3), w, violations, round(worst, 4), round(slip, 3)))
    assert not failures, failures
