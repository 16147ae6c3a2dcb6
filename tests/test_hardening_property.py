"""Property: any mutation of a valid experiment is either a valid Experiment or one ConfigError line (loader and CLI)."""

import copy
import json
import math

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mmplan.cli import main
from mmplan.config import Experiment, experiment_from_dict, load_experiment
from mmplan.config_base import section_model
from mmplan.errors import ConfigError
from tests.conftest import MINIMAL

BASE = {
    **copy.deepcopy(MINIMAL),
    "name": "prop",
    "robot": {"walk": {"size": [0.6, 0.4, 0.45]}, "safety_margin_m": 0.25},
    "costs": {"hover_power_W": 650.0, "walk_speed_mps": 0.3},
    "model": {"dt_s": 2.5e-4, "ground": {"mu_s": 0.6, "mu_c": 0.54}},
    "simulation": {"rg": {"enabled": True, "alpha_r": 60.0}, "control_rate_Hz": 500.0},
}


def _paths(node, prefix=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield prefix + (i,)
            yield from _paths(v, prefix + (i,))


PATHS = list(_paths(BASE))
KEY_PATHS = [p for p in PATHS if isinstance(p[-1], str)]
NON_FINITE = [math.nan, math.inf, -math.inf, 1e308, -1e308]
OTHER_TYPES = [True, False, "300", "yes", "off", None, [], {}, 3, 2.5, "walk", [1, 2, 3], {"a": 1}]


def _parent(raw, path):
    node = raw
    for part in path[:-1]:
        node = node[part]
    return node


def _misspell(key: str, how: int, at: int) -> str:
    i = at % len(key)
    if how == 0:
        return key[:i] + key[i + 1 :] or key + "x"  # a letter dropped
    if how == 1:
        return key[:i] + key[i] + key[i:]  # a letter doubled
    return key[:i] + "q" + key[i + 1 :]  # a letter replaced


mutations = st.one_of(
    st.tuples(st.just("non_finite"), st.sampled_from(PATHS), st.sampled_from(NON_FINITE)),
    st.tuples(st.just("flip"), st.sampled_from(PATHS), st.sampled_from(OTHER_TYPES)),
    st.tuples(st.just("misspell"), st.sampled_from(KEY_PATHS), st.tuples(st.integers(0, 2), st.integers(0, 50))),
    st.tuples(st.just("remove"), st.sampled_from(KEY_PATHS), st.none()),
)


def _apply(mutation):
    """(mutated experiment mapping, must it be refused?, text the message must contain)."""
    kind, path, arg = mutation
    raw = copy.deepcopy(BASE)
    parent = _parent(raw, path)
    if kind in ("non_finite", "flip"):
        parent[path[-1]] = arg
        return raw, kind == "non_finite", ""
    if kind == "remove":
        del parent[path[-1]]
        return raw, False, ""
    new = _misspell(path[-1], *arg)
    model = section_model(Experiment, path[:-1])
    valid = set(model.model_fields) if model is not None else set()
    parent[new] = parent.pop(path[-1])
    return raw, new not in valid, f"unknown key '{new}'"


def _check_message(message: str, source: str) -> None:
    assert message.startswith(f"{source}: ") and "\n" not in message and len(message) < 600, message


@settings(max_examples=300, deadline=None)
@given(mutations)
def test_the_loader_keeps_the_contract(tmp_path_factory, mutation):
    raw, must_fail, expected = _apply(mutation)
    try:
        e = experiment_from_dict(raw, "p.yaml")
    except ConfigError as err:
        _check_message(str(err), "p.yaml")
        assert expected in str(err)
        failed = True
    else:
        assert not must_fail, f"accepted {mutation}"
        json.dumps(e.model_dump(mode="json"), allow_nan=False)  # every accepted number is finite
        failed = False
    # the same mapping written as YAML and read from a file: the same verdict
    path = tmp_path_factory.mktemp("p") / "p.yaml"
    path.write_text(yaml.safe_dump(raw))
    try:
        load_experiment(path)
    except ConfigError as err:
        _check_message(str(err), str(path))
        assert failed, f"the file was refused but the mapping accepted: {err}"
    else:
        assert not failed


bad_mutations = mutations.filter(lambda m: _apply(m)[1])


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(bad_mutations)
def test_the_cli_keeps_the_contract(tmp_path, capsys, mutation):
    raw, _, expected = _apply(mutation)
    exp, out = tmp_path / "p.yaml", tmp_path / "out.json"
    exp.write_text(yaml.safe_dump(raw))
    code = main(["plan", str(exp), "--json", str(out)])
    _, err = capsys.readouterr()
    assert code == 2
    assert err.startswith("mmplan: error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert expected in err
    assert not out.exists()

