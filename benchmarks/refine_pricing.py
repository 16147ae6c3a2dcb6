"""Refinement CPU with the compiled pricer against the Python ones, one process.

    python benchmarks/refine_pricing.py [--repeats 3] [--plan-repeats 3]

Per case, the A* path (what the planner hands to refinement) is refined three times per repeat:
with the compiled pricer (``costs.compiled_price``, the default where it applies), with the Python
``costs.energy.PathPricer`` (the baseline: a trial move re-prices only the segments it touches and,
in a flight, the profile edges and speeds it reaches) and with every trial path priced from scratch
by ``path_energy``.  All three must give the same path bit for bit; then where a refinement's CPU
time goes (pricing, validity checks, the rest) with each of the first two, and how many pricer
calls repeat a path priced before in it (the hits a memo of trial prices by geometry would have).
Then the whole flight-only plan of env A (``mmplan plan configs/env_a.yaml --set
'planner.modes=[fly]'``: refinement and four improvement rounds) is timed.  CPU times
(process_time), medians.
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

    def trial_energies_J(self, points, modes, heading_in, ks, moved):
        out = []
        for trial in moved:
            q = np.array(points, dtype=float)
            q[list(ks)] = trial
            out.append(self.total_J(q, modes, heading_in))
        return np.array(out)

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


PRICERS = ("compiled", "python", "from scratch")


def _refiner(planner, settings, pricer: str) -> PathRefiner:
    refiner = PathRefiner(planner.world, planner.shape, planner.energy, planner.modes, settings, compiled=pricer == "compiled")
    if pricer == "from scratch":
        refiner._pricer = _FromScratch(planner.energy)
    return refiner


def _refine_cpu(planner, settings, p0, m0, pricer: str):
    refiner = _refiner(planner, settings, pricer)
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

    def trial_energies_J(self, points, modes, heading_in, ks, moved):
        if self.keys is not None:
            for trial in moved.tolist():
                q = points.tolist()
                for k, x in zip(ks, trial):
                    q[k] = x
                self.keys.add((tuple(map(tuple, q)), tuple(modes.tolist()), heading_in))
        t = time.perf_counter()
        energies = self.pricer.trial_energies_J(points, modes, heading_in, ks, moved)
        self.spent_s += time.perf_counter() - t
        self.calls += len(moved)
        return energies

    def segment_headings(self, positions, modes):
        t = time.perf_counter()
        headings = self.pricer.segment_headings(positions, modes)
        self.spent_s += time.perf_counter() - t
        return headings


def _split(planner, settings, p0, m0, pricer: str, keys: bool = False) -> dict:
    """Where one refinement's time goes: pricing, validity checks (edges and states), the rest;
    the trials priced, and how many pricer calls repeat a path already asked about (what a memo of
    trial prices by geometry could answer, with ``keys``).  Wall-clock timers (perf_counter: a CPU-time
    clock costs a system call, microseconds, per reading), so the split is of the timed run's wall time."""
    refiner = _refiner(planner, settings, pricer)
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
        times = {k: [] for k in PRICERS}
        paths = {}
        for _ in range(args.repeats):
            for pricer in PRICERS:
                t, paths[pricer] = _refine_cpu(planner, settings, p0, m0, pricer)
                times[pricer].append(t)
        cpu = {k: statistics.median(v) for k, v in times.items()}
        same = len(set(paths.values())) == 1
        print(f"{name}: refine CPU {cpu['compiled'] * 1e3:.0f} ms compiled, {cpu['python'] * 1e3:.0f} ms Python (baseline, "
              f"{cpu['python'] / cpu['compiled']:.2f}x), every trial from scratch {cpu['from scratch'] * 1e3:.0f} ms; same path from all three: {same}")
        for pricer in PRICERS[:2]:
            s = sorted((_split(planner, settings, p0, m0, pricer) for _ in range(args.repeats)), key=lambda r: r["total_s"])[args.repeats // 2]
            rest = s["total_s"] - s["pricing_s"] - s["checks_s"]
            repeats = _split(planner, settings, p0, m0, pricer, keys=True)["repeats"]
            print(f"    {pricer}, where it goes (timed run, wall): {s['total_s'] * 1e3:.0f} ms = pricing {s['pricing_s'] * 1e3:.0f} ms ({s['calls']} paths, "
                  f"{s['pricing_s'] / s['calls'] * 1e6:.1f} us each; {s['trials']} trial moves) + checks {s['checks_s'] * 1e3:.0f} ms "
                  f"({s['checks']} edge and state checks) + the rest {rest * 1e3:.0f} ms; paths repeating one already priced: "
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
