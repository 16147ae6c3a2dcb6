"""Refinement and whole plans of an earlier commit against this tree: CPU times, and whether the plans are the same.

    python benchmarks/refine_compare.py --rev COMMIT [--worlds env_a,env_b,env_c,gen20] [--repeats 3] [--json FILE]

The commit's package is unpacked as ``benchmarks/build_compare.py`` does it, and each run is a fresh
process: the commit's code (on PYTHONPATH) and this tree's, alternating, so both see the same machine
load.  Worlds as ``benchmarks/optimality_gap.py`` names them, each with the paper's parameters (300/300
nodes, R = 4 m, refinement, no improvement rounds) and with the defaults (``auto`` nodes, the default
improvement rounds).  Per world and settings: the CPU time of refining the A* path (the median of
``--repeats`` refinements of it in the process), the CPU time of the whole plan, and the plan's energy,
waypoints and improvement-round energies (bit for bit: floats as hex, positions hashed); at the end,
whether every answer matched and the ratio of the median refinement CPU times.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from build_compare import run_child, unpack  # beside this script

HERE = Path(__file__).resolve().parent
SAME = ("refined_md5", "energy_hex", "waypoints_md5", "modes", "rounds_hex")


def one(name: str, settings: str, repeats: int) -> dict:
    sys.path.insert(0, str(HERE))
    import numpy as np
    from optimality_gap import with_planner, world
    from refine_pricing import _astar_path

    import mmplan.planner
    from mmplan.config import PlannerConfig
    from mmplan.planner import MultiModalPlanner, plan
    from mmplan.refine import PathRefiner, RefineSettings

    e = world(name)
    if settings == "paper":
        e = with_planner(e, walk_nodes=300, fly_nodes=300, radius=4.0, improve=0)
    else:
        e = e.model_copy(update={"planner": PlannerConfig(seed=e.planner.seed)})
    first = e.model_copy(update={"planner": e.planner.model_copy(update={"improve": 0})})
    planner = MultiModalPlanner.from_experiment(first).build()
    p0, m0 = _astar_path(planner, first)
    refine_cpu = []
    for _ in range(repeats):
        refiner = PathRefiner(planner.world, planner.shape, planner.energy, planner.modes, RefineSettings.from_config(first.planner))
        cpu = time.process_time()
        p, m = refiner.refine(p0, m0)
        refine_cpu.append(time.process_time() - cpu)
    cpu = time.process_time()
    r = plan(e)
    plan_cpu = time.process_time() - cpu
    positions = np.array([w.position for w in r.waypoints], float)
    return {
        "code": str(Path(mmplan.planner.__file__).parent),
        "refine_cpu_s": statistics.median(refine_cpu),
        "plan_cpu_s": plan_cpu,
        "refined_md5": hashlib.md5(p.tobytes() + m.tobytes()).hexdigest(),
        "energy_J": r.energy_J,
        "energy_hex": float(r.energy_J).hex(),
        "waypoints_md5": hashlib.md5(positions.tobytes()).hexdigest(),
        "modes": [str(w.mode) for w in r.waypoints],
        "rounds_hex": [float(x["energy_J"]).hex() for x in r.improvement],
    }


def run(name: str, settings: str, repeats: int, pythonpath: str | None) -> dict:
    return run_child(__file__, ["--one", name, "--settings", settings, "--repeats", str(repeats)], pythonpath, f"{name} ({settings})")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rev", help="the earlier commit (required)")
    parser.add_argument("--worlds", default="env_a,env_b,env_c,gen20")
    parser.add_argument("--repeats", type=int, default=3, help="refinements of the A* path per process")
    parser.add_argument("--runs", type=int, default=2, help="processes per code, world and settings")
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--one", help=argparse.SUPPRESS)
    parser.add_argument("--settings", default="paper", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one, args.settings, args.repeats)))
        return 0
    if not args.rev:
        parser.error("--rev is required")
    rows, all_same = [], True
    with tempfile.TemporaryDirectory() as tmp:
        old_site = unpack(args.rev, Path(tmp))
        print(f"{'world':>6s} {'settings':>8s} {'code':>5s} {'refine CPU':>10s} {'plan CPU':>8s} {'energy [J]':>11s}  load average")
        for name in args.worlds.split(","):
            for settings in ("paper", "defaults"):
                for _ in range(args.runs):
                    for label, path in (("old", str(old_site)), ("new", None)):
                        load = os.getloadavg()[0]
                        r = dict(run(name, settings, args.repeats, path), world=name, settings=settings, label=label, load=load)
                        rows.append(r)
                        print(f"{name:>6s} {settings:>8s} {label:>5s} {r['refine_cpu_s']:10.3f} {r['plan_cpu_s']:8.2f} {r['energy_J']:11.3f}  {load:.1f}", flush=True)
                mine = [r for r in rows if r["world"] == name and r["settings"] == settings]
                same = all(r[k] == mine[0][k] for r in mine for k in SAME)
                all_same &= same
                ratio = statistics.median(r["refine_cpu_s"] for r in mine if r["label"] == "old") / statistics.median(r["refine_cpu_s"] for r in mine if r["label"] == "new")
                print(f"{name:>6s} {settings:>8s} same refined path and plan: {same}; median refine CPU old / new = {ratio:.2f}", flush=True)
    print(f"every plan the same: {all_same}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
