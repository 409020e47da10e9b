"""The slow part of the second hostile corpus (issue 26): real processes stopped by
SIGTERM, SIGHUP and SIGINT at several delays, and a design of a vehicle whose name is a path.
Each case: the exit code, one stderr line, one JSON object, the folder byte-identical (md5 of
every file, hidden ones included). The fast classes are in test_hostile_io.py."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest
from test_hostile_io import _run, _snapshot

ROOT = Path(__file__).resolve().parents[1]


def _signalled(argv, sig, delay, cwd: Path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-m", "glider_ocp", *argv, "--json"], cwd=cwd,
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    p.send_signal(sig)
    out, err = p.communicate(timeout=120)
    return p.returncode, [ln for ln in err.splitlines() if ln.strip()], out.splitlines()


# delays: while CasADi loads, while the problem is built, inside the IPOPT solve
@pytest.mark.parametrize("sig, code, delay", [
    (signal.SIGTERM, 143, 0.6), (signal.SIGTERM, 143, 3.5), (signal.SIGHUP, 129, 2.5),
    (signal.SIGINT, 130, 1.2), (signal.SIGINT, 130, 3.0)])
def test_a_signal_stops_the_run_like_ctrl_c(sig, code, delay, tmp_path):
    """SIGTERM (batch schedulers, timeout), SIGHUP (a closed terminal) and Ctrl-C: exit
    128 + the signal, one stderr line, one JSON object (status interrupted), the folder
    byte-identical and no staging folder left."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "mine.txt").write_text("the user's")
    before = _snapshot(tmp_path)
    rc, err, lines = _signalled(["optimize", "--problem", "sizing", "--out", "o"], sig,
                                delay, tmp_path)
    assert rc == code, (rc, err)
    assert len(err) == 1 and f"interrupted ({signal.Signals(sig).name})" in err[0], err
    assert len(lines) == 1 and json.loads(lines[0])["status"] == "interrupted"
    assert _snapshot(tmp_path) == before


def test_a_signalled_sweep_keeps_only_its_checkpoints(tmp_path):
    """A sweep stopped by SIGTERM: no results, no staging; the chunks done stay checkpointed
    (hidden, for --resume, as the README says); stopped before any chunk: nothing at all."""
    args = ["sweep", "--problem", "glide", "--param", "target_speed_kn=0.5:1:2",
            "--workers", "1", "--out", "s"]
    rc, err, lines = _signalled(args, signal.SIGTERM, 1.5, tmp_path)
    assert rc == 143 and len(err) == 1 and len(lines) == 1, err
    left = _snapshot(tmp_path)
    # 1.5 s is before the first chunk on a loaded machine, after it on a quick one (an
    # installed package's start): either nothing, or only the hidden checkpoints
    hidden = "s/.glider-ocp-sweep/"
    assert all(k in ("s/", hidden) or k.startswith(hidden) for k in left), left
    chunks = [k for k in left if k.startswith(hidden + "chunk-")]
    if left:
        assert chunks and hidden + "study.json" in left, left
        for k in chunks:
            json.loads((tmp_path / k).read_text())  # each chunk whole, not half-written


def test_a_sweep_signalled_after_its_first_chunk_keeps_that_chunk(tmp_path):
    """SIGTERM once the first chunk is checkpointed: exit 143, the chunk and the study stay
    (hidden, for --resume), no results and no staging folder."""
    args = ["sweep", "--problem", "glide", "--param", "target_speed_kn=0.5:1:200",
            "--chunk", "20", "--workers", "1", "--out", "s", "--json"]  # 10 chunks
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-m", "glider_ocp", *args], cwd=tmp_path, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    hidden = tmp_path / "s" / ".glider-ocp-sweep"
    t0 = time.monotonic()
    while not list(hidden.glob("chunk-*.json")) and p.poll() is None \
            and time.monotonic() - t0 < 120:
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 143, (p.returncode, err)
    assert json.loads(out)["status"] == "interrupted"
    left = _snapshot(tmp_path)
    assert "s/.glider-ocp-sweep/study.json" in left, left
    assert 1 <= len([k for k in left if "/chunk-" in k]) < 10, left
    assert all(k in ("s/", "s/.glider-ocp-sweep/") or k.startswith("s/.glider-ocp-sweep/")
               for k in left), left


def test_design_with_a_hostile_vehicle_name_writes_inside_out(tmp_path, capfd):
    """design of a vehicle named ``../../esc"aped<newline><script>|x``: exit 0, every file
    inside --out, the vehicle file a valid TOML that reads back."""
    from glider_ocp.tomltext import toml_line
    from glider_ocp.vehicle import load_vehicle

    text = load_vehicle("kiost_ug400").text
    lines = [toml_line("name", '../../esc"aped\n<script>|x') if ln.startswith("name =")
             else ln for ln in text.splitlines()]
    (tmp_path / "v.toml").write_text("\n".join(lines) + "\n")
    code, err, objs, _, after = _run(["design", "--vehicle", "{tmp}/v.toml", "--intervals",
                                      "30", "--out", "{tmp}/w/o", "--json"], tmp_path, capfd)
    assert code == 0, err
    new = {k for k in after if k not in ("v.toml",)}
    assert all(k.startswith("w/") for k in new), new
    toml = [k for k in new if k.endswith(".toml")]
    assert toml == ["w/o/esc_aped_script_x_designed.toml"]
    doc = tomllib.loads((tmp_path / toml[0]).read_text())
    assert "../../esc" in doc["description"]
    assert objs[0]["vehicle_file"].endswith("esc_aped_script_x_designed.toml")


