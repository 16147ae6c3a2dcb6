"""Viewing plans: Meshcat scenes (optional extra ``mmplan[viz]``) and matplotlib figures.

    import mmplan, mmplan.viz
    experiment = mmplan.load_experiment("configs/env_a.yaml")
    result = mmplan.plan(experiment)
    mmplan.viz.view(experiment, result)                       # live: prints the URL, Ctrl-C stops
    mmplan.viz.view(experiment, result, html_path="a.html")   # standalone page, returns its path

    from mmplan.viz import figures
    figures.figure_roadmap(experiment, result, "roadmap.png")           # paper Fig. 4
    figures.figure_node_comparison(prm_nodes, grid_nodes, "nodes.png")  # Fig. 5
    figures.figure_paths([(exp_a, res_a), (exp_b, res_b)], "paths.png") # Fig. 6
    figures.figure_tracking(trajectory, "tracking.png")                 # Fig. 7 A

Modules: :mod:`.scene` (which objects, where, what colour; then the meshcat
calls), :mod:`.robot` (Husky from primitives), :mod:`.playback` (kinematic
playback of a path, or a simulated trajectory), :mod:`.figures`,
:mod:`.render` (headless Chromium screenshots).

Nothing in the core imports this package.  meshcat is imported lazily inside
the functions that need it; without it they raise
:class:`mmplan.errors.MmplanError` with the install hint.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any, Optional

from mmplan.config import Experiment
from mmplan.errors import MmplanError

MESHCAT_MISSING = "meshcat is not installed: pip install 'mmplan[viz]'"

__all__ = ["view", "require_meshcat", "MESHCAT_MISSING", "MeshcatSession"]


def require_meshcat() -> None:
    """Raise MmplanError with the install hint now if meshcat is missing (to fail before long work)."""
    _import_meshcat()


def _import_meshcat() -> Any:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        try:
            import meshcat
            import meshcat.animation  # noqa: F401
            import meshcat.geometry  # noqa: F401
            import meshcat.transformations  # noqa: F401
        except ImportError:
            raise MmplanError(MESHCAT_MISSING) from None
    return meshcat


def _parent_death_signal() -> None:  # runs in the server child before exec (Linux)
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class MeshcatSession:
    """A meshcat server that this process owns and always stops.

    meshcat 0.3.2 starts its server in a new session and only kills it from an
    atexit hook (so a signal leaves it running) and its ``vis.close()`` raises
    AttributeError.  Here the server is started with a parent-death signal,
    stopped from ``close()``, from atexit, and on SIGTERM / SIGHUP (by
    :func:`view`).  The parent-death signal is tied to the creating thread:
    create sessions from a thread that outlives them (normally the main one).
    """

    def __init__(self) -> None:
        meshcat = _import_meshcat()
        env = dict(os.environ)
        env["PYTHONPATH"] = os.path.dirname(os.path.dirname(os.path.abspath(meshcat.__file__)))
        env["PYTHONWARNINGS"] = "ignore::DeprecationWarning"
        self.server_proc: Optional[subprocess.Popen] = subprocess.Popen(
            [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
            preexec_fn=_parent_death_signal if sys.platform.startswith("linux") else None,
        )
        atexit.register(self.close)
        try:
            zmq_url = web_url = None
            deadline = time.monotonic() + 30.0
            while zmq_url is None or web_url is None:
                line = self.server_proc.stdout.readline().decode("utf-8", "replace").strip()
                if not line and self.server_proc.poll() is not None:
                    raise MmplanError(f"the meshcat server exited early (code {self.server_proc.returncode})")
                if time.monotonic() > deadline:
                    raise MmplanError("the meshcat server did not start within 30 s")
                if line.startswith("zmq_url="):
                    zmq_url = line.partition("=")[2]
                elif line.startswith("web_url="):
                    web_url = line.partition("=")[2]
            # meshcat's ViewerWindow(zmq_url) asks the server for the URL we already have and
            # leaks the first of its two sockets: build the window with one socket instead.
            from meshcat.visualizer import ViewerWindow

            window = ViewerWindow.__new__(ViewerWindow)
            window.server_proc, window.zmq_url, window.web_url = None, zmq_url, web_url
            window.connect_zmq()
            self.vis = meshcat.Visualizer(window=window)
            self.web_url: str = web_url
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        proc, self.server_proc = self.server_proc, None
        if proc is None:
            return
        vis = getattr(self, "vis", None)
        if vis is not None:
            with contextlib.suppress(Exception):
                vis.window.zmq_socket.close(linger=0)
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()
        with contextlib.suppress(Exception):
            atexit.unregister(self.close)

    def __enter__(self) -> "MeshcatSession":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _raise_exit(signum: int, _frame: Any) -> None:
    raise SystemExit(128 + signum)


def view(
    experiment: Experiment,
    result: Any,
    *,
    html_path: Optional[str | os.PathLike] = None,
    trajectory: Any = None,
    show_edges: bool = False,
) -> str | None:
    """Show the world, roadmap, planned path and animated robot in Meshcat.

    With ``html_path`` the scene (animation included) is written as a
    standalone page that opens offline, and its path is returned.  Without it
    a meshcat server is started, its URL printed, and the call blocks until
    Ctrl-C; the server is stopped on the way out (also on SIGTERM / SIGHUP).
    ``trajectory`` (a simulated record: ``mmplan.sim.tracking.TrajectoryRecord``,
    a mapping of its arrays, or the path of its ``trajectory.npz``) is
    animated instead of the kinematic playback of the path.
    """
    from mmplan.fileio import write_text_atomic
    from mmplan.viz.playback import load_trajectory
    from mmplan.viz.scene import build_scene, draw_scene, standalone_page

    if isinstance(trajectory, (str, os.PathLike)):
        trajectory = load_trajectory(trajectory)
    spec = build_scene(experiment, result, trajectory=trajectory, show_edges=show_edges)
    for note in spec.notes:
        print(f"mmplan view: {note}", file=sys.stderr)
    if html_path is not None:
        out = Path(html_path)
        with MeshcatSession() as session:
            draw_scene(session.vis, spec, autoplay=True)
            html = standalone_page(session.vis.static_html(), spec)
        try:
            write_text_atomic(out, html)
        except OSError as exc:
            raise MmplanError(f"{out}: cannot write ({exc.strerror})") from None
        return str(out)

    import threading

    in_main = threading.current_thread() is threading.main_thread()  # signal handlers only install there
    previous = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)} if in_main else {}
    with MeshcatSession() as session:
        try:
            for s in previous:
                signal.signal(s, _raise_exit)
            draw_scene(session.vis, spec, autoplay=True)
            print(f"Meshcat: open {session.web_url}  (animation controls: Open Controls > Animations; Ctrl-C to stop)", flush=True)
            while True:
                time.sleep(0.5)
        except KeyboardInterrupt:
            pass
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
    return None
