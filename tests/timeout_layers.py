"""pytest plugin (loaded by pyproject's addopts): time limits by layer.

Every test gets pytest-timeout's global limit (``timeout`` in pyproject); the
long end-to-end runs, marked ``slow``, get SLOW_TIMEOUT_S instead unless
they set their own ``@pytest.mark.timeout``.
"""

import pytest

SLOW_TIMEOUT_S = 1200


def pytest_collection_modifyitems(items):
    for item in items:
        if item.get_closest_marker("slow") is not None and item.get_closest_marker("timeout") is None:
            item.add_marker(pytest.mark.timeout(SLOW_TIMEOUT_S))
