"""Experiment files: YAML parsed once, here, into frozen, typed models.

Nothing below this module reads files or the environment; everything else
receives an :class:`Experiment` (or one of its parts).  Units are SI and named
in the field comments.
"""

from __future__ import annotations

import copy
import enum
import json
import math
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Iterable, Optional

from pydantic import AfterValidator, Field, ValidationError, field_validator, model_validator

from mmplan.config_base import ConfigModel, check_corners_ordered, format_validation_error, short_repr
from mmplan.config_model import ModelConfig
from mmplan.config_power import PowerModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.config_world import FrictionConfig, GroundSurfaceConfig, PatchConfig
from mmplan.errors import ConfigError
from mmplan.modes import Mode
from mmplan.yamlfile import load_yaml_file, parse_yaml

Vec3 = tuple[float, float, float]

MAX_COORDINATE_M = 1e5  # m, world coordinates and box sizes: fcl and Qhull stay exact for a 1 mm body this far out
MIN_BODY_SIZE_M = 1e-3  # m, a robot body smaller than this is degenerate (its swept hull has no volume)


def _within_world(v: Vec3) -> Vec3:
    if max(abs(x) for x in v) > MAX_COORDINATE_M:
        raise ValueError(f"every coordinate must be within +-{MAX_COORDINATE_M:g} m")
    return v


def _all_positive(v: Vec3) -> Vec3:
    if min(v) <= 0:
        raise ValueError("every size must be > 0")
    return v


def _body_sized(v: Vec3) -> Vec3:
    if min(v) < MIN_BODY_SIZE_M:
        raise ValueError(f"every size must be at least {MIN_BODY_SIZE_M:g} m")
    return v


Coord3 = Annotated[Vec3, AfterValidator(_within_world)]
Size3 = Annotated[Vec3, AfterValidator(_all_positive), AfterValidator(_within_world)]
BodySize3 = Annotated[Vec3, AfterValidator(_body_sized), AfterValidator(_within_world)]


class Bounds(ConfigModel):
    min: Coord3  # m, lower corner of the world
    max: Coord3  # m, upper corner; flat ground is the plane z = min[2]

    @model_validator(mode="after")
    def _ordered(self) -> "Bounds":
        check_corners_ordered(self.min, self.max, "xyz")
        return self


class Box(ConfigModel):
    center: Coord3  # m
    size: Size3  # m, full edge lengths along x, y, z
    walkable: bool = False  # its top face is a platform the robot can walk on
    name: Optional[str] = Field(None, max_length=100)  # shown in messages ("overlaps box 0 (wall)")
    friction: Optional[FrictionConfig] = None  # its top's friction (walkable boxes only); None: the ground's

    @model_validator(mode="after")
    def _friction_on_a_walked_top(self) -> "Box":
        if self.friction is not None and not self.walkable:
            raise ValueError("friction: only a walkable box's top is walked on (set walkable: true or drop friction)")
        return self


class WorldConfig(ConfigModel):
    bounds: Bounds
    boxes: tuple[Box, ...] = ()
    ground: GroundSurfaceConfig = GroundSurfaceConfig()  # the ground's friction (mmplan.config_world)
    patches: tuple[PatchConfig, ...] = ()  # regions of the ground with their own friction

    @model_validator(mode="after")
    def _patches_on_the_ground(self) -> "WorldConfig":
        lo, hi = self.bounds.min, self.bounds.max
        for i, patch in enumerate(self.patches):
            for k, axis in enumerate("xy"):
                if patch.min[k] < lo[k] or patch.max[k] > hi[k]:
                    raise ValueError(
                        f"{patch.label(i)} spans {axis} {patch.min[k]} .. {patch.max[k]}, outside the bounds {lo[k]} .. {hi[k]}"
                    )
            for j in range(i):
                if patch.overlaps(self.patches[j]):
                    raise ValueError(f"{patch.label(i)} overlaps {self.patches[j].label(j)}: patches must not overlap")
        return self


