"""Closed-loop tracking of a plan on the reduced-order model.

``track_path`` runs the state machine (walk / transform / fly / land) on the
ROM at the control rate and returns a :class:`TrajectoryRecord`;
``simulate_experiment`` is what ``mmplan simulate`` calls: it builds the ROM
for the experiment's world, tracks the plan's waypoints, checks the
acceptance quantities (goal error, friction pyramids, slip, body-obstacle
collisions, energy against the plan), writes the trajectory (``.npz``), a
JSON summary and the figures, and returns a :class:`SimulationReport`.

``sim`` never imports OMPL: the plan arrives as plain waypoints (see
``sim.state_machine.as_waypoints``) and a planned energy in J.

Friction check: at every control step, every foot with f_z above
``contact_force_N`` is a stance foot; its margin is
``min(μ f_z - |f_x|, μ f_z - |f_y|)`` with μ the model's dry (Coulomb)
coefficient mu_c -- the stricter of the two Stribeck coefficients: with the
regularised Stribeck law a foot's |f_t| reaches mu_c f_z only once it slides.
A violation is a margin below ``-cone_tolerance_N``.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from mmplan.config_model import ModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.errors import MmplanError, ModelError
from mmplan.modes import Mode
from mmplan.sim.energy_budget import budget_summary, energy_budget, explain
from mmplan.sim.frames import R_WB, Surface, obb_aabb_penetration_m
from mmplan.sim.rg import friction_cone_margin_N
from mmplan.sim.rom import ReducedOrderModel
from mmplan.sim.state_machine import PHASES, Phase, StateMachine, as_waypoints


SUPPORT_BAND_M = 0.03  # m, bottom band of the body box allowed to compress into a walkable top it stands on


@dataclass
class TrajectoryRecord:
    """Samples at ``record_rate_Hz`` (arrays, first axis = time)."""

    t_s: np.ndarray
    x: np.ndarray  # (K, 12) ROM state
    phase: np.ndarray  # (K,) index into PHASES
    mode: np.ndarray  # (K,) Mode.index
    base_W: np.ndarray  # (K, 3) base point (feet / landing-gear height)
    grf_N: np.ndarray  # (K, 4, 3)
    stance: np.ndarray  # (K, 4) f_z above the contact threshold
    cone_margin_N: np.ndarray  # (K, 4) nan for feet not in stance
    slip_mps: np.ndarray  # (K, 4) stance-foot speed over the ground (nan otherwise)
    thrust_N: np.ndarray  # (K, 4)
    joint_power_W: np.ndarray  # (K,)
    thrust_power_W: np.ndarray  # (K,)
    energy_J: np.ndarray  # (K,) cumulative: positive joint work + rotor energy
    rg_active: np.ndarray  # (K,) bool
    penetration_m: np.ndarray  # (K,) deepest body-box penetration into a world box
    gait_stance: np.ndarray  # (K, 4) the walking controller's stance flags (False outside walking)
    stats: dict = field(default_factory=dict)  # every-control-step checks (see track_path)

    def save_npz(self, path: Path) -> None:
        arrays = {k: v for k, v in asdict(self).items() if isinstance(v, np.ndarray)}
        arrays["phase_names"] = np.array([p.value for p in PHASES])
        np.savez_compressed(path, **arrays)


@dataclass
class SimulationReport:
    experiment: str
    reached: bool
    goal_error_m: float
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float  # simulated seconds per wall-clock second
    energy_J: float
    planned_energy_J: float
    energy_ratio: float  # simulated / planned
    energy_by_phase_J: dict
    energy_budget: Optional[dict]  # per segment: planned, controller-profile and simulated (sim.energy_budget); None without a cost model
    energy_explanation: str
    planned_breakdown_J: dict
    transitions_simulated: int
    transitions_planned: int
    phases: list  # phase sequence as run
    rg_enabled: bool
    friction: dict
    collision: dict
    tolerances: dict
    files: dict
    message: str = ""

    def to_dict(self) -> dict:
        return asdict(self)

    def write_json(self, path: Path) -> None:
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=2, default=float) + "\n")
        tmp.replace(path)


def surfaces_of_world(world) -> tuple[Surface, ...]:
    """ROM surfaces: the ground (the bounds' floor) and every walkable box top."""
    lo, hi = world.bounds.min, world.bounds.max
    out: list[Surface] = [(float(lo[2]), (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])))]
    for b in world.boxes:
        if b.walkable:
            c, s = np.asarray(b.center), np.asarray(b.size)
            out.append((float(c[2] + s[2] / 2), (float(c[0] - s[0] / 2), float(c[1] - s[1] / 2), float(c[0] + s[0] / 2), float(c[1] + s[1] / 2))))
    return tuple(out)


