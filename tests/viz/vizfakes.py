"""Hand-made inputs of the viz tests: a small world and fake plan results.

The fake results only mimic the attributes the viewer reads (status,
energy_J, waypoints with position / yaw / mode, roadmap with positions /
modes / edges); tests with the real planner use ``mmplan.plan``.
"""

from types import SimpleNamespace

import numpy as np

from mmplan.modes import Mode

VIZ_WORLD = {
    "world": {
        "bounds": {"min": [0, 0, 0], "max": [20, 20, 8]},
        "boxes": [
            {"name": "wall", "center": [10, 10, 2], "size": [1, 12, 4]},
            {"name": "platform", "center": [16, 16, 0.75], "size": [4, 4, 1.5], "walkable": True},
            {"name": "block", "center": [5, 15, 1], "size": [2, 2, 2]},
        ],
    },
    "start": {"position": [2, 3, 0], "mode": "walk"},
    "goal": {"position": [16, 16, 1.5], "mode": "walk"},
    "planner": {"walk_nodes": 60, "fly_nodes": 60, "radius": 5.0, "seed": 1, "refine": False, "improve": 0},
}

# walk along x, take off in place, fly over the wall, land on the platform, walk to the goal
FAKE_PATH = (
    ((2.0, 3.0, 0.0), Mode.WALK),
    ((7.0, 3.0, 0.0), Mode.WALK),
    ((7.0, 3.0, 0.0), Mode.FLY),
    ((12.0, 9.0, 4.6), Mode.FLY),
    ((15.0, 15.0, 2.5), Mode.FLY),
    ((15.0, 15.0, 1.5), Mode.WALK),
    ((16.0, 16.0, 1.5), Mode.WALK),
)


def make_waypoints(path):
    return tuple(SimpleNamespace(position=np.array(p, float), yaw=0.0, mode=m) for p, m in path)


def make_result(path=FAKE_PATH, n_walk=30, n_fly=25, seed=0):
    rng = np.random.default_rng(seed)
    walk = np.column_stack([rng.uniform(0, 20, n_walk), rng.uniform(0, 20, n_walk), np.zeros(n_walk)])
    fly = rng.uniform([0, 0, 0.5], [20, 20, 7.5], (n_fly, 3))
    positions = np.vstack([walk, fly])
    modes = np.array([Mode.WALK.index] * n_walk + [Mode.FLY.index] * n_fly)
    edges = np.array([[i, (i + 7) % len(positions)] for i in range(len(positions))])
    roadmap = SimpleNamespace(positions=positions, modes=modes, edges=edges)
    return SimpleNamespace(status="solved", energy_J=4321.0, waypoints=make_waypoints(path), roadmap=roadmap)


def fake_sim_record(geom):
    """A record shaped like mmplan.sim.tracking.TrajectoryRecord: no joints, phases and base points instead."""
    from mmplan.sim.state_machine import PHASES, Phase
    from mmplan.sim.tracking import TrajectoryRecord

    plan = [(Phase.WALK, 20), (Phase.TO_AIR, 30), (Phase.FLY, 20), (Phase.LAND, 10), (Phase.TO_GROUND, 30), (Phase.WALK, 10)]
    phases = np.concatenate([[PHASES.index(p)] * n for p, n in plan])
    K = len(phases)
    t = np.arange(K) * 0.1
    x = np.zeros((K, 12))
    x[:, 0] = 0.05 * np.arange(K)
    x[:, 2] = geom.body_height_m(Mode.WALK)
    x[:, 5] = 0.3
    base = np.zeros((K, 3))
    base[:, :2] = x[:, :2]
    stance = np.ones((K, 4), dtype=bool)
    stance[::2, [0, 3]] = False  # FL, HR swing on even samples
    known = {"t_s": t, "x": x, "phase": phases, "mode": np.array([PHASES[i].mode.index for i in phases]), "base_W": base, "stance": stance}
    # the simulator's record grows fields; ones the viewer does not read are filled with zeros
    from dataclasses import MISSING, fields

    args = {f.name: known.get(f.name, np.zeros((K, 4))) for f in fields(TrajectoryRecord) if f.default is MISSING and f.default_factory is MISSING}
    if "gait_stance" in args:
        args["gait_stance"] = stance
    return TrajectoryRecord(**args)
