"""Refinement CPU with the incremental pricer against pricing every trial from scratch, one process.

    python benchmarks/refine_pricing.py [--repeats 3] [--plan-repeats 3]

Per case, the A* path (what the planner hands to refinement) is refined twice per repeat: with ``costs.energy.PathPricer``
(a trial move re-prices only the segments it touches and, in a flight, the profile edges and speeds
it reaches) and with a baseline that prices every trial path from scratch with ``path_energy`` (the
whole flight profile, as before any memo).  The two must give the same path bit for bit; then where a
refinement's CPU time goes (pricing, validity checks, the rest) and how many of its pricer calls repeat a
path priced before in it (the hits a memo of trial prices by geometry would have).  Then the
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


class _Timed:
    """The refiner's pricer, with the time of its calls and the distinct paths it was asked about."""

    def __init__(self, pricer, keys: bool):
        self.pricer, self.spent_s, self.calls = pricer, 0.0, 0
        self.keys = set() if keys else None  # recording them costs about 3 us a call: a run of its own

    def total_J(self, points, modes, heading_in=None):
        if self.keys is not None:
            self.keys.add((tuple(map(tuple, points)), tuple(modes), heading_in))
        t = time.perf_counter()
        energy = self.pricer.total_J(points, modes, heading_in)
        self.spent_s += time.perf_counter() - t
        self.calls += 1
        return energy

    def segment_headings(self, positions, modes):
        t = time.perf_counter()
        headings = self.pricer.segment_headings(positions, modes)
        self.spent_s += time.perf_counter() - t
        return headings


def _split(planner, settings, p0, m0, keys: bool = False) -> dict:
    """Where one refinement's time goes: pricing, validity checks (edges and states), the rest;
    the trials priced, and how many pricer calls repeat a path already asked about (what a memo of
    trial prices by geometry could answer, with ``keys``).  Wall-clock timers (perf_counter: a CPU-time
    clock costs a system call, microseconds, per reading), so the split is of the timed run's wall time."""
    refiner = PathRefiner(planner.world, planner.shape, planner.energy, planner.modes, settings)
    timed = refiner._pricer = _Timed(refiner._pricer, keys)
    checks = [0.0, 0]

    def timer(check):
        def timed_check(*args):
            t = time.perf_counter()
            ok = check(*args)
            checks[0] += time.perf_counter() - t
            checks[1] += 1
            return ok

        return timed_check

    refiner._edge_ok, refiner._state_ok = timer(refiner._edge_ok), timer(refiner._state_ok)
    t = time.perf_counter()
    refiner.refine(p0, m0)
    total = time.perf_counter() - t
    trials = settings.max_trials - refiner._budget.trials_left
    return {"total_s": total, "pricing_s": timed.spent_s, "calls": timed.calls, "repeats": None if timed.keys is None else timed.calls - len(timed.keys),
            "checks_s": checks[0], "checks": checks[1], "trials": trials}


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
        s = sorted((_split(planner, settings, p0, m0) for _ in range(args.repeats)), key=lambda r: r["total_s"])[args.repeats // 2]
        rest = s["total_s"] - s["pricing_s"] - s["checks_s"]
        repeats = _split(planner, settings, p0, m0, keys=True)["repeats"]
        print(f"    where it goes (timed run, wall): {s['total_s'] * 1e3:.0f} ms = pricing {s['pricing_s'] * 1e3:.0f} ms ({s['calls']} calls, "
              f"{s['pricing_s'] / s['calls'] * 1e6:.1f} us each; {s['trials']} trial moves) + checks {s['checks_s'] * 1e3:.0f} ms "
              f"({s['checks']} edge and state checks) + the rest {rest * 1e3:.0f} ms; calls repeating a path already priced: "
              f"{repeats} ({repeats / s['calls']:.1%})")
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
