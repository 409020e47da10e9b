"""The one writer of user files: full precision, atomic runs, locks, the user's umask."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from glider_ocp.app.cli import main
from glider_ocp.app.files import RECORD, output_transaction, write_csv, write_json, write_text
from glider_ocp.errors import InputError


def test_csv_round_trips_float64(tmp_path):
    t = 1.4667e9 + np.array([0.0, 0.123456, 3599.999999, 1e-6])
    x = np.array([np.pi, -1e-300, 1.0, np.nan])
    write_csv(tmp_path / "a.csv", {"time_s": t, "x": x})
    back = np.genfromtxt(tmp_path / "a.csv", delimiter=",", names=True)
    assert np.array_equal(back["time_s"], t)  # bit for bit: unix times keep microseconds
    assert np.array_equal(back["x"][:3], x[:3]) and np.isnan(back["x"][3])
    assert (tmp_path / "a.csv").read_text().splitlines()[1].startswith("1466700000,")


def test_label_columns_are_text_and_quoted(tmp_path):
    import csv

    write_csv(tmp_path / "l.csv", {"output": ["a", 'b,"c"'], "x": [1.5, 2.0]})
    rows = list(csv.reader((tmp_path / "l.csv").open()))
    assert rows == [["output", "x"], ["a", "1.5"], ['b,"c"', "2"]]


def test_unequal_columns_are_refused(tmp_path):
    with pytest.raises(ValueError, match="unequal"):
        write_csv(tmp_path / "a.csv", {"a": [1, 2], "b": [1]})


def test_a_failed_run_leaves_earlier_outputs_byte_identical(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    with output_transaction(out):  # an earlier run's output
        write_text(out / "a.csv", "old a\n")
    (out / "user.txt").write_text("mine\n")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    for exc in (InputError("bad"), KeyboardInterrupt(), RuntimeError("boom")):
        with pytest.raises(type(exc)), output_transaction(out):
            write_csv(out / "a.csv", {"x": [1.0]})
            write_json(out / "b.json", {"status": "ok"})
            raise exc
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    with output_transaction(out):
        write_csv(out / "a.csv", {"x": [1.0]})
        write_text(out / "sub" / "c.txt", "c")
        assert (out / "a.csv").read_text() == "old a\n"  # not before the run ends
    assert (out / "a.csv").read_text() == "x\n1\n" and (out / "sub" / "c.txt").exists()
    assert (out / "user.txt").read_text() == "mine\n"
    assert sorted(p.name for p in out.iterdir()) == [RECORD, "a.csv", "sub", "user.txt"]


def test_a_file_glider_ocp_did_not_write_is_never_replaced(tmp_path):
    """A user's file of an output's name: the run is refused (exit 2 naming it) and nothing
    moves; files an earlier run wrote are replaced (the folder's record says which)."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "fit.csv").write_text("my own\n")
    with pytest.raises(InputError, match=r"fit\.csv exists and was not written by glider-ocp"):
        with output_transaction(out):
            write_text(out / "fit.csv", "new\n")
            write_text(out / "other.csv", "new\n")
    assert (out / "fit.csv").read_text() == "my own\n" and not (out / "other.csv").exists()
    for text in ("first\n", "second\n"):
        with output_transaction(out):
            write_text(out / "other.csv", text)
        assert (out / "other.csv").read_text() == text


def test_a_failed_run_removes_the_folder_it_created(tmp_path):
    with pytest.raises(RuntimeError), output_transaction(tmp_path / "new" / "out"):
        write_text(tmp_path / "new" / "out" / "a.txt", "a")
        raise RuntimeError
    assert not (tmp_path / "new" / "out").exists()


def test_a_failing_command_writes_nothing(tmp_path, capsys):
    """polar with too few points fails after its folder is named: nothing is left."""
    out = tmp_path / "p"
    assert main(["polar", "--out", str(out), "--points", "5"]) == 2
    assert not out.exists()
    assert main(["hull", "--out", ""]) == 2
    assert "--out" in capsys.readouterr().err


def test_a_second_run_on_a_locked_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys, time\n"
         f"fd = os.open({str(out)!r}, os.O_RDONLY)\nfcntl.flock(fd, fcntl.LOCK_EX)\n"
         "print('locked', flush=True)\ntime.sleep(30)\n"], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        assert main(["hull", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "another glider-ocp run is writing there" in err and len(err.splitlines()) == 1
        assert list(out.iterdir()) == []
    finally:
        holder.kill()
        holder.wait()
    t0 = time.monotonic()
    assert main(["hull", "--out", str(out)]) == 0 and time.monotonic() - t0 < 30
    assert (out / "hull.png").exists()


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_files_get_the_users_umask(tmp_path, mask, mode):
    old = os.umask(mask)
    try:
        write_text(tmp_path / "a.txt", "a")
        with output_transaction(tmp_path / "t"):
            write_text(tmp_path / "t" / "b.txt", "b")
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == mode
    assert (tmp_path / "t" / "b.txt").stat().st_mode & 0o777 == mode
