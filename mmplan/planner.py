"""MM-PRM on OMPL: wires the walk/fly state space, sampler, validity and energy objective.

``MultiModalPlanner`` owns one roadmap and answers many start/goal queries
(multi-query PRM); ``plan(experiment)`` is the one-shot convenience.

How the pieces meet OMPL's PRM:
- the node set is drawn up front (``draw_nodes``) and handed to PRM through a
  ValidStateSampler; PRM adds each node as a milestone and tries every
  earlier node within R (k-nearest with k large enough to cover the R-ball,
  plus a motion validator that rejects edges longer than R — the bindings
  expose no radius strategy);
- every candidate edge among drawn nodes is decided in one vectorised pass
  (``batch_edge_validity``, ``edge_weights_J``) before PRM runs, so its
  motion validator and objective answer from a table; start and goal
  connections go through fcl;
- the query runs PRM's own A* with ``motionCostHeuristic``.  PRM.solve with a
  Python objective deadlocks unless it is given an always-terminating
  condition, under which PRM connects start and goal and returns A*'s path as
  an "approximate" solution whose difference is 0 when the goal was reached.
"""

from __future__ import annotations

import gc
import math
import time
from collections import deque
from typing import Iterable, Optional

import numpy as np
import ompl.base as ob
import ompl.geometric as og
import ompl.util as ou
from scipy.spatial import cKDTree
from tqdm import tqdm

from mmplan.config import CostConfig, Experiment, PlannerConfig, PoseConfig, RobotConfig, WorldConfig, parse_modes, require_experiment
from mmplan.costs.energy import EnergyBreakdown, EnergyModel, edge_weights_J, path_energy
from mmplan.costs.objective import EnergyObjective
from mmplan.errors import ConfigError, WorldError
from mmplan.modes import Mode
from mmplan.refine import PathRefiner, RefineSettings
from mmplan.result import NO_PATH, SOLVED, PlanResult, Roadmap, Waypoint
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.sampler import NodeSet, NodeSetSampler, draw_nodes
from mmplan.statespaces.space import NON_POSITION_DISTANCE_MAX, make_state_space, read_mode, read_position, write_state
from mmplan.statespaces.validity import (
    EdgeTable,
    MultiModalMotionValidator,
    WorldValidityChecker,
    batch_edge_validity,
    state_rejection,
    transform_clearance,
)
from mmplan.world import World

ou.setLogLevel(ou.LOG_ERROR)

_EMPTY_BREAKDOWN = EnergyBreakdown(0.0, 0.0, 0.0, 0.0, 0, 0.0, 0.0)