def boxes_of_world(world) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centers (n,3), half sizes (n,3), walkable (n,)) of the world's boxes."""
    if not world.boxes:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=bool)
    return (
        np.array([b.center for b in world.boxes], dtype=float),
        np.array([b.size for b in world.boxes], dtype=float) / 2.0,
        np.array([b.walkable for b in world.boxes], dtype=bool),
    )


def body_box(x: np.ndarray, base_W: np.ndarray, size_m: Sequence[float], com_offset_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(center, half sizes, R) of the mode's collision box (length along heading) at the simulated pose."""
    size = np.asarray(size_m, float)
    R = R_WB(x[3:6])
    center = np.asarray(x[0:3], float) + R @ np.array([0.0, 0.0, size[2] / 2.0 - com_offset_m])
    return center, size / 2.0, R


def build_rom(model_cfg: ModelConfig, sim_cfg: SimulationConfig, surfaces: Sequence[Surface]) -> ReducedOrderModel:
    if sim_cfg.friction_sign_velocity_mps is not None:
        ground = model_cfg.ground.model_copy(update={"sign_velocity_mps": sim_cfg.friction_sign_velocity_mps})
        model_cfg = model_cfg.model_copy(update={"ground": ground})
    return ReducedOrderModel(model_cfg, surfaces=surfaces)


def track_path(
    rom: ReducedOrderModel,
    sim_cfg: SimulationConfig,
    waypoints: Sequence[Any],
    boxes: tuple = (np.zeros((0, 3)), np.zeros((0, 3))),
    robot_boxes: Optional[dict] = None,
    progress: bool = False,
    max_time_s: Optional[float] = None,
) -> tuple[TrajectoryRecord, StateMachine]:
    """Run the closed loop from standing at the first waypoint until the goal (or the time budget).

    ``robot_boxes`` maps Mode -> (length, width, height) of the collision box
    (default: walk 0.60 x 0.40 x 0.45, fly 0.90 x 0.90 x 0.30, as RobotConfig).
    """
    dt = 1.0 / sim_cfg.control_rate_Hz
    n_sub = max(1, int(round(dt / rom.dt)))
    dt = n_sub * rom.dt
    wps = as_waypoints(waypoints)
    sm = StateMachine(rom, sim_cfg, rom.surfaces, wps, dt)
    robot_boxes = robot_boxes or {Mode.WALK: (0.60, 0.40, 0.45), Mode.FLY: (0.90, 0.90, 0.30)}
    t_budget = sim_cfg.max_time_s if max_time_s is None else max_time_s
    t_budget = min(t_budget, sim_cfg.time_scale_max * sm.nominal_duration_s() + 60.0)

    x, u = rom.standing_state(sm.h_stand)
    start = wps[0].position
    x[0], x[1] = start[0], start[1]
    x[2] = start[2] + sm.h_stand
    x[5] = wps[0].yaw
    sm.start(0.0, x, u[:12])
    mu = float(rom.cfg.ground.mu_c)
    thr = sim_cfg.contact_force_N
    rec_every = max(1, int(round(sim_cfg.control_rate_Hz / sim_cfg.record_rate_Hz)))
    box_c, box_h = boxes[0], boxes[1]
    box_walk = np.asarray(boxes[2], bool) if len(boxes) > 2 else np.zeros(len(box_c), dtype=bool)

    cols: dict[str, list] = {k: [] for k in ("t", "x", "phase", "mode", "base", "grf", "stance", "cone", "slip", "thrust", "pj", "pt", "E", "rg", "pen", "gst")}
    stats = {
        "walk_stance_samples": 0, "walk_violations": 0, "walk_min_margin_N": math.inf,
        "all_stance_samples": 0, "all_violations": 0, "all_min_margin_N": math.inf,
        "walk_max_slip_mps": 0.0, "walk_slip_samples": 0, "rg_active_steps": 0, "walk_steps": 0,
        "max_penetration_m": -math.inf, "max_penetration_obstacle_m": -math.inf, "max_penetration_walkable_m": -math.inf,
        "collision_steps": 0, "control_steps": 0,
        "gait_stance_samples": 0, "gait_violations": 0, "gait_min_margin_N": math.inf, "collision_phases": {},
    }
    energy = 0.0
    energy_phase = {p.value: 0.0 for p in PHASES}
    energy_segment = [0.0] * len(sm.segments)
    time_segment = [0.0] * len(sm.segments)
    airborne_segment = [0.0] * len(sm.segments)  # s in FLY and LAND (rotors on)
    phases_run: list[str] = []
    out = rom.outputs(x, u)
    feet_prev = out["foot_W"].copy()
    stance_prev = out["grf_N"][:, 2] > thr
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=round(t_budget, 1), unit="s", desc="simulated", leave=False)
    t = 0.0
    k = 0
    wall0 = time.perf_counter()
    try:
        while t < t_budget and not sm.done:
            so = sm.step(t, x, out)
            if not phases_run or phases_run[-1] != so.phase.value:
                phases_run.append(so.phase.value)
            u = so.u
            x, e = rom.advance_with_energy(x, u, n_sub)
            t += dt
            k += 1
            e_step = float(e[0] + e[2])
            energy += e_step
            energy_phase[so.phase.value] += e_step
            if so.phase is not Phase.DONE:
                energy_segment[so.segment] += e_step
                time_segment[so.segment] += dt
                if so.phase in (Phase.FLY, Phase.LAND):
                    airborne_segment[so.segment] += dt
            out = rom.outputs(x, u)
            grf = out["grf_N"]
            stance = grf[:, 2] > thr
            margin = friction_cone_margin_N(grf, mu)
            slip = np.linalg.norm((out["foot_W"][:, :2] - feet_prev[:, :2]) / dt, axis=1)
            both = stance & stance_prev
            feet_prev = out["foot_W"].copy()
            stance_prev = stance
            stats["control_steps"] += 1
            if stance.any():
                m = margin[stance]
                stats["all_stance_samples"] += int(stance.sum())
                stats["all_violations"] += int(np.sum(m < -sim_cfg.cone_tolerance_N))
                stats["all_min_margin_N"] = min(stats["all_min_margin_N"], float(m.min()))
                if so.phase is Phase.WALK and so.stance is not None and (stance & so.stance).any():
                    g = margin[stance & so.stance]
                    stats["gait_stance_samples"] += int(g.size)
                    stats["gait_violations"] += int(np.sum(g < -sim_cfg.cone_tolerance_N))
                    stats["gait_min_margin_N"] = min(stats["gait_min_margin_N"], float(g.min()))
                if so.phase is Phase.WALK:
                    stats["walk_stance_samples"] += int(stance.sum())
                    stats["walk_violations"] += int(np.sum(m < -sim_cfg.cone_tolerance_N))
                    stats["walk_min_margin_N"] = min(stats["walk_min_margin_N"], float(m.min()))
            if so.phase is Phase.WALK:
                stats["walk_steps"] += 1
                stats["rg_active_steps"] += int(so.rg_active)
                if both.any():
                    stats["walk_max_slip_mps"] = max(stats["walk_max_slip_mps"], float(slip[both].max()))
                    stats["walk_slip_samples"] += int(np.sum(slip[both] > sim_cfg.slip_speed_mps))
            mode = so.phase.mode if so.phase not in (Phase.TO_AIR, Phase.TO_GROUND) else Mode.FLY
            off = sm.com_offset_m(so.phase)
            base = sm.base_point(x, so.phase)
            if len(box_c):
                c, h, R = body_box(x, base, robot_boxes[mode], off)
                pen_all = obb_aabb_penetration_m(c, h, R, box_c, box_h)
                if box_walk.any():
                    # a walkable top is a support surface: the feet / skids at the bottom of the box
                    # compress into it (ground spring); only the box raised by SUPPORT_BAND_M counts
                    c2 = c + np.array([0.0, 0.0, SUPPORT_BAND_M / 2.0])
                    h2 = h - np.array([0.0, 0.0, SUPPORT_BAND_M / 2.0])
                    pen_all[box_walk] = obb_aabb_penetration_m(c2, h2, R, box_c[box_walk], box_h[box_walk])
                pen = float(np.max(pen_all))
                # a negative penetration is the clearance (separating-axis gap)
                if (~box_walk).any():
                    stats["max_penetration_obstacle_m"] = max(stats["max_penetration_obstacle_m"], float(np.max(pen_all[~box_walk])))
                if box_walk.any():
                    stats["max_penetration_walkable_m"] = max(stats["max_penetration_walkable_m"], float(np.max(pen_all[box_walk])))
            else:
                pen = -math.inf
            stats["max_penetration_m"] = max(stats["max_penetration_m"], pen)
            if pen > sim_cfg.collision_tolerance_m:
                stats["collision_steps"] += 1
                stats["collision_phases"][so.phase.value] = stats["collision_phases"].get(so.phase.value, 0) + 1
            if k % rec_every == 0 or sm.done:
                cols["t"].append(t)
                cols["x"].append(x.copy())
                cols["phase"].append(PHASES.index(so.phase))
                cols["mode"].append(so.phase.mode.index)
                cols["base"].append(base)
                cols["grf"].append(grf.copy())
                cols["stance"].append(stance.copy())
                cols["cone"].append(np.where(stance, margin, np.nan))
                cols["slip"].append(np.where(both, slip, np.nan))
                cols["thrust"].append(out["thrust_N"].copy())
                cols["pj"].append(out["joint_power_W"])
                cols["pt"].append(out["thrust_power_W"])
                cols["E"].append(energy)
                cols["rg"].append(so.rg_active)
                cols["pen"].append(pen)
                cols["gst"].append(so.stance.copy() if so.stance is not None else np.zeros(4, dtype=bool))
                if bar is not None:
                    bar.n = round(min(t, t_budget), 1)
                    bar.refresh()
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - wall0
    stats.update(
        wall_time_s=wall, sim_time_s=t, energy_J=energy, energy_by_phase_J=energy_phase, phases=phases_run, done=sm.done,
        energy_by_segment_J=energy_segment, time_by_segment_s=time_segment, airborne_by_segment_s=airborne_segment,
    )
    record = TrajectoryRecord(
        t_s=np.array(cols["t"]),
        x=np.array(cols["x"]).reshape(-1, 12),
        phase=np.array(cols["phase"], dtype=np.int64),
        mode=np.array(cols["mode"], dtype=np.int64),
        base_W=np.array(cols["base"]).reshape(-1, 3),
        grf_N=np.array(cols["grf"]).reshape(-1, 4, 3),
        stance=np.array(cols["stance"], dtype=bool).reshape(-1, 4),
        cone_margin_N=np.array(cols["cone"]).reshape(-1, 4),
        slip_mps=np.array(cols["slip"]).reshape(-1, 4),
        thrust_N=np.array(cols["thrust"]).reshape(-1, 4),
        joint_power_W=np.array(cols["pj"]),
        thrust_power_W=np.array(cols["pt"]),
        energy_J=np.array(cols["E"]),
        rg_active=np.array(cols["rg"], dtype=bool),
        penetration_m=np.array(cols["pen"]),
        gait_stance=np.array(cols["gst"], dtype=bool).reshape(-1, 4),
        stats=stats,
    )
    return record, sm


