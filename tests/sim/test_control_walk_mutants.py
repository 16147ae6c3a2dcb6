"""The walking controller's RG constraint h(pose) (sim.control_walk, written to kill its mutants):
the compiled lookahead at every pose the RG asks about, and the pyramid's coefficient."""

import numpy as np
import pytest

from mmplan.config_model import ModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.sim.control_walk import WalkController
from mmplan.sim.tracking import build_rom
from tests.sim.walk_lookahead import GROUND, lookahead_pair


@pytest.fixture(scope="module")
def rom():
    return build_rom(ModelConfig(), SimulationConfig(), GROUND)


def test_the_compiled_constraint_answers_for_each_pose_it_is_asked_about(rom):
    """The RG evaluates h at several candidate poses in one step (its own, halvings, corrections,
    forward differences): each answer is the numpy reference's at that pose, in any order, repeated."""
    x, _, _, (period, h_c, _), (ref_period, h_r, _) = lookahead_pair(rom, (0.1, -0.05, 0.0))
    poses = [np.array([x[0] + dx, x[1] + dy, yaw]) for dx, dy, yaw in ((0.001, -0.0005, 0.002), (-0.002, 0.001, -0.01), (0.0, 0.0, 0.0), (0.003, 0.002, 0.02))]
    answers = [h_r(p) for p in poses]
    assert min(np.abs(a - answers[0]).max() for a in answers[1:]) > 1e-3  # the poses load the feet differently
    for k in (0, 1, 2, 3, 1, 0, 3):
        assert np.allclose(h_c(poses[k]), answers[k], atol=1e-7), k
        assert period(poses[k]) is not None
    assert ref_period(poses[0]) is None  # the reference path runs no compiled period: the controller does its own IK


def test_a_configured_pyramid_coefficient_holds_on_every_surface(rom):
    """simulation.rg.mu (here 0.5, below 1) times mu_safety for every foot; without it each surface's mu_c."""
    dt = 1.0 / SimulationConfig().control_rate_Hz
    feet = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    fixed = WalkController(rom, SimulationConfig(rg={"mu": 0.5, "mu_safety": 0.8}), GROUND, dt, compiled=False)
    assert fixed.mu_rg_feet(feet).tolist() == pytest.approx([0.4] * 4)
    assert fixed.mu_rg_at(feet) == pytest.approx(0.4)
    surface = WalkController(rom, SimulationConfig(rg={"mu_safety": 0.8}), GROUND, dt, compiled=False)
    assert surface.mu_rg_feet(feet).tolist() == pytest.approx((0.8 * rom.friction_under(feet)[1]).tolist())
