"""The compiled pricer (costs/path_price.c) must price every path as the Python reference does, bit
for bit: refinement compares trial energies, so one differing ulp can move a plan."""

import dataclasses
import math
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from mmplan.config import CostConfig, FlightProfileConfig
from mmplan.costs import compiled_price
from mmplan.costs.compiled_price import CompiledPathPricer, path_pricer
from mmplan.costs.energy import EnergyModel, PathPricer, path_energy
from mmplan.modes import Mode
from mmplan.native import cache_dir, compiled_library
from tests.conftest import CONFIGS

ROOT = Path(__file__).resolve().parents[2]
W, F = Mode.WALK.index, Mode.FLY.index
DIRECTIONS = np.array([d for d in np.ndindex(3, 3, 3) if d != (1, 1, 1)], float) - 1.0
DIRECTIONS /= np.linalg.norm(DIRECTIONS, axis=1, keepdims=True)


def _model(profiled: bool, lateral_accel_mps2=None, turn_J_per_rad: float = 40.0) -> EnergyModel:
    prof = FlightProfileConfig(
        accel_mps2=0.8, takeoff_height_m=0.3, approach_height_m=0.4, corner_min_frac=0.25, yaw_rate_radps=0.15, lateral_accel_mps2=lateral_accel_mps2,
    ) if profiled else None
    return EnergyModel.from_config(
        CostConfig(
            turn_J_per_rad=turn_J_per_rad, turn_in_place_rad=0.3, walk_run_J=5.0, takeoff_J=20.0, landing_J=70.0, climb_J_per_m=9.0, flight_profile=prof,
            flight_speed_mps=1.5,  # not the default 1 m/s, where length / v and length * v are the same
        )
    )


MODELS = {
    "paper (no profile, no turns)": EnergyModel.from_config(CostConfig()),
    "no profile": _model(False),
    "profile": _model(True),
    "profile + lateral bound": _model(True, lateral_accel_mps2=1.5),
    "profile + lateral bound, free turns": _model(True, lateral_accel_mps2=1.79, turn_J_per_rad=0.0),
}


def _compiled(model: EnergyModel) -> CompiledPathPricer:
    pricer = path_pricer(model)
    assert isinstance(pricer, CompiledPathPricer), "gcc is on this machine: the compiled pricer must be built"
    return pricer


def _random_path(rng) -> tuple[np.ndarray, np.ndarray, object]:
    """1-14 waypoints of random modes: walks at one height, vertical edges, repeated and nearly repeated points."""
    n = int(rng.integers(1, 15))
    p = np.column_stack([np.cumsum(rng.uniform(-2.0, 2.0, (n, 2)), axis=0), rng.uniform(0.0, 3.0, n)])
    m = rng.choice([W, F], n)
    for i in range(1, n):
        if m[i] == W and m[i - 1] == W:
            p[i, 2] = p[i - 1, 2]
        u = rng.uniform()
        if u < 0.08:
            p[i, :2] = p[i - 1, :2]  # a vertical edge (or, walking, a standstill)
        elif u < 0.12:
            p[i] = p[i - 1]  # a repeated point
        elif u < 0.16:
            p[i] = p[i - 1] + rng.normal(0.0, 1e-6, 3)  # within the profile's 1e-6 m
    heading = None if rng.uniform() < 0.4 else float(rng.uniform(-4.0, 4.0))
    return p, m, heading


def _degenerate_path(rng) -> tuple[np.ndarray, np.ndarray, object]:
    """2-12 waypoints whose geometry is exact: a point back where the one before the last was (a
    reversal), straight on along the edge before (collinear), a flight edge level or vertical (right
    angles at a take-off): the corner rule's cosine at -1, 1 and 0, and rounded beyond -1 and 1,
    which random points never give."""
    n = int(rng.integers(2, 13))
    m = rng.choice([W, F], n)
    p = np.zeros((n, 3))
    p[0] = rng.uniform(-3.0, 3.0, 3)
    for i in range(1, n):
        u = rng.uniform()
        if i >= 2 and u < 0.25:
            p[i] = p[i - 2]
        elif i >= 2 and u < 0.5:
            p[i] = p[i - 1] + rng.choice([0.5, 1.0, 2.0, rng.uniform(0.1, 3.0)]) * (p[i - 1] - p[i - 2])
        else:
            p[i] = p[i - 1] + rng.uniform(-2.0, 2.0, 3)
            v = rng.uniform()
            if v < 0.3:
                p[i, 2] = p[i - 1, 2]
            elif v < 0.5:
                p[i, :2] = p[i - 1, :2]
        if m[i] == W and m[i - 1] == W:
            p[i, 2] = p[i - 1, 2]
    heading = None if rng.uniform() < 0.4 else float(rng.uniform(-4.0, 4.0))
    return p, m, heading


