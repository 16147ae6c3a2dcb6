"""Energy refinement of a roadmap path: shortcuts, then local waypoint moves.

A* finds the cheapest path *on the roadmap*, whose random nodes rarely sit
where the continuum optimum takes off, clears an obstacle or lands.  With
flight some seventy times dearer per metre than walking (the calibrated
model), those few metres of extra flight dominate the energy.  Refinement
keeps the path's mode sequence and improves it in two ways, accepting a
change only when every edge it creates passes the same validity rules as a
roadmap edge (``edge_rejection``; the length limit R applies to roadmap
construction, not here) and the path's directed energy strictly falls:

1. shortcut — from each waypoint, jump to the farthest later waypoint whose
   direct edge is valid and cheaper than the stretch it replaces;
2. local moves — compass search: each interior waypoint tries a step of
   ±s along each axis (walk waypoints within their surface, fly waypoints
   in 3-D) and keeps the best valid improvement; s halves after a sweep that
   improves nothing, down to ``min_step_m``.

Both are deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mmplan.costs.energy import EnergyModel, edge_energy_J
from mmplan.modes import Mode
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.validity import edge_rejection, state_rejection
from mmplan.world import World


@dataclass(frozen=True)
class RefineSettings:
    initial_step_m: float = 0.5
    min_step_m: float = 0.02
    max_sweeps: int = 200


class PathRefiner:
    def __init__(self, world: World, shape: RobotShape, energy: EnergyModel, modes, settings: RefineSettings = RefineSettings()):
        self._world = world
        self._shape = shape
        self._energy = energy
        self._modes = tuple(modes)
        self._settings = settings

    def _edge_ok(self, p_a, m_a: int, p_b, m_b: int) -> bool:
        return (
            edge_rejection(self._world, self._shape, np.inf, self._modes, p_a, Mode.from_index(m_a), p_b, Mode.from_index(m_b), sweep_with_fcl=False)
            is None
        )

    def _energy_J(self, p: np.ndarray, m: np.ndarray) -> float:
        return sum(edge_energy_J(self._energy, p[i], int(m[i]), p[i + 1], int(m[i + 1])) for i in range(len(p) - 1))

    def shortcut(self, p: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        keep = [0]
        i = 0
        while i < len(p) - 1:
            nxt = i + 1
            for j in range(len(p) - 1, i + 1, -1):
                direct = self._energy_J(p[[i, j]], m[[i, j]])
                if direct < self._energy_J(p[i : j + 1], m[i : j + 1]) and self._edge_ok(p[i], m[i], p[j], m[j]):
                    nxt = j
                    break
            keep.append(nxt)
            i = nxt
        return p[keep], m[keep]

    def local_moves(self, p: np.ndarray, m: np.ndarray) -> np.ndarray:
        """Compass search: try ±step along each axis at every interior waypoint, keep the best valid
        improvement; halve the step after a sweep that improves nothing."""
        p = p.copy()
        step = self._settings.initial_step_m
        sweeps = 0
        while step >= self._settings.min_step_m and sweeps < self._settings.max_sweeps and len(p) > 2:
            sweeps += 1
            improved = False
            for k in range(1, len(p) - 1):
                axes = 2 if m[k] == Mode.WALK.index else 3  # a walk waypoint stays on its surface
                window = p[k - 1 : k + 2].copy()
                best = self._energy_J(window, m[k - 1 : k + 2])
                best_point = None
                for axis in range(axes):
                    for sign in (1.0, -1.0):
                        trial = p[k].copy()
                        trial[axis] += sign * step
                        window[1] = trial
                        e = self._energy_J(window, m[k - 1 : k + 2])
                        if e < best and self._move_ok(p, m, k, trial):
                            best, best_point = e, trial
                if best_point is not None:
                    p[k] = best_point
                    improved = True
            if not improved:
                step /= 2.0
        return p

    def _move_ok(self, p: np.ndarray, m: np.ndarray, k: int, trial: np.ndarray) -> bool:
        return (
            state_rejection(self._world, self._shape, trial, Mode.from_index(m[k])) is None
            and self._edge_ok(p[k - 1], m[k - 1], trial, m[k])
            and self._edge_ok(trial, m[k], p[k + 1], m[k + 1])
        )

    def refine(self, positions_m: np.ndarray, modes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A valid path of no more energy, with the same start, goal and mode sequence (runs may merge)."""
        p = np.asarray(positions_m, dtype=float).copy()
        m = np.asarray(modes).copy()
        p, m = self.shortcut(p, m)
        p = self.local_moves(p, m)
        return self.shortcut(p, m)
