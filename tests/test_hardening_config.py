"""Bad experiments, hostile files and API misuse: one ConfigError line naming the field, never anything else."""

import copy
import math
import os
import re
import threading
import time

import pytest
import yaml

import mmplan
from mmplan.config import PoseConfig, experiment_from_dict, load_experiment
from mmplan.config_base import MAX_VALUE_CHARS
from mmplan.errors import ConfigError, MmplanError, WorldError
from mmplan.yamlfile import MAX_FILE_BYTES
from tests.conftest import MINIMAL


def _error(overrides=(), raw=None) -> str:
    with pytest.raises(ConfigError) as err:
        experiment_from_dict(MINIMAL if raw is None else raw, "x.yaml", list(overrides))
    message = str(err.value)
    assert "\n" not in message
    return message


def test_the_error_tree():
    assert issubclass(ConfigError, MmplanError) and issubclass(ConfigError, ValueError)
    assert issubclass(WorldError, MmplanError)


NUMBER_FIELDS = [
    ("world.bounds.min", "[{x}, 0, 0]", "world.bounds.min.0"),
    ("world.bounds.max", "[20, {x}, 8]", "world.bounds.max.1"),
    ("world.boxes", "[{{center: [{x}, 10, 2], size: [1, 12, 4]}}]", "world.boxes.0.center.0"),
    ("world.boxes", "[{{center: [10, 10, 2], size: [1, {x}, 4]}}]", "world.boxes.0.size.1"),
    ("start.position", "[2, 2, {x}]", "start.position.2"),
    ("start.yaw", "{x}", "start.yaw"),
    ("robot.walk.size", "[0.6, {x}, 0.45]", "robot.walk.size.1"),
    ("robot.safety_margin_m", "{x}", "robot.safety_margin_m"),
    ("robot.clearance_m", "{x}", "robot.clearance_m"),
    ("costs.hover_power_W", "{x}", "costs.hover_power_W"),
    ("costs.walk_speed_mps", "{x}", "costs.walk_speed_mps"),
    ("planner.radius", "{x}", "planner.radius"),
    ("planner.refine_min_step_m", "{x}", "planner.refine_min_step_m"),
    ("model.dt_s", "{x}", "model.dt_s"),
    ("model.ground.k_p_N_per_m", "{x}", "model.ground.k_p_N_per_m"),
    ("simulation.control_rate_Hz", "{x}", "simulation.control_rate_Hz"),
    ("simulation.rg.alpha_r", "{x}", "simulation.rg.alpha_r"),
]


@pytest.mark.parametrize("number", [".nan", ".inf", "-.inf", "1e308", "-1e308"])
@pytest.mark.parametrize("key, template, field", NUMBER_FIELDS)
def test_non_finite_and_absurd_numbers_are_refused_naming_the_field(key, template, field, number):
    message = _error([f"{key}={template.format(x=number)}"])
    # the element (world.boxes.0.center.0) or its vector (world.boxes.0.center), with the value
    assert re.search(rf"x\.yaml: {re.escape(field)}(\.\d)? = ", message) or re.search(rf"x\.yaml: {re.escape(field.rsplit('.', 1)[0])} = \[", message), message


def test_nan_in_a_box_centre_does_not_make_the_wall_vanish():
    message = _error(["world.boxes=[{center: [.nan, 10, 2], size: [1, 12, 4]}]"])
    assert message == "x.yaml: world.boxes.0.center.0 = nan: Input should be a finite number"


@pytest.mark.parametrize(
    "override, expected",
    [
        ("costs.walk_speed_mps=1e-308", "costs: walk_power_W / walk_speed_mps = "),
        ("costs.flight_speed_mps=1e-300", "costs: hover_power_W / flight_speed_mps = "),
        ("robot.walk.size=[1e-300, 1e-300, 1e-300]", "robot.walk.size = [1e-300, 1e-300, 1e-300]: every size must be at least 0.001 m"),
        ("robot.fly.size=[0.9, 0.9, 1e-9]", "robot.fly.size"),
        ("world.bounds.max=[1e6, 20, 8]", "world.bounds.max = [1000000.0, 20, 8]: every coordinate must be within +-100000 m"),
        ("costs.hover_power_W=0", "costs.hover_power_W = 0: Input should be greater than 0"),  # free flight: PRM said "no path"
        ("costs.walk_power_W=0", "costs.walk_power_W = 0: Input should be greater than 0"),
    ],
)
def test_values_that_make_energies_or_geometry_degenerate_are_refused(override, expected):
    assert expected in _error([override])


