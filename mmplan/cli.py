"""The ``mmplan`` command line: a thin layer over the Python API.

Exit codes: 0 success, 1 no path (or the simulation missed the goal), 2 bad
input (one line on stderr naming the field and the value, no traceback,
nothing written), 3 a bug in mmplan (one line; the traceback with
``--debug``), 130 interrupted.  Every output path is checked before the
work starts.  Long work shows progress on stderr.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import traceback
from pathlib import Path
from typing import Sequence

import mmplan
from mmplan.config import Experiment, load_experiment
from mmplan.config_base import short_repr, short_text
from mmplan.errors import ConfigError, MmplanError
from mmplan.fileio import check_output_dir, check_output_file, write_json_atomic
from mmplan.modes import Mode

EXIT_BUG = 3
BUG_REPORT = (
    "this is a bug in mmplan, not in your input: please report it to the mmplan maintainers with the command line, "
    "the experiment file and the output of the same command with --debug"
)
PAPER_ENV = "env_a"  # the paper's numbers are for its environment A only


def _parse_modes(text: str) -> tuple[Mode, ...]:
    names = [t.strip() for t in text.replace("+", ",").split(",") if t.strip()]
    try:
        modes = tuple(Mode(n) for n in names)
    except ValueError:
        modes = ()
    if not modes:
        raise ConfigError(f"--modes {short_repr(text)}: use walk, fly or walk,fly")
    return modes


def _experiment(args) -> Experiment:
    overrides = list(args.set or [])
    if getattr(args, "modes", None) is not None:
        modes = _parse_modes(args.modes)
        overrides.append("planner.modes=[" + ",".join(m.value for m in modes) + "]")
    return load_experiment(args.experiment, overrides)


def _plan(experiment: Experiment, args, **kwargs):
    """mmplan.plan with the command's --force (size estimate overridden) passed through."""
    from mmplan.planner import plan

    return plan(experiment, force=args.force, **kwargs)


def format_plan(result, experiment: Experiment) -> str:
    import dataclasses

    from mmplan.costs.energy import EnergyModel, segment_energies_J
    from mmplan.world import walk_regions

    r = result
    rm = r.roadmap
    lines = [
        f"{experiment.name}: seed {r.seed}, modes {'+'.join(m.value for m in r.modes)}",
        f"costs: {experiment.costs.source}",
        f"roadmap: {rm.n_nodes} nodes ({rm.count(Mode.WALK)} walk, {rm.count(Mode.FLY)} fly), {rm.n_edges} edges,"
        f" R = {experiment.planner.radius:g} m, built in {r.timing_s['roadmap']:.2f} s",
    ]
    if not r.solved:
        lines.append(r.message)
        return "\n".join(lines)
    lines.append(f"path: {len(r.waypoints)} waypoints, {len(r.segments())} segments")
    model = dataclasses.replace(EnergyModel.from_config(experiment.costs), walk_regions=walk_regions(experiment))  # the planner's pricing
    pos = r.positions()
    energies = segment_energies_J(model, pos, r.mode_indices())
    for n, seg in enumerate(r.segments(), 1):
        a, b = pos[seg.first], pos[seg.last]
        lines.append(
            f"  {n:2d}. {seg.mode.value:4s} {seg.length_m:6.2f} m  "
            f"[{a[0]:5.2f} {a[1]:5.2f} {a[2]:4.2f}] -> [{b[0]:5.2f} {b[1]:5.2f} {b[2]:4.2f}]  "
            f"{energies[n - 1]:8.1f} J"
        )
    b = r.breakdown
    lines.append(
        f"energy: {r.energy_J:.1f} J = walk {b.walk_J:.1f} + walk start/stop {b.walk_run_J:.1f} + turns {b.turn_J:.1f}"
        f" + fly {b.fly_J:.1f} ({b.fly_s:.1f} s) + climb {b.climb_J:.1f} + transitions {b.transition_J:.1f} ({b.transitions})"
    )
    lines.append(f"distance: walk {b.walk_m:.2f} m, fly {b.fly_m:.2f} m")
    t = r.time_to_goal_s
    lines.append(f"time to goal: {t['total']:.1f} s at the planner's speeds (walk {t['walk']:.1f} s, fly {t['fly']:.1f} s, transformations {t['transformations']:.1f} s)")
    if experiment.planner.refine and r.roadmap_energy_J > 0:  # 0: goal = start
        lines.append(f"A* path on the roadmap: {r.roadmap_energy_J:.1f} J before refinement ({100 * (1 - r.energy_J / r.roadmap_energy_J):.1f}% saved)")
    t = r.timing_s
    improve = f", improve {t['improve']:.3f} s ({len(r.improvement) - 1} rounds)" if len(r.improvement) > 1 else ""
    lines.append(f"timing: roadmap {t['roadmap']:.3f} s, query {t['query']:.3f} s, refine {t['refine']:.3f} s{improve}, total {t['total']:.3f} s")
    return "\n".join(lines)


