"""Planning time and memory against roadmap size on a site-scale world.

    python benchmarks/scaling.py [--nodes 1000,2000,5000,10000,20000] [--seed 1] [--json FILE] [--plot PNG]

World: ``benchmarks/site_world.py`` at ``--seed``, 50 x 50 x 10 m with 100 boxes (30% walkable).
Each size runs in a fresh process (its own peak memory, no warm caches), with N/2 walk and N/2 fly
nodes, R = 4 m, refinement on and no improvement rounds (reported separately in the output of
``mmplan plan``).  Per size: candidate and valid edges, wall and CPU time by stage, peak RSS, and
build time per valid edge (flat when build time grows no faster than the edge count); then the
query's own CPU time (start and goal joined to the roadmap, A*) and that of ``--queries`` more
queries on the same roadmap between seeded ground walk nodes at least 30 m apart.

``--baseline`` also times, in this process, the vectorised edge check of the 2,000-node roadmap's
candidate edges without the broad phase (every edge against every box, as before) against the
same check with it: the ratio of the two.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def one(n: int, seed: int, queries: int) -> dict:
    import numpy as np
    from site_world import site_world

    from mmplan.config import PoseConfig, experiment_from_dict
    from mmplan.modes import Mode
    from mmplan.planner import MultiModalPlanner

    e = experiment_from_dict(site_world(seed, planner={"walk_nodes": n // 2, "fly_nodes": n // 2, "improve": 0, "seed": 0}), "site.yaml")
    t, cpu = time.perf_counter(), time.process_time()
    planner = MultiModalPlanner.from_experiment(e).build()
    build_cpu = time.process_time() - cpu
    astar, query_cpu = planner._astar, []

    def timed(*args):  # the query proper: start and goal joined to the roadmap, then A*
        c = time.process_time()
        found = astar(*args)
        query_cpu.append(time.process_time() - c)
        return found

    planner._astar = timed
    r = planner.query(e.start, e.goal)
    wall, cpu = time.perf_counter() - t, time.process_time() - cpu
    checks = int(planner.motion_checks["table"])  # checkMotion calls: each milestone's R-ball (and this query's)
    # more queries on the same roadmap: between ground walk nodes at least 30 m apart, drawn with a fixed seed
    ground = planner.nodes.positions_m[(planner.nodes.modes == Mode.WALK.index) & (planner.nodes.positions_m[:, 2] == 0.0)]
    rng, more = np.random.default_rng(0), []
    while len(more) < queries:
        a, b = ground[rng.integers(0, len(ground), 2)]
        if np.linalg.norm(b - a) >= 30.0:
            q = planner.query(PoseConfig(position=a.tolist()), PoseConfig(position=b.tolist()))
            more.append({"solved": q.solved, "query_s": q.timing_s["query"], "query_cpu_s": query_cpu[-1]})
    return {
        "nodes": n,
        "edges": int(r.roadmap.n_edges),
        "candidate_edges": checks,
        "status": r.status,
        "energy_J": r.energy_J if r.solved else None,
        "timing_s": r.timing_s,
        "wall_s": wall,
        "cpu_s": cpu,
        "build_cpu_s": build_cpu,
        "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "query_cpu_s": query_cpu[0],
        "more_queries": more,
    }


def baseline(seed: int) -> str:
    import numpy as np
    from scipy.spatial import cKDTree
    from site_world import site_world

    import mmplan.world as W
    from mmplan.config import experiment_from_dict
    from mmplan.planner import MultiModalPlanner
    from mmplan.statespaces.sampler import draw_nodes

    e = experiment_from_dict(site_world(seed), "site.yaml")
    p = MultiModalPlanner.from_experiment(e)
    nodes = draw_nodes(p.world, p.shape, 1000, 1000, np.random.default_rng(0))
    pairs = cKDTree(nodes.positions_m).query_pairs(4.0, output_type="ndarray")
    a, b = nodes.positions_m[pairs[:, 0]], nodes.positions_m[pairs[:, 1]]
    body = p.shape.fly
    args = (body.length_m / 2, body.width_m / 2, body.clearance_m, body.height_m)
    cpu = time.process_time()
    fast = W.swept_boxes_collide(p.world, a, b, *args)
    fast_s = time.process_time() - cpu
    k = p.world.n_boxes
    cpu = time.process_time()
    dense = np.zeros(len(a), bool)
    for start in range(0, len(a), 512):  # every edge against every box
        sl = slice(start, start + 512)
        m = len(a[sl])
        e_idx, k_idx = np.repeat(np.arange(m), k), np.tile(np.arange(k), m)
        hit = W._swept_pairs(a[sl][e_idx], b[sl][e_idx], p.world.box_center_m[k_idx], p.world.box_half_m[k_idx], *args)
        dense[sl] = np.bincount(e_idx[hit], minlength=m) > 0
    dense_s = time.process_time() - cpu
    same = bool(np.array_equal(fast, dense))
    return (
        f"edge check of {len(a)} candidate edges x {k} collision boxes (2,000 nodes): every pair {dense_s:.2f} s CPU,"
        f" broad phase {fast_s:.3f} s CPU: {dense_s / fast_s:.0f}x faster, same answers: {same}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", default="1000,2000,5000,10000,20000")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--plot", metavar="PNG")
    parser.add_argument("--baseline", action="store_true")
    parser.add_argument("--queries", type=int, default=5, help="more start/goal queries on each roadmap (query time against N)")
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one, args.seed, args.queries)))
        return 0
    if args.baseline:
        print(baseline(args.seed), flush=True)
    rows = []
    print(f"{'nodes':>6s} {'edges':>8s} {'checks':>8s} {'wall [s]':>8s} {'CPU [s]':>8s} {'build CPU':>9s} {'us/edge':>7s} {'RSS [MB]':>8s}  stages (wall s)")
    for n in [int(v) for v in args.nodes.split(",")]:
        proc = subprocess.run([sys.executable, __file__, "--one", str(n), "--seed", str(args.seed), "--queries", str(args.queries)], capture_output=True, text=True)
        if proc.returncode != 0:
            print(f"{n:6d} failed: {proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else proc.returncode}")
            continue
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        rows.append(r)
        t = r["timing_s"]
        stages = ", ".join(f"{k} {t[k]:.2f}" for k in ("sampling", "motion_checks", "costs", "ompl_roadmap", "query", "refine"))
        per_edge = 1e6 * r["build_cpu_s"] / max(r["edges"], 1)
        print(f"{n:6d} {r['edges']:8d} {r['candidate_edges']:8d} {r['wall_s']:8.2f} {r['cpu_s']:8.2f} {r['build_cpu_s']:9.2f} {per_edge:7.1f} {r['peak_rss_MB']:8.0f}  {stages}  {r['status']}", flush=True)
        if r["more_queries"]:
            q = r["more_queries"]
            print(f"{'':6s} query CPU (connect + A*): {r['query_cpu_s']:.3f} s; {len(q)} more queries (>= 30 m apart, {sum(x['solved'] for x in q)} solved):"
                  f" median {statistics.median(x['query_cpu_s'] for x in q):.3f} s CPU, {statistics.median(x['query_s'] for x in q):.3f} s wall", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    if args.plot and rows:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        n = [r["nodes"] for r in rows]
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.loglog(n, [r["build_cpu_s"] for r in rows], "o-", label="build CPU time [s]")
        ax.loglog(n, [r["cpu_s"] for r in rows], "s-", label="total CPU time [s] (build + query + refinement)")
        ax.loglog(n, [statistics.median([r["query_cpu_s"]] + [q["query_cpu_s"] for q in r["more_queries"]]) for r in rows], "d-", color="tab:red", label="query CPU time [s] (connect + A*, median)")
        ax2 = ax.twinx()
        ax2.loglog(n, [r["edges"] for r in rows], "^--", color="tab:green", label="valid edges")
        ax2.set_ylabel("edges")
        ax.set_xlabel("roadmap nodes N")
        ax.set_ylabel("time [s]")
        ax.set_title("Site 50 x 50 x 10 m, 100 boxes: time and edges against N")
        lines = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
        labels = ax.get_legend_handles_labels()[1] + ax2.get_legend_handles_labels()[1]
        ax.legend(lines, labels, loc="upper left", fontsize=8)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
    return 0


if __name__ == "__main__":
    sys.exit(main())
