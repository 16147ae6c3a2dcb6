"""Fixtures of the viz tests (helpers live in vizfakes.py)."""

import sys
from pathlib import Path

import pytest

from mmplan.config import experiment_from_dict

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the tests import vizfakes

from vizfakes import VIZ_WORLD, make_result


@pytest.fixture
def viz_experiment():
    return experiment_from_dict(VIZ_WORLD, "viz_world.yaml")


@pytest.fixture
def fake_result():
    return make_result()
