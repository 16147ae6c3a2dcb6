"""The high-level state machine of paper Fig. 5: switches controllers by the waypoints' modes.

The plan's waypoints are grouped into segments like ``PlanResult.segments``
(an edge is flown when either end is a fly waypoint).  Phases:

``WALK`` (unicycle + trot to each waypoint of a walk segment, stopping at its
end) -> ``TO_AIR`` (legged->aerial routine) -> ``FLY`` (vertical take-off,
the fly waypoints, an approach point above the landing waypoint) -> ``LAND``
(vertical descent until the skids carry the robot, thrust ramped off) ->
``TO_GROUND`` (aerial->legged routine) -> ``WALK`` ... -> ``DONE``.

Waypoints are plain data: anything with ``position`` (3,), ``yaw`` and
``mode`` (a :class:`mmplan.modes.Mode` or "walk"/"fly"), as attributes or
dict keys.  Positions are *base points* (z at the feet / landing gear).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from mmplan.config_sim import SimulationConfig
from mmplan.costs.energy import edge_walks
from mmplan.errors import ConfigError
from mmplan.modes import Mode
from mmplan.sim.control_fly import (
    HEADING_MIN_FRAC, YAW_RATE_RADPS, FlightController, FlightReference, PolylineReference, corner_lateral_accel_mps2, fly_path_points, yaw_toward,
)
from mmplan.sim.control_walk import Period, WalkController, unicycle_command
from mmplan.sim.frames import Surface, wrap_angle
from mmplan.sim.rom_codegen import Buffered
from mmplan.sim.rom_params import NU, NX, E
from mmplan.sim.rom_params import U as UI
from mmplan.sim.rom_params import X as XI
from mmplan.sim.transform import Routine, aerial_to_legged, fly_configuration, legged_to_aerial


class Phase(str, Enum):
    WALK = "walk"
    TO_AIR = "to_air"
    FLY = "fly"
    LAND = "land"
    TO_GROUND = "to_ground"
    DONE = "done"

    @property
    def mode(self) -> Mode:
        """Locomotion mode of the phase (transformations count as the mode they start from)."""
        return Mode.WALK if self in (Phase.WALK, Phase.TO_AIR, Phase.DONE) else Mode.FLY


PHASES = tuple(Phase)


@dataclass(frozen=True)
class SimWaypoint:
    position: np.ndarray  # (3,) m, base point
    yaw: float  # rad
    mode: Mode


def waypoints_from_records(records: Sequence[Mapping[str, Any]]) -> tuple[SimWaypoint, ...]:
    """The one converter from plan records (``{"position", "yaw", "mode"}`` as in plan.json) to
    typed waypoints; a missing ``yaw`` is 0 rad."""
    out = []
    for k, w in enumerate(records):
        if not isinstance(w, Mapping):
            raise ConfigError(f"waypoints[{k}]: expected a mapping with position, yaw and mode, got {type(w).__name__}")
        try:
            pos = np.asarray(w["position"], dtype=float).reshape(3)
            yaw = float(w.get("yaw", 0.0))
            mode = Mode(w["mode"])
        except (KeyError, ValueError, TypeError) as exc:
            raise ConfigError(f"waypoints[{k}]: needs position (3 numbers), yaw and mode walk/fly ({exc})") from None
        out.append(SimWaypoint(pos, yaw, mode))
    return checked_waypoints(out)


def checked_waypoints(waypoints: Sequence[SimWaypoint]) -> tuple[SimWaypoint, ...]:
    """The simulation's input check: typed waypoints only, start and goal at least."""
    wps = tuple(waypoints)
    for k, w in enumerate(wps):
        if not isinstance(w, SimWaypoint):
            raise ConfigError(f"waypoints[{k}]: expected a SimWaypoint, got {type(w).__name__} (convert plan records with waypoints_from_records)")
    if len(wps) < 2:
        raise ConfigError(f"waypoints: need at least 2 (start and goal), got {len(wps)}")
    return wps


