"""Kinematic playback of a planned path and resampling of a simulated trajectory."""

import math

import numpy as np
import pytest

from mmplan.errors import MmplanError
from mmplan.modes import Mode
from mmplan.viz import playback as pb
from mmplan.viz import robot as rb

from vizfakes import fake_sim_record as _fake_sim_record
from vizfakes import make_waypoints

W, F = Mode.WALK, Mode.FLY
# every segment heads +x, so the playback makes no turns and the timing is exact
STRAIGHT = (
    ((2.0, 3.0, 0.0), W),
    ((5.0, 3.0, 0.0), W),
    ((5.0, 3.0, 0.0), F),  # take-off point: transformation in place
    ((9.0, 3.0, 2.0), F),
    ((13.0, 3.0, 0.0), W),  # landing point: transformation back
    ((15.0, 3.0, 0.0), W),
)


def _expected_duration_s(costs):
    walk_m = 3.0 + 2.0
    fly_m = 2 * math.hypot(4.0, 2.0)
    return 0.5 + walk_m / costs.walk_speed_mps + fly_m / costs.flight_speed_mps + 2 * costs.transition_time_s + 1.0


@pytest.fixture
def geom(viz_experiment):
    return rb.geometry_from_config(viz_experiment.robot)


def test_timeline_walks_transforms_flies_lands_at_configured_speeds(viz_experiment, geom):
    costs = viz_experiment.costs
    frames = pb.kinematic_playback(viz_experiment, make_waypoints(STRAIGHT), geom, fps=20.0)
    assert frames.duration_s == pytest.approx(_expected_duration_s(costs), abs=1.0 / 20.0 + 1e-9)
    np.testing.assert_allclose(np.diff(frames.t_s), 1.0 / 20.0)

    def at(t_s):
        k = int(round(t_s * frames.fps))
        return frames.p_WB[k], frames.modes[k], frames.q_legs[k]

    t_walk_end = 0.5 + 3.0 / costs.walk_speed_mps
    p, mode, q = at(0.5 + 1.5 / costs.walk_speed_mps)  # half-way along the first walk
    half_frame_m = 0.5 / frames.fps * costs.walk_speed_mps  # sampling to the nearest frame
    np.testing.assert_allclose(p, [3.5, 3.0, geom.body_height_m(W)], atol=half_frame_m + 1e-9)
    assert mode is W
    p, mode, q = at(t_walk_end + 0.5 * costs.transition_time_s)  # transforming in place
    np.testing.assert_allclose(p[:2], [5.0, 3.0], atol=1e-9)
    t_fly = t_walk_end + costs.transition_time_s
    p, mode, q = at(t_fly + 0.5 * math.hypot(4, 2) / costs.flight_speed_mps)  # half-way up
    half_frame_m = 0.5 / frames.fps * costs.flight_speed_mps
    np.testing.assert_allclose(p, [7.0, 3.0, 1.0 + geom.body_height_m(F)], atol=half_frame_m + 1e-9)
    assert mode is F
    np.testing.assert_allclose(np.abs(q[:, 0]), math.pi / 2)  # legs folded out
    t_landed = t_fly + 2 * math.hypot(4, 2) / costs.flight_speed_mps
    p, mode, q = at(t_landed + 0.25 * costs.transition_time_s)
    np.testing.assert_allclose(p[:2], [13.0, 3.0], atol=1e-9)
    # the end: standing at the last waypoint in the walk pose
    np.testing.assert_allclose(frames.p_WB[-1], [15.0, 3.0, geom.body_height_m(W)], atol=1e-9)
    np.testing.assert_allclose(frames.q_legs[-1], rb.leg_pose(W, geom))
    assert frames.modes[0] is W and frames.modes[-1] is W
    np.testing.assert_allclose(frames.rpy_WB, 0.0)  # heading +x throughout


