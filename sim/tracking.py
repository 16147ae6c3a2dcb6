"""Closed-loop tracking of a plan on the reduced-order model.

``track_path`` runs the state machine (walk / transform / fly / land) on the
ROM at the control rate -- compiled, in blocks of control periods
(``StateMachine.advance``), or one period at a time through the reference
Python path -- and returns a :class:`TrajectoryRecord` with the checks
(:class:`TrackingStats`), accumulated over blocks;
``simulate_experiment`` is what ``mmplan simulate`` calls: it builds the ROM
for the experiment's world, tracks the plan's waypoints, checks the
acceptance quantities (goal error, friction pyramids, slip, body-obstacle
collisions, energy against the plan), writes the trajectory (``.npz``), a
JSON summary and the figures, and returns a :class:`SimulationReport`.

Energy: every period's five energy columns (``sim.rom_params.E``) are summed;
``energy_J``, the ratio to the plan, the phases and the budget integrate the
columns of the experiment's ``costs.power_model.kind``, and
``energy_by_power_model`` reports the same run under both kinds.

``sim`` never imports OMPL: the plan arrives as a :class:`PlannedPath`
(waypoints, the planner's energy and cost model), made from a ``PlanResult``.

Friction check: at every control step, every foot with f_z above
``contact_force_N`` is a stance foot; its margin is
``min(μ f_z - |f_x|, μ f_z - |f_y|, f_z)`` (``sim.rg.pyramid_faces``) with μ the model's dry (Coulomb)
coefficient mu_c -- the stricter of the two Stribeck coefficients: with the
regularised Stribeck law a foot's |f_t| reaches mu_c f_z only once it slides.
A violation is a margin below ``-cone_tolerance_N``.
"""

from __future__ import annotations

import io
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from mmplan.config import Experiment
from mmplan.config_model import GroundConfig, ModelConfig
from mmplan.config_power import PowerModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.errors import MmplanError, ModelError
from mmplan.fileio import write_bytes_atomic, write_json_atomic
from mmplan.modes import Mode
from mmplan.result import PlanResult
from mmplan.sim.energy_budget import budget_summary, energy_budget, explain
from mmplan.sim.frames import R_WB_batch, Surface, obb_aabb_penetration_batch_m
from mmplan.sim.rg import friction_cone_margin_N
from mmplan.sim.rom import ReducedOrderModel
from mmplan.sim.rom_params import E, X, energy_columns, ground_point_xy
from mmplan.sim.state_machine import PHASES, Block, Phase, SimWaypoint, StateMachine, checked_waypoints
from mmplan.world import friction_regions, walk_regions


PROGRESS_EVERY_S = 5.0  # s of wall time between progress lines when stderr is not a terminal
SUPPORT_BAND_M = 0.03  # m, bottom band of the body box allowed to compress into a walkable top it stands on


@dataclass
class TrajectoryRecord:
    """Samples at ``record_rate_Hz`` (arrays, first axis = time)."""

    t_s: np.ndarray
    x: np.ndarray  # (K, 12) ROM body state (q_d, qdot_d)
    phase: np.ndarray  # (K,) index into PHASES
    mode: np.ndarray  # (K,) Mode.index
    base_W: np.ndarray  # (K, 3) base point (feet / landing-gear height)
    grf_N: np.ndarray  # (K, 4, 3)
    stance: np.ndarray  # (K, 4) f_z above the contact threshold
    cone_margin_N: np.ndarray  # (K, 4) nan for feet not in stance
    slip_mps: np.ndarray  # (K, 4) stance-foot speed over the ground (nan otherwise)
    thrust_N: np.ndarray  # (K, 4)
    joint_power_W: np.ndarray  # (K,) joint power of the power model's kind (SimulationReport.power_model)
    thrust_power_W: np.ndarray  # (K,) rotor power of that kind
    energy_J: np.ndarray  # (K,) cumulative: joint + rotor energy of that kind
    rg_active: np.ndarray  # (K,) bool
    penetration_m: np.ndarray  # (K,) deepest body-box penetration into a world box
    gait_stance: np.ndarray  # (K, 4) the walking controller's stance flags (False outside walking)
    stats: Optional["TrackingStats"] = None  # every-control-step checks (see track_path)

    def save_npz(self, path: Path) -> None:
        arrays = {k: v for k, v in asdict(self).items() if isinstance(v, np.ndarray)}
        arrays["phase_names"] = np.array([p.value for p in PHASES])
        buf = io.BytesIO()
        np.savez_compressed(buf, **arrays)
        write_bytes_atomic(path, buf.getvalue())


