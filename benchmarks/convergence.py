"""The convergence study (paper section III-B) with the grid baseline run in the same process.

    nice python benchmarks/convergence.py [--spec configs/sweeps/convergence.yaml] [--workers 2]
        [--scheduler tcp://HOST:PORT] [--grid-json docs/bench-data/table1_env_a.json]

Runs (or resumes) the sweep, runs the 0.25 m grid on the spec's base
experiment here (unless --grid-json gives a Table I result), and prints
energy mean/spread and compute time per (R, N_w = N_f), each setting's
speed-up over the grid, and the fastest settings within 1% of the grid's
energy; writes the two PNG plots into the results directory.  Equivalent to
``mmplan bench convergence`` with the same options.
"""

import sys

from mmplan.bench.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", "convergence", *sys.argv[1:]]))