def cmd_plan(args) -> int:
    experiment = _experiment(args)
    if args.json is not None:
        check_output_file(args.json, "--json")
    result = _plan(experiment, args, progress=sys.stderr.isatty(), roadmap=args.roadmap)
    if args.json is not None:
        result.write_json(args.json)
    print(format_plan(result, experiment))
    if not result.solved:
        return 1
    return 0


def cmd_compare(args) -> int:
    experiment = _experiment(args)
    if args.json is not None:
        check_output_file(args.json, "--json")
    out = None
    if args.simulate:
        experiment.check_costs_match_model()  # before planning: nothing is written for a mismatch
        out = check_output_dir(args.out, "--out") if args.out is not None else check_output_dir(
            Path(experiment.simulation.output_dir) / f"{experiment.name}_compare", "simulation.output_dir"
        )
    elif args.out is not None:
        raise ConfigError("--out: only with --simulate (where the two simulations are written)")
    rows = []
    for label, modes in (("multi-modal", (Mode.WALK, Mode.FLY)), ("flight only", (Mode.FLY,)), ("walking only", (Mode.WALK,))):
        r = _plan(experiment, args, modes=modes)
        rows.append((label, r))
    simulated = {}
    if out is not None:
        from mmplan.sim.tracking import simulate_experiment

        for label, r in rows[:2]:
            if r.solved:
                folder = out / label.replace(" ", "_").replace("-", "_")
                simulated[label] = simulate_experiment(experiment, r, folder, progress=True, figures=False)
    print(f"{experiment.name}: seed {experiment.planner.seed}, N_w = {experiment.planner.walk_nodes}, N_f = {experiment.planner.fly_nodes}, R = {experiment.planner.radius:g} m")
    sim_head = f" {'simulated [J]':>14s} {'sim/plan':>8s}" if out is not None else ""
    print(f"{'':14s} {'energy [J]':>11s}{sim_head} {'walk [m]':>9s} {'fly [m]':>8s} {'trans.':>6s} {'time [s]':>9s}")
    for label, r in rows:
        energy = f"{r.energy_J:11.1f}" if r.solved else f"{'no path':>11s}"
        sim = ""
        if out is not None:
            rep = simulated.get(label)
            sim = f" {rep.energy_J:14.1f} {rep.energy_ratio:8.3f}" if rep is not None else f" {'-':>14s} {'-':>8s}"
        b = r.breakdown
        print(f"{label:14s} {energy}{sim} {b.walk_m:9.2f} {b.fly_m:8.2f} {b.transitions:6d} {r.timing_s['total']:9.3f}")
    mm, fly = rows[0][1], rows[1][1]
    if mm.solved and fly.solved:
        paper = " (paper, env A: 32%, 9600 J vs 14200 J)" if experiment.name == PAPER_ENV else ""
        saving = f"multi-modal saves {100 * (1 - mm.energy_J / fly.energy_J):.1f}% of the flight-only energy"
        if len(simulated) == 2:
            sim_mm, sim_fly = simulated["multi-modal"], simulated["flight only"]
            saving = (
                f"multi-modal saves {100 * (1 - mm.energy_J / fly.energy_J):.1f}% planned,"
                f" {100 * (1 - sim_mm.energy_J / sim_fly.energy_J):.1f}% simulated of the flight-only energy"
            )
            reached = " and ".join(f"{k} {'reached' if v.reached else 'did NOT reach'} the goal" for k, v in simulated.items())
            print(f"simulated ({sim_mm.power_model} power model): {reached}; written to {out}/")
        print(saving + paper)
    if args.json is not None:
        doc = {label: r.to_dict() for label, r in rows}
        for label, rep in simulated.items():
            doc[label]["simulation"] = {"energy_J": rep.energy_J, "energy_ratio": rep.energy_ratio, "reached": rep.reached, "summary": rep.files["summary"]}
        write_json_atomic(args.json, doc)
    if "multi-modal" in simulated and not simulated["multi-modal"].reached:
        return 1  # as `simulate`: the tracked multi-modal plan missed its goal
    return 0 if mm.solved else 1