@dataclass
class SimulationReport:
    experiment: str
    reached: bool
    goal_error_m: float
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float  # simulated seconds per wall-clock second
    cpu_time_s: float  # CPU time of the loop: what wall_time_s is on an otherwise idle machine
    energy_J: float  # under the power model `power_model` (costs.power_model.kind)
    planned_energy_J: float
    energy_ratio: float  # simulated / planned, energy_J of the kind `power_model`
    power_model: str  # the kind energy_J, energy_ratio, the phases and the budget integrate
    energy_by_power_model: dict  # the same run's energy under both kinds, split into joints and rotors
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
        write_json_atomic(path, self.to_dict())


def surfaces_of_world(world) -> tuple[Surface, ...]:
    """ROM surfaces: the ground (the bounds' floor), its friction patches and every walkable box
    top, in the order of ``mmplan.world.friction_regions`` (so ``friction_of_world`` pairs with it)."""
    return tuple((r.z_m, (*r.xy_min, *r.xy_max)) for r in friction_regions(world, 1.0, 1.0))


def friction_of_world(world, ground: GroundConfig) -> tuple[tuple[float, float], ...]:
    """(mu_s, mu_c) of each of ``surfaces_of_world``; the model's ``ground`` where the world gives none."""
    return tuple((r.static, r.kinetic) for r in friction_regions(world, ground.mu_s, ground.mu_c))


def boxes_of_world(world) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centers (n,3), half sizes (n,3), walkable (n,)) of the world's boxes."""
    if not world.boxes:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=bool)
    return (
        np.array([b.center for b in world.boxes], dtype=float),
        np.array([b.size for b in world.boxes], dtype=float) / 2.0,
        np.array([b.walkable for b in world.boxes], dtype=bool),
    )


def build_rom(
    model_cfg: ModelConfig,
    sim_cfg: SimulationConfig,
    surfaces: Sequence[Surface],
    power_model: Optional[PowerModelConfig] = None,
    friction: Optional[Sequence[tuple[float, float]]] = None,
) -> ReducedOrderModel:
    """The simulation's ROM; ``power_model`` (the experiment's ``costs.power_model``) picks the energy
    columns, ``friction`` gives each surface's (mu_s, mu_c) (None: the model's on all)."""
    if sim_cfg.friction_sign_velocity_mps is not None:
        ground = model_cfg.ground.model_copy(update={"sign_velocity_mps": sim_cfg.friction_sign_velocity_mps})
        model_cfg = model_cfg.model_copy(update={"ground": ground})
    return ReducedOrderModel(model_cfg, surfaces=surfaces, power_model=power_model, friction=friction)


def _ground_mu_c(rom: ReducedOrderModel) -> float:
    """mu_c of the first surface (the ground) of the ROM."""
    return float(rom.friction[0][1]) if rom.friction else float(rom.cfg.ground.mu_c)


def energy_by_power_model(columns_J: np.ndarray) -> dict:
    """A run's energy under both power-model kinds, split into joints and rotors, from its column totals (E)."""
    out = {}
    for kind in ("mechanical", "electrical"):
        j, r = energy_columns(kind)
        out[f"{kind}_J"] = float(columns_J[j] + columns_J[r])
        out[kind] = {"joints_J": float(columns_J[j]), "rotors_J": float(columns_J[r])}
    return out


