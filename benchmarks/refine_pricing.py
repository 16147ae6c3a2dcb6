"""Refinement CPU with the incremental pricer against pricing every trial from scratch, one process.

    python benchmarks/refine_pricing.py [--repeats 3] [--plan-repeats 3]

Per case, the A* path (what the planner hands to refinement) is refined twice per repeat: with ``costs.energy.PathPricer``
(a trial move re-prices only the segments it touches and, in a flight, the profile edges and speeds
it reaches) and with a baseline that prices every trial path from scratch with ``path_energy`` (the
whole flight profile, as before any memo).  The two must give the same path bit for bit.  Then the
whole flight-only plan of env A (``mmplan plan configs/env_a.yaml --set 'planner.modes=[fly]'``:
refinement and four improvement rounds) is timed.  CPU times (process_time), medians.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from mmplan import load_experiment  # noqa: E402
from mmplan.costs.energy import path_energy, segment_headings  # noqa: E402
from mmplan.planner import MultiModalPlanner  # noqa: E402
from mmplan.refine import PathRefiner, RefineSettings  # noqa: E402

CASES = {
    "env_a (paper's parameters)": ("env_a.yaml", []),
    "env_a flight only": ("env_a.yaml", ["planner.modes=[fly]"]),
    "env_c": ("env_c.yaml", []),
}


class _FromScratch:
    """The pricer's interface, every path priced whole by the plain functions."""

    def __init__(self, model):
        self.model = model

    def total_J(self, points, modes, heading_in=None):
        return path_energy(self.model, np.array(points), np.array(modes), heading_in).total_J

    def segment_headings(self, positions, modes):
        return segment_headings(self.model, positions, modes)


def _astar_path(planner, e) -> tuple[np.ndarray, np.ndarray]:
    """The path the planner hands to refinement (A*'s, before the result adds start and goal poses)."""
    seen = []

    def record(positions, modes):
        seen.append((positions.copy(), modes.copy()))
        return positions, modes

    planner._refine = record
    planner.query(e.start, e.goal)
    del planner._refine
    return seen[0]


def _refine_cpu(planner, settings, p0, m0, from_scratch: bool):
    refiner = PathRefiner(planner.world, planner.shape, planner.energy, planner.modes, settings)
    if from_scratch:
        refiner._pricer = _FromScratch(planner.energy)
    cpu = time.process_time()
    p, m = refiner.refine(p0, m0)
    return time.process_time() - cpu, p.tobytes() + m.tobytes()


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--plan-repeats", type=int, default=3)
    args = parser.parse_args()
    for name, (config, overrides) in CASES.items():
        e = load_experiment(ROOT / "configs" / config, overrides + ["planner.improve=0"])
        planner = MultiModalPlanner.from_experiment(e).build()
        p0, m0 = _astar_path(planner, e)
        settings = RefineSettings.from_config(e.planner)
        times = {False: [], True: []}
        paths = {}
        for _ in range(args.repeats):
            for from_scratch in (True, False):
                t, paths[from_scratch] = _refine_cpu(planner, settings, p0, m0, from_scratch)
                times[from_scratch].append(t)
        new, old = statistics.median(times[False]), statistics.median(times[True])
        print(f"{name}: refine CPU {new * 1e3:.0f} ms, every trial from scratch {old * 1e3:.0f} ms, {old / new:.2f}x; same path: {paths[True] == paths[False]}")
    e = load_experiment(ROOT / "configs" / "env_a.yaml", ["planner.modes=[fly]"])
    cpus, walls = [], []
    for _ in range(args.plan_repeats):
        t, cpu = time.perf_counter(), time.process_time()
        r = MultiModalPlanner.from_experiment(e).build().query(e.start, e.goal)
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - cpu)
    print(f"env_a flight-only plan (refinement + {e.planner.improve} improvement rounds): {r.energy_J:.1f} J, "
          f"median of {args.plan_repeats}: {statistics.median(walls):.2f} s wall, {statistics.median(cpus):.2f} s CPU")
    return 0


if __name__ == "__main__":
    sys.exit(main())