def _planned(plan_result) -> tuple[float, dict, int, Sequence[Any], dict]:
    """Planned energy (J), its breakdown, transitions, waypoints and cost model from a PlanResult-like object or dict."""
    if isinstance(plan_result, dict):
        wps = plan_result["waypoints"]
        energy = float(plan_result.get("energy_J", float("nan")))
        br = plan_result.get("energy_breakdown", {}) or {}
        return energy, dict(br), int(br.get("transitions", 0)), wps, dict(plan_result.get("cost_model") or {})
    wps = plan_result.waypoints
    energy = float(plan_result.energy_J)
    b = getattr(plan_result, "breakdown", None)
    br = {}
    trans = 0
    if b is not None:
        br = {"walk_J": float(b.walk_J), "fly_J": float(b.fly_J), "climb_J": float(b.climb_J), "transition_J": float(b.transition_J)}
        trans = int(b.transitions)
    return energy, br, trans, wps, dict(getattr(plan_result, "cost_model", {}) or {})


def simulate_experiment(experiment, plan_result, out_dir, progress: bool = True, rg_enabled: Optional[bool] = None, figures: bool = True) -> SimulationReport:
    """Track the plan on the ROM; write ``trajectory.npz``, ``summary.json`` and figures into ``out_dir``.

    ``experiment``: an :class:`mmplan.config.Experiment` (its ``world``,
    ``model``, ``simulation`` and ``robot`` sections are used);
    ``plan_result``: a PlanResult (or its JSON dict) with waypoints and ``energy_J``.
    ``rg_enabled`` overrides ``simulation.rg.enabled`` (for the ablation).
    """
    sim_cfg: SimulationConfig = getattr(experiment, "simulation", None) or SimulationConfig()
    if rg_enabled is not None:
        sim_cfg = sim_cfg.model_copy(update={"rg": sim_cfg.rg.model_copy(update={"enabled": bool(rg_enabled)})})
    model_cfg: ModelConfig = getattr(experiment, "model", None) or ModelConfig()
    planned_J, planned_br, planned_trans, waypoints, cost_model = _planned(plan_result)
    if not waypoints:
        raise MmplanError("simulate: the plan has no waypoints (no path was found); nothing to track")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    surfaces = surfaces_of_world(experiment.world)
    rom = build_rom(model_cfg, sim_cfg, surfaces)
    robot = getattr(experiment, "robot", None)
    robot_boxes = None
    if robot is not None:
        robot_boxes = {Mode.WALK: tuple(robot.walk.size), Mode.FLY: tuple(robot.fly.size)}
    try:
        record, sm = track_path(rom, sim_cfg, waypoints, boxes_of_world(experiment.world), robot_boxes, progress)
        message = "ok" if record.stats["done"] else f"time budget ({record.stats['sim_time_s']:.1f} s simulated) ran out before the goal"
    except ModelError as exc:
        raise ModelError(f"simulate {getattr(experiment, 'name', '')}: {exc}") from None
    st = record.stats
    goal = sm.goal_base_point()
    final_base = record.base_W[-1] if len(record.base_W) else np.full(3, np.nan)
    goal_err = float(np.linalg.norm(final_base - goal))
    reached = bool(st["done"] and goal_err <= 0.3)
    transitions = sum(1 for p in st["phases"] if p in (Phase.TO_AIR.value, Phase.TO_GROUND.value))
    files = {"trajectory": str(out_dir / "trajectory.npz"), "summary": str(out_dir / "summary.json")}
    record.save_npz(out_dir / "trajectory.npz")
    friction = {
        "mu": float(rom.cfg.ground.mu_c),
        "gait_stance_samples": st["gait_stance_samples"],
        "gait_violations": st["gait_violations"],
        "gait_min_margin_N": st["gait_min_margin_N"],
        "walk_stance_samples": st["walk_stance_samples"],
        "walk_violations": st["walk_violations"],
        "walk_min_margin_N": st["walk_min_margin_N"],
        "all_stance_samples": st["all_stance_samples"],
        "all_violations": st["all_violations"],
        "all_min_margin_N": st["all_min_margin_N"],
        "walk_max_slip_mps": st["walk_max_slip_mps"],
        "walk_slip_samples": st["walk_slip_samples"],
        "rg_active_fraction": (st["rg_active_steps"] / st["walk_steps"]) if st["walk_steps"] else 0.0,
    }
    budget = None
    explanation = ""
    if cost_model:
        segs = energy_budget(
            sm.segments, cost_model, sim_cfg, sm.com_offset_m(Phase.FLY), sm.thrust_off_s,
            st["energy_by_segment_J"], st["time_by_segment_s"], st["airborne_by_segment_s"], 1.0 / sim_cfg.control_rate_Hz,
        )
        budget = budget_summary(segs, sim_cfg.energy_band_frac)
        explanation = explain(budget, sim_cfg)
    if figures:
        from mmplan.sim.report import make_figures

        profile_J = budget["profile_J"] if budget is not None else float("nan")
        files.update(make_figures(record, as_waypoints(waypoints), boxes_of_world(experiment.world), out_dir, planned_J, profile_J))
    report = SimulationReport(
        experiment=str(getattr(experiment, "name", "")),
        reached=reached,
        goal_error_m=goal_err,
        sim_time_s=float(st["sim_time_s"]),
        wall_time_s=float(st["wall_time_s"]),
        real_time_factor=float(st["sim_time_s"] / st["wall_time_s"]) if st["wall_time_s"] > 0 else float("nan"),
        energy_J=float(st["energy_J"]),
        planned_energy_J=planned_J,
        energy_ratio=float(st["energy_J"] / planned_J) if planned_J and math.isfinite(planned_J) else float("nan"),
        energy_by_phase_J=st["energy_by_phase_J"],
        energy_budget=budget,
        energy_explanation=explanation,
        planned_breakdown_J=planned_br,
        transitions_simulated=transitions,
        transitions_planned=planned_trans,
        phases=st["phases"],
        rg_enabled=sim_cfg.rg.enabled,
        friction=friction,
        collision={
            "max_penetration_m": st["max_penetration_m"], "collision_steps": st["collision_steps"], "by_phase": st["collision_phases"],
            "tolerance_m": sim_cfg.collision_tolerance_m,
            # split: obstacles (inflated by robot.safety_margin_m when planning) and walkable boxes (not inflated:
            # the robot lands on them; their support band excluded)
            "min_clearance_obstacle_m": -st["max_penetration_obstacle_m"], "min_clearance_walkable_m": -st["max_penetration_walkable_m"],
        },
        tolerances={
            "cone_N": sim_cfg.cone_tolerance_N, "contact_force_N": sim_cfg.contact_force_N, "slip_mps": sim_cfg.slip_speed_mps,
            "goal_m": 0.3, "energy_band_frac": sim_cfg.energy_band_frac,
        },
        files=files,
        message=message,
    )
    report.write_json(out_dir / "summary.json")
    return report