@dataclass
class TrackingStats:
    """Every-control-step checks of a run (counts are stance-foot samples or control steps)."""

    walk_stance_samples: int = 0  # feet with f_z above contact_force_N while walking
    walk_violations: int = 0
    walk_min_margin_N: float = math.inf
    all_stance_samples: int = 0  # the same in every phase
    all_violations: int = 0
    all_min_margin_N: float = math.inf
    gait_stance_samples: int = 0  # walking, and in stance by the gait (touchdown / lift-off excluded)
    gait_violations: int = 0
    gait_min_margin_N: float = math.inf
    walk_max_slip_mps: float = 0.0
    walk_slip_samples: int = 0  # stance-foot samples slipping faster than slip_speed_mps
    rg_active_steps: int = 0
    walk_steps: int = 0
    max_penetration_m: float = -math.inf
    max_penetration_obstacle_m: float = -math.inf
    max_penetration_walkable_m: float = -math.inf
    collision_steps: int = 0
    collision_phases: dict = field(default_factory=dict)  # phase name -> collision steps
    control_steps: int = 0
    wall_time_s: float = 0.0
    cpu_time_s: float = 0.0  # process CPU time of the loop (the wall time when nothing else shares the cores)
    sim_time_s: float = 0.0
    energy_J: float = 0.0
    energy_columns_J: np.ndarray = field(default_factory=lambda: np.zeros(E.size))  # run totals of every column of E
    energy_by_phase_J: dict = field(default_factory=lambda: {p.value: 0.0 for p in PHASES})
    phases: list = field(default_factory=list)  # phase sequence as run
    done: bool = False
    energy_by_segment_J: list = field(default_factory=list)
    time_by_segment_s: list = field(default_factory=list)
    airborne_by_segment_s: list = field(default_factory=list)  # s in FLY and LAND (rotors on)


@dataclass
class _Columns:
    """The recorded samples, appended block by block."""

    t: list = field(default_factory=list)
    x: list = field(default_factory=list)
    phase: list = field(default_factory=list)
    mode: list = field(default_factory=list)
    base: list = field(default_factory=list)
    grf: list = field(default_factory=list)
    stance: list = field(default_factory=list)
    cone: list = field(default_factory=list)
    slip: list = field(default_factory=list)
    thrust: list = field(default_factory=list)
    pj: list = field(default_factory=list)
    pt: list = field(default_factory=list)
    energy: list = field(default_factory=list)
    rg: list = field(default_factory=list)
    pen: list = field(default_factory=list)
    gait_stance: list = field(default_factory=list)

    def cat(self, name: str, tail: tuple = (), dtype=float) -> np.ndarray:
        parts = getattr(self, name)
        return np.concatenate(parts).astype(dtype) if parts else np.zeros((0, *tail), dtype=dtype)


