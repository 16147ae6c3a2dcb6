"""Where the simulated energy goes against the planner's estimate, segment by segment.

The planned energy of each segment is the planner's own (``costs.energy.segment_breakdowns``
with the plan's cost model).  With the calibrated table the planner prices a flight along the
flight controller's own reference (``costs.flight_profile``), and the *profile* below is the
plan itself.  With the paper's model (no ``flight_profile``) the planner prices a flight as if
the robot cruised every metre at v_f (``P_f·d/v_f + c_z·Δz⁺``), which the tracking controller
cannot do: it climbs
``fly.takeoff_height_m`` vertically before the first fly edge, ramps its
speed at ``fly.accel_mps2``, slows at corners, flies to a point
``takeoff_height_m`` above the landing waypoint, descends at
``fly.descent_speed_mps`` and ramps the thrust off after touchdown.  Every
one of those seconds is spent at about hover power.

``controller_flight_time_s`` runs the flight controller's own reference
(``PolylineReference`` over ``fly_path_points``) to the end and adds the
descent and the thrust ramp: the duration a perfectly tracking controller
would need.  ``energy_budget`` then lists, for each segment of the plan, the
planned energy, the *profile* energy (the plan with each flight's time
replaced by the controller's), and the simulated energy and time, so that

    simulated / planned = (profile / planned) · (simulated / profile)

splits into the controller's flight profile (first factor, known before the
run) and tracking and rotor-power effects (second factor: tracking lag,
settling before the descent, thrust above hover while accelerating).

Inputs are plain data: the plan's ``cost_model`` dict (``PlanResult.cost_model``
or the ``cost_model`` key of plan.json) and the state machine's segments.
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np

from mmplan.config import CostConfig
from mmplan.config_sim import SimulationConfig
from mmplan.costs.energy import EnergyModel, segment_breakdowns
from mmplan.errors import ConfigError
from mmplan.modes import Mode
from mmplan.sim.control_fly import PolylineReference, corner_lateral_accel_mps2, fly_path_points
from mmplan.sim.state_machine import Segment

COST_KEYS = ("walk_J_per_m", "hover_power_W", "flight_speed_mps")


@dataclass(frozen=True)
class SegmentEnergy:
    mode: str
    length_m: float
    transitions: int  # walk<->fly changes charged to this segment (a flight owns its take-off and landing)
    planned_J: float  # the planner's cost model
    planned_s: float  # d/v (fly: d/v_f), without the transformations
    profile_J: float  # planned, with a flight's time replaced by the controller's profile
    profile_s: float  # fly: the controller's reference duration incl. descent and thrust ramp; walk: planned_s
    simulated_J: float
    simulated_s: float  # incl. the transformations of a flight
    simulated_airborne_s: float  # fly: rotors on (FLY and LAND phases); walk: 0


def _costs(cost_model: dict) -> dict:
    missing = [k for k in COST_KEYS if k not in cost_model]
    if missing:
        raise ConfigError(f"plan cost_model: missing {', '.join(missing)} (needs {', '.join(COST_KEYS)})")
    return {k: float(cost_model[k]) for k in COST_KEYS}


def controller_flight_time_s(segment: Segment, com_offset_m: float, cfg: SimulationConfig, speed_mps: float, settle_s: float, dt_s: float, gravity_mps2: float) -> float:
    """Seconds a perfectly tracking flight controller cruising at ``speed_mps`` needs for ``segment`` (take-off to thrust off)."""
    lands = segment.end_mode is Mode.WALK
    fc = cfg.fly
    start_com = np.asarray(segment.points[0], float) + np.array([0.0, 0.0, com_offset_m])
    pts = fly_path_points(start_com, segment.points[1:], com_offset_m, fc.takeoff_height_m, fc.takeoff_height_m if lands else None)
    ref = PolylineReference(pts, speed_mps, fc.accel_mps2, corner_lateral_accel_mps2(fc, gravity_mps2))
    steps = 0
    while not ref.done:
        ref.advance(dt_s)
        steps += 1
    t = steps * dt_s
    if lands:
        t += fc.takeoff_height_m / fc.descent_speed_mps + settle_s
    return t


def _plan_path(segments: Sequence[Segment]) -> tuple[np.ndarray, np.ndarray]:
    """The waypoints (positions, mode indices) the segments were cut from: a flight takes off from its
    first point when that is not the path's start in the air, flies through its interior points and
    ends in its end mode."""
    pos: list[np.ndarray] = []
    modes: list[int] = []
    for k, seg in enumerate(segments):
        pts = [np.asarray(p, float) for p in seg.points]
        if seg.mode is Mode.WALK:
            seg_modes = [Mode.WALK.index] * len(pts)
        else:
            seg_modes = [Mode.WALK.index] + [Mode.FLY.index] * (len(pts) - 2) + [seg.end_mode.index]
        if k > 0:  # the first point is the previous segment's last
            pts, seg_modes = pts[1:], seg_modes[1:]
        pos.extend(pts)
        modes.extend(seg_modes)
    return np.array(pos).reshape(-1, 3), np.array(modes, dtype=int)


def _plan_costs(cost_model: dict) -> CostConfig:
    try:
        return CostConfig(**{k: v for k, v in cost_model.items() if k in CostConfig.model_fields})
    except ValueError as exc:
        raise ConfigError(f"plan cost_model: not a valid costs section ({str(exc).splitlines()[0]})") from None


def energy_budget(
    segments: Sequence[Segment],
    cost_model: dict,
    cfg: SimulationConfig,
    walk_speed_mps: float,
    flight_speed_mps: float,
    com_offset_fly_m: float,
    settle_s: float,
    simulated_J: Sequence[float],
    simulated_s: Sequence[float],
    airborne_s: Sequence[float],
    dt_s: float,
    walk_regions: tuple = (),
) -> list[SegmentEnergy]:
    """Per-segment planned, profile and simulated energy (see the module doc).

    The planned energy of a segment is the planner's own (``costs.energy.segment_breakdowns`` with the
    plan's cost model).  ``walk_speed_mps`` / ``flight_speed_mps``: the controllers' commanded speeds
    (``model.gait.speed_mps``, ``model.flight_speed_mps``).  ``walk_regions``: the world's friction
    regions (``mmplan.world.walk_regions``), so walking is priced per surface as the planner does."""
    c = _costs(cost_model)
    costs = _plan_costs(cost_model)
    pos, modes = _plan_path(segments)
    planned = segment_breakdowns(dataclasses.replace(EnergyModel.from_config(costs), walk_regions=tuple(walk_regions)), pos, modes)
    out = []
    for k, seg in enumerate(segments):
        pts = [np.asarray(p, float) for p in seg.points]
        length = float(sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:])))
        e_sim = float(simulated_J[k]) if k < len(simulated_J) else 0.0
        t_sim = float(simulated_s[k]) if k < len(simulated_s) else 0.0
        t_air = float(airborne_s[k]) if k < len(airborne_s) else 0.0
        e_plan = planned[k].total_J
        if seg.mode is Mode.WALK:
            t_plan = length / float(cost_model.get("walk_speed_mps", walk_speed_mps))
            out.append(SegmentEnergy(seg.mode.value, length, 0, e_plan, t_plan, e_plan, t_plan, e_sim, t_sim, 0.0))
            continue
        n_tr = planned[k].transitions
        t_plan = planned[k].fly_s
        if costs.flight_profile is not None:  # the plan already prices the controller's reference
            e_prof, t_prof = e_plan, t_plan
        else:
            t_prof = controller_flight_time_s(seg, com_offset_fly_m, cfg, flight_speed_mps, settle_s, dt_s, costs.gravity_mps2)
            e_prof = e_plan + c["hover_power_W"] * (t_prof - t_plan)
        out.append(SegmentEnergy(seg.mode.value, length, n_tr, e_plan, t_plan, e_prof, t_prof, e_sim, t_sim, t_air))
    return out


def budget_summary(budget: Sequence[SegmentEnergy], band_frac: float) -> dict:
    """Totals, ratios and the band check of the simulated energy against the profile estimate."""
    planned = sum(s.planned_J for s in budget)
    profile = sum(s.profile_J for s in budget)
    simulated = sum(s.simulated_J for s in budget)
    fly = [s for s in budget if s.mode == Mode.FLY.value]
    walk = [s for s in budget if s.mode == Mode.WALK.value]
    walk_m = sum(s.length_m for s in walk)
    ratio = simulated / profile if profile > 0 else float("nan")
    return {
        "planned_J": planned,
        "profile_J": profile,
        "simulated_J": simulated,
        "profile_over_planned": profile / planned if planned > 0 else float("nan"),
        "simulated_over_profile": ratio,
        "band_frac": band_frac,
        "within_band": bool(abs(ratio - 1.0) <= band_frac),
        # the same band as a range of simulated / planned (known before the run)
        "band_simulated_over_planned": [(1.0 - band_frac) * profile / planned, (1.0 + band_frac) * profile / planned] if planned > 0 else [float("nan")] * 2,
        "simulated_over_planned": simulated / planned if planned > 0 else float("nan"),
        "flight_s": {"planned": sum(s.planned_s for s in fly), "profile": sum(s.profile_s for s in fly), "simulated": sum(s.simulated_airborne_s for s in fly)},
        "walk_J_per_m": {
            "planned": (sum(s.planned_J for s in walk) / walk_m) if walk_m > 0 else float("nan"),
            "simulated": (sum(s.simulated_J for s in walk) / walk_m) if walk_m > 0 else float("nan"),
        },
        "segments": [asdict(s) for s in budget],
    }


def explain(summary: dict, cfg: SimulationConfig) -> str:
    """One paragraph: why the simulated energy differs from the plan."""
    f, w, fc = summary["flight_s"], summary["walk_J_per_m"], cfg.fly
    return (
        f"The planner prices {f['planned']:.1f} s of flight"
        f"{' along the flight controller' + chr(39) + 's reference' if summary['profile_over_planned'] == 1.0 else ' as cruise at v_f'}."
        f" The flight controller's own profile (vertical take-off {fc.takeoff_height_m:g} m, speed ramps at {fc.accel_mps2:g} m/s^2, corner slow-downs,"
        f" approach {fc.takeoff_height_m:g} m above the landing point, descent at {fc.descent_speed_mps:g} m/s, thrust ramp-off)"
        f" needs {f['profile']:.1f} s, all near hover power: profile/planned = {summary['profile_over_planned']:.3f}."
        f" The simulated robot had its rotors on for {f['simulated']:.1f} s (tracking lag, settling before the descent, thrust"
        f" above hover while accelerating; the transformations run without rotors): simulated/profile ="
        f" {summary['simulated_over_profile']:.3f}, {'within' if summary['within_band'] else 'OUTSIDE'} the stated band of"
        f" +-{100 * summary['band_frac']:.0f}%. Walking cost {w['simulated']:.2f} J/m simulated against {w['planned']:.2f} J/m"
        f" planned (walking, its starts, stops and turns in place as the cost model prices them)."
    )
