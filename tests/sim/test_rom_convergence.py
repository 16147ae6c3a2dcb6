"""Integration accuracy: halving dt changes a 5 s closed-loop trot by less than stated tolerances."""

from __future__ import annotations

import numpy as np
import pytest

from mmplan.config_model import GroundConfig, ModelConfig
from mmplan.sim.rom import ReducedOrderModel
from mmplan.sim.rom_model import TROT_CTRL_STEPS

# Stated tolerances for a 5 s trot (0.5 s standing, 1 s speed ramp, 0.3 m/s):
# measured (ROS2, dt 2.5e-4 vs 1.25e-4 s): 3.7 mm, 3.8 mrad, 0.7 % (foot_contact regularised, the
# model's 1e-4 m/s); 0.36 mm, 0.65 mrad, 1.2 % (foot_contact bristle)
POSITION_TOL_M = 5e-3  # COM position, max over the run
ATTITUDE_TOL_RAD = 5e-3  # roll/pitch/yaw, max over the run
ENERGY_RTOL = 0.03  # positive joint work over the run


def _trot(dt_s: float, foot_contact: str):
    cfg = ModelConfig(dt_s=dt_s, ground=GroundConfig(foot_contact=foot_contact))
    rom = ReducedOrderModel(cfg)
    x0 = rom.standing_state(cfg.gait.body_height_m)[0]
    return rom.trot_rollout(x0, cfg.gait, 5.0)


@pytest.mark.parametrize("foot_contact", ["regularised", "bristle"])
def test_halving_dt_changes_a_5s_trot_by_less_than_the_tolerance(foot_contact):
    dt = ModelConfig().dt_s
    coarse, fine = _trot(dt, foot_contact), _trot(dt / 2, foot_contact)
    # same 1 ms control period in both runs: samples coincide
    fine_x = fine.x
    assert coarse.x.shape == fine_x.shape
    assert np.allclose(coarse.t_s, fine.t_s)
    pos_err = np.abs(coarse.x[:, 0:3] - fine_x[:, 0:3]).max()
    att_err = np.abs(coarse.x[:, 3:6] - fine_x[:, 3:6]).max()
    e_c, e_f = coarse.energy_J[:, 0].sum(), fine.energy_J[:, 0].sum()
    assert pos_err < POSITION_TOL_M, pos_err
    assert att_err < ATTITUDE_TOL_RAD, att_err
    assert abs(e_c - e_f) < ENERGY_RTOL * e_f
    # and it is a trot, not a body at rest: about 1.2 m covered, level, at height
    assert coarse.x[-1, 0] == pytest.approx(1.15, abs=0.05)
    assert np.abs(coarse.x[:, 3:5]).max() < 0.05
    assert np.abs(coarse.x[-1, 2] - ModelConfig().gait.body_height_m) < 0.01
    assert ModelConfig().gait.control_period_s / dt in TROT_CTRL_STEPS
