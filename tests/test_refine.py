import numpy as np
import pytest

from mmplan.costs.energy import path_energy
from mmplan.modes import Mode
from mmplan.planner import MultiModalPlanner, plan
from mmplan.refine import PathRefiner
from mmplan.statespaces.validity import edge_rejection


def _raw(experiment):
    e = experiment.model_copy(update={"planner": experiment.planner.model_copy(update={"refine": False})})
    planner = MultiModalPlanner.from_experiment(e).build()
    return planner, planner.query(e.start, e.goal)


def test_refinement_lowers_energy_and_keeps_the_path_valid(shipped_experiment):
    planner, raw = _raw(shipped_experiment)
    assert raw.energy_J == pytest.approx(raw.roadmap_energy_J, rel=1e-12)  # unrefined: the A* path itself
    p, m = PathRefiner(planner.world, planner.shape, planner.energy, planner.modes).refine(raw.positions(), raw.mode_indices())
    assert p[0].tolist() == raw.positions()[0].tolist() and p[-1].tolist() == raw.positions()[-1].tolist()
    refined = path_energy(planner.energy, p, m).total_J
    assert refined < raw.energy_J
    for i in range(len(p) - 1):
        assert edge_rejection(planner.world, planner.shape, np.inf, planner.modes, p[i], Mode.from_index(m[i]), p[i + 1], Mode.from_index(m[i + 1])) is None

    def runs(modes):
        return [int(x) for i, x in enumerate(modes) if i == 0 or x != modes[i - 1]]

    # the mode sequence (walk, fly, walk, ...) is kept; only runs inside a mode may merge
    assert runs(m.tolist()) == runs(raw.mode_indices().tolist())


def test_refined_plan_is_deterministic_and_reported(minimal_experiment):
    a, b = plan(minimal_experiment), plan(minimal_experiment)
    assert a.energy_J == b.energy_J and [w.position.tolist() for w in a.waypoints] == [w.position.tolist() for w in b.waypoints]
    assert a.energy_J < a.roadmap_energy_J
    assert a.to_dict()["roadmap_path_energy_J"] == a.roadmap_energy_J
    assert a.timing_s["total"] == pytest.approx(a.timing_s["roadmap"] + a.timing_s["query"] + a.timing_s["refine"] + a.timing_s["improve"])
