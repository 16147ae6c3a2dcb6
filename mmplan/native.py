"""Compiled helpers: the cache directory of built libraries, and hand-written C built with gcc once.

The ROM's generated C (``sim/rom_codegen.py``) and the path pricer's hand-written C
(``costs/path_price.c``) are cached under ``$MMPLAN_CACHE_DIR`` (default ``~/.cache/mmplan``).
A library is keyed by a hash of its source and flags, lands atomically (concurrent builders
never see a half-written file) and replaces the builds of older sources.  Without gcc a caller
gets None and uses its Python equivalent (with a warning).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import subprocess
import sys
import tempfile
import threading
import warnings
from pathlib import Path
from typing import Optional, Sequence

_LOCK = threading.Lock()


def cache_dir() -> Path:
    """Directory of compiled libraries (``$MMPLAN_CACHE_DIR`` or ``~/.cache/mmplan``)."""
    env = os.environ.get("MMPLAN_CACHE_DIR")
    if env:
        return Path(env)
    home = Path.home() / ".cache" / "mmplan"
    try:
        home.mkdir(parents=True, exist_ok=True)
        if os.access(home, os.W_OK):
            return home
    except OSError:
        pass
    return Path(tempfile.gettempdir()) / "mmplan-cache"


def remove_stale(so_path: Path) -> None:
    """Remove the builds beside ``so_path`` that share its name up to the key (older sources)."""
    prefix = so_path.name.rsplit("_", 1)[0] + "_"
    for old in so_path.parent.glob(prefix + "*.so"):
        if old != so_path:
            try:
                old.unlink()
            except OSError:
                pass


def compiled_library(source: Path, stem: str, flags: Sequence[str]) -> Optional[ctypes.CDLL]:
    """The shared library of the C file ``source`` built with ``gcc flags``, from the cache or built
    now; None (with a warning) when gcc cannot build it."""
    # a cache shared between machines (a network home) must not hand one architecture another's build
    key = hashlib.sha256(source.read_bytes() + f"|{' '.join(flags)}|{sys.platform}|{platform.machine()}".encode()).hexdigest()[:16]
    so_path = cache_dir() / f"{stem}_{key}.so"
    with _LOCK:
        if not so_path.exists():
            err = _build(source, so_path, flags)
            if err:
                warnings.warn(f"mmplan: compiling {source.name} failed ({err}); using the Python equivalent (slower, same results)")
                return None
        try:
            return ctypes.CDLL(str(so_path))
        except OSError as exc:
            warnings.warn(f"mmplan: loading {so_path} failed ({exc}); using the Python equivalent (slower, same results)")
            return None


def _build(source: Path, so_path: Path, flags: Sequence[str]) -> str:
    """Build ``source`` into ``so_path``; the error, or '' on success."""
    try:
        so_path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=so_path.parent) as tmp:
            out = Path(tmp) / "lib.so"
            cmd = ["gcc", *flags, "-fPIC", "-shared", str(source), "-o", str(out), "-lm"]
            job = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=300)
            if job.returncode != 0:
                return job.stderr.decode(errors="replace")[-300:]
            os.replace(out, so_path)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return str(exc)
    remove_stale(so_path)
    return ""
