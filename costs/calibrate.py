"""Planner energy costs measured on the tracking stack itself (``mmplan costs calibrate``).

``calibrate_costs(model, simulation, power_model)`` flies and walks short canonical missions
through ``sim.tracking.track_path`` -- the walking controller with the reference governor, the
transformation routines and the flight controller, on the ROM with the contact and integration
settings ``mmplan simulate`` uses (``sim.tracking.build_rom``) -- and fits the terms of the cost
model (``costs/energy.py``, README "Cost model") to the energies it integrates:

* two straight walks (1.5 m, 4 m): walking J/m at the tracking speed (the slope) and the fixed
  cost of a walk segment's start and stop (the intercept);
* two walks with a turn at a waypoint (90°, 150°): J/rad of turning in place;
* two straight flights between walks (3 m, 8 m): the flight power P_f (energy per second of the
  controller's reference) and the fixed cost of a take-off plus a landing; a flight that ends in
  the air splits the two; the transformations' own energy is C_t;
* a flight up onto a 1 m platform: the climb cost per metre (what it spends beyond P_f times its
  reference, never below 0).

Every energy is the power model's kind (``costs.power_model``, electrical by default).  The
missions are deterministic (fixed waypoints, no randomness), so the table is reproducible.
``write_cost_table`` writes the CostConfig keys as YAML (the packaged table is
``mmplan/data/cost_table.yaml``); ``format_report`` explains every number.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Union

import numpy as np
import yaml

from mmplan.config import CostConfig, FlightProfileConfig
from mmplan.config_model import ModelConfig
from mmplan.config_power import PowerModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.costs.energy import flight_time_s
from mmplan.errors import ConfigError, ModelError
from mmplan.fileio import write_text_atomic
from mmplan.modes import Mode
from mmplan.sim import power_model as pm
from mmplan.sim.control_fly import CORNER_MIN_FRAC, YAW_RATE_RADPS, corner_lateral_accel_mps2
from mmplan.sim.state_machine import Phase, SimWaypoint
from mmplan.sim.tracking import build_rom, track_path

COST_KEYS = tuple(k for k in CostConfig.model_fields if k != "power_model")
import mmplan as _mmplan

DEFAULT_TABLE = Path(_mmplan.__file__).resolve().parent / "data" / "cost_table.yaml"

PLATFORM_Z_M = 1.0
# the ground and one platform: the surface count of the compiled model env A uses, so one library serves both
SURFACES = ((0.0, (-50.0, -50.0, 50.0, 50.0)), (PLATFORM_Z_M, (20.0, -5.0, 30.0, 5.0)))
WALK_SHORT_M, WALK_LONG_M = 1.5, 4.0
TURNS_RAD = (math.pi / 2, 5 * math.pi / 6)
TURN_LEG_M = 2.0
FLY_SHORT_M, FLY_LONG_M = 3.0, 8.0


@dataclass(frozen=True)
class Mission:
    name: str
    waypoints: tuple[SimWaypoint, ...]
    energy_by_segment_J: tuple[float, ...]
    time_by_segment_s: tuple[float, ...]
    energy_by_phase_J: dict
    time_by_phase_s: dict
    sim_time_s: float


@dataclass(frozen=True)
class CalibrationReport:
    """Values for ``CostConfig`` plus the missions they were fitted to and how."""

    costs: CostConfig
    missions: tuple[Mission, ...]
    hover_ideal_power_W: float  # 4 P(m g / 4) of the power model's kind: momentum theory at exact balance
    explanation: dict[str, str] = field(default_factory=dict)

    @property
    def power_model(self) -> PowerModelConfig:
        return self.costs.power_model

    @property
    def cost_of_walking_J_per_m(self) -> float:
        return self.costs.walk_power_W / self.costs.walk_speed_mps

    @property
    def transition_cost_J(self) -> float:
        return self.costs.transition_power_W * self.costs.transition_time_s

    def mission(self, name: str) -> Mission:
        return next(m for m in self.missions if m.name == name)

    def cost_values(self) -> dict:
        """The CostConfig keys and values (the power model included)."""
        return self.costs.model_dump(mode="json")


def _wp(x: float, y: float, z: float, mode: Mode, yaw: float = 0.0) -> SimWaypoint:
    return SimWaypoint(np.array([x, y, z], dtype=float), float(yaw), mode)


def _missions(takeoff_m: float) -> list[tuple[str, list[SimWaypoint]]]:
    W, F = Mode.WALK, Mode.FLY
    out = [
        ("walk_short", [_wp(0, 0, 0, W), _wp(WALK_SHORT_M, 0, 0, W)]),
        ("walk_long", [_wp(0, 0, 0, W), _wp(WALK_LONG_M, 0, 0, W)]),
    ]
    for angle in TURNS_RAD:
        corner = (TURN_LEG_M, 0.0)
        end = (corner[0] + TURN_LEG_M * math.cos(angle), TURN_LEG_M * math.sin(angle))
        out.append((f"turn_{round(math.degrees(angle))}", [_wp(0, 0, 0, W), _wp(*corner, 0, W), _wp(*end, 0, W)]))
    h = takeoff_m  # fly waypoints at the take-off height: the controller's path is straight after the climb
    for name, length in (("fly_short", FLY_SHORT_M), ("fly_long", FLY_LONG_M)):
        out.append((name, [_wp(0, 0, 0, W), _wp(1, 0, 0, W), _wp(1 + length / 2, 0, h, F), _wp(1 + length, 0, 0, W), _wp(2 + length, 0, 0, W)]))
    out.append(("fly_to_air", [_wp(0, 0, 0, W), _wp(1, 0, 0, W), _wp(1 + FLY_SHORT_M / 2, 0, h, F), _wp(1 + FLY_SHORT_M, 0, h, F)]))
    out.append(("climb", [_wp(14, 0, 0, W), _wp(15, 0, 0, W), _wp(18, 0, 0.8, F), _wp(21, 0, PLATFORM_Z_M, W), _wp(22, 0, PLATFORM_Z_M, W)]))
    return out


def run_missions(model: ModelConfig, simulation: SimulationConfig, power_model: PowerModelConfig, progress: Optional[Callable[[str], None]] = None) -> list[Mission]:
    rom = build_rom(model, simulation, SURFACES, power_model)
    out = []
    todo = _missions(simulation.fly.takeoff_height_m)
    for k, (name, wps) in enumerate(todo, 1):
        rec, sm = track_path(rom, simulation, wps)
        st = rec.stats
        if not st.done:
            raise ModelError(f"cost calibration: mission {name} did not finish in {st.sim_time_s:.1f} s of simulated time")
        dt_rec = 1.0 / simulation.record_rate_Hz
        phases = [p.value for p in Phase]
        time_by_phase = {p: float(np.count_nonzero(rec.phase == i)) * dt_rec for i, p in enumerate(phases)}
        out.append(Mission(name, tuple(wps), tuple(st.energy_by_segment_J), tuple(st.time_by_segment_s), dict(st.energy_by_phase_J), time_by_phase, st.sim_time_s))
        if progress is not None:
            progress(f"calibration mission {k}/{len(todo)} {name}: {st.sim_time_s:.1f} s simulated, {st.energy_J:.1f} J")
    return out


def _flight(m: Mission, costs: CostConfig) -> tuple[float, float]:
    """(energy of the flight segment incl. its transformations, its reference time)."""
    p = np.array([w.position for w in m.waypoints])
    modes = [w.mode for w in m.waypoints]
    first = next(i for i in range(len(modes) - 1) if Mode.FLY in (modes[i], modes[i + 1]))
    last = max(i + 1 for i in range(len(modes) - 1) if Mode.FLY in (modes[i], modes[i + 1]))
    t = flight_time_s(costs, p[first : last + 1], modes[first] is Mode.WALK, modes[last] is Mode.WALK)
    segment = 1 if first > 0 else 0
    return m.energy_by_segment_J[segment], t


def calibrate_costs(
    model: ModelConfig,
    simulation: Optional[SimulationConfig] = None,
    power_model: Optional[PowerModelConfig] = None,
    progress: Optional[Callable[[str], None]] = None,
) -> CalibrationReport:
    """Run the canonical missions on the tracking stack; return the fitted cost values and their story."""
    if not isinstance(model, ModelConfig):
        raise ConfigError(f"calibrate_costs needs a ModelConfig, got {type(model).__name__}")
    simulation = SimulationConfig() if simulation is None else simulation
    power = CostConfig().power_model if power_model is None else power_model
    missions = run_missions(model, simulation, power, progress)
    by = {m.name: m for m in missions}
    kind = power.kind
    v_w = model.gait.speed_mps

    # walking: slope and intercept of two straight walks
    e_short, e_long = by["walk_short"].energy_by_segment_J[0], by["walk_long"].energy_by_segment_J[0]
    c_w = (e_long - e_short) / (WALK_LONG_M - WALK_SHORT_M)
    walk_run = max(e_short - c_w * WALK_SHORT_M, 0.0)
    # turning: the extra energy of a walk with a turn, per radian (least squares through 0)
    turns = [(a, by[f"turn_{round(math.degrees(a))}"].energy_by_segment_J[0] - (c_w * 2 * TURN_LEG_M + walk_run)) for a in TURNS_RAD]
    c_turn = max(sum(a * r for a, r in turns) / sum(a * a for a, _ in turns), 0.0)

    # transformations: their own phases in the short flight
    fs = by["fly_short"]
    up_J, down_J = fs.energy_by_phase_J[Phase.TO_AIR.value], fs.energy_by_phase_J[Phase.TO_GROUND.value]
    up_s, down_s = fs.time_by_phase_s[Phase.TO_AIR.value], fs.time_by_phase_s[Phase.TO_GROUND.value]
    t_t = 0.5 * (up_s + down_s)
    p_t = (up_J + down_J) / (up_s + down_s)
    c_t = p_t * t_t

    profile = FlightProfileConfig(
        accel_mps2=simulation.fly.accel_mps2,
        takeoff_height_m=simulation.fly.takeoff_height_m,
        approach_height_m=simulation.fly.takeoff_height_m,
        corner_min_frac=CORNER_MIN_FRAC,
        yaw_rate_radps=YAW_RATE_RADPS,
        lateral_accel_mps2=corner_lateral_accel_mps2(simulation.fly, model.gravity_mps2),
    )
    shape = CostConfig(flight_speed_mps=model.flight_speed_mps, flight_profile=profile)  # only the profile is used for times
    (e_fs, t_fs), (e_fl, t_fl) = _flight(by["fly_short"], shape), _flight(by["fly_long"], shape)
    p_f = (e_fl - e_fs) / (t_fl - t_fs)
    both = 0.5 * ((e_fs - p_f * t_fs) + (e_fl - p_f * t_fl))  # take-off + landing, transformations included
    e_air, t_air = _flight(by["fly_to_air"], shape)
    takeoff = e_air - p_f * t_air
    landing = both - takeoff
    e_climb, t_climb = _flight(by["climb"], shape)
    climb_m = PLATFORM_Z_M
    climb = max((e_climb - p_f * t_climb - both) / climb_m, 0.0)

    g, r = model.gait, model.rotor
    source = (
        f"calibrated on the tracking stack ({kind} power): walk {c_w:.2f} J/m at {v_w} m/s + {walk_run:.1f} J a segment,"
        f" turn {c_turn:.1f} J/rad, flight {p_f:.1f} W along the controller's reference at {model.flight_speed_mps} m/s,"
        f" take-off {takeoff:.1f} J, landing {landing:.1f} J, climb {climb:.1f} J/m, dt {model.dt_s} s"
    )
    costs = CostConfig(
        mass_kg=float(model.mass_kg),
        gravity_mps2=float(model.gravity_mps2),
        walk_speed_mps=float(v_w),
        walk_power_W=float(c_w * v_w),
        flight_speed_mps=float(model.flight_speed_mps),
        hover_power_W=float(p_f),
        transition_time_s=float(t_t),
        transition_power_W=float(p_t),
        climb_J_per_m=float(climb),
        takeoff_J=float(takeoff - c_t),
        landing_J=float(landing - c_t),
        walk_run_J=float(walk_run),
        turn_J_per_rad=float(c_turn),
        turn_in_place_rad=float(simulation.walk.turn_in_place_rad),
        flight_profile=profile,
        source=source,
        power_model=power,
    )
    ideal = float(pm.rotor_power_W(np.full(4, model.mass_kg * model.gravity_mps2 / 4), power, model))
    explanation = {
        "mass_kg": f"ModelConfig.mass_kg = {model.mass_kg} kg.",
        "gravity_mps2": f"ModelConfig.gravity_mps2 = {model.gravity_mps2} m/s^2.",
        "walk_speed_mps": f"model.gait.speed_mps = {v_w} m/s, the walking controller's commanded speed.",
        "walk_power_W": (
            f"C_w x v: straight walks of {WALK_SHORT_M} m ({e_short:.1f} J) and {WALK_LONG_M} m ({e_long:.1f} J) from standing to"
            f" standing (gait {simulation.walk.gait_period_s} s, RG {'on' if simulation.rg.enabled else 'off'}): C_w = {c_w:.2f} J/m."
        ),
        "walk_run_J": f"the intercept of the same two walks: starting from standing, ramps and stopping, {walk_run:.1f} J per walk segment.",
        "turn_J_per_rad": (
            "walks of 2 x 2 m with a turn at the middle waypoint, energy beyond the straight walk: "
            + ", ".join(f"{math.degrees(a):.0f} deg {e:.1f} J" for a, e in turns)
            + f" -> {c_turn:.1f} J/rad (least squares through 0)."
        ),
        "turn_in_place_rad": f"simulation.walk.turn_in_place_rad: smaller heading changes are walked through.",
        "flight_speed_mps": f"ModelConfig.flight_speed_mps = {model.flight_speed_mps} m/s, the flight controller's cruise speed.",
        "hover_power_W": (
            f"flights of {FLY_SHORT_M} m ({e_fs:.1f} J, reference {t_fs:.2f} s) and {FLY_LONG_M} m ({e_fl:.1f} J, {t_fl:.2f} s) between"
            f" walks: P_f = dE/dt = {p_f:.1f} W (rotors and the hips holding the thrust; momentum theory at exact balance: {ideal:.1f} W)."
        ),
        "transition_time_s": f"mean duration of the legged->aerial ({up_s:.2f} s) and aerial->legged ({down_s:.2f} s) routines.",
        "transition_power_W": f"(E_up + E_down) / (t_up + t_down) with E_up = {up_J:.1f} J, E_down = {down_J:.1f} J: C_t = {c_t:.1f} J.",
        "takeoff_J": (
            f"a flight ending in the air: {e_air:.1f} J against P_f x {t_air:.2f} s: take-off (legged->aerial, lift-off) {takeoff:.1f} J"
            f" = C_t + {takeoff - c_t:.1f} J."
        ),
        "landing_J": f"take-off + landing of the two flights {both:.1f} J minus the take-off: landing (settle, descent, thrust ramp-off, aerial->legged) {landing:.1f} J = C_t + {landing - c_t:.1f} J.",
        "climb_J_per_m": (
            f"a flight up onto a {PLATFORM_Z_M} m platform: {e_climb:.1f} J against P_f x {t_climb:.2f} s + take-off + landing:"
            f" {climb:.1f} J per metre climbed (the rotor power depends on thrust alone, so climbing at cruise speed costs little beyond its time)."
        ),
        "flight_profile": (
            f"simulation.fly: accel {profile.accel_mps2} m/s^2, take-off and approach height {profile.takeoff_height_m} m;"
            f" corners at >= {profile.corner_min_frac} x v_f (the turning angle's slow-down) and at most sqrt({profile.lateral_accel_mps2:.4g} m/s^2 x the corner's fillet radius)"
            f" (half of g tan(max_tilt_rad), the acceleration the position loop is clipped to: CORNER_ACCEL_SHARE), heading turned at {profile.yaw_rate_radps} rad/s (sim.control_fly)."
        ),
        "source": "this calibration.",
    }
    return CalibrationReport(costs=costs, missions=tuple(missions), hover_ideal_power_W=ideal, explanation=explanation)


def _round(v):
    if isinstance(v, float):
        return float(f"{v:.6g}")
    if isinstance(v, dict):
        return {k: _round(x) for k, x in v.items()}
    return v


def write_cost_table(report: CalibrationReport, path: Union[str, Path]) -> Path:
    """Write the CostConfig keys (the power model included) as YAML; returns the path."""
    path = Path(path)
    # the flight profile is the controller's settings copied, which the simulation checks to 1e-9: not rounded
    values = {k: v if k == "flight_profile" else _round(v) for k, v in report.cost_values().items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    header = "# Planner energy costs calibrated on the tracking stack (mmplan costs calibrate).\n"
    return write_text_atomic(path, header + yaml.safe_dump(values, sort_keys=False, width=1000))


UNITS = {
    "mass_kg": "kg", "gravity_mps2": "m/s^2", "walk_speed_mps": "m/s", "walk_power_W": "W", "flight_speed_mps": "m/s",
    "hover_power_W": "W", "transition_time_s": "s", "transition_power_W": "W", "climb_J_per_m": "J/m", "takeoff_J": "J",
    "landing_J": "J", "walk_run_J": "J", "turn_J_per_rad": "J/rad", "turn_in_place_rad": "rad",
}


def format_report(report: CalibrationReport) -> str:
    """Human-readable account of every number."""
    c = report.costs
    lines = ["Cost calibration on the tracking stack", ""]
    for m in report.missions:
        lines.append(f"  mission {m.name:11s} {m.sim_time_s:6.2f} s simulated, segments " + ", ".join(f"{e:.1f} J" for e in m.energy_by_segment_J))
    lines.append("")
    for k in COST_KEYS:
        if k == "source":
            continue
        v = getattr(c, k)
        shown = f"{v:10.4g} {UNITS.get(k, '')}" if isinstance(v, float) else str(v.model_dump() if hasattr(v, "model_dump") else v)
        lines.append(f"{k:20s} = {shown}")
        if report.explanation.get(k):
            lines.append(f"    {report.explanation[k]}")
    lines += [
        "",
        f"C_w (cost of walking)   = {report.cost_of_walking_J_per_m:.3f} J/m",
        f"C_t (per transformation) = {report.transition_cost_J:.3f} J",
        f"P_f (flight)            = {c.hover_power_W:.1f} W",
        f"power model: {c.power_model.kind} (costs.power_model; written into the table)",
        f"source: {c.source}",
    ]
    return "\n".join(lines)


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def run_calibration(
    model: ModelConfig,
    out_path: Optional[Union[str, Path]] = None,
    power_model: Optional[PowerModelConfig] = None,
    simulation: Optional[SimulationConfig] = None,
    progress: Optional[Callable[[str], None]] = _stderr,
) -> CalibrationReport:
    """Calibrate, write the table (default ``mmplan/data/cost_table.yaml``) and return the report."""
    report = calibrate_costs(model, simulation, power_model, progress)
    write_cost_table(report, DEFAULT_TABLE if out_path is None else out_path)
    return report


if __name__ == "__main__":  # pragma: no cover - convenience for `python -m mmplan.costs.calibrate`
    print(format_report(run_calibration(ModelConfig())))
