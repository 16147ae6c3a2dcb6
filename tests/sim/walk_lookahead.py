"""The walking controller's RG lookahead, compiled and numpy reference, on one standing state."""

import numpy as np

from mmplan.config_sim import SimulationConfig
from mmplan.sim.control_walk import WalkController

GROUND = ((0.0, (-20.0, -20.0, 20.0, 20.0)),)


def lookahead_pair(rom, body_velocity, yaw_rate_radps: float = 0.0):
    """(standing state x, its feet, the compiled controller, compiled (period, h, jac), reference
    (period, h, jac)) for feet pressed 4 mm into the ground from a state moving at
    ``body_velocity`` (m/s, world x, y, z)."""
    cfg = SimulationConfig()
    dt = 1.0 / cfg.control_rate_Hz
    x, u = rom.standing_state()
    x[6:9] = body_velocity
    x[11] = yaw_rate_radps
    comp, ref = (WalkController(rom, cfg, GROUND, dt, compiled=c) for c in (True, False))
    for wc in (comp, ref):
        wc.reset(0.0, x, u[:12])
    feet = rom.foot_from_joints(x, u[:12])
    targets = feet - np.array([0.0, 0.0, 0.004])
    rows = np.repeat(np.ones(4, dtype=bool), 5)
    return x, feet, comp, comp._lookahead(x, targets, 0.35, rows), ref._lookahead(x, targets, 0.35, rows)
