"""The convergence study: path energy against compute time over R × (N_w = N_f) × seeds.

The cells come from a sweep (``configs/sweeps/convergence.yaml``, run by
``mmplan.bench.sweep``); this module groups their records by (R, N), compares
them with the uniform grid's energy on the same experiment (run in this
process, or read from a ``bench table1 --json`` file), finds the settings
whose mean energy is within a tolerance (1%) of the grid's and picks the
fastest, and draws the plots (matplotlib, Agg backend, PNG).
"""

from __future__ import annotations

import math
import statistics
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Iterable, Optional, Sequence

from mmplan.fileio import write_figure_atomic

TOLERANCE = 0.01


@dataclass(frozen=True)
class Setting:
    radius_m: float
    nodes_per_mode: int  # N_w = N_f
    seeds: int
    solved: int
    energy_mean_J: float
    energy_std_J: float
    energy_min_J: float
    energy_max_J: float
    time_mean_s: float  # CPU time of build + query in the worker, mean over seeds
    time_std_s: float
    wall_mean_s: float  # wall time of build + query (inflated when workers share busy cores)
    edges_mean: float
    gap_mean: float  # mean energy over the grid's, minus 1
    within_tolerance_fraction: float  # seeds whose own energy is within the tolerance

    @property
    def success_rate(self) -> float:
        return self.solved / self.seeds


def _key(record: dict) -> tuple[float, int]:
    p = record["planner"]  # the cell's resolved planner settings
    walk, fly = int(p["walk_nodes"]), int(p["fly_nodes"])
    if walk != fly:
        raise ValueError(f"cell {record.get('cell_id')}: walk_nodes {walk} != fly_nodes {fly}; the study ties them")
    return float(p["radius"]), walk


def group_settings(records: Iterable[dict], grid_energy_J: float, tolerance: float = TOLERANCE) -> list[Setting]:
    """One Setting per (R, N) from sweep records (``mmplan.bench.sweep.load_results``)."""
    groups: dict[tuple[float, int], list[dict]] = {}
    for r in records:
        groups.setdefault(_key(r), []).append(r)
    out = []
    for (radius, n), rs in sorted(groups.items()):
        energies = [r["energy_J"] for r in rs if r["status"] == "solved"]
        times = [r["timing_s"].get("cpu", r["timing_s"]["total"]) for r in rs]
        nan = math.nan
        mean = statistics.fmean(energies) if energies else nan
        out.append(
            Setting(
                radius_m=radius,
                nodes_per_mode=n,
                seeds=len(rs),
                solved=len(energies),
                energy_mean_J=mean,
                energy_std_J=statistics.stdev(energies) if len(energies) > 1 else (0.0 if energies else nan),
                energy_min_J=min(energies) if energies else nan,
                energy_max_J=max(energies) if energies else nan,
                time_mean_s=statistics.fmean(times),
                time_std_s=statistics.stdev(times) if len(times) > 1 else 0.0,
                wall_mean_s=statistics.fmean(r["timing_s"]["total"] for r in rs),
                edges_mean=statistics.fmean(r["roadmap"]["edges"] for r in rs),
                gap_mean=mean / grid_energy_J - 1.0 if energies else nan,
                within_tolerance_fraction=sum(e <= grid_energy_J * (1 + tolerance) for e in energies) / len(rs),
            )
        )
    return out


def fastest_within(settings: Sequence[Setting], tolerance: float = TOLERANCE) -> list[Setting]:
    """Settings with every seed solved and mean energy within ``tolerance`` of the grid's, fastest first."""
    ok = [s for s in settings if s.solved == s.seeds and s.gap_mean <= tolerance]
    return sorted(ok, key=lambda s: s.time_mean_s)


@dataclass(frozen=True)
class Study:
    experiment: str
    grid_energy_J: float
    grid_time_s: Optional[float]
    tolerance: float
    settings: tuple[Setting, ...]

    @property
    def within(self) -> list[Setting]:
        return fastest_within(self.settings, self.tolerance)

    def to_dict(self) -> dict:
        return {
            "experiment": self.experiment,
            "grid_energy_J": self.grid_energy_J,
            "grid_time_s": self.grid_time_s,
            "tolerance": self.tolerance,
            "settings": [dict(asdict(s), success_rate=s.success_rate) for s in self.settings],
            "within_tolerance_fastest_first": [(s.radius_m, s.nodes_per_mode) for s in self.within],
        }


