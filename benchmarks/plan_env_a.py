"""Roadmap build and query time for environment A at the paper's parameters.

    python benchmarks/plan_env_a.py [configs/env_a.yaml] [--repeats 5]

Prints nodes, edges, where the build time goes, the query time, and the
ratio against a baseline run in the same process: the same roadmap with every
edge decided inside OMPL's motion-validator callback by fcl (no vectorised
pre-pass).  The paper's parameters (N_w = N_f = 300, R = 4 m, as env A's file
sets them) are run with refinement and without improvement rounds; the
planner's defaults (improvement rounds on) are timed too.  The paper's
implementation took 12.1 s for 500 nodes and 30,920 edges (Table I).
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from mmplan import load_experiment  # noqa: E402
from mmplan.planner import MultiModalPlanner  # noqa: E402

STAGES = ("sampling", "neighbours", "state_checks", "motion_checks", "costs", "ompl_roadmap", "query", "refine", "improve")


def run_once(experiment, batch_edges: bool):
    t, cpu = time.perf_counter(), time.process_time()
    planner = MultiModalPlanner.from_experiment(experiment, batch_edges=batch_edges).build()
    result = planner.query(experiment.start, experiment.goal)
    wall, cpu = time.perf_counter() - t, time.process_time() - cpu
    out = dict(result.timing_s, wall=wall, cpu=cpu, energy=result.energy_J, nodes=result.roadmap.n_nodes, edges=result.roadmap.n_edges, checks=planner.motion_checks)
    del planner
    gc.collect()
    return out


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("experiment", nargs="?", default=str(ROOT / "configs" / "env_a.yaml"))
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    defaults = load_experiment(args.experiment)
    experiment = defaults.model_copy(update={"planner": defaults.planner.model_copy(update={"improve": 0})})
    run_once(experiment, True)  # warm-up: imports, fcl and OMPL first-use costs
    runs = [run_once(experiment, True) for _ in range(args.repeats)]
    baseline = run_once(experiment, False)
    med = {k: statistics.median(r[k] for r in runs) for k in STAGES + ("roadmap", "total", "wall", "cpu")}
    r0 = runs[0]
    p = experiment.planner
    print(f"{experiment.name}: N_w = {p.walk_nodes}, N_f = {p.fly_nodes}, R = {p.radius:g} m, seed {p.seed}")
    print(f"roadmap: {r0['nodes']} nodes, {r0['edges']} edges; path energy {r0['energy']:.1f} J")
    print(f"median of {args.repeats} runs:")
    labels = {
        "sampling": "node sampling (incl. fcl state checks)",
        "neighbours": "neighbour search (k-d tree, radius R)",
        "state_checks": "room-to-transform checks",
        "motion_checks": "edge validity (vectorised exact sweep)",
        "costs": "edge energies",
        "ompl_roadmap": f"OMPL PRM growRoadmap ({r0['checks']['table']} checkMotion + motionCost callbacks)",
        "query": "query: connect start/goal (fcl) + A*",
        "refine": "path refinement (shortcuts + compass search)",
        "improve": "improvement rounds (none at the paper's parameters)",
    }
    for k in STAGES:
        print(f"  {labels[k]:62s} {med[k] * 1e3:8.1f} ms  {100 * med[k] / med['total']:5.1f}%")
    print(f"  {'total (build + query + refinement)':62s} {med['total'] * 1e3:8.1f} ms")
    print(f"  {'process CPU time of the same (what other load hardly changes)':62s} {med['cpu'] * 1e3:8.1f} ms")
    print(f"baseline, fcl inside OMPL's callbacks ({baseline['checks']['fcl']} fcl edge checks): {baseline['total']:.2f} s,"
          f" same energy: {baseline['energy'] == r0['energy']}")
    print(f"speed-up over the baseline: {baseline['total'] / med['total']:.1f}x")
    print(f"against the paper's 12.1 s (500 nodes, 30,920 edges): {12.1 / med['total']:.0f}x less time here (different machine and graph)")
    print(f"target <= 0.3 s: {'met' if med['total'] <= 0.3 else 'NOT met'} in wall time, {'met' if med['cpu'] <= 0.3 else 'NOT met'} in CPU time")
    improved = [run_once(defaults, True) for _ in range(args.repeats)]
    med_i = statistics.median(r["total"] for r in improved)
    cpu_i = statistics.median(r["cpu"] for r in improved)
    print(f"with the defaults ({defaults.planner.improve} improvement rounds of {defaults.planner.improve_samples} samples):"
          f" {improved[0]['energy']:.1f} J, total {med_i:.3f} s, CPU {cpu_i:.3f} s (median of {args.repeats})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
