import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mmplan.bench.sweep import expand_cells, load_results, load_spec, read_result, run_sweep
from mmplan.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def test_spec_expands_crossed_tied_and_seeded(tmp_path, small_yaml):
    spec_path = tmp_path / "s.yaml"
    spec_path.write_text(
        f"name: s\nbase: {small_yaml}\nset: [planner.radius=3]\n"
        "grid: {planner.walk_nodes: [10, 20, 30], planner.radius: [1.5, 2.5]}\n"
        "tie: {planner.fly_nodes: planner.walk_nodes}\nseeds: [4, 7]\n"
    )
    spec, base = load_spec(spec_path)
    cells = expand_cells(spec, base)
    assert len(cells) == 3 * 2 * 2
    assert len({c.cell_id for c in cells}) == len(cells) == len({c.file_name for c in cells})
    for c in cells:
        p = c.experiment["planner"]
        assert p["walk_nodes"] == p["fly_nodes"] == c.params["planner.walk_nodes"]
        assert p["radius"] == c.params["planner.radius"]  # the grid wins over the fixed set
        assert p["seed"] in (4, 7)
    # a changed base experiment gives new cell ids (no stale reuse)
    small_yaml.write_text(small_yaml.read_text().replace("max: [6, 6, 3]", "max: [6, 6, 4]").replace("- 3\n", "- 4\n", 1))
    assert {c.cell_id for c in expand_cells(spec, base)}.isdisjoint({c.cell_id for c in cells})


@pytest.mark.parametrize(
    "body, message",
    [
        ("name: s\nbase: B\ngrid: {planner.walk_nodes: [10]}\nextra: 1\n", "unknown key 'extra' (valid: base, grid, name, out, seeds, set, tie)"),
        ("name: s\nbase: B\ngrid: {planner.walk_nodes: []}\n", "has no values"),
        ("name: s\nbase: B\ngrid: {planner.walk_nodes: [1]}\ntie: {planner.fly_nodes: planner.radius}\n", "not a grid key"),
        ("name: s\nbase: B\ngrid: {planner.seed: [1]}\n", "planner.seed is set by 'seeds'"),
        ("name: s\nbase: B\ngrid: {planner.walk_nodes: [1]}\nseeds: 0\n", "seeds = 0"),
        ("base: B\n", "missing required field 'name'"),
        ("- 1\n", "expected a YAML mapping"),
    ],
)
def test_bad_spec_is_a_one_line_config_error(tmp_path, small_yaml, body, message):
    path = tmp_path / "bad.yaml"
    path.write_text(body.replace("B", str(small_yaml)))
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")) as err:
        run_sweep(path, tmp_path / "out", progress=False)
    assert "\n" not in str(err.value)


def test_bad_override_value_names_the_field(tmp_path, small_yaml, write_spec):
    path = write_spec(tmp_path, small_yaml, [-5], 1)
    with pytest.raises(ConfigError, match=r"planner.walk_nodes = -5"):
        run_sweep(path, tmp_path / "out", progress=False)


def test_a_cell_that_raises_is_reported_and_the_others_finish(tmp_path, small_yaml, capsys):
    from mmplan.cli import main

    spec = tmp_path / "s.yaml"
    # [3, 3, 0] is inside the wall: that cell's query raises WorldError in the worker
    spec.write_text(f"name: s\nbase: {small_yaml}\ngrid: {{start.position: [[1.0, 1.0, 0.0], [3.0, 3.0, 0.0]]}}\n")
    out = tmp_path / "out"
    code = main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--no-progress"])
    captured = capsys.readouterr()
    assert code == 1
    assert "2 cells, 1 run now, 0 already done, 1 failed" in captured.out
    assert "failed: position-[3.0, 3.0, 0.0]_seed-0-" in captured.err and "WorldError: start.position = [3.0, 3.0, 0.0] (walk): in collision" in captured.err
    (record,) = load_results(out)
    assert record["params"]["start.position"] == [1.0, 1.0, 0.0] and record["status"] == "solved"


def test_cell_files_stay_in_the_result_folder(tmp_path, small_yaml):
    spec_path = tmp_path / "s.yaml"
    spec_path.write_text(f"name: s\nbase: {small_yaml}\ngrid: {{simulation.output_dir: ['../../escaped', '{'x' * 400}']}}\n")
    spec, base = load_spec(spec_path)
    names = [c.file_name for c in expand_cells(spec, base)]
    assert all("/" not in n and len(n) < 200 for n in names)
    assert names[0].startswith("output_dir-.._.._escaped_seed-0-")


