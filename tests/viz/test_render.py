"""The standalone page rendered by headless Chromium: not blank, path and robot visible, robot animated.

Colours: the path is drawn unlit (MeshBasicMaterial), so its pixels carry
exactly ``scene.PATH_COLOR``; the robot body is lit (Lambert), so its pixels
are ``robot.BODY_COLOR`` scaled by the lighting: recognised by their channel
ratios (yellow: G/R about 0.82, hardly any blue), which no other object has.
"""

from pathlib import Path
from types import SimpleNamespace

import matplotlib.image as mpimg
import numpy as np
import pytest

import mmplan
import mmplan.viz as viz
from mmplan.config import experiment_from_dict
from mmplan.modes import Mode
from mmplan.viz import robot as rb
from mmplan.viz import scene as sc
from mmplan.viz.render import Browser, find_chromium, screenshot_html

from vizfakes import VIZ_WORLD, make_waypoints

# a real headless browser renders every page here: end to end, and slow-marked with the runs
pytestmark = [pytest.mark.skipif(find_chromium() is None, reason="chromium is not installed (apt-get install chromium)"), pytest.mark.slow]


@pytest.fixture(scope="module")
def browser():
    with Browser() as shared:  # one browser renders every page of this module
        yield shared


def _rgb(png: Path) -> np.ndarray:
    img = mpimg.imread(png)
    return np.round(img[..., :3] * 255).astype(int)


def _mask_exact(img: np.ndarray, color: int, tol: int = 6) -> np.ndarray:
    target = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255])
    return np.all(np.abs(img - target) <= tol, axis=-1)


def _mask_body(img: np.ndarray) -> np.ndarray:
    target = np.array([(rb.BODY_COLOR >> 16) & 255, (rb.BODY_COLOR >> 8) & 255, rb.BODY_COLOR & 255], float)
    r, g, b = (img[..., i].astype(float) for i in range(3))
    ratio = target[1] / target[0]
    return (r > 90) & (np.abs(g / np.maximum(r, 1) - ratio) < 0.06) & (b < 0.15 * r)


@pytest.fixture(scope="module")
def planned_page(tmp_path_factory, browser):
    experiment = experiment_from_dict(VIZ_WORLD, "viz_world.yaml")
    result = mmplan.plan(experiment)
    assert result.status == "solved"
    assert {w.mode for w in result.waypoints} == {Mode.WALK, Mode.FLY}
    out = tmp_path_factory.mktemp("page")
    html = viz.view(experiment, result, html_path=out / "scene.html")
    png = browser.screenshot(html, out / "scene.png")
    return experiment, result, png


def test_screenshot_is_not_blank_and_shows_path_and_robot(planned_page):
    experiment, result, png = planned_page
    img = _rgb(png)
    assert img.shape[:2] == (800, 1280)
    packed = (img[..., 0] << 16) | (img[..., 1] << 8) | img[..., 2]
    assert len(np.unique(packed)) > 200 and img.std() > 10  # not a blank page
    walk_px = int(_mask_exact(img, sc.PATH_COLOR[Mode.WALK]).sum())
    fly_px = int(_mask_exact(img, sc.PATH_COLOR[Mode.FLY]).sum())
    body_px = _robot_pixels(img)
    assert walk_px > 300, f"walk path barely visible: {walk_px} px"
    assert fly_px > 40, f"fly path barely visible: {fly_px} px"
    assert body_px > 15, f"robot barely visible: {body_px} px"
    # the colours really are the path's: the walk path spans much of the picture
    ys, xs = np.nonzero(_mask_exact(img, sc.PATH_COLOR[Mode.WALK]))
    assert xs.max() - xs.min() > 200 and ys.max() - ys.min() > 100


def _robot_pixels(img: np.ndarray, radius_px: float = 40.0) -> int:
    """Body-coloured pixels in one compact blob (stray antialiased edges of other objects do not count)."""
    ys, xs = np.nonzero(_mask_body(img))
    if len(xs) == 0:
        return 0
    centre = np.array([np.median(xs), np.median(ys)])
    return int(np.count_nonzero(np.hypot(xs - centre[0], ys - centre[1]) < radius_px))


def _blob_centre(mask: np.ndarray) -> np.ndarray:
    ys, xs = np.nonzero(mask)
    assert len(xs) > 15, "object not visible"
    return np.array([np.median(xs), np.median(ys)])


def _start_marker(img: np.ndarray) -> np.ndarray:
    """Pixels of the (lit) cyan start sphere: no red, green = blue."""
    r, g, b = (img[..., i] for i in range(3))
    return (r < 40) & (g > 80) & (np.abs(g - b) < 12)


def test_animation_moves_the_robot_along_the_path(tmp_path, browser):
    # a page whose whole 16 m walk plays within a second; paused, the robot stands at the start marker
    experiment = experiment_from_dict(VIZ_WORLD, "fast.yaml", overrides=["costs.walk_speed_mps=40"])
    waypoints = make_waypoints((((2.0, 3.0, 0.0), Mode.WALK), ((18.0, 3.0, 0.0), Mode.WALK)))
    result = SimpleNamespace(status="solved", energy_J=1.0, waypoints=waypoints, roadmap=None)
    spec = sc.build_scene(experiment, result)
    assert spec.robot.frames.duration_s < 2.0
    robot, marker = {}, {}
    for autoplay in (False, True):
        html = tmp_path / f"play_{autoplay}.html"
        with viz.MeshcatSession() as session:
            sc.draw_scene(session.vis, spec, autoplay=autoplay)
            html.write_text(session.vis.static_html())
        img = _rgb(browser.screenshot(html, tmp_path / f"play_{autoplay}.png"))
        assert _robot_pixels(img) > 15, "robot not visible"
        robot[autoplay] = _blob_centre(_mask_body(img))
        marker[autoplay] = _blob_centre(_start_marker(img)) if autoplay else None
    # same camera in both pages; the start marker is unhidden once the robot has left it
    assert np.linalg.norm(robot[False] - marker[True]) < 40  # paused at frame 0: standing on the start
    assert np.linalg.norm(robot[True] - marker[True]) > 150  # played: it walked 16 m away (clamped at the end)


def test_screenshot_errors_are_one_line_mmplan_errors(tmp_path, monkeypatch):
    from mmplan.errors import MmplanError
    from mmplan.viz import render

    with pytest.raises(MmplanError, match="no such file"):
        screenshot_html(tmp_path / "missing.html", tmp_path / "x.png")
    page = tmp_path / "blank.html"
    page.write_text("<html><body></body></html>")
    monkeypatch.setattr(render, "find_chromium", lambda: None)
    with pytest.raises(MmplanError, match="no chromium"):
        screenshot_html(page, tmp_path / "x.png")


def test_a_page_that_outlasts_the_timeout_fails_cleanly_and_the_browser_recovers(tmp_path, browser):
    page = tmp_path / "busy.html"
    page.write_text("<html><body style='background:#00ff00'><script>setTimeout(() => { for (;;) {} }, 10)</script></body></html>")
    from mmplan.errors import MmplanError

    with Browser(timeout_s=5.0) as impatient:
        with pytest.raises(MmplanError, match=r"did not finish the screenshot of busy.html within 5 s"):
            impatient.screenshot(page, tmp_path / "busy.png")
        assert not (tmp_path / "busy.png").exists()
        page.write_text("<html><body style='background:#00ff00'></body></html>")
        img = _rgb(impatient.screenshot(page, tmp_path / "green.png", width_px=320, height_px=200))  # a fresh browser
    assert img.shape[:2] == (200, 320)
    assert _mask_exact(img, 0x00FF00).all()
