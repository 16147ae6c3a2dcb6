"""Scene construction without a browser: which objects, where, in which colour."""

import math

import numpy as np
import pytest

from mmplan.modes import Mode
from mmplan.viz import robot as rb
from mmplan.viz import scene as sc

from vizfakes import FAKE_PATH, make_result


def test_every_world_box_is_drawn_at_its_pose_platforms_tinted(viz_experiment, fake_result):
    spec = sc.build_scene(viz_experiment, fake_result)
    boxes = [b for b in spec.boxes if b.name != "world/ground"]
    assert len(boxes) == len(viz_experiment.world.boxes)
    for item, box in zip(boxes, viz_experiment.world.boxes):
        np.testing.assert_array_equal(item.center_W, box.center)
        np.testing.assert_array_equal(item.size_m, box.size)
        assert item.color == (sc.PLATFORM_COLOR if box.walkable else sc.OBSTACLE_COLOR)
        assert ("platform" in item.name) == box.walkable
    assert sc.PLATFORM_COLOR != sc.OBSTACLE_COLOR
    ground = spec.item("world/ground")
    lo, hi = np.array(viz_experiment.world.bounds.min), np.array(viz_experiment.world.bounds.max)
    assert ground.center_W[2] + ground.size_m[2] / 2 == pytest.approx(lo[2])  # top face is the ground plane
    np.testing.assert_allclose(ground.size_m[:2], (hi - lo)[:2])


def test_walk_and_fly_nodes_in_two_colours_edges_only_on_request(viz_experiment, fake_result):
    rm = fake_result.roadmap
    spec = sc.build_scene(viz_experiment, fake_result)
    walk, fly = spec.item("roadmap/walk_nodes"), spec.item("roadmap/fly_nodes")
    assert walk.color != fly.color
    lift = np.array([0.0, 0.0, sc.NODE_SIZE_M / 2])
    np.testing.assert_allclose(walk.positions_W, rm.positions[rm.modes == Mode.WALK.index] + lift)
    np.testing.assert_allclose(fly.positions_W, rm.positions[rm.modes == Mode.FLY.index])
    assert spec.lines == ()
    spec = sc.build_scene(viz_experiment, fake_result, show_edges=True)
    edges = spec.item("roadmap/edges")
    np.testing.assert_array_equal(edges.starts_W, rm.positions[rm.edges[:, 0]])
    np.testing.assert_array_equal(edges.ends_W, rm.positions[rm.edges[:, 1]])


def test_path_is_one_tube_per_move_coloured_by_mode(viz_experiment, fake_result):
    spec = sc.build_scene(viz_experiment, fake_result)
    moves = [(a, b) for a, b in zip(FAKE_PATH, FAKE_PATH[1:]) if a[0] != b[0]]
    assert len(spec.tubes) == len(moves)  # the take-off in place draws nothing
    lift = np.array([0.0, 0.0, sc.PATH_RADIUS_M])
    for tube, ((pa, ma), (pb_, mb)) in zip(spec.tubes, moves):
        expected = Mode.FLY if Mode.FLY in (ma, mb) else Mode.WALK
        assert tube.mode is expected
        assert tube.color == sc.PATH_COLOR[expected]
        np.testing.assert_allclose(tube.start_W, np.array(pa) + lift)
        np.testing.assert_allclose(tube.end_W, np.array(pb_) + lift)
    assert [t.mode for t in spec.tubes] == [Mode.WALK, Mode.FLY, Mode.FLY, Mode.FLY, Mode.WALK]
    assert sc.PATH_COLOR[Mode.WALK] != sc.PATH_COLOR[Mode.FLY]
    # path colours are used by nothing else, so the screenshot test can find the path
    others = {b.color for b in spec.boxes} | {p.color for p in spec.points} | {s.color for s in spec.spheres}
    others |= {p.color for p in spec.robot.parts}
    assert not others & set(sc.PATH_COLOR.values())


def test_robot_parts_start_at_the_start_and_end_at_the_goal(viz_experiment, fake_result):
    spec = sc.build_scene(viz_experiment, fake_result)
    robot = spec.robot
    assert {p.name for p in robot.parts} == set(rb.part_transforms_W(np.eye(4), rb.leg_pose(Mode.WALK, robot.geometry), robot.geometry))
    T_WB = sc.robot_base_transforms_W(robot.frames)
    geom = robot.geometry
    for k, waypoint in ((0, FAKE_PATH[0]), (-1, FAKE_PATH[-1])):
        feet = rb.feet_W(T_WB[k], robot.frames.q_legs[k], geom)
        np.testing.assert_allclose(feet[:, 2], waypoint[0][2], atol=1e-9)  # standing on the surface
        np.testing.assert_allclose(T_WB[k][:2, 3], waypoint[0][:2], atol=1e-9)
    # at the top of the flight, the robot is in its aerial pose at the waypoint
    top = np.array(FAKE_PATH[3][0]) + [0, 0, geom.body_height_m(Mode.FLY)]
    k = int(np.argmin(np.linalg.norm(robot.frames.p_WB - top, axis=1)))
    assert np.linalg.norm(robot.frames.p_WB[k] - top) < 0.1
    assert robot.frames.modes[k] is Mode.FLY
    parts = rb.part_transforms_W(T_WB[k], robot.frames.q_legs[k], geom)
    for leg in rb.LEG_NAMES:
        assert abs(parts[f"{leg}/prop"][2, 1]) == pytest.approx(1.0)  # rotor axes vertical
    assert spec.robot.parts[0].color == rb.BODY_COLOR