def test_cell_results_are_renamed_into_place_complete(tmp_path, small_yaml, write_spec, monkeypatch):
    renames = []
    real_replace = os.replace

    def replace(src, dst):
        src, dst = Path(src), Path(dst)
        renames.append((src, dst, read_result(src) is not None or dst.name == "sweep.json"))
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    out = tmp_path / "out"
    report = run_sweep(write_spec(tmp_path, small_yaml, [30, 40], 1), out, workers=1, progress=False)
    assert report.complete and report.ran == 2
    cells = sorted(p for p in out.glob("*.json") if p.name != "sweep.json")
    arrived = {dst: (src, complete) for src, dst, complete in renames}
    for path in cells:
        src, complete = arrived[path]
        assert src.parent == out and src != path and complete  # a whole record, moved in one step
        assert not src.exists()
    assert sorted(p.name for p in out.iterdir()) == sorted([p.name for p in cells] + ["sweep.json"])


@pytest.mark.slow
def test_rerun_skips_finished_cells(tmp_path, small_yaml, write_spec):
    spec = write_spec(tmp_path, small_yaml, [40, 60], 2)
    out = tmp_path / "out"
    first = run_sweep(spec, out, workers=2, progress=False)
    assert first.complete and first.ran == 4 and first.skipped == 0
    records = load_results(out)
    assert len(records) == 4 and all(r["status"] in ("solved", "no_path") for r in records)
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.glob("*.json") if p.name != "sweep.json"}
    second = run_sweep(spec, out, workers=2, progress=False)
    assert second.ran == 0 and second.skipped == 4 and second.complete
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.json") if p.name != "sweep.json"} == mtimes
    # a lost (or half-written) cell file is run again, and only that one
    victim = sorted(p for p in out.glob("*.json") if p.name != "sweep.json")[0]
    victim.write_text('{"schema": 1, "cell_id": ')
    third = run_sweep(spec, out, workers=1, progress=False)
    assert third.ran == 1 and third.skipped == 3
    assert read_result(victim)["cell_id"][:10] in victim.name


@pytest.mark.slow  # end to end: a few to 15 s
def test_sweep_survives_a_killed_worker(tmp_path, small_yaml, write_spec):
    spec = write_spec(tmp_path, small_yaml, [80, 120, 160, 200], 2)
    out = tmp_path / "out"
    killed = []

    def killer():
        deadline = time.time() + 60
        while time.time() < deadline and not killed:
            done = [p for p in out.glob("*.json") if p.name != "sweep.json"] if out.exists() else []
            children = multiprocessing.active_children()
            if done and children:
                os.kill(children[0].pid, signal.SIGKILL)
                killed.append(children[0].pid)
                return
            time.sleep(0.02)

    thread = threading.Thread(target=killer)
    thread.start()
    report = run_sweep(spec, out, workers=2, progress=False)
    thread.join()
    assert killed, "no worker was running to kill"
    assert report.pool_restarts >= 1
    assert report.complete and not report.failed
    assert len(load_results(out)) == 8


@pytest.mark.slow  # end to end: a few to 15 s
def test_killed_run_loses_nothing_finished(tmp_path, small_yaml, write_spec):
    spec = write_spec(tmp_path, small_yaml, [60, 90, 120, 150, 180, 210], 2)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "mmplan.bench", "sweep", str(spec), "--out", str(out), "--workers", "1", "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        while time.time() < deadline:
            if len([p for p in out.glob("*.json") if p.name != "sweep.json"]) >= 2:
                break
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers, mid-run
    finally:
        proc.wait(timeout=30)
    files = [p for p in out.glob("*.json") if p.name != "sweep.json"]
    assert 2 <= len(files) < 12
    assert all(read_result(p) is not None for p in files)  # every visible file is a complete record
    before = {p.name for p in files}
    report = run_sweep(spec, out, workers=2, progress=False)
    assert report.skipped == len(before) and report.ran == 12 - len(before) and report.complete
    assert {p.name for p in out.glob("*.json")} >= before
