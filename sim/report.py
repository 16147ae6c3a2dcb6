"""Figures of a tracking run, like the paper's Fig. 7 (matplotlib, Agg backend, PNG).

* ``trajectory_3d.png``: simulated base-point path against the planned waypoints and the boxes;
* ``states.png``: x, y, z and heading over time with the mode timeline underneath;
* ``friction.png``: each foot's friction-pyramid margin (stance samples) over time;
* ``energy.png``: cumulative energy against the planner's estimate.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mmplan.fileio import write_figure_atomic  # noqa: E402
from mmplan.modes import Mode  # noqa: E402
from mmplan.sim.state_machine import PHASES, SimWaypoint  # noqa: E402

LEGS = ("FL", "FR", "HL", "HR")
PHASE_COLORS = {"walk": "tab:green", "to_air": "tab:orange", "fly": "tab:blue", "land": "tab:purple", "to_ground": "tab:brown", "done": "tab:gray"}
OBSTACLE_EDGE = "0.55"  # grey wireframe
PLATFORM_EDGE = "#8c6d31"  # dark tan, thicker: a walkable top


def _phase_key(alpha: float = 1.0) -> list:
    """Legend handles naming the phase colours (dots, bands and the mode strip)."""
    from matplotlib.patches import Patch

    return [Patch(facecolor=c, alpha=alpha, label=n) for n, c in PHASE_COLORS.items()]


def _box_edges(ax, c, h, **kw):
    lo, hi = c - h, c + h
    xs = [lo[0], hi[0]]
    ys = [lo[1], hi[1]]
    zs = [lo[2], hi[2]]
    for y in ys:
        for z in zs:
            ax.plot(xs, [y, y], [z, z], **kw)
    for x in xs:
        for z in zs:
            ax.plot([x, x], ys, [z, z], **kw)
    for x in xs:
        for y in ys:
            ax.plot([x, x], [y, y], zs, **kw)


def _phase_bands(ax, t, phase):
    if len(t) == 0:
        return
    start = 0
    for k in range(1, len(t) + 1):
        if k == len(t) or phase[k] != phase[start]:
            name = PHASES[int(phase[start])].value
            ax.axvspan(t[start], t[min(k, len(t) - 1)], color=PHASE_COLORS.get(name, "gray"), alpha=0.15, lw=0)
            start = k


def make_figures(
    record, waypoints: Sequence[SimWaypoint], boxes, out_dir, planned_energy_J: float, profile_energy_J: float = float("nan"), *, power_model: str
) -> dict:
    out_dir = Path(out_dir)
    files = {}
    t = record.t_s
    wp = np.array([w.position for w in waypoints])
    wmode = np.array([w.mode is Mode.FLY for w in waypoints])

    fig = plt.figure(figsize=(9, 6))
    ax = fig.add_subplot(111, projection="3d", computed_zorder=False)
    walkable = boxes[2] if len(boxes) > 2 else np.zeros(len(boxes[0]), dtype=bool)
    for c, h, top in zip(boxes[0], boxes[1], walkable):
        _box_edges(ax, c, h, color=PLATFORM_EDGE if top else OBSTACLE_EDGE, lw=1.2 if top else 0.6)
    b = record.base_W
    phase_names = np.array([PHASES[int(p)].value for p in record.phase])
    for name, color in PHASE_COLORS.items():  # the simulated base point, coloured by phase, under the plan
        sel = phase_names == name
        if sel.any():
            ax.scatter(b[sel, 0], b[sel, 1], b[sel, 2], s=2, c=color, depthshade=False, label=f"simulated: {name}")
    ax.plot(wp[:, 0], wp[:, 1], wp[:, 2], "k--", lw=1, label="plan")
    ax.scatter(wp[~wmode, 0], wp[~wmode, 1], wp[~wmode, 2], facecolors="white", edgecolors="k", marker="o", s=24, depthshade=False, label="walk waypoint")
    ax.scatter(wp[wmode, 0], wp[wmode, 1], wp[wmode, 2], facecolors="white", edgecolors="k", marker="^", s=30, depthshade=False, label="fly waypoint")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    handles, _ = ax.get_legend_handles_labels()
    for top, color, label in ((False, OBSTACLE_EDGE, "obstacle (edges)"), (True, PLATFORM_EDGE, "walkable platform (edges)")):
        if np.any(walkable == top) and len(walkable):
            handles.append(plt.Line2D([], [], color=color, lw=1.2 if top else 0.6, label=label))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7, markerscale=2)
    ax.set_title("Trajectory: simulated base point (by phase) vs plan")
    p = out_dir / "trajectory_3d.png"
    write_figure_atomic(fig, p, dpi=120, bbox_inches="tight", format="png")
    plt.close(fig)
    files["trajectory_3d"] = str(p)

    fig, axs = plt.subplots(5, 1, figsize=(9, 9), sharex=True, gridspec_kw={"height_ratios": [2, 2, 2, 2, 0.6]})
    for i, lab in enumerate(("x [m]", "y [m]", "z [m]")):
        axs[i].plot(t, record.x[:, i], label="COM")
        axs[i].plot(t, record.base_W[:, i], "--", label="base point")
        axs[i].set_ylabel(lab)
        _phase_bands(axs[i], t, record.phase)
    axs[0].legend(fontsize=7)
    axs[3].plot(t, np.degrees(np.unwrap(record.x[:, 5])), label="yaw")
    axs[3].plot(t, np.degrees(record.x[:, 3]), lw=0.7, label="roll")
    axs[3].plot(t, np.degrees(record.x[:, 4]), lw=0.7, label="pitch")
    axs[3].set_ylabel("angle [deg]")
    axs[3].legend(fontsize=7)
    _phase_bands(axs[3], t, record.phase)
    axs[4].scatter(t, np.zeros_like(t), c=[PHASE_COLORS.get(PHASES[int(p)].value, "gray") for p in record.phase], s=4, marker="s")
    axs[4].set_yticks([])
    axs[4].set_ylabel("mode")
    axs[4].set_xlabel("time [s]")
    # the phase key sits above the plots (below it covered the time axis label)
    fig.legend(handles=_phase_key(), ncol=len(PHASE_COLORS), fontsize=7, loc="upper center", bbox_to_anchor=(0.5, 0.955), frameon=False,
               title="phase (strip; shaded bands in the plots)", title_fontsize=7)
    fig.suptitle("Position states, heading and mode timeline", y=0.995)
    fig.subplots_adjust(top=0.88)
    p = out_dir / "states.png"
    write_figure_atomic(fig, p, dpi=120, bbox_inches="tight", format="png")
    plt.close(fig)
    files["states"] = str(p)

    fig, axs = plt.subplots(4, 1, figsize=(9, 7), sharex=True)
    for i in range(4):
        axs[i].plot(t, record.cone_margin_N[:, i], ".", ms=1.5, label="stance-foot margin")
        axs[i].axhline(0.0, color="r", lw=0.8, label="0 N: pyramid boundary (below: violated)")
        axs[i].set_ylabel(f"{LEGS[i]} [N]")
        _phase_bands(axs[i], t, record.phase)
    handles, _ = axs[0].get_legend_handles_labels()
    fig.legend(handles=handles + _phase_key(alpha=0.15), ncol=4, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, 0.955), frameon=False,
               title="shaded bands: phase", title_fontsize=7)
    fig.suptitle("Friction-pyramid margin min(μf_z-|f_x|, μf_z-|f_y|) of stance feet", y=0.995)
    fig.subplots_adjust(top=0.83)
    axs[-1].set_xlabel("time [s]")
    p = out_dir / "friction.png"
    write_figure_atomic(fig, p, dpi=120, bbox_inches="tight", format="png")
    plt.close(fig)
    files["friction"] = str(p)

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, record.energy_J, label=f"simulated ({power_model} power model)")
    if np.isfinite(planned_energy_J):
        ax.axhline(planned_energy_J, color="k", ls="--", label=f"planned {planned_energy_J:.0f} J")
    if np.isfinite(profile_energy_J):
        ax.axhline(profile_energy_J, color="tab:red", ls=":", label=f"plan at the flight controller's profile {profile_energy_J:.0f} J")
    _phase_bands(ax, t, record.phase)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("energy [J]")
    ax.legend(fontsize=8)
    ax.set_title("Energy consumed vs planned")
    p = out_dir / "energy.png"
    write_figure_atomic(fig, p, dpi=120, bbox_inches="tight", format="png")
    plt.close(fig)
    files["energy"] = str(p)
    return files


def make_ablation_figure(runs: Sequence[tuple[str, dict]], path) -> str:
    """Friction-pyramid margin and stance-foot slip of the gait's stance feet, one row per run.

    ``runs``: (label, trajectory arrays as saved by ``TrajectoryRecord.save_npz``), drawn in order
    (red, then green on top): pass the ablated run first.
    """
    fig, axs = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for (label, d), color in zip(runs, ("tab:red", "tab:green")):
        t = np.asarray(d["t_s"])
        gait = np.asarray(d["gait_stance"], bool) & np.asarray(d["stance"], bool)
        margin = np.where(gait, d["cone_margin_N"], np.nan)
        slip = np.where(gait, d["slip_mps"], np.nan)
        has = gait.any(axis=1)
        axs[0].plot(t[has], np.nanmin(margin[has], axis=1), ".", ms=2, color=color, label=label)
        axs[1].plot(t[has], np.nanmax(np.nan_to_num(slip[has], nan=0.0), axis=1), ".", ms=2, color=color, label=label)
    axs[0].axhline(0.0, color="k", lw=0.8)
    axs[0].set_yscale("symlog", linthresh=0.01)
    axs[0].set_ylabel("min pyramid margin [N]")
    axs[0].legend(fontsize=8)
    axs[1].set_ylabel("max stance-foot slip [m/s]")
    axs[1].set_xlabel("time [s]")
    axs[0].set_title("Reference-governor ablation: the gait's stance feet (100 Hz samples)")
    write_figure_atomic(fig, path, dpi=120, bbox_inches="tight", format="png")
    plt.close(fig)
    return str(path)
