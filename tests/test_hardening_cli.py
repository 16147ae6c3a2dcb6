"""Every command: bad input or a bad output path is exit 2, one line on stderr, and nothing written, before any work."""

import json
import os
import stat
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

from mmplan.cli import main

SMALL = {
    "world": {
        "bounds": {"min": [0, 0, 0], "max": [6, 6, 3]},
        "boxes": [{"name": "wall", "center": [3.0, 3.0, 0.5], "size": [0.5, 6.0, 1.0]}],
    },
    "start": {"position": [1.0, 1.0, 0.0], "mode": "walk"},
    "goal": {"position": [5.0, 5.0, 0.0], "mode": "walk"},
    "planner": {"walk_nodes": 40, "fly_nodes": 40, "radius": 2.5, "seed": 0},
}
BAD = ["--set", "robot.safety_margin_m=.inf"]
BAD_MESSAGE = "robot.safety_margin_m = inf: Input should be a finite number"


def cli(capsys, *argv) -> tuple[int, str, str]:
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse's own exits (--help, --version, usage errors)
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def work(tmp_path, monkeypatch):
    """A working folder with an experiment and sweep specs; planning, simulating and calibrating fail the test if they start."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    exp = cwd / "small.yaml"
    exp.write_text(yaml.safe_dump(SMALL))
    spec = cwd / "spec.yaml"
    spec.write_text(yaml.safe_dump({"name": "s", "base": str(exp), "grid": {"planner.walk_nodes": [20]}}))
    bad_spec = cwd / "bad_spec.yaml"
    bad_spec.write_text(yaml.safe_dump({"name": "s", "base": str(exp), "set": BAD[1:], "grid": {"planner.walk_nodes": [20]}}))
    (cwd / "a_file").write_text("keep me\n")
    (cwd / "a_dir").mkdir()

    def started(*args, **kwargs):
        raise AssertionError("the work started before the input was checked")

    import mmplan.bench.compare
    import mmplan.bench.sweep
    import mmplan.bench.table1
    import mmplan.costs.calibrate
    import mmplan.planner
    import mmplan.sim.tracking

    for module, name in (
        (mmplan.planner, "plan"), (mmplan.planner.MultiModalPlanner, "build"), (mmplan.sim.tracking, "simulate_experiment"),
        (mmplan.costs.calibrate, "run_calibration"), (mmplan.costs.calibrate, "calibrate_costs"), (mmplan.bench.table1, "run_table1"),
        (mmplan.bench.table1, "run_grid"), (mmplan.bench.compare, "run_compare"), (mmplan.bench.sweep, "run_cell"),
    ):
        monkeypatch.setattr(module, name, started)
    before = _tree(tmp_path)
    return SimpleNamespace(cwd=cwd, exp=exp, spec=spec, bad_spec=bad_spec, root=tmp_path, before=before)


def _tree(root: Path) -> dict:
    return {str(p.relative_to(root)): (p.is_dir(), p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


def _refused(capsys, work, argv, message):
    code, out, err = cli(capsys, *argv)
    assert code == 2, (code, out, err)
    assert err.count("\n") == 1 and err.startswith("mmplan: error: ") and "Traceback" not in err, err
    assert message in err, err
    assert _tree(work.root) == work.before, "something was written"


COMMANDS_WITH_AN_EXPERIMENT = [
    ["plan", "{exp}", "--json", "o.json"],
    ["compare", "{exp}", "--json", "o.json"],
    ["view", "{exp}", "--html", "o.html"],
    ["simulate", "{exp}"],
    ["simulate", "{exp}", "--out", "sim"],
    ["run", "{exp}"],
    ["figures", "{exp}", "--out", "figs"],
    ["costs", "calibrate", "{exp}", "--out", "table.yaml"],
    ["bench", "table1", "{exp}", "--json", "t1.json"],
    ["bench", "compare", "{exp}", "--json", "c.json", "--log", "c.log"],
]


def _argv(template, work, extra=()):
    return [a.format(exp=work.exp, spec=work.spec, bad_spec=work.bad_spec) for a in template] + list(extra)


@pytest.mark.parametrize("template", COMMANDS_WITH_AN_EXPERIMENT, ids=lambda t: " ".join(t[:2]))
def test_a_bad_experiment_value_stops_every_command(capsys, work, template):
    _refused(capsys, work, _argv(template, work, BAD), BAD_MESSAGE)


@pytest.mark.parametrize("template", [["sweep", "{bad_spec}", "--out", "res"], ["bench", "convergence", "--spec", "{bad_spec}", "--results", "res"]])
def test_a_bad_sweep_cell_stops_the_sweep_commands(capsys, work, template):
    _refused(capsys, work, _argv(template, work), BAD_MESSAGE)


@pytest.mark.parametrize("template", COMMANDS_WITH_AN_EXPERIMENT, ids=lambda t: " ".join(t[:2]))
def test_an_experiment_that_is_not_a_file_stops_every_command(capsys, work, template):
    argv = _argv(template, work)
    argv[argv.index(str(work.exp))] = "/dev/zero"
    _refused(capsys, work, argv, "/dev/zero: not a regular file")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["plan", "{exp}", "--json", "missing/o.json"], "--json 'missing/o.json': no such folder"),
        (["plan", "{exp}", "--json", "a_dir"], "--json 'a_dir': is a directory"),
        (["plan", "{exp}", "--json", ""], "--json '': the path is empty"),
        (["plan", "{exp}", "--json", "/proc/mmplan.json"], "--json '/proc/mmplan.json': cannot write into '/proc'"),
        (["compare", "{exp}", "--json", "missing/o.json"], "--json 'missing/o.json': no such folder"),
        (["view", "{exp}", "--html", "a_dir"], "--html 'a_dir': is a directory"),
        (["simulate", "{exp}", "--out", "a_file"], "--out 'a_file': a file, expected a folder"),
        (["simulate", "{exp}", "--out", "a_file/sub"], "--out 'a_file/sub': "),
        (["simulate", "{exp}", "--set", "simulation.output_dir=a_file"], "simulation.output_dir 'a_file/small': "),
        (["simulate", "{exp}", "--set", "name=../escaped"], "name = '../escaped': must be a plain name"),
        (["simulate", "{exp}", "--set", "name=/tmp/abs"], "name = '/tmp/abs': must be a plain name"),
        (["run", "{exp}", "--out", "a_file"], "--out 'a_file': a file, expected a folder"),
        (["run", "{exp}", "--set", "name=.."], "name = '..': must be a plain name"),
        (["simulate", "{exp}", "--set", "costs.mass_kg=5.0"], "costs.mass_kg"),
        (["run", "{exp}", "--set", "costs.mass_kg=5.0"], "costs.mass_kg"),
        (["figures", "{exp}", "--out", "a_file"], "--out 'a_file': a file, expected a folder"),
        (["figures", "{exp}", "--trajectory", "missing.npz"], "--trajectory 'missing.npz': no such file"),
        (["figures", "{exp}", "--trajectory", "a_dir"], "--trajectory 'a_dir': not a regular file"),
        (["costs", "calibrate", "--out", "/proc/table.yaml"], "--out '/proc/table.yaml': cannot write into '/proc'"),
        (["costs", "calibrate", "--out", "a_dir"], "--out 'a_dir': is a directory"),
        (["costs", "calibrate", "--set", "costs.walk_power_W=3"], "without an experiment file only model.* fields can be set"),
        (["costs", "calibrate", "--set", "model.mass_kg=abc"], "model.mass_kg = 'abc'"),
        (["costs", "calibrate", "--set", "model.mas_kg=5"], "unknown key 'mas_kg' in model (did you mean 'mass_kg'?)"),
        (["bench", "table1", "{exp}", "--json", "missing/t.json"], "--json 'missing/t.json': no such folder"),
        (["bench", "compare", "{exp}", "--log", "a_dir"], "--log 'a_dir': is a directory"),
        (["bench", "convergence", "--spec", "{spec}", "--results", "a_file"], "--results 'a_file': a file, expected a folder"),
        (["bench", "convergence", "--spec", "{spec}", "--json", "missing/s.json"], "--json 'missing/s.json': no such folder"),
        (["bench", "convergence", "--spec", "{spec}", "--tolerance", "nan"], "--tolerance nan"),
        (["sweep", "{spec}", "--out", "a_file"], "--out 'a_file': a file, expected a folder"),
        (["sweep", "{spec}", "--workers", "1000000"], "--workers 1000000: must be in 1..256"),
        (["bench", "compare", "{exp}", "--ompl-seed", "-1"], "--ompl-seed -1: must be in 0..4294967295"),
        (["sweep", "a_dir"], "a_dir: is a directory, expected a sweep spec"),
        (["sweep", "{exp}", "--out", "res"], "unknown key"),
        (["plan", "{exp}", "--modes", ","], "--modes ',': use walk, fly or walk,fly"),
    ],
)
def test_bad_paths_and_options_are_refused_before_any_work(capsys, work, argv, message):
    _refused(capsys, work, _argv(argv, work), message)


def test_a_sweep_spec_name_cannot_leave_the_results_folder(capsys, work):
    work.spec.write_text(yaml.safe_dump({"name": "../../escaped", "base": str(work.exp), "grid": {"planner.walk_nodes": [20]}}))
    work.before = _tree(work.root)
    _refused(capsys, work, ["sweep", work.spec], "name = '../../escaped': must be a plain name")


def test_argparse_errors_are_one_line_exit_2(capsys, work):
    _refused(capsys, work, ["bench", "compare", "--seeds", "abc"], "argument --seeds: invalid int value: 'abc'")
    _refused(capsys, work, ["plan"], "the following arguments are required: experiment")


def test_version(capsys):
    code, out, _ = cli(capsys, "--version")
    assert code == 0 and out.startswith("mmplan ") and out.split()[1][0].isdigit()


def test_a_bug_is_one_line_saying_so_and_the_traceback_only_with_debug(capsys, work, monkeypatch):
    import mmplan.cli

    def broken(experiment, args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(mmplan.cli, "_plan", broken)
    code, _, err = cli(capsys, "plan", work.exp)
    assert code == 3 and err.count("\n") == 1 and "Traceback" not in err
    assert "internal error: RuntimeError at test_hardening_cli.py:" in err and "boom" in err and "bug in mmplan" in err and "--debug" in err
    code, _, err = cli(capsys, "plan", work.exp, "--debug")
    assert code == 3 and "Traceback (most recent call last)" in err and "RuntimeError: boom" in err


def test_calibrate_without_an_experiment_applies_model_overrides_and_writes_a_user_file(capsys, work, monkeypatch):
    import mmplan.costs.calibrate as calibrate

    seen = {}

    def fake_run(model, out, power_model):
        seen.update(model=model, out=out, power_model=power_model)
        return "report"

    monkeypatch.setattr(calibrate, "run_calibration", fake_run)
    monkeypatch.setattr(calibrate, "format_report", lambda report: "calibrated")
    code, out, err = cli(capsys, "costs", "calibrate", "--set", "model.mass_kg=5.5", "--set", "model.rotor.diameter_m=0.3")
    assert code == 0, err
    assert seen["model"].mass_kg == 5.5 and seen["model"].rotor.diameter_m == 0.3
    assert seen["power_model"] is None  # no experiment: the default power model
    assert Path(seen["out"]) == Path("cost_table.yaml") and "pass its values under costs:" in out
    assert os.path.realpath(seen["out"]) != os.path.realpath(calibrate.DEFAULT_TABLE)


# ------------------------------------------------------- real runs: devices, symlinks, valid JSON


def run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "mmplan.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=300)


def _strict_json(text: str):
    def refuse(name):
        raise ValueError(f"{name} in JSON")

    return json.loads(text, parse_constant=refuse)


def test_json_through_a_symlink_and_into_dev_null(tmp_path):
    exp = tmp_path / "small.yaml"
    exp.write_text(yaml.safe_dump(SMALL))
    target = tmp_path / "real.json"
    target.write_text("old\n")
    os.chmod(target, 0o640)
    link = tmp_path / "link.json"
    link.symlink_to(target)
    proc = run("plan", exp, "--json", link, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert link.is_symlink() and _strict_json(target.read_text())["status"] == "solved"
    assert stat.S_IMODE(target.stat().st_mode) == 0o640  # the file keeps its permissions
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    proc = run("plan", exp, "--json", "/dev/null", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)  # written through, not replaced by a regular file


def test_compare_quotes_the_papers_env_a_numbers_only_for_env_a(tmp_path):
    exp = tmp_path / "small.yaml"
    exp.write_text(yaml.safe_dump(SMALL))
    out = tmp_path / "c.json"
    proc = run("compare", exp, "--json", out, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "saves" in proc.stdout and "paper" not in proc.stdout
    assert set(_strict_json(out.read_text())) == {"multi-modal", "flight only", "walking only"}


def test_force_reaches_mmplan_plan(capsys, work, monkeypatch):
    import mmplan.planner

    seen = []

    def fake_plan(experiment, **kwargs):
        seen.append(kwargs.get("force", False))
        raise KeyboardInterrupt  # stop there: only the plumbing is under test

    monkeypatch.setattr(mmplan.planner, "plan", fake_plan)
    for command in (["plan"], ["compare"], ["simulate"], ["run"], ["view"], ["figures"]):
        assert cli(capsys, *command, work.exp, "--force")[0] == 130
        assert cli(capsys, *command, work.exp)[0] == 130
    assert seen == [True, False] * 6
