"""mmplan.fileio: whole files or nothing, symlinks and devices kept, output paths judged before the work."""

import json
import math
import os
import stat
import threading

import numpy as np
import pytest

from mmplan.errors import ConfigError
from mmplan.fileio import check_output_dir, check_output_file, to_json, write_json_atomic, write_text_atomic


def test_a_failed_write_leaves_the_old_file_and_no_temp(tmp_path):
    target = tmp_path / "r.json"
    target.write_text("old\n")
    with pytest.raises(UnicodeEncodeError):
        write_text_atomic(target, "half \ud800 written")  # fails while writing
    assert target.read_text() == "old\n" and os.listdir(tmp_path) == ["r.json"]


def test_new_files_get_the_usual_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "n.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "n.txt").stat().st_mode) == 0o644  # not mkstemp's 0600


def test_a_symlink_is_followed_and_kept(tmp_path):
    real = tmp_path / "real.txt"
    real.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    write_text_atomic(link, "new")
    assert link.is_symlink() and real.read_text() == "new"


def test_a_fifo_is_written_through(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()), daemon=True)
    reader.start()
    write_json_atomic(fifo, {"a": 1})
    reader.join(10)
    assert got == ['{\n  "a": 1\n}\n'] and stat.S_ISFIFO(fifo.stat().st_mode)


def test_json_is_always_valid_json():
    assert json.loads(to_json({"x": np.float64(1.5), "n": np.int64(3), "v": np.arange(2)})) == {"x": 1.5, "n": 3, "v": [0, 1]}
    for bad in (math.nan, math.inf, -math.inf, np.float64("nan")):  # e.g. the energy of a run that found no path
        text = to_json({"result": {"energy": [1.0, bad]}, "t": (bad,)})
        assert json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in JSON")) == {"result": {"energy": [1.0, None]}, "t": [None]}


def test_output_file_checks(tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "f").write_text("")
    assert check_output_file(tmp_path / "new.json", "--json") == tmp_path / "new.json"
    assert check_output_file(tmp_path / "f", "--json") == tmp_path / "f"  # replaced atomically later
    assert check_output_file("/dev/null", "--json") == type(tmp_path)("/dev/null")
    for path, message in (
        (tmp_path / "d", "is a directory"),
        (tmp_path / "missing" / "x.json", "no such folder"),
        (tmp_path / "f" / "x.json", r"cannot write there \(Not a directory\)"),
        ("", "the path is empty"),
        ("/proc/x.json", "cannot write into '/proc'"),
        (None, "expected a path, got NoneType None"),
    ):
        with pytest.raises(ConfigError, match=message):
            check_output_file(path, "--json")
    assert sorted(os.listdir(tmp_path)) == ["d", "f"]  # the probes left nothing behind


def test_output_dir_checks_create_nothing(tmp_path):
    (tmp_path / "f").write_text("")
    assert check_output_dir(tmp_path / "a" / "b" / "c", "--out") == tmp_path / "a" / "b" / "c"
    assert not (tmp_path / "a").exists()
    with pytest.raises(ConfigError, match="a file, expected a folder"):
        check_output_dir(tmp_path / "f", "--out")
    with pytest.raises(ConfigError, match=r"is a file, expected a folder"):
        check_output_dir(tmp_path / "f" / "sub", "--out")
    with pytest.raises(ConfigError, match="cannot write into '/proc'"):
        check_output_dir("/proc/mmplan/out", "--out")
    assert os.listdir(tmp_path) == ["f"]