class PoseConfig(ConfigModel):
    position: Coord3  # m, base point: z is the feet height
    mode: Mode = Mode.WALK
    yaw: float = 0.0  # rad, heading about +z


AUTO = "auto"
# Node densities of ``auto`` counts: the paper's 300 walk and 300 fly nodes on env A (20 x 20 x 8 m),
# whose walkable surface is 338.5 m^2 and free volume 3,120 m^3 (mmplan.world.World.walkable_area_m2,
# free_volume_m3), so env A-sized worlds get 300/300 and larger sites proportionally more.
PAPER_WALK_DENSITY_PER_M2 = 0.886
PAPER_FLY_DENSITY_PER_M3 = 0.0962


def _node_count(v: Any) -> Any:
    if isinstance(v, bool) or not (isinstance(v, int) or v == AUTO):
        raise ValueError(f"must be a whole number of nodes or '{AUTO}'")
    if isinstance(v, int) and v < 0:
        raise ValueError("must be >= 0")
    return v


NodeCount = Annotated[Any, AfterValidator(_node_count)]


class PlannerConfig(ConfigModel):
    # N_w, nodes on walkable surfaces (paper: 300); 'auto': walk_density_per_m2 x the walkable area
    walk_nodes: NodeCount = AUTO
    # N_f, nodes in free space (paper: 300); 'auto': fly_density_per_m3 x the free volume
    fly_nodes: NodeCount = AUTO
    walk_density_per_m2: float = Field(PAPER_WALK_DENSITY_PER_M2, strict=True, gt=0, le=1e4)  # 1/m^2, for walk_nodes: auto
    fly_density_per_m3: float = Field(PAPER_FLY_DENSITY_PER_M3, strict=True, gt=0, le=1e4)  # 1/m^3, for fly_nodes: auto
    radius: float = Field(4.0, gt=0)  # m, R: neighbours within this distance are connected (paper: 4)
    seed: int = Field(0, ge=0)  # seeds the node sampler; same seed, same path, bit for bit
    modes: tuple[Mode, ...] = (Mode.WALK, Mode.FLY)  # locomotion modes the path may use
    refine: bool = True  # shortcut and locally optimise A*'s roadmap path (mmplan.refine); false: the paper's raw path
    refine_min_step_m: float = Field(0.02, gt=0)  # m, refinement stops below this step (smaller: better paths, slower)
    refine_max_checks: int = Field(20000, strict=True, ge=0)  # distinct edge checks refinement may spend per path (deterministic budget)
    # s, optional wall-clock cap on refinement; the only setting under which a seed may not fix the path
    refine_time_s: Optional[float] = Field(None, strict=True, gt=0)
    # rounds of improvement after the first path: samples near the path and the boxes it grazes, re-query
    improve: int = Field(4, strict=True, ge=0, le=100)
    improve_samples: int = Field(150, strict=True, ge=1, le=1_000_000)  # new nodes per improvement round
    # s, optional wall-clock cap on the improvement rounds (no round starts after it); like
    # refine_time_s, a setting under which a seed may not fix the path
    improve_time_s: Optional[float] = Field(None, strict=True, gt=0)

    @field_validator("radius", "walk_density_per_m2", "fly_density_per_m3", "refine_min_step_m", "refine_time_s", "improve_time_s")
    @classmethod
    def _finite(cls, v):
        if v is not None and not math.isfinite(v):
            raise ValueError("must be a finite number")
        return v

    @field_validator("modes")
    @classmethod
    def _non_empty(cls, v: tuple[Mode, ...]) -> tuple[Mode, ...]:
        if not v:
            raise ValueError("at least one of walk, fly")
        return tuple(dict.fromkeys(v))


class BodyShape(ConfigModel):
    size: BodySize3  # m, length (along heading), width, height of the collision box above the feet


