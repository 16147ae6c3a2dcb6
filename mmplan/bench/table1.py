"""The paper's Table I: MM-PRM against the 0.25 m uniform grid, measured in one process.

Both methods run through the same ``MultiModalPlanner`` — same state space,
validity checks, edge rules, energy objective and OMPL PRM + A* — and differ
only in their node set and radius: the MM-PRM draws N_w + N_f random nodes
and connects neighbours within R; the grid takes every valid lattice node
(``mmplan.bench.grid``) and connects its 26 neighbours.  The grid's build
time includes generating and checking its lattice (the MM-PRM's includes its
sampling).
"""

from __future__ import annotations

import gc
import time
from dataclasses import asdict, dataclass
from typing import Optional

from mmplan.bench.grid import PAPER_SPACING_M, grid_nodes, grid_radius_m
from mmplan.config import Experiment
from mmplan.modes import Mode
from mmplan.planner import MultiModalPlanner
from mmplan.result import PlanResult
from mmplan.statespaces.robot import RobotShape
from mmplan.world import World

# Paper, Table I ("Comparison of the two discretization methods").
PAPER_TABLE1 = {
    "mm_prm": {"nodes": 500, "edges": 30920, "time_s": 12.1},
    "grid": {"nodes": 9892, "edges": 219340, "time_s": 78.29},
}


@dataclass(frozen=True)
class MethodRun:
    """One method's roadmap and query, as Table I reports it (plus the path's energy)."""

    method: str
    nodes: int
    walk_nodes: int
    fly_nodes: int
    edges: int  # undirected roadmap edges
    radius_m: float
    build_s: float  # node generation + roadmap
    query_s: float
    refine_s: float  # shortcut and local refinement of the A* path (mmplan.refine)
    total_s: float
    cpu_s: float  # process CPU time of node generation + build + query (robust on a shared machine)
    status: str
    energy_J: float
    energy_breakdown: dict
    roadmap_weight_J: float
    graph_path_energy_J: float  # the A* path on the graph, before refinement

    def to_dict(self) -> dict:
        return asdict(self)


def _method_run(method: str, planner: MultiModalPlanner, result: PlanResult, nodes_s: float, cpu_s: float) -> MethodRun:
    rm = result.roadmap
    build = nodes_s + planner.timing_s["roadmap"]
    query = result.timing_s["query"]
    refine = result.timing_s.get("refine", 0.0)
    return MethodRun(
        method=method,
        nodes=rm.n_nodes,
        walk_nodes=rm.count(Mode.WALK),
        fly_nodes=rm.count(Mode.FLY),
        edges=rm.n_edges,
        radius_m=float(planner.config.radius),
        build_s=build,
        query_s=query,
        refine_s=refine,
        total_s=build + query + refine,
        cpu_s=cpu_s,
        status=result.status,
        energy_J=float(result.energy_J),
        energy_breakdown=result.breakdown.to_dict(),
        roadmap_weight_J=float(result.roadmap_weight_J),
        graph_path_energy_J=float(result.roadmap_energy_J),
    )


def run_mm_prm(experiment: Experiment) -> tuple[MethodRun, PlanResult]:
    """MM-PRM at the experiment's planner settings (the paper's: N_w = N_f = 300, R = 4 m)."""
    cpu = time.process_time()
    planner = MultiModalPlanner.from_experiment(experiment)
    try:
        result = planner.query(experiment.start, experiment.goal)
        return _method_run("mm_prm", planner, result, 0.0, time.process_time() - cpu), result
    finally:
        del planner
        gc.collect()


def run_grid(experiment: Experiment, spacing_m: float = PAPER_SPACING_M, z_max_m: Optional[float] = None) -> tuple[MethodRun, PlanResult]:
    """The uniform grid: every valid lattice node, 26-connected, same checks, energy and A*."""
    t, cpu = time.perf_counter(), time.process_time()
    world = World.from_experiment(experiment)
    shape = RobotShape.from_config(experiment.robot)
    nodes = grid_nodes(world, shape, spacing_m, z_max_m, experiment.planner.modes)
    nodes_s = time.perf_counter() - t
    # the grid is the paper's baseline: its lattice, no improvement samples added to it
    config = experiment.planner.model_copy(update={"radius": grid_radius_m(spacing_m), "improve": 0})
    planner = MultiModalPlanner(experiment.world, experiment.robot, experiment.costs, config, f"{experiment.name} grid", nodes=nodes)
    try:
        result = planner.query(experiment.start, experiment.goal)
        return _method_run("grid", planner, result, nodes_s, time.process_time() - cpu), result
    finally:
        del planner
        gc.collect()


