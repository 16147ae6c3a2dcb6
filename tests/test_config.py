import copy
import re

import pytest
import yaml

from mmplan.config import experiment_from_dict, load_experiment
from mmplan.errors import ConfigError
from mmplan.modes import Mode
from tests.conftest import MINIMAL, ROOT

ISSUE_YAML = """
world:
  bounds: {min: [0, 0, 0], max: [20, 20, 8]}   # metres; flat ground at z = 0
  boxes:
    - {center: [10, 10, 2], size: [1, 12, 4]}                  # obstacle
    - {center: [17, 17, 1], size: [4, 4, 2], walkable: true}  # platform: its top can be walked on
start: {position: [2, 2, 0], mode: walk}
goal:  {position: [17, 17, 2], mode: walk}
planner: {walk_nodes: 300, fly_nodes: 300, radius: 4.0, seed: 0}
"""


def test_minimal_file_from_the_issue_is_accepted(tmp_path):
    path = tmp_path / "minimal.yaml"
    path.write_text(ISSUE_YAML)
    e = load_experiment(path)
    assert e.name == "minimal"
    assert e.world.boxes[1].walkable and not e.world.boxes[0].walkable
    assert e.goal.position == (17.0, 17.0, 2.0) and e.goal.mode is Mode.WALK
    assert (e.planner.walk_nodes, e.planner.fly_nodes, e.planner.radius, e.planner.seed) == (300, 300, 4.0, 0)
    assert e.planner.modes == (Mode.WALK, Mode.FLY)


def test_overrides_apply_before_validation_and_leave_the_source_untouched():
    raw = copy.deepcopy(MINIMAL)
    e = experiment_from_dict(raw, "x.yaml", ["planner.seed=3", "costs.hover_power_W=500", "planner.modes=[fly]"])
    assert e.planner.seed == 3 and e.costs.hover_power_W == 500 and e.planner.modes == (Mode.FLY,)
    assert raw == MINIMAL


def test_experiment_is_frozen(minimal_experiment):
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="frozen"):
        minimal_experiment.planner.seed = 4


@pytest.mark.parametrize(
    "override, expected",
    [
        ("planner.walk_node=3", "unknown key 'walk_node' in planner (did you mean 'walk_nodes'?)"),
        ("planner.xyz=3", "unknown key 'xyz' in planner (valid: fly_density_per_m3, fly_nodes, improve, improve_samples, improve_time_s, modes, radius, refine, refine_max_checks, refine_min_step_m, refine_time_s, seed, walk_density_per_m2, walk_nodes)"),
        ("planner.walk_nodes=-5", "planner.walk_nodes = -5"),
        ("planner.radius=-1", "planner.radius = -1"),
        ("planner.radius=abc", "planner.radius = 'abc'"),
        ("goal.mode=swim", "goal.mode = 'swim': must be one of walk, fly"),
        ("start.position=[1, 2]", "start.position: expected 3 or more values"),
        ("world.boxes=[{center: [1, 1, 1], size: [1, 0, 1]}]", "world.boxes.0.size"),
        ("world.bounds.max=[0, 20, 8]", "max.x (0.0) must exceed min.x (0.0)"),
        ("planner.modes=[]", "planner.modes = []: at least one of walk, fly"),
        ("robot.walk.size=[0.6, 0.4, -1]", "robot.walk.size"),
        ("costz.mass_kg=3", "unknown key 'costz' (did you mean 'costs'?)"),
        ("simulation.rg.normal_step=eq6", "simulation.rg.normal_step = 'eq6': Input should be 'gauss_newton' or 'eq5'"),
    ],
)
def test_bad_fields_name_the_field_and_value(override, expected):
    with pytest.raises(ConfigError) as err:
        experiment_from_dict(MINIMAL, "x.yaml", [override])
    message = str(err.value)
    assert expected in message
    assert "\n" not in message


def test_empty_and_non_yaml_files_are_config_errors(tmp_path):
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    with pytest.raises(ConfigError, match="empty"):
        load_experiment(empty)
    broken = tmp_path / "broken.yaml"
    broken.write_text("world: [unclosed\n  - x: {")
    with pytest.raises(ConfigError, match="not valid YAML at line"):
        load_experiment(broken)
    with pytest.raises(ConfigError, match="no such file"):
        load_experiment(tmp_path / "missing.yaml")


def test_malformed_override_is_a_config_error():
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        experiment_from_dict(MINIMAL, "x.yaml", ["planner.seed"])


def test_shipped_configs_parse(shipped_experiment):
    assert shipped_experiment.world.boxes
    assert yaml.safe_dump(shipped_experiment.model_dump(mode="json"))


def test_costs_default_to_the_calibrated_table_and_the_experiment_wins():
    from mmplan.config import packaged_cost_table

    table = packaged_cost_table()
    assert table["source"].startswith("calibrated on the tracking stack")
    e = experiment_from_dict(MINIMAL, "x.yaml")
    assert e.costs.walk_power_W == table["walk_power_W"] and e.costs.source == table["source"]
    e = experiment_from_dict(MINIMAL, "x.yaml", ["costs.walk_power_W=60"])
    assert e.costs.walk_power_W == 60 and e.costs.hover_power_W == table["hover_power_W"]
    assert e.costs.source.endswith("set in the experiment: walk_power_W")
    literature = experiment_from_dict(MINIMAL, "x.yaml", cost_table={})
    assert literature.costs.source == "defaults" and literature.costs.walk_power_W == 60.0


