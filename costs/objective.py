"""OMPL optimisation objective for the paper's g(n): energy in joules.

``motionCost`` is the symmetric roadmap weight ``edge_weights_J`` (see
``mmplan.costs.energy``) and ``motionCostHeuristic`` the admissible
``heuristic_J``, which is what OMPL's PRM hands its A* search.  States carry
no cost of their own.
"""

from __future__ import annotations

import numpy as np
import ompl.base as ob

from mmplan.costs.energy import EnergyModel, edge_weights_J, heuristic_J
from mmplan.statespaces.space import read_mode, read_position


class EnergyObjective(ob.OptimizationObjective):
    def __init__(self, si: ob.SpaceInformation, model: EnergyModel, table=None):
        super().__init__(si)
        self._model = model
        self._table = table
        self._heuristic: dict[tuple, float] = {}

    def stateCost(self, state) -> ob.Cost:
        return ob.Cost(0.0)

    def isSymmetric(self) -> bool:
        return True

    def motionCost(self, s1, s2) -> ob.Cost:
        pa, pb = read_position(s1), read_position(s2)
        if self._table is not None:
            w = self._table.weight(pa, pb)
            if w is not None:
                return ob.Cost(w)
        w = edge_weights_J(self._model, np.array(pa), np.array([read_mode(s1).index]), np.array(pb), np.array([read_mode(s2).index]))
        return ob.Cost(float(w[0]))

    def motionCostHeuristic(self, s1, s2) -> ob.Cost:
        # A* asks again and again for the same states; a state's position fixes its mode among
        # the planner's states, so (position, goal position) is the key
        pa, pb = read_position(s1), read_position(s2)
        h = self._heuristic.get((pa, pb))
        if h is None:
            h = self._heuristic[(pa, pb)] = heuristic_J(self._model, pa, read_mode(s1).index, pb, read_mode(s2).index)
        return ob.Cost(h)

    def clear_heuristic_cache(self) -> None:
        self._heuristic.clear()
