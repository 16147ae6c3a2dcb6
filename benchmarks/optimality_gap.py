"""Energy gap to the same-geometry 0.25 m grid: the defaults and the paper's raw MM-PRM, per world.

    python benchmarks/optimality_gap.py [--worlds env_a,env_b,env_c,gen0,...] [--json FILE] [--grid-cache FILE]

Worlds: the shipped env A, B, C and generated ones (``genK``: ``benchmarks/site_world.py`` at seed
100 + K, 20 x 20 x 8 m with 8 boxes, 30% walkable).  gen0-gen4 were looked at when the default
``planner.refine_min_step_m`` was chosen, gen5-gen9 reported with it, gen10-gen19 used to choose the
improvement samples' rim share; gen20-gen24 (the default ``--worlds``) were not used for any tuning.
Per world:

- defaults: what a user gets without touching a knob (``auto`` node counts, refinement, improvement);
- paper raw: N_w = N_f = 300, R = 4 m, no refinement, no improvement (the paper's A* path);
- grid: every valid node of the 0.25 m lattice, 26-connected, the same checks, energy, A* and
  refinement (``mmplan.bench.table1.run_grid``), the reference.

The gap is energy / grid energy - 1.  Every run happens in this process, one after the other.
``--grid-cache FILE`` keeps the grid energies in a JSON file keyed by a hash of everything the
grid's answer depends on (world, robot, costs, start, goal, planner settings but the node counts,
radius and improvement), so runs that change only the MM-PRM defaults skip the grid (minutes per world).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from site_world import site_world  # noqa: E402

from mmplan import load_experiment  # noqa: E402
from mmplan.bench.table1 import run_grid  # noqa: E402
from mmplan.config import PlannerConfig, experiment_from_dict  # noqa: E402
from mmplan.planner import plan  # noqa: E402

GENERATED_SEED0 = 100


def world(name: str):
    if name.startswith("env_"):
        return load_experiment(ROOT / "configs" / f"{name}.yaml")
    k = int(name.removeprefix("gen"))
    return experiment_from_dict(site_world(GENERATED_SEED0 + k, (20.0, 20.0, 8.0), 8, 0.3), f"{name}.yaml")


def with_planner(e, **update):
    return e.model_copy(update={"planner": e.planner.model_copy(update=update)})


def grid_key(e) -> str:
    planner = e.planner.model_dump(mode="json", exclude={"walk_nodes", "fly_nodes", "walk_density_per_m2", "fly_density_per_m3", "radius", "improve", "improve_samples", "improve_time_s"})
    what = {"world": e.world.model_dump(mode="json"), "robot": e.robot.model_dump(mode="json"), "costs": e.costs.model_dump(mode="json"),
            "start": e.start.model_dump(mode="json"), "goal": e.goal.model_dump(mode="json"), "planner": planner}
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", default="env_a,env_b,env_c,gen20,gen21,gen22,gen23,gen24")
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--grid-cache", metavar="FILE")
    args = parser.parse_args()
    cache_path = Path(args.grid_cache) if args.grid_cache else None
    cache = json.loads(cache_path.read_text()) if cache_path and cache_path.exists() else {}
    rows = []
    for name in args.worlds.split(","):
        e = world(name)
        defaults = e.model_copy(update={"planner": PlannerConfig(seed=e.planner.seed)})
        paper = with_planner(e, walk_nodes=300, fly_nodes=300, radius=4.0, refine=False, improve=0)
        t = time.perf_counter()
        d = plan(defaults)
        d_s = time.perf_counter() - t
        p = plan(paper)
        key = f"{name}:{grid_key(e)}"
        if key not in cache:
            t = time.perf_counter()
            _, g = run_grid(e)
            cache[key] = {"grid_J": g.energy_J, "grid_s": time.perf_counter() - t}
            if cache_path:
                cache_path.write_text(json.dumps(cache, indent=1, sort_keys=True) + "\n")
        grid_J, g_s = cache[key]["grid_J"], cache[key]["grid_s"]
        row = {
            "world": name,
            "grid_J": grid_J,
            "grid_s": g_s,
            "defaults_J": d.energy_J,
            "defaults_s": d_s,
            "defaults_nodes": d.roadmap.n_nodes,
            "defaults_gap": d.energy_J / grid_J - 1.0 if d.solved else None,
            "paper_raw_J": p.energy_J if p.solved else None,
            "paper_raw_gap": p.energy_J / grid_J - 1.0 if p.solved else None,
        }
        rows.append(row)
        fmt = lambda v: "  no path" if v is None else f"{100 * v:+8.2f}%"  # noqa: E731
        print(
            f"{name:6s} grid {grid_J:9.1f} J ({g_s:5.1f} s)  defaults {d.energy_J:9.1f} J {fmt(row['defaults_gap'])} "
            f"({d.roadmap.n_nodes} nodes, {d_s:.2f} s)  paper raw {fmt(row['paper_raw_gap'])}",
            flush=True,
        )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