class RobotConfig(ConfigModel):
    """Collision geometry per mode.

    Husky Carbon stands about 0.45 m tall with a 0.6 m x 0.4 m footprint in
    legged mode; in aerial mode the legs fold out sideways to carry the
    knee propellers, spanning about 0.9 m x 0.9 m at 0.3 m height
    (Ramezani et al. 2021, "Generative design of NU's Husky Carbon").
    """

    walk: BodyShape = BodyShape(size=(0.60, 0.40, 0.45))
    fly: BodyShape = BodyShape(size=(0.90, 0.90, 0.30))
    clearance_m: float = Field(0.02, ge=0)  # m, gap kept between the collision box and the surface below the feet
    # m, planned paths keep this distance from every obstacle (boxes are inflated by it; walkable
    # tops stay put so the robot can still stand and land on them): room for tracking errors
    safety_margin_m: float = Field(0.25, ge=0)


MAX_ENERGY_COEFFICIENT = 1e12  # J per metre (or per transition): larger and path energies lose all precision


class FlightProfileConfig(ConfigModel):
    """The flight controller's reference, as the cost model prices it (copied by ``mmplan costs calibrate``
    from the controller's settings; ``Experiment.check_costs_match_model`` refuses a mismatch).

    A flight's time is the trapezoidal speed profile along its polyline: vertical take-off by
    ``takeoff_height_m``, the fly waypoints, an approach point ``approach_height_m`` above the
    landing waypoint; at most ``flight_speed_mps``, ramps at ``accel_mps2``, each interior vertex
    of turning angle θ passed at ``flight_speed_mps · max(corner_min_frac, 1 − θ/π)``, and at no
    more than √(``lateral_accel_mps2`` · r), r the radius of the fillet that fits the corner within
    half its shorter edge (``costs.energy.corner_speed_mps``).  The heading
    turns toward each edge that is mostly horizontal at ``yaw_rate_radps`` while the reference is on
    it: the heading a flight lands with, which the next walk may have to turn from."""

    accel_mps2: float = Field(0.8, gt=0)  # m/s^2, simulation.fly.accel_mps2
    takeoff_height_m: float = Field(0.3, ge=0)  # m, simulation.fly.takeoff_height_m
    approach_height_m: float = Field(0.3, ge=0)  # m, the approach point above a landing waypoint (simulation.fly.takeoff_height_m)
    corner_min_frac: float = Field(0.25, gt=0, le=1)  # -, sim.control_fly.CORNER_MIN_FRAC
    # m/s^2, the centripetal acceleration bound at a corner (sim.control_fly.corner_lateral_accel_mps2 of
    # simulation.fly and model.gravity_mps2); None: no bound, which the tracking controller does not fly
    lateral_accel_mps2: Optional[float] = Field(None, gt=0)
    yaw_rate_radps: float = Field(0.5, gt=0)  # rad/s, the heading reference's turn rate in flight (sim.control_fly.YAW_RATE_RADPS)


