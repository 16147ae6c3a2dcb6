"""The energy objective on PRM's graph: roadmap weights from the edge table.

OMPL's PRM asks ``motionCost`` once per edge it adds and ``motionCostHeuristic``
for every state A* reaches.  Both find the states in the planner's
``EdgeTable`` (by identity, so a callback reads no coordinates once a state is
known), which answers a screened edge's weight without recomputing it.
"""

from __future__ import annotations

import ompl.base as ob

from mmplan.costs.energy import EnergyModel, heuristics_J
from mmplan.costs.objective import EnergyObjective
from mmplan.statespaces.validity import EdgeTable

_Cost = ob.Cost  # looked up once: motionCost runs once per roadmap edge


class RoadmapObjective(EnergyObjective):
    def __init__(self, si: ob.SpaceInformation, model: EnergyModel, table: EdgeTable):
        super().__init__(si, model)
        self._table = table
        self._weight = table.weight  # bound once: PRM calls motionCost for every edge it adds
        # every table state's heuristic to the goal state ``_goal`` (A* asks for nearly all of them,
        # four times each at 10,000 nodes): computed in one pass when the goal changes
        self._to_goal: list[float] = []
        self._goal = -1

    def motionCost(self, s1, s2) -> ob.Cost:
        w = self._weight(s1, s2)
        return super().motionCost(s1, s2) if w is None else _Cost(w)

    def motionCostHeuristic(self, s1, s2) -> ob.Cost:
        t = self._table
        i, j = t.state_id(s1), t.state_id(s2)
        if i is None or j is None:
            return super().motionCostHeuristic(s1, s2)
        if j != self._goal or i >= len(self._to_goal):  # a new goal, or states added since
            self._to_goal = heuristics_J(self._model, t.positions_m, t.modes, t.positions_m[j], int(t.modes[j])).tolist()
            self._goal = j
        return _Cost(self._to_goal[i])

    def clear_heuristic_cache(self) -> None:
        super().clear_heuristic_cache()
        self._to_goal = []
        self._goal = -1
