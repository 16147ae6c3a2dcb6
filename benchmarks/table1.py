"""The paper's Table I on this machine: MM-PRM against the 0.25 m uniform grid, one process.

    python benchmarks/table1.py [configs/env_a.yaml] [--z-max Z] [--json out.json]

Prints the table beside the paper's figures, the speed-up of the MM-PRM over
the grid measured in this run, and whether this issue's goal is met: at least
10x faster than the grid with energy within 2% of the grid's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from mmplan import load_experiment  # noqa: E402
from mmplan.bench.table1 import format_table1, run_table1  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("experiment", nargs="?", default=str(ROOT / "configs" / "env_a.yaml"))
    parser.add_argument("--spacing", type=float, default=0.25)
    parser.add_argument("--z-max", type=float, default=None)
    parser.add_argument("--json")
    args = parser.parse_args()
    table = run_table1(load_experiment(args.experiment), args.spacing, args.z_max)
    print(format_table1(table))
    fast = min(table.speedup, table.speedup_cpu) >= 10.0
    close = abs(table.energy_gap) <= 0.02
    print(f"goal (>= 10x faster than the grid): {'met' if fast else 'NOT met'} ({table.speedup:.1f}x wall, {table.speedup_cpu:.1f}x CPU)")
    print(f"goal (energy within 2% of the grid): {'met' if close else 'NOT met'} ({100 * table.energy_gap:+.2f}%)")
    if args.json:
        Path(args.json).write_text(json.dumps(table.to_dict(), indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