def cmd_view(args) -> int:
    experiment = _experiment(args)
    import mmplan.viz as viz

    viz.require_meshcat()  # the optional extra: stop with the install hint before any work
    if args.html is not None:
        check_output_file(args.html, "--html")
    result = _plan(experiment, args, progress=sys.stderr.isatty())
    print(format_plan(result, experiment))
    written = viz.view(experiment, result, html_path=args.html, show_edges=args.edges)
    if written:
        print(f"wrote {written} (a standalone page: open it in any browser, offline)")
    return 0 if result.solved else 1


USER_COST_TABLE = Path("cost_table.yaml")  # default of `costs calibrate --out`: never the packaged table unless asked


def cmd_costs_calibrate(args) -> int:
    from mmplan.config import validate_model_overrides
    from mmplan.costs.calibrate import DEFAULT_TABLE, format_report, run_calibration

    # the experiment's model, simulation and power model, else the built-in ones with the --set model.* overrides
    experiment = _experiment(args) if args.experiment is not None else None
    model = experiment.model if experiment is not None else validate_model_overrides(args.set or [])
    out = check_output_file(args.out if args.out is not None else USER_COST_TABLE, "--out")
    packaged = Path(os.path.realpath(out)) == Path(os.path.realpath(DEFAULT_TABLE))
    report = run_calibration(model, out, *((experiment.costs.power_model, experiment.simulation) if experiment is not None else (None,)))
    print(format_report(report))
    if packaged:
        print(f"wrote {out} (the packaged table: the planner's default costs from now on)")
    else:
        print(f"wrote {out} (pass its values under costs: in an experiment, or use --out {DEFAULT_TABLE} to make them the planner's default)")
    return 0


def _out_dir(args, experiment: Experiment) -> Path:
    """The output folder, checked (nothing created) before any planning or simulation."""
    if args.out is not None:
        return check_output_dir(args.out, "--out")
    return check_output_dir(Path(experiment.simulation.output_dir) / experiment.name, "simulation.output_dir")


def format_simulation(report) -> str:
    f = report.friction
    lines = [
        f"simulation: {'reached the goal' if report.reached else 'did NOT reach the goal'} "
        f"(error {report.goal_error_m:.3f} m, tolerance {report.tolerances['goal_m']} m); {report.message}",
        f"  simulated {report.sim_time_s:.1f} s in {report.wall_time_s:.1f} s wall (real-time factor {report.real_time_factor:.1f});"
        f" phases: {' > '.join(report.phases)}",
        f"  transitions: {report.transitions_simulated} simulated, {report.transitions_planned} planned",
        f"  energy: {report.energy_J:.1f} J simulated against {report.planned_energy_J:.1f} J planned (ratio {report.energy_ratio:.3f},"
        f" {report.power_model} power model; mechanical {report.energy_by_power_model['mechanical_J']:.1f} J,"
        f" electrical {report.energy_by_power_model['electrical_J']:.1f} J)",
    ]
    b = report.energy_budget
    if b is not None:
        fl = b["flight_s"]
        lines.append(
            f"  energy budget: {b['profile_J']:.1f} J for the plan flown at the controller's profile ({fl['profile']:.1f} s of flight"
            f" against {fl['planned']:.1f} s planned, x{b['profile_over_planned']:.3f}); simulated/profile {b['simulated_over_profile']:.3f},"
            f" {'within' if b['within_band'] else 'OUTSIDE'} +-{100 * b['band_frac']:.0f}%, i.e. simulated/planned in"
            f" [{b['band_simulated_over_planned'][0]:.3f}, {b['band_simulated_over_planned'][1]:.3f}] (summary.json: energy_budget, energy_explanation)"
        )
    lines += [
        f"  friction pyramid (mu {f['mu']:.2f}, RG {'on' if report.rg_enabled else 'off'}, tolerance {report.tolerances['cone_N']} N):"
        f" {f['gait_violations']} violations in {f['gait_stance_samples']} stance-foot samples (min margin {f['gait_min_margin_N']:.3f} N);"
        f" any foot in contact while walking: {f['walk_violations']} of {f['walk_stance_samples']}; max slip {f['walk_max_slip_mps']:.3f} m/s",
        f"  body-obstacle collision: {report.collision['collision_steps']} steps (max penetration {report.collision['max_penetration_m']:.4f} m;"
        f" closest approach {report.collision['min_clearance_obstacle_m']:.3f} m to an obstacle,"
        f" {report.collision['min_clearance_walkable_m']:.3f} m to a walkable box's sides)",
    ]
    return "\n".join(lines)