def test_modes_switch_only_at_the_transformations(viz_experiment, geom):
    costs = viz_experiment.costs
    frames = pb.kinematic_playback(viz_experiment, make_waypoints(STRAIGHT), geom, fps=20.0)
    idx = np.array([m.index for m in frames.modes])
    switches = np.nonzero(np.diff(idx))[0]
    assert len(switches) == 2
    t_up = frames.t_s[switches[0] + 1]
    t_down = frames.t_s[switches[1] + 1]
    t_walk_end = 0.5 + 3.0 / costs.walk_speed_mps
    # a transformation reports the mode it leaves until it completes
    assert t_up == pytest.approx(t_walk_end + costs.transition_time_s, abs=0.06)
    t_landed = t_walk_end + costs.transition_time_s + 2 * math.hypot(4, 2) / costs.flight_speed_mps
    assert t_down == pytest.approx(t_landed + costs.transition_time_s, abs=0.06)


def test_walking_trot_keeps_two_feet_on_the_ground(viz_experiment, geom):
    frames = pb.kinematic_playback(viz_experiment, make_waypoints(STRAIGHT[:2]), geom, fps=30.0)
    walking = 0
    for k in range(len(frames.t_s)):
        T_WB = rb.transform(np.eye(3), frames.p_WB[k])
        feet_z = rb.feet_W(T_WB, frames.q_legs[k], geom)[:, 2]
        assert feet_z.min() >= -1e-9
        assert np.count_nonzero(np.abs(feet_z) < 1e-9) >= 2
        walking += int(np.count_nonzero(feet_z > 0.01) == 2)
    assert walking > len(frames.t_s) / 2  # the swing pair really lifts


def test_turns_face_the_next_waypoint_then_the_goal_heading(viz_experiment, geom):
    path = (((2.0, 2.0, 0.0), W), ((2.0, 6.0, 0.0), W))
    wps = make_waypoints(path)
    wps[-1].yaw = math.pi  # goal heading
    frames = pb.kinematic_playback(viz_experiment, wps, geom, fps=20.0)
    yaw = frames.rpy_WB[:, 2]
    moving = np.nonzero(np.linalg.norm(np.diff(frames.p_WB, axis=0), axis=1) > 1e-9)[0]
    np.testing.assert_allclose(yaw[moving[:-1] + 1], math.pi / 2, atol=1e-9)  # walks facing +y
    assert math.cos(yaw[-1] - math.pi) == pytest.approx(1.0)
    turn_s = (math.pi / 2) / pb.TURN_RATE_RADPS * 2
    assert frames.duration_s == pytest.approx(0.5 + 4.0 / viz_experiment.costs.walk_speed_mps + turn_s + 1.0, abs=0.06)


def _synthetic_trajectory(n=101):
    t = np.linspace(0.0, 5.0, n) ** 1.2 / 5.0**0.2  # non-uniform, 0 .. 5 s
    x = np.zeros((n, 12))
    x[:, 0], x[:, 1], x[:, 2] = t, 0.5 * t, 1.0 + 0.1 * t
    x[:, 5] = 0.2 * t
    q_k = np.tile([0.1, 0.0, 0.35] * 4, (n, 1))
    q_k[:, 2::3] += 0.01 * t[:, None]
    mode = np.where(t < 2.5, W.index, F.index)
    return {"t_s": t, "x": x, "q_k": q_k, "mode": mode}


def test_simulated_trajectory_is_resampled_uniformly():
    traj = _synthetic_trajectory()
    frames = pb.trajectory_playback(traj, fps=10.0)
    assert frames.source == "simulation"
    assert frames.duration_s == pytest.approx(5.0, abs=0.1)
    np.testing.assert_allclose(np.diff(frames.t_s), 0.1)
    k = 20  # t = 2.0 s
    np.testing.assert_allclose(frames.p_WB[k], [2.0, 1.0, 1.2], atol=1e-3)
    assert frames.rpy_WB[k, 2] == pytest.approx(0.4, abs=1e-3)
    np.testing.assert_allclose(frames.q_legs[k, :, 2], 0.37, atol=1e-3)
    assert frames.modes[20] is W and frames.modes[30] is F
    # an object with attributes works the same as a mapping
    from types import SimpleNamespace

    frames2 = pb.trajectory_playback(SimpleNamespace(**traj), fps=10.0)
    np.testing.assert_array_equal(frames2.p_WB, frames.p_WB)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.pop("q_k"), "no 'q_k'"),
        (lambda d: d.update(x=d["x"][:-1]), "disagree in length"),
        (lambda d: d.update(q_k=d["q_k"][:, :9]), "shapes"),
        (lambda d: d.update(t_s=d["t_s"][::-1].copy()), "non-decreasing"),
    ],
)
def test_malformed_trajectories_raise_one_line_errors(change, message):
    traj = _synthetic_trajectory(11)
    change(traj)
    with pytest.raises(MmplanError, match=message):
        pb.trajectory_playback(traj)