def test_model_and_simulation_sections_are_validated():
    with pytest.raises(ConfigError, match="unknown key 'mass' in model"):
        experiment_from_dict(MINIMAL, "x.yaml", ["model.mass=3"])
    e = experiment_from_dict(MINIMAL, "x.yaml", ["model.mass_kg=5.0", "simulation.rg.enabled=false"])
    assert e.model.mass_kg == 5.0 and e.simulation.rg.enabled is False


ISSUE_14_WORLD = {
    "bounds": {"min": [0, 0, 0], "max": [20, 20, 8]},
    "ground": {"friction": {"static": 0.6, "kinetic": 0.54}},
    "boxes": [{"center": [17, 17, 1], "size": [4, 4, 2], "walkable": True, "friction": {"static": 0.3, "kinetic": 0.25}}],
    "patches": [{"min": [6, 0], "max": [8, 20], "friction": {"static": 0.12, "kinetic": 0.1}, "name": "ice"}],
}


def test_surface_friction_keys_of_the_issue_are_accepted():
    e = experiment_from_dict({**MINIMAL, "world": ISSUE_14_WORLD}, "x.yaml")
    assert e.world.ground.friction.static == 0.6 and e.world.ground.friction.kinetic == 0.54
    assert e.world.boxes[0].friction.kinetic == 0.25
    (ice,) = e.world.patches
    assert (ice.min, ice.max, ice.name, ice.friction.static) == ((6, 0), (8, 20), "ice", 0.12)
    plain = experiment_from_dict(MINIMAL, "x.yaml")
    assert plain.world.ground.friction is None and plain.world.patches == ()  # absent: the model's mu_s, mu_c


def test_the_readmes_experiment_file_is_valid_as_written():
    block = re.search(r"```yaml\n(world:.*?)```", (ROOT / "README.md").read_text(), re.S).group(1)
    e = experiment_from_dict(yaml.safe_load(block), "readme.yaml")
    assert e.world.ground.friction.kinetic == 0.54 and e.world.patches[0].name == "ice"
    assert [b.friction.kinetic for b in e.world.boxes if b.friction is not None] == [0.25]


ICE = "{min: [6, 0], max: [8, 20], friction: {static: 0.12, kinetic: 0.1}, name: ice}"


@pytest.mark.parametrize(
    "override, expected",
    [
        ("world.ground={friction: {static: -1, kinetic: 0.1}}", "world.ground.friction.static = -1: Input should be greater than 0"),
        ("world.ground={friction: {static: .nan, kinetic: 0.1}}", "world.ground.friction.static = nan"),
        ("world.ground={friction: {static: '0.5', kinetic: 0.1}}", "world.ground.friction.static = '0.5'"),
        ("world.ground={friction: {static: 3, kinetic: 0.1}}", "world.ground.friction.static = 3: Input should be less than or equal to 2"),
        ("world.ground={friction: {static: 0.5, kinetc: 0.1}}", "unknown key 'kinetc' in world.ground.friction (did you mean 'kinetic'?)"),
        ("world.ground={friction: {static: 0.5}}", "missing required field 'world.ground.friction.kinetic'"),
        ("world.ground={friktion: {static: 0.5, kinetic: 0.1}}", "unknown key 'friktion' in world.ground (did you mean 'friction'?)"),
        ("world.patches=[{min: [6, 0], max: [8, 20], friction: {static: 0.1, kinetic: 0.12}}]", "world.patches.0.friction: kinetic (0.12) must not exceed static (0.1)"),
        ("world.patches=[{min: [6, 0], max: [5, 20], friction: {static: 0.2, kinetic: 0.1}}]", "world.patches.0: max.x (5.0) must exceed min.x (6.0)"),
        ("world.patches=[{min: [6, 0, 1], max: [8, 20], friction: {static: 0.2, kinetic: 0.1}}]", "world.patches.0.min = [6, 0, 1]"),
        ("world.patches=[{min: [6, 0], max: [8, 20], friction: {static: 0.2, kinetic: 0.1}, name: ''}]", "world.patches.0.name = ''"),
        ("world.patches=[{min: [6, 0], max: [8, 20]}]", "missing required field 'world.patches.0.friction'"),
        ("world.patches=[{min: [6, 0], max: [8, 30], friction: {static: 0.2, kinetic: 0.1}, name: ice}]", "world: patches.0 (ice) spans y 0.0 .. 30.0, outside the bounds 0.0 .. 20.0"),
        (f"world.patches=[{ICE}, {{min: [7, 5], max: [9, 6], friction: {{static: 0.2, kinetic: 0.1}}, name: mud}}]", "world: patches.1 (mud) overlaps patches.0 (ice): patches must not overlap"),
        ("world.boxes=[{center: [1, 1, 1], size: [1, 1, 1], friction: {static: 0.5, kinetic: 0.4}}]", "world.boxes.0: friction: only a walkable box's top is walked on"),
    ],
)
def test_bad_friction_keys_name_the_field(override, expected):
    with pytest.raises(ConfigError) as err:
        experiment_from_dict(MINIMAL, "x.yaml", [override])
    message = str(err.value)
    assert expected in message
    assert "\n" not in message


def test_touching_patches_are_not_overlapping():
    second = "{min: [8, 0], max: [10, 20], friction: {static: 0.3, kinetic: 0.25}, name: wet}"
    e = experiment_from_dict(MINIMAL, "x.yaml", [f"world.patches=[{ICE}, {second}]"])
    assert [p.name for p in e.world.patches] == ["ice", "wet"]