@dataclass(frozen=True)
class Table1:
    experiment: str
    spacing_m: float
    z_max_m: Optional[float]
    mm_prm: MethodRun
    grid: MethodRun
    costs: dict  # the cost model both paths were priced with

    @property
    def speedup(self) -> float:
        """Grid total time over MM-PRM total time (build + query), same process."""
        return self.grid.total_s / self.mm_prm.total_s

    @property
    def speedup_cpu(self) -> float:
        """The same ratio in process CPU time (what other load on the machine does not inflate)."""
        return self.grid.cpu_s / self.mm_prm.cpu_s

    @property
    def energy_gap(self) -> float:
        """(E_MM-PRM − E_grid) / E_grid."""
        return self.mm_prm.energy_J / self.grid.energy_J - 1.0

    def to_dict(self) -> dict:
        return {
            "experiment": self.experiment,
            "spacing_m": self.spacing_m,
            "z_max_m": self.z_max_m,
            "mm_prm": self.mm_prm.to_dict(),
            "grid": self.grid.to_dict(),
            "speedup": self.speedup,
            "speedup_cpu": self.speedup_cpu,
            "energy_gap": self.energy_gap,
            "costs": self.costs,
            "paper": PAPER_TABLE1,
        }


def run_table1(experiment: Experiment, spacing_m: float = PAPER_SPACING_M, z_max_m: Optional[float] = None, warm_up: bool = True) -> Table1:
    """Both methods on one experiment, in this process (MM-PRM first, after a warm-up run)."""
    if warm_up:
        run_mm_prm(experiment)  # first-use costs of imports, fcl and OMPL
    mm, _ = run_mm_prm(experiment)
    grid, _ = run_grid(experiment, spacing_m, z_max_m)
    return Table1(experiment.name, spacing_m, z_max_m, mm, grid, experiment.costs.model_dump(mode="json"))


def format_table1(t: Table1) -> str:
    band = "the whole volume" if t.z_max_m is None else f"fly layers with base z <= {t.z_max_m:g} m"
    p = PAPER_TABLE1
    mm, g = t.mm_prm, t.grid

    def energy(r: MethodRun) -> str:
        return f"{r.energy_J:.1f}" if r.status == "solved" else "no path"

    rows = [
        ("Number of nodes", f"{mm.nodes}", f"{g.nodes}", f"{p['mm_prm']['nodes']}", f"{p['grid']['nodes']}"),
        ("  walk / fly", f"{mm.walk_nodes} / {mm.fly_nodes}", f"{g.walk_nodes} / {g.fly_nodes}", "", ""),
        ("Number of edges (undirected)", f"{mm.edges}", f"{g.edges}", f"{p['mm_prm']['edges']}", f"{p['grid']['edges']}"),
        ("Connection radius [m]", f"{mm.radius_m:g}", f"{g.radius_m:.3f}", "4", "?"),
        ("Build time [s]", f"{mm.build_s:.3f}", f"{g.build_s:.2f}", "", ""),
        ("Query time (A*) [s]", f"{mm.query_s:.3f}", f"{g.query_s:.2f}", "", ""),
        ("Refinement time [s]", f"{mm.refine_s:.3f}", f"{g.refine_s:.2f}", "", ""),
        ("Computation time [s]", f"{mm.total_s:.3f}", f"{g.total_s:.2f}", f"{p['mm_prm']['time_s']}", f"{p['grid']['time_s']}"),
        ("CPU time [s]", f"{mm.cpu_s:.3f}", f"{g.cpu_s:.2f}", "", ""),
        ("A* path energy on the graph [J]", f"{mm.graph_path_energy_J:.1f}", f"{g.graph_path_energy_J:.1f}", "", ""),
        ("Path energy, refined [J]", energy(mm), energy(g), "", ""),
    ]
    head = ("", "MM-PRM", f"grid {t.spacing_m:g} m", "paper MM-PRM", "paper grid")
    widths = [max(len(r[i]) for r in rows + [head]) for i in range(5)]
    fmt = lambda r: "  ".join(r[0].ljust(widths[0]) if i == 0 else r[i].rjust(widths[i]) for i in range(5))  # noqa: E731
    lines = [f"Table I, {t.experiment}: MM-PRM vs uniform grid ({band}), one process", fmt(head)]
    lines += [fmt(r) for r in rows]
    paper_ratio = p["grid"]["time_s"] / p["mm_prm"]["time_s"]
    lines.append(
        f"speed-up (grid time / MM-PRM time): {t.speedup:.1f}x wall, {t.speedup_cpu:.1f}x CPU here; paper {paper_ratio:.1f}x"
    )
    if mm.status == "solved" and g.status == "solved":
        lines.append(f"energy: MM-PRM {100 * t.energy_gap:+.2f}% against the grid")
    return "\n".join(lines)
