"""The site roadmap build of an earlier commit against this tree: CPU times, and whether the answers are the same.

    python benchmarks/build_compare.py --rev COMMIT [--nodes 5000,10000,20000] [--repeats 2] [--seed 1]

The commit's package is unpacked (``git archive``) into a temporary directory laid out as
pyproject.toml's ``package-dir`` installs it, and each run is a fresh process: the commit's code
(on PYTHONPATH) and this tree's, alternating, so both see the same machine load.  World and
settings as ``benchmarks/scaling.py`` (``site_world.py`` at ``--seed``, N/2 walk + N/2 fly nodes,
R = 4 m, refinement on, no improvement rounds).  Per run: build and total CPU, the roadmap's
edges (count and a hash of the sorted edge list), OMPL's checkMotion calls, A*'s path weight, the
refined energy, a hash of the waypoints and peak RSS; at the end, per N, whether every answer
matched and the ratio of the median build CPU times.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SAME = ("edges", "edges_md5", "weight_J", "energy_J", "waypoints_md5")


def one(n: int, seed: int) -> dict:
    sys.path.insert(0, str(HERE))
    import numpy as np
    from site_world import site_world

    import mmplan.planner
    from mmplan.config import experiment_from_dict
    from mmplan.planner import MultiModalPlanner

    e = experiment_from_dict(site_world(seed, planner={"walk_nodes": n // 2, "fly_nodes": n // 2, "improve": 0, "seed": 0}), "site.yaml")
    cpu = time.process_time()
    planner = MultiModalPlanner.from_experiment(e).build()
    build_cpu = time.process_time() - cpu
    r = planner.query(e.start, e.goal)
    total_cpu = time.process_time() - cpu
    edges = np.sort(planner.edges, axis=1)
    edges = edges[np.lexsort((edges[:, 1], edges[:, 0]))]
    return {
        "code": str(Path(mmplan.planner.__file__).parent),
        "build_cpu_s": build_cpu,
        "total_cpu_s": total_cpu,
        "edges": int(len(edges)),
        "edges_md5": hashlib.md5(edges.astype(np.int64).tobytes()).hexdigest(),
        "check_motion_calls": int(planner.motion_checks["table"]),
        "weight_J": r.roadmap_weight_J,
        "energy_J": r.energy_J,
        "waypoints_md5": hashlib.md5(np.array([w.position for w in r.waypoints], float).tobytes()).hexdigest(),
        "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def unpack(rev: str, into: Path) -> Path:
    """The package of commit ``rev`` under ``into``, laid out as pyproject.toml's package-dir says."""
    tree = into / "tree"
    tree.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    package_dir = tomllib.loads((tree / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    site = into / "site"
    for package, folder in sorted(package_dir.items()):
        target = site.joinpath(*package.split("."))
        target.parent.mkdir(parents=True, exist_ok=True)
        target.symlink_to(tree / folder, target_is_directory=True)
    return site


def run_child(script: str, args: list[str], pythonpath: str | None, what: str) -> dict:
    """The JSON that ``script`` prints last when run with ``args`` in a fresh process, with ``pythonpath``'s
    code imported first (the earlier commit's; None: this tree's); a failure ends the benchmark naming ``what``."""
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    proc = subprocess.run([sys.executable, script, *args], capture_output=True, text=True, env=env, cwd=tempfile.gettempdir())
    if proc.returncode != 0:
        raise SystemExit(f"{what}: {proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else proc.returncode}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run(n: int, seed: int, pythonpath: str | None) -> dict:
    return run_child(__file__, ["--one", str(n), "--seed", str(seed)], pythonpath, f"N = {n}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rev", help="the earlier commit (required)")
    parser.add_argument("--nodes", default="5000,10000,20000")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one, args.seed)))
        return 0
    if not args.rev:
        parser.error("--rev is required")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        old_site = unpack(args.rev, Path(tmp))
        print(f"{'nodes':>6s} {'code':>5s} {'build CPU':>9s} {'total CPU':>9s} {'edges':>8s} {'checkMotion':>11s} {'RSS [MB]':>8s}  load average")
        for n in [int(v) for v in args.nodes.split(",")]:
            for _ in range(args.repeats):
                for label, path in (("old", str(old_site)), ("new", None)):
                    load = os.getloadavg()[0]
                    r = dict(run(n, args.seed, path), nodes=n, label=label, load=load)
                    rows.append(r)
                    print(f"{n:6d} {label:>5s} {r['build_cpu_s']:9.2f} {r['total_cpu_s']:9.2f} {r['edges']:8d} {r['check_motion_calls']:11d} {r['peak_rss_MB']:8.0f}  {load:.1f}", flush=True)
            old = [r for r in rows if r["nodes"] == n and r["label"] == "old"]
            new = [r for r in rows if r["nodes"] == n and r["label"] == "new"]
            same = all(r[k] == old[0][k] for r in old + new for k in SAME)
            ratio = statistics.median(r["build_cpu_s"] for r in old) / statistics.median(r["build_cpu_s"] for r in new)
            print(f"{n:6d} same edges, weights, path and energy: {same}; median build CPU old / new = {ratio:.2f}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
