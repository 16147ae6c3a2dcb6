"""Real-time factor of the whole environment-A tracking run (plan, then simulate).

    python benchmarks/sim_env_a.py [configs/env_a.yaml] [--out DIR] [--ablation] [--reference-s 10]

Plans env A, builds (or loads from the cache) the compiled model and control
libraries and prints how long that took, tracks the plan on the reduced-order
model with the reference governor on and prints simulated time, wall time, the
real-time factor (simulated seconds per wall-clock second; summary.json
``real_time_factor``), goal error, energy against the plan and the friction /
collision checks.  ``--ablation`` runs the same plan again with the RG switched
off.  ``--reference-s`` (default 10; 0 skips it) then runs the first seconds of
the same mission twice more in this process, through the compiled loop and
through the reference Python loop (``track_path(..., compiled=False)``), and
prints the ratio of their CPU times.  Timings vary with machine load (2 shared
cores here); the CPU-time ratio much less.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from mmplan import load_experiment  # noqa: E402
from mmplan.planner import plan  # noqa: E402
from mmplan.sim.control_compiled import control_functions  # noqa: E402
from mmplan.sim.rom_codegen import model_functions  # noqa: E402
from mmplan.sim.tracking import PlannedPath, boxes_of_world, build_rom, simulate_experiment, surfaces_of_world, track_path  # noqa: E402


def row(rep) -> dict:
    f, c = rep.friction, rep.collision
    return {
        "RG": "on" if rep.rg_enabled else "off",
        "reached": rep.reached,
        "goal error [m]": f"{rep.goal_error_m:.3f}",
        "sim time [s]": f"{rep.sim_time_s:.1f}",
        "wall [s]": f"{rep.wall_time_s:.2f}",
        "RTF": f"{rep.real_time_factor:.1f}",
        "CPU [s]": f"{rep.cpu_time_s:.2f}",
        "RTF (CPU)": f"{rep.sim_time_s / rep.cpu_time_s:.1f}" if rep.cpu_time_s > 0 else "-",
        "energy [J]": f"{rep.energy_J:.1f}",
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


def reference_ratio(experiment, path: PlannedPath, seconds: float) -> None:
    """CPU time of the first ``seconds`` of the mission: compiled loop against the reference Python loop."""
    cpu = {}
    for compiled in (True, False):
        rom = build_rom(experiment.model, experiment.simulation, surfaces_of_world(experiment.world))
        c0 = time.process_time()
        rec, _ = track_path(rom, experiment.simulation, path.waypoints, boxes_of_world(experiment.world), max_time_s=seconds, compiled=compiled)
        cpu[compiled] = (time.process_time() - c0, rec.stats.sim_time_s, rec.stats.phases)
    (c_s, sim_s, phases), (r_s, _, _) = cpu[True], cpu[False]
    print(
        f"first {sim_s:.1f} s of the mission ({' > '.join(phases)}), CPU time: compiled {c_s:.2f} s (RTF {sim_s / c_s:.1f}), "
        f"reference Python loop {r_s:.2f} s (RTF {sim_s / r_s:.1f}): {r_s / c_s:.1f}x"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("experiment", nargs="?", default=str(ROOT / "configs" / "env_a.yaml"))
    ap.add_argument("--out", default=str(ROOT / "out" / "bench_sim_env_a"))
    ap.add_argument("--ablation", action="store_true", help="also run with the reference governor off")
    ap.add_argument("--reference-s", type=float, default=10.0, help="seconds of the mission to time against the reference Python loop (0: skip)")
    args = ap.parse_args()
    experiment = load_experiment(args.experiment)
    result = plan(experiment)
    if not result.solved:
        print(result.message, file=sys.stderr)
        return 1
    print(f"plan: {len(result.waypoints)} waypoints, {result.energy_J:.0f} J, {result.breakdown.transitions} transitions")
    rom = build_rom(experiment.model, experiment.simulation, surfaces_of_world(experiment.world))
    n_sub = max(1, int(round(1.0 / experiment.simulation.control_rate_Hz / rom.dt)))
    t0 = time.perf_counter()
    control_functions(rom.n_surf, rom.cfg.integrator, rom.cfg.ground.foot_contact, n_sub)  # builds the model library alongside when it is missing
    model_functions(rom.n_surf, rom.cfg.integrator, rom.cfg.ground.foot_contact)
    print(f"compiled libraries ready in {time.perf_counter() - t0:.1f} s (built and cached on first use, loaded afterwards)")
    reports = [simulate_experiment(experiment, result, Path(args.out) / "rg_on", rg_enabled=True)]
    if args.ablation:
        reports.append(simulate_experiment(experiment, result, Path(args.out) / "rg_off", rg_enabled=False))
    rows = [row(r) for r in reports]
    for key in rows[0]:
        print(f"{key:>24}: " + "   ".join(f"{str(r[key]):>12}" for r in rows))
    if args.reference_s > 0:
        reference_ratio(experiment, PlannedPath.of(result), args.reference_s)
    return 0 if all(r.reached for r in reports) else 1


if __name__ == "__main__":
    raise SystemExit(main())
