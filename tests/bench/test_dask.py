"""A small sweep on a real (local) Dask distributed cluster, through the CLI's --scheduler."""

import argparse
import os

import pytest

distributed = pytest.importorskip("distributed")

from mmplan.bench.cli import register  # noqa: E402
from mmplan.bench.sweep import load_results  # noqa: E402


def _main(argv) -> int:
    parser = argparse.ArgumentParser(prog="mmplan")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.mark.slow  # end to end: a few to 15 s
def test_sweep_runs_on_a_local_dask_cluster(tmp_path, small_yaml, write_spec, capsys):
    spec = write_spec(tmp_path, small_yaml, [40, 80], 2)
    out = tmp_path / "out"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            worker_pids = set(client.run(os.getpid).values())
        code = _main(["sweep", str(spec), "--scheduler", cluster.scheduler_address, "--out", str(out), "--no-progress"])
        assert code == 0
        assert "4 run now, 0 already done, 0 failed (dask" in capsys.readouterr().out
        records = load_results(out)
        assert len(records) == 4
        pids = {r["worker"]["pid"] for r in records}
        assert pids <= worker_pids and os.getpid() not in pids  # the cells ran on the cluster's workers
        assert all(r["status"] == "solved" for r in records if r["params"]["planner.walk_nodes"] == 80)
        # the same sweep again: nothing left to run
        assert _main(["sweep", str(spec), "--scheduler", cluster.scheduler_address, "--out", str(out), "--no-progress"]) == 0
        assert "0 run now, 4 already done" in capsys.readouterr().out


def test_unreachable_scheduler_is_a_config_error_and_writes_nothing(tmp_path, small_yaml, write_spec, monkeypatch):
    import socket

    import mmplan.bench.sweep
    from mmplan.errors import ConfigError

    monkeypatch.setattr(mmplan.bench.sweep, "CONNECT_TIMEOUT", "2s")
    with socket.socket() as s:  # a port that nothing listens on (bound, then released)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    spec = write_spec(tmp_path, small_yaml, [40], 1)
    address = f"tcp://127.0.0.1:{port}"
    with pytest.raises(ConfigError, match=f"--scheduler {address}: cannot connect") as err:
        _main(["sweep", str(spec), "--scheduler", address, "--out", str(tmp_path / "o"), "--no-progress"])
    assert "\n" not in str(err.value)
    assert not (tmp_path / "o").exists()
