"""Energy refinement of a roadmap path: shortcuts, then local waypoint moves.

A* finds the cheapest path *on the roadmap*, whose random nodes rarely sit
where the continuum optimum takes off, clears an obstacle or lands.  With
flight some seventy times dearer per metre than walking (the calibrated
model), those few metres of extra flight dominate the energy.  Refinement
keeps the path's mode sequence and improves it in two ways, accepting a
change only when every edge it creates passes the same validity rules as a
roadmap edge (``edge_rejection``; the length limit R applies to roadmap
construction, not here) and the path's energy strictly falls:

1. shortcut — from each waypoint, jump to the farthest later waypoint whose
   direct edge is valid and makes the path cheaper;
2. local moves — compass search: each interior waypoint tries a step of
   length s towards each of the 26 lattice directions (walk waypoints the 8
   horizontal ones, staying on their surface) and keeps the best valid
   improvement; s halves after a sweep that improves nothing, down to
   ``min_step_m``.  Diagonal steps matter: near an obstacle's edge an
   axis-aligned step is often blocked where a diagonal one is free.

The energy is the path's (``costs.energy.path_energy``): turning at walk
waypoints and the flight controller's slow-downs at corners depend on the
neighbouring edges, so a move is priced on the segments it can change.  Prices
come from the compiled pricer (``costs.compiled_price``: an attempt's 8 or 26
trial paths priced from scratch in one C call) or, where it does not apply
(surfaces of different walking speeds, no gcc), from ``costs.energy.PathPricer``,
which remembers each walk edge's share, the last flights of each shape and the
last path priced whole (a trial move pays for the segments it touches and,
within a flight, for the edges and profile speeds it reaches); both give the
reference's numbers bit for bit.  Edge and state checks are remembered within a
call, and a
waypoint whose stretch and step are as at its last fruitless attempt is not
tried again (it would fail the same way).

Both are deterministic.  A budget bounds the work: ``max_checks`` distinct edge
checks and ``max_trials`` priced trial moves per path (deterministic), and optionally a wall-clock
cap ``time_s``.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from typing import Optional

import numpy as np

from mmplan.config import PlannerConfig
from mmplan.costs.compiled_price import path_pricer
from mmplan.costs.energy import EnergyModel, edge_walks, runs_of
from mmplan.modes import Mode
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.validity import edge_rejection, state_is_valid
from mmplan.world import World


_SPATIAL = np.array([d for d in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(d)])
_SPATIAL = _SPATIAL / np.linalg.norm(_SPATIAL, axis=1, keepdims=True)
_PLANAR = _SPATIAL[_SPATIAL[:, 2] == 0.0]


CUT_SHARES = (0.45, 0.3, 0.15)  # corner cuts tried, as shares of the corner's shorter edge
CUT_RESTART_STEP = 0.25  # local moves after a cut start from this share of the initial step
_PLANNER = PlannerConfig.model_fields  # the planner's refine_* settings own these defaults


@dataclass(frozen=True)
class RefineSettings:
    initial_step_m: float = 0.5
    min_step_m: float = _PLANNER["refine_min_step_m"].default
    max_sweeps: int = 200
    corner_rounds: int = 3  # passes of cut_corners, each followed by local moves
    max_checks: int = _PLANNER["refine_max_checks"].default  # distinct edge checks per path: the deterministic budget
    # trial moves priced per path, the other deterministic budget: a long flight prices its whole profile
    # stretch for each (about 40 µs); the shipped worlds and the site benchmarks price at most 22,000
    max_trials: int = 50_000
    time_s: Optional[float] = _PLANNER["refine_time_s"].default  # wall-clock cap on top (a seed then no longer fixes the result)

    @staticmethod
    def from_config(planner: PlannerConfig) -> "RefineSettings":
        return RefineSettings(min_step_m=planner.refine_min_step_m, max_checks=planner.refine_max_checks, time_s=planner.refine_time_s)


class _Budget:
    def __init__(self, settings: RefineSettings):
        self.checks_left = settings.max_checks
        self.trials_left = settings.max_trials
        self.deadline = None if settings.time_s is None else time.perf_counter() + settings.time_s

    @property
    def spent(self) -> bool:
        return self.checks_left <= 0 or self.trials_left <= 0 or (self.deadline is not None and time.perf_counter() > self.deadline)


class PathRefiner:
    def __init__(self, world: World, shape: RobotShape, energy: EnergyModel, modes, settings: RefineSettings = RefineSettings(), compiled: bool = True):
        self._world = world
        self._shape = shape
        self._pricer = path_pricer(energy, compiled)  # the compiled pricer where it applies, else PathPricer (same floats)
        self._modes = tuple(modes)
        self._settings = settings
        self._budget = _Budget(settings)
        self._edges: dict[tuple, bool] = {}  # (a, its mode, b, its mode) -> the edge is valid, per refine call
        self._states: dict[tuple, bool] = {}  # (point, mode) -> a valid state
        self._failed: set[tuple] = set()  # fruitless attempts: (moved offset, count, step, stretch, its modes, heading in)

    @property
    def checks_left(self) -> int:
        return self._budget.checks_left

    def _edge_ok(self, p_a: np.ndarray, m_a: int, p_b: np.ndarray, m_b: int) -> bool:
        """Every waypoint the refiner keeps is a valid state, so only the edge itself needs checking.
        A spent budget answers no: the path then stays as it is.  An edge asked again (a neighbour's
        later trials meet the same points) is answered from memory, free of the budget."""
        key = (p_a.tobytes(), int(m_a), p_b.tobytes(), int(m_b))
        known = self._edges.get(key)
        if known is not None:
            return known
        if self._budget.spent:
            return False
        self._budget.checks_left -= 1
        ok = self._edges[key] = (
            edge_rejection(
                self._world, self._shape, np.inf, self._modes, p_a, Mode.from_index(m_a), p_b, Mode.from_index(m_b),
                sweep_with_fcl=False, ends_known_valid=True,
            )
            is None
        )
        return ok

    def _state_ok(self, p: np.ndarray, m: int) -> bool:
        key = (p.tobytes(), int(m))
        known = self._states.get(key)
        if known is None:
            known = self._states[key] = state_is_valid(self._world, self._shape, p, Mode.from_index(m))
        return known

    def _energy_J(self, p: list, m: list, heading_in=None) -> float:
        """The path's energy, waypoints as lists of floats and modes as a list of ints."""
        return self._pricer.total_J(p, m, heading_in)

    def shortcut(self, p: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """From each kept waypoint, jump to the farthest later one whose direct edge is valid and
        makes the whole path cheaper (turns and flight profiles depend on the neighbours)."""
        keep = [0]
        i = 0
        pl, ml = p.tolist(), m.tolist()
        while i < len(p) - 1:
            nxt = i + 1
            current = self._energy_J([pl[k] for k in keep] + pl[i + 1 :], [ml[k] for k in keep] + ml[i + 1 :])
            for j in range(len(p) - 1, i + 1, -1):
                if self._energy_J([pl[k] for k in keep] + pl[j:], [ml[k] for k in keep] + ml[j:]) < current and self._edge_ok(p[i], m[i], p[j], m[j]):
                    nxt = j
                    break
            keep.append(nxt)
            i = nxt
        return p[keep], m[keep]

    @staticmethod
    def _windows(m: np.ndarray) -> list[tuple[int, int, int]]:
        """For each waypoint k, (first segment, first waypoint, last waypoint) of the stretch whose
        energy a move of k can change: the segments of its two edges and the two after them (a walk's
        first turn follows the heading the flight before it landed with, which follows the heading it
        took off with).  The first segment starts with the heading the path arrives there with."""
        runs = runs_of(edge_walks(m[:-1], m[1:]))
        run_of_edge = np.zeros(len(m) - 1, dtype=int)
        for r, (_, i, j) in enumerate(runs):
            run_of_edge[i:j] = r
        out = [(0, 0, 0)]
        for k in range(1, len(m) - 1):
            r1, r2 = run_of_edge[k - 1], run_of_edge[k]
            out.append((int(r1), runs[r1][1], runs[min(r2 + 2, len(runs) - 1)][2]))
        return out

    def local_moves(self, p: np.ndarray, m: np.ndarray, initial_step_m: Optional[float] = None) -> np.ndarray:
        """Compass search: try a step of length s towards each of the 26 lattice directions (the 8
        horizontal ones for walk waypoints) at every interior waypoint and keep the best valid
        improvement of the path's energy; when none is found, move each take-off or landing point
        together with its fly neighbour (horizontally); halve s after a sweep that improves nothing.

        The joint moves leave a local optimum the single ones cannot: a landing point well inside a
        platform's edge under a fly waypoint that clears the rim (moving either alone tilts the
        descent into the rim)."""
        p = p.copy()
        step = self._settings.initial_step_m if initial_step_m is None else initial_step_m
        sweeps = 0
        windows = self._windows(m) if len(p) > 2 else []
        changes = [(k, k + 1) for k in range(1, len(p) - 2) if m[k] != m[k + 1]]  # take-off/landing and its fly neighbour
        self._headings = self._pricer.segment_headings(p, m)
        while step >= self._settings.min_step_m and sweeps < self._settings.max_sweeps and len(p) > 2 and not self._budget.spent:
            sweeps += 1
            improved = False
            for k in range(1, len(p) - 1):
                improved |= self._attempt(p, m, (k,), step, windows)
            if not improved:  # stuck at this step: the joint moves
                for ks in changes:
                    improved |= self._attempt(p, m, ks, step, windows)
            if not improved:
                step /= 2.0
        return p

    def _attempt(self, p: np.ndarray, m: np.ndarray, ks: tuple, step: float, windows: list) -> bool:
        """Move the waypoints ``ks`` (consecutive) together by the step that lowers the energy most
        among the valid ones; False if none does."""
        walks = any(m[k] == Mode.WALK.index for k in ks)
        directions = _PLANAR if walks else _SPATIAL  # walk waypoints stay on their surface
        run, lo, _ = windows[ks[0]]
        hi = windows[ks[-1]][2]
        heading = self._headings[run]
        # the same step from the same stretch prices and checks the same trials: it fails again
        attempt = (ks[0] - lo, len(ks), step, p[lo : hi + 1].tobytes(), m[lo : hi + 1].tobytes(), heading)
        if attempt in self._failed or self._budget.spent:
            return False
        self._budget.trials_left -= len(directions)
        window = p[lo : hi + 1].tolist()
        mw = m[lo : hi + 1].tolist()
        current = self._energy_J(window, mw, heading)
        shift = step * directions
        trials = [p[k] + shift for k in ks]
        energies = self._pricer.trial_energies_J(p[lo : hi + 1], m[lo : hi + 1], heading, tuple(k - lo for k in ks), np.stack(trials, axis=1))
        # validity is the expensive part: check candidates cheapest first, stop at the first valid one
        for i in np.argsort(energies):
            if energies[i] >= current:
                break
            if self._move_ok(p, m, ks, [t[i] for t in trials]):
                for k, t in zip(ks, trials):
                    p[k] = t[i]
                self._headings = self._pricer.segment_headings(p, m)
                return True
        self._failed.add(attempt)
        return False

    def _move_ok(self, p: np.ndarray, m: np.ndarray, ks: tuple, moved: list) -> bool:
        """The moved waypoints are valid states and every edge they touch is valid."""
        if not all(self._state_ok(q, m[k]) for k, q in zip(ks, moved)):
            return False
        pts = [p[ks[0] - 1], *moved, p[ks[-1] + 1]]
        idx = [ks[0] - 1, *ks, ks[-1] + 1]
        return all(self._edge_ok(pts[i], m[idx[i]], pts[i + 1], m[idx[i + 1]]) for i in range(len(pts) - 1))

    def refine(self, positions_m: np.ndarray, modes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A valid path of no more energy, with the same start, goal and mode sequence (runs may merge).

        Stops early, with the best path so far, once ``max_checks`` edge checks, ``max_trials`` trial
        moves (or ``time_s``) are spent."""
        self._budget = _Budget(self._settings)
        self._edges.clear()  # answers free of the budget would make a call depend on the ones before it
        self._failed.clear()
        p = np.asarray(positions_m, dtype=float).copy()
        m = np.asarray(modes).copy()
        p, m = self.shortcut(p, m)
        p = self.local_moves(p, m, self._settings.initial_step_m)
        for _ in range(self._settings.corner_rounds):
            cut = self.cut_corners(p, m)
            if cut is None:
                break
            p, m = cut
            p = self.local_moves(p, m, self._settings.initial_step_m * CUT_RESTART_STEP)
        return self.shortcut(p, m)

    def cut_corners(self, p: np.ndarray, m: np.ndarray) -> Optional[tuple[np.ndarray, np.ndarray]]:
        """Round the flights' corners: each fly waypoint (from the goal back, so the indices before
        it stay) is replaced by two, a distance s back along each of its edges (s a share CUT_SHARES
        of the shorter edge), by the valid cut that lowers the path's energy most; None if no cut
        does.  The flight controller slows down at a corner by its turning angle, so two gentler
        corners can be quicker than one sharp one, which moving waypoints alone cannot find."""
        cut_any = False
        for k in range(len(p) - 2, 0, -1):
            if m[k] == Mode.WALK.index:
                continue
            pl, ml = p.tolist(), m.tolist()
            current = self._energy_J(pl, ml)
            back, ahead = p[k - 1] - p[k], p[k + 1] - p[k]
            shorter = min(np.linalg.norm(back), np.linalg.norm(ahead))
            if shorter <= 0.0:
                continue
            cuts = []  # (energy, two new points)
            for share in CUT_SHARES:
                s = share * shorter
                q1 = p[k] + s * back / np.linalg.norm(back)
                q2 = p[k] + s * ahead / np.linalg.norm(ahead)
                energy = self._energy_J(pl[:k] + [q1.tolist(), q2.tolist()] + pl[k + 1 :], ml[:k] + [ml[k], ml[k]] + ml[k + 1 :])
                if energy < current:
                    cuts.append((energy, q1, q2))
            cuts.sort(key=lambda c: c[0])
            fly = m[k]
            for _, q1, q2 in cuts:
                if (
                    self._state_ok(q1, fly) and self._state_ok(q2, fly)
                    and self._edge_ok(p[k - 1], m[k - 1], q1, fly) and self._edge_ok(q1, fly, q2, fly) and self._edge_ok(q2, fly, p[k + 1], m[k + 1])
                ):
                    p, m = np.vstack([p[:k], q1, q2, p[k + 1 :]]), np.concatenate([m[:k], [fly, fly], m[k + 1 :]])
                    cut_any = True
                    break
        return (p, m) if cut_any else None
