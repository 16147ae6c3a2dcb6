"""Planner comparison on one state space and one objective, over seeds.

Every planner sees the same walk/fly compound space (SE3 × {walk, fly}),
the same fcl state validity checker, the same edge rules (motion validator)
and the same energy objective with its admissible heuristic:

- ``mm_prm``: our MM-PRM (OMPL PRM, neighbours within R, edges decided in one
  vectorised pass, PRM's A*), its raw roadmap path like every other planner's;
- ``mm_prm_refined``: the same, with mmplan's path refinement (the planner's
  default: shortcuts and compass search after A*);
- ``mm_prm_fcl``: the same roadmap with every edge checked by fcl inside
  OMPL's motion-validator callback (no vectorised pass), as PRM* is checked;
- ``mm_prm_fly``: the same with flight only (``planner.modes = [fly]``), the
  flight-only reference of the graph planners;
- ``prm_star``: OMPL PRM* on the MM-PRM's own node set (k* nearest
  neighbours, no radius, every edge checked by fcl inside OMPL's callback).
  PRM*'s ``solve(seconds)`` deadlocks with a Python objective, so the
  roadmap is grown in this thread (``growRoadmapPtc``) and queried with an
  always-terminating condition, as the MM-PRM does;
- ``rrt_star``, ``bit_star``: OMPL RRT* and BIT* for ``time_s`` seconds each.
  They draw from OMPL's default compound sampler (a custom one cannot be
  installed from Python), whose walk states are almost never on a surface,
  so they plan flight-only: they leave the walk start and reach the walk goal
  with one transition each.  BIT* orders its search by the objective's
  motionCostHeuristic.

The energy reported for every path is its directed energy from
``path_energy`` (the number a user checks); ``best cost`` is the objective's
symmetric weight sum.  Results are also written as an OMPL benchmark log
(the format of ``ompl::tools::Benchmark::saveResultsToFile``, written here
because PRM and PRM* cannot run under ``ompl.tools.Benchmark`` with a Python
objective), which ``ompl_benchmark_statistics.py`` turns into the SQLite
database Planner Arena reads.
"""

from __future__ import annotations

import gc
import math
import platform
import socket
import statistics
import time
from dataclasses import asdict, dataclass
from datetime import datetime
from pathlib import Path
from typing import Callable, Iterable, Optional, Sequence

import numpy as np
import ompl
import ompl.base as ob
import ompl.geometric as og
import ompl.util as ou

from mmplan.config import Experiment
from mmplan.costs.energy import EnergyModel, path_energy
from mmplan.costs.objective import EnergyObjective
from mmplan.errors import ConfigError
from mmplan.fileio import write_text_atomic
from mmplan.modes import Mode
from mmplan.planner import MultiModalPlanner
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.sampler import NodeFeed, NodeSet, draw_nodes
from mmplan.statespaces.setup import prm_planner, space_information
from mmplan.statespaces.space import read_mode, read_position, write_state
from mmplan.statespaces.validity import EdgeTable
from mmplan.world import World

PLANNERS = ("mm_prm", "mm_prm_refined", "mm_prm_fcl", "mm_prm_fly", "prm_star", "rrt_star", "bit_star")
OMPL_NAMES = {
    "mm_prm": "geometric_MM-PRM",
    "mm_prm_refined": "geometric_MM-PRM-refined",
    "mm_prm_fcl": "geometric_MM-PRM-fcl-callbacks",
    "mm_prm_fly": "geometric_MM-PRM-flight-only",
    "prm_star": "geometric_PRMstar",
    "rrt_star": "geometric_RRTstar",
    "bit_star": "geometric_BITstar",
}
# ompl::base::PlannerStatus::StatusType, in order (the log's enum).
STATUS_NAMES = (
    "Unknown status", "Invalid start", "Invalid goal", "Unrecognized goal type", "Timeout",
    "Approximate solution", "Exact solution", "Crash", "Abort", "Infeasible",
)
TIMEOUT, APPROXIMATE, EXACT = 4, 5, 6