class _Progress:
    """tqdm bar on a terminal; otherwise a line on stderr every ``every_s`` of wall time."""

    def __init__(self, total_s: float):
        self.total_s, self.every_s = total_s, PROGRESS_EVERY_S
        self.bar = None
        self.wall0 = self.last = time.perf_counter()
        if sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=round(total_s, 1), unit="s", desc="simulated", leave=False)

    def update(self, t_s: float) -> None:
        if self.bar is not None:
            self.bar.n = round(min(t_s, self.total_s), 1)
            self.bar.refresh()
            return
        now = time.perf_counter()
        if now - self.last >= self.every_s:
            self.last = now
            print(f"simulated {t_s:.1f} s of at most {self.total_s:.1f} s ({now - self.wall0:.0f} s wall)", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _time_grid(t_s: float, dt_s: float, t_budget_s: float, n_max: int) -> list[float]:
    """Start times of the next control periods (at most ``n_max``, all before the budget), by
    repeated addition -- the clock of a loop doing ``t += dt``."""
    out = [t_s]
    while len(out) < n_max and out[-1] + dt_s < t_budget_s:
        out.append(out[-1] + dt_s)
    return out


def track_path(
    rom: ReducedOrderModel,
    sim_cfg: SimulationConfig,
    waypoints: Sequence[SimWaypoint],
    boxes: tuple = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=bool)),
    robot_boxes: Optional[dict] = None,
    progress: bool = False,
    max_time_s: Optional[float] = None,
    compiled: bool = True,
) -> tuple[TrajectoryRecord, StateMachine]:
    """Run the closed loop from standing at the first waypoint until the goal (or the time budget).

    ``robot_boxes`` maps Mode -> (length, width, height) of the collision box
    (default: walk 0.60 x 0.40 x 0.45, fly 0.90 x 0.90 x 0.30, as RobotConfig).
    ``compiled``: controllers and model as generated C, in blocks of control periods where the
    phase allows (``StateMachine.advance``); False: the reference Python loop, one period at a
    time (``StateMachine.step`` and ``rom.advance``), kept as a cross-check.  The checks are
    computed on the same per-period samples either way, in blocks.
    """
    from mmplan.sim.control_compiled import BLOCK, sample_of, unpack_sample

    dt = 1.0 / sim_cfg.control_rate_Hz
    n_sub = max(1, int(round(dt / rom.dt)))
    dt = n_sub * rom.dt
    wps = checked_waypoints(waypoints)
    sm = StateMachine(rom, sim_cfg, rom.surfaces, wps, dt, compiled=compiled)
    robot_boxes = robot_boxes or {Mode.WALK: (0.60, 0.40, 0.45), Mode.FLY: (0.90, 0.90, 0.30)}
    t_budget = sim_cfg.max_time_s if max_time_s is None else max_time_s
    t_budget = min(t_budget, sim_cfg.time_scale_max * sm.nominal_duration_s() + 60.0)

    x, u = rom.standing_state(sm.h_stand)
    start = wps[0].position
    x[0], x[1] = start[0], start[1]
    x[2] = start[2] + sm.h_stand
    x[5] = wps[0].yaw
    sm.start(0.0, x, u[:12])
    rec_every = max(1, int(round(sim_cfg.control_rate_Hz / sim_cfg.record_rate_Hz)))
    checker = _Checker(rom, sim_cfg, sm, boxes, robot_boxes, dt, rec_every, rom.outputs(x, u), x)
    out = rom.outputs(x, u)
    bar = _Progress(t_budget) if progress else None
    t = 0.0
    pending: list[tuple[Block, np.ndarray]] = []
    n_pending = 0
    wall0, cpu0 = time.perf_counter(), time.process_time()
    try:
        while t < t_budget and not sm.done:
            times = _time_grid(t, dt, t_budget, sm.block_length)
            if compiled:
                blk = sm.advance(times, x, out)
            else:
                so = sm.step(t, x, out)
                x_next, e = rom.advance_with_energy(x, so.u, n_sub)
                stance = so.stance if so.stance is not None else np.zeros(4, dtype=bool)
                blk = Block(so.phase, so.segment, so.u[None], x_next[None], e[None], sample_of(rom.outputs(x_next, so.u))[None],
                            np.array([so.target]), np.array([so.rg_active]), stance[None].copy())
            if not np.all(np.isfinite(blk.x_next)) or np.any(np.abs(blk.x_next[:, 4]) >= rom.pitch_limit_rad):
                k = int(np.argmax(~np.all(np.isfinite(blk.x_next), axis=1) | (np.abs(blk.x_next[:, 4]) >= rom.pitch_limit_rad)))
                rom.check_state(blk.x_next[k], times[k] + dt)
            pending.append((blk, np.asarray(times[: blk.n]) + dt))
            n_pending += blk.n
            x = blk.x_next[-1].copy()
            t = times[blk.n - 1] + dt
            out = unpack_sample(blk.sample[-1])
            if n_pending >= BLOCK or sm.done or not t < t_budget:
                checker.add(pending, sm.done)
                pending, n_pending = [], 0
                if bar is not None:
                    bar.update(t)
    finally:
        if bar is not None:
            bar.close()
    if pending:
        checker.add(pending, sm.done)
    stats = checker.stats
    stats.wall_time_s, stats.cpu_time_s = time.perf_counter() - wall0, time.process_time() - cpu0
    stats.sim_time_s, stats.done = t, sm.done
    c = checker.cols
    record = TrajectoryRecord(
        t_s=c.cat("t"),
        x=c.cat("x", (12,)),
        phase=c.cat("phase", dtype=np.int64),
        mode=c.cat("mode", dtype=np.int64),
        base_W=c.cat("base", (3,)),
        grf_N=c.cat("grf", (4, 3)),
        stance=c.cat("stance", (4,), bool),
        cone_margin_N=c.cat("cone", (4,)),
        slip_mps=c.cat("slip", (4,)),
        thrust_N=c.cat("thrust", (4,)),
        joint_power_W=c.cat("pj"),
        thrust_power_W=c.cat("pt"),
        energy_J=c.cat("energy"),
        rg_active=c.cat("rg", dtype=bool),
        penetration_m=c.cat("pen"),
        gait_stance=c.cat("gait_stance", (4,), bool),
        stats=stats,
    )
    return record, sm


