"""Planned against simulated energy: env A, B, C and generated worlds (issue 10's acceptance).

    python benchmarks/plan_vs_sim.py [--worlds env_a,env_b,env_c] [--generated 5] [--json FILE] [--set k=v ...]

Each world is planned with the packaged (calibrated) costs and tracked with ``mmplan simulate``'s
stack (RG on); printed per world: whether the goal was reached, summary.json ``energy_ratio``
(simulated / planned), every plan segment's simulated / planned ratio, and walking J/m planned
against simulated (``energy_budget.walk_J_per_m``).  Targets: ratio in [0.95, 1.05], every segment
within +-10%, goal reached.

Generated worlds: ``benchmarks/site_world.py`` (20 x 20 x 8 m, 8 boxes, 30% walkable) at seeds
200, 201, ..., keeping the first ``--generated`` whose plan both walks and flies (each a start and
goal on the ground, the goal in the far corner).  Deterministic: the same seeds, the same plans.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from site_world import site_world  # noqa: E402

from mmplan import load_experiment  # noqa: E402
from mmplan.config import experiment_from_dict  # noqa: E402
from mmplan.planner import plan  # noqa: E402
from mmplan.sim.tracking import simulate_experiment  # noqa: E402

GENERATED_SEED0 = 200
RATIO_BAND = 0.05
SEGMENT_BAND = 0.10


def generated(k: int, overrides: list[str]):
    raw = site_world(GENERATED_SEED0 + k, (20.0, 20.0, 8.0), 8, 0.3)
    raw["name"] = f"gen{k}"
    return experiment_from_dict(raw, f"gen{k}.yaml", overrides)


def needs_both(result) -> bool:
    b = result.breakdown
    return result.solved and b.walk_m > 0 and b.fly_m > 0 and b.transitions >= 1


def run(experiment, out: Path) -> dict:
    t = time.perf_counter()
    result = plan(experiment)
    plan_s = time.perf_counter() - t
    rep = simulate_experiment(experiment, result, out, progress=False, figures=False)
    segs = rep.energy_budget["segments"]
    seg_ratios = [s["simulated_J"] / s["planned_J"] if s["planned_J"] > 0 else float("nan") for s in segs]
    walk = rep.energy_budget["walk_J_per_m"]
    row = {
        "world": experiment.name,
        "reached": rep.reached,
        "planned_J": rep.planned_energy_J,
        "simulated_J": rep.energy_J,
        "energy_ratio": rep.energy_ratio,
        "segments": [{"mode": s["mode"], "length_m": s["length_m"], "planned_J": s["planned_J"], "simulated_J": s["simulated_J"], "ratio": r} for s, r in zip(segs, seg_ratios)],
        "walk_J_per_m": walk,
        "plan_s": plan_s,
        "sim_wall_s": rep.wall_time_s,
    }
    row["ok"] = bool(
        rep.reached and abs(rep.energy_ratio - 1) <= RATIO_BAND and all(abs(r - 1) <= SEGMENT_BAND for r in seg_ratios)
    )
    return row


def show(row: dict) -> None:
    segs = "  ".join(f"{s['mode']} {s['length_m']:.1f} m {s['ratio']:.3f}" for s in row["segments"])
    w = row["walk_J_per_m"]
    print(
        f"{row['world']:6s} reached {str(row['reached']):5s} planned {row['planned_J']:9.1f} J simulated {row['simulated_J']:9.1f} J"
        f" ratio {row['energy_ratio']:.3f} | walk J/m planned {w['planned']:.1f} simulated {w['simulated']:.1f}"
        f" | {'ok' if row['ok'] else 'OUTSIDE'}\n        segments (sim/plan): {segs}",
        flush=True,
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", default="env_a,env_b,env_c")
    parser.add_argument("--generated", type=int, default=5)
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a field in every experiment")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in [w for w in args.worlds.split(",") if w]:
            rows.append(run(load_experiment(ROOT / "configs" / f"{name}.yaml", args.set), Path(tmp) / name))
            show(rows[-1])
        k, found = 0, 0
        while found < args.generated and k < 10 * args.generated + 20:
            e = generated(k, args.set)
            k += 1
            if not needs_both(plan(e)):
                print(f"gen{k - 1}: skipped (its plan does not both walk and fly)", flush=True)
                continue
            found += 1
            rows.append(run(e, Path(tmp) / e.name))
            show(rows[-1])
    ok = sum(r["ok"] for r in rows)
    ratios = [r["energy_ratio"] for r in rows]
    print(f"{ok} of {len(rows)} worlds within the targets; energy_ratio from {min(ratios):.3f} to {max(ratios):.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0 if ok == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
