"""Real-time factor of the reduced-order model: simulated seconds per wall-clock second.

Runs a 10 s closed-loop trot (sim/gait.py, controller at 1 kHz, compiled end to
end); for the control-loop use case, the same number of ``rom.advance`` calls
a Python controller would make (one per 1 ms control period, the input held);
and the tracking loop's walking (sim/control_walk.py with the RG, 500 Hz) on a
straight walk with a turn, through the compiled blocks and through the
reference Python loop, with the ratio of their CPU times.  The compiled
libraries are built (or loaded from the cache) before timing.

    python benchmarks/rom_realtime.py [--integrator ros2|lie] [--dt 2e-4] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mmplan.config_model import ModelConfig
from mmplan.config_sim import SimulationConfig
from mmplan.sim.rom import ReducedOrderModel
from mmplan.sim.state_machine import waypoints_from_records
from mmplan.sim.tracking import build_rom, track_path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--integrator", default=None, help="ros2 (default), lie or rk4")
    ap.add_argument("--dt", type=float, default=None, help="integration step (s)")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    kw = {}
    if args.integrator:
        kw["integrator"] = args.integrator
    if args.dt:
        kw["dt_s"] = args.dt
    cfg = ModelConfig(**kw)
    rom = ReducedOrderModel(cfg)
    x0 = rom.standing_state(cfg.gait.body_height_m)[0]
    t0 = time.perf_counter()
    rom.trot_rollout(x0, cfg.gait, 0.01)  # build/compile or load the cached library
    print(f"model: {cfg.integrator}, dt = {cfg.dt_s} s; library ready in {time.perf_counter() - t0:.2f} s")

    best, best_cpu = float("inf"), float("inf")
    for _ in range(args.repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        ro = rom.trot_rollout(x0, cfg.gait, args.seconds)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    dist = float(np.hypot(*(ro.x[-1, :2] - ro.x[0, :2])))
    print(
        f"closed-loop trot {args.seconds:.0f} s ({dist:.2f} m): best wall {best:.3f} s -> real-time factor {args.seconds / best:.1f} "
        f"(CPU time {best_cpu:.3f} s -> {args.seconds / best_cpu:.1f}; the two differ when other jobs share the cores)"
    )

    n = int(round(cfg.gait.control_period_s / rom.dt))
    u = rom.trot_input(0.0, x0, cfg.gait)
    periods = int(round(args.seconds / cfg.gait.control_period_s))
    best_adv = float("inf")
    for _ in range(args.repeat):
        x = x0.copy()
        t0 = time.perf_counter()
        for _ in range(periods):
            x = rom.advance(x, u, n)
        best_adv = min(best_adv, time.perf_counter() - t0)
    print(
        f"advance() per {cfg.gait.control_period_s * 1e3:.0f} ms period ({n} steps): {best_adv / periods * 1e6:.1f} us a call "
        f"-> real-time factor {args.seconds / best_adv:.1f} (model only, no controller)"
    )

    # the tracking loop's walking controller: compiled blocks against the reference Python loop
    sim = SimulationConfig()
    walk = build_rom(cfg, sim, ((0.0, (-5.0, -5.0, 5.0, 5.0)),))
    wps = waypoints_from_records([{"position": p, "yaw": 0.0, "mode": "walk"} for p in ([0.0, 0.0, 0.0], [1.5, 0.0, 0.0], [1.5, 1.5, 0.0])])
    track_path(walk, sim, wps, max_time_s=0.1)  # build or load the control library
    cpu = {}
    for compiled in (True, False):
        best_c = float("inf")
        for _ in range(args.repeat if compiled else 1):
            c0 = time.process_time()
            rec, _ = track_path(walk, sim, wps, max_time_s=args.seconds, compiled=compiled)
            best_c = min(best_c, time.process_time() - c0)
        cpu[compiled] = (best_c, rec.stats.sim_time_s, rec.stats.control_steps)
    (c_s, sim_s, steps), (r_s, _, _) = cpu[True], cpu[False]
    print(
        f"tracking walk {sim_s:.1f} s at {sim.control_rate_Hz:.0f} Hz with the RG, CPU time: compiled {c_s / steps * 1e6:.0f} us a period "
        f"(real-time factor {sim_s / c_s:.1f}), reference Python loop {r_s / steps * 1e6:.0f} us (real-time factor {sim_s / r_s:.1f}): {r_s / c_s:.1f}x"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