@dataclass(frozen=True)
class Segment:
    mode: Mode
    points: tuple[np.ndarray, ...]  # base points, first = where the segment starts
    end_mode: Mode  # mode of the last waypoint (WALK: land there)


def segments_of(wps: Sequence[SimWaypoint]) -> list[Segment]:
    segs: list[tuple[Mode, list[int]]] = []
    for i in range(len(wps) - 1):
        mode = Mode.WALK if edge_walks(wps[i].mode.index, wps[i + 1].mode.index) else Mode.FLY
        if segs and segs[-1][0] is mode:
            segs[-1][1].append(i + 1)
        else:
            segs.append((mode, [i, i + 1]))
    return [Segment(m, tuple(wps[j].position.copy() for j in idx), wps[idx[-1]].mode) for m, idx in segs]


@dataclass
class StepOutput:
    u: np.ndarray  # (28,) ROM input
    phase: Phase
    segment: int
    target: int  # index of the current target point within the segment
    rg_active: bool = False
    rg_min_h: float = np.inf
    rg_min_h_nominal: float = np.inf
    stance: Optional[np.ndarray] = None  # walking stance flags (None outside walking)
    period: Optional[Period] = None  # compiled walking: the period with this u, already run


@dataclass(frozen=True)
class Block:
    """K consecutive control periods of one phase, as run (compiled controllers)."""

    phase: Phase
    segment: int
    u: np.ndarray  # (K, 28) ROM inputs
    x_next: np.ndarray  # (K, 20) state at the end of each period
    energy_J: np.ndarray  # (K, 5) per period, columns sim.rom_params.E
    sample: np.ndarray  # (K, SAMPLE.size) outputs at the end of each period
    target: np.ndarray  # (K,) index of the target point within the segment
    rg_active: np.ndarray  # (K,) bool
    stance: np.ndarray  # (K, 4) bool, the walking controller's stance flags (False outside walking)

    @property
    def n(self) -> int:
        return self.u.shape[0]


