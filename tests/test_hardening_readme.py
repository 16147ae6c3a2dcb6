"""The README's Python example runs as written."""

import re

import pytest

from tests.conftest import ROOT


@pytest.mark.slow
def test_the_readme_python_example_runs(monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    example = next(b for b in blocks if "mmplan.load_experiment" in b and "planner.query" in b)
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(example, "README.md", "exec"), namespace)
    assert namespace["result"].solved and namespace["flight_only"].solved
    assert namespace["flight_only"].energy_J > namespace["result"].energy_J
    printed = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in printed[1:]] == ["solved", "solved"]  # both goals of the many-query loop
