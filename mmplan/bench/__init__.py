"""Benchmarks of the MM-PRM: the paper's uniform-grid baseline (Table I), a
planner comparison, the convergence study and resumable sweeps (process pool or
Dask).  ``mmplan.bench.cli.register`` adds their commands to ``mmplan``."""
