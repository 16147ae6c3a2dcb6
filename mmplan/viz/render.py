"""Screenshot a static page with headless Chromium (used by tests and for documentation images)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path
from typing import Optional

from mmplan.errors import MmplanError

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_chromium() -> Optional[str]:
    """Path of a Chromium-family browser on PATH, or None."""
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshot_html(
    html_path: str | os.PathLike,
    png_path: str | os.PathLike,
    *,
    width_px: int = 1280,
    height_px: int = 800,
    virtual_time_budget_ms: int = 2500,
    timeout_s: float = 60.0,
    attempts: int = 2,
) -> Path:
    """Render ``html_path`` (file://, offline) headless and write a PNG screenshot; returns its path.

    Headless Chromium occasionally never finishes a ``--virtual-time-budget``
    run on a loaded machine: each attempt is killed after ``timeout_s`` and
    retried, up to ``attempts`` runs.
    """
    browser = find_chromium()
    if browser is None:
        raise MmplanError("no chromium found on PATH: apt-get install chromium")
    html = Path(html_path).resolve()
    if not html.is_file():
        raise MmplanError(f"{html}: no such file")
    png = Path(png_path).resolve()
    if png.exists():
        png.unlink()
    for attempt in range(1, attempts + 1):
        try:
            code, err = _run_chromium(browser, html, png, width_px, height_px, virtual_time_budget_ms, timeout_s)
            break
        except subprocess.TimeoutExpired:
            if attempt == attempts:
                raise MmplanError(f"chromium did not finish the screenshot within {timeout_s:.0f} s ({attempts} attempts)") from None
    if not png.is_file() or png.stat().st_size == 0:
        tail = err.decode("utf-8", "replace").strip().splitlines()[-1:] or ["no output"]
        raise MmplanError(f"chromium wrote no screenshot (exit {code}): {tail[0]}")
    return png


def _run_chromium(browser: str, html: Path, png: Path, width_px: int, height_px: int, budget_ms: int, timeout_s: float) -> tuple[int, bytes]:
    """One headless screenshot run: (exit code, stderr).  Kills the browser's process group after it, and on timeout (re-raised)."""
    with tempfile.TemporaryDirectory(prefix="mmplan-chromium-") as profile:
        args = [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-unsafe-swiftshader",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            f"--user-data-dir={profile}",
            f"--window-size={width_px},{height_px}",
            f"--virtual-time-budget={budget_ms}",
            f"--screenshot={png}",
            html.as_uri(),
        ]
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
        try:
            _, err = proc.communicate(timeout=timeout_s)
        finally:
            try:  # the browser and its helpers share its process group
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            proc.wait()
            if proc.stderr is not None:
                proc.stderr.close()
    return proc.returncode, err or b""