@dataclass(frozen=True)
class Run:
    planner: str
    seed: int
    time_s: float  # wall time of build + query (graph planners) or of solve (RRT*, BIT*)
    cpu_s: float  # process CPU time of the same (robust on a shared machine)
    solved: bool  # the goal was reached exactly
    status: int  # index into STATUS_NAMES
    energy_J: float  # directed energy of the path (nan if unsolved)
    cost: float  # objective cost (sum of symmetric weights), nan if unsolved
    walk_m: float
    fly_m: float
    transitions: int
    graph_states: Optional[int]  # None: not read (BIT*)
    graph_motions: Optional[int]

    def to_dict(self) -> dict:
        return asdict(self)


def _world_diagonal_m(world: World) -> float:
    return float(np.linalg.norm(world.bounds_max_m - world.bounds_min_m))


def _setup_si(world: World, shape: RobotShape, modes: Sequence[Mode], nodes: Optional[NodeSet]):
    """SpaceInformation with our checker and a motion validator without a length limit (fcl per edge)."""
    empty = EdgeTable(decides=False)
    return space_information(world, shape, _world_diagonal_m(world) + 1.0, modes, empty, None if nodes is None else NodeFeed(nodes))


def _pdef(space, si, objective, experiment: Experiment) -> ob.ProblemDefinition:
    pdef = ob.ProblemDefinition(si)
    pdef.setOptimizationObjective(objective)
    s, g = space.allocState(), space.allocState()
    write_state(s, experiment.start.position, experiment.start.yaw, experiment.start.mode)
    write_state(g, experiment.goal.position, experiment.goal.yaw, experiment.goal.mode)
    pdef.setStartAndGoalStates(s, g, 1e-9)
    return pdef


def _path_run(name: str, seed: int, model: EnergyModel, pdef, objective, elapsed_s: float, cpu_s: float, status: int, planner) -> Run:
    exact = pdef.hasExactSolution() or (pdef.hasSolution() and pdef.getSolutionDifference() <= 1e-9)
    states = motions = None
    if not isinstance(planner, og.BITstar):
        # BIT*'s getPlannerData keeps its SpaceInformation alive for good in OMPL 2.0.1 (nanobind
        # then prints some 200 lines of leak warnings at exit), so its graph size is not read
        pd = ob.PlannerData(planner.getSpaceInformation())
        planner.getPlannerData(pd)
        states, motions = int(pd.numVertices()), int(pd.numEdges())
    if not exact:
        return Run(name, seed, elapsed_s, cpu_s, False, status, math.nan, math.nan, 0.0, 0.0, 0, states, motions)
    path = pdef.getSolutionPath()
    pts = np.array([read_position(path.getState(i)) for i in range(path.getStateCount())])
    modes = np.array([read_mode(path.getState(i)).index for i in range(path.getStateCount())])
    b = path_energy(model, pts, modes)
    cost = float(path.cost(objective).value())
    return Run(name, seed, elapsed_s, cpu_s, True, EXACT, b.total_J, cost, b.walk_m, b.fly_m, b.transitions, states, motions)