class MultiModalPlanner:
    """One MM-PRM roadmap over a world, reused across start/goal queries."""

    def __init__(
        self,
        world: WorldConfig,
        robot: RobotConfig = RobotConfig(),
        costs: CostConfig = CostConfig(),
        planner: PlannerConfig = PlannerConfig(),
        name: str = "",
        batch_edges: bool = True,
        nodes: Optional[NodeSet] = None,
    ):
        """``batch_edges=False`` decides every roadmap edge inside OMPL's callbacks with fcl
        instead of the vectorised pass: the same roadmap, slower (a baseline and a cross-check).
        ``nodes`` replaces the random draw with a given node set (e.g. a uniform grid); its
        nodes must be valid states (``state_rejection`` is None)."""
        self.world = World(world, robot.safety_margin_m)
        self.shape = RobotShape.from_config(robot)
        self.energy = EnergyModel.from_config(costs)
        self.config = planner
        self.name = name
        self.modes = tuple(planner.modes)
        self.batch_edges = batch_edges
        self._given_nodes = nodes
        self.timing_s: dict[str, float] = {}
        self._built = False

    @staticmethod
    def from_experiment(experiment: Experiment, batch_edges: bool = True) -> "MultiModalPlanner":
        return MultiModalPlanner(experiment.world, experiment.robot, experiment.costs, experiment.planner, experiment.name, batch_edges)

    # ------------------------------------------------------------------ build
    def build(self, progress: bool = False) -> "MultiModalPlanner":
        """Draw the nodes, decide their edges and let OMPL's PRM build the roadmap (once).

        ``progress`` shows a bar of milestones added (on stderr) while PRM runs."""
        if self._built:
            return self
        t = time.perf_counter()
        if self._given_nodes is not None:
            drawn = self._given_nodes
        else:
            # Draw both node sets whatever the modes, so a flight-only baseline
            # flies over exactly the multi-modal planner's fly nodes.
            rng = np.random.default_rng(self.config.seed)
            drawn = draw_nodes(self.world, self.shape, self.config.walk_nodes, self.config.fly_nodes, rng)
        keep = np.isin(drawn.modes, [m.index for m in self.modes])
        self.nodes = NodeSet(drawn.positions_m[keep], drawn.yaws_rad[keep], drawn.modes[keep], drawn.surface_ids[keep], drawn.attempts)
        self.timing_s["sampling"] = time.perf_counter() - t

        t = time.perf_counter()
        p = self.nodes.positions_m
        search_radius = self.config.radius + NON_POSITION_DISTANCE_MAX
        self._tree = cKDTree(p) if len(p) else None
        pairs = self._tree.query_pairs(search_radius, output_type="ndarray") if len(p) > 1 else np.zeros((0, 2), np.int64)
        # PRM links a new milestone to its k nearest earlier ones: k must cover the R-ball.
        later = np.maximum(pairs[:, 0], pairs[:, 1]) if len(pairs) else np.zeros(0, np.int64)
        self._k_build = int(np.bincount(later).max()) if len(later) else 1
        self.timing_s["neighbours"] = time.perf_counter() - t

        t = time.perf_counter()
        walk = self.nodes.modes == Mode.WALK.index
        can_transform = np.ones(len(p), dtype=bool)
        if Mode.FLY in self.modes and np.any(walk):
            can_transform[walk] = transform_clearance(self.world, self.shape, p[walk])
        self.timing_s["state_checks"] = time.perf_counter() - t

        t = time.perf_counter()
        if self.batch_edges:
            valid = batch_edge_validity(
                self.world, self.shape, self.config.radius, self.modes, p, self.nodes.modes, self.nodes.surface_ids, can_transform, pairs
            )
        self.timing_s["motion_checks"] = time.perf_counter() - t
        t = time.perf_counter()
        if self.batch_edges:
            weights = edge_weights_J(self.energy, p[pairs[:, 0]], self.nodes.modes[pairs[:, 0]], p[pairs[:, 1]], self.nodes.modes[pairs[:, 1]])
            self.table = EdgeTable(p, pairs, valid, weights)
        else:
            self.table = EdgeTable(np.zeros((0, 3)), np.zeros((0, 2), np.int64), np.zeros(0, bool), np.zeros(0))
        self.timing_s["costs"] = time.perf_counter() - t

        t = time.perf_counter()
        self._setup_ompl()
        n = len(self.nodes)
        prm = self._prm
        with tqdm(total=n, desc="roadmap", unit="node", disable=not progress, leave=False, mininterval=0.25) as bar:

            def done() -> bool:
                count = prm.milestoneCount()
                bar.update(count - bar.n)
                return count >= n

            prm.growRoadmapPtc(ob.PlannerTerminationCondition(done))
        self.timing_s["ompl_roadmap"] = time.perf_counter() - t
        self.timing_s["roadmap"] = sum(self.timing_s[k] for k in ("sampling", "neighbours", "state_checks", "motion_checks", "costs", "ompl_roadmap"))
        self.edges = pairs[valid] if self.batch_edges else self._edges_from_ompl()
        self._roadmap = Roadmap(p.copy(), self.nodes.modes.copy(), self.edges.copy())
        self._built = True
        return self

    def _setup_ompl(self) -> None:
        space = make_state_space(self.world)
        si = ob.SpaceInformation(space)
        si.setStateValidityChecker(WorldValidityChecker(si, self.world, self.shape))
        self._validator = MultiModalMotionValidator(si, self.world, self.shape, self.config.radius, self.modes, self.table)
        si.setMotionValidator(self._validator)
        nodes = self.nodes
        si.setValidStateSamplerAllocator(lambda si_: NodeSetSampler(si_, nodes))
        si.setup()
        self._objective = EnergyObjective(si, self.energy, self.table)
        pdef = ob.ProblemDefinition(si)
        pdef.setOptimizationObjective(self._objective)
        prm = og.PRM(si)
        prm.setProblemDefinition(pdef)
        prm.setMaxNearestNeighbors(max(self._k_build, 1))
        prm.setup()
        self._space, self._si, self._prm = space, si, prm

    def _edges_from_ompl(self) -> np.ndarray:
        """Undirected edges (i, j), i < j, of PRM's graph, in node-set indices."""
        pd = ob.PlannerData(self._si)
        self._prm.getPlannerData(pd)
        index = {tuple(map(float, q)): i for i, q in enumerate(self.nodes.positions_m)}
        ids = [index[read_position(pd.getVertex(v).getState())] for v in range(pd.numVertices())]
        edges = {tuple(sorted((ids[v], ids[u]))) for v in range(pd.numVertices()) for u in pd.getEdges(v)}
        return np.array(sorted(edges), dtype=np.int64).reshape(-1, 2)

    @property
    def roadmap(self) -> Roadmap:
        self.build()
        return self._roadmap

    @property
    def space_information(self) -> ob.SpaceInformation:
        """The OMPL SpaceInformation (state space, validity checker, motion validator) after build()."""
        self.build()
        return self._si

    @property
    def objective(self) -> EnergyObjective:
        self.build()
        return self._objective

    @property
    def motion_checks(self) -> dict[str, int]:
        """checkMotion calls OMPL made so far: answered from the edge table, or by fcl."""
        return {"table": self._validator.table_checks, "fcl": self._validator.direct_checks}

    @property
    def ompl_milestones(self) -> int:
        return int(self._prm.milestoneCount())

    @property
    def ompl_edges(self) -> int:
        return int(self._prm.edgeCount())

    # ------------------------------------------------------------------ query
    def check_query_state(self, pose: PoseConfig, field: str) -> None:
        """Raise WorldError naming ``field`` if the pose cannot start or end a path."""
        reason = state_rejection(self.world, self.shape, np.array(pose.position), pose.mode)
        if reason:
            pos = [float(v) for v in pose.position]
            raise WorldError(f"{field}.position = {pos} ({pose.mode.value}): {reason}")
        if pose.mode is Mode.FLY and Mode.FLY not in self.modes:
            raise ConfigError(f"{field}.mode = fly, but planner.modes = [{', '.join(m.value for m in self.modes)}]")

    def query(self, start: PoseConfig, goal: PoseConfig) -> PlanResult:
        """Energy-optimal path from start to goal on the roadmap (A* with the energy heuristic)."""
        self.check_query_state(start, "start")
        self.check_query_state(goal, "goal")
        self.build()
        if tuple(start.position) == tuple(goal.position) and start.mode is goal.mode:
            # already there (PRM finds no path from a state to itself): standing still costs nothing
            timing = dict(self.timing_s, query=0.0, refine=0.0, total=self.timing_s["roadmap"])
            positions = np.array([start.position, goal.position], dtype=float)
            return self._solved(self._waypoints(positions, np.array([start.mode.index] * 2), start, goal), timing, 0.0, 0.0)
        t = time.perf_counter()
        k = self._k_build
        if self._tree is not None:
            reach = self.config.radius + NON_POSITION_DISTANCE_MAX
            for pose in (start, goal):
                k = max(k, len(self._tree.query_ball_point(pose.position, reach)) + 2)
        if k != self._prm.getMaxNearestNeighbors():
            self._prm.setMaxNearestNeighbors(k)
        pdef = ob.ProblemDefinition(self._si)
        pdef.setOptimizationObjective(self._objective)
        s = self._space.allocState()
        g = self._space.allocState()
        write_state(s, start.position, start.yaw, start.mode)
        write_state(g, goal.position, goal.yaw, goal.mode)
        pdef.setStartAndGoalStates(s, g, 1e-9)
        self._prm.setProblemDefinition(pdef)
        self._prm.solve(ob.plannerAlwaysTerminatingCondition())
        path = pdef.getSolutionPath() if pdef.hasSolution() else None
        reached = path is not None and pdef.getSolutionDifference() <= 1e-9
        states = []
        if path is not None:
            states = [(read_position(path.getState(i)), read_mode(path.getState(i))) for i in range(path.getStateCount())]
        query_s = time.perf_counter() - t
        if not reached:
            timing = dict(self.timing_s, query=query_s, refine=0.0, total=self.timing_s["roadmap"] + query_s)
            result = self._no_path(pdef, start, goal, states, timing)
            self._prm.clearQuery()
            return result
        self._prm.clearQuery()
        weight_J = float(path.cost(self._objective).value())
        t = time.perf_counter()
        positions = np.array([p for p, _ in states])
        modes = np.array([m.index for _, m in states])
        roadmap_energy_J = path_energy(self.energy, positions, modes).total_J
        if self.config.refine:
            settings = RefineSettings(min_step_m=self.config.refine_min_step_m)
            positions, modes = PathRefiner(self.world, self.shape, self.energy, self.modes, settings).refine(positions, modes)
        refine_s = time.perf_counter() - t
        timing = dict(self.timing_s, query=query_s, refine=refine_s, total=self.timing_s["roadmap"] + query_s + refine_s)
        waypoints = self._waypoints(positions, modes, start, goal)
        return self._solved(waypoints, timing, weight_J, roadmap_energy_J)

    def _waypoints(self, positions: np.ndarray, modes: np.ndarray, start: PoseConfig, goal: PoseConfig) -> tuple[Waypoint, ...]:
        pts = [np.array(p, dtype=float) for p in positions]
        yaws = []
        heading = start.yaw
        for i in range(len(pts)):
            if i + 1 < len(pts):
                d = pts[i + 1] - pts[i]
                if math.hypot(d[0], d[1]) > 1e-6:
                    heading = math.atan2(d[1], d[0])
            yaws.append(heading if i + 1 < len(pts) else goal.yaw)
        return tuple(Waypoint(p, y, Mode.from_index(m)) for p, y, m in zip(pts, yaws, modes))

    def _common(self) -> dict:
        return dict(
            roadmap=self._roadmap,
            cost_model=self.energy.to_dict(),
            robot={**self.shape.to_dict(), "safety_margin_m": self.world.margin_m},
            seed=self.config.seed,
            modes=self.modes,
            experiment=self.name,
        )

    def _solved(self, waypoints, timing, weight_J: float, roadmap_energy_J: float) -> PlanResult:
        positions = np.array([w.position for w in waypoints])
        modes = np.array([w.mode.index for w in waypoints])
        breakdown = path_energy(self.energy, positions, modes)
        return PlanResult(
            status=SOLVED,
            message=f"solved: {len(waypoints)} waypoints, {breakdown.transitions} transitions",
            energy_J=breakdown.total_J,
            breakdown=breakdown,
            waypoints=waypoints,
            timing_s=timing,
            roadmap_weight_J=weight_J,
            roadmap_energy_J=roadmap_energy_J,
            **self._common(),
        )

    def _no_path(self, pdef, start, goal, states, timing) -> PlanResult:
        reach = self._reachable_from_start()
        walk = sum(1 for m in reach.values() if m is Mode.WALK)
        fly = len(reach) - walk
        gp = np.array(goal.position)
        closest = min(reach, key=lambda p: float(np.linalg.norm(np.array(p) - gp)), default=tuple(start.position))
        gap = float(np.linalg.norm(np.array(closest) - gp))
        message = (
            f"no path: from the start the roadmap reaches {len(reach)} nodes ({walk} walk, {fly} fly); "
            f"the closest is {gap:.2f} m from the goal, at [{', '.join(f'{v:.2f}' for v in closest)}] "
            f"(modes: {', '.join(m.value for m in self.modes)}; try more nodes, a larger radius or another seed)"
        )
        return PlanResult(
            status=NO_PATH,
            message=message,
            energy_J=float("nan"),
            breakdown=_EMPTY_BREAKDOWN,
            waypoints=(),
            timing_s=timing,
            extra={"reachable_nodes": len(reach), "closest_to_goal_m": gap},
            **self._common(),
        )

    def _reachable_from_start(self) -> dict[tuple, Mode]:
        """Base point → mode of every PRM vertex connected to the query's start vertex."""
        pd = ob.PlannerData(self._si)
        self._prm.getPlannerData(pd)
        if pd.numStartVertices() == 0:
            return {}
        first = pd.getStartIndex(0)
        seen = {first}
        queue = deque([first])
        while queue:
            v = queue.popleft()
            for u in list(pd.getEdges(v)) + list(pd.getIncomingEdges(v)):
                if u not in seen:
                    seen.add(u)
                    queue.append(u)
        out = {}
        for v in seen:
            st = pd.getVertex(v).getState()
            out[read_position(st)] = read_mode(st)
        return out


def plan(experiment: Experiment, modes: Optional[Iterable[Mode]] = None, progress: bool = False) -> PlanResult:
    """Build a roadmap for the experiment and answer its start/goal query.

    ``modes`` overrides ``experiment.planner.modes`` (e.g. ``[Mode.FLY]`` for the flight-only baseline).
    """
    experiment = require_experiment(experiment)
    if modes is not None:
        modes = parse_modes(modes)
        experiment = experiment.model_copy(update={"planner": experiment.planner.model_copy(update={"modes": modes})})
    planner = MultiModalPlanner.from_experiment(experiment)
    try:
        planner.check_query_state(experiment.start, "start")
        planner.check_query_state(experiment.goal, "goal")
        planner.build(progress=progress)
        return planner.query(experiment.start, experiment.goal)
    finally:
        del planner
        gc.collect()
