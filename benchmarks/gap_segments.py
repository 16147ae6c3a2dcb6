"""Where the defaults lose to the 0.25 m grid: both paths priced segment by segment, and both tracked.

    python benchmarks/gap_segments.py [--world configs/env_a.yaml] [--no-simulate]

For the experiment's default plan and the same-geometry grid's path (``mmplan.bench.table1.run_grid``,
the reference of ``benchmarks/optimality_gap.py``) it prints each segment's energy terms and the
seconds in the air, then, unless ``--no-simulate``, the energy the ROM spends tracking each path
(``mmplan simulate``'s stack, RG on), the largest tilt in flight against ``simulation.fly.max_tilt_rad``
and how far the base point strays from the planned flight polylines (take-off climb and approach point
included).  A gap the simulation shares, flown within the tilt limit and close to the plan, is a better
path, not a cost-model artefact.  The grid takes minutes per world.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

import numpy as np  # noqa: E402

from mmplan import load_experiment  # noqa: E402
from mmplan.bench.table1 import run_grid  # noqa: E402
from mmplan.costs.energy import EnergyModel, edge_walks, flight_polyline, runs_of, segment_breakdowns  # noqa: E402
from mmplan.modes import Mode  # noqa: E402
from mmplan.planner import plan  # noqa: E402
from mmplan.sim.state_machine import PHASES, Phase  # noqa: E402


def show(name: str, model: EnergyModel, result) -> None:
    b = result.breakdown
    print(f"{name}: {result.energy_J:.1f} J (walk {b.walk_J:.1f}, fly {b.fly_J:.1f} in {b.fly_s:.2f} s), {len(result.waypoints)} waypoints")
    for s, part in zip(result.segments(), segment_breakdowns(model, result.positions(), result.mode_indices())):
        print(
            f"  {s.mode.value:4s} {s.length_m:6.2f} m {part.total_J:8.1f} J  walk {part.walk_J:7.1f} fly {part.fly_J:7.1f} "
            f"({part.fly_s:5.2f} s) climb {part.climb_J:5.1f} transition {part.transition_J:6.1f} turn {part.turn_J:5.1f}  "
            f"{s.last - s.first} edges"
        )


def _flight_polylines(result, profile) -> list[np.ndarray]:
    """The planned base-point polyline of each flight, as the controller flies it (``flight_polyline``)."""
    pos, modes = result.positions(), result.mode_indices()
    out = []
    for walks, i, j in runs_of(edge_walks(modes[:-1], modes[1:])):
        if not walks:
            out.append(np.array(flight_polyline(pos[i : j + 1], modes[i] == Mode.WALK.index, modes[j] == Mode.WALK.index, profile)))
    return out


def _off_polyline_m(q: np.ndarray, polylines: list) -> np.ndarray:
    """Distance of each point of q (n, 3) to the nearest polyline."""
    best = np.full(len(q), np.inf)
    for poly in polylines:
        for a, b in zip(poly[:-1], poly[1:]):
            d = b - a
            t = np.clip((q - a) @ d / max(float(d @ d), 1e-18), 0.0, 1.0)
            best = np.minimum(best, np.linalg.norm(q - a - t[:, None] * d, axis=1))
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", default=str(ROOT / "configs" / "env_a.yaml"))
    parser.add_argument("--no-simulate", action="store_true")
    args = parser.parse_args()
    e = load_experiment(args.world)
    model = EnergyModel.from_config(e.costs)
    ours = plan(e)
    _, grid = run_grid(e)
    show("defaults", model, ours)
    show("grid 0.25 m", model, grid)
    print(f"gap: {100 * (ours.energy_J / grid.energy_J - 1):+.2f}%")
    if not args.no_simulate:
        from mmplan.sim.tracking import simulate_experiment

        with tempfile.TemporaryDirectory() as out:
            for name, result in (("defaults", ours), ("grid 0.25 m", grid)):
                rep = simulate_experiment(e, result, Path(out) / name.split()[0], progress=False, figures=False)
                rec = np.load(rep.files["trajectory"])
                flying = rec["phase"] == PHASES.index(Phase.FLY)
                x = rec["x"][flying]
                tilt = np.arccos(np.clip(np.cos(x[:, 3]) * np.cos(x[:, 4]), -1.0, 1.0))
                off = _off_polyline_m(rec["base_W"][flying], _flight_polylines(result, e.costs.flight_profile))
                print(
                    f"{name}: planned {rep.planned_energy_J:.1f} J, simulated {rep.energy_J:.1f} J ({rep.energy_ratio:.3f}), reached {rep.reached}; "
                    f"in flight: tilt up to {tilt.max():.3f} rad (limit {e.simulation.fly.max_tilt_rad}), {off.max():.3f} m off the planned polylines at most"
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
