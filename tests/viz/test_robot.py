"""The primitive robot: poses fit the collision boxes, legs are consistent, the transformation is continuous."""

import math

import numpy as np
import pytest

from mmplan.config import RobotConfig
from mmplan.modes import Mode
from mmplan.viz import robot as rb

GEOM = rb.geometry_from_config(RobotConfig())


def _points_W(q, height_m):
    """Key points (feet, knees, prop rims, body corners) in a frame whose origin is the base point."""
    T_WB = rb.transform(np.eye(3), np.array([0.0, 0.0, height_m]))
    pts = [rb.feet_W(T_WB, q, GEOM)]
    for i, leg in enumerate(rb.LEG_NAMES):
        lp = rb.leg_points_B(leg, q[i], GEOM)
        pts.append((lp["knee"] + [0, 0, height_m])[None])
    parts = rb.part_transforms_W(T_WB, q, GEOM)
    for leg in rb.LEG_NAMES:
        T = parts[f"{leg}/prop"]
        for a in np.linspace(0, 2 * np.pi, 16, endpoint=False):
            rim = T[:3, :3] @ np.array([rb.PROP_RADIUS_M * math.cos(a), 0.0, rb.PROP_RADIUS_M * math.sin(a)]) + T[:3, 3]
            pts.append(rim[None])
    bl, bw, bh = GEOM.body_size_m
    corners = np.array([[sx * bl / 2, sy * bw / 2, sz * bh / 2 + height_m] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    pts.append(corners)
    return np.vstack(pts)


@pytest.mark.parametrize("mode", [Mode.WALK, Mode.FLY])
def test_nominal_pose_fits_the_collision_box_of_its_mode(mode):
    size = np.array((RobotConfig().walk if mode is Mode.WALK else RobotConfig().fly).size)
    pts = _points_W(rb.leg_pose(mode, GEOM), GEOM.body_height_m(mode))
    assert np.all(np.abs(pts[:, 0]) <= size[0] / 2 + 1e-9)
    assert np.all(np.abs(pts[:, 1]) <= size[1] / 2 + 1e-9)
    assert pts[:, 2].max() <= size[2] + 1e-9
    if mode is Mode.WALK:
        # the feet carry the robot: they are the lowest points, on the base plane
        feet = rb.feet_W(rb.transform(np.eye(3), [0, 0, GEOM.body_height_m(mode)]), rb.leg_pose(mode, GEOM), GEOM)
        np.testing.assert_allclose(feet[:, 2], 0.0, atol=1e-12)
        assert pts[:, 2].min() >= -1e-9
    else:
        # in the air the legs are horizontal, folded out sideways past the body
        q = rb.leg_pose(mode, GEOM)
        feet = rb.feet_W(np.eye(4), q, GEOM)
        np.testing.assert_allclose(feet[:, 2], 0.0, atol=1e-12)
        assert np.all(np.abs(feet[:, 1]) > GEOM.body_size_m[1] / 2)


def test_legs_are_two_equal_links_spanning_the_leg_length():
    for q_leg in ([0.2, 0.3, 0.35], [-1.2, -0.4, 0.15], [math.pi / 2, 0.0, 0.3]):
        for leg in rb.LEG_NAMES:
            p = rb.leg_points_B(leg, np.array(q_leg), GEOM)
            assert np.linalg.norm(p["knee"] - p["hip"]) == pytest.approx(GEOM.link_m)
            assert np.linalg.norm(p["foot"] - p["knee"]) == pytest.approx(GEOM.link_m)
            assert np.linalg.norm(p["foot"] - p["hip"]) == pytest.approx(q_leg[2])


def test_propeller_axis_is_sideways_walking_and_vertical_flying():
    for mode, axis in ((Mode.WALK, 1), (Mode.FLY, 2)):
        parts = rb.part_transforms_W(np.eye(4), rb.leg_pose(mode, GEOM), GEOM)
        for leg in rb.LEG_NAMES:
            prop_axis = parts[f"{leg}/prop"][:3, 1]  # meshcat cylinders run along +y
            assert abs(prop_axis[axis]) == pytest.approx(1.0, abs=0.03 if mode is Mode.WALK else 1e-9)
    # flying, each propeller sits above its knee (outside of the knee joint)
    parts = rb.part_transforms_W(np.eye(4), rb.leg_pose(Mode.FLY, GEOM), GEOM)
    for i, leg in enumerate(rb.LEG_NAMES):
        knee = rb.leg_points_B(leg, rb.leg_pose(Mode.FLY, GEOM)[i], GEOM)["knee"]
        assert parts[f"{leg}/prop"][2, 3] == pytest.approx(knee[2] + rb.PROP_OFFSET_M)


def test_transformation_goes_from_walk_pose_to_fly_pose_continuously():
    q0, h0 = rb.transition_pose(0.0, GEOM)
    q1, h1 = rb.transition_pose(1.0, GEOM)
    np.testing.assert_allclose(q0, rb.leg_pose(Mode.WALK, GEOM))
    np.testing.assert_allclose(q1, rb.leg_pose(Mode.FLY, GEOM))
    assert h0 == pytest.approx(GEOM.body_height_m(Mode.WALK))
    assert h1 == pytest.approx(GEOM.body_height_m(Mode.FLY))
    prev_q, prev_h = q0, h0
    for s in np.linspace(0.0, 1.0, 401)[1:]:
        q, h = rb.transition_pose(float(s), GEOM)
        assert np.max(np.abs(q - prev_q)) < 0.05 and abs(h - prev_h) < 0.01
        prev_q, prev_h = q, h


def test_transformation_crouches_onto_the_gear_before_rotating_the_legs():
    s_crouch, s_rotate = rb.TRANSITION_PHASES
    bh = GEOM.body_size_m[2]
    for s in np.linspace(0.0, 1.0, 101):
        q, h = rb.transition_pose(float(s), GEOM)
        gear_bottom = h - bh / 2 - GEOM.gear_height_m
        feet = rb.feet_W(rb.transform(np.eye(3), [0, 0, h]), q, GEOM)
        assert gear_bottom >= -1e-9, "gear through the floor"
        assert feet[:, 2].min() >= -1e-9, "feet through the floor"
        if s <= s_crouch:  # still standing on the feet, hips unrotated
            np.testing.assert_allclose(feet[:, 2], 0.0, atol=1e-9)
            np.testing.assert_allclose(np.abs(q[:, 0]), GEOM.walk_phi_rad)
    q, h = rb.transition_pose(s_crouch, GEOM)
    assert h - bh / 2 - GEOM.gear_height_m == pytest.approx(0.0, abs=1e-12)  # gear touches down
    q, _ = rb.transition_pose((s_crouch + s_rotate) / 2, GEOM)
    assert np.all(np.abs(q[:, 0]) > GEOM.walk_phi_rad) and np.all(np.abs(q[:, 0]) < math.pi / 2)
    np.testing.assert_allclose(np.sign(q[:, 0]), [rb.LEFT_SIGN[leg] for leg in rb.LEG_NAMES])


def test_part_shapes_cover_body_gear_and_three_parts_per_leg():
    names = {p.name for p in rb.part_shapes(GEOM)}
    assert {"base/body", "base/gear_left", "base/gear_right"} <= names
    for leg in rb.LEG_NAMES:
        assert {f"{leg}/thigh", f"{leg}/shank", f"{leg}/prop"} <= names
    assert len(names) == 3 + 3 * 4
    assert set(rb.part_transforms_W(np.eye(4), rb.leg_pose(Mode.WALK, GEOM), GEOM)) == names


def test_geometry_from_the_rom_puts_feet_under_its_hips_and_rests_on_its_skids():
    from mmplan.config_model import ModelConfig

    model = ModelConfig()
    geom = rb.geometry_from_model(model)
    T_WB = rb.transform(np.eye(3), np.array([0.0, 0.0, geom.body_height_m(Mode.WALK)]))
    feet = rb.feet_W(T_WB, rb.leg_pose(Mode.WALK, geom), geom)
    np.testing.assert_allclose(feet[:, :2], np.asarray(model.hips_m)[:, :2])
    np.testing.assert_allclose(feet[:, 2], 0.0, atol=1e-12)
    assert geom.body_height_m(Mode.WALK) == pytest.approx(model.stand_leg_length_m)
    assert geom.rest_height_m == pytest.approx(-min(s[2] for s in model.skids_m))  # COM height on the skids
    assert 2 * geom.link_m >= model.leg_length_max_m


def test_drawn_feet_match_the_rom_kinematics():
    """Same (phi, psi, l) convention as mmplan.sim.rom: simulated joints put the drawn feet where the ROM has them."""
    from mmplan.config_model import ModelConfig
    from mmplan.sim.rom import ReducedOrderModel

    model = ModelConfig()
    rom = ReducedOrderModel(model)
    geom = rb.geometry_from_model(model)
    x0, u0 = rom.standing_state()
    rng = np.random.default_rng(0)
    for _ in range(10):
        x = x0.copy()
        x[:3] += rng.normal(size=3)
        x[3:6] = rng.uniform(-0.6, 0.6, 3)
        q = u0[:12] + rng.uniform(-0.4, 0.4, 12)
        q[2::3] = np.clip(q[2::3], model.leg_length_min_m, model.leg_length_max_m)
        T_WB = rb.transform(rb.rot_rpy(*x[3:6]), x[:3])
        np.testing.assert_allclose(rb.feet_W(T_WB, q.reshape(4, 3), geom), np.asarray(rom.foot_from_joints(x, q)), atol=1e-12)
