"""Code generation and the cache of compiled libraries (the ROM's and the controllers').

Every function is generated as C, compiled with gcc once and cached under
``$MMPLAN_CACHE_DIR`` (default ``~/.cache/mmplan``), keyed by a hash of the
source code that built it, the CasADi version, the compiler flags and the
number of surfaces; the model parameters are a run-time input, so one library
serves every configuration.  With ``MMPLAN_ROM_NO_COMPILE=1`` or without gcc
the same functions run in CasADi's virtual machine (slower, same results).
``Buffered`` calls a function through preallocated numpy buffers.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import subprocess
import sys
import tempfile
import threading
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from mmplan.errors import ModelError
from mmplan.native import cache_dir, remove_stale
from mmplan.sim import power_model, rom_model
from mmplan.sim.rom_model import ADV_CHUNKS, SEQ_LEN, TROT_CTRL_STEPS, TROT_SEQ, build_symbolic
from mmplan.sim.rom_params import BIG, LEG_SIDE, N_BASE_PARAMS, E, P, U, X, friction_base, layout, n_params



_LIB_LOCK = threading.Lock()
_LIBS: dict[tuple[int, str, str, bool], dict] = {}


def source_key(n_surf: int, integrator: str, contact: str) -> str:
    import casadi as ca

    import inspect

    from mmplan.sim import gait

    h = hashlib.sha256()
    for fn in (gait.trot_controller_sx, friction_base, n_params):
        h.update(inspect.getsource(fn).encode())
    h.update(inspect.getsource(rom_model).encode())  # the whole model
    h.update(inspect.getsource(power_model).encode())  # the power outputs are built from it
    layouts = [layout(c) for c in (P, X, U, E)]
    h.update(repr((layouts, N_BASE_PARAMS, gait.N_GAIT_PARAMS, ADV_CHUNKS, SEQ_LEN, TROT_CTRL_STEPS, TROT_SEQ, LEG_SIDE, gait.TROT_OFFSETS, BIG)).encode())
    h.update(repr(_FUNCTION_NAMES).encode())
    h.update(f"{ca.__version__}|{n_surf}|{integrator}|{contact}|{sys.platform}|{' '.join(cflags())}".encode())
    return h.hexdigest()[:16]


_FUNCTION_NAMES = ["rom_f", "rom_mh", "rom_out", "rom_W", "rom_step", "rom_seq", "rom_trot_u"] + [f"rom_trot_seq{n}" for n in TROT_CTRL_STEPS] + [f"rom_adv{n}" for n in ADV_CHUNKS]


def cflags() -> list[str]:
    """Compiler flags (``$MMPLAN_ROM_CFLAGS``, default ``-O2``; no -ffast-math: NaN checks must work)."""
    return os.environ.get("MMPLAN_ROM_CFLAGS", "-O2").split()


@dataclass(frozen=True)
class CompileUnit:
    """Functions to generate as one C file and compile into one shared library."""

    fns: dict
    names: tuple[str, ...]
    so_path: Path
    flags: tuple[str, ...]


def compile_units(units: Sequence[CompileUnit]) -> list[bool]:
    """Generate every unit's C and compile the units concurrently (one gcc each: the machine's
    cores share the first build); each library lands atomically at its ``so_path`` and stale
    builds sharing its prefix are removed.  False for a unit gcc could not build (with a warning)."""
    import casadi as ca

    ok = []
    with contextlib.ExitStack() as stack:
        jobs = []
        for unit in units:
            unit.so_path.parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(dir=unit.so_path.parent)))
            cg = ca.CodeGenerator("gen.c", {"with_header": False})
            for key in unit.names:
                cg.add(unit.fns[key])
            cg.generate(str(tmp) + os.sep)
            cmd = ["gcc", *unit.flags, "-fPIC", "-shared", str(tmp / "gen.c"), "-o", str(tmp / "gen.so"), "-lm"]
            try:
                jobs.append((unit, tmp, subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)))
            except OSError as exc:
                jobs.append((unit, tmp, exc))
        for unit, tmp, job in jobs:
            if isinstance(job, OSError):
                err = str(job)
            else:
                try:
                    _, stderr = job.communicate(timeout=900)
                    err = "" if job.returncode == 0 else stderr.decode(errors="replace")[-300:]
                except subprocess.TimeoutExpired:
                    job.kill()
                    err = "gcc timed out"
            if err:
                warnings.warn(f"mmplan: compiling generated C failed ({err}); using the CasADi VM (slower)")
                ok.append(False)
                continue
            os.replace(tmp / "gen.so", unit.so_path)  # atomic: concurrent builders never see a half-written file
            remove_stale(unit.so_path)  # builds of older sources
            ok.append(True)
    return ok


def library_path(n_surf: int, integrator: str, contact: str) -> Path:
    return cache_dir() / f"rom_{integrator}_{contact}_s{n_surf}_{source_key(n_surf, integrator, contact)}.so"


def pending_unit(n_surf: int, integrator: str, contact: str) -> Optional[CompileUnit]:
    """The model library's compile unit if it still has to be built (so another build can run it alongside)."""
    if os.environ.get("MMPLAN_ROM_NO_COMPILE") == "1" or (n_surf, integrator, contact, False) in _LIBS:
        return None
    so_path = library_path(n_surf, integrator, contact)
    if so_path.exists():
        return None
    return CompileUnit(build_symbolic(n_surf, integrator, contact), tuple(_FUNCTION_NAMES), so_path, tuple(cflags()))


