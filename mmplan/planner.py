"""MM-PRM on OMPL: wires the walk/fly state space, sampler, validity and energy objective.

``MultiModalPlanner`` owns one roadmap and answers many start/goal queries
(multi-query PRM); ``plan(experiment)`` is the one-shot convenience.

How the pieces meet OMPL's PRM:
- the node set is drawn up front (``draw_nodes``; counts from densities with
  ``auto``) and handed to PRM through a ValidStateSampler; PRM adds each node
  as a milestone and tries every earlier node within R: the bindings expose
  no radius strategy, so PRM's k-nearest k is set before each milestone (from
  the terminating condition) to the number of earlier nodes within R, and the
  motion validator rejects pairs never screened (longer than R);
- every candidate edge among drawn nodes is decided in one vectorised pass
  (``batch_edge_validity``, ``edge_weights_J``) before PRM runs, so its
  motion validator and objective answer from a table (``EdgeTable``, which
  knows PRM's state objects by identity: a callback reads no coordinates);
  start and goal are screened the same way when a query adds them to the graph;
- after the first path, improvement rounds add nodes near it (``improvement_nodes``)
  the same way and query again;
- queries are isolated: when a query ends its start, goal and improvement
  states are hidden (no new edge reaches them).  PRM cannot remove states, so
  they stay in its graph; a path that avoids them is also the optimum of the
  graph without them, and when A*'s path passes one, PRM's graph is rebuilt
  from the edge table without them (``_rebuild``) and A* runs again.  A
  query's answer does not depend on the queries before it;
- the query runs PRM's own A* with ``motionCostHeuristic``.  PRM.solve with a
  Python objective deadlocks unless it is given an always-terminating
  condition, under which PRM connects start and goal and returns A*'s path as
  an "approximate" solution whose difference is 0 when the goal was reached.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import resource
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Optional

import numpy as np
import ompl.base as ob
import ompl.util as ou
from scipy.spatial import cKDTree
from tqdm import tqdm

from mmplan.config import AUTO, CostConfig, Experiment, PlannerConfig, PoseConfig, RobotConfig, WorldConfig, parse_modes, require_experiment
from mmplan.config_base import short_repr
from mmplan.costs.energy import EnergyBreakdown, EnergyModel, edge_walks, edge_weights_J, path_energy
from mmplan.costs.surfaces import path_time_s
from mmplan.errors import ConfigError, WorldError
from mmplan.modes import Mode
from mmplan.refine import PathRefiner, RefineSettings
from mmplan.roadmap_file import RoadmapFile, load_roadmap
from mmplan.result import NO_PATH, SOLVED, PlanResult, Roadmap, Waypoint
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.roadmap_objective import RoadmapObjective
from mmplan.statespaces.sampler import NodeFeed, NodeSet, draw_nodes
from mmplan.statespaces.setup import prm_planner, space_information
from mmplan.statespaces.space import NON_POSITION_DISTANCE_MAX, read_mode, read_position, write_state
from mmplan.statespaces.validity import EdgeTable, batch_edge_validity, state_is_valid, state_rejection, transform_clearance
from mmplan.world import World, overlapping_pairs, walk_regions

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
        edges: Optional[np.ndarray] = None,
        walk_regions: tuple = (),
    ):
        """``batch_edges=False`` decides every roadmap edge inside OMPL's callbacks with fcl
        instead of the vectorised pass: the same roadmap, slower (a baseline and a cross-check).
        ``nodes`` replaces the random draw with a given node set (e.g. a uniform grid); its
        nodes must be valid states (``state_rejection`` is None).  ``edges`` (with ``nodes``,
        from a saved roadmap) are the valid edges among them: their checks are skipped."""
        self.world = World(world, robot.safety_margin_m, walk_regions)  # walk_regions: mmplan.world.walk_regions
        self.shape = RobotShape.from_config(robot)
        self.energy = dataclasses.replace(EnergyModel.from_config(costs), walk_regions=self.world.walk_regions)
        self.config = planner
        self.name = name
        self.modes = tuple(planner.modes)
        self.batch_edges = batch_edges
        self._given_nodes = nodes
        self._given_edges = None if edges is None else np.asarray(edges, dtype=np.int64).reshape(-1, 2)
        self.timing_s: dict[str, float] = {}
        self.rebuilds = 0  # times PRM's graph was rebuilt without earlier queries' states
        self._built = False
        self._roadmap: Optional[Roadmap] = None

    @staticmethod
    def from_experiment(experiment: Experiment, batch_edges: bool = True) -> "MultiModalPlanner":
        experiment = require_experiment(experiment)
        return MultiModalPlanner(
            experiment.world, experiment.robot, experiment.costs, experiment.planner, experiment.name, batch_edges, walk_regions=walk_regions(experiment)
        )

    @staticmethod
    def from_roadmap(roadmap: RoadmapFile, experiment: Optional[Experiment] = None) -> "MultiModalPlanner":
        """A planner on a saved roadmap, for ``experiment`` (default: the one it was built from);
        ConfigError if the roadmap was built for another world, robot, costs, radius, modes or friction gait."""
        experiment = roadmap.experiment if experiment is None else experiment
        roadmap.check_matches(experiment)
        return MultiModalPlanner(
            experiment.world, experiment.robot, experiment.costs, experiment.planner, experiment.name, nodes=roadmap.nodes, edges=roadmap.edges,
            walk_regions=walk_regions(experiment),
        )

    # ------------------------------------------------------------------ sizes
    def node_counts(self) -> tuple[int, int]:
        """(N_w, N_f): the configured counts, ``auto`` resolved from the densities and the world."""
        return resolve_node_counts(self.config, self.world, self.shape)

    def estimate(self) -> "BuildEstimate":
        """Candidate edges, peak memory and build time of the roadmap, before building it."""
        n_walk, n_fly = (0, 0) if self._given_nodes is not None else self.node_counts()
        if self._given_nodes is not None:
            n_walk, n_fly = self._given_nodes.count(Mode.WALK), self._given_nodes.count(Mode.FLY)
        return estimate_build(self.world, self.shape, n_walk, n_fly, self.config.radius)

    def _check_size(self) -> None:
        est = self.estimate()
        available = available_memory_bytes()
        too_big = est.memory_bytes > available
        too_long = est.time_s > MAX_BUILD_S
        if not (too_big or too_long):
            return
        c = self.config
        fields = []  # the setting(s) behind the size: the larger node count, and the other if comparable
        largest = max(est.n_walk, est.n_fly)
        for mode, count, density in ((Mode.WALK, c.walk_nodes, "walk_density_per_m2"), (Mode.FLY, c.fly_nodes, "fly_density_per_m3")):
            n = est.n_walk if mode is Mode.WALK else est.n_fly
            if n and n >= largest / 2:
                fields.append(f"planner.{density} = {getattr(c, density)} ({n} {mode.value} nodes)" if count == AUTO else f"planner.{mode.value}_nodes = {count}")
        limit = (
            f"{est.memory_bytes / 1e9:.3g} GB of memory ({available / 1e9:.3g} GB available)"
            if too_big
            else f"about {est.time_s:.0f} s to build (limit {MAX_BUILD_S:.0f} s)"
        )
        raise ConfigError(
            f"{', '.join(fields)}: the roadmap would have about {est.candidate_edges:.3g} candidate edges and need {limit};"
            " lower the node counts or planner.radius, or force the build (force=True, --force)"
        )

    # ------------------------------------------------------------------ build
    def build(self, progress: bool = False, force: bool = False) -> "MultiModalPlanner":
        """Draw the nodes, decide their edges and let OMPL's PRM build the roadmap (once).

        Refuses (ConfigError naming the field) a roadmap whose estimated memory exceeds what is
        available or whose estimated build time exceeds MAX_BUILD_S, unless ``force``.
        ``progress`` shows a bar of milestones added (on stderr) while PRM runs."""
        if self._built:
            return self
        if not force:
            self._check_size()
        for stage in ("sampling", "neighbours", "state_checks", "motion_checks", "costs"):
            self.timing_s[stage] = 0.0
        t = time.perf_counter()
        if self._given_nodes is not None:
            drawn = self._given_nodes
        else:
            # Draw both node sets whatever the modes, so a flight-only baseline
            # flies over exactly the multi-modal planner's fly nodes.
            n_walk, n_fly = self.node_counts()
            rng = np.random.default_rng(self.config.seed)
            drawn = draw_nodes(self.world, self.shape, n_walk, n_fly, rng)
        keep = np.isin(drawn.modes, [m.index for m in self.modes])
        self.nodes = NodeSet(drawn.positions_m[keep], drawn.yaws_rad[keep], drawn.modes[keep], drawn.surface_ids[keep], drawn.attempts)
        self.timing_s["sampling"] = time.perf_counter() - t

        # Every state PRM's graph holds, in the order PRM added it: roadmap nodes, then per query its
        # start, goal and improvement samples; the table's state ids are the same indices.
        self._graph = _GraphStates()
        self._node_edges: list[np.ndarray] = []
        self.table = EdgeTable(decides=self.batch_edges)
        self._feed = NodeFeed(self.nodes)
        self._space, self._si, self._validator = space_information(self.world, self.shape, self.config.radius, self.modes, self.table, self._feed)
        self._objective = RoadmapObjective(self._si, self.energy, self.table)
        self._prm = prm_planner(self._si, self._objective)
        k_next = self._add_states(self.nodes.positions_m, self.nodes.yaws_rad, self.nodes.modes, self.nodes.surface_ids, is_node=True)

        t = time.perf_counter()
        self._grow(k_next, progress)
        self.timing_s["ompl_roadmap"] = time.perf_counter() - t
        self.timing_s["roadmap"] = sum(self.timing_s[k] for k in ("sampling", "neighbours", "state_checks", "motion_checks", "costs", "ompl_roadmap"))
        self._built = True
        return self

    def _add_states(self, positions: np.ndarray, yaws: np.ndarray, modes: np.ndarray, surface_ids: np.ndarray, is_node: bool) -> np.ndarray:
        """Screen the candidate edges of new graph states against every visible state PRM holds.

        Returns, per new state, how many earlier states in PRM's graph (hidden ones too) lie within
        R (plus the distance's non-positional part): the k that PRM's k-nearest strategy
        needs for that state, so each milestone tries exactly its R-ball.  (Trying only up to a
        state's farthest valid edge asked 2% fewer checkMotion calls at 20,000 nodes, which saved
        less CPU than working out those k cost.)"""
        g = self._graph
        n0 = len(g)
        t = time.perf_counter()
        walk = modes == Mode.WALK.index
        can_transform = np.ones(len(positions), dtype=bool)
        if Mode.FLY in self.modes and np.any(walk):
            can_transform[walk] = transform_clearance(self.world, self.shape, positions[walk])
        g.append(positions, yaws, modes, surface_ids, can_transform, is_node)
        self.table.add_states(positions, modes)
        self.timing_s["state_checks"] += time.perf_counter() - t

        t = time.perf_counter()
        p = g.positions_m
        pairs = _pairs_with_new(p, n0, self.config.radius + NON_POSITION_DISTANCE_MAX, np.flatnonzero(g.in_graph[:n0]))
        k_next = np.bincount(pairs[:, 1] - n0, minlength=len(positions))
        pairs = pairs[~self.table.hidden[pairs[:, 0]]]
        self.timing_s["neighbours"] += time.perf_counter() - t
        if not self.batch_edges:
            return k_next

        t = time.perf_counter()
        if is_node and n0 == 0 and self._given_edges is not None:
            # a saved roadmap: its edges are the valid candidates
            n = len(p)
            known = np.sort(self._given_edges, axis=1)
            valid = np.isin(pairs[:, 0] * n + pairs[:, 1], known[:, 0] * n + known[:, 1])
        else:
            valid = batch_edge_validity(self.world, self.shape, self.config.radius, self.modes, p, g.modes, g.surface_ids, g.can_transform, pairs)
        self.timing_s["motion_checks"] += time.perf_counter() - t
        t = time.perf_counter()
        ok = pairs[valid]
        weights = edge_weights_J(self.energy, p[ok[:, 0]], g.modes[ok[:, 0]], p[ok[:, 1]], g.modes[ok[:, 1]])
        self.table.add_edges(ok, weights)
        both_nodes = g.is_node[ok[:, 0]] & g.is_node[ok[:, 1]]
        self._node_edges.append(g.node_index[ok[both_nodes]])
        self.timing_s["costs"] += time.perf_counter() - t
        return k_next

    def _grow(self, k_next: np.ndarray, progress: bool = False) -> None:
        """Let PRM add the feed's next ``len(k_next)`` milestones, each trying its own R-ball."""
        prm = self._prm
        base = prm.milestoneCount()
        n = len(k_next)
        ks = np.maximum(k_next, 1).tolist()
        current = [0]
        with tqdm(total=n, desc="roadmap", unit="node", disable=not progress, leave=False, mininterval=0.25) as bar:

            def done() -> bool:
                count = prm.milestoneCount() - base
                if progress:
                    bar.update(count - bar.n)
                if count >= n:
                    return True
                k = ks[count]
                if k != current[0]:
                    prm.setMaxNearestNeighbors(k)
                    current[0] = k
                return False

            self.table.bind = True  # every state PRM hands checkMotion here is a milestone it keeps
            try:
                prm.growRoadmapPtc(ob.PlannerTerminationCondition(done))
            finally:
                self.table.bind = False

    @property
    def edges(self) -> np.ndarray:
        """Undirected roadmap edges (i, j) in node indices (query states left out)."""
        self.build()
        if not self.batch_edges:
            return self._edges_from_ompl()
        return np.concatenate(self._node_edges).reshape(-1, 2) if self._node_edges else np.zeros((0, 2), np.int64)

    def _edges_from_ompl(self) -> np.ndarray:
        """Undirected edges (i, j), i < j, of PRM's graph between roadmap nodes, in node-set indices."""
        pd = ob.PlannerData(self._si)
        self._prm.getPlannerData(pd)
        index = {(*map(float, q), int(m)): i for i, (q, m) in enumerate(zip(self.nodes.positions_m, self.nodes.modes))}
        states = [pd.getVertex(v).getState() for v in range(pd.numVertices())]
        ids = [index.get((*read_position(st), read_mode(st).index)) for st in states]
        edges = {tuple(sorted((ids[v], ids[u]))) for v in range(pd.numVertices()) for u in pd.getEdges(v) if ids[v] is not None and ids[u] is not None}
        return np.array(sorted(edges), dtype=np.int64).reshape(-1, 2)

    @property
    def roadmap(self) -> Roadmap:
        """The roadmap as built (queries' states and improvement samples are not part of it)."""
        self.build()
        if self._roadmap is None:
            arrays = [a.copy() for a in (self.nodes.positions_m, self.nodes.modes, self.edges)]
            for a in arrays:
                a.setflags(write=False)  # shared by every result of this planner
            self._roadmap = Roadmap(*arrays)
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
        if not isinstance(pose, PoseConfig):
            raise ConfigError(f"{field}: expected a PoseConfig, got {type(pose).__name__} {short_repr(pose)}")
        reason = state_rejection(self.world, self.shape, np.array(pose.position), pose.mode)
        if reason:
            pos = [float(v) for v in pose.position]
            raise WorldError(f"{field}.position = {pos} ({pose.mode.value}): {reason}")
        if pose.mode is Mode.FLY and Mode.FLY not in self.modes:
            raise ConfigError(f"{field}.mode = fly, but planner.modes = [{', '.join(m.value for m in self.modes)}]")

    def query(self, start: PoseConfig, goal: PoseConfig) -> PlanResult:
        """Energy-optimal path from start to goal on the roadmap (A* with the energy heuristic),
        refined, then improved for ``planner.improve`` rounds (samples near the path and the
        boxes it grazes join PRM's graph, which is queried again), or until
        ``planner.improve_time_s`` has passed.  The query's states are hidden when it ends, so
        the answer does not depend on earlier queries."""
        self.check_query_state(start, "start")
        self.check_query_state(goal, "goal")
        self.build()
        if tuple(start.position) == tuple(goal.position) and start.mode is goal.mode:
            timing = dict(self.timing_s, query=0.0, refine=0.0, improve=0.0, total=self.timing_s["roadmap"])
            waypoints = (Waypoint(np.array(start.position, float), start.yaw, start.mode), Waypoint(np.array(goal.position, float), goal.yaw, goal.mode))
            return self._solved(waypoints, timing, 0.0, 0.0, ())
        first_state = len(self.table)
        try:
            return self._query(start, goal)
        finally:
            self.table.hide(np.arange(first_state, len(self.table)))

    def _query(self, start: PoseConfig, goal: PoseConfig) -> PlanResult:
        t = time.perf_counter()
        found = self._astar(start, goal)
        query_s = time.perf_counter() - t
        if isinstance(found, PlanResult):
            return found
        positions, modes, weight_J = found
        roadmap_energy_J = path_energy(self.energy, positions, modes).total_J
        t = time.perf_counter()
        positions, modes = self._refine(positions, modes)
        refine_s = time.perf_counter() - t
        # the winning round's refined path, with its A* path's weight and energy (what the JSON reports beside it)
        best = (path_energy(self.energy, positions, modes).total_J, positions, modes, weight_J, roadmap_energy_J)
        n_states = len(self.nodes)
        rounds = [{"round": 0, "energy_J": best[0], "nodes": n_states, "time_s": query_s + refine_s}]
        cap_s = self.config.improve_time_s
        t_improve = time.perf_counter()
        for round_index in range(1, self.config.improve + 1):
            if cap_s is not None and time.perf_counter() - t_improve >= cap_s:
                break
            t = time.perf_counter()
            extra = improvement_nodes(self.world, self.shape, best[1], best[2], self.config, round_index)
            if len(extra):
                self._feed.extend(extra)
                k_next = self._add_states(extra.positions_m, extra.yaws_rad, extra.modes, extra.surface_ids, is_node=False)
                self._grow(k_next)
                n_states += len(extra)
            found = self._astar(start, goal)
            if not isinstance(found, PlanResult):
                p, m, round_weight_J = found
                round_roadmap_J = path_energy(self.energy, p, m).total_J
                p, m = self._refine(p, m)
                energy = path_energy(self.energy, p, m).total_J
                if energy < best[0]:
                    best = (energy, p, m, round_weight_J, round_roadmap_J)
            rounds.append({"round": round_index, "energy_J": best[0], "nodes": n_states, "time_s": time.perf_counter() - t})
        improve_s = time.perf_counter() - t_improve
        timing = dict(self.timing_s, query=query_s, refine=refine_s, improve=improve_s, total=self.timing_s["roadmap"] + query_s + refine_s + improve_s)
        waypoints = self._waypoints(best[1], best[2], start, goal)
        return self._solved(waypoints, timing, best[3], best[4], tuple(rounds))

    def _refine(self, positions: np.ndarray, modes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not self.config.refine:
            return positions, modes
        return PathRefiner(self.world, self.shape, self.energy, self.modes, RefineSettings.from_config(self.config)).refine(positions, modes)

    def _astar(self, start: PoseConfig, goal: PoseConfig):
        """PRM's A* from start to goal: (positions, modes, Σ weights), or the no-path PlanResult.

        Start and goal join PRM's graph (they stay there, as PRM keeps them); their candidate
        edges are screened in one vectorised pass like the roadmap's."""
        t = time.perf_counter()
        q = np.array([start.position, goal.position], dtype=float)
        qm = np.array([start.mode.index, goal.mode.index], dtype=np.int64)
        r = self.shape.walk.turn_radius_m
        qs = np.array([self.world.surface_under(p, r).surface_id if m == Mode.WALK.index else -1 for p, m in zip(q, qm)], dtype=np.int64)
        k_next = self._add_states(q, np.array([start.yaw, goal.yaw]), qm, qs, is_node=False)
        found = self._solve(start, goal, k_next)
        if found is not None and found[2]:
            # the path passes an earlier query's state: drop them all from PRM's graph and search again
            self._rebuild()
            found = self._solve(start, goal, k_next)
        if found is None:
            query_s = time.perf_counter() - t
            timing = dict(self.timing_s, query=query_s, refine=0.0, improve=0.0, total=self.timing_s["roadmap"] + query_s)
            result = self._no_path(start, goal, timing)
            self._prm.clearQuery()
            return result
        positions, modes, _, weight_J = found
        self._prm.clearQuery()
        return positions, modes, weight_J

    def _solve(self, start: PoseConfig, goal: PoseConfig, k_next: np.ndarray):
        """PRM.solve with start and goal (the graph's last two states): (positions, modes, whether
        the path passes a hidden state, Σ weights), or None."""
        self._prm.setMaxNearestNeighbors(max(int(k_next.max()), 1))
        self._objective.clear_heuristic_cache()
        pdef = ob.ProblemDefinition(self._si)
        pdef.setOptimizationObjective(self._objective)
        s = self._space.allocState()
        g = self._space.allocState()
        write_state(s, start.position, start.yaw, start.mode)
        write_state(g, goal.position, goal.yaw, goal.mode)
        pdef.setStartAndGoalStates(s, g, 1e-9)
        self._prm.setProblemDefinition(pdef)
        self.table.bind = True  # PRM adds start and goal as milestones it keeps
        try:
            self._prm.solve(ob.plannerAlwaysTerminatingCondition())
        finally:
            self.table.bind = False
        path = pdef.getSolutionPath() if pdef.hasSolution() else None
        if path is None or pdef.getSolutionDifference() > 1e-9:
            return None
        states = [path.getState(i) for i in range(path.getStateCount())]
        positions = np.array([read_position(st) for st in states])
        modes = np.array([read_mode(st).index for st in states])
        return positions, modes, any(self._hidden(st) for st in states), float(path.cost(self._objective).value())

    def _rebuild(self) -> None:
        """PRM's graph again, without hidden states: the roadmap nodes and this query's states, in
        the order they were added, each trying its R-ball (edges from the table); the query's
        start and goal just added are left to PRM.solve, which adds them again."""
        g = self._graph
        keep = np.flatnonzero(~self.table.hidden[: len(g) - 2])
        self.table.forget_objects()  # before PRM frees the states they point to
        self._prm.clear()
        g.in_graph[: len(g) - 2] = False
        g.in_graph[keep] = True
        p = g.positions_m[keep]
        self._feed.restart(NodeSet(p, g.yaws_rad[keep], g.modes[keep], g.surface_ids[keep], 0))
        pairs = _pairs_with_new(p, 0, self.config.radius + NON_POSITION_DISTANCE_MAX, np.zeros(0, np.int64))
        self._grow(np.bincount(pairs[:, 1], minlength=len(p)))
        self.rebuilds += 1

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
            roadmap=self.roadmap,
            cost_model=self.energy.to_dict(),
            robot={**self.shape.to_dict(), "safety_margin_m": self.world.margin_m},
            seed=self.config.seed,
            modes=self.modes,
            experiment=self.name,
        )

    def _solved(self, waypoints, timing, weight_J: float, roadmap_energy_J: float, rounds: tuple) -> PlanResult:
        positions = np.array([w.position for w in waypoints])
        modes = np.array([w.mode.index for w in waypoints])
        breakdown = path_energy(self.energy, positions, modes)
        walk_s, transformations_s = path_time_s(self.energy, positions, modes)
        return PlanResult(
            status=SOLVED,
            message=f"solved: {len(waypoints)} waypoints, {breakdown.transitions} transitions",
            energy_J=breakdown.total_J,
            breakdown=breakdown,
            waypoints=waypoints,
            timing_s=timing,
            roadmap_weight_J=weight_J,
            roadmap_energy_J=roadmap_energy_J,
            improvement=rounds,
            time_to_goal_s={"total": walk_s + breakdown.fly_s + transformations_s, "walk": walk_s, "fly": breakdown.fly_s, "transformations": transformations_s},
            **self._common(),
        )

    def _raise_hint(self) -> str:
        """Which setting to raise when no path is found: the node counts or densities in use, and R."""
        c = self.config
        hints = []
        if Mode.WALK in self.modes:
            hints.append(f"planner.walk_density_per_m2 (now {c.walk_density_per_m2:g})" if c.walk_nodes == AUTO else f"planner.walk_nodes (now {c.walk_nodes})")
        if Mode.FLY in self.modes:
            hints.append(f"planner.fly_density_per_m3 (now {c.fly_density_per_m3:g})" if c.fly_nodes == AUTO else f"planner.fly_nodes (now {c.fly_nodes})")
        hints.append(f"planner.radius (now {c.radius:g} m)")
        return "raise " + ", ".join(hints[:-1]) + " or " + hints[-1] + ", or try another planner.seed"

    def _no_path(self, start, goal, timing) -> PlanResult:
        reach = self._reachable_from_start()
        walk = sum(1 for m in reach.values() if m is Mode.WALK)
        fly = len(reach) - walk
        gp = np.array(goal.position)
        closest = min(reach, key=lambda p: float(np.linalg.norm(np.array(p) - gp)), default=tuple(start.position))
        gap = float(np.linalg.norm(np.array(closest) - gp))
        message = (
            f"no path: from the start the roadmap reaches {len(reach)} nodes ({walk} walk, {fly} fly); "
            f"the closest is {gap:.2f} m from the goal, at [{', '.join(f'{v:.2f}' for v in closest)}] "
            f"(modes: {', '.join(m.value for m in self.modes)}; {self._raise_hint()})"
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
                if u not in seen and not self._hidden(pd.getVertex(u).getState()):
                    seen.add(u)
                    queue.append(u)
        out = {}
        for v in seen:
            st = pd.getVertex(v).getState()
            if not self._hidden(st):
                out[read_position(st)] = read_mode(st)
        return out

    def _hidden(self, state) -> bool:
        i = self.table.state_id(state)
        return i is not None and self.table.is_hidden(i)


_PAIR_KEY_SHIFT = 32  # state indices stay below 2**31
_PAIR_KEY_MASK = (1 << _PAIR_KEY_SHIFT) - 1


def _pairs_with_new(p: np.ndarray, n0: int, reach_m: float, earlier: np.ndarray) -> np.ndarray:
    """(m, 2) pairs (i, j), i < j, j >= n0, of points ``p`` within ``reach_m``: the new points
    p[n0:] against the earlier ones with indices ``earlier`` (a ball query per new point) and
    against each other."""
    new = p[n0:]
    out = [np.zeros((0, 2), np.int64)]
    if len(new) > 1:
        out.append(cKDTree(new).query_pairs(reach_m, output_type="ndarray").astype(np.int64) + n0)
    if len(earlier) and len(new):
        old = p[earlier]
        hits = cKDTree(new).query_ball_tree(cKDTree(old), reach_m) if len(new) > 64 else cKDTree(old).query_ball_point(new, reach_m)
        counts = np.array([len(h) for h in hits], dtype=np.int64)
        if counts.sum():
            found = earlier[np.concatenate([np.asarray(h, dtype=np.int64) for h in hits if len(h)])]
            out.append(np.stack([found, np.repeat(np.arange(n0, len(p), dtype=np.int64), counts)], axis=1))
    pairs = np.concatenate(out)
    # PRM adds states in index order: sort by the later end, then the earlier one (a fixed order),
    # as one int64 key per pair (pairs are distinct): a plain sort, several times faster than lexsort;
    # shifts and masks take the key apart (an int64 division per pair cost more than the sort)
    key = np.sort((pairs[:, 1] << _PAIR_KEY_SHIFT) | pairs[:, 0])
    return np.stack([key & _PAIR_KEY_MASK, key >> _PAIR_KEY_SHIFT], axis=1)


class _GraphStates:
    """Every state PRM's graph holds, in insertion order (roadmap nodes and query states)."""

    def __init__(self):
        self.positions_m = np.zeros((0, 3))
        self.yaws_rad = np.zeros(0)
        self.modes = np.zeros(0, np.int64)
        self.surface_ids = np.zeros(0, np.int64)
        self.can_transform = np.zeros(0, bool)
        self.is_node = np.zeros(0, bool)
        self.node_index = np.zeros(0, np.int64)  # index in the roadmap's node set (-1 for query states)
        self.in_graph = np.zeros(0, bool)  # in PRM's graph now (a rebuild leaves hidden states out)
        self._n_nodes = 0

    def __len__(self) -> int:
        return len(self.positions_m)

    def append(self, positions, yaws, modes, surface_ids, can_transform, is_node: bool) -> None:
        n = len(positions)
        self.positions_m = np.concatenate([self.positions_m, np.asarray(positions, float).reshape(-1, 3)])
        self.yaws_rad = np.concatenate([self.yaws_rad, yaws])
        self.in_graph = np.concatenate([self.in_graph, np.ones(n, bool)])
        self.modes = np.concatenate([self.modes, modes])
        self.surface_ids = np.concatenate([self.surface_ids, surface_ids])
        self.can_transform = np.concatenate([self.can_transform, can_transform])
        self.is_node = np.concatenate([self.is_node, np.full(n, is_node)])
        index = np.arange(self._n_nodes, self._n_nodes + n) if is_node else np.full(n, -1)
        self.node_index = np.concatenate([self.node_index, index])
        if is_node:
            self._n_nodes += n


# ---------------------------------------------------------------------- sizes before building
MAX_BUILD_S = 1800.0  # s, estimated build times beyond this are refused (unless forced)
# Measured on the 50 x 50 x 10 m site (benchmarks/scaling.py): bytes and seconds per candidate edge
# and per node, with headroom; the fixed part is what the process holds before building.
BYTES_PER_CANDIDATE_EDGE = 800.0
BYTES_PER_NODE = 20_000.0
SECONDS_PER_CANDIDATE_EDGE = 25e-6
SECONDS_PER_NODE = 2e-4


@dataclass(frozen=True)
class BuildEstimate:
    n_walk: int
    n_fly: int
    candidate_edges: float
    memory_bytes: float
    time_s: float


def resolve_node_counts(config: PlannerConfig, world: World, shape: RobotShape) -> tuple[int, int]:
    """(N_w, N_f): a given count as given; ``auto`` = density x walkable area / free volume, rounded."""
    n_walk = config.walk_nodes
    if n_walk == AUTO:
        n_walk = int(round(config.walk_density_per_m2 * world.walkable_area_m2(shape.walk.turn_radius_m)))
    n_fly = config.fly_nodes
    if n_fly == AUTO:
        n_fly = int(round(config.fly_density_per_m3 * world.free_volume_m3()))
    return int(n_walk), int(n_fly)


def estimate_build(world: World, shape: RobotShape, n_walk: int, n_fly: int, radius_m: float) -> BuildEstimate:
    """Candidate edges from the R-ball's share of the walkable area and free volume, then memory and time."""
    area = max(world.walkable_area_m2(shape.walk.turn_radius_m), 1e-9)
    volume = max(world.free_volume_m3(), 1e-9)
    disc = min(1.0, math.pi * radius_m**2 / area)
    ball = min(1.0, 4.0 / 3.0 * math.pi * radius_m**3 / volume)
    pairs = 0.5 * n_walk * n_walk * disc + 0.5 * n_fly * n_fly * ball + float(n_walk) * n_fly * 0.5 * ball
    n = n_walk + n_fly
    return BuildEstimate(
        n_walk, n_fly, pairs,
        memory_bytes=BYTES_PER_CANDIDATE_EDGE * pairs + BYTES_PER_NODE * n,
        time_s=SECONDS_PER_CANDIDATE_EDGE * pairs + SECONDS_PER_NODE * n,
    )


def _proc_kB(path: str, key: str) -> float:
    """The ``key:`` line of a /proc status file, in bytes (inf where it cannot be read)."""
    try:
        with open(path) as f:
            for line in f:
                if line.startswith(key + ":"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return math.inf


def available_memory_bytes() -> float:
    """What this process may still allocate: the smaller of MemAvailable and its address-space limit."""
    available = _proc_kB("/proc/meminfo", "MemAvailable")
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        used = _proc_kB("/proc/self/status", "VmSize")
        available = min(available, soft - (0.0 if math.isinf(used) else used))
    return max(available, 0.0)


# ---------------------------------------------------------------------- improvement samples
MIN_IMPROVE_SIGMA_M = 0.1  # m, the spread of improvement samples stops halving here
# Share of the samples beside a box's side that sit with the flying body just above the box's top:
# where a flight onto (or off) a platform clears its rim.  0.5 was chosen on site_world seeds
# 110-119 (benchmarks/optimality_gap.py gen10-gen19: energies 0.7% lower on average than with none,
# lower on 7 of 10 worlds, higher on 1; 0.33 stayed in gen13's local optimum) and keeps env A, B, C
# within 1% of the grid; sampling by segment energy or around take-off and landing points, slower
# shrinking or 200 samples a round were worse on gen10-gen19.
IMPROVE_RIM_SHARE = 0.5


def improvement_nodes(world: World, shape: RobotShape, positions: np.ndarray, modes: np.ndarray, config: PlannerConfig, round_index: int) -> NodeSet:
    """Valid nodes near the incumbent path and near the boxes it grazes (seeded by seed and round).

    Two thirds are drawn along the path (uniform in arc length, Gaussian offsets of σ = R/4
    halving each round down to MIN_IMPROVE_SIGMA_M; walk segments give walk nodes on their surface, the rest fly nodes);
    one third just outside the (inflated) boxes within R/4 of the path: above their tops and
    beside their sides (half of those with the flying body just above the top: a rim's corner),
    where the optimum grazes them."""
    rng = np.random.default_rng([config.seed, round_index])
    rim_rng = np.random.default_rng([config.seed, round_index, 1])  # its own stream: the other draws stay as they were
    sigma = max(config.radius / 4.0 / 2 ** (round_index - 1), MIN_IMPROVE_SIGMA_M)
    n = config.improve_samples
    n_path = (2 * n) // 3
    walk_r = shape.walk.turn_radius_m
    seg_a, seg_b = positions[:-1], positions[1:]
    seg_walk = edge_walks(modes[:-1], modes[1:])
    length = np.linalg.norm(seg_b - seg_a, axis=1)
    candidates: list[tuple[np.ndarray, Mode]] = []
    if length.sum() > 0:
        seg = rng.choice(len(length), size=n_path, p=length / length.sum())
        frac = rng.uniform(size=n_path)
        noise = rng.normal(0.0, sigma, size=(n_path, 3))
        for s, f, d in zip(seg, frac, noise):
            p = seg_a[s] + f * (seg_b[s] - seg_a[s])
            if seg_walk[s]:
                candidates.append((p + np.array([d[0], d[1], 0.0]), Mode.WALK))
            else:
                candidates.append((p + d, Mode.FLY))
    lo, hi = world.box_lo_m, world.box_hi_m
    graze = config.radius / 4.0
    seg_lo = np.minimum(seg_a, seg_b) - graze
    seg_hi = np.maximum(seg_a, seg_b) + np.array([graze, graze, graze + shape.fly.top_m])
    _, near = overlapping_pairs(seg_lo, seg_hi, lo, hi)
    near = np.unique(near)
    if len(near):
        for _ in range(n - n_path):
            k = near[rng.integers(len(near))]
            gap = rng.uniform(0.01, sigma)
            p = rng.uniform(lo[k], hi[k])
            side = rng.integers(5)  # top, -x, +x, -y, +y
            if side == 0:
                p[2] = hi[k, 2] + gap
            else:
                axis, upper = (side - 1) // 2, (side - 1) % 2
                reach = shape.fly.turn_radius_m + gap
                p[axis] = hi[k, axis] + reach if upper else lo[k, axis] - reach
                p[2] = rng.uniform(max(lo[k, 2], world.bounds_min_m[2]), hi[k, 2] + shape.fly.top_m)
                if rim_rng.uniform() < IMPROVE_RIM_SHARE:
                    p[2] = hi[k, 2] - shape.fly.clearance_m + gap  # its body's bottom just above the top
            candidates.append((p, Mode.FLY))
            ground = p.copy()
            ground[2] = world.bounds_min_m[2]
            if side != 0:
                ground[axis] = hi[k, axis] + walk_r + gap if upper else lo[k, axis] - walk_r - gap
            candidates.append((ground, Mode.WALK))
    keep_p, keep_m, keep_s = [], [], []
    for p, mode in candidates:
        if mode not in config.modes:
            continue
        if mode is Mode.WALK:
            surface = world.surface_under(p, walk_r, tol_m=1e-6)
            if surface is None or not state_is_valid(world, shape, p, mode):
                continue
            keep_s.append(surface.surface_id)
        else:
            if not state_is_valid(world, shape, p, mode):
                continue
            keep_s.append(-1)
        keep_p.append(p)
        keep_m.append(mode.index)
    count = len(keep_p)
    return NodeSet(
        np.array(keep_p, float).reshape(-1, 3), rng.uniform(-np.pi, np.pi, size=count), np.array(keep_m, np.int64), np.array(keep_s, np.int64), len(candidates)
    )


def plan(
    experiment: Experiment,
    modes: Optional[Iterable[Mode]] = None,
    progress: bool = False,
    force: bool = False,
    roadmap: Optional[str | Path] = None,
) -> PlanResult:
    """Build a roadmap for the experiment (or load the saved ``roadmap`` file) and answer its start/goal query.

    ``modes`` overrides ``experiment.planner.modes`` (e.g. ``[Mode.FLY]`` for the flight-only baseline).
    ``force`` builds a roadmap even when its estimated memory or time is over the limit.
    """
    experiment = require_experiment(experiment)
    if modes is not None:
        experiment = experiment.model_copy(update={"planner": experiment.planner.model_copy(update={"modes": parse_modes(modes)})})
    if roadmap is not None:
        planner = MultiModalPlanner.from_roadmap(load_roadmap(roadmap), experiment)
    else:
        planner = MultiModalPlanner.from_experiment(experiment)
    try:
        planner.check_query_state(experiment.start, "start")
        planner.check_query_state(experiment.goal, "goal")
        planner.build(progress=progress, force=force)
        return planner.query(experiment.start, experiment.goal)
    finally:
        del planner
        gc.collect()