@pytest.mark.parametrize("paths", [_random_path, _degenerate_path])
@pytest.mark.parametrize("name", MODELS)
def test_the_compiled_price_of_a_random_path_is_the_reference_bit_for_bit(name, paths):
    model = MODELS[name]
    pricer = _compiled(model)
    rng = np.random.default_rng(11)
    for _ in range(1500):
        p, m, heading = paths(rng)
        want = path_energy(model, p, m, heading).total_J
        got = pricer.total_J(p, m, heading)
        assert got.hex() == want.hex(), (p.tolist(), m.tolist(), heading, got, want)
        assert pricer.total_J(p.tolist(), m.tolist(), heading).hex() == want.hex()  # lists as the refiner passes them


def test_ties_at_the_thresholds_price_as_the_reference():
    """The strict comparisons at their ties, where coordinates off the origin never land: an edge exactly
    1e-6 m across (no heading; a polyline point exactly 1e-6 m on is dropped), a turn of exactly
    turn_in_place_rad (free), a flight edge exactly FLY_HEADING_MIN_FRAC horizontal (not yawed toward:
    3 m across, 10 m long); 1 J/rad turns, the value a mistaken early return could test.  And a flight
    that starts the path with edges each under 1e-6 m across (no heading to face) whose polyline, a
    point dropped, has a level edge: it lands with that edge's heading, which the walk turns from."""
    model = EnergyModel.from_config(
        CostConfig(turn_J_per_rad=1.0, turn_in_place_rad=math.pi / 2, flight_profile=FlightProfileConfig(lateral_accel_mps2=1.5))
    )
    pricer = _compiled(model)
    cases = [
        ([[0.0, 0.0, 0.0], [1e-6, 0.0, 0.0], [1e-6, 2.0, 0.0]], [W, W, W], 3.0),  # 3.0 -> pi/2 is free, 3.0 -> 0.0 is not
        ([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [W, W], 0.0),  # atan2(1, 0) - 0.0 is pi/2 exactly
        ([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]], [W, W, W], None),  # a reversal: pi J
        ([[0.0, 0.0, 1.0], [1e-6, 0.0, 1.0], [1.0, 1.0, 1.0]], [F, F, F], None),  # the second point is dropped
        ([[0.0, 0.0, 1.0], [1e-6, 0.0, 1.0], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0]], [F, F, F, W], None),  # and the flight lands
        # sqrt(3^2 + sqrt(91)^2) is 10.0 and 0.3 * 10.0 is 3.0: entered at 3.0 rad, the flight lands without yawing
        ([[0.0, 0.0, 0.0], [3.0, 0.0, math.sqrt(91.0)], [3.0, 0.0, math.sqrt(91.0)], [3.0, -1.0, math.sqrt(91.0)]], [F, F, W, W], 3.0),
        # the point 0.8e-6 m on is dropped: the polyline's first edge is 1.6e-6 m, level, heading 0.0; the walk turns pi
        ([[0.0, 0.0, 1.0], [0.8e-6, 0.0, 1.0], [1.6e-6, 0.0, 1.0], [1.6e-6, 0.0, 0.0], [-1.0, 0.0, 0.0]], [F, F, F, W, W], None),
    ]
    for p, m, heading in cases:
        want = path_energy(model, np.array(p), np.array(m), heading).total_J
        assert pricer.total_J(p, m, heading).hex() == want.hex(), (p, m, heading)
    assert path_energy(model, np.array(cases[2][0]), np.array(cases[2][1])).turn_J == math.pi  # the reversal's turn is priced


@pytest.mark.parametrize("name", ["no profile", "profile + lateral bound"])
def test_compiled_trial_prices_are_the_python_pricers(name):
    """An attempt's 8 or 26 compass steps of one waypoint, or of a take-off point and its fly
    neighbour together, priced in one call: each the Python pricer's price of that trial path."""
    model = MODELS[name]
    compiled, python = _compiled(model), PathPricer(model)
    rng = np.random.default_rng(3)
    tried = 0
    for _ in range(300):
        p, m, heading = _random_path(rng)
        if len(p) < 3:
            continue
        k = int(rng.integers(1, len(p) - 1))
        ks = (k,) if k == len(p) - 2 or rng.uniform() < 0.6 else (k, k + 1)
        step = 10.0 ** rng.uniform(-8.0, 0.3)
        moved = np.stack([p[i] + step * DIRECTIONS for i in ks], axis=1)
        python.total_J(p.tolist(), m.tolist(), heading)  # the window the Python pricer prices trials from
        want = python.trial_energies_J(p, m, heading, ks, moved)
        got = compiled.trial_energies_J(p, m, heading, ks, moved)
        assert [x.hex() for x in got] == [x.hex() for x in want]
        tried += len(moved)
    assert tried > 5000


_SANITIZED_PRICES = """
import numpy as np
from mmplan.costs import compiled_price
from mmplan.costs.energy import PathPricer, path_energy
from tests.costs.test_compiled_price import DIRECTIONS, MODELS, _compiled, _degenerate_path, _random_path

compiled_price.CFLAGS += ("-fsanitize=address", "-fno-omit-frame-pointer")
rng = np.random.default_rng(5)
for name in ("no profile", "profile + lateral bound"):
    model = MODELS[name]
    pricer, python = _compiled(model), PathPricer(model)
    for paths in (_random_path, _degenerate_path):
        for _ in range(150):
            p, m, heading = paths(rng)
            assert pricer.total_J(p, m, heading).hex() == path_energy(model, p, m, heading).total_J.hex()
            if len(p) >= 3:
                ks = (len(p) - 2, len(p) - 1)  # the last waypoint too: its point is the buffer's last
                moved = np.stack([p[k] + 0.1 * DIRECTIONS for k in ks], axis=1)
                python.total_J(p.tolist(), m.tolist(), heading)
                got, want = pricer.trial_energies_J(p, m, heading, ks, moved), python.trial_energies_J(p, m, heading, ks, moved)
                assert [x.hex() for x in got] == [x.hex() for x in want]
print("priced")
"""