def _plan_and_simulate(args, experiment: Experiment, out: Path):
    from mmplan.sim.tracking import simulate_experiment

    experiment.check_costs_match_model()  # before planning: a mismatch leaves no plan.json behind
    result = _plan(experiment, args, progress=sys.stderr.isatty())
    print(format_plan(result, experiment))
    out.mkdir(parents=True, exist_ok=True)
    result.write_json(out / "plan.json")
    if not result.solved:
        return result, None, out
    report = simulate_experiment(experiment, result, out, progress=True)  # a bar on a terminal, else a line every few seconds
    print(format_simulation(report))
    return result, report, out


def cmd_simulate(args) -> int:
    experiment = _experiment(args)
    if args.no_rg or args.ablation:
        # the ablation compares RG on with RG off, whatever the experiment's simulation.rg.enabled says
        rg = experiment.simulation.rg.model_copy(update={"enabled": bool(args.ablation)})
        experiment = experiment.model_copy(update={"simulation": experiment.simulation.model_copy(update={"rg": rg})})
    result, report, out = _plan_and_simulate(args, experiment, _out_dir(args, experiment))
    if report is None:
        return 1
    print(f"wrote {out}/: plan.json, " + ", ".join(Path(p).name for p in report.files.values()))
    if args.ablation:
        _ablation(experiment, result, report, out)
    return 0 if report.reached else 1


ABLATION_KEYS = (
    "gait_violations", "gait_stance_samples", "gait_min_margin_N", "walk_violations", "walk_stance_samples",
    "walk_max_slip_mps", "walk_slip_samples", "rg_active_fraction",
)


def _ablation(experiment: Experiment, result, report, out: Path) -> None:
    """The same plan tracked again with the RG switched off; ablation.json and ablation.png in ``out``."""
    import numpy as np

    from mmplan.sim.report import make_ablation_figure
    from mmplan.sim.tracking import simulate_experiment

    print("ablation: the same plan with the reference governor off")
    off = simulate_experiment(experiment, result, out / "rg_off", progress=True, rg_enabled=False, figures=False)
    rows = {
        key: {**{k: rep.friction[k] for k in ABLATION_KEYS}, "reached": rep.reached, "goal_error_m": rep.goal_error_m, "energy_J": rep.energy_J}
        for key, rep in (("rg_on", report), ("rg_off", off))
    }
    rows["tolerances"] = report.tolerances
    write_json_atomic(out / "ablation.json", rows)
    runs = [(label, dict(np.load(r.files["trajectory"]))) for label, r in (("RG off", off), ("RG on", report))]
    fig = make_ablation_figure(runs, out / "ablation.png")
    for name, r in (("RG on ", rows["rg_on"]), ("RG off", rows["rg_off"])):
        print(
            f"  {name}: {r['gait_violations']} pyramid violations in {r['gait_stance_samples']} stance-foot samples"
            f" (min margin {r['gait_min_margin_N']:.3f} N), max slip {r['walk_max_slip_mps']:.3f} m/s,"
            f" {r['walk_slip_samples']} samples slipping faster than {report.tolerances['slip_mps']} m/s"
        )
    print(f"wrote {out}/ablation.json, {Path(fig).name}, rg_off/")


def cmd_run(args) -> int:
    """The main job: plan, simulate and write the viewer page for one experiment."""
    experiment = _experiment(args)
    import mmplan.viz as viz

    viz.require_meshcat()  # fail before minutes of simulation if the viewer extra is missing

    result, report, out = _plan_and_simulate(args, experiment, _out_dir(args, experiment))
    if report is None:
        return 1
    page = viz.view(experiment, result, html_path=out / "view.html", trajectory=report.files["trajectory"])
    print(f"wrote {out}/: plan.json, " + ", ".join(Path(p).name for p in report.files.values()) + ", view.html")
    print(f"open {page} in a browser (offline page), or `mmplan view {args.experiment}` for the live viewer")
    return 0 if report.reached else 1