class StateMachine:
    def __init__(self, rom, cfg: SimulationConfig, surfaces: Sequence[Surface], waypoints: Sequence[SimWaypoint], dt_s: float, compiled: bool = True):
        """``compiled``: controllers and the ROM run as generated C, in blocks of periods where the
        phase allows (``advance``); False: the reference Python path, one ``step`` per period."""
        self.rom = rom
        self.compiled = bool(compiled)
        self.cfg = cfg
        self.dt = float(dt_s)
        self.wps = checked_waypoints(waypoints)
        if self.wps[0].mode is not Mode.WALK:
            raise ConfigError("start.mode = fly: the simulation starts standing on the ground (walk)")
        self.segments = segments_of(self.wps)
        self.walk = WalkController(rom, cfg, surfaces, dt_s, compiled=self.compiled)
        self.h_stand = self.walk.h_stand
        self.q_fly = fly_configuration(rom, cfg.transform.fly_phi_rad, cfg.transform.fly_psi_rad)
        self.fly = FlightController(rom, cfg.fly, self.q_fly)
        if self.compiled:
            from mmplan.sim.control_compiled import control_functions

            fns = control_functions(rom.n_surf, rom.cfg.integrator, rom.cfg.ground.foot_contact, self.walk.n_sub)
            self._fn = {k: Buffered(fns[k]) for k in ("ctl_period", "ctl_fly", "ctl_fly_block", "ctl_open_block", "ctl_walk_block")}
            self._fly_params = self.fly.param_vector()
        self.gear_m = float(-min(s[2] for s in rom.cfg.skids_m))  # COM above the skid contacts
        self.seg = 0
        self.target = 1
        self.phase = Phase.WALK
        self.t_phase = 0.0
        self.routine: Optional[Routine] = None
        self.ref: Optional[PolylineReference] = None
        self.q = np.zeros(12)
        self.yaw_ref = 0.0
        self.v_prev = np.zeros(3)
        self.land_xy = np.zeros(2)
        self.land_z = 0.0
        self.thrust_scale = 1.0
        self.touchdown_t = None
        self._walk_python_left = 0  # walking periods left to run in Python after one that needed it

    @property
    def thrust_off_s(self) -> float:
        """Seconds over which the thrust is ramped off after touchdown."""
        return max(self.rom.cfg.transition.settle_s, 0.2)

    # -------------------------------------------------------------- geometry
    def com_offset_m(self, phase: Phase) -> float:
        """COM height above the base point."""
        return self.h_stand if phase in (Phase.WALK, Phase.DONE) else self.gear_m

    def base_point(self, x: np.ndarray, phase: Phase) -> np.ndarray:
        return np.asarray(x[XI.pos], float) - np.array([0.0, 0.0, self.com_offset_m(phase)])

    def nominal_duration_s(self) -> float:
        t = 0.0
        for s in self.segments:
            length = sum(float(np.linalg.norm(b - a)) for a, b in zip(s.points[:-1], s.points[1:]))
            t += length / (self.rom.cfg.gait.speed_mps if s.mode is Mode.WALK else self.rom.cfg.flight_speed_mps)
            if s.mode is Mode.FLY:
                tr = self.rom.cfg.transition
                t += 2 * (tr.crouch_s + tr.reorient_s + tr.extend_s + 2 * tr.settle_s)
        return t

    # -------------------------------------------------------------- start
    def start(self, t_s: float, x: np.ndarray, q_k: np.ndarray) -> None:
        self.q = np.asarray(q_k, float).copy()
        self._enter_walk(t_s, x)

    def _after_landing(self, t_s: float, x: np.ndarray) -> None:
        """Standing again after a flight: walk the next segment, or done when the flight landed on the goal."""
        if self.seg == len(self.segments) - 1:
            self.phase = Phase.DONE
            return
        self.seg += 1
        self._enter_walk(t_s, x)

    def _enter_walk(self, t_s: float, x: np.ndarray) -> None:
        self.phase = Phase.WALK
        self.t_phase = t_s
        self.target = 1
        self.walk.reset(t_s, x, self.q)
        self.walk.start_gait(t_s)

    # -------------------------------------------------------------- step
    def step(self, t_s: float, x: np.ndarray, outputs: dict) -> StepOutput:
        seg = self.segments[min(self.seg, len(self.segments) - 1)]
        if self.phase is Phase.WALK:
            return self._step_walk(t_s, x, outputs, seg)
        if self.phase is Phase.TO_AIR:
            q, qd, _ = self.routine.at(t_s - self.t_phase)
            self.q = q
            if self.routine.done(t_s - self.t_phase):
                self._enter_fly(t_s, x)
            return StepOutput(np.concatenate([q, qd, np.zeros(4)]), Phase.TO_AIR, self.seg, self.target)
        if self.phase is Phase.FLY:
            return self._step_fly(t_s, x, seg)
        if self.phase is Phase.LAND:
            return self._step_land(t_s, x, outputs)
        if self.phase is Phase.TO_GROUND:
            q, qd, _ = self.routine.at(t_s - self.t_phase)
            self.q = q
            if self.routine.done(t_s - self.t_phase):
                self._after_landing(t_s, x)
            return StepOutput(np.concatenate([q, qd, np.zeros(4)]), Phase.TO_GROUND, self.seg, self.target)
        return StepOutput(np.concatenate([self.q, np.zeros(12), np.zeros(4)]), Phase.DONE, self.seg, self.target)

    # -------------------------------------------------------------- compiled blocks
    @property
    def block_length(self) -> int:
        """How many start times ``advance`` may use now (1: the period runs on its own)."""
        from mmplan.sim.control_compiled import BLOCK, WALK_BLOCK

        if not self.compiled:
            return 1
        if self.phase in (Phase.TO_AIR, Phase.TO_GROUND, Phase.FLY):
            return BLOCK
        if self.phase is Phase.WALK and self._walk_python_left == 0 and self.walk.block_ready():
            return WALK_BLOCK
        return 1

    def advance(self, times_s: Sequence[float], x: np.ndarray, outputs: dict) -> Block:
        """Compiled: run from state ``x`` for up to ``len(times_s)`` control periods starting at
        those times, as far as the current phase's logic allows without Python in the loop:
        the transformations (fixed-time routines) and the flight (a precomputed reference) in
        one block call, walking and landing one period at a time.  Same decisions as ``step``."""
        from mmplan.sim.control_compiled import BLOCK

        times_s = list(times_s)[:BLOCK]
        if self.phase in (Phase.TO_AIR, Phase.TO_GROUND):
            return self._block_routine(times_s, x)
        if self.phase is Phase.FLY:
            return self._block_fly(times_s, x, self.segments[self.seg])
        if self.phase is Phase.WALK:
            blk = self._block_walk(times_s, x, outputs)
            if blk is not None:
                return blk
        so = self.step(times_s[0], x, outputs)
        p = so.period if so.period is not None else self._period(x, so.u)
        stance = so.stance if so.stance is not None else np.zeros(4, dtype=bool)
        return Block(so.phase, so.segment, so.u[None], p.x_next[None], p.energy_J[None], p.sample[None],
                     np.array([so.target]), np.array([so.rg_active]), stance[None].copy())

    def _walk_target(self, seg: Segment) -> tuple[bool, float]:
        """(final, tolerance) of the current walk target.  A walk segment's last waypoint -- the goal
        or a take-off point -- is stopped at within ``walk_stop_tolerance_m``: every metre the walk
        stops short of a take-off is flown instead, at some ten times the energy, and the cost
        calibration fits one walk term, on walks to a goal, for both (docs/simulation.md, "Why
        braking moved the take-off term")."""
        final = self.target == len(seg.points) - 1
        return final, self.cfg.walk_stop_tolerance_m if final else self.cfg.walk.waypoint_tolerance_m

    def _block_walk(self, times_s: list, x: np.ndarray, outputs: dict) -> Optional[Block]:
        """Walking periods in one compiled call, up to the first one that needs Python (a target
        reached, the RG acting): None if that is the first one (``step`` runs it), and then for a
        few periods after it, so that an RG episode does not pay for blocks it cannot use."""
        from mmplan.sim.control_compiled import N_Z_WALK, SAMPLE, WALK, WALK_BLOCK

        seg = self.segments[min(self.seg, len(self.segments) - 1)]
        if self._walk_python_left > 0:
            self._walk_python_left -= 1
            return None
        if seg.mode is not Mode.WALK or not self.walk.block_ready():
            return None
        n = min(len(times_s), WALK_BLOCK)
        final, tol = self._walk_target(seg)
        Wp = self.walk.block_params(seg.points[self.target][0:2], final, tol)
        Z0 = np.concatenate([x, self.walk.pack_state(), outputs["grf_N"][:, 2]])
        ts = np.full(WALK_BLOCK, times_s[n - 1])
        ts[:n] = times_s[:n]
        Zs, Y = self._fn["ctl_walk_block"](Z0, ts, Wp, self.rom.params)
        Zs, Y = Zs[:, :n].T.copy(), Y[:, :n].T.copy()
        flags = Y[:, E.size + SAMPLE.size] > 0.5
        m = int(np.argmax(flags)) if flags.any() else n
        if m == 0:
            self._walk_python_left = 10
            return None
        S_last = Zs[m - 1, NX : NX + WALK.size]
        self.walk.unpack_state(S_last)
        self.q = self.walk.q_applied.copy()
        assert Zs.shape[1] == N_Z_WALK
        S = Zs[:m, NX : NX + WALK.size]
        U = np.zeros((m, NU))
        U[:, UI.q] = S[:, WALK.q]
        q_prev = np.vstack([Z0[NX:][WALK.q][None], S[:-1, WALK.q]])
        U[:, UI.qd] = (S[:, WALK.q] - q_prev) / self.dt
        return Block(Phase.WALK, self.seg, U, Zs[:m, 0:NX], Y[:m, : E.size], Y[:m, E.size : E.size + SAMPLE.size], np.full(m, self.target),
                     np.zeros(m, dtype=bool), S[:, WALK.stance] > 0.5)

    def _period(self, x: np.ndarray, u: np.ndarray) -> Period:
        xn, e, smp = self._fn["ctl_period"](x, u, self.rom.params)
        return Period(u.copy(), xn.reshape(-1).copy(), e.reshape(-1).copy(), smp.reshape(-1).copy())

    def _run_block(self, name: str, x: np.ndarray, columns: np.ndarray, *const) -> tuple[np.ndarray, np.ndarray]:
        """One call of a compiled block over ``columns`` (K <= BLOCK rows; padded by repeating the last)."""
        from mmplan.sim.control_compiled import BLOCK

        k = columns.shape[0]
        pad = np.concatenate([columns, np.repeat(columns[-1:], BLOCK - k, axis=0)]) if k < BLOCK else columns
        X, Y = self._fn[name](x, pad.T, *const, self.rom.params)
        return X[:, :k].T.copy(), Y[:, :k].T.copy()

    def _block_routine(self, times_s: list, x: np.ndarray) -> Block:
        taus = [t - self.t_phase for t in times_s]
        done_at = next((k for k, tau in enumerate(taus) if self.routine.done(tau)), None)
        n = len(taus) if done_at is None else done_at + 1
        U = np.zeros((n, NU))
        U[:, UI.q], U[:, UI.qd] = self.routine.at_many(np.array(taus[:n]))
        X, Y = self._run_block("ctl_open_block", x, U)
        phase, seg, target = self.phase, self.seg, self.target
        self.q = U[-1, UI.q].copy()
        if done_at is not None:
            x_at = X[done_at - 1] if done_at > 0 else x
            if phase is Phase.TO_AIR:
                self._enter_fly(times_s[done_at], x_at)
            else:
                self._after_landing(times_s[done_at], x_at)
        n = U.shape[0]
        return Block(phase, seg, U, X, Y[:, : E.size], Y[:, E.size :], np.full(n, target), np.zeros(n, dtype=bool), np.zeros((n, 4), dtype=bool))

    def _block_fly(self, times_s: list, x: np.ndarray, seg: Segment) -> Block:
        from mmplan.sim.control_compiled import FLY, SAMPLE

        n = len(times_s)
        R = np.zeros((n, FLY.ref_size))
        p_ref, ref_done, targets, yaws, vs = np.zeros((n, 3)), np.zeros(n, dtype=bool), np.zeros(n, dtype=int), np.zeros(n), np.zeros((n, 3))
        yaw_ref, v_prev = self.yaw_ref, self.v_prev
        for k in range(n):
            p, v, tangent = self.ref.advance(self.dt)
            a = (v - v_prev) / self.dt
            v_prev = v
            if np.hypot(tangent[0], tangent[1]) > HEADING_MIN_FRAC:
                yaw_ref = yaw_toward(yaw_ref, float(np.arctan2(tangent[1], tangent[0])), YAW_RATE_RADPS, self.dt)
            R[k, FLY.ref_p], R[k, FLY.ref_v], R[k, FLY.ref_a], R[k, FLY.ref_yaw], R[k, FLY.ref_scale] = p, v, a, yaw_ref, 1.0
            kk = int(np.searchsorted(self.ref.cum, self.ref.s, side="right"))
            targets[k] = min(max(kk - 1, 1), len(seg.points) - 1)
            p_ref[k], ref_done[k], yaws[k], vs[k] = p, self.ref.done, yaw_ref, v
        X, Y = self._run_block("ctl_fly_block", x, R, self._fly_params)
        # the switch to landing (or the end) is decided on the state at each period's start
        x_start = np.vstack([x[None], X[:-1]])
        arrived = ref_done & (np.linalg.norm(x_start[:, XI.pos] - p_ref, axis=1) < self.cfg.fly.landing_tolerance_m) & (np.linalg.norm(x_start[:, XI.vel], axis=1) < 0.15)
        switch = seg.end_mode is Mode.WALK or self.seg == len(self.segments) - 1
        k_end = int(np.argmax(arrived)) if (switch and arrived.any()) else n - 1
        m = k_end + 1
        self.yaw_ref, self.v_prev, self.target = float(yaws[k_end]), vs[k_end].copy(), int(targets[k_end])
        if switch and arrived.any():
            if seg.end_mode is Mode.WALK:
                self.phase = Phase.LAND
                self.t_phase = times_s[k_end]
                self.touchdown_t = None
                self.thrust_scale = 1.0
                self.land_ref_z = float(x_start[k_end, 2])
            else:
                self.phase = Phase.DONE
        U = np.zeros((m, NU))
        U[:, UI.q] = self.q_fly
        U[:, UI.thrust] = Y[:m, E.size :][:, SAMPLE.thrust_N]
        return Block(Phase.FLY, self.seg, U, X[:m], Y[:m, : E.size], Y[:m, E.size :], targets[:m], np.zeros(m, dtype=bool), np.zeros((m, 4), dtype=bool))

    def _step_walk(self, t_s, x, outputs, seg: Segment) -> StepOutput:
        wc = self.cfg.walk
        last_seg = self.seg == len(self.segments) - 1
        if seg.mode is not Mode.WALK:
            # a fly segment follows the start directly: transform where we stand
            return self._begin_to_air(t_s, x)
        final, tol = self._walk_target(seg)
        tgt = seg.points[self.target]
        speed_mps, walking_yaw_rate = self.walk.nominal_gait(x)
        cmd = unicycle_command(
            x[0:2], float(x[5]), tgt[0:2], speed_mps, wc.yaw_rate_max_radps, wc.heading_kp,
            wc.turn_in_place_rad, tol, stop_at_target=final, decel_mps2=wc.brake_mps2, walking_yaw_rate_max=walking_yaw_rate,
        )
        if cmd.reached and not final:
            self.target += 1
        elif cmd.reached and final:
            self.walk.request_stop()
            if self.walk.standing and float(np.linalg.norm(x[6:8])) < 0.03:
                if last_seg:
                    self.phase = Phase.DONE
                else:
                    self.seg += 1
                    return self._begin_to_air(t_s, x)
        q, qd, info = self.walk.step(t_s, x, cmd.v_mps, cmd.yaw_rate_radps, outputs["grf_N"])
        self.q = q
        return StepOutput(
            np.concatenate([q, qd, np.zeros(4)]), Phase.WALK, self.seg, self.target,
            info.rg_active, info.rg_min_h, info.rg_min_h_nominal, info.stance, info.period,
        )

    def _begin_to_air(self, t_s, x) -> StepOutput:
        self.phase = Phase.TO_AIR
        self.t_phase = t_s
        self.routine = legged_to_aerial(self.rom, self.q, self.cfg.transform.fly_phi_rad, self.cfg.transform.fly_psi_rad)
        q, qd, _ = self.routine.at(0.0)
        return StepOutput(np.concatenate([q, qd, np.zeros(4)]), Phase.TO_AIR, self.seg, self.target)

    def _enter_fly(self, t_s, x) -> None:
        seg = self.segments[self.seg]
        self.phase = Phase.FLY
        self.t_phase = t_s
        lands = seg.end_mode is Mode.WALK
        pts = fly_path_points(
            x[XI.pos], seg.points[1:], self.gear_m, self.cfg.fly.takeoff_height_m,
            self.cfg.fly.takeoff_height_m if lands else None,
        )
        self.ref = PolylineReference(pts, self.rom.cfg.flight_speed_mps, self.cfg.fly.accel_mps2, corner_lateral_accel_mps2(self.cfg.fly, self.rom.gravity_mps2))
        self.yaw_ref = float(x[5])
        self.v_prev = np.zeros(3)
        self.land_xy = seg.points[-1][0:2].copy()
        self.land_z = float(seg.points[-1][2])
        self.q = self.q_fly.copy()

    def _step_fly(self, t_s, x, seg: Segment) -> StepOutput:
        p, v, tangent = self.ref.advance(self.dt)
        a = (v - self.v_prev) / self.dt
        self.v_prev = v
        if np.hypot(tangent[0], tangent[1]) > HEADING_MIN_FRAC:
            self.yaw_ref = yaw_toward(self.yaw_ref, float(np.arctan2(tangent[1], tangent[0])), YAW_RATE_RADPS, self.dt)
        T = self.fly.thrusts(x, FlightReference(p, v, a, self.yaw_ref))
        # which waypoint we are heading to (for the record): vertex count passed
        k = int(np.searchsorted(self.ref.cum, self.ref.s, side="right"))
        self.target = min(max(k - 1, 1), len(seg.points) - 1)
        if self.ref.done and float(np.linalg.norm(x[XI.pos] - p)) < self.cfg.fly.landing_tolerance_m and float(np.linalg.norm(x[XI.vel])) < 0.15:
            if seg.end_mode is Mode.WALK:
                self.phase = Phase.LAND
                self.t_phase = t_s
                self.touchdown_t = None
                self.thrust_scale = 1.0
                self.land_ref_z = float(x[2])
            elif self.seg == len(self.segments) - 1:
                self.phase = Phase.DONE
        return StepOutput(np.concatenate([self.q_fly, np.zeros(12), T]), Phase.FLY, self.seg, self.target)

    def _step_land(self, t_s, x, outputs) -> StepOutput:
        c = self.cfg.fly
        skid_fz = float(np.sum(outputs["skid_grf_N"][:, 2]))
        weight = self.rom.mass_kg * self.rom.gravity_mps2
        if self.touchdown_t is None:
            self.land_ref_z = max(self.land_ref_z - c.descent_speed_mps * self.dt, self.land_z + self.gear_m - 0.05)
            if skid_fz > 0.3 * weight:
                self.touchdown_t = t_s
        p_ref = np.array([self.land_xy[0], self.land_xy[1], self.land_ref_z])
        v_ref = np.array([0.0, 0.0, -c.descent_speed_mps if self.touchdown_t is None else 0.0])
        settle = self.thrust_off_s
        if self.touchdown_t is not None:
            self.thrust_scale = max(0.0, 1.0 - (t_s - self.touchdown_t) / settle)
        period = None
        if self.compiled:
            from mmplan.sim.control_compiled import FLY

            r = np.zeros(FLY.ref_size)
            r[FLY.ref_p], r[FLY.ref_v], r[FLY.ref_yaw], r[FLY.ref_scale] = p_ref, v_ref, self.yaw_ref, self.thrust_scale
            uf, xn, e, smp = self._fn["ctl_fly"](x, r, self._fly_params, self.rom.params)
            period = Period(uf.reshape(-1).copy(), xn.reshape(-1).copy(), e.reshape(-1).copy(), smp.reshape(-1).copy())
            T = period.u[UI.thrust].copy()
        else:
            T = self.fly.thrusts(x, FlightReference(p_ref, v_ref, np.zeros(3), self.yaw_ref), self.thrust_scale)
        if self.touchdown_t is not None and self.thrust_scale <= 0.0:
            T = np.zeros(4)
            period = None
            self.phase = Phase.TO_GROUND
            self.t_phase = t_s
            self.routine = aerial_to_legged(self.rom, self.q_fly, self.h_stand)
        return StepOutput(np.concatenate([self.q_fly, np.zeros(12), T]), Phase.LAND, self.seg, self.target, period=period)

    @property
    def done(self) -> bool:
        return self.phase is Phase.DONE

    def goal_base_point(self) -> np.ndarray:
        return self.wps[-1].position.copy()

    def heading_error(self, x) -> float:
        return wrap_angle(float(x[5]) - self.wps[-1].yaw)
