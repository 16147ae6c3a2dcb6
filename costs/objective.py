"""OMPL optimisation objective for the paper's g(n): energy in joules.

``motionCost`` is the symmetric roadmap weight ``edge_weights_J`` (see
``mmplan.costs.energy``) and ``motionCostHeuristic`` the admissible
``heuristic_J``, which is what OMPL's PRM hands its A* search.  States carry
no cost of their own.  (The planner's PRM uses a subclass that takes the
weights of its roadmap edges from its edge table: statespaces/roadmap_objective.py.)
"""

from __future__ import annotations

import numpy as np
import ompl.base as ob

from mmplan.costs.energy import EnergyModel, edge_weights_J, heuristic_J
from mmplan.statespaces.space import read_mode, read_position


class EnergyObjective(ob.OptimizationObjective):
    def __init__(self, si: ob.SpaceInformation, model: EnergyModel):
        super().__init__(si)
        self._model = model
        self._heuristic: dict[tuple, float] = {}

    def stateCost(self, state) -> ob.Cost:
        return ob.Cost(0.0)

    def isSymmetric(self) -> bool:
        return True

    def motionCost(self, s1, s2) -> ob.Cost:
        pa, pb = read_position(s1), read_position(s2)
        w = edge_weights_J(self._model, np.array(pa), np.array([read_mode(s1).index]), np.array(pb), np.array([read_mode(s2).index]))
        return ob.Cost(float(w[0]))

    def motionCostHeuristic(self, s1, s2) -> ob.Cost:
        # A* asks again and again for the same states; one position may hold a walk and a fly state
        pa, pb = read_position(s1), read_position(s2)
        key = (pa, s1[1].value, pb, s2[1].value)
        h = self._heuristic.get(key)
        if h is None:
            h = self._heuristic[key] = heuristic_J(self._model, pa, key[1], pb, key[3])
        return ob.Cost(h)

    def clear_heuristic_cache(self) -> None:
        self._heuristic.clear()