def run_mm_prm(
    experiment: Experiment, seed: int, modes: Sequence[Mode] = (Mode.WALK, Mode.FLY), batch_edges: bool = True, refine: bool = False
) -> Run:
    # unrefined: the raw A* path on the paper's roadmap (no improvement rounds either)
    settings = {"seed": seed, "modes": tuple(modes), "refine": refine} if refine else {"seed": seed, "modes": tuple(modes), "refine": False, "improve": 0}
    exp = experiment.model_copy(update={"planner": experiment.planner.model_copy(update=settings)})
    name = ("mm_prm" if batch_edges else "mm_prm_fcl") if Mode.WALK in modes else "mm_prm_fly"
    if refine:
        name += "_refined"
    t, cpu = time.perf_counter(), time.process_time()
    planner = MultiModalPlanner.from_experiment(exp, batch_edges=batch_edges)
    try:
        r = planner.query(exp.start, exp.goal)
        elapsed, cpu_s = time.perf_counter() - t, time.process_time() - cpu
        b = r.breakdown
        if r.solved:
            return Run(name, seed, elapsed, cpu_s, True, EXACT, r.energy_J, r.roadmap_weight_J, b.walk_m, b.fly_m, b.transitions, r.roadmap.n_nodes + 2, 2 * r.roadmap.n_edges)
        return Run(name, seed, elapsed, cpu_s, False, APPROXIMATE, math.nan, math.nan, 0.0, 0.0, 0, r.roadmap.n_nodes + 2, 2 * r.roadmap.n_edges)
    finally:
        del planner
        gc.collect()


def _run_prm_star(experiment: Experiment, seed: int, time_s: float) -> Run:
    world = World.from_experiment(experiment)
    shape = RobotShape.from_config(experiment.robot)
    model = EnergyModel.from_config(experiment.costs)
    t, cpu = time.perf_counter(), time.process_time()
    nodes = draw_nodes(world, shape, experiment.planner.walk_nodes, experiment.planner.fly_nodes, np.random.default_rng(seed))
    space, si, _ = _setup_si(world, shape, (Mode.WALK, Mode.FLY), nodes)
    objective = EnergyObjective(si, model)
    prm = prm_planner(si, objective, star=True)
    n = len(nodes)
    prm.growRoadmapPtc(ob.PlannerTerminationCondition(lambda: prm.milestoneCount() >= n))
    pdef = _pdef(space, si, objective, experiment)
    prm.setProblemDefinition(pdef)
    prm.solve(ob.plannerAlwaysTerminatingCondition())
    elapsed, cpu_s = time.perf_counter() - t, time.process_time() - cpu
    return _path_run("prm_star", seed, model, pdef, objective, elapsed, cpu_s, APPROXIMATE, prm)


def _run_sampling_planner(name: str, make: Callable, experiment: Experiment, seed: int, time_s: float) -> Run:
    world = World.from_experiment(experiment)
    shape = RobotShape.from_config(experiment.robot)
    model = EnergyModel.from_config(experiment.costs)
    space, si, _ = _setup_si(world, shape, (Mode.WALK, Mode.FLY), None)
    objective = EnergyObjective(si, model)
    pdef = _pdef(space, si, objective, experiment)
    planner = make(si)
    planner.setProblemDefinition(pdef)
    planner.setup()
    t, cpu = time.perf_counter(), time.process_time()
    status = planner.solve(float(time_s))
    elapsed, cpu_s = time.perf_counter() - t, time.process_time() - cpu
    code = EXACT if pdef.hasExactSolution() else (APPROXIMATE if pdef.hasSolution() else TIMEOUT)
    del status
    return _path_run(name, seed, model, pdef, objective, elapsed, cpu_s, code, planner)


def run_one(planner: str, experiment: Experiment, seed: int, time_s: float) -> Run:
    """One run of one planner (OMPL objects live and die inside)."""
    try:
        if planner == "mm_prm":
            return run_mm_prm(experiment, seed)
        if planner == "mm_prm_refined":
            return run_mm_prm(experiment, seed, refine=True)
        if planner == "mm_prm_fcl":
            return run_mm_prm(experiment, seed, batch_edges=False)
        if planner == "mm_prm_fly":
            return run_mm_prm(experiment, seed, (Mode.FLY,))
        if planner == "prm_star":
            return _run_prm_star(experiment, seed, time_s)
        if planner == "rrt_star":
            return _run_sampling_planner(planner, og.RRTstar, experiment, seed, time_s)
        if planner == "bit_star":
            return _run_sampling_planner(planner, og.BITstar, experiment, seed, time_s)
        raise ConfigError(f"--planners: unknown planner {planner!r} (valid: {', '.join(PLANNERS)})")
    finally:
        gc.collect()