class _Checker:
    """Accumulates the every-period checks and the record from blocks of periods (vectorised)."""

    def __init__(self, rom, sim_cfg: SimulationConfig, sm: StateMachine, boxes: tuple, robot_boxes: dict, dt: float, rec_every: int, out0: dict, x0: np.ndarray):
        self.cfg, self.sm, self.dt, self.rec_every, self.rom = sim_cfg, sm, dt, rec_every, rom
        self.box_c, self.box_h = np.asarray(boxes[0], float).reshape(-1, 3), np.asarray(boxes[1], float).reshape(-1, 3)
        self.box_walk = np.asarray(boxes[2], bool) if len(boxes) > 2 else np.zeros(len(self.box_c), dtype=bool)
        self.robot_boxes = robot_boxes
        self.stats = TrackingStats(
            energy_by_segment_J=[0.0] * len(sm.segments), time_by_segment_s=[0.0] * len(sm.segments),
            airborne_by_segment_s=[0.0] * len(sm.segments),
        )
        self.cols = _Columns()
        self.ground_prev = ground_point_xy(out0["foot_W"], x0)
        self.stance_prev = out0["grf_N"][:, 2] > sim_cfg.contact_force_N
        self.k = 0  # control periods so far

    def add(self, pending: list, done: bool) -> None:
        cfg, st, tol = self.cfg, self.stats, self.cfg.cone_tolerance_N
        from mmplan.sim.control_compiled import unpack_sample

        blocks = [b for b, _ in pending]
        K = sum(b.n for b in blocks)
        t = np.concatenate([ts for _, ts in pending])
        x = np.concatenate([b.x_next for b in blocks])
        smp = unpack_sample(np.concatenate([b.sample for b in blocks]))
        e = np.concatenate([b.energy_J for b in blocks])
        phase_idx = np.concatenate([np.full(b.n, PHASES.index(b.phase)) for b in blocks])
        gait_stance = np.concatenate([b.stance for b in blocks])
        rg = np.concatenate([b.rg_active for b in blocks])
        walking = phase_idx == PHASES.index(Phase.WALK)
        for b in blocks:
            if not st.phases or st.phases[-1] != b.phase.value:
                st.phases.append(b.phase.value)
        # energy
        e_step = self.rom.total_energy_J(e)
        st.energy_columns_J = st.energy_columns_J + e.sum(axis=0)
        cum = np.cumsum(np.concatenate([[st.energy_J], e_step]))[1:]
        st.energy_J = float(cum[-1])
        i0 = 0
        for b in blocks:
            eb = float(np.sum(e_step[i0 : i0 + b.n]))
            st.energy_by_phase_J[b.phase.value] += eb
            if b.phase is not Phase.DONE:
                st.energy_by_segment_J[b.segment] += eb
                st.time_by_segment_s[b.segment] += b.n * self.dt
                if b.phase in (Phase.FLY, Phase.LAND):
                    st.airborne_by_segment_s[b.segment] += b.n * self.dt
            i0 += b.n
        # friction and slip
        grf, feet = smp["grf_N"], smp["foot_W"]
        stance = grf[:, :, 2] > cfg.contact_force_N
        margin = friction_cone_margin_N(grf, self.rom.friction_under(feet)[1])  # each foot's surface's mu_c
        ground = ground_point_xy(feet, x)  # slip: the speed of each foot's point on the ground
        ground_prev = np.concatenate([self.ground_prev[None], ground[:-1]])
        stance_prev = np.concatenate([self.stance_prev[None], stance[:-1]])
        slip = np.linalg.norm((ground - ground_prev) / self.dt, axis=2)
        both = stance & stance_prev
        self.ground_prev, self.stance_prev = ground[-1].copy(), stance[-1].copy()
        st.control_steps += K

        def count(mask: np.ndarray, n_attr: str, v_attr: str, m_attr: str) -> None:
            if mask.any():
                m = margin[mask]
                setattr(st, n_attr, getattr(st, n_attr) + int(m.size))
                setattr(st, v_attr, getattr(st, v_attr) + int(np.sum(m < -tol)))
                setattr(st, m_attr, min(getattr(st, m_attr), float(m.min())))

        count(stance, "all_stance_samples", "all_violations", "all_min_margin_N")
        count(stance & gait_stance & walking[:, None], "gait_stance_samples", "gait_violations", "gait_min_margin_N")
        count(stance & walking[:, None], "walk_stance_samples", "walk_violations", "walk_min_margin_N")
        st.walk_steps += int(walking.sum())
        st.rg_active_steps += int(np.sum(rg & walking))
        wb = both & walking[:, None]
        if wb.any():
            st.walk_max_slip_mps = max(st.walk_max_slip_mps, float(slip[wb].max()))
            st.walk_slip_samples += int(np.sum(slip[wb] > cfg.slip_speed_mps))
        # body box against the world boxes
        phases = [PHASES[i] for i in range(len(PHASES))]
        off = np.array([self.sm.com_offset_m(p) for p in phases])[phase_idx]
        base = x[:, 0:3] - np.column_stack([np.zeros(K), np.zeros(K), off])
        pen = np.full(K, -math.inf)
        if len(self.box_c):
            fly_box = np.array([p.mode is Mode.FLY or p in (Phase.TO_AIR, Phase.TO_GROUND) for p in phases])[phase_idx]
            size = np.where(fly_box[:, None], np.asarray(self.robot_boxes[Mode.FLY], float), np.asarray(self.robot_boxes[Mode.WALK], float))
            R = R_WB_batch(x[:, 3:6])
            center = x[:, 0:3] + np.einsum("kij,kj->ki", R, np.column_stack([np.zeros(K), np.zeros(K), size[:, 2] / 2.0 - off]))
            half = size / 2.0
            pen_all = obb_aabb_penetration_batch_m(center, half, R, self.box_c, self.box_h)
            w = self.box_walk
            if w.any():
                # a walkable top is a support surface: the feet / skids at the bottom of the box
                # compress into it (ground spring); only the box raised by SUPPORT_BAND_M counts
                lift = np.array([0.0, 0.0, SUPPORT_BAND_M / 2.0])
                pen_all[:, w] = obb_aabb_penetration_batch_m(center + lift, half - lift, R, self.box_c[w], self.box_h[w])
                st.max_penetration_walkable_m = max(st.max_penetration_walkable_m, float(np.max(pen_all[:, w])))
            if (~w).any():
                st.max_penetration_obstacle_m = max(st.max_penetration_obstacle_m, float(np.max(pen_all[:, ~w])))
            pen = pen_all.max(axis=1)  # a negative penetration is the clearance (separating-axis gap)
        st.max_penetration_m = max(st.max_penetration_m, float(np.max(pen)))
        hit = pen > cfg.collision_tolerance_m
        st.collision_steps += int(hit.sum())
        for i in np.nonzero(hit)[0]:
            name = PHASES[phase_idx[i]].value
            st.collision_phases[name] = st.collision_phases.get(name, 0) + 1
        # record every rec_every-th period (and the last one of a finished run)
        ks = self.k + 1 + np.arange(K)
        self.k += K
        keep = ks % self.rec_every == 0
        if done:
            keep[-1] = True
        c = self.cols
        c.t.append(t[keep])
        c.x.append(x[keep][:, X.body])  # the rigid body; the bristles are not recorded
        c.phase.append(phase_idx[keep])
        c.mode.append(np.array([p.mode.index for p in phases])[phase_idx[keep]])
        c.base.append(base[keep])
        c.grf.append(grf[keep])
        c.stance.append(stance[keep])
        c.cone.append(np.where(stance, margin, np.nan)[keep])
        c.slip.append(np.where(both, slip, np.nan)[keep])
        c.thrust.append(smp["thrust_N"][keep])
        j_col, r_col = self.rom.energy_columns
        c.pj.append(smp["power_W"][keep, j_col])
        c.pt.append(smp["power_W"][keep, r_col])
        c.energy.append(cum[keep])
        c.rg.append(rg[keep])
        c.pen.append(pen[keep])
        c.gait_stance.append(gait_stance[keep])