def test_trajectory_replaces_the_kinematic_playback(viz_experiment, fake_result):
    n = 30
    t = np.linspace(0, 3, n)
    x = np.zeros((n, 12))
    x[:, 0], x[:, 1], x[:, 2] = 2 + t, 3.0, 0.4
    traj = {"t_s": t, "x": x, "q_k": np.tile([0.2, 0.0, 0.38] * 4, (n, 1)), "mode": np.full(n, Mode.WALK.index)}
    spec = sc.build_scene(viz_experiment, fake_result, trajectory=traj)
    assert spec.robot.frames.source == "simulation"
    np.testing.assert_allclose(spec.robot.frames.p_WB[-1], [5.0, 3.0, 0.4])
    assert len(spec.tubes) == 5  # the planned path is still drawn
    from mmplan.config_model import ModelConfig

    assert spec.robot.geometry == rb.geometry_from_model(ModelConfig())  # legs drawn as the ROM has them


def test_no_path_draws_world_and_roadmap_and_the_robot_at_the_start(viz_experiment):
    result = make_result(path=())
    result.status = "no_path"
    spec = sc.build_scene(viz_experiment, result)
    assert spec.tubes == ()
    assert any("no_path" in n for n in spec.notes)
    assert len(spec.robot.frames.t_s) == 1
    np.testing.assert_allclose(spec.robot.frames.p_WB[0][:2], viz_experiment.start.position[:2])
    spec = sc.build_scene(viz_experiment, None)  # world only
    assert spec.points == () and spec.tubes == () and len(spec.boxes) == 1 + len(viz_experiment.world.boxes)


def test_camera_frames_the_world_from_above(viz_experiment, fake_result):
    spec = sc.build_scene(viz_experiment, fake_result)
    cam = spec.camera
    lo, hi = np.array(viz_experiment.world.bounds.min), np.array(viz_experiment.world.bounds.max)
    assert np.all(cam.target_W[:2] == (lo[:2] + hi[:2]) / 2)
    view = cam.target_W - cam.position_W
    elevation = math.degrees(math.asin(-view[2] / np.linalg.norm(view)))
    assert 25 < elevation < 65
    # every path point lies inside the 75 degree field of view
    for tube in spec.tubes:
        for p in (tube.start_W, tube.end_W):
            d = p - cam.position_W
            angle = math.degrees(math.acos(np.dot(d, view) / np.linalg.norm(d) / np.linalg.norm(view)))
            assert angle < 37.5


def test_scene_of_a_real_plan_matches_its_roadmap_and_waypoints(viz_experiment):
    import mmplan

    result = mmplan.plan(viz_experiment)
    assert result.status == "solved"
    spec = sc.build_scene(viz_experiment, result, show_edges=True)
    assert len(spec.item("roadmap/walk_nodes").positions_W) == result.roadmap.count(Mode.WALK)
    assert len(spec.item("roadmap/fly_nodes").positions_W) == result.roadmap.count(Mode.FLY)
    assert len(spec.item("roadmap/edges").starts_W) == result.roadmap.n_edges
    wps = result.waypoints
    moves = [(a, b) for a, b in zip(wps, wps[1:]) if np.linalg.norm(b.position - a.position) > 1e-9]
    assert [t.mode for t in spec.tubes] == [sc.segment_mode(a.mode, b.mode) for a, b in moves]
    # the robot's playback starts at the start pose and ends at the goal
    frames = spec.robot.frames
    np.testing.assert_allclose(frames.p_WB[0][:2], viz_experiment.start.position[:2])
    np.testing.assert_allclose(frames.p_WB[-1][:2], viz_experiment.goal.position[:2], atol=1e-9)
    assert frames.modes[-1] is viz_experiment.goal.mode


def test_friction_patches_are_drawn_on_the_ground_with_their_names(viz_experiment, fake_result):
    ice = {"min": [6, 0], "max": [8, 5], "friction": {"static": 0.12, "kinetic": 0.1}, "name": "ice rink"}
    from mmplan.config_world import PatchConfig

    world = viz_experiment.world.model_copy(update={"patches": (PatchConfig(**ice),)})
    spec = sc.build_scene(viz_experiment.model_copy(update={"world": world}), fake_result)
    patch = spec.item("world/patch_000_ice_rink")
    assert patch.color == sc.PATCH_COLOR and patch.color not in (sc.GROUND_COLOR, sc.OBSTACLE_COLOR, sc.PLATFORM_COLOR)
    np.testing.assert_allclose(patch.center_W[:2], [7.0, 2.5])
    np.testing.assert_allclose(patch.size_m[:2], [2.0, 5.0])
    assert patch.center_W[2] - patch.size_m[2] / 2 == pytest.approx(world.bounds.min[2])  # lies on the ground
    assert ("friction patch", sc.PATCH_COLOR) in spec.legend()
    assert all(label != "friction patch" for label, _ in sc.build_scene(viz_experiment, fake_result).legend())