@dataclass(frozen=True)
class Summary:
    planner: str
    runs: int
    success_rate: float
    energy_mean_J: float
    energy_std_J: float
    energy_min_J: float
    time_mean_s: float
    cpu_mean_s: float
    walk_mean_m: float
    fly_mean_m: float


def summarise(runs: Iterable[Run]) -> list[Summary]:
    by: dict[str, list[Run]] = {}
    for r in runs:
        by.setdefault(r.planner, []).append(r)
    out = []
    for name, rs in by.items():
        ok = [r for r in rs if r.solved]
        e = [r.energy_J for r in ok]
        nan = math.nan
        out.append(
            Summary(
                name,
                len(rs),
                len(ok) / len(rs),
                statistics.fmean(e) if e else nan,
                statistics.stdev(e) if len(e) > 1 else (0.0 if e else nan),
                min(e) if e else nan,
                statistics.fmean(r.time_s for r in rs),
                statistics.fmean(r.cpu_s for r in rs),
                statistics.fmean(r.walk_m for r in ok) if ok else nan,
                statistics.fmean(r.fly_m for r in ok) if ok else nan,
            )
        )
    return out


@dataclass(frozen=True)
class Comparison:
    experiment: str
    seeds: tuple[int, ...]
    time_s: float  # budget of the anytime planners
    ompl_seed: int
    runs: tuple[Run, ...]
    wall_s: float

    @property
    def summaries(self) -> list[Summary]:
        return summarise(self.runs)

    def to_dict(self) -> dict:
        return {
            "experiment": self.experiment,
            "seeds": list(self.seeds),
            "time_s": self.time_s,
            "ompl_seed": self.ompl_seed,
            "runs": [r.to_dict() for r in self.runs],
            "summary": [asdict(s) for s in self.summaries],
            "wall_s": self.wall_s,
        }


def run_compare(
    experiment: Experiment,
    seeds: Sequence[int] = tuple(range(5)),
    planners: Sequence[str] = PLANNERS,
    time_s: float = 5.0,
    ompl_seed: int = 1,
    progress: Optional[Callable[[Run], None]] = None,
) -> Comparison:
    """Every planner once per seed (seed = the node draw; OMPL's RNG is seeded once per process)."""
    unknown = [p for p in planners if p not in PLANNERS]
    if unknown:
        raise ConfigError(f"--planners: unknown planner {unknown[0]!r} (valid: {', '.join(PLANNERS)})")
    if time_s <= 0:
        raise ConfigError(f"--time {time_s}: must be > 0")
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)  # setSeed complains (and does nothing) once an RNG exists
    try:
        ou.RNG.setSeed(ompl_seed)
    finally:
        ou.setLogLevel(level)
    ompl_seed = int(ou.RNG.getSeed())  # the seed in force: ompl_seed only if no RNG existed yet
    t = time.perf_counter()
    runs = []
    for seed in seeds:
        for name in planners:
            r = run_one(name, experiment, seed, time_s)
            runs.append(r)
            if progress:
                progress(r)
    return Comparison(experiment.name, tuple(seeds), time_s, ompl_seed, tuple(runs), time.perf_counter() - t)