def format_study(study: Study) -> str:
    lines = [
        f"{study.experiment}: convergence against the 0.25 m grid ({study.grid_energy_J:.1f} J"
        + (f", {study.grid_time_s:.1f} s" if study.grid_time_s else "")
        + f"); energy over seeds, t = CPU time of build + query",
        f"{'R [m]':>5s} {'N_w=N_f':>7s} {'seeds':>5s} {'solved':>6s} {'E mean [J]':>10s} {'E std':>7s} {'gap':>7s}"
        f" {'<=tol':>5s} {'edges':>8s} {'t mean [s]':>10s} {'wall [s]':>8s} {'grid t / t':>10s}",
    ]
    for s in study.settings:
        e = "-" if math.isnan(s.energy_mean_J) else f"{s.energy_mean_J:.1f}"
        sd = "-" if math.isnan(s.energy_std_J) else f"{s.energy_std_J:.1f}"
        gap = "-" if math.isnan(s.gap_mean) else f"{100 * s.gap_mean:+.2f}%"
        lines.append(
            f"{s.radius_m:5g} {s.nodes_per_mode:7d} {s.seeds:5d} {s.solved:6d} {e:>10s} {sd:>7s} {gap:>7s}"
            f" {100 * s.within_tolerance_fraction:4.0f}% {s.edges_mean:8.0f} {s.time_mean_s:10.3f} {s.wall_mean_s:8.3f}"
            + (f" {study.grid_time_s / s.time_mean_s:9.1f}x" if study.grid_time_s else f" {'-':>10s}")
        )
    within = study.within
    if within:
        best = within[0]
        lines.append(
            f"fastest within {100 * study.tolerance:g}% of the grid: R = {best.radius_m:g} m, N_w = N_f = {best.nodes_per_mode}"
            f" ({best.time_mean_s:.3f} s, {100 * best.gap_mean:+.2f}%)"
            + (f", {study.grid_time_s / best.time_mean_s:.1f}x faster than the grid" if study.grid_time_s else "")
        )
    else:
        solved = [s for s in study.settings if s.solved == s.seeds and not math.isnan(s.gap_mean)]
        closest = min(solved, key=lambda s: s.gap_mean, default=None)
        lines.append(f"no setting reaches within {100 * study.tolerance:g}% of the grid's energy on the mean over seeds")
        if closest:
            lines.append(
                f"closest: R = {closest.radius_m:g} m, N_w = N_f = {closest.nodes_per_mode}: {100 * closest.gap_mean:+.2f}%"
                f" in {closest.time_mean_s:.3f} s"
            )
    return "\n".join(lines)


def plot_study(study: Study, out_dir: Path) -> list[Path]:
    """energy_vs_time.png (mean ± std per setting, one line per R) and energy_vs_nodes.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    radii = sorted({s.radius_m for s in study.settings})
    cmap = plt.get_cmap("viridis")
    paths = []
    for name, xfield, xlabel, logx in (
        ("energy_vs_time.png", "time_mean_s", "CPU time, build + query [s] (mean over seeds)", True),
        ("energy_vs_nodes.png", "nodes_per_mode", "N_w = N_f", False),
    ):
        fig, ax = plt.subplots(figsize=(7.5, 4.8), dpi=120)
        for i, r in enumerate(radii):
            pts = [s for s in study.settings if s.radius_m == r and not math.isnan(s.energy_mean_J)]
            if not pts:
                continue
            x = [getattr(s, xfield) for s in pts]
            y = [s.energy_mean_J for s in pts]
            err = [s.energy_std_J for s in pts]
            ax.errorbar(x, y, yerr=err, marker="o", ms=4, capsize=3, color=cmap(i / max(len(radii) - 1, 1)), label=f"R = {r:g} m")
            if xfield == "time_mean_s":
                for s in pts:
                    ax.annotate(str(s.nodes_per_mode), (s.time_mean_s, s.energy_mean_J), fontsize=6, xytext=(3, 3), textcoords="offset points")
        g = study.grid_energy_J
        ax.axhline(g, color="k", lw=1, label=f"grid 0.25 m: {g:.0f} J")
        ax.axhspan(g, g * (1 + study.tolerance), color="k", alpha=0.1, label=f"within {100 * study.tolerance:g}%")
        if logx:
            ax.set_xscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("path energy [J] (mean ± std over seeds)")
        ax.set_title(f"{study.experiment}: MM-PRM convergence")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out_dir / name
        write_figure_atomic(fig, path, format="png")
        plt.close(fig)
        paths.append(path)
    return paths