def model_functions(n_surf: int, integrator: str, contact: str) -> dict:
    """Compiled (cached) CasADi functions of the model; built and compiled on first use.

    ``MMPLAN_ROM_NO_COMPILE=1`` gives the uncompiled SX functions (CasADi VM).
    """
    import casadi as ca

    use_vm = os.environ.get("MMPLAN_ROM_NO_COMPILE") == "1"
    key = (n_surf, integrator, contact, use_vm)
    with _LIB_LOCK:
        if key in _LIBS:
            return _LIBS[key]
        fns: Optional[dict] = None
        if use_vm:
            fns = build_symbolic(n_surf, integrator, contact)
        else:
            so_path = library_path(n_surf, integrator, contact)
            if not so_path.exists():
                sym = build_symbolic(n_surf, integrator, contact)
                if not compile_units([CompileUnit(sym, tuple(_FUNCTION_NAMES), so_path, tuple(cflags()))])[0]:
                    fns = sym
            if fns is None:
                fns = {k: ca.external(k, str(so_path)) for k in _FUNCTION_NAMES}
        _LIBS[key] = fns
        return fns


def symbolic_functions(n_surf: int = 2, integrator: str = "ros2", contact: str = "regularised") -> dict:
    """The uncompiled SX functions (for tests: Jacobians, comparison with the compiled code)."""
    return build_symbolic(n_surf, integrator, contact)


class Buffered:
    """A CasADi function called through ``buffer()`` with preallocated numpy arrays.

    Buffers must be flat (1-D) contiguous arrays; results are returned as
    column-major views shaped like the function's outputs.
    """

    def __init__(self, fn):
        self.fn = fn
        self.buf, self.trigger = fn.buffer()
        for i in range(fn.n_in()):
            if not fn.sparsity_in(i).is_dense():
                raise ModelError(f"{fn.name()}: input {i} is not dense")
        for i in range(fn.n_out()):
            if not fn.sparsity_out(i).is_dense():
                raise ModelError(f"{fn.name()}: output {i} is not dense")
        self.args = [np.zeros(fn.sparsity_in(i).numel()) for i in range(fn.n_in())]
        self.res = [np.zeros(fn.sparsity_out(i).numel()) for i in range(fn.n_out())]
        self.shapes = [fn.sparsity_out(i).shape for i in range(fn.n_out())]
        self.const = None  # the parameter array last copied into the buffer (identity check)
        for i, a in enumerate(self.args):
            self.buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self.buf.set_res(i, memoryview(r))

    def __call__(self, *args):
        for a, v in zip(self.args, args):
            if v is None:  # keep the value already in the buffer (constant parameters)
                continue
            if isinstance(v, np.ndarray) and v.ndim > 1:
                v = v.reshape(-1, order="F")
            a[:] = v
        self.trigger()
        return [r.reshape(shp, order="F") for r, shp in zip(self.res, self.shapes)]
