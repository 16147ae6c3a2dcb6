"""The trial budget of refinement (``RefineSettings.max_trials``): a deterministic bound on the
compass search's priced trial moves, on top of the edge-check budget."""

from pathlib import Path

import numpy as np

from mmplan import load_experiment
from mmplan.costs.energy import PathPricer, path_energy
from mmplan.planner import MultiModalPlanner
from mmplan.refine import PathRefiner, RefineSettings

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
_TOTAL_J, _ATTEMPT = PathPricer.total_J, PathRefiner._attempt  # unpatched, whatever a test patches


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
        p, m = PathRefiner(planner.world, planner.shape, planner.energy, planner.modes, RefineSettings(max_trials=max_trials), compiled=False).refine(p0, m0)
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


def _attempts_traced(monkeypatch, planner, p0, m0, max_trials):
    """The refined path, the trial moves each priced attempt of the compass search priced (its calls to
    the pricer less the one for the current window) and copies of the path before and after each such attempt."""
    calls = [0]

    def counted(self, *args):
        calls[0] += 1
        return _TOTAL_J(self, *args)

    trials, paths = [], []

    def traced(self, p, m, ks, step, windows):
        before, p_before = calls[0], p.tobytes()
        moved = _ATTEMPT(self, p, m, ks, step, windows)
        if calls[0] > before:
            trials.append(calls[0] - before - 1)
            paths.append((p_before, p.tobytes(), m.tobytes()))
        return moved

    monkeypatch.setattr(PathPricer, "total_J", counted)
    monkeypatch.setattr(PathRefiner, "_attempt", traced)
    refiner = PathRefiner(planner.world, planner.shape, planner.energy, planner.modes, RefineSettings(max_trials=max_trials), compiled=False)
    p, m = refiner.refine(p0, m0)
    return (p, m), trials, paths


def test_the_trial_budget_prices_attempts_until_it_is_spent_then_none_and_keeps_the_path_reached(monkeypatch):
    """With max_trials = N the compass search runs exactly as without a budget until N trial moves are
    priced, finishes pricing the attempt that reaches N and prices no trial after it: a budget that
    ends where an attempt ends stops there, one more trial allows the next whole attempt.  The spent
    budget answers every new edge check no, so that last attempt moves at most onto edges already
    checked, and the path it leaves is the one returned."""
    e = load_experiment(CONFIGS / "env_a.yaml", ["planner.refine=false"])
    planner = MultiModalPlanner.from_experiment(e).build()
    raw = planner.query(e.start, e.goal)
    p0, m0 = raw.positions(), raw.mode_indices()
    _, full, full_paths = _attempts_traced(monkeypatch, planner, p0, m0, RefineSettings().max_trials)
    assert set(full) <= {8, 26} and len(full) > 60  # walk waypoints try the 8 level directions, fly ones all 26
    spent = np.cumsum(full).tolist()
    for i in (0, 5, 20, 60):
        for budget, attempts in ((spent[i], i + 1), (spent[i] + 1, i + 2), (spent[i] - 1, i + 1)):
            (p, m), trials, paths = _attempts_traced(monkeypatch, planner, p0, m0, budget)
            assert trials == full[:attempts], (budget, trials[-3:], full[attempts - 2 : attempts + 1])
            assert paths[:-1] == full_paths[: attempts - 1]
            before, after, modes = paths[-1]
            assert before == full_paths[attempts - 1][0] and after in full_paths[attempts - 1][:2]
            assert (p.tobytes(), m.tobytes()) == (after, modes)
