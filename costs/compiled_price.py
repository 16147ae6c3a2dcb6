"""Refinement's path prices from the compiled pricer (``costs/path_price.c``): the same floats as ``PathPricer``.

Refinement prices every trial move of every waypoint (some 9,000 paths on env A at the paper's
parameters): in Python that is two thirds of its time.  The C file prices a path from scratch with
the Python reference's operations in its order (its header says why the floats are the same);
``tests/costs/test_compiled_price.py`` holds them to hex equality on random paths and on whole
refinements.  Worlds whose surfaces walk at different speeds (friction regions) and machines
without gcc use ``PathPricer``, with the same results.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path
from typing import Optional, Union

import numpy as np

from mmplan.costs.energy import FLY_HEADING_MIN_FRAC, MOVED_MAX, WALK, EnergyModel, PathPricer, _by_surface
from mmplan.native import compiled_library

SOURCE = Path(__file__).with_name("path_price.c")
CFLAGS = ("-O2", "-ffp-contract=off")  # no fused multiply-adds, no -ffast-math: the Python floats


class _Params(ctypes.Structure):
    """``Params`` of path_price.c, field for field."""

    _fields_ = [
        (name, ctypes.c_double)
        for name in (
            "walk_J_per_m", "turn_J_per_rad", "turn_in_place_rad", "walk_run_J", "hover_power_W", "climb_J_per_m",
            "transition_J", "takeoff_J", "landing_J", "flight_speed_mps", "accel_mps2", "corner_min_frac",
            "lateral_accel_mps2", "takeoff_height_m", "approach_height_m", "yaw_rate_radps", "heading_min_frac",
        )
    ] + [("has_profile", ctypes.c_int), ("has_lateral", ctypes.c_int), ("walk_mode", ctypes.c_int)]


_DOUBLES = ctypes.POINTER(ctypes.c_double)
_INTS = ctypes.POINTER(ctypes.c_int)


@functools.lru_cache(maxsize=1)
def _library() -> Optional[ctypes.CDLL]:
    lib = compiled_library(SOURCE, "path_price", CFLAGS)
    if lib is None:
        return None
    lib.mm_path_J.argtypes = [ctypes.POINTER(_Params), ctypes.c_int, _DOUBLES, _INTS, ctypes.c_double, _DOUBLES]
    lib.mm_trial_J.argtypes = [ctypes.POINTER(_Params), ctypes.c_int, _DOUBLES, _INTS, ctypes.c_double, ctypes.c_int, _INTS, ctypes.c_int, ctypes.c_int, _DOUBLES, _DOUBLES]
    lib.mm_path_J.restype = lib.mm_trial_J.restype = ctypes.c_int
    return lib


def _params(model: EnergyModel) -> _Params:
    c = model.config
    prof = c.flight_profile
    lateral = None if prof is None else prof.lateral_accel_mps2
    return _Params(
        walk_J_per_m=model.walk_J_per_m, turn_J_per_rad=c.turn_J_per_rad, turn_in_place_rad=c.turn_in_place_rad, walk_run_J=c.walk_run_J,
        hover_power_W=c.hover_power_W, climb_J_per_m=model.climb_J_per_m, transition_J=model.transition_J, takeoff_J=c.takeoff_J,
        landing_J=c.landing_J, flight_speed_mps=c.flight_speed_mps,
        accel_mps2=0.0 if prof is None else prof.accel_mps2, corner_min_frac=0.0 if prof is None else prof.corner_min_frac,
        lateral_accel_mps2=0.0 if lateral is None else lateral,
        takeoff_height_m=0.0 if prof is None else prof.takeoff_height_m, approach_height_m=0.0 if prof is None else prof.approach_height_m,
        yaw_rate_radps=0.0 if prof is None else prof.yaw_rate_radps, heading_min_frac=FLY_HEADING_MIN_FRAC,
        has_profile=prof is not None, has_lateral=lateral is not None, walk_mode=WALK,
    )


def _heading(heading_in: Optional[float]) -> float:
    return float("nan") if heading_in is None else heading_in


class CompiledPathPricer:
    """``PathPricer``'s prices from the compiled pricer: ``total_J`` of a path and ``trial_energies_J``
    of an attempt's moves, each a path priced from scratch in C (a window of a few dozen waypoints
    costs about a microsecond).  The arguments are copied into buffers whose C pointers are made once
    (making them per call cost more than the pricing).  ``segment_headings`` stays ``PathPricer``'s
    (it is asked once per accepted move)."""

    def __init__(self, model: EnergyModel, lib: ctypes.CDLL):
        self._lib = lib
        self._struct = _params(model)
        self._params = ctypes.byref(self._struct)
        self._python = PathPricer(model)
        self._points = self._modes = None
        self._reserve(32, 26)

    def _reserve(self, n: int, trials: int) -> None:
        """Buffers for paths of ``n`` waypoints and ``trials`` moves of up to MOVED_MAX waypoints."""
        if self._points is not None and n <= len(self._points) and trials <= len(self._out):
            return
        n, trials = max(n, 0 if self._points is None else len(self._points)), max(trials, 0 if self._points is None else len(self._out))
        self._points, self._modes = np.zeros((n, 3)), np.zeros(n, dtype=np.intc)
        self._ks, self._moved, self._out = np.zeros(MOVED_MAX, dtype=np.intc), np.zeros((trials, MOVED_MAX, 3)), np.zeros(trials)
        self._ptr = {name: getattr(self, "_" + name).ctypes.data_as(_INTS if name in ("modes", "ks") else _DOUBLES) for name in ("points", "modes", "ks", "moved", "out")}

    def _load(self, points_m, modes) -> int:
        m = np.asarray(modes).reshape(-1)
        n = len(m)
        self._reserve(n, 0)
        self._points[:n] = points_m
        self._modes[:n] = m
        return n

    def total_J(self, points_m, modes, heading_in: Optional[float] = None) -> float:
        """The path's energy (``PathPricer.total_J``); waypoints (n, 3) and modes (n,) as arrays or lists."""
        n = self._load(points_m, modes)
        ptr = self._ptr
        if self._lib.mm_path_J(self._params, n, ptr["points"], ptr["modes"], _heading(heading_in), ptr["out"]):
            raise MemoryError("the compiled path pricer ran out of memory")
        return float(self._out[0])

    def trial_energies_J(self, points_m: np.ndarray, modes: np.ndarray, heading_in: Optional[float], ks: tuple, moved: np.ndarray) -> np.ndarray:
        """(D,) energies of the path with waypoints ``ks`` at ``moved[d]`` ((D, len(ks), 3), len(ks) <= MOVED_MAX) for each trial d."""
        nk, trials = len(ks), len(moved)
        if nk > MOVED_MAX:
            raise ValueError(f"a trial moves at most {MOVED_MAX} waypoints, not {nk}")
        self._reserve(0, trials)
        n = self._load(points_m, modes)
        self._ks[:nk] = ks
        self._moved[:trials, :nk] = moved
        ptr = self._ptr
        status = self._lib.mm_trial_J(self._params, n, ptr["points"], ptr["modes"], _heading(heading_in), nk, ptr["ks"], trials, MOVED_MAX, ptr["moved"], ptr["out"])
        if status:
            raise MemoryError("the compiled path pricer ran out of memory")
        return self._out[:trials].copy()

    def segment_headings(self, positions_m, modes) -> list[Optional[float]]:
        return self._python.segment_headings(positions_m, modes)


def path_pricer(model: EnergyModel, compiled: bool = True) -> Union[CompiledPathPricer, PathPricer]:
    """The compiled pricer where it applies (every surface walks alike, gcc built it), else ``PathPricer``."""
    lib = _library() if compiled and not _by_surface(model) else None
    return PathPricer(model) if lib is None else CompiledPathPricer(model, lib)