def test_the_compiled_pricer_stays_within_its_buffers():
    """Random and exact paths priced by the C built with AddressSanitizer, in a Python that loads its
    runtime first: an access past a buffer (a loop one step too far, a copy of one double too many)
    aborts the run even where it leaves every price the same."""
    runtime = subprocess.run(["gcc", "-print-file-name=libasan.so"], capture_output=True, text=True).stdout.strip()
    if not os.path.isabs(runtime):
        pytest.skip("gcc has no AddressSanitizer runtime")
    # a cache of its own: the sanitized build would replace the plain one as stale in theirs (and back)
    env = dict(os.environ, LD_PRELOAD=runtime, ASAN_OPTIONS="detect_leaks=0", MMPLAN_CACHE_DIR=str(cache_dir() / "sanitized"))
    job = subprocess.run([sys.executable, "-c", _SANITIZED_PRICES], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert job.returncode == 0 and job.stdout.strip() == "priced", job.stderr[-3000:]


def test_refinement_with_the_compiled_pricer_refines_env_a_as_the_python_one():
    """The whole refinement of env A's A* path at the paper's parameters: the same waypoints, bit for bit."""
    from mmplan.config import load_experiment
    from mmplan.planner import MultiModalPlanner
    from mmplan.refine import PathRefiner, RefineSettings

    experiment = load_experiment(CONFIGS / "env_a.yaml", ["planner.improve=0"])
    planner = MultiModalPlanner.from_experiment(experiment).build()
    seen = []
    planner._refine = lambda positions, modes: seen.append((positions.copy(), modes.copy())) or (positions, modes)
    planner.query(experiment.start, experiment.goal)
    del planner._refine
    p0, m0 = seen[0]
    full = RefineSettings.from_config(experiment.planner)
    for settings in (full, dataclasses.replace(full, max_trials=300)):  # and stopped by the trial budget midway
        paths = []
        for compiled in (True, False):
            refiner = PathRefiner(planner.world, planner.shape, planner.energy, planner.modes, settings, compiled=compiled)
            assert isinstance(refiner._pricer, CompiledPathPricer) == compiled
            p, m = refiner.refine(p0, m0)
            paths.append((p.tobytes(), m.tobytes(), refiner.checks_left))
        assert paths[0] == paths[1]
        assert len(p) < len(p0) or not np.array_equal(p, p0)  # refinement did change the path


def test_worlds_with_surfaces_of_different_speeds_and_machines_without_gcc_price_in_python(monkeypatch):
    """The C file prices every surface alike: a model with friction regions of another walking speed
    keeps the Python pricer, and so does a machine whose gcc cannot build the library."""
    from mmplan.world import FrictionRegion

    model = MODELS["profile"]
    region = FrictionRegion(name="ice", z_m=0.0, xy_min=(0.0, 0.0), xy_max=(1.0, 1.0), static=0.3, kinetic=0.25, speed_factor=2.0)
    assert isinstance(path_pricer(dataclasses.replace(model, walk_regions=(region,))), PathPricer)
    assert isinstance(path_pricer(dataclasses.replace(model, walk_regions=(dataclasses.replace(region, speed_factor=1.0),))), CompiledPathPricer)
    assert isinstance(path_pricer(model, compiled=False), PathPricer)
    monkeypatch.setattr(compiled_price, "_library", lambda: None)
    assert isinstance(path_pricer(model), PathPricer)


def test_a_library_is_built_once_into_the_cache_and_a_broken_source_falls_back_with_a_warning(tmp_path, monkeypatch):
    monkeypatch.setenv("MMPLAN_CACHE_DIR", str(tmp_path / "cache"))
    lib = compiled_library(compiled_price.SOURCE, "path_price", compiled_price.CFLAGS)
    assert lib is not None and hasattr(lib, "mm_trial_J")
    built = list((tmp_path / "cache").glob("path_price_*.so"))
    assert len(built) == 1
    stamp = built[0].stat().st_mtime_ns
    assert compiled_library(compiled_price.SOURCE, "path_price", compiled_price.CFLAGS) is not None
    assert built[0].stat().st_mtime_ns == stamp  # from the cache, not rebuilt
    broken = tmp_path / "broken.c"
    broken.write_text("int f(void) { return }\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert compiled_library(broken, "broken", compiled_price.CFLAGS) is None
    assert any("broken.c" in str(w.message) and "Python equivalent" in str(w.message) for w in caught)
    assert not list((tmp_path / "cache").glob("broken_*.so"))  # nothing half-written left behind
