"""Planner comparison on env A: MM-PRM, flight-only MM-PRM, PRM*, RRT*, BIT* over seeds.

    python benchmarks/compare.py [configs/env_a.yaml] [--seeds 5] [--time 5] [--log cmp.log] [--json cmp.json]

Same state space, validity checker, edge rules and energy objective for all;
``--log`` writes an OMPL benchmark log (ompl_benchmark_statistics.py /
Planner Arena).  Equivalent to ``mmplan bench compare``.
"""

import sys

from mmplan.bench.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "compare", *sys.argv[1:]]))