def format_comparison(c: Comparison) -> str:
    lines = [
        f"{c.experiment}: {len(c.seeds)} seeds, RRT*/BIT* budget {c.time_s:g} s, same space, validity and energy objective",
        f"{'planner':14s} {'success':>7s} {'energy mean [J]':>16s} {'std [J]':>8s} {'min [J]':>8s} {'walk [m]':>8s} {'fly [m]':>7s} {'time [s]':>8s} {'CPU [s]':>8s}",
    ]
    for s in c.summaries:
        def f(v, w, d=1):
            return f"{'-':>{w}s}" if math.isnan(v) else f"{v:{w}.{d}f}"

        lines.append(
            f"{s.planner:14s} {100 * s.success_rate:6.0f}% {f(s.energy_mean_J, 16)} {f(s.energy_std_J, 8)} {f(s.energy_min_J, 8)}"
            f" {f(s.walk_mean_m, 8, 2)} {f(s.fly_mean_m, 7, 2)} {f(s.time_mean_s, 8, 3)} {f(s.cpu_mean_s, 8, 3)}"
        )
    return "\n".join(lines)


_PROPERTIES = (
    ("time", "REAL", lambda r: f"{r.time_s:.6f}"),
    ("cpu time", "REAL", lambda r: f"{r.cpu_s:.6f}"),
    ("solved", "BOOLEAN", lambda r: str(int(r.solved))),
    ("approximate solution", "BOOLEAN", lambda r: str(int(r.status == APPROXIMATE))),
    ("status", "ENUM", lambda r: str(r.status)),
    ("best cost", "REAL", lambda r: "nan" if math.isnan(r.cost) else f"{r.cost:.6f}"),
    ("energy J", "REAL", lambda r: "nan" if math.isnan(r.energy_J) else f"{r.energy_J:.6f}"),
    ("walk length m", "REAL", lambda r: f"{r.walk_m:.6f}"),
    ("fly length m", "REAL", lambda r: f"{r.fly_m:.6f}"),
    ("transitions", "INTEGER", lambda r: str(r.transitions)),
    ("graph states", "INTEGER", lambda r: "" if r.graph_states is None else str(r.graph_states)),
    ("graph motions", "INTEGER", lambda r: "" if r.graph_motions is None else str(r.graph_motions)),
    ("seed", "INTEGER", lambda r: str(r.seed)),
)


def write_ompl_log(c: Comparison, path: Path, experiment: Experiment) -> None:
    """The comparison as an OMPL benchmark log (ompl::tools::Benchmark's text format)."""
    planners = list(dict.fromkeys(r.planner for r in c.runs))
    p = experiment.planner
    lines = [
        f"OMPL version {getattr(ompl, '__version__', '2.0.1')}",
        f"Experiment {c.experiment}_planner_comparison",
        "3 experiment properties",
        f"walk_nodes INTEGER = {p.walk_nodes}",
        f"fly_nodes INTEGER = {p.fly_nodes}",
        f"radius_m REAL = {p.radius}",
        f"Running on {socket.gethostname()}",
        f"Starting at {datetime.now().strftime('%Y-%m-%d %H:%M:%S')}",
        "<<<|",
        f"mmplan planner comparison on {c.experiment}: walk/fly SE3 x discrete mode space, energy objective;",
        f"seeds {list(c.seeds)}; RRT*/BIT* time budget {c.time_s} s",
        "|>>>",
        "<<<|",
        f"{platform.processor() or platform.machine()}",
        "|>>>",
        f"{c.ompl_seed} is the random seed",
        f"{c.time_s} seconds per run",
        "0 MB per run",
        f"{len(c.seeds)} runs per planner",
        f"{c.wall_s:.3f} seconds spent to collect the data",
        "1 enum type",
        "status|" + "|".join(STATUS_NAMES),
        f"{len(planners)} planners",
    ]
    for name in planners:
        runs = [r for r in c.runs if r.planner == name]
        lines.append(OMPL_NAMES[name])
        lines.append("0 common properties")
        lines.append(f"{len(_PROPERTIES)} properties for each run")
        lines += [f"{prop} {kind}" for prop, kind, _ in _PROPERTIES]
        lines.append(f"{len(runs)} runs")
        lines += ["".join(f"{fmt(r)}; " for _, _, fmt in _PROPERTIES) for r in runs]
        lines.append(".")
    write_text_atomic(path, "\n".join(lines) + "\n")
