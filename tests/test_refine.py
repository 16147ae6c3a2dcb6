import importlib.util

import numpy as np
import pytest

from mmplan.config import PlannerConfig, WorldConfig, experiment_from_dict, load_experiment
from mmplan.costs.energy import EnergyModel, PathPricer, path_energy, segment_headings
from mmplan.modes import Mode
from mmplan.planner import MultiModalPlanner, plan
from mmplan.refine import PathRefiner, RefineSettings
from mmplan.statespaces.robot import RobotShape
from mmplan.statespaces.validity import edge_rejection
from mmplan.world import World
from tests.conftest import CONFIGS, ROOT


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


def _generated_world():
    spec = importlib.util.spec_from_file_location("site_world", ROOT / "benchmarks" / "site_world.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return experiment_from_dict(module.site_world(120, (20.0, 20.0, 8.0), 8, 0.3), "gen20.yaml")


@pytest.mark.parametrize("world", ["env_a", "generated"])
def test_cached_pricing_refines_exactly_as_the_plain_path_energy(world, monkeypatch):
    """The Python pricer (PathPricer, refinement's where the compiled one does not apply) prices trial
    moves with a memo of each walk edge's and flight's share: every price equals ``path_energy``'s,
    bit for bit, and the refined path is the one the plain function gives."""
    experiment = load_experiment(CONFIGS / "env_a.yaml") if world == "env_a" else _generated_world()
    planner, raw = _raw(experiment)
    p0, m0 = raw.positions(), raw.mode_indices()
    cached = PathPricer.total_J
    mismatches, priced = [], [0]

    def checked(self, points, modes, heading_in=None):
        value = cached(self, points, modes, heading_in)
        priced[0] += 1
        if value != path_energy(self.model, np.array(points), np.array(modes), heading_in).total_J:
            mismatches.append((points, modes, heading_in))
        return value

    monkeypatch.setattr(PathPricer, "total_J", checked)
    p, m = PathRefiner(planner.world, planner.shape, planner.energy, planner.modes, compiled=False).refine(p0, m0)
    assert priced[0] > 500 and mismatches == []

    monkeypatch.setattr(PathPricer, "total_J", lambda self, points, modes, heading_in=None: path_energy(self.model, np.array(points), np.array(modes), heading_in).total_J)
    monkeypatch.setattr(PathPricer, "segment_headings", lambda self, points, modes: segment_headings(self.model, points, modes))
    plain_p, plain_m = PathRefiner(planner.world, planner.shape, planner.energy, planner.modes, compiled=False).refine(p0, m0)
    assert p.tobytes() == plain_p.tobytes() and m.tolist() == plain_m.tolist()
    assert len(p) < len(p0) or not np.array_equal(p, p0)  # refinement did move the path


def test_the_planner_config_owns_the_refinement_defaults():
    assert RefineSettings() == RefineSettings.from_config(PlannerConfig())
    assert RefineSettings().min_step_m == PlannerConfig().refine_min_step_m == 0.02
    set_ = RefineSettings.from_config(PlannerConfig(refine_min_step_m=0.1, refine_max_checks=7, refine_time_s=2.0))
    assert (set_.min_step_m, set_.max_checks, set_.time_s) == (0.1, 7, 2.0)


def _wall_refiner(**settings):
    """A refiner in a world split by a 2 m wall at x = 12.5 (so a path from x = 10 to 15 flies)."""
    e = load_experiment(CONFIGS / "env_a.yaml")  # the calibrated costs: a flight profile with corner slow-downs
    wall = {"center": [12.5, 20.0, 1.0], "size": [0.5, 40.0, 2.0]}
    world = World(WorldConfig.model_validate({"bounds": {"min": [0, 0, 0], "max": [40, 40, 20]}, "boxes": [wall]}), 0.0)
    energy = EnergyModel.from_config(e.costs)
    assert energy.config.flight_profile is not None
    return PathRefiner(world, RobotShape.from_config(e.robot), energy, (Mode.WALK, Mode.FLY), RefineSettings(**settings)), energy


def test_corner_cuts_round_a_sharp_flight_corner():
    w, f = Mode.WALK.index, Mode.FLY.index
    p = np.array([[10.0, 10.0, 0.0], [10.0, 10.2, 3.0], [15.0, 10.2, 3.0], [15.0, 10.0, 0.0]])
    m = np.array([w, f, f, w])
    refiner, energy = _wall_refiner()
    q, qm = refiner.cut_corners(p, m)
    # both corners are replaced by two points each, on their edges
    assert qm.tolist() == [w, f, f, f, f, w] and q[0].tolist() == p[0].tolist() and q[-1].tolist() == p[-1].tolist()
    assert p[1].tolist() not in q.tolist() and p[2].tolist() not in q.tolist()
    assert path_energy(energy, q, qm).total_J < path_energy(energy, p, m).total_J
    rounded = path_energy(energy, *refiner.refine(p, m)).total_J
    plain_refiner, _ = _wall_refiner(corner_rounds=0)
    assert rounded < path_energy(energy, *plain_refiner.refine(p, m)).total_J

