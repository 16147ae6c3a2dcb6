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

from mmplan.costs.energy import FLY_HEADING_MIN_FRAC, WALK, EnergyModel, PathPricer, _by_surface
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
    lib.mm_trial_J.argtypes = [ctypes.POINTER(_Params), ctypes.c_int, _DOUBLES, _INTS, ctypes.c_double, ctypes.c_int, _INTS, ctypes.c_int, _DOUBLES, _DOUBLES]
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
    costs about a microsecond).  ``segment_headings`` stays ``PathPricer``'s (it is asked once per
    accepted move)."""

    def __init__(self, model: EnergyModel, lib: ctypes.CDLL):
        self._lib = lib
        self._params = _params(model)
        self._python = PathPricer(model)
        self._out = (ctypes.c_double * 1)()

    def total_J(self, points_m, modes, heading_in: Optional[float] = None) -> float:
        """The path's energy (``PathPricer.total_J``); waypoints (n, 3) and modes (n,) as arrays or lists."""
        p = np.ascontiguousarray(points_m, dtype=np.float64).reshape(-1, 3)
        m = np.ascontiguousarray(modes, dtype=np.intc).reshape(-1)
        if self._lib.mm_path_J(ctypes.byref(self._params), len(p), p.ctypes.data_as(_DOUBLES), m.ctypes.data_as(_INTS), _heading(heading_in), self._out):
            raise MemoryError("the compiled path pricer ran out of memory")
        return self._out[0]

    def trial_energies_J(self, points_m: np.ndarray, modes: np.ndarray, heading_in: Optional[float], ks: tuple, moved: np.ndarray) -> np.ndarray:
        """(D,) energies of the path with waypoints ``ks`` at ``moved[d]`` ((D, len(ks), 3)) for each trial d."""
        p = np.ascontiguousarray(points_m, dtype=np.float64).reshape(-1, 3)
        m = np.ascontiguousarray(modes, dtype=np.intc).reshape(-1)
        q = np.ascontiguousarray(moved, dtype=np.float64)
        k = np.asarray(ks, dtype=np.intc)
        out = np.empty(len(q))
        status = self._lib.mm_trial_J(
            ctypes.byref(self._params), len(p), p.ctypes.data_as(_DOUBLES), m.ctypes.data_as(_INTS), _heading(heading_in),
            len(k), k.ctypes.data_as(_INTS), len(q), q.ctypes.data_as(_DOUBLES), out.ctypes.data_as(_DOUBLES),
        )
        if status:
            raise MemoryError("the compiled path pricer ran out of memory")
        return out

    def segment_headings(self, positions_m, modes) -> list[Optional[float]]:
        return self._python.segment_headings(positions_m, modes)


def path_pricer(model: EnergyModel, compiled: bool = True) -> Union[CompiledPathPricer, PathPricer]:
    """The compiled pricer where it applies (every surface walks alike, gcc built it), else ``PathPricer``."""
    lib = _library() if compiled and not _by_surface(model) else None
    return PathPricer(model) if lib is None else CompiledPathPricer(model, lib)
