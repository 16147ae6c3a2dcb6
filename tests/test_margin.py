"""Planned paths keep robot.safety_margin_m from every obstacle, measured independently of the planner.

The robot's bodies are rebuilt here from the experiment's ``robot`` sizes
(not through RobotShape or World), and fcl measures the distance from
- the body box swept along each path edge (heading along the edge: the
  convex hull of its two end copies), and
- the turn-in-place cylinder at each waypoint (and the fly body's at a walk
  waypoint where the robot transforms)
to each true, uninflated obstacle box.  Walkable boxes may be stood on, so
there the promise is the README's: the margin sideways and below, none above
the top.
"""

import fcl
import numpy as np
import pytest
from scipy.spatial import ConvexHull

import mmplan
from mmplan.modes import Mode
from tests.conftest import CONFIGS, ENVIRONMENTS

TOL_M = 1e-4  # fcl's GJK distance against the exact value


def _distance_m(a: fcl.CollisionObject, b: fcl.CollisionObject) -> float:
    request = fcl.DistanceRequest(enable_signed_distance=True)
    return float(fcl.distance(a, b, request, fcl.DistanceResult()))


def _box(lo, hi) -> fcl.CollisionObject:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return fcl.CollisionObject(fcl.Box(*(hi - lo)), fcl.Transform((lo + hi) / 2))


def _obstacles(experiment):
    """(label, fcl box, margin it must keep): obstacles at their true size; walkable boxes
    grown by the margin sideways and downwards, which the body must not enter."""
    margin = experiment.robot.safety_margin_m
    out = []
    for i, box in enumerate(experiment.world.boxes):
        c, h = np.array(box.center, float), np.array(box.size, float) / 2
        if box.walkable:
            grow = np.array([margin, margin, margin])
            out.append((f"walkable box {i}", _box(c - h - grow, c + h + grow * [1, 1, 0]), 0.0))
        else:
            out.append((f"box {i} ({box.name})", _box(c - h, c + h), margin))
    return out


def _size(experiment, mode: Mode):
    return np.array((experiment.robot.walk if mode is Mode.WALK else experiment.robot.fly).size, float)


def _swept_body(experiment, mode: Mode, a: np.ndarray, b: np.ndarray) -> fcl.CollisionObject:
    length, width, height = _size(experiment, mode)
    bottom = experiment.robot.clearance_m
    d = b[:2] - a[:2]
    u = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([1.0, 0.0])
    w = np.array([-u[1], u[0]])
    corners = [
        (*(p[:2] + sl * length * u + sw * width * w), p[2] + z)
        for p in (a, b)
        for sl in (-0.5, 0.5)
        for sw in (-0.5, 0.5)
        for z in (bottom, bottom + height)
    ]
    pts = np.array(corners)
    hull = ConvexHull(pts)
    faces = np.hstack([np.full((len(hull.simplices), 1), 3), hull.simplices]).ravel()
    return fcl.CollisionObject(fcl.Convex(pts, len(hull.simplices), faces), fcl.Transform())


def _turn_cylinder(experiment, mode: Mode, p: np.ndarray) -> fcl.CollisionObject:
    length, width, height = _size(experiment, mode)
    centre = p + [0.0, 0.0, experiment.robot.clearance_m + height / 2]
    return fcl.CollisionObject(fcl.Cylinder(0.5 * np.hypot(length, width), height), fcl.Transform(centre))


def margin_violations(experiment, waypoints) -> list[str]:
    """Every (body, obstacle) pair of the path closer than its margin, as a message."""
    bodies = []
    for k, (a, b) in enumerate(zip(waypoints[:-1], waypoints[1:])):
        kind = Mode.WALK if a.mode is b.mode is Mode.WALK else Mode.FLY
        if np.any(a.position != b.position):
            bodies.append((f"edge {k} ({kind.value})", _swept_body(experiment, kind, a.position, b.position)))
    for k, w in enumerate(waypoints):
        bodies.append((f"waypoint {k} ({w.mode.value})", _turn_cylinder(experiment, w.mode, w.position)))
        neighbours = waypoints[max(k - 1, 0) : k + 2]
        if w.mode is Mode.WALK and any(n.mode is Mode.FLY for n in neighbours):
            bodies.append((f"waypoint {k} (transforming)", _turn_cylinder(experiment, Mode.FLY, w.position)))
    out = []
    for name, body in bodies:
        for label, box, margin in _obstacles(experiment):
            d = _distance_m(body, box)
            if d < margin - TOL_M:
                out.append(f"{name}: {d:.3f} m from {label} (needs {margin} m)")
    return out


@pytest.mark.parametrize("env", ENVIRONMENTS)
def test_planned_paths_keep_the_safety_margin_from_every_obstacle(env):
    experiment = mmplan.load_experiment(CONFIGS / f"{env}.yaml")
    assert experiment.robot.safety_margin_m == 0.25
    result = mmplan.plan(experiment)
    assert result.solved, result.message
    assert margin_violations(experiment, result.waypoints) == []


def test_the_margin_check_sees_a_path_planned_without_the_margin():
    """The check itself: env A planned with no margin passes within 0.25 m of its obstacles."""
    experiment = mmplan.load_experiment(CONFIGS / "env_a.yaml", overrides=["robot.safety_margin_m=0"])
    result = mmplan.plan(experiment)
    assert result.solved
    with_margin = mmplan.load_experiment(CONFIGS / "env_a.yaml")
    assert len(margin_violations(with_margin, result.waypoints)) >= 3


def test_a_wider_margin_keeps_its_distance_and_costs_energy():
    narrow = mmplan.load_experiment(CONFIGS / "env_a.yaml")
    wide = mmplan.load_experiment(CONFIGS / "env_a.yaml", overrides=["robot.safety_margin_m=0.5"])
    a, b = mmplan.plan(narrow), mmplan.plan(wide)
    assert a.solved and b.solved
    assert margin_violations(wide, b.waypoints) == []
    assert b.robot["safety_margin_m"] == 0.5
    assert b.energy_J > a.energy_J  # a wider berth is a longer way round
