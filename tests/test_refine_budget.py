"""The trial budget of refinement (``RefineSettings.max_trials``): a deterministic bound on the
compass search's priced trial moves, on top of the edge-check budget."""

from pathlib import Path

import numpy as np

from mmplan import load_experiment
from mmplan.costs.energy import PathPricer, path_energy
from mmplan.planner import MultiModalPlanner
from mmplan.refine import PathRefiner, RefineSettings

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def test_a_spent_trial_budget_stops_refinement_with_the_best_path_so_far(monkeypatch):
    e = load_experiment(CONFIGS / "env_a.yaml", ["planner.refine=false"])
    planner = MultiModalPlanner.from_experiment(e).build()
    raw = planner.query(e.start, e.goal)
    p0, m0 = raw.positions(), raw.mode_indices()
    priced = [0]
    total_J = PathPricer.total_J

    def counted(self, *args):
        priced[0] += 1
        return total_J(self, *args)

    monkeypatch.setattr(PathPricer, "total_J", counted)

    def refined(max_trials):
        priced[0] = 0
        p, m = PathRefiner(planner.world, planner.shape, planner.energy, planner.modes, RefineSettings(max_trials=max_trials)).refine(p0, m0)
        return path_energy(planner.energy, p, m).total_J, priced[0], (p.tobytes(), m.tobytes())

    full_J, full_priced, _ = refined(RefineSettings().max_trials)
    assert full_priced < RefineSettings().max_trials  # the default does not bind here

    none_J, _, (p_none, m_none) = refined(0)
    # nothing tried: no move, and the spent budget answers every edge check no (no shortcut, no cut)
    assert np.frombuffer(p_none).tolist() == p0.ravel().tolist() and none_J == raw.energy_J

    some_J, some_priced, _ = refined(300)
    assert full_J < some_J < none_J
    # (each attempt's current price, the shortcuts and the corner cuts are priced on top of the 300 trials)
    assert some_priced < full_priced / 4
