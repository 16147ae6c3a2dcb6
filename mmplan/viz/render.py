"""Screenshot static pages with headless Chromium (used by tests and for documentation images).

One browser process renders page after page: :class:`Browser` drives it over
the DevTools protocol on a pipe (``--remote-debugging-pipe``: no port, no
websocket library).  Each page gets a fresh tab whose clock is Chromium's
virtual time: paused while the page loads, then run for a fixed budget; once
Chromium itself reports the budget spent, the page's own clock is stopped
there and the screenshot taken.  So a loaded machine makes a render slower,
not different (the same pixels), and the only timeout is one generous
deadline per page.

``chromium --screenshot --virtual-time-budget`` is not used: on a page that
animates (Meshcat with autoplay) it never finished about one run in four on
this 2-core machine, because its capture waits for a frame at the paused
clock (see :meth:`Browser._capture`).
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any, Optional

from mmplan.errors import MmplanError

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
DEFAULT_TIMEOUT_S = 180.0
DEFAULT_BUDGET_MS = 2500

# The DevTools pipe: Chromium reads commands on fd 3 and writes replies on fd 4.
_CHILD_READ_FD = 3
_CHILD_WRITE_FD = 4

_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",  # WebGL in software: Meshcat needs it
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--remote-debugging-pipe",
)

# Run before the page's own scripts: a switch that stops the page's clock (performance.now,
# Date.now and the animation-frame timestamps) at its current reading.
_CLOCK_FREEZE_JS = """
(() => {
  const request = window.requestAnimationFrame.bind(window);
  let frozen = null;
  window.__mmplanFreezeClock = () => {
    frozen = performance.now();
    const wall = Date.now();
    performance.now = () => frozen;
    Date.now = () => wall;
  };
  window.requestAnimationFrame = (callback) => request((t) => callback(frozen === null ? t : frozen));
})();
"""
_FREEZE_CLOCK_JS = "window.__mmplanFreezeClock()"
_TWO_FRAMES_JS = "new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)))"


def find_chromium() -> Optional[str]:
    """Path of a Chromium-family browser on PATH, or None."""
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


class _Deadline:
    def __init__(self, seconds: float):
        self._end = time.monotonic() + seconds

    def left_s(self) -> float:
        return self._end - time.monotonic()


class _Timeout(Exception):
    pass


class Browser:
    """One headless Chromium that screenshots many pages; started on first use, restarted after a failure.

    Use as a context manager (or call :meth:`close`): closing kills the
    browser's whole process group and removes its temporary profile.
    """

    def __init__(self, executable: Optional[str] = None, *, timeout_s: float = DEFAULT_TIMEOUT_S):
        if timeout_s <= 0:
            raise MmplanError(f"timeout_s: must be > 0, got {timeout_s}")
        self.executable = executable
        self.timeout_s = timeout_s
        self._proc: Optional[subprocess.Popen] = None
        self._to_browser = -1
        self._from_browser = -1
        self._profile: Optional[str] = None
        self._stderr: Any = None
        self._buffer = b""
        self._next_id = 0
        self._events: list[dict] = []

    def __enter__(self) -> "Browser":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def screenshot(
        self,
        html_path: str | os.PathLike,
        png_path: str | os.PathLike,
        *,
        width_px: int = 1280,
        height_px: int = 800,
        virtual_time_budget_ms: int = DEFAULT_BUDGET_MS,
    ) -> Path:
        """Render ``html_path`` (file://, offline) for ``virtual_time_budget_ms`` of page time; write a PNG; return its path."""
        html = Path(html_path).resolve()
        if not html.is_file():
            raise MmplanError(f"{html}: no such file")
        png = Path(png_path).resolve()
        if png.exists():
            png.unlink()
        deadline = _Deadline(self.timeout_s)
        try:
            data = self._render(html, width_px, height_px, virtual_time_budget_ms, deadline)
        except _Timeout:
            self.close()  # its state is unknown: the next page gets a fresh browser
            raise MmplanError(f"chromium did not finish the screenshot of {html.name} within {self.timeout_s:.0f} s") from None
        except MmplanError:
            self.close()
            raise
        tmp = png.with_name(png.name + ".part")
        tmp.write_bytes(data)
        os.replace(tmp, png)
        return png

    def close(self) -> None:
        """Stop the browser (idempotent)."""
        proc, self._proc = self._proc, None
        if proc is not None:
            try:  # the browser and its helpers share its process group
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            proc.wait()
        for fd in (self._to_browser, self._from_browser):
            if fd >= 0:
                os.close(fd)
        self._to_browser = self._from_browser = -1
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None
        if self._profile is not None:
            shutil.rmtree(self._profile, ignore_errors=True)
            self._profile = None
        self._buffer, self._events = b"", []

    # -- one page --------------------------------------------------------------------------

    def _render(self, html: Path, width_px: int, height_px: int, budget_ms: int, deadline: _Deadline) -> bytes:
        self._ensure_started()
        target = self._call("Target.createTarget", {"url": "about:blank"}, deadline)["targetId"]
        try:
            session = self._call("Target.attachToTarget", {"targetId": target, "flatten": True}, deadline)["sessionId"]
            metrics = {"width": width_px, "height": height_px, "deviceScaleFactor": 1, "mobile": False}
            self._call("Emulation.setDeviceMetricsOverride", metrics, deadline, session)
            self._call("Page.enable", {}, deadline, session)
            self._call("Page.addScriptToEvaluateOnNewDocument", {"source": _CLOCK_FREEZE_JS}, deadline, session)
            self._call("Emulation.setVirtualTimePolicy", {"policy": "pause"}, deadline, session)
            nav = self._call("Page.navigate", {"url": html.as_uri()}, deadline, session)
            if nav.get("errorText"):
                raise MmplanError(f"chromium could not open {html}: {nav['errorText']}")
            budget = {"policy": "pauseIfNetworkFetchesPending", "budget": budget_ms}
            self._call("Emulation.setVirtualTimePolicy", budget, deadline, session)
            self._wait_event("Emulation.virtualTimeBudgetExpired", session, deadline)
            shot = self._capture(session, deadline)
        finally:
            if self._proc is not None and self._proc.poll() is None:
                self._send("Target.closeTarget", {"targetId": target})  # its reply is read (and dropped) with the next call's
        self._events = []
        return base64.b64decode(shot["data"])

    def _capture(self, session: str, deadline: _Deadline) -> dict:
        """Page.captureScreenshot of the page as it is at the end of the budget.

        At the paused clock no new frame is guaranteed (animation frames are
        paced in real time while virtual time skips ahead, and a capture
        waits for a fresh frame: it hung about one run in four on an
        animating page).  With virtual time running, an animation would race
        ahead by seconds.  So the page's own clock is stopped at the budget
        (the switch installed before its scripts ran), then virtual time
        runs: frames flow, every one drawn at the budget, and two of them
        have been drawn before the capture.
        """
        self._call("Runtime.evaluate", {"expression": _FREEZE_CLOCK_JS}, deadline, session)
        self._call("Emulation.setVirtualTimePolicy", {"policy": "advance"}, deadline, session)
        self._call("Runtime.evaluate", {"expression": _TWO_FRAMES_JS, "awaitPromise": True}, deadline, session)
        return self._call("Page.captureScreenshot", {"format": "png"}, deadline, session)

    # -- the DevTools pipe -----------------------------------------------------------------

    def _ensure_started(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            return
        self.close()
        browser = self.executable or find_chromium()
        if browser is None:
            raise MmplanError("no chromium found on PATH: apt-get install chromium")
        self._profile = tempfile.mkdtemp(prefix="mmplan-chromium-")
        self._stderr = tempfile.TemporaryFile()
        child_read, to_browser = os.pipe()
        from_browser, child_write = os.pipe()

        def pipe_fds() -> None:  # in the child: move the pipe ends to fds 3 and 4 (via fds above them, so none is clobbered)
            r = fcntl.fcntl(child_read, fcntl.F_DUPFD, 10)
            w = fcntl.fcntl(child_write, fcntl.F_DUPFD, 10)
            os.dup2(r, _CHILD_READ_FD)
            os.dup2(w, _CHILD_WRITE_FD)

        args = [browser, *_FLAGS, f"--user-data-dir={self._profile}", "about:blank"]
        try:
            self._proc = subprocess.Popen(
                args,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=self._stderr,
                preexec_fn=pipe_fds,
                pass_fds=(_CHILD_READ_FD, _CHILD_WRITE_FD),
                start_new_session=True,
            )
        except OSError as exc:
            os.close(to_browser)
            os.close(from_browser)
            raise MmplanError(f"cannot start {browser}: {exc.strerror}") from None
        finally:
            os.close(child_read)
            os.close(child_write)
        self._to_browser, self._from_browser = to_browser, from_browser

    def _send(self, method: str, params: dict, session: Optional[str] = None) -> int:
        self._next_id += 1
        message: dict[str, Any] = {"id": self._next_id, "method": method, "params": params}
        if session is not None:
            message["sessionId"] = session
        data = json.dumps(message).encode() + b"\0"
        try:
            while data:
                data = data[os.write(self._to_browser, data) :]
        except BrokenPipeError:
            raise MmplanError(f"chromium exited: {self._stderr_tail()}") from None
        return self._next_id

    def _call(self, method: str, params: dict, deadline: _Deadline, session: Optional[str] = None) -> dict:
        wanted = self._send(method, params, session)
        while True:
            message = self._read(deadline)
            if message.get("id") == wanted:
                if "error" in message:
                    raise MmplanError(f"chromium: {method}: {message['error'].get('message', message['error'])}")
                return message.get("result", {})
            if "method" in message:
                self._events.append(message)

    def _wait_event(self, method: str, session: str, deadline: _Deadline) -> dict:
        def matches(message: dict) -> bool:
            return message.get("method") == method and message.get("sessionId") == session

        for i, message in enumerate(self._events):
            if matches(message):
                return self._events.pop(i)
        while True:
            message = self._read(deadline)
            if matches(message):
                return message
            if "method" in message:
                self._events.append(message)

    def _read(self, deadline: _Deadline) -> dict:
        while b"\0" not in self._buffer:
            left_s = deadline.left_s()
            if left_s <= 0:
                raise _Timeout
            ready, _, _ = select.select([self._from_browser], [], [], left_s)
            if not ready:
                continue
            chunk = os.read(self._from_browser, 1 << 20)
            if not chunk:
                raise MmplanError(f"chromium exited: {self._stderr_tail()}")
            self._buffer += chunk
        raw, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(raw)

    def _stderr_tail(self) -> str:
        if self._stderr is None:
            return "no output"
        self._stderr.seek(0)
        lines = self._stderr.read().decode("utf-8", "replace").strip().splitlines()
        return lines[-1] if lines else "no output"


def screenshot_html(
    html_path: str | os.PathLike,
    png_path: str | os.PathLike,
    *,
    width_px: int = 1280,
    height_px: int = 800,
    virtual_time_budget_ms: int = DEFAULT_BUDGET_MS,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    browser: Optional[Browser] = None,
) -> Path:
    """Render ``html_path`` headless and write a PNG screenshot; returns its path.

    Pass a :class:`Browser` to reuse one across many pages; without one a
    browser is started for this page and stopped after it.
    """
    if browser is not None:
        return browser.screenshot(html_path, png_path, width_px=width_px, height_px=height_px, virtual_time_budget_ms=virtual_time_budget_ms)
    html = Path(html_path).resolve()
    if not html.is_file():
        raise MmplanError(f"{html}: no such file")
    with Browser(timeout_s=timeout_s) as own:
        return own.screenshot(html, png_path, width_px=width_px, height_px=height_px, virtual_time_budget_ms=virtual_time_budget_ms)
