"""The robot's collision geometry per locomotion mode.

In either mode the body is an upright box above the base point (the feet):
``length`` along the heading, ``width`` across it, ``height`` tall, its
bottom ``clearance`` above the feet so that standing or landing on a surface
is not a collision with it.  At a node the robot may turn in place, so a
node is checked with the cylinder that box sweeps when it yaws: radius
r = ½·hypot(length, width).  Along an edge it keeps its heading on the
edge's horizontal direction and translates (see ``swept_boxes_collide``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mmplan.config import RobotConfig
from mmplan.modes import Mode


@dataclass(frozen=True)
class BodyBox:
    length_m: float
    width_m: float
    height_m: float
    clearance_m: float

    @property
    def turn_radius_m(self) -> float:
        """Radius of the cylinder swept by yawing in place."""
        return 0.5 * float(np.hypot(self.length_m, self.width_m))

    @property
    def top_m(self) -> float:
        """Height of the body's top above the base point."""
        return self.clearance_m + self.height_m


@dataclass(frozen=True)
class RobotShape:
    walk: BodyBox
    fly: BodyBox

    @staticmethod
    def from_config(config: RobotConfig) -> "RobotShape":
        def box(size) -> BodyBox:
            return BodyBox(float(size[0]), float(size[1]), float(size[2]), float(config.clearance_m))

        return RobotShape(walk=box(config.walk.size), fly=box(config.fly.size))

    def body(self, mode: Mode) -> BodyBox:
        return self.walk if mode is Mode.WALK else self.fly

    def to_dict(self) -> dict:
        def one(b: BodyBox) -> dict:
            return {"size_m": [b.length_m, b.width_m, b.height_m], "turn_radius_m": b.turn_radius_m}

        return {"walk": one(self.walk), "fly": one(self.fly), "clearance_m": self.walk.clearance_m}
