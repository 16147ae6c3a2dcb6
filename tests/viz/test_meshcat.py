"""Meshcat: lazy optional import, the standalone page's contents, and the live server's lifecycle."""

import base64
import re
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import mmplan.viz as viz
from mmplan.errors import MmplanError

HERE = Path(__file__).resolve().parent


def _commands(html: str) -> list[dict]:
    import umsgpack

    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)', html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_missing_meshcat_raises_the_install_hint(monkeypatch, tmp_path, viz_experiment, fake_result):
    monkeypatch.setitem(sys.modules, "meshcat", None)  # import meshcat -> ImportError
    with pytest.raises(MmplanError, match=r"meshcat is not installed: pip install 'mmplan\[viz\]'"):
        viz.view(viz_experiment, fake_result, html_path=tmp_path / "x.html")
    assert not (tmp_path / "x.html").exists()
    with pytest.raises(MmplanError, match="pip install 'mmplan\\[viz\\]'"):
        viz.require_meshcat()


def test_core_never_imports_viz_or_meshcat():
    code = "import sys, mmplan, mmplan.planner, mmplan.cli; bad = [m for m in ('mmplan.viz', 'meshcat') if m in sys.modules]; print(bad); sys.exit(bool(bad))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr


def test_static_page_is_standalone_and_holds_the_whole_scene(tmp_path, viz_experiment, fake_result):
    out = viz.view(viz_experiment, fake_result, html_path=tmp_path / "scene.html", show_edges=True)
    assert out == str(tmp_path / "scene.html")
    html = Path(out).read_text()
    assert "MeshCat.Viewer" in html and len(html) > 500_000  # viewer JS inlined
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html), "page loads something from the network"
    cmds = _commands(html)
    objects = {c["path"] for c in cmds if c["type"] == "set_object"}
    for i, box in enumerate(viz_experiment.world.boxes):
        kind = "platform" if box.walkable else "obstacle"
        assert f"/meshcat/mmplan/world/{kind}_{i:03d}" in objects
    for name in ("roadmap/walk_nodes", "roadmap/fly_nodes", "roadmap/edges", "path/segment_000", "robot/base/body", "robot/legs/FL/prop"):
        assert f"/meshcat/mmplan/{name}" in objects
    # world boxes are placed at their centres (the /mmplan root shifts the world centre to the origin)
    transforms = {c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in cmds if c["type"] == "set_transform"}
    np.testing.assert_allclose(transforms["/meshcat/mmplan/world/obstacle_000"][:3, 3], viz_experiment.world.boxes[0].center)
    from mmplan.viz.scene import build_scene

    spec = build_scene(viz_experiment, fake_result, show_edges=True)
    np.testing.assert_allclose(transforms["/meshcat/mmplan"][:3, 3], -spec.camera.target_W)
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    assert "/meshcat/mmplan/robot/base" in clips and "/meshcat/mmplan/robot/legs/HR/shank" in clips
    positions = [t for t in clips["/meshcat/mmplan/robot/base"]["tracks"] if t["name"] == ".position"][0]["keys"]
    np.testing.assert_allclose(positions[0]["value"][:2], viz_experiment.start.position[:2], atol=1e-9)
    np.testing.assert_allclose(positions[-1]["value"][:2], viz_experiment.goal.position[:2], atol=1e-9)
    cams = [c for c in cmds if c["type"] == "set_property" and c["path"] == "/Cameras/default/rotated/<object>"]
    assert cams and cams[0]["property"] == "position"


def test_session_close_stops_its_server():
    session = viz.MeshcatSession()
    proc = session.server_proc
    assert proc.poll() is None
    url = session.web_url
    assert urllib.request.urlopen(url, timeout=5).status == 200
    session.close()
    assert proc.poll() is not None
    session.close()  # idempotent
    with pytest.raises(OSError):
        urllib.request.urlopen(url, timeout=2)


LIVE = """
import signal, sys
# Ctrl-C as in a terminal, even when the test run was started with SIGINT ignored (a background job)
signal.signal(signal.SIGINT, signal.default_int_handler)
sys.path.insert(0, {here!r})
from mmplan.config import experiment_from_dict
from vizfakes import FAKE_PATH, VIZ_WORLD, make_result
import mmplan.viz
mmplan.viz.view(experiment_from_dict(VIZ_WORLD, "live.yaml"), make_result(path=FAKE_PATH[:2]))  # a short scene: quick to draw
print("view returned", flush=True)
"""


def _start_live():
    proc = subprocess.Popen(
        [sys.executable, "-c", LIVE.format(here=str(HERE))],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        m = re.search(r"open (http://\S+)", line)
        if m:
            return proc, m.group(1)
        if not line and proc.poll() is not None:
            break
    proc.kill()
    _, err = proc.communicate()
    raise AssertionError("live view printed no URL: " + err)


def _server_gone(url, within_s=60.0):
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            urllib.request.urlopen(url, timeout=1)
        except OSError:
            return True
        time.sleep(0.2)
    return False


def test_live_view_serves_until_stopped_then_its_server_is_gone():
    signals = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)  # Ctrl-C, kill, kill -9
    procs = [_start_live() for _ in signals]  # the three viewers run side by side
    try:
        for (proc, url), sig in zip(procs, signals):
            assert urllib.request.urlopen(url, timeout=5).status == 200
            proc.send_signal(sig)
        for (proc, url), sig in zip(procs, signals):
            proc.wait(timeout=120)  # generous: shutting the server down is slow on a loaded machine
            if sig == signal.SIGINT:
                assert proc.returncode == 0 and "view returned" in proc.stdout.read()
            assert _server_gone(url), f"meshcat server still serving {url} after {sig.name}"
    finally:
        for proc, _ in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            proc.stdout.close()
            proc.stderr.close()
