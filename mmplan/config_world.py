"""Friction of the world's surfaces: the ground, walkable box tops and named patches of ground.

Part of the ``world:`` schema (``mmplan.config.WorldConfig``)::

    world:
      ground: {friction: {static: 0.6, kinetic: 0.54}}       # absent: the model's mu_s, mu_c
      boxes:
        - {center: [17, 17, 1], size: [4, 4, 2], walkable: true, friction: {static: 0.3, kinetic: 0.25}}
      patches:                                               # regions of the ground with their own friction
        - {min: [6, 0], max: [8, 20], friction: {static: 0.12, kinetic: 0.1}, name: ice}

The coefficients are those of the ground model's eq. 3 (``model.ground``): ``static`` is
mu_s (the Stribeck peak), ``kinetic`` the Coulomb mu_c.  A surface without its own friction
has the ground's, and the ground without one has ``model.ground.mu_s`` / ``mu_c``, so those
stay the one owner of the default.
"""

from __future__ import annotations

from typing import Annotated, Optional

from pydantic import AfterValidator, Field, model_validator

from mmplan.config_base import ConfigModel, check_corners_ordered

MAX_FRICTION = 2.0  # -, no dry contact the robot meets has a larger coefficient (rubber on dry concrete ~1)
MAX_COORDINATE_M = 1e5  # m, as mmplan.config: world coordinates stay within this

Vec2 = tuple[float, float]


def _within_world(v: Vec2) -> Vec2:
    if max(abs(x) for x in v) > MAX_COORDINATE_M:
        raise ValueError(f"every coordinate must be within +-{MAX_COORDINATE_M:g} m")
    return v


Coord2 = Annotated[Vec2, AfterValidator(_within_world)]


class FrictionConfig(ConfigModel):
    """Friction coefficients of one surface (eq. 3 of the ground model)."""

    static: float = Field(gt=0, le=MAX_FRICTION)  # -, mu_s: what a foot can hold before it slides
    kinetic: float = Field(gt=0, le=MAX_FRICTION)  # -, mu_c: what a sliding foot gets

    @model_validator(mode="after")
    def _kinetic_not_above_static(self) -> "FrictionConfig":
        if self.kinetic > self.static:
            raise ValueError(f"kinetic ({self.kinetic}) must not exceed static ({self.static})")
        return self


class GroundSurfaceConfig(ConfigModel):
    """The flat ground (the plane z = bounds.min z)."""

    friction: Optional[FrictionConfig] = None  # None: model.ground's mu_s and mu_c


class PatchConfig(ConfigModel):
    """An axis-aligned rectangle of the ground with its own friction (wet floor, ice, gravel)."""

    min: Coord2  # m, (x, y) lower corner
    max: Coord2  # m, (x, y) upper corner
    friction: FrictionConfig
    name: Optional[str] = Field(None, min_length=1, max_length=100)  # shown in messages, the viewer and figures

    @model_validator(mode="after")
    def _ordered(self) -> "PatchConfig":
        check_corners_ordered(self.min, self.max, "xy")
        return self

    def label(self, index: int) -> str:
        return f"patches.{index}" + (f" ({self.name})" if self.name else "")

    def overlaps(self, other: "PatchConfig") -> bool:
        """The two rectangles share area (touching edges do not count)."""
        return all(self.min[k] < other.max[k] and other.min[k] < self.max[k] for k in range(2))
