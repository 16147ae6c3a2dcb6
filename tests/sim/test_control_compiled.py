"""The compiled control period against the reference Python path it replaces."""

import numpy as np
import pytest

from mmplan.config_model import ModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.sim.control_compiled import FLY, control_functions, sample_of, unpack_sample
from mmplan.sim.control_fly import FlightController, FlightReference
from mmplan.sim.rg import friction_cone_margin_N, friction_pyramid_margins, pyramid_faces
from mmplan.sim.rom_codegen import Buffered
from mmplan.sim.rom_params import NX
from mmplan.sim.tracking import build_rom
from mmplan.sim.transform import fly_configuration
from tests.sim.walk_lookahead import lookahead_pair

GROUND = ((0.0, (-20.0, -20.0, 20.0, 20.0)),)


@pytest.fixture(scope="module")
def rom():
    return build_rom(ModelConfig(), SimulationConfig(), GROUND)


@pytest.fixture(scope="module")
def fns(rom):
    n_sub = int(round(1.0 / SimulationConfig().control_rate_Hz / rom.dt))
    return control_functions(rom.n_surf, rom.cfg.integrator, rom.cfg.ground.foot_contact, n_sub), n_sub


def test_pyramid_faces_are_the_four_sides_and_the_normal_force():
    # f_x and f_y differ in size and sign, so swapping one for the other changes the faces
    faces = np.array(pyramid_faces(1.0, -2.0, 10.0, 0.5))
    assert faces.tolist() == [4.0, 6.0, 7.0, 3.0, 10.0]
    grf = np.array([[1.0, -2.0, 10.0], [0.0, 6.0, 10.0], [9.0, 0.0, 4.0]])
    assert friction_pyramid_margins(grf, np.array([True, False, True]), 0.5).tolist() == [4.0, 6.0, 7.0, 3.0, 10.0, -7.0, 11.0, 2.0, 2.0, 4.0]
    # the tracking check is the worst face
    assert friction_cone_margin_N(grf, 0.5).tolist() == [3.0, -1.0, -7.0]


def test_compiled_period_is_the_models_advance_and_outputs(rom, fns):
    f, n_sub = fns
    x, u = rom.standing_state()
    x[6:9] = (0.1, -0.05, 0.0)
    u = u.copy()
    u[12:24] = 0.02
    u[24:28] = (1.0, 2.0, 3.0, 4.0)
    x_next, e = rom.advance_with_energy(x, u, n_sub)
    xn, en, smp = Buffered(f["ctl_period"])(x, u, rom.params)
    assert np.allclose(xn.ravel(), x_next, rtol=0, atol=1e-12) and np.allclose(en.ravel(), e, rtol=1e-12, atol=1e-12)
    ref = sample_of(rom.outputs(x_next, u))
    assert np.allclose(smp.ravel(), ref, rtol=1e-12, atol=1e-9)
    assert np.allclose(unpack_sample(smp.ravel())["grf_N"], rom.outputs(x_next, u)["grf_N"], atol=1e-9)


def test_compiled_flight_law_is_the_flight_controller(rom, fns):
    f, _ = fns
    cfg = SimulationConfig()
    fc = FlightController(rom, cfg.fly, fly_configuration(rom, cfg.transform.fly_phi_rad, cfg.transform.fly_psi_rad))
    fly = Buffered(f["ctl_fly"])
    F = fc.param_vector()
    rng = np.random.default_rng(3)
    for _ in range(100):
        x = np.concatenate([rng.normal(0, 1, 3) + [0, 0, 2], rng.normal(0, 0.2, 3), rng.normal(0, 1, 3), rng.normal(0, 0.5, 3), np.zeros(NX - 12)])
        ref = FlightReference(rng.normal(0, 1, 3) + [0, 0, 2], rng.normal(0, 1, 3), rng.normal(0, 2, 3), float(rng.uniform(-3, 3)))
        scale = float(rng.uniform(0, 1))
        r = np.zeros(FLY.ref_size)
        r[FLY.ref_p], r[FLY.ref_v], r[FLY.ref_a], r[FLY.ref_yaw], r[FLY.ref_scale] = ref.p_W, ref.v_W, ref.a_W, ref.yaw, scale
        u = fly(x, r, F, rom.params)[0].ravel()
        assert np.allclose(u[24:28], fc.thrusts(x, ref, scale), atol=1e-9)
        assert np.allclose(u[0:12], fc.q_uav) and np.all(u[12:24] == 0)


def test_walking_lookahead_and_its_jacobian_match_the_reference_path(rom):
    """The compiled h (IK, one ROM period, pyramid faces) equals the numpy reference on a state
    whose feet push sideways and forward (f_x != f_y), and dh/dpose equals forward differences."""
    x, feet, comp, (period, h_c, jac_c), (_, h_r, jac_r) = lookahead_pair(rom, (0.08, -0.05, 0.0), 0.2)
    assert jac_r is None
    pose = np.array([x[0] + 0.001, x[1] - 0.0005, 0.002])
    hc, hr = h_c(pose), h_r(pose)
    f = unpack_sample(period(pose).sample)["grf_N"]
    assert np.ptp(np.abs(f[:, 0]) - np.abs(f[:, 1])) > 0.01  # lateral and fore-aft forces differ
    assert np.allclose(hc, hr, atol=1e-7)
    assert np.allclose(hc, friction_pyramid_margins(f, np.ones(4, dtype=bool), comp.mu_rg_at(feet)), atol=1e-12)
    J = jac_c(pose)
    eps = 1e-6
    J_fd = np.column_stack([(h_r(pose + eps * np.eye(3)[j]) - hr) / eps for j in range(3)])
    assert np.allclose(J, J_fd, rtol=1e-3, atol=1e-2 * np.abs(J).max())
