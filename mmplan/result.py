"""What a planning query returns: ``PlanResult`` and its JSON form.

The JSON keys are a stable, documented interface (README, "Result JSON").
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mmplan.costs.energy import EnergyBreakdown, edge_walks
from mmplan.fileio import write_json_atomic
from mmplan.modes import Mode

SOLVED = "solved"
NO_PATH = "no_path"


@dataclass(frozen=True)
class Waypoint:
    position: np.ndarray  # (3,) m, base point (z = feet height)
    yaw: float  # rad, heading about +z
    mode: Mode

    def to_dict(self) -> dict:
        return {"position": [float(v) for v in self.position], "yaw": float(self.yaw), "mode": self.mode.value}


@dataclass(frozen=True)
class Roadmap:
    """The MM-PRM graph: node base points, Mode.index per node, undirected edges (i, j)."""

    positions: np.ndarray  # (n, 3) m
    modes: np.ndarray  # (n,) Mode.index
    edges: np.ndarray  # (m, 2) node indices

    @property
    def n_nodes(self) -> int:
        return len(self.positions)

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    def count(self, mode: Mode) -> int:
        return int(np.count_nonzero(self.modes == mode.index))

    def to_dict(self) -> dict:
        return {
            "nodes": self.n_nodes,
            "edges": self.n_edges,
            "walk_nodes": self.count(Mode.WALK),
            "fly_nodes": self.count(Mode.FLY),
        }


@dataclass(frozen=True)
class Segment:
    """A maximal run of consecutive edges in one locomotion mode."""

    mode: Mode
    first: int  # waypoint index where it starts
    last: int  # waypoint index where it ends
    length_m: float


@dataclass(frozen=True)
class PlanResult:
    status: str  # SOLVED or NO_PATH
    message: str
    energy_J: float  # directed energy of the waypoints (= breakdown.total_J), nan without a path
    breakdown: EnergyBreakdown
    waypoints: tuple[Waypoint, ...]
    roadmap: Roadmap
    timing_s: dict
    cost_model: dict
    robot: dict
    seed: int
    modes: tuple[Mode, ...]
    experiment: str = ""
    roadmap_weight_J: float = float("nan")  # Σ of PRM's symmetric edge weights along A*'s roadmap path
    roadmap_energy_J: float = float("nan")  # directed energy of A*'s roadmap path, before refinement
    improvement: tuple = ()  # per round (0: the first path): {"round", "energy_J", "nodes", "time_s"}
    # s, the path's duration at the planner's speeds: {"total", "walk", "fly", "transformations"}; empty without a path
    time_to_goal_s: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    @property
    def solved(self) -> bool:
        return self.status == SOLVED

    def positions(self) -> np.ndarray:
        return np.array([w.position for w in self.waypoints]).reshape(-1, 3)

    def mode_indices(self) -> np.ndarray:
        return np.array([w.mode.index for w in self.waypoints], dtype=np.int64)

    def segments(self) -> list[Segment]:
        """Edges grouped into walk and fly runs (an edge with a fly end is flown)."""
        out: list[Segment] = []
        for i in range(len(self.waypoints) - 1):
            a, b = self.waypoints[i], self.waypoints[i + 1]
            mode = Mode.WALK if edge_walks(a.mode.index, b.mode.index) else Mode.FLY
            length = float(np.linalg.norm(b.position - a.position))
            if out and out[-1].mode is mode:
                prev = out[-1]
                out[-1] = Segment(mode, prev.first, i + 1, prev.length_m + length)
            else:
                out.append(Segment(mode, i, i + 1, length))
        return out

    def to_dict(self) -> dict:
        b = self.breakdown
        return {
            "experiment": self.experiment,
            "status": self.status,
            "message": self.message,
            "energy_J": None if not self.solved else float(self.energy_J),
            "energy_breakdown": {
                "walk_J": b.walk_J + b.walk_run_J + b.turn_J,
                "walk_distance_J": b.walk_J,
                "walk_start_stop_J": b.walk_run_J,
                "walk_turn_J": b.turn_J,
                "fly_J": b.fly_J + b.climb_J,
                "fly_cruise_J": b.fly_J,
                "fly_climb_J": b.climb_J,
                "fly_time_s": b.fly_s,
                "transition_J": b.transition_J,
                "transitions": b.transitions,
            },
            "distance_m": {"walk": b.walk_m, "fly": b.fly_m},
            "time_to_goal_s": dict(self.time_to_goal_s) if self.solved else None,
            "roadmap_path_energy_J": None if not self.solved else float(self.roadmap_energy_J),
            "waypoints": [w.to_dict() for w in self.waypoints],
            "roadmap": self.roadmap.to_dict(),
            "timing_s": dict(self.timing_s),
            "cost_model": self.cost_model,
            "robot": self.robot,
            "modes": [m.value for m in self.modes],
            "seed": self.seed,
            "improvement": [dict(r) for r in self.improvement],
            **({"extra": self.extra} if self.extra else {}),
        }

    def write_json(self, path: str | Path) -> None:
        """Write atomically (a reader never sees half a file), as strictly valid JSON."""
        write_json_atomic(path, self.to_dict())