def test_no_waypoints_is_an_error_and_static_frame_stands_still(viz_experiment, geom):
    with pytest.raises(MmplanError):
        pb.kinematic_playback(viz_experiment, (), geom)
    frame = pb.static_frame(np.array([1.0, 2.0, 0.0]), 0.3, F, geom)
    assert len(frame.t_s) == 1 and frame.modes == (F,)
    np.testing.assert_allclose(frame.p_WB[0], [1.0, 2.0, geom.body_height_m(F)])


def test_simulator_record_without_joints_gets_legs_from_its_phases():
    from mmplan.config_model import ModelConfig

    geom = rb.geometry_from_model(ModelConfig())
    rec = _fake_sim_record(geom)
    q = pb.legs_from_phases(rec, geom).reshape(-1, 4, 3)
    for k in range(0, 20):  # walking: stance feet on the base plane under the hips, swing feet lifted
        T_WB = rb.transform(rb.rot_rpy(*rec.x[k, 3:6]), rec.x[k, :3])
        feet = rb.feet_W(T_WB, q[k], geom)
        hips = np.array([T_WB[:3, :3] @ geom.hip_B(leg) + T_WB[:3, 3] for leg in rb.LEG_NAMES])
        np.testing.assert_allclose(feet[:, :2], hips[:, :2], atol=1e-12)
        np.testing.assert_allclose(feet[:, 2], np.where(rec.stance[k], 0.0, pb.SWING_LIFT_M), atol=1e-12)
    np.testing.assert_allclose(q[20], rb.transition_pose(0.0, geom)[0])  # to_air starts in the walk pose ...
    np.testing.assert_allclose(q[49], rb.transition_pose(1.0, geom)[0])  # ... and ends folded out
    np.testing.assert_allclose(q[50:80], np.broadcast_to(rb.leg_pose(F, geom), (30, 4, 3)))  # fly and land
    np.testing.assert_allclose(q[80], rb.transition_pose(1.0, geom)[0])  # to_ground runs the sequence backwards
    np.testing.assert_allclose(q[109], rb.transition_pose(0.0, geom)[0])
    # the whole record plays, as an object and as the saved .npz mapping
    frames = pb.trajectory_playback(rec, fps=10.0, geom=geom)
    assert frames.source == "simulation" and frames.duration_s == pytest.approx(11.9)
    from dataclasses import asdict
    from mmplan.sim.state_machine import PHASES

    saved = {k: v for k, v in asdict(rec).items() if isinstance(v, np.ndarray)}
    saved["phase_names"] = np.array([p.value for p in PHASES])
    np.testing.assert_array_equal(pb.trajectory_playback(saved, fps=10.0, geom=geom).q_legs, frames.q_legs)
    with pytest.raises(MmplanError, match="geometry"):
        pb.trajectory_playback(rec)


def test_load_trajectory_reads_the_npz_and_rejects_other_files(tmp_path):
    from mmplan.config_model import ModelConfig

    rec = _fake_sim_record(rb.geometry_from_model(ModelConfig()))
    rec.save_npz(tmp_path / "trajectory.npz")
    loaded = pb.load_trajectory(tmp_path / "trajectory.npz")
    np.testing.assert_array_equal(loaded["x"], rec.x)
    assert [str(n) for n in loaded["phase_names"]][:2] == ["walk", "to_air"]
    with pytest.raises(MmplanError, match="no such file"):
        pb.load_trajectory(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_text("not an archive")
    with pytest.raises(MmplanError, match="not a trajectory"):
        pb.load_trajectory(tmp_path / "junk.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(MmplanError, match="no 't_s'"):
        pb.load_trajectory(tmp_path / "other.npz")