@pytest.mark.parametrize(
    "override, expected",
    [
        ("planner.walk_nodes=true", "planner.walk_nodes = True: must be a whole number of nodes or 'auto'"),
        ("planner.walk_nodes='300'", "planner.walk_nodes = '300': must be a whole number of nodes or 'auto'"),
        ("planner.seed=1.5", "planner.seed = 1.5"),
        ("planner.refine='off'", "planner.refine = 'off': Input should be a valid boolean"),
        ("planner.radius='4'", "planner.radius = '4'"),
        ("planner.radius=true", "planner.radius = True"),
        ("world.boxes=[{center: [10, 10, 2], size: [1, 12, 4], walkable: 'yes'}]", "world.boxes.0.walkable = 'yes'"),
        ("start.position=['1', 2, 0]", "start.position.0 = '1'"),
        ("name=[1, 2]", "name = [1, 2]"),
    ],
)
def test_types_are_strict(override, expected):
    assert expected in _error([override])


def test_yaml_1_2_numbers_are_numbers():
    e = experiment_from_dict(MINIMAL, "x.yaml", ["planner.refine_min_step_m=1e-2", "costs.hover_power_W=6.5e2", "planner.radius=4"])
    assert e.planner.refine_min_step_m == 0.01 and e.costs.hover_power_W == 650.0 and e.planner.radius == 4.0


@pytest.mark.parametrize(
    "section, good, bad, expected",
    [
        (("world",), "bounds", "bouns", "unknown key 'bouns' in world (did you mean 'bounds'?)"),
        (("world", "bounds"), "min", "mn", "unknown key 'mn' in world.bounds (did you mean 'min'?)"),
        (("world", "boxes", 0), "center", "centre", "unknown key 'centre' in world.boxes.0 (did you mean 'center'?)"),
        (("start",), "position", "postion", "unknown key 'postion' in start (did you mean 'position'?)"),
        ((), "planner", "planer", "unknown key 'planer' (did you mean 'planner'?)"),
    ],
)
def test_misspelt_keys_name_the_likely_intended_one(section, good, bad, expected):
    raw = copy.deepcopy(MINIMAL)
    node = raw
    for part in section:
        node = node[part]
    node[bad] = node.pop(good)
    assert _error(raw=raw) == f"x.yaml: {expected}"


def test_misspelt_nested_robot_key():
    assert _error(["robot.walk.sise=[1, 1, 1]"]) == "x.yaml: unknown key 'sise' in robot.walk (did you mean 'size'?)"


def test_names_that_would_leave_the_output_folder_are_refused():
    for name in ("../x", "a/b", "/abs", "..", ".", "", "a\nb"):
        assert "name = " in _error(raw={**MINIMAL, "name": name})
    assert experiment_from_dict({**MINIMAL, "name": "env a (v2)"}, "x.yaml").name == "env a (v2)"


def test_an_error_shows_at_most_200_characters_of_the_value():
    message = _error([f"planner.radius={'x' * 100_000}"])
    assert len(message) < 2 * MAX_VALUE_CHARS + 100 and "planner.radius = 'xxx" in message


# ---------------------------------------------------------------- files


def _write(tmp_path, text: str | bytes, name="e.yaml"):
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return p


def _file_error(path) -> str:
    with pytest.raises(ConfigError) as err:
        load_experiment(path)
    message = str(err.value)
    assert "\n" not in message and len(message) < 600
    return message


def test_duplicate_keys_are_refused(tmp_path):
    text = yaml.safe_dump(MINIMAL) + "planner: {seed: 3}\n"
    assert "duplicate key 'planner' at line" in _file_error(_write(tmp_path, text))
    inner = "world:\n  bounds: {min: [0, 0, 0], max: [9, 9, 9], min: [1, 1, 1]}\n"
    assert "duplicate key 'min' at line 2" in _file_error(_write(tmp_path, inner))


def test_non_utf8_file(tmp_path):
    assert "not UTF-8 text (byte 0xff at offset 7)" in _file_error(_write(tmp_path, b"world: \xff\xfe"))


def test_dev_zero_fifo_and_directory_are_refused_without_reading(tmp_path):
    assert "not a regular file" in _file_error("/dev/zero")
    fifo = tmp_path / "f.yaml"
    os.mkfifo(fifo)
    done = []
    worker = threading.Thread(target=lambda: done.append(_file_error(fifo)), daemon=True)
    worker.start()
    worker.join(10)
    assert done and "not a regular file" in done[0]  # and it did not wait for a writer
    assert "is a directory" in _file_error(tmp_path)