def cmd_figures(args) -> int:
    """The paper's figures as PNGs: roadmap (Fig. 4), MM-PRM vs grid nodes (Fig. 5), paths (Fig. 6), tracking (Fig. 7)."""
    from mmplan.bench.grid import PAPER_SPACING_M, grid_nodes
    from mmplan.statespaces.robot import RobotShape
    from mmplan.viz import figures
    from mmplan.world import World

    experiments = [load_experiment(path, list(args.set or [])) for path in args.experiments]
    trajectory = _trajectory(args.trajectory) if args.trajectory is not None else None
    out = check_output_dir(args.out, "--out")
    runs = [(e, _plan(e, args)) for e in experiments]
    out.mkdir(parents=True, exist_ok=True)
    first, first_result = runs[0]
    written = [
        figures.figure_roadmap(first, first_result, out / "fig4_roadmap.png"),
        figures.figure_node_comparison(
            first_result.roadmap.positions,
            grid_nodes(World(first.world, first.robot.safety_margin_m), RobotShape.from_config(first.robot), PAPER_SPACING_M).positions_m,
            out / "fig5_nodes.png",
        ),
        figures.figure_paths(runs, out / "fig6_paths.png"),
    ]
    if trajectory is not None:
        written.append(figures.figure_tracking(trajectory, out / "fig7_tracking.png", experiment=first, result=first_result))
        written.append(figures.figure_transformation(out / "fig7_transformation.png", experiment=first, trajectory=trajectory))
    for path in written:
        print(f"wrote {path}")
    if trajectory is None:
        print("skipped Fig. 7 (tracking, transformations): it needs --trajectory out/sim/NAME/trajectory.npz from `mmplan simulate`")
    return 0


