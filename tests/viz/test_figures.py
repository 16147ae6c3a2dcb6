"""Figures: each writes a non-empty PNG in which the colours of what it plots appear."""

import matplotlib.image as mpimg
import numpy as np
import pytest

from mmplan.errors import MmplanError
from mmplan.modes import Mode
from mmplan.viz import figures as fg
from mmplan.viz import scene as sc


def _has_color(png, color, tol=8, min_px=20) -> int:
    img = np.round(mpimg.imread(png)[..., :3] * 255).astype(int)
    if isinstance(color, str):
        color = int(color.lstrip("#"), 16)
    target = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255])
    n = int(np.count_nonzero(np.all(np.abs(img - target) <= tol, axis=-1)))
    return n >= min_px


def _png_ok(path):
    assert path.is_file() and path.stat().st_size > 10_000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_roadmap_figure_shows_nodes_and_path_by_mode(tmp_path, viz_experiment, fake_result):
    out = fg.figure_roadmap(viz_experiment, fake_result, tmp_path / "roadmap.png")
    _png_ok(out)
    for color in (sc.WALK_NODE_COLOR, sc.FLY_NODE_COLOR, sc.PATH_COLOR[Mode.WALK], sc.PATH_COLOR[Mode.FLY]):
        assert _has_color(out, color), f"#{color:06x} missing"


def test_paths_figure_has_one_panel_per_environment(tmp_path, viz_experiment, fake_result):
    from vizfakes import make_result

    walk_only = make_result(path=(((2.0, 3.0, 0.0), Mode.WALK), ((8.0, 3.0, 0.0), Mode.WALK)))
    out = fg.figure_paths([(viz_experiment, fake_result), (viz_experiment, walk_only)], tmp_path / "paths.png")
    _png_ok(out)
    assert _has_color(out, sc.PATH_COLOR[Mode.WALK]) and _has_color(out, sc.PATH_COLOR[Mode.FLY])
    width = mpimg.imread(out).shape[1]
    single = fg.figure_paths([(viz_experiment, walk_only)], tmp_path / "one.png")
    assert not _has_color(single, sc.PATH_COLOR[Mode.FLY])  # no fly segment, no fly colour
    assert mpimg.imread(single).shape[1] < 0.7 * width
    with pytest.raises(MmplanError):
        fg.figure_paths([], tmp_path / "none.png")


def test_node_comparison_plots_both_node_sets(tmp_path):
    rng = np.random.default_rng(0)
    prm = rng.uniform([0, 0, 0], [20, 20, 8], (500, 3))
    g = np.arange(0.0, 20.0, 0.25)
    grid = np.stack(np.meshgrid(g, g, [0.0, 2.0]), axis=-1).reshape(-1, 3)
    out = fg.figure_node_comparison(prm, grid, tmp_path / "nodes.png")
    _png_ok(out)
    assert _has_color(out, fg.PRM_NODE_COLOR) and _has_color(out, fg.GRID_NODE_COLOR)


def test_tracking_figure_plots_the_trajectory_by_mode(tmp_path, viz_experiment, fake_result):
    n = 200
    t = np.linspace(0, 20, n)
    x = np.zeros((n, 12))
    x[:, 0], x[:, 1], x[:, 2], x[:, 5] = 2 + 0.5 * t, 3 + 0.2 * t, np.where(t > 10, 0.1 * (t - 10), 0) + 0.4, 0.05 * t
    traj = {"t_s": t, "x": x, "q_k": np.zeros((n, 12)), "mode": np.where(t > 10, Mode.FLY.index, Mode.WALK.index)}
    out = fg.figure_tracking(traj, tmp_path / "tracking.png", experiment=viz_experiment, result=fake_result)
    _png_ok(out)
    assert _has_color(out, sc.PATH_COLOR[Mode.WALK]) and _has_color(out, sc.PATH_COLOR[Mode.FLY])


def test_figures_of_a_failed_plan_show_the_roadmap_without_a_path(tmp_path, viz_experiment):
    from vizfakes import make_result

    failed = make_result(path=())
    failed.status, failed.energy_J = "no_path", float("nan")
    out = fg.figure_roadmap(viz_experiment, failed, tmp_path / "failed.png")
    _png_ok(out)
    assert _has_color(out, sc.WALK_NODE_COLOR)
    assert not _has_color(out, sc.PATH_COLOR[Mode.WALK]) and not _has_color(out, sc.PATH_COLOR[Mode.FLY])


def test_transformation_figure_kinematic_and_from_a_trajectory(tmp_path, viz_experiment):
    from mmplan.viz import playback as pb
    from mmplan.viz import robot as rb
    from vizfakes import FAKE_PATH, make_waypoints

    out = fg.figure_transformation(tmp_path / "kinematic.png", experiment=viz_experiment)
    _png_ok(out)
    assert _has_color(out, rb.BODY_COLOR, tol=40)
    # a trajectory record made from the kinematic playback (same fields as the simulator's)
    frames = pb.kinematic_playback(viz_experiment, make_waypoints(FAKE_PATH), rb.geometry_from_config(viz_experiment.robot), fps=20)
    x = np.zeros((len(frames.t_s), 12))
    x[:, :3], x[:, 3:6] = frames.p_WB, frames.rpy_WB
    traj = {"t_s": frames.t_s, "x": x, "q_k": frames.q_legs.reshape(-1, 12), "mode": np.array([m.index for m in frames.modes])}
    out = fg.figure_transformation(tmp_path / "sim.png", experiment=viz_experiment, trajectory=traj, n_poses=4)
    _png_ok(out)
    assert mpimg.imread(out).shape[0] > 1.5 * 2.8 * fg.DPI  # both rows: a take-off and a landing
    traj["mode"] = np.full(len(frames.t_s), Mode.WALK.index)
    with pytest.raises(MmplanError, match="never changes mode"):
        fg.figure_transformation(tmp_path / "none.png", trajectory=traj)


def test_transformation_figure_uses_the_simulator_phases(tmp_path):
    from mmplan.config_model import ModelConfig
    from mmplan.viz import robot as rb
    from vizfakes import fake_sim_record as _fake_sim_record

    rec = _fake_sim_record(rb.geometry_from_model(ModelConfig()))
    windows = fg._transformation_windows(rec)
    assert windows == {"walk to fly": pytest.approx((2.0, 4.9)), "fly to walk": pytest.approx((8.0, 10.9))}
    _png_ok(fg.figure_transformation(tmp_path / "phases.png", trajectory=rec, n_poses=3))


def test_friction_patches_appear_in_the_figures(tmp_path, viz_experiment, fake_result):
    from mmplan.config_world import PatchConfig

    ice = PatchConfig(min=(1, 8), max=(9, 14), friction={"static": 0.12, "kinetic": 0.1}, name="ice")
    with_patch = viz_experiment.model_copy(update={"world": viz_experiment.world.model_copy(update={"patches": (ice,)})})
    out = fg.figure_roadmap(with_patch, fake_result, tmp_path / "roadmap.png")
    assert _has_color(out, sc.PATCH_COLOR)
    assert not _has_color(fg.figure_roadmap(viz_experiment, fake_result, tmp_path / "plain.png"), sc.PATCH_COLOR)
