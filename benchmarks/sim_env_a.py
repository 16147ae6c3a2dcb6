"""Real-time factor of the whole environment-A tracking run (plan, then simulate).

    python benchmarks/sim_env_a.py [configs/env_a.yaml] [--out DIR] [--ablation]

Plans env A, tracks it on the reduced-order model with the reference governor
on and prints simulated time, wall time, the real-time factor (simulated
seconds per wall-clock second), goal error, energy against the plan and the
friction / collision checks.  ``--ablation`` runs the same plan again with the
RG switched off and prints both side by side.  Timings vary with machine load
(2 shared cores here).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from mmplan import load_experiment  # noqa: E402
from mmplan.planner import plan  # noqa: E402
from mmplan.sim.tracking import simulate_experiment  # noqa: E402


def row(rep) -> dict:
    f, c = rep.friction, rep.collision
    return {
        "RG": "on" if rep.rg_enabled else "off",
        "reached": rep.reached,
        "goal error [m]": f"{rep.goal_error_m:.3f}",
        "sim time [s]": f"{rep.sim_time_s:.1f}",
        "wall [s]": f"{rep.wall_time_s:.1f}",
        "RTF": f"{rep.real_time_factor:.2f}",
        "energy [J]": f"{rep.energy_J:.0f}",
        "planned [J]": f"{rep.planned_energy_J:.0f}",
        "sim/plan": f"{rep.energy_ratio:.3f}",
        "profile [J]": f"{rep.energy_budget['profile_J']:.0f}" if rep.energy_budget else "-",
        "sim/profile": f"{rep.energy_budget['simulated_over_profile']:.3f}" if rep.energy_budget else "-",
        "gait-stance violations": f"{f['gait_violations']}/{f['gait_stance_samples']}",
        "min margin [N]": f"{f['gait_min_margin_N']:.4f}",
        "slip samples": f['walk_slip_samples'],
        "all-contact violations": f"{f['all_violations']}/{f['all_stance_samples']}",
        "max slip [m/s]": f"{f['walk_max_slip_mps']:.3f}",
        "collision steps": c["collision_steps"],
        "max penetration [m]": f"{c['max_penetration_m']:.4f}",
        "obstacle clearance [m]": f"{c['min_clearance_obstacle_m']:.3f}",
        "platform clearance [m]": f"{c['min_clearance_walkable_m']:.3f}",
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("experiment", nargs="?", default=str(ROOT / "configs" / "env_a.yaml"))
    ap.add_argument("--out", default=str(ROOT / "out" / "bench_sim_env_a"))
    ap.add_argument("--ablation", action="store_true", help="also run with the reference governor off")
    args = ap.parse_args()
    experiment = load_experiment(args.experiment)
    result = plan(experiment)
    if not result.solved:
        print(result.message, file=sys.stderr)
        return 1
    print(f"plan: {len(result.waypoints)} waypoints, {result.energy_J:.0f} J, {result.breakdown.transitions} transitions")
    reports = [simulate_experiment(experiment, result, Path(args.out) / "rg_on", progress=sys.stderr.isatty(), rg_enabled=True)]
    if args.ablation:
        reports.append(simulate_experiment(experiment, result, Path(args.out) / "rg_off", progress=sys.stderr.isatty(), rg_enabled=False))
    rows = [row(r) for r in reports]
    for key in rows[0]:
        print(f"{key:>24}: " + "   ".join(f"{str(r[key]):>12}" for r in rows))
    return 0 if all(r.reached for r in reports) else 1


if __name__ == "__main__":
    raise SystemExit(main())