def _trajectory(path: str):
    """A trajectory.npz from `mmplan simulate`, or ConfigError naming --trajectory."""
    import zipfile

    from mmplan.viz.playback import load_trajectory

    shown = short_repr(path)
    if path == "" or not os.path.exists(path):
        raise ConfigError(f"--trajectory {shown}: no such file (expected a trajectory.npz from `mmplan simulate`)")
    if not os.path.isfile(path):  # a folder, FIFO or device: np.load would fail or wait forever
        raise ConfigError(f"--trajectory {shown}: not a regular file (expected a trajectory.npz from `mmplan simulate`)")
    try:
        return load_trajectory(path)
    except (KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"--trajectory {shown}: not a trajectory.npz from `mmplan simulate` ({short_repr(str(exc))})") from None


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error (the exit-2 contract) instead of usage plus error."""

    def error(self, message: str):
        self.exit(2, f"mmplan: error: {self.prog}: {message} (see {self.prog} --help)\n")


def add_global_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--version", action="version", version=f"mmplan {mmplan.__version__}")
    parser.add_argument("--debug", action="store_true", help="on a bug in mmplan, print the traceback (may also follow the command)")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="mmplan", description="Energy-optimal walk/fly planning for legged-aerial robots.")
    add_global_options(parser)
    sub = parser.add_subparsers(dest="command", required=True)

    def experiment_args(p, force=True):
        p.add_argument("experiment", help="experiment YAML file (see configs/)")
        p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a field, e.g. planner.seed=3 (repeatable)")
        if force:
            p.add_argument("--force", action="store_true", help="plan even when the estimated memory or time exceeds this machine")

    p = sub.add_parser("plan", help="build the MM-PRM roadmap and find the energy-optimal path")
    experiment_args(p)
    p.add_argument("--json", metavar="FILE", help="write the result as JSON")
    p.add_argument("--modes", help="walk, fly or walk,fly (default: the experiment's planner.modes)")
    p.set_defaults(func=cmd_plan)
    from mmplan.cli_roadmap import add_plan_arguments, register as register_roadmap

    add_plan_arguments(p)
    register_roadmap(sub, experiment_args)

    p = sub.add_parser("compare", help="multi-modal against flight-only and walking-only, side by side")
    experiment_args(p)
    p.add_argument("--json", metavar="FILE", help="write all three results as JSON")
    p.add_argument("--simulate", action="store_true", help="also track the multi-modal and the flight-only plan; print planned and simulated saving")
    p.add_argument("--out", metavar="DIR", help="with --simulate: where the two simulations go (default: simulation.output_dir/NAME_compare)")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("view", help="plan, then show world, roadmap, path and the animated robot in Meshcat")
    experiment_args(p)
    p.add_argument("--html", metavar="FILE", help="write a standalone HTML page instead of serving live")
    p.add_argument("--edges", action="store_true", help="draw the roadmap's edges too")
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("simulate", help="plan, then track the path on the reduced-order model (trajectory, figures, report)")
    experiment_args(p)
    p.add_argument("--out", metavar="DIR", help="output directory (default: simulation.output_dir/NAME)")
    rg = p.add_mutually_exclusive_group()
    rg.add_argument("--no-rg", action="store_true", help="switch the reference governor off")
    rg.add_argument("--ablation", action="store_true", help="also track the same plan with the RG off; write ablation.json and ablation.png")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("run", help="the main job: plan, simulate and write a Meshcat page of the result")
    experiment_args(p)
    p.add_argument("--out", metavar="DIR", help="output directory (default: simulation.output_dir/NAME)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("figures", help="the paper's figures (roadmap, node sets, paths, tracking) as PNG")
    p.add_argument("experiments", nargs="*", default=[f"configs/{n}.yaml" for n in ("env_a", "env_b", "env_c")], help="experiments (default: configs/env_a, env_b, env_c)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a field in every experiment")
    p.add_argument("--trajectory", metavar="NPZ", help="a trajectory.npz from `mmplan simulate` for the tracking figures (Fig. 7)")
    p.add_argument("--out", default="out/figures", metavar="DIR", help="output directory (default out/figures)")
    p.add_argument("--force", action="store_true", help="plan even when the estimated memory or time exceeds this machine")
    p.set_defaults(func=cmd_figures)

    costs = sub.add_parser("costs", help="energy cost model").add_subparsers(dest="costs_command", required=True)
    p = costs.add_parser("calibrate", help="derive the planner's energy costs from the tracking controllers on the reduced-order model")
    p.add_argument("experiment", nargs="?", help="experiment whose model: section to use (default: the built-in model)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a field, e.g. model.mass_kg=5 (without EXP: model.* only)")
    p.add_argument(
        "--out", metavar="FILE",
        help=f"where to write the cost table (default ./{USER_COST_TABLE}; name the packaged {Path('mmplan', 'data', 'cost_table.yaml')} to make it the planner's default)",
    )
    p.set_defaults(func=cmd_costs_calibrate)

    from mmplan.bench.cli import register as register_bench

    register_bench(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    return run_parser(build_parser(), argv)


def _split_debug(argv: Sequence[str]) -> tuple[list[str], bool]:
    """--debug anywhere before a bare "--" (so it may follow the command too)."""
    argv = list(argv)
    end = argv.index("--") if "--" in argv else len(argv)
    debug = "--debug" in argv[:end]
    return [a for i, a in enumerate(argv) if not (i < end and a == "--debug")], debug


def run_parser(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> int:
    """Parse, run the chosen command, and turn every failure into one line on stderr and its exit code."""
    argv, debug = _split_debug(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    try:
        code = args.func(args)
    except MmplanError as err:
        print(f"mmplan: error: {err}", file=sys.stderr)
        code = err.exit_code
    except KeyboardInterrupt:
        print("mmplan: interrupted", file=sys.stderr)
        code = 130
    except BrokenPipeError:  # `mmplan ... | head`: the reader left; nothing to report
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        code = 141
    except MemoryError:
        print("mmplan: error: out of memory (try fewer planner.walk_nodes / fly_nodes or a smaller planner.radius)", file=sys.stderr)
        code = EXIT_BUG
    except Exception as exc:  # a bug: one line, the traceback only when asked for
        if debug:
            traceback.print_exc()
        where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        at = f" at {Path(where.filename).name}:{where.lineno}" if where else ""
        print(f"mmplan: internal error: {type(exc).__name__}{at}: {short_text(str(exc))}; {BUG_REPORT}", file=sys.stderr)
        code = EXIT_BUG
    gc.collect()
    return code


if __name__ == "__main__":
    sys.exit(main())