class CostConfig(ConfigModel):
    """Parameters of the energy model (see README, "Cost model").

    Defaults are hand-set for a Husky-Carbon-class robot, the paper's model
    (no turning, take-off or landing terms, flight as cruise at v_f):
    mass 4.4 kg (body mass of the public Husky MATLAB model); walking at
    0.3 m/s for 60 W of joint power (cost of transport about 4.6, typical of
    servo-driven quadrupeds of this size); hover power 650 W from momentum
    theory, T^1.5 / (FM sqrt(2 rho A)) with T = m g, four 10-inch rotors
    (A = 0.203 m^2), rho = 1.225 kg/m^3 and figure of merit FM = 0.6;
    cruise at 1 m/s; a 3 s transformation at 40 W of joint power.  The
    packaged table (``mmplan costs calibrate``) sets every term from the
    tracking controllers.
    """

    mass_kg: float = Field(4.4, gt=0)  # kg, m
    gravity_mps2: float = Field(9.81, gt=0)  # m/s^2, g
    walk_speed_mps: float = Field(0.3, gt=0)  # m/s, walking speed
    # W, walking power (C_w = walk_power_W / walk_speed_mps); > 0: a free locomotion mode gives zero-cost edges, on which PRM reports "no path"
    walk_power_W: float = Field(60.0, gt=0)
    flight_speed_mps: float = Field(1.0, gt=0)  # m/s, v_f
    hover_power_W: float = Field(650.0, gt=0)  # W, P_f, power while flying (> 0, as walk_power_W)
    transition_time_s: float = Field(3.0, ge=0)  # s, t_t, one walk<->fly transformation
    transition_power_W: float = Field(40.0, ge=0)  # W, P_t, joint power while transforming
    # J per metre of climb in flight; None: m g (the paper's potential energy)
    climb_J_per_m: Optional[float] = Field(None, ge=0)
    takeoff_J: float = 0.0  # J, on every walk->fly change on top of C_t (lift-off); C_t + takeoff_J >= 0
    landing_J: float = 0.0  # J, on every fly->walk change on top of C_t (descent, thrust ramp-off); C_t + landing_J >= 0
    walk_run_J: float = Field(0.0, ge=0)  # J, each walk segment: start from standing and stop
    turn_J_per_rad: float = Field(0.0, ge=0)  # J/rad, turning in place at a walk waypoint
    turn_in_place_rad: float = Field(0.35, gt=0)  # rad, smaller heading changes are walked through at no cost (simulation.walk.turn_in_place_rad)
    flight_profile: Optional[FlightProfileConfig] = None  # None: a flight takes d / v_f (the paper)
    source: str = "defaults"  # where these numbers came from (defaults, calibrated table, file)
    # What the simulation (and calibration) integrates as energy: this field owns the default kind.
    power_model: PowerModelConfig = PowerModelConfig(kind="electrical")

    @model_validator(mode="after")
    def _finite_energies(self) -> "CostConfig":
        for a, op, b, unit in (
            ("walk_power_W", "/", "walk_speed_mps", "J/m"),
            ("hover_power_W", "/", "flight_speed_mps", "J/m"),
            ("mass_kg", "*", "gravity_mps2", "J/m of climb"),
            ("transition_power_W", "*", "transition_time_s", "J"),
        ):
            x, y = getattr(self, a), getattr(self, b)
            value = x / y if op == "/" else x * y
            if not (math.isfinite(value) and value <= MAX_ENERGY_COEFFICIENT):
                raise ValueError(
                    f"{a} {op} {b} = {x:g} {op} {y:g} = {value:g} {unit}, beyond {MAX_ENERGY_COEFFICIENT:g} (check the units)"
                )
        c_t = self.transition_power_W * self.transition_time_s
        for name in ("takeoff_J", "landing_J", "walk_run_J", "turn_J_per_rad", "climb_J_per_m"):
            v = getattr(self, name)
            if v is not None and abs(v) > MAX_ENERGY_COEFFICIENT:
                raise ValueError(f"{name} = {v:g}, beyond {MAX_ENERGY_COEFFICIENT:g} (check the units)")
        for name in ("takeoff_J", "landing_J"):
            if c_t + getattr(self, name) < 0:
                raise ValueError(f"{name} = {getattr(self, name):g}: a transformation would cost C_t + {name} = {c_t + getattr(self, name):g} J < 0")
        return self


MAX_NAME_CHARS = 100


def _plain_name(v: str) -> str:
    """The experiment's name names its output folder: one plain path component, nothing that leaves the folder."""
    bad = [c for c in v if c in "/\\" or ord(c) < 32 or ord(c) == 127]
    if not v or v in (".", "..") or bad or len(v) > MAX_NAME_CHARS:
        raise ValueError(f"must be a plain name of 1 to {MAX_NAME_CHARS} characters: no '/', '\\', control characters, '.' or '..'")
    return v


PlainName = Annotated[str, AfterValidator(_plain_name)]


