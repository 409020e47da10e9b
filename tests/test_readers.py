"""The native readers never take the process down, read only regular files, and treat rows
written twice as repeats, not as time running backwards (issue 26's reader class); the
install hint works from where the package runs (issue 27)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from glider_ocp.calibration.fileunits import install_hint
from glider_ocp.calibration.formats import read_record
from glider_ocp.calibration.records import comet_dvl_path
from glider_ocp.calibration.slocum import check_header
from glider_ocp.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
DBD = ROOT / "tests" / "data" / "real" / "slocum_comet_2019" / "comet-2019-218-00-034.dbd"


def _cli(*args, timeout=120):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "glider_ocp", *args], capture_output=True,
                          text=True, timeout=timeout, env=env, cwd=ROOT)


def _damaged_dbd(tmp_path, old: bytes, new: bytes) -> Path:
    data = DBD.read_bytes()
    assert old in data
    out = tmp_path / "bad.dbd"
    out.write_bytes(data.replace(old, new, 1))
    shutil.copytree(DBD.parent / "cac", tmp_path / "cac")
    return out


@pytest.mark.parametrize(("old", "new", "words"), [
    # -7 segfaulted inside dbdreader (exit 139, empty stderr)
    (b"sensors_per_cycle:    2142", b"sensors_per_cycle:    -7", "sensors_per_cycle = '-7'"),
    (b"sensors_per_cycle:    2142", b"sensors_per_cycle:    10", "state_bytes_per_cycle"),
    (b"sensor_list_crc:    1f35be3b", b"sensor_list_crc:    ../../xx", "hexadecimal"),
    (b"num_ascii_tags:    14", b"num_ascii_tags:    99", "num_ascii_tags = '99'"),
])
def test_a_damaged_slocum_header_is_one_line_exit_2(tmp_path, old, new, words):
    pytest.importorskip("dbdreader")
    bad = _damaged_dbd(tmp_path, old, new)
    r = _cli("fit", "--data", str(bad), "--cac", str(tmp_path / "cac"))
    err = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(err) == 1 and words in err[0], (r.returncode, r.stderr)


def test_the_real_header_passes_the_check():
    head = check_header(DBD)
    assert head["sensors_per_cycle"] == "2142" and head["sensor_list_crc"] == "1f35be3b"


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    r = _cli("fit", "--data", str(fifo), timeout=60)  # blocked forever before
    assert r.returncode == 2 and "FIFO" in r.stderr and len(r.stderr.splitlines()) == 1
    with pytest.raises(InputError, match="only regular files"):
        read_record(str(fifo))


def test_a_fifo_in_the_header_cache_is_refused(tmp_path):
    pytest.importorskip("dbdreader")
    bad = _damaged_dbd(tmp_path, b"dbd_label:", b"dbd_label:")  # the file as it is
    (tmp_path / "cac" / "1f35be3b.cac").unlink()
    os.mkfifo(tmp_path / "cac" / "1f35be3b.cac")
    r = _cli("fit", "--data", str(bad), "--cac", str(tmp_path / "cac"), timeout=60)
    assert r.returncode == 2 and "FIFO" in r.stderr and "--cac" in r.stderr


def _comet_lines():
    return comet_dvl_path().read_text(encoding="utf-8").splitlines()


def test_rows_written_twice_are_dropped_with_a_note(tmp_path):
    lines = _comet_lines()
    f = tmp_path / "twice.csv"
    f.write_text("\n".join([*lines, *lines[1:]]) + "\n", encoding="utf-8")
    rec, once = read_record(str(f)), read_record(str(comet_dvl_path()))
    n = len(lines) - 1
    assert rec.mask_counts["duplicate"] == n and rec.mask_counts["time_not_increasing"] == 0
    assert any("repeat earlier rows exactly" in s for s in rec.notes)
    np.testing.assert_array_equal(rec.time[rec.valid], once.time[once.valid])


def test_equal_times_with_different_values_are_refused(tmp_path):
    lines = _comet_lines()
    head = lines[0].split(",")
    j = head.index("pitch_deg")
    row = lines[200].split(",")
    row[j] = f"{float(row[j]) + 1.0:.3f}"
    f = tmp_path / "clash.csv"
    f.write_text("\n".join([*lines[:201], ",".join(row), *lines[201:]]) + "\n",
                 encoding="utf-8")
    with pytest.raises(InputError, match=r"same time .* with different values"):
        read_record(str(f))


def test_the_install_hint_fits_a_source_tree():
    # run from this clone: the hint names the tree (pip install "<root>[data]"), which works
    # from any folder; an installed package gets the registry name
    hint = install_hint("data")
    assert "[data]" in hint and (str(ROOT) in hint or '".[data]"' in hint), hint


SG1 = ROOT / "tests" / "data" / "real" / "seaglider_sg005" / "p0050001_20080606.nc"


# refusals of files the readers read whole: in-process (the process-level cases, a crash or
# a block inside a native reader, run the command as a process, above)
def test_speed_og1_without_out_is_refused_not_silent(capfd):
    pytest.importorskip("xarray")
    from glider_ocp.app.cli import main

    code = main(["speed", "--data", str(SG1), "--format", "og1"])
    err = capfd.readouterr().err
    assert code == 2 and "--format og1" in err and "--out" in err


def test_vehicle_from_a_slocum_record_advises_what_works(capfd):
    pytest.importorskip("dbdreader")
    from glider_ocp.app.cli import main

    code = main(["vehicle", "--from-data", str(DBD)])
    err = capfd.readouterr().err
    assert code == 2 and err.startswith("glider-ocp: --from-data"), err
    # the advice is a command that works on this record, not "give --vehicle"
    assert "give --vehicle" not in err and "--vehicle slocum_g2 --write-vehicle" in err