@dataclass(frozen=True)
class PlannedPath:
    """What the simulation needs of a plan: waypoints, the planner's energy and how it was priced."""

    waypoints: tuple[SimWaypoint, ...]
    energy_J: float
    breakdown_J: dict  # walk_J, fly_J, climb_J, transition_J
    transitions: int
    cost_model: dict  # EnergyModel.to_dict() of the planner's costs

    @classmethod
    def of(cls, result: PlanResult) -> "PlannedPath":
        b = result.breakdown
        return cls(
            tuple(SimWaypoint(np.asarray(w.position, float).reshape(3), float(w.yaw), Mode(w.mode)) for w in result.waypoints),
            float(result.energy_J),
            {"walk_J": float(b.walk_J), "fly_J": float(b.fly_J), "climb_J": float(b.climb_J), "transition_J": float(b.transition_J)},
            int(b.transitions),
            dict(result.cost_model),
        )


def simulate_experiment(
    experiment: Experiment, plan: PlanResult | PlannedPath, out_dir, progress: bool = True, rg_enabled: Optional[bool] = None, figures: bool = True
) -> SimulationReport:
    """Track the plan on the ROM; write ``trajectory.npz``, ``summary.json`` and figures into ``out_dir``.

    ``experiment``: its ``world``, ``model``, ``simulation`` and ``robot`` sections are used, and
    its costs must describe the simulated robot (``Experiment.check_costs_match_model``);
    ``plan``: the planner's result, or a :class:`PlannedPath`.
    ``rg_enabled`` overrides ``simulation.rg.enabled`` (for the ablation).
    ``progress``: a bar on a terminal, else a line on stderr every few seconds.
    """
    experiment.check_costs_match_model()
    path = plan if isinstance(plan, PlannedPath) else PlannedPath.of(plan)
    sim_cfg = experiment.simulation
    if rg_enabled is not None:
        sim_cfg = sim_cfg.model_copy(update={"rg": sim_cfg.rg.model_copy(update={"enabled": bool(rg_enabled)})})
    model_cfg = experiment.model
    planned_J, planned_br, planned_trans, waypoints, cost_model = path.energy_J, path.breakdown_J, path.transitions, path.waypoints, path.cost_model
    if not waypoints:
        raise MmplanError("simulate: the plan has no waypoints (no path was found); nothing to track")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    surfaces = surfaces_of_world(experiment.world)
    rom = build_rom(model_cfg, sim_cfg, surfaces, experiment.costs.power_model, friction_of_world(experiment.world, model_cfg.ground))
    robot_boxes = {Mode.WALK: tuple(experiment.robot.walk.size), Mode.FLY: tuple(experiment.robot.fly.size)}
    try:
        record, sm = track_path(rom, sim_cfg, waypoints, boxes_of_world(experiment.world), robot_boxes, progress)
        message = "ok" if record.stats.done else f"time budget ({record.stats.sim_time_s:.1f} s simulated) ran out before the goal"
    except ModelError as exc:
        raise ModelError(f"simulate {experiment.name}: {exc}") from None
    st = record.stats
    goal = sm.goal_base_point()
    # the state machine's phase after the last step: a flight that lands on the goal records its last
    # step as TO_GROUND (base at the landing gear) though the robot then stands (DONE: base at the feet)
    final_base = sm.base_point(record.x[-1], sm.phase) if len(record.base_W) else np.full(3, np.nan)
    goal_err = float(np.linalg.norm(final_base - goal))
    reached = bool(st.done and goal_err <= sim_cfg.goal_tolerance_m)
    transitions = sum(1 for p in st.phases if p in (Phase.TO_AIR.value, Phase.TO_GROUND.value))
    files = {"trajectory": str(out_dir / "trajectory.npz"), "summary": str(out_dir / "summary.json")}
    record.save_npz(out_dir / "trajectory.npz")
    friction = {
        "mu": _ground_mu_c(rom),  # the ground's; each foot is checked against its own surface's mu_by_surface
        "mu_by_surface": {r.name: r.kinetic for r in friction_regions(experiment.world, model_cfg.ground.mu_s, model_cfg.ground.mu_c)},
        "gait_stance_samples": st.gait_stance_samples,
        "gait_violations": st.gait_violations,
        "gait_min_margin_N": st.gait_min_margin_N,
        "walk_stance_samples": st.walk_stance_samples,
        "walk_violations": st.walk_violations,
        "walk_min_margin_N": st.walk_min_margin_N,
        "all_stance_samples": st.all_stance_samples,
        "all_violations": st.all_violations,
        "all_min_margin_N": st.all_min_margin_N,
        "walk_max_slip_mps": st.walk_max_slip_mps,
        "walk_slip_samples": st.walk_slip_samples,
        "rg_active_fraction": (st.rg_active_steps / st.walk_steps) if st.walk_steps else 0.0,
    }
    budget = None
    explanation = ""
    if cost_model:
        segs = energy_budget(
            sm.segments, cost_model, sim_cfg, rom.cfg.gait.speed_mps, rom.cfg.flight_speed_mps, sm.com_offset_m(Phase.FLY), sm.thrust_off_s,
            st.energy_by_segment_J, st.time_by_segment_s, st.airborne_by_segment_s, 1.0 / sim_cfg.control_rate_Hz,
            walk_regions(experiment),
        )
        budget = budget_summary(segs, sim_cfg.energy_band_frac)
        explanation = explain(budget, sim_cfg)
    if figures:
        from mmplan.sim.report import make_figures

        profile_J = budget["profile_J"] if budget is not None else float("nan")
        files.update(make_figures(record, waypoints, boxes_of_world(experiment.world), out_dir, planned_J, profile_J, power_model=rom.power_model.kind))
    report = SimulationReport(
        experiment=experiment.name,
        reached=reached,
        goal_error_m=goal_err,
        sim_time_s=float(st.sim_time_s),
        wall_time_s=float(st.wall_time_s),
        real_time_factor=float(st.sim_time_s / st.wall_time_s) if st.wall_time_s > 0 else float("nan"),
        cpu_time_s=float(st.cpu_time_s),
        energy_J=float(st.energy_J),
        planned_energy_J=planned_J,
        energy_ratio=float(st.energy_J / planned_J) if planned_J and math.isfinite(planned_J) else float("nan"),
        power_model=rom.power_model.kind,
        energy_by_power_model=energy_by_power_model(st.energy_columns_J),
        energy_by_phase_J=st.energy_by_phase_J,
        energy_budget=budget,
        energy_explanation=explanation,
        planned_breakdown_J=planned_br,
        transitions_simulated=transitions,
        transitions_planned=planned_trans,
        phases=st.phases,
        rg_enabled=sim_cfg.rg.enabled,
        friction=friction,
        collision={
            "max_penetration_m": st.max_penetration_m, "collision_steps": st.collision_steps, "by_phase": st.collision_phases,
            "tolerance_m": sim_cfg.collision_tolerance_m,
            # split: obstacles (inflated by robot.safety_margin_m when planning) and walkable boxes (not inflated:
            # the robot lands on them; their support band excluded)
            "min_clearance_obstacle_m": -st.max_penetration_obstacle_m, "min_clearance_walkable_m": -st.max_penetration_walkable_m,
        },
        tolerances={
            "cone_N": sim_cfg.cone_tolerance_N, "contact_force_N": sim_cfg.contact_force_N, "slip_mps": sim_cfg.slip_speed_mps,
            "goal_m": sim_cfg.goal_tolerance_m, "energy_band_frac": sim_cfg.energy_band_frac,
        },
        files=files,
        message=message,
    )
    report.write_json(out_dir / "summary.json")
    return report