class Experiment(ConfigModel):
    world: WorldConfig
    start: PoseConfig
    goal: PoseConfig
    planner: PlannerConfig = PlannerConfig()
    robot: RobotConfig = RobotConfig()
    costs: CostConfig = CostConfig()
    model: ModelConfig = ModelConfig()
    simulation: SimulationConfig = SimulationConfig()
    name: PlainName = "experiment"  # labels the output; simulate/run write to simulation.output_dir/NAME

    def check_costs_match_model(self) -> None:
        """The planner's costs and the simulated model must describe one robot (mass, gravity, v_f).

        Checked where both are used -- the simulation -- not on load, so that ``costs calibrate``
        can load an experiment whose model changed and derive its new costs."""
        pairs = [("mass_kg", self.model.mass_kg), ("gravity_mps2", self.model.gravity_mps2), ("flight_speed_mps", self.model.flight_speed_mps)]
        profile, fly = self.costs.flight_profile, self.simulation.fly
        if profile is not None:  # the controller's reference the flights are priced with
            pairs += [
                ("flight_profile.accel_mps2", fly.accel_mps2, "simulation.fly.accel_mps2"),
                ("flight_profile.takeoff_height_m", fly.takeoff_height_m, "simulation.fly.takeoff_height_m"),
                ("flight_profile.approach_height_m", fly.takeoff_height_m, "simulation.fly.takeoff_height_m"),
            ]
            from mmplan.sim.control_fly import corner_lateral_accel_mps2  # the simulator's, imported where it is compared

            pairs.append(("flight_profile.lateral_accel_mps2", corner_lateral_accel_mps2(fly, self.model.gravity_mps2),
                          "sim.control_fly.corner_lateral_accel_mps2(simulation.fly, model.gravity_mps2)"))
        for name, model_value, *owner in pairs:
            cost_value = self.costs
            for part in name.split("."):
                cost_value = getattr(cost_value, part)
            if cost_value is None or abs(cost_value - model_value) > 1e-9 * max(abs(model_value), 1.0):
                raise ConfigError(
                    f"costs.{name} = {cost_value} but {owner[0] if owner else 'model.' + name} = {model_value}: the plan would be priced for another robot "
                    "than the one simulated; set both, or recalibrate the costs (mmplan costs calibrate)"
                )


COST_TABLE = resources.files("mmplan") / "data" / "cost_table.yaml"


def packaged_cost_table() -> dict:
    """The calibrated cost table (``mmplan costs calibrate``), or {} when none is shipped."""
    try:
        text = COST_TABLE.read_text(encoding="utf-8")
    except FileNotFoundError:
        return {}
    table = parse_yaml(text, str(COST_TABLE))
    return table if isinstance(table, dict) else {}


def _with_cost_table(raw: dict, table: dict) -> None:
    """Use the calibrated table as the costs defaults; the experiment's own values win."""
    if not table:
        return
    user = raw.get("costs")
    if user is None:
        user = {}
    if not isinstance(user, dict):
        return  # validation reports the wrong type
    merged = {**table, **user}
    if user and "source" not in user:
        merged["source"] = f"{table.get('source', 'cost table')}; set in the experiment: {', '.join(sorted(map(str, user)))}"
    raw["costs"] = merged


def _apply_override(raw: dict, assignment: Any) -> None:
    """Apply one ``--set a.b.c=value`` (value parsed as YAML) to the raw mapping."""
    if not isinstance(assignment, str) or "=" not in assignment:
        raise ConfigError(f"--set {short_repr(assignment)}: expected KEY=VALUE, e.g. planner.seed=3")
    key, _, text = assignment.partition("=")
    key = key.strip()
    parts = key.split(".")
    if not all(parts):
        raise ConfigError(f"--set {short_repr(assignment)}: expected KEY=VALUE with a dotted key, e.g. planner.seed=3")
    value = parse_yaml(text, f"--set {key}")
    node = raw
    for part in parts[:-1]:
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ConfigError(f"--set {key}: '{part}' is not a section")
        node = child
    node[parts[-1]] = value


def _json_value(value: Any) -> Any:
    """What json.dumps cannot take, as the nearest JSON value (validation then judges its type)."""
    if isinstance(value, enum.Enum):
        return value.value
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return value.tolist()
    if isinstance(value, (set, frozenset)):
        return sorted(value, key=repr)
    return str(value)


