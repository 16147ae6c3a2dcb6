"""Command-line entry points of the benchmarks, added to ``mmplan`` by ``register``.

    mmplan bench table1 [EXPERIMENT] [--spacing 0.25] [--z-max Z] [--json FILE]
    mmplan bench compare [EXPERIMENT] [--seeds 5] [--time 5] [--planners ...] [--log FILE] [--json FILE]
    mmplan bench convergence [--spec SPEC] [--results DIR] [--workers N] [--scheduler tcp://...] [--grid-json FILE]
    mmplan sweep SPEC.yaml [--scheduler tcp://HOST:PORT] [--workers N] [--out DIR]

Errors are ``mmplan.errors.ConfigError`` one-liners naming the option and
its value (``mmplan``'s main prints them and exits 2).  Until ``mmplan`` calls
``register``, ``python -m mmplan.bench ...`` offers the same commands.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from mmplan.errors import ConfigError
from mmplan.fileio import check_output_dir, check_output_file, write_json_atomic

DEFAULT_EXPERIMENT = "configs/env_a.yaml"
DEFAULT_CONVERGENCE_SPEC = "configs/sweeps/convergence.yaml"


def _positive(name: str, value: float) -> None:
    if not (value > 0 and math.isfinite(value)):
        raise ConfigError(f"{name} {value}: must be > 0")


def cmd_table1(args) -> int:
    from mmplan.bench.table1 import format_table1, run_table1
    from mmplan.config import load_experiment

    _positive("--spacing", args.spacing)
    if args.z_max is not None:
        _positive("--z-max", args.z_max)
    experiment = load_experiment(args.experiment, args.set or [])
    if args.json is not None:
        check_output_file(args.json, "--json")
    print(f"running MM-PRM and the {args.spacing:g} m grid on {experiment.name} (the grid takes a while)...", file=sys.stderr)
    table = run_table1(experiment, args.spacing, args.z_max)
    print(format_table1(table))
    if args.json is not None:
        write_json_atomic(args.json, table.to_dict())
    return 0 if table.mm_prm.status == "solved" and table.grid.status == "solved" else 1


def cmd_compare(args) -> int:
    from mmplan.bench.compare import PLANNERS, format_comparison, run_compare, write_ompl_log
    from mmplan.config import load_experiment

    if args.seeds < 1:
        raise ConfigError(f"--seeds {args.seeds}: must be >= 1")
    if not 0 <= args.ompl_seed < 2**32:
        raise ConfigError(f"--ompl-seed {args.ompl_seed}: must be in 0..{2**32 - 1} (OMPL's seed is unsigned 32-bit)")
    _positive("--time", args.time)
    planners = tuple(p.strip() for p in args.planners.split(",") if p.strip()) if args.planners else PLANNERS
    experiment = load_experiment(args.experiment, args.set or [])
    for option, path in (("--log", args.log), ("--json", args.json)):
        if path is not None:
            check_output_file(path, option)

    def progress(run) -> None:
        e = f"{run.energy_J:.1f} J" if run.solved else "no path"
        print(f"  seed {run.seed} {run.planner:10s} {e:>12s}  {run.time_s:.2f} s", file=sys.stderr)

    comparison = run_compare(experiment, tuple(range(args.seeds)), planners, args.time, args.ompl_seed, progress)
    print(format_comparison(comparison))
    if args.log is not None:
        write_ompl_log(comparison, Path(args.log), experiment)
        print(f"OMPL benchmark log: {args.log} (ompl_benchmark_statistics {args.log} -d results.db)")
    if args.json is not None:
        write_json_atomic(args.json, comparison.to_dict())
    return 0


def cmd_convergence(args) -> int:
    from mmplan.bench.convergence import Study, format_study, group_settings, plot_study
    from mmplan.bench.sweep import load_results, load_spec, run_sweep
    from mmplan.config import load_experiment

    if not (0 <= args.tolerance < 1):
        raise ConfigError(f"--tolerance {args.tolerance}: must be in [0, 1) (a fraction of the grid's energy)")
    if args.z_max is not None:
        _positive("--z-max", args.z_max)
    spec, base = load_spec(args.spec)
    results = Path(args.results) if args.results is not None else (spec.out or Path("results") / "sweeps" / spec.name)
    check_output_dir(results, "--results")
    if args.plots is not None:
        check_output_dir(args.plots, "--plots")
    if args.json is not None:
        check_output_file(args.json, "--json")
    if not args.no_run:
        report = run_sweep(args.spec, results, scheduler=args.scheduler, workers=args.workers, progress=not args.no_progress)
        print(f"sweep: {report.ran} cells run, {report.skipped} already done, {len(report.failed)} failed, {report.wall_s:.1f} s", file=sys.stderr)
    if args.grid_json is not None:
        from mmplan.yamlfile import read_text_file

        _, text = read_text_file(args.grid_json, "a 'bench table1 --json' file")
        try:
            data = json.loads(text)
            grid_energy, grid_time = float(data["grid"]["energy_J"]), float(data["grid"].get("cpu_s", data["grid"]["total_s"]))
        except (ValueError, KeyError, TypeError, AttributeError):
            raise ConfigError(f"--grid-json {args.grid_json}: not a 'bench table1 --json' file") from None
        if not (math.isfinite(grid_energy) and grid_energy > 0 and math.isfinite(grid_time)):
            raise ConfigError(f"--grid-json {args.grid_json}: grid energy {grid_energy} / time {grid_time} are not finite positive numbers")
    else:
        from mmplan.bench.table1 import run_grid

        print("running the 0.25 m grid baseline...", file=sys.stderr)
        grid, _ = run_grid(load_experiment(base, spec.set), z_max_m=args.z_max)
        if grid.status != "solved":
            raise ConfigError(f"{args.spec}: the grid baseline finds no path on {base}")
        grid_energy, grid_time = grid.energy_J, grid.cpu_s
    records = load_results(results)
    if not records:
        raise ConfigError(f"--results {results}: no finished cells")
    name = f"{records[0].get('experiment', spec.name)} (sweep {spec.name})"
    study = Study(name, grid_energy, grid_time, args.tolerance, tuple(group_settings(records, grid_energy, args.tolerance)))
    print(format_study(study))
    plots = plot_study(study, Path(args.plots) if args.plots is not None else results)
    print("plots: " + ", ".join(str(p) for p in plots))
    if args.json is not None:
        write_json_atomic(args.json, study.to_dict())
    return 0


def cmd_sweep(args) -> int:
    from mmplan.bench.sweep import run_sweep

    report = run_sweep(args.spec, args.out, scheduler=args.scheduler, workers=args.workers, progress=not args.no_progress)
    print(
        f"sweep {args.spec}: {report.cells} cells, {report.ran} run now, {report.skipped} already done, "
        f"{len(report.failed)} failed ({report.backend}, {report.wall_s:.1f} s) -> {report.out_dir}"
    )
    for name, error in report.failed:
        print(f"  failed: {name}: {error}", file=sys.stderr)
    return 0 if report.complete else 1


def register(subparsers) -> None:
    """Add ``bench {table1,compare,convergence}`` and ``sweep`` to an ``add_subparsers()`` object."""

    def experiment_args(p):
        p.add_argument("experiment", nargs="?", default=DEFAULT_EXPERIMENT, help=f"experiment YAML (default {DEFAULT_EXPERIMENT})")
        p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a field, e.g. planner.seed=3 (repeatable)")

    bench = subparsers.add_parser("bench", help="the paper's Table I, planner comparison and convergence study")
    bsub = bench.add_subparsers(dest="bench_command", required=True)

    p = bsub.add_parser("table1", help="MM-PRM against the 0.25 m uniform grid, one process (paper Table I)")
    experiment_args(p)
    p.add_argument("--spacing", type=float, default=0.25, help="grid spacing in m (default 0.25, the paper's)")
    p.add_argument("--z-max", type=float, default=None, help="grid fly layers only up to this base height in m (default: whole volume)")
    p.add_argument("--json", metavar="FILE", help="write both runs as JSON")
    p.set_defaults(func=cmd_table1)

    p = bsub.add_parser("compare", help="MM-PRM, PRM*, RRT*, BIT* on one space and objective, over seeds")
    experiment_args(p)
    p.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 (default 5)")
    p.add_argument("--time", type=float, default=5.0, help="RRT*/BIT* time budget per run in s (default 5)")
    p.add_argument("--planners", help="comma-separated subset of mm_prm,mm_prm_fcl,mm_prm_fly,prm_star,rrt_star,bit_star")
    p.add_argument("--ompl-seed", type=int, default=1, help="seed of OMPL's RNG (RRT*, BIT*), set once per process")
    p.add_argument("--log", metavar="FILE", help="write an OMPL benchmark log (for ompl_benchmark_statistics / Planner Arena)")
    p.add_argument("--json", metavar="FILE", help="write every run as JSON")
    p.set_defaults(func=cmd_compare)

    p = bsub.add_parser("convergence", help="energy against compute time over R x N x seeds, against the grid")
    p.add_argument("--spec", default=DEFAULT_CONVERGENCE_SPEC, help=f"sweep spec (default {DEFAULT_CONVERGENCE_SPEC})")
    p.add_argument("--results", metavar="DIR", help="sweep result directory (default: the spec's out)")
    p.add_argument("--no-run", action="store_true", help="only analyse the finished cells, run nothing")
    p.add_argument("--workers", type=int, help="local worker processes (default: CPU count)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run the sweep on this Dask cluster")
    p.add_argument("--grid-json", metavar="FILE", help="take the grid's energy and time from a 'bench table1 --json' file")
    p.add_argument("--z-max", type=float, default=None, help="grid fly layers only up to this height (when the grid runs here)")
    p.add_argument("--tolerance", type=float, default=0.01, help="energy tolerance against the grid (default 0.01 = 1%%)")
    p.add_argument("--plots", metavar="DIR", help="where the PNGs go (default: the results directory)")
    p.add_argument("--json", metavar="FILE", help="write the study as JSON")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_convergence)

    p = subparsers.add_parser("sweep", help="run a sweep spec: process pool, or Dask with --scheduler; resumable")
    p.add_argument("spec", help="sweep spec YAML (see configs/sweeps/)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="Dask distributed scheduler to run the cells on")
    p.add_argument("--workers", type=int, help="local worker processes (default: CPU count)")
    p.add_argument("--out", metavar="DIR", help="result directory (default: the spec's out, else results/sweeps/NAME)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)


def main(argv=None) -> int:
    """``python -m mmplan.bench``: the same commands, without the rest of mmplan's CLI."""
    from mmplan.cli import Parser, add_global_options, run_parser

    parser = Parser(prog="mmplan", description="mmplan benchmarks and sweeps")
    add_global_options(parser)
    register(parser.add_subparsers(dest="command", required=True))
    return run_parser(parser, argv)
