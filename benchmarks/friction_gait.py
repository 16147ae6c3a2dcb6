"""The RG-limited gait per friction (issue 14, item 3): fastest trot and turn the walker with the
reference governor holds inside the pyramid, and its energy per metre, for a range of mu_c.

    python benchmarks/friction_gait.py [EXP.yaml] [--mu 0.54,0.4,0.3,0.25,0.2,0.17,0.15] [--trials]

Prints one row per mu_c (``sim.friction_gait``: trials of 4 s from standing on a flat surface of
that friction, and a stop from each speed, RG on) and the YAML of ``simulation.walk.friction_gait`` for the walkable rows.
``--trials`` also prints every trial (violations, min margin, max slip, achieved speed and yaw rate).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from mmplan import load_experiment  # noqa: E402
from mmplan.config_power import PowerModelConfig  # noqa: E402
from mmplan.sim.friction_gait import gait_limit  # noqa: E402

SPEEDS = (0.3, 0.2, 0.15, 0.1, 0.05)
YAW_RATES = (0.15, 0.3, 0.45, 0.6)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("experiment", nargs="?", default=str(ROOT / "configs" / "env_a.yaml"))
    ap.add_argument("--mu", default="0.54,0.4,0.3,0.25,0.2,0.17,0.15")
    ap.add_argument("--trials", action="store_true")
    args = ap.parse_args()
    exp = load_experiment(args.experiment)
    print(f"{'mu_c':>6} {'walkable':>8} {'speed [m/s]':>11} {'turn [rad/s]':>12} {'J/m':>6} {'trials':>6} {'time [s]':>8}")
    rows = []
    for mu in (float(m) for m in args.mu.split(",")):
        t0 = time.process_time()
        # energy_per_m_J is joint work under the mechanical power model (simulation.walk.friction_gait says so)
        lim, trials = gait_limit(exp.model, exp.simulation, mu, SPEEDS, YAW_RATES, power_model=PowerModelConfig(kind="mechanical"))
        print(f"{mu:6.3f} {str(lim.walkable):>8} {lim.speed_mps:11.2f} {lim.yaw_rate_radps:12.2f} {lim.energy_per_m_J:6.2f} {len(trials):6d} {time.process_time() - t0:8.1f}", flush=True)
        if args.trials:
            for t in trials:
                kind = "stop" if t.stop else f"w {t.yaw_rate_cmd_radps:.2f}"
                print(f"       v {t.speed_cmd_mps:.2f} {kind}: {t.violations} violations, min margin {t.min_margin_N:.4f} N, "
                      f"max slip {t.max_slip_mps:.3f} m/s, achieved {t.speed_mps:.3f} m/s {t.yaw_rate_radps:.3f} rad/s, {t.energy_per_m_J:.2f} J/m, "
                      f"{'holds' if t.holds(exp.simulation) else 'fails'}")
        if lim.walkable:
            rows.append(lim)
    print("\nsimulation:\n  walk:\n    friction_gait:")
    for r in sorted(rows, key=lambda r: r.mu_kinetic):
        print(f"      - {{mu_kinetic: {r.mu_kinetic:g}, speed_mps: {r.speed_mps:g}, yaw_rate_radps: {r.yaw_rate_radps:g}, energy_per_m_J: {r.energy_per_m_J:.2f}}}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
