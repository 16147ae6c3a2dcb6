import argparse
import json
import math
import sqlite3

import pytest

from mmplan.bench.cli import register
from mmplan.bench.convergence import Study, fastest_within, format_study, group_settings, plot_study
from mmplan.errors import ConfigError


def _main(argv) -> int:
    parser = argparse.ArgumentParser(prog="mmplan")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_register_adds_the_commands():
    parser = argparse.ArgumentParser(prog="mmplan")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    assert {"bench", "sweep"} <= set(sub.choices)
    bench = sub.choices["bench"]
    (bsub,) = [a for a in bench._actions if isinstance(a, argparse._SubParsersAction)]
    assert set(bsub.choices) == {"table1", "compare", "convergence"}
    args = parser.parse_args(["sweep", "s.yaml", "--scheduler", "tcp://h:1", "--workers", "3", "--out", "d"])
    assert (args.spec, args.scheduler, args.workers, args.out) == ("s.yaml", "tcp://h:1", 3, "d")


@pytest.mark.slow  # end to end: a few to 15 s
def test_table1_then_convergence_end_to_end(tmp_path, small_yaml, write_spec, capsys):
    table = tmp_path / "t1.json"
    assert _main(["bench", "table1", str(small_yaml), "--spacing", "0.5", "--json", str(table)]) == 0
    out = capsys.readouterr().out
    data = json.loads(table.read_text())
    assert "Table I, small" in out and "9892" in out and "speed-up" in out
    for method in ("mm_prm", "grid"):
        run = data[method]
        assert run["status"] == "solved" and run["nodes"] == run["walk_nodes"] + run["fly_nodes"]
        assert f"{run['nodes']}" in out and f"{run['energy_J']:.1f}" in out
    assert data["speedup"] == pytest.approx(data["grid"]["total_s"] / data["mm_prm"]["total_s"])

    spec = write_spec(tmp_path, small_yaml, [40, 80], 2)
    spec.write_text(spec.read_text() + "\n")
    results, plots = tmp_path / "res", tmp_path / "plots"
    code = _main(["bench", "convergence", "--spec", str(spec), "--results", str(results), "--grid-json", str(table),
                  "--plots", str(plots), "--json", str(tmp_path / "study.json"), "--workers", "1", "--no-progress"])
    assert code == 0
    study = json.loads((tmp_path / "study.json").read_text())
    assert study["grid_energy_J"] == data["grid"]["energy_J"]
    assert [s["seeds"] for s in study["settings"]] == [2, 2]
    for name in ("energy_vs_time.png", "energy_vs_nodes.png"):
        assert (plots / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "argv, message",
    [
        (["bench", "table1", "--spacing", "-0.25"], "--spacing -0.25: must be > 0"),
        (["bench", "table1", "--z-max", "0"], "--z-max 0.0: must be > 0"),
        (["bench", "compare", "--seeds", "0"], "--seeds 0: must be >= 1"),
        (["bench", "compare", "--planners", "mm_prm,rrt"], "unknown planner 'rrt'"),
        (["bench", "table1", "nope.yaml"], "nope.yaml: no such file"),
        (["sweep", "configs/sweeps/tiny.yaml", "--scheduler", "localhost:8786"], "expected an address like tcp://HOST:PORT"),
    ],
)
def test_bad_options_are_config_errors(argv, message):
    with pytest.raises(ConfigError, match=message):
        _main(argv)


def test_compare_writes_an_ompl_benchmark_log(tmp_path, small_yaml, capsys):
    from ompl._benchmark_statistics import readBenchmarkLog

    log, js = tmp_path / "cmp.log", tmp_path / "cmp.json"
    argv = ["bench", "compare", str(small_yaml), "--seeds", "2", "--planners", "mm_prm,mm_prm_fly,prm_star,rrt_star",
            "--time", "0.3", "--log", str(log), "--json", str(js)]
    assert _main(argv) == 0
    runs = json.loads(js.read_text())["runs"]
    assert len(runs) == 8
    mm = [r for r in runs if r["planner"] == "mm_prm"]
    assert all(r["solved"] for r in mm) and all(r["walk_m"] > 0 for r in mm)
    assert all(r["walk_m"] == 0 for r in runs if r["planner"] in ("mm_prm_fly", "rrt_star") and r["solved"])
    db = tmp_path / "cmp.db"
    readBenchmarkLog(str(db), [str(log)], moveitformat=False)
    con = sqlite3.connect(db)
    names = [n for (n,) in con.execute("select name from plannerConfigs order by id")]
    assert names == ["geometric_MM-PRM", "geometric_MM-PRM-flight-only", "geometric_PRMstar", "geometric_RRTstar"]
    rows = con.execute("select p.name, r.seed, r.energy_J, r.solved from runs r join plannerConfigs p on r.plannerid = p.id").fetchall()
    assert len(rows) == 8
    from mmplan.bench.compare import OMPL_NAMES

    logged = {(name, seed): (energy, solved) for name, seed, energy, solved in rows}
    for run in runs:
        energy, solved = logged[(OMPL_NAMES[run["planner"]], run["seed"])]
        assert bool(solved) == run["solved"]
        if run["solved"]:
            assert energy == pytest.approx(run["energy_J"], rel=1e-6)


def _record(radius, n, seed, energy, total_s):
    return {
        "planner": {"radius": radius, "walk_nodes": n, "fly_nodes": n, "seed": seed},
        "status": "solved" if energy is not None else "no_path",
        "energy_J": energy,
        "timing_s": {"total": 2 * total_s, "cpu": total_s},
        "roadmap": {"edges": 10 * n},
    }


def test_convergence_groups_and_picks_the_fastest_within_tolerance(tmp_path):
    grid = 1000.0
    records = [
        _record(2, 50, 0, 1100.0, 0.1), _record(2, 50, 1, 1080.0, 0.3),   # 9% above: out
        _record(4, 50, 0, 1005.0, 0.2), _record(4, 50, 1, None, 0.2),     # one seed unsolved: out
        _record(4, 300, 0, 1004.0, 1.0), _record(4, 300, 1, 1010.0, 1.2),  # +0.7%: in, slower
        _record(6, 100, 0, 1009.0, 0.5), _record(6, 100, 1, 1001.0, 0.7),  # +0.5%: in, fastest
    ]
    settings = group_settings(records, grid, 0.01)
    by = {(s.radius_m, s.nodes_per_mode): s for s in settings}
    s = by[(2.0, 50)]
    assert s.energy_mean_J == pytest.approx(1090.0) and s.energy_std_J == pytest.approx(math.sqrt(200.0))
    assert s.time_mean_s == pytest.approx(0.2) and s.gap_mean == pytest.approx(0.09)
    assert by[(4.0, 50)].solved == 1 and by[(4.0, 50)].within_tolerance_fraction == 0.5
    assert [(w.radius_m, w.nodes_per_mode) for w in fastest_within(settings, 0.01)] == [(6.0, 100), (4.0, 300)]
    study = Study("synthetic", grid, 50.0, 0.01, tuple(settings))
    text = format_study(study)
    assert "fastest within 1% of the grid: R = 6 m, N_w = N_f = 100" in text and "83.3x faster" in text
    none = Study("synthetic", 900.0, None, 0.01, tuple(group_settings(records, 900.0, 0.01)))
    assert "no setting reaches within 1%" in format_study(none)
    assert len(plot_study(study, tmp_path)) == 2
    with pytest.raises(ValueError, match="walk_nodes 50 != fly_nodes 60"):
        group_settings([dict(records[0], planner=dict(records[0]["planner"], fly_nodes=60))], grid)