def validate_experiment(raw: dict, source: str) -> Experiment:
    """Strict validation: a boolean is not a number, "300" is not an integer, "yes" is not a boolean.

    The mapping goes through JSON so that pydantic's strict mode still takes
    lists for vectors and strings for modes and paths, as YAML writes them.
    """
    try:
        text = json.dumps(raw, default=_json_value)
    except (TypeError, ValueError) as exc:  # keys that are not strings, numbers or booleans
        raise ConfigError(f"{source}: not a plain mapping of names to values ({exc})") from None
    try:
        return Experiment.model_validate_json(text, strict=True)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, source, Experiment)) from None


def experiment_from_dict(
    raw: Any, source: str = "experiment", overrides: Iterable[str] = (), cost_table: Optional[dict] = None
) -> Experiment:
    """Validate a parsed YAML mapping (plus ``--set`` overrides) into an Experiment.

    Costs not given in the experiment come from ``cost_table`` (default: the
    packaged calibrated table; pass ``{}`` for CostConfig's literature defaults).
    """
    if not isinstance(raw, dict):
        kind = "empty" if raw is None else type(raw).__name__
        raise ConfigError(f"{source}: expected a YAML mapping with world, start, goal; got {kind}")
    if isinstance(overrides, (str, bytes)):
        overrides = [overrides]
    raw = copy.deepcopy(raw)
    for assignment in overrides:
        _apply_override(raw, assignment)
    _with_cost_table(raw, packaged_cost_table() if cost_table is None else cost_table)
    stem = Path(source).stem
    try:
        raw.setdefault("name", _plain_name(stem))
    except ValueError:
        raw.setdefault("name", "experiment")
    return validate_experiment(raw, source)


def validate_model_overrides(overrides: Iterable[str], source: str = "--set") -> ModelConfig:
    """The built-in ModelConfig with ``model.*`` overrides (``costs calibrate`` without an experiment)."""
    raw: dict = {}
    for assignment in overrides:
        key = assignment.partition("=")[0].strip() if isinstance(assignment, str) else ""
        if not key.startswith("model."):
            raise ConfigError(
                f"--set {short_repr(assignment)}: without an experiment file only model.* fields can be set (e.g. model.mass_kg=5)"
            )
        _apply_override(raw, assignment)
    try:
        return _ModelOnly.model_validate_json(json.dumps(raw, default=_json_value), strict=True).model
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, source, _ModelOnly)) from None


class _ModelOnly(ConfigModel):
    model: ModelConfig = ModelConfig()


def load_experiment(path: str | Path, overrides: Iterable[str] = ()) -> Experiment:
    """Read and validate an experiment YAML file.

    ``overrides`` are ``"section.key=value"`` strings applied before
    validation, as ``mmplan plan --set`` does.
    """
    path, raw = load_yaml_file(path, "an experiment file")
    return experiment_from_dict(raw, str(path), overrides)


def require_experiment(experiment: Any, what: str = "experiment") -> Experiment:
    """``experiment`` if it is an Experiment; ConfigError saying how to get one otherwise."""
    if isinstance(experiment, Experiment):
        return experiment
    hint = " (a path: load it first with mmplan.load_experiment)" if isinstance(experiment, (str, Path)) else ""
    raise ConfigError(f"{what}: expected an Experiment, got {type(experiment).__name__} {short_repr(experiment)}{hint}")


def parse_modes(modes: Any, field: str = "modes") -> tuple[Mode, ...]:
    """Locomotion modes from Mode members or their names ("walk", "fly"); ConfigError if empty or unknown."""
    if isinstance(modes, (str, Mode)):
        modes = [modes]
    try:
        items = list(modes)
    except TypeError:
        raise ConfigError(f"{field} = {short_repr(modes)}: expected a list of walk, fly") from None
    out = []
    for m in items:
        try:
            out.append(Mode(m))
        except (ValueError, TypeError):
            raise ConfigError(f"{field} = {short_repr(items)}: {short_repr(m)} is not a mode; use walk, fly or both") from None
    if not out:
        raise ConfigError(f"{field} = []: at least one of walk, fly")
    return tuple(dict.fromkeys(out))
