"""Experiment files: YAML parsed once, here, into frozen, typed models.

Nothing below this module reads files or the environment; everything else
receives an :class:`Experiment` (or one of its parts).  Units are SI and named
in the field comments.
"""

from __future__ import annotations

import copy
import math
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Iterable, Optional

import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from mmplan.config_model import ModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.errors import ConfigError
from mmplan.modes import Mode

Vec3 = tuple[float, float, float]


def _all_positive(v: Vec3) -> Vec3:
    if min(v) <= 0:
        raise ValueError(f"every size must be > 0, got {list(v)}")
    return v


Size3 = Annotated[Vec3, AfterValidator(_all_positive)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Bounds(_Model):
    min: Vec3  # m, lower corner of the world
    max: Vec3  # m, upper corner; flat ground is the plane z = min[2]

    @model_validator(mode="after")
    def _ordered(self) -> "Bounds":
        for axis, lo, hi in zip("xyz", self.min, self.max):
            if not hi > lo:
                raise ValueError(f"max.{axis} ({hi}) must exceed min.{axis} ({lo})")
        return self


class Box(_Model):
    center: Vec3  # m
    size: Size3  # m, full edge lengths along x, y, z
    walkable: bool = False  # its top face is a platform the robot can walk on
    name: Optional[str] = None


class WorldConfig(_Model):
    bounds: Bounds
    boxes: tuple[Box, ...] = ()


class PoseConfig(_Model):
    position: Vec3  # m, base point: z is the feet height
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


class PlannerConfig(_Model):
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
    refine_max_checks: int = Field(20000, strict=True, ge=0)  # edge checks refinement may spend per path (deterministic budget)
    # s, optional wall-clock cap on refinement; the only setting under which a seed may not fix the path
    refine_time_s: Optional[float] = Field(None, strict=True, gt=0)
    # rounds of improvement after the first path: samples near the path and the boxes it grazes, re-query
    improve: int = Field(4, strict=True, ge=0, le=100)
    improve_samples: int = Field(150, strict=True, ge=1, le=1_000_000)  # new nodes per improvement round

    @field_validator("radius", "walk_density_per_m2", "fly_density_per_m3", "refine_min_step_m", "refine_time_s")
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


class BodyShape(_Model):
    size: Size3  # m, length (along heading), width, height of the collision box above the feet


class RobotConfig(_Model):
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


class CostConfig(_Model):
    """Parameters of the energy model (see README, "Cost model").

    Defaults are hand-set for a Husky-Carbon-class robot until
    ``mmplan costs calibrate`` derives them from the reduced-order model:
    mass 4.4 kg (body mass of the public Husky MATLAB model); walking at
    0.3 m/s for 60 W of joint power (cost of transport about 4.6, typical of
    servo-driven quadrupeds of this size); hover power 650 W from momentum
    theory, T^1.5 / (FM sqrt(2 rho A)) with T = m g, four 10-inch rotors
    (A = 0.203 m^2), rho = 1.225 kg/m^3 and figure of merit FM = 0.6;
    cruise at 1 m/s; a 3 s transformation at 40 W of joint power.
    """

    mass_kg: float = Field(4.4, gt=0)  # kg, m
    gravity_mps2: float = Field(9.81, gt=0)  # m/s^2, g
    walk_speed_mps: float = Field(0.3, gt=0)  # m/s, trot speed
    walk_power_W: float = Field(60.0, ge=0)  # W, joint power while trotting (P_j)
    flight_speed_mps: float = Field(1.0, gt=0)  # m/s, v_f
    hover_power_W: float = Field(650.0, ge=0)  # W, P_f
    transition_time_s: float = Field(3.0, ge=0)  # s, t_t, one walk<->fly transformation
    transition_power_W: float = Field(40.0, ge=0)  # W, P_t, joint power while transforming
    source: str = "defaults"  # where these numbers came from (defaults, calibrated table, file)


class Experiment(_Model):
    world: WorldConfig
    start: PoseConfig
    goal: PoseConfig
    planner: PlannerConfig = PlannerConfig()
    robot: RobotConfig = RobotConfig()
    costs: CostConfig = CostConfig()
    model: ModelConfig = ModelConfig()
    simulation: SimulationConfig = SimulationConfig()
    name: str = "experiment"


COST_TABLE = resources.files("mmplan") / "data" / "cost_table.yaml"


def packaged_cost_table() -> dict:
    """The calibrated cost table (``mmplan costs calibrate``), or {} when none is shipped."""
    try:
        table = yaml.safe_load(COST_TABLE.read_text())
    except FileNotFoundError:
        return {}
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
        merged["source"] = f"{table.get('source', 'cost table')}; set in the experiment: {', '.join(sorted(user))}"
    raw["costs"] = merged


def _valid_fields_at(model: type[BaseModel], loc: Iterable[Any]) -> Optional[list[str]]:
    """Field names of the sub-model an error location points into (for 'valid: ...')."""
    current: Any = model
    for part in loc:
        if isinstance(part, int):
            continue
        fields = getattr(current, "model_fields", None)
        if fields is None or part not in fields:
            break
        annotation = fields[part].annotation
        nested = [a for a in getattr(annotation, "__args__", (annotation,)) if isinstance(a, type) and issubclass(a, BaseModel)]
        if not nested and isinstance(annotation, type) and issubclass(annotation, BaseModel):
            nested = [annotation]
        if not nested:
            break
        current = nested[0]
    fields = getattr(current, "model_fields", None)
    return sorted(fields) if fields else None


def _format_validation_error(err: ValidationError, source: str) -> str:
    first = err.errors()[0]
    loc = [p for p in first["loc"]]
    field = ".".join(str(p) for p in loc) or "<top level>"
    if first["type"] == "extra_forbidden":
        valid = _valid_fields_at(Experiment, loc[:-1])
        hint = f" (valid: {', '.join(valid)})" if valid else ""
        return f"{source}: unknown field '{field}'{hint}"
    if first["type"] == "missing" and loc and isinstance(loc[-1], int):
        parent = ".".join(str(p) for p in loc[:-1])
        return f"{source}: {parent}: expected {loc[-1] + 1} or more values (x, y, z)"
    if first["type"] == "missing":
        return f"{source}: missing required field '{field}'"
    msg = first["msg"].removeprefix("Value error, ")
    if first["type"] == "enum":
        msg = "must be one of " + ", ".join(m.value for m in Mode)
    value = first.get("input")
    return f"{source}: {field} = {value!r}: {msg}"


def _apply_override(raw: dict, assignment: str) -> None:
    """Apply one ``--set a.b.c=value`` (value parsed as YAML) to the raw mapping."""
    if "=" not in assignment:
        raise ConfigError(f"--set {assignment!r}: expected KEY=VALUE, e.g. planner.seed=3")
    key, _, text = assignment.partition("=")
    parts = key.strip().split(".")
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        raise ConfigError(f"--set {key}: value {text!r} is not valid YAML") from None
    node = raw
    for part in parts[:-1]:
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ConfigError(f"--set {key}: '{part}' is not a section")
        node = child
    node[parts[-1]] = value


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
    raw = copy.deepcopy(raw)
    for assignment in overrides:
        _apply_override(raw, assignment)
    _with_cost_table(raw, packaged_cost_table() if cost_table is None else cost_table)
    raw.setdefault("name", Path(source).stem)
    try:
        return Experiment.model_validate(raw)
    except ValidationError as err:
        raise ConfigError(_format_validation_error(err, source)) from None


def load_experiment(path: str | Path, overrides: Iterable[str] = ()) -> Experiment:
    """Read and validate an experiment YAML file.

    ``overrides`` are ``"section.key=value"`` strings applied before
    validation, as ``mmplan plan --set`` does.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise ConfigError(f"{path}: not valid YAML{where}") from None
    return experiment_from_dict(raw, str(path), overrides)
