"""Every file mmplan writes goes through here: whole or not at all, and only where it may.

A reader (or a crash mid-write) never sees half a file: the text goes to a
temporary file in the target's own folder, is fsynced, and is renamed over the
target in one step.  A symlink is followed (the link stays, its target gets
the new content); a device or FIFO (``/dev/null``, ``>(jq .)``) is written
through, never replaced by a regular file.

``check_output_file`` and ``check_output_dir`` let a command refuse a bad
output path (ConfigError naming the option) before it starts minutes of work,
and without creating anything.
"""

from __future__ import annotations

import io
import json
import math
import os
import stat
import tempfile
from pathlib import Path
from typing import Any

from mmplan.config_base import short_repr
from mmplan.errors import ConfigError


def _mode_of_new_file() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _can_create_in(folder: Path) -> str | None:
    """Why a file cannot be created in ``folder`` (None if it can): tried, not guessed from permission bits."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".mmplan-probe.", dir=folder)
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    os.unlink(probe)
    return None


def _text_path(path: Any, option: str) -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise ConfigError(f"{option}: expected a path, got {type(path).__name__} {short_repr(path)}")
    if os.fspath(path) == "":
        raise ConfigError(f"{option} '': the path is empty")
    return Path(path)


def check_output_file(path: Any, option: str) -> Path:
    """The path a command will write one file to, or ConfigError saying why it cannot.

    Allowed: a new file in an existing folder that accepts files; an existing
    regular file that may be written (replaced atomically); a device or FIFO
    (written through); a symlink to any of these.
    """
    target = _text_path(path, option)
    shown = short_repr(str(path))
    real = Path(os.path.realpath(target))
    try:
        info = real.stat()
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise ConfigError(f"{option} {shown}: cannot write there ({exc.strerror})") from None
    if info is not None:
        if stat.S_ISDIR(info.st_mode):
            raise ConfigError(f"{option} {shown}: is a directory, expected a file name")
        if not stat.S_ISREG(info.st_mode):
            return target  # a device or FIFO: written through
        if not os.access(real, os.W_OK):
            raise ConfigError(f"{option} {shown}: the file exists and is not writable")
    folder = real.parent
    if not folder.is_dir():
        raise ConfigError(f"{option} {shown}: no such folder '{folder}' (create it first)")
    why = _can_create_in(folder)
    if why is not None:
        raise ConfigError(f"{option} {shown}: cannot write into '{folder}' ({why})")
    return target


def check_output_dir(path: Any, option: str) -> Path:
    """A folder a command will create (with its parents) and fill, or ConfigError saying why it cannot.

    Nothing is created here: the nearest existing ancestor must be a folder
    that accepts new entries (or the folder itself must exist and accept files).
    """
    target = _text_path(path, option)
    shown = short_repr(str(path))
    probe = Path(os.path.realpath(target))
    while True:
        if probe.exists():
            if not probe.is_dir():
                what = "a file" if probe == Path(os.path.realpath(target)) else f"'{probe}' is a file"
                raise ConfigError(f"{option} {shown}: {what}, expected a folder")
            break
        if probe.parent == probe:
            break
        probe = probe.parent
    why = _can_create_in(probe)
    if why is not None:
        raise ConfigError(f"{option} {shown}: cannot write into '{probe}' ({why})")
    return target


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path.

    A symlink is followed (the link stays); a device or FIFO is written through, never replaced;
    a regular file keeps its permissions (a new one gets the umask's)."""
    target = Path(path)
    real = Path(os.path.realpath(target))
    try:
        info = real.stat()
    except FileNotFoundError:
        info = None
    if info is not None and not stat.S_ISREG(info.st_mode) and not stat.S_ISDIR(info.st_mode):
        with open(real, "wb") as f:  # a device or FIFO: never replace the node
            f.write(data)
        return target
    fd, tmp = tempfile.mkstemp(prefix=f".{real.name}.", suffix=".tmp", dir=real.parent)
    try:
        os.fchmod(fd, stat.S_IMODE(info.st_mode) if info is not None else _mode_of_new_file())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, real)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    try:  # the rename itself survives a power cut once the folder is synced
        dir_fd = os.open(real.parent, os.O_RDONLY)
    except OSError:
        return target
    try:
        os.fsync(dir_fd)
    except OSError:
        pass
    finally:
        os.close(dir_fd)
    return target


def write_figure_atomic(fig: Any, path: str | os.PathLike, **savefig_kwargs: Any) -> Path:
    """Save a matplotlib figure to ``path`` atomically (rendered in memory, then written whole)."""
    buf = io.BytesIO()
    fig.savefig(buf, **savefig_kwargs)
    return write_bytes_atomic(path, buf.getvalue())


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return value.tolist()
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def _finite_or_null(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite_or_null(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite_or_null(v) for v in value]
    return value


def to_json(data: Any) -> str:
    """Indented, strictly valid JSON: numpy values as numbers, NaN and infinities as null ("no value", as an unsolved run's energy)."""
    plain = json.loads(json.dumps(data, default=_json_default))
    return json.dumps(_finite_or_null(plain), indent=2, allow_nan=False) + "\n"


def write_json_atomic(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` as indented, strictly valid JSON (see ``to_json``) atomically."""
    return write_text_atomic(path, to_json(data))

