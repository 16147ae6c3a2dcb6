"""Matplotlib figures (Agg, PNG) after the paper's Figs. 4-7.

- :func:`figure_roadmap`: the MM-PRM graph in a world (Fig. 4);
- :func:`figure_node_comparison`: node sets of MM-PRM against a uniform grid (Fig. 5);
- :func:`figure_paths`: planned paths in several environments, coloured by mode (Fig. 6);
- :func:`figure_tracking`: a simulated trajectory, its position states and heading (Fig. 7 A).

Figures are built on :class:`matplotlib.figure.Figure` (no pyplot state), so
they work headless and never change the caller's backend.  Each function
writes the PNG and returns its path.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Iterable, Optional, Sequence

import numpy as np
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from mmplan.config import Experiment
from mmplan.errors import MmplanError
from mmplan.fileio import write_figure_atomic
from mmplan.modes import Mode
from mmplan.viz import scene as sc

PRM_NODE_COLOR = "#1f77b4"
GRID_NODE_COLOR = "#7f7f7f"
DPI = 110


def _hex(color: int) -> str:
    return f"#{color:06x}"


def _box_faces(center: Sequence[float], size: Sequence[float]) -> list[np.ndarray]:
    c, h = np.asarray(center, float), np.asarray(size, float) / 2.0
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h + c
    idx = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    return [corners[list(f)] for f in idx]


# obstacles: translucent grey-blue with thin grey edges; platforms: opaque tan, hatched, dark edges
_BOX_STYLE = {
    False: dict(edgecolor="#4d4d4d", linewidths=0.5, alpha=0.3),
    True: dict(edgecolor="#6b4f1d", linewidths=1.2, alpha=0.75, hatch="//"),
}


_PATCH_STYLE = dict(edgecolor="#2b7a98", linewidths=1.0, alpha=1.0)  # friction patches: flat, on the ground


def _draw_world(ax: Any, experiment: Experiment) -> list[Any]:
    """Draw the boxes and the friction patches (named, with their kinetic μ); returns legend
    proxies for each kind present (obstacle, walkable platform, friction patch)."""
    from matplotlib.patches import Patch

    lo = np.asarray(experiment.world.bounds.min, float)
    hi = np.asarray(experiment.world.bounds.max, float)
    kinds: set[bool] = set()
    for box in experiment.world.boxes:
        color = _hex(sc.PLATFORM_COLOR if box.walkable else sc.OBSTACLE_COLOR)
        poly = Poly3DCollection(_box_faces(box.center, box.size), facecolor=color, **_BOX_STYLE[box.walkable])
        ax.add_collection3d(poly)
        kinds.add(box.walkable)
    proxies = []  # 3D collections do not show up in legends by themselves
    for walkable in sorted(kinds):
        style = _BOX_STYLE[walkable]
        color = _hex(sc.PLATFORM_COLOR if walkable else sc.OBSTACLE_COLOR)
        label = "walkable platform" if walkable else "obstacle"
        proxies.append(Patch(facecolor=color, edgecolor=style["edgecolor"], alpha=style["alpha"], hatch=style.get("hatch"), label=label))
    for i, patch in enumerate(experiment.world.patches):
        (x0, y0), (x1, y1) = patch.min, patch.max
        quad = np.array([[x0, y0, lo[2]], [x1, y0, lo[2]], [x1, y1, lo[2]], [x0, y1, lo[2]]])
        ax.add_collection3d(Poly3DCollection([quad], facecolor=_hex(sc.PATCH_COLOR), **_PATCH_STYLE))
        name = patch.name or f"patch {i}"
        ax.text((x0 + x1) / 2, (y0 + y1) / 2, lo[2], f"{name}\nμ {patch.friction.kinetic:g}", fontsize=7, ha="center", va="center")
    if experiment.world.patches:
        proxies.append(Patch(facecolor=_hex(sc.PATCH_COLOR), edgecolor=_PATCH_STYLE["edgecolor"], alpha=_PATCH_STYLE["alpha"], label="friction patch (kinetic μ)"))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(np.maximum(hi - lo, 1e-6)))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=32, azim=-120)
    return proxies


def _legend(ax: Any, proxies: Sequence[Any], **kwargs: Any) -> None:
    handles, labels = ax.get_legend_handles_labels()
    ax.legend(list(proxies) + handles, [p.get_label() for p in proxies] + labels, **kwargs)


def _draw_path(ax: Any, waypoints: Sequence[Any], linewidth: float = 3.0) -> set[Mode]:
    drawn: set[Mode] = set()
    for i in range(len(waypoints) - 1):
        a = np.asarray(waypoints[i].position, float)
        b = np.asarray(waypoints[i + 1].position, float)
        mode = sc.segment_mode(waypoints[i].mode, waypoints[i + 1].mode)
        label = f"path ({mode.value})" if mode not in drawn else None
        ax.plot([a[0], b[0]], [a[1], b[1]], [a[2], b[2]], color=_hex(sc.PATH_COLOR[mode]), linewidth=linewidth, label=label, zorder=5, solid_capstyle="round")
        drawn.add(mode)
    return drawn


def _draw_start_goal(ax: Any, experiment: Experiment) -> None:
    s, g = np.asarray(experiment.start.position, float), np.asarray(experiment.goal.position, float)
    ax.scatter([s[0]], [s[1]], [s[2]], color=_hex(sc.START_COLOR), s=50, marker="o", label="start", depthshade=False, zorder=6)
    ax.scatter([g[0]], [g[1]], [g[2]], color=_hex(sc.GOAL_COLOR), s=80, marker="*", label="goal", depthshade=False, zorder=6)


def _save(fig: Figure, path: str | os.PathLike) -> Path:
    out = Path(path)
    try:
        write_figure_atomic(fig, out, dpi=DPI, format="png")
    except OSError as exc:
        raise MmplanError(f"{out}: cannot write ({exc.strerror})") from None
    return out


def _energy_text(result: Any) -> str:
    energy = getattr(result, "energy_J", float("nan"))
    if getattr(result, "status", "solved") != "solved" or energy is None or not math.isfinite(float(energy)):
        return "no path"
    return f"{float(energy):.0f} J"


def figure_roadmap(experiment: Experiment, result: Any, path: str | os.PathLike, *, show_edges: bool = True) -> Path:
    """The MM-PRM graph (walk and fly nodes, edges) with the planned path (paper Fig. 4)."""
    roadmap = result.roadmap
    positions = np.asarray(roadmap.positions, float).reshape(-1, 3)
    modes = np.asarray(roadmap.modes).reshape(-1)
    edges = np.asarray(roadmap.edges, dtype=int).reshape(-1, 2)
    fig = Figure(figsize=(8.0, 6.5))
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    boxes = _draw_world(ax, experiment)
    if show_edges and len(edges):
        segs = np.stack([positions[edges[:, 0]], positions[edges[:, 1]]], axis=1)
        ax.add_collection3d(Line3DCollection(segs, colors=_hex(sc.EDGE_COLOR), linewidths=0.3, alpha=0.12, zorder=1))
    for mode, color in ((Mode.WALK, sc.WALK_NODE_COLOR), (Mode.FLY, sc.FLY_NODE_COLOR)):
        sel = positions[modes == mode.index]
        ax.scatter(sel[:, 0], sel[:, 1], sel[:, 2], s=6, color=_hex(color), depthshade=False, label=f"{mode.value} nodes ({len(sel)})", zorder=2)
    _draw_path(ax, tuple(result.waypoints))
    _draw_start_goal(ax, experiment)
    ax.set_title(f"{experiment.name}: MM-PRM, {len(positions)} nodes, {len(edges)} edges; path {_energy_text(result)}")
    _legend(ax, boxes, loc="upper left", fontsize=8)
    fig.subplots_adjust(left=0.0, right=0.97, bottom=0.02, top=0.94)  # tight_layout costs a full extra draw
    return _save(fig, path)


def figure_paths(runs: Iterable[tuple[Experiment, Any]], path: str | os.PathLike) -> Path:
    """Planned paths in several environments side by side, coloured by mode (paper Fig. 6)."""
    runs = list(runs)
    if not runs:
        raise MmplanError("figure_paths needs at least one (experiment, result)")
    fig = Figure(figsize=(5.2 * len(runs), 5.2))
    for k, (experiment, result) in enumerate(runs):
        ax = fig.add_subplot(1, len(runs), k + 1, projection="3d", computed_zorder=False)
        boxes = _draw_world(ax, experiment)
        _draw_path(ax, tuple(getattr(result, "waypoints", ()) or ()))
        _draw_start_goal(ax, experiment)
        ax.set_title(f"{experiment.name}: {_energy_text(result)}")
        if k == 0:
            _legend(ax, boxes, loc="upper left", fontsize=8)
    fig.subplots_adjust(left=0.03, right=0.97, bottom=0.02, top=0.92, wspace=0.08)
    return _save(fig, path)


def figure_node_comparison(prm_nodes: np.ndarray, grid_nodes: np.ndarray, path: str | os.PathLike, *, grid_spacing_m: float = 0.25) -> Path:
    """Node sets of MM-PRM and of a uniform grid, side by side with their counts (paper Fig. 5)."""
    prm = np.asarray(prm_nodes, float).reshape(-1, 3)
    grid = np.asarray(grid_nodes, float).reshape(-1, 3)
    both = np.vstack([prm, grid]) if len(prm) + len(grid) else np.zeros((1, 3))
    lo, hi = both.min(axis=0), both.max(axis=0)
    fig = Figure(figsize=(11.0, 5.2))
    for k, (nodes, color, title) in enumerate(
        ((prm, PRM_NODE_COLOR, f"3D MM-PRM: {len(prm)} nodes"), (grid, GRID_NODE_COLOR, f"uniform grid {grid_spacing_m:g} m: {len(grid)} nodes"))
    ):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        size = 4.0 if len(nodes) < 2000 else 0.6
        ax.scatter(nodes[:, 0], nodes[:, 1], nodes[:, 2], s=size, color=color, depthshade=False, linewidths=0)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], max(hi[2], lo[2] + 1e-3))
        ax.set_box_aspect(tuple(np.maximum(hi - lo, 0.05 * max(float(np.max(hi - lo)), 1.0))))
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.view_init(elev=32, azim=-120)
        ax.set_title(title)
    fig.subplots_adjust(left=0.03, right=0.97, bottom=0.02, top=0.92, wspace=0.08)
    return _save(fig, path)


def figure_tracking(trajectory: Any, path: str | os.PathLike, *, experiment: Optional[Experiment] = None, result: Any = None) -> Path:
    """A simulated trajectory (paper Fig. 7 A): 3D track, position states and heading over time.

    ``trajectory`` has ``t_s`` (T,), ``x`` (T, 12) = [p_b, (roll, pitch, yaw), ...]
    and ``mode`` (T,); the planned waypoints are overlaid when ``result`` is given.
    """
    from mmplan.viz.playback import _field, _mode_of

    t = _field(trajectory, "t_s").astype(float).reshape(-1)
    x = _field(trajectory, "x").astype(float)
    mode_idx = np.array([_mode_of(m).index for m in _field(trajectory, "mode").reshape(-1)])
    if len(t) < 2 or x.shape[0] != len(t) or len(mode_idx) != len(t):
        raise MmplanError("figure_tracking needs a trajectory of at least 2 samples with matching t_s, x, mode")
    fig = Figure(figsize=(12.0, 5.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d", computed_zorder=False)
    boxes: list[Any] = []
    if experiment is not None:
        boxes = _draw_world(ax3, experiment)
    else:
        ax3.set_xlabel("x [m]")
        ax3.set_ylabel("y [m]")
        ax3.set_zlabel("z [m]")
    if result is not None and getattr(result, "waypoints", None):
        wp = np.array([w.position for w in result.waypoints])
        ax3.plot(wp[:, 0], wp[:, 1], wp[:, 2], color="#555555", linestyle="--", linewidth=1.0, label="planned", zorder=3)
    for mode in (Mode.WALK, Mode.FLY):
        sel = np.where(mode_idx == mode.index, 1.0, np.nan)
        ax3.plot(x[:, 0] * sel, x[:, 1] * sel, x[:, 2] * sel, color=_hex(sc.PATH_COLOR[mode]), linewidth=2.5, label=f"tracked ({mode.value})", zorder=5)
    _legend(ax3, boxes, loc="upper left", fontsize=8)
    ax3.set_title("trajectory")
    names = ("x [m]", "y [m]", "z [m]", "heading [rad]")
    series = (x[:, 0], x[:, 1], x[:, 2], np.unwrap(x[:, 5]))
    fly = mode_idx == Mode.FLY.index
    for k, (name, values) in enumerate(zip(names, series)):
        ax = fig.add_subplot(4, 2, 2 * (k + 1))
        ax.plot(t, values, color="#222222", linewidth=1.2, label="tracked state")
        if np.any(fly):
            ax.fill_between(t, np.min(values), np.max(values), where=fly, color=_hex(sc.PATH_COLOR[Mode.FLY]), alpha=0.15, linewidth=0,
                            label="shaded: flying")
        if k == 0:
            ax.legend(loc="upper left", fontsize=7, ncol=2)
        ax.set_ylabel(name, fontsize=8)
        if k < 3:
            ax.tick_params(labelbottom=False)
    fig.axes[-1].set_xlabel("t [s]")
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.09, top=0.93, wspace=0.12, hspace=0.12)
    return _save(fig, path)


def _draw_robot_3d(ax: Any, T_WB: np.ndarray, q_legs: np.ndarray, geom: Any) -> None:
    from mmplan.viz import robot as rb

    R, p = T_WB[:3, :3], T_WB[:3, 3]
    body_faces = [R @ f.T + p[:, None] for f in _box_faces((0.0, 0.0, 0.0), geom.body_size_m)]
    ax.add_collection3d(Poly3DCollection([f.T for f in body_faces], facecolor=_hex(rb.BODY_COLOR), edgecolor="#7a6400", linewidths=0.5))
    for name, T in rb.static_part_transforms_B(geom).items():
        if name.startswith("base/gear"):
            c = R @ T[:3, 3] + p
            half = R @ np.array([0.4 * geom.body_size_m[0], 0.0, 0.0])
            ax.plot(*np.column_stack([c - half, c + half]), color=_hex(rb.GEAR_COLOR), linewidth=2.0)
    parts = rb.part_transforms_W(T_WB, q_legs, geom)
    angles = np.linspace(0.0, 2.0 * np.pi, 33)
    for i, leg in enumerate(rb.LEG_NAMES):
        pts = rb.leg_points_B(leg, q_legs[i], geom)
        chain = np.array([R @ pts[k] + p for k in ("hip", "knee", "foot")])
        ax.plot(chain[:, 0], chain[:, 1], chain[:, 2], color=_hex(rb.LEG_COLOR), linewidth=2.0)
        T = parts[f"{leg}/prop"]
        rim = (T[:3, :3] @ np.vstack([rb.PROP_RADIUS_M * np.cos(angles), np.zeros_like(angles), rb.PROP_RADIUS_M * np.sin(angles)])).T + T[:3, 3]
        ax.plot(rim[:, 0], rim[:, 1], rim[:, 2], color=_hex(rb.PROP_COLOR), linewidth=1.0)


def _transformation_windows(trajectory: Any) -> Optional[dict[str, tuple[float, float]]]:
    """Start and end (s, from the record's first sample) of the first to_air and to_ground phases, if recorded."""
    from mmplan.viz.playback import _optional, _phase_names

    phase = _optional(trajectory, "phase")
    if phase is None:
        return None
    names = _phase_names(trajectory)
    t = np.asarray(_optional(trajectory, "t_s"), dtype=float).reshape(-1)
    labels = np.array([names[int(i)] for i in np.asarray(phase).reshape(-1)])
    out = {}
    for title, name in (("walk to fly", "to_air"), ("fly to walk", "to_ground")):
        hits = np.nonzero(labels == name)[0]
        if len(hits):
            end = hits[0]
            while end + 1 < len(labels) and labels[end + 1] == name:
                end += 1
            out[title] = (float(t[hits[0]] - t[0]), float(t[end] - t[0]))
    return out


def figure_transformation(path: str | os.PathLike, *, experiment: Optional[Experiment] = None, trajectory: Any = None, n_poses: int = 5) -> Path:
    """The walk-to-fly and fly-to-walk transformation sequences as pose strips (paper Fig. 7 B, C).

    From a simulated ``trajectory`` when given (poses around its first
    take-off and first landing), else the kinematic sequence of
    :func:`mmplan.viz.robot.transition_pose` (crouch onto the gear, hips out,
    leg length for flight; landing is the reverse).
    """
    from mmplan.config import RobotConfig
    from mmplan.viz import playback as pb
    from mmplan.viz import robot as rb

    if n_poses < 2:
        raise MmplanError(f"n_poses must be at least 2, got {n_poses}")
    rows: list[tuple[str, list[tuple[float, np.ndarray, np.ndarray]]]] = []  # (title, [(t, T_WB, q)])
    if trajectory is not None:
        from mmplan.config_model import ModelConfig

        model = getattr(experiment, "model", None) or ModelConfig()
        geom = rb.geometry_from_model(model)
        frames = pb.trajectory_playback(trajectory, fps=50.0, geom=geom)
        idx = np.array([m.index for m in frames.modes])
        t_t = experiment.costs.transition_time_s if experiment is not None else 3.0
        windows = _transformation_windows(trajectory)
        for title, before, after in (("walk to fly", Mode.WALK, Mode.FLY), ("fly to walk", Mode.FLY, Mode.WALK)):
            if windows is not None:  # the simulator's phases say when each transformation ran
                if title not in windows:
                    continue
                times = np.linspace(*windows[title], n_poses)
            else:  # only modes: the transformation ends where the mode switches
                hits = np.nonzero((idx[:-1] == before.index) & (idx[1:] == after.index))[0]
                if not len(hits):
                    continue
                t_switch = frames.t_s[hits[0] + 1]
                times = np.linspace(t_switch - t_t, t_switch, n_poses)
            poses = []
            for t in times:
                k = int(np.clip(np.searchsorted(frames.t_s, t), 0, len(frames.t_s) - 1))
                r, pt, y = frames.rpy_WB[k]
                poses.append((float(frames.t_s[k]), rb.transform(rb.rot_rpy(r, pt, y), frames.p_WB[k]), frames.q_legs[k]))
            rows.append((title, poses))
        if not rows:
            raise MmplanError("the trajectory never changes mode: no transformation to draw")
    else:
        geom = rb.geometry_from_config(experiment.robot if experiment is not None else RobotConfig())
        t_t = experiment.costs.transition_time_s if experiment is not None else 3.0
        for title, forward in (("walk to fly", True), ("fly to walk", False)):
            poses = []
            for s in np.linspace(0.0, 1.0, n_poses):
                q, h = rb.transition_pose(float(s if forward else 1.0 - s), geom)
                poses.append((float(s * t_t), rb.transform(np.eye(3), np.array([0.0, 0.0, h])), q))
            rows.append((title, poses))
    fig = Figure(figsize=(2.6 * n_poses, 2.8 * len(rows)))
    for r, (title, poses) in enumerate(rows):
        t0 = poses[0][0]
        for c, (t, T_WB, q) in enumerate(poses):
            ax = fig.add_subplot(len(rows), n_poses, r * n_poses + c + 1, projection="3d")
            _draw_robot_3d(ax, T_WB, q, geom)
            centre = T_WB[:3, 3]
            ground = centre[2] - geom.body_height_m(Mode.WALK) if trajectory is None else float(np.min(rb.feet_W(T_WB, q, geom)[:, 2]))
            half = 0.5
            ax.set_xlim(centre[0] - half, centre[0] + half)
            ax.set_ylim(centre[1] - half, centre[1] + half)
            z0 = min(ground, centre[2] - 0.3) if trajectory is not None else 0.0
            ax.set_zlim(z0, z0 + 2 * half * 0.6)
            ax.set_box_aspect((1.0, 1.0, 0.6))
            ax.view_init(elev=18, azim=-60)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_zticks([])
            ax.set_title(f"{title}: t = {t - t0:.1f} s", fontsize=8)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.93, wspace=0.0, hspace=0.1)
    return _save(fig, path)
