"""Figures and the viewer page carry a key for everything they colour."""

from types import SimpleNamespace

import matplotlib.colors as mcolors
import numpy as np
import pytest

from mmplan.config import experiment_from_dict
from mmplan.modes import Mode
from tests.conftest import MINIMAL


def _legend_texts(fig) -> list[str]:
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return [t.get_text() for lg in legends for t in lg.get_texts()]


def _legend_colors(fig) -> dict[str, tuple]:
    out = {}
    for lg in list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]:
        for handle, text in zip(lg.legend_handles, lg.get_texts()):
            if hasattr(handle, "get_facecolor"):
                out[text.get_text()] = mcolors.to_rgb(handle.get_facecolor())
    return out


@pytest.fixture
def result():
    wp = [
        SimpleNamespace(position=np.array(p, float), yaw=0.0, mode=m)
        for p, m in (([2, 2, 0], Mode.WALK), ([9, 9, 0], Mode.WALK), ([12, 12, 3], Mode.FLY), ([17, 17, 2], Mode.WALK))
    ]
    roadmap = SimpleNamespace(positions=np.array([[2, 2, 0], [12, 12, 3]], float), modes=np.array([0, 1]), edges=np.array([[0, 1]]))
    return SimpleNamespace(status="solved", energy_J=1234.0, waypoints=wp, roadmap=roadmap)


def test_paper_figures_key_obstacles_and_platforms_and_the_shading(monkeypatch, result, tmp_path):
    from mmplan.viz import figures

    saved = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: saved.append(fig) or path)
    e = experiment_from_dict(MINIMAL, "m.yaml")
    figures.figure_roadmap(e, result, tmp_path / "a.png")
    figures.figure_paths([(e, result)], tmp_path / "b.png")
    t = np.linspace(0, 10, 50)
    traj = {"t_s": t, "x": np.zeros((50, 12)), "mode": np.where(t > 5, "fly", "walk")}
    figures.figure_tracking(traj, tmp_path / "c.png", experiment=e, result=result)
    for fig in saved:
        texts = _legend_texts(fig)
        assert "obstacle" in texts and "walkable platform" in texts, texts
    colors = _legend_colors(saved[0])
    assert colors["obstacle"] != colors["walkable platform"]
    assert "shaded: flying" in _legend_texts(saved[2])


def test_tracking_report_keys_phases_and_the_zero_line(monkeypatch, tmp_path):
    import matplotlib.pyplot as plt

    from mmplan.sim import report
    from mmplan.sim.state_machine import SimWaypoint

    closed = []
    monkeypatch.setattr(plt, "close", lambda fig=None: closed.append(fig))
    n = 120
    t = np.linspace(0, 12, n)
    phase = np.repeat(np.arange(6), n // 6)
    base = np.stack([t, t, np.zeros(n)], axis=1)
    record = SimpleNamespace(t_s=t, base_W=base, phase=phase, x=np.zeros((n, 12)), cone_margin_N=np.ones((n, 4)), energy_J=t)
    wps = [SimWaypoint(np.zeros(3), 0.0, Mode.WALK), SimWaypoint(np.ones(3), 0.0, Mode.FLY)]
    boxes = (np.array([[5, 2, 0.5], [8, 7, 0.25]]), np.array([[0.5, 1, 0.5], [1, 1, 0.25]]), np.array([False, True]))
    report.make_figures(record, wps, boxes, tmp_path, 10.0, power_model="mechanical")
    trajectory, states, friction = closed[:3]
    texts = _legend_texts(trajectory)
    assert {"simulated: walk", "simulated: to_air", "simulated: fly", "plan", "obstacle (edges)", "walkable platform (edges)"} <= set(texts)
    keys = _legend_colors(states)
    assert {"walk", "to_air", "fly", "land", "to_ground"} <= set(keys) and keys["to_air"] != keys["to_ground"]
    legend = states.legends[0]
    assert legend.get_window_extent().y0 > states.axes[0].get_window_extent().y1  # above the plots, clear of the time label
    assert "0 N: pyramid boundary (below: violated)" in _legend_texts(friction) and "walk" in _legend_texts(friction)


def test_viewer_page_has_a_title_and_a_key(result):
    from mmplan.viz.scene import build_scene, standalone_page

    e = experiment_from_dict(MINIMAL, "m.yaml")
    spec = build_scene(e, result)
    labels = [label for label, _ in spec.legend()]
    for label in ("obstacle", "walkable platform", "path: walk", "path: fly", "walk nodes", "fly nodes", "start", "goal", "robot"):
        assert label in labels
    html = "<html><head> <meta charset=utf-8> <title>MeshCat</title> </head><body><script>x</script></body></html>"
    page = standalone_page(html, spec)
    assert "<title>mmplan: m, 1234 J path</title>" in page and "MeshCat</title>" not in page
    assert page.index('id="mmplan-legend"') > page.index("<script>") and page.rstrip().endswith("</body></html>")
    assert "http" not in page