def test_huge_file_is_refused_quickly(tmp_path):
    big = _write(tmp_path, "# " + "x" * (MAX_FILE_BYTES + 10) + "\n")
    t = time.perf_counter()
    assert "more than the 2 MiB allowed" in _file_error(big)
    assert time.perf_counter() - t < 5


BOMB = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi")
)


@pytest.mark.parametrize("where", ["top", "name"])
def test_alias_bombs_are_refused_quickly_and_never_echoed(tmp_path, where):
    body = BOMB + ("name: *i\n" if where == "name" else "") + yaml.safe_dump({k: v for k, v in MINIMAL.items()})
    t = time.perf_counter()
    message = _file_error(_write(tmp_path, body))
    assert time.perf_counter() - t < 5
    assert "alias" in message


def test_deep_nesting(tmp_path):
    assert "nested" in _file_error(_write(tmp_path, "[" * 100_000 + "]" * 100_000))
    assert "nested" in _file_error(_write(tmp_path, "a:\n" + "".join(" " * i + f"k{i}:\n" for i in range(1, 200))))


def test_recursive_alias(tmp_path):
    assert "refers to its own anchor" in _file_error(_write(tmp_path, "world: &w {bounds: *w}\n"))


def test_huge_integer_literal(tmp_path):
    assert "not valid YAML" in _file_error(_write(tmp_path, "planner: {seed: " + "9" * 5000 + "}\n"))


def test_python_tags_are_not_constructed(tmp_path):
    assert "not valid YAML" in _file_error(_write(tmp_path, "name: !!python/object/apply:os.system ['true']\n"))


# ---------------------------------------------------------------- the Python API


def test_api_misuse_raises_mmplans_errors_with_the_cli_messages(tmp_path):
    with pytest.raises(ConfigError, match=r"^PoseConfig: mode = 'swim': must be one of walk, fly$"):
        PoseConfig(mode="swim")
    with pytest.raises(ConfigError, match=r"missing required field 'position'"):
        PoseConfig()
    assert mmplan.PoseConfig is PoseConfig
    with pytest.raises(ConfigError, match="expected the path of an experiment file, got NoneType None"):
        mmplan.load_experiment(None)
    with pytest.raises(ConfigError, match="got an empty path"):
        mmplan.load_experiment("")
    e = experiment_from_dict(MINIMAL, "x.yaml")
    with pytest.raises(ConfigError, match=r"modes = \['swim'\]: 'swim' is not a mode; use walk, fly"):
        mmplan.plan(e, modes=["swim"])
    with pytest.raises(ConfigError, match=r"modes = \[\]: at least one of walk, fly"):
        mmplan.plan(e, modes=[])
    with pytest.raises(ConfigError, match=r"expected an Experiment, got str 'file.yaml' \(a path: load it first with mmplan.load_experiment\)"):
        mmplan.plan("file.yaml")
    with pytest.raises(ConfigError, match=r"expected an Experiment, got str 'file.yaml'"):
        mmplan.MultiModalPlanner.from_experiment("file.yaml")
    planner = mmplan.MultiModalPlanner.from_experiment(e)
    with pytest.raises(ConfigError, match=r"^goal: expected a PoseConfig, got tuple \(1, 2, 0\)$"):
        planner.query(e.start, (1, 2, 0))


def test_a_radius_that_connects_every_pair_still_plans():
    raw = copy.deepcopy(MINIMAL)
    raw["planner"] = {"walk_nodes": 40, "fly_nodes": 40, "radius": 1e9}
    result = mmplan.plan(experiment_from_dict(raw, "x.yaml"))
    n = result.roadmap.n_nodes
    assert result.solved and 0 < result.roadmap.n_edges <= n * (n - 1) // 2 and math.isfinite(result.energy_J)


def test_goal_equal_to_start_is_solved_with_zero_energy():
    raw = copy.deepcopy(MINIMAL)
    raw["planner"] = {"walk_nodes": 30, "fly_nodes": 30, "radius": 4.0}
    raw["goal"] = dict(raw["start"], yaw=1.0)
    result = mmplan.plan(experiment_from_dict(raw, "x.yaml"))
    assert result.solved and result.energy_J == 0.0 and len(result.waypoints) == 2
    assert [list(w.position) for w in result.waypoints] == [[2.0, 2.0, 0.0]] * 2
    assert result.waypoints[-1].yaw == 1.0 and result.breakdown.transitions == 0
