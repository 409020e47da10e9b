"""The CLI: JSON keys, exit statuses, one-line errors, files written only on success."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from glider_ocp.app.cli import main
from glider_ocp.errors import InputError


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_vehicle_json_keys(capsys):
    code, out, _ = run(capsys, "vehicle", "--json")
    assert code == 0
    d = json.loads(out)
    for k in ("K_D0", "K_D", "K_L0", "K_L", "K_M0", "K_M", "K_q", "mass_kg",
              "displaced_volume_m3", "added_mass_kg", "rho_kgm3", "ballast_capacity_kg",
              "pitch_limit_deg"):
        assert k in d, k
    assert len(d["added_mass_kg"]) == 3
    assert d["K_D0"] == pytest.approx(5.4)
    assert d["displaced_volume_m3"] == pytest.approx(108 / 1025)
    # the whole swing rho C (4 L), its ends and the heavy end (CONVENTION.md "capacity")
    assert d["ballast_capacity_kg"] == pytest.approx(1025 * 4e-3)
    assert d["ballast_capacity_l"] == 4.0
    assert d["ballast_limits_kg"] == pytest.approx([-2.05, 2.05])
    assert d["max_ballast_kg"] == pytest.approx(2.05)


@pytest.mark.parametrize("name", ["slocum_g2", "seaglider_sg542"])
def test_vehicle_json_other_families(capsys, name):
    code, out, _ = run(capsys, "vehicle", "--vehicle", name, "--json")
    assert code == 0
    d = json.loads(out)
    assert d["family"] != "quadratic" and d["K_L"] > 0 and d["K_D0"] > 0


def test_hull_json_and_plot(capsys, tmp_path):
    code, out, _ = run(capsys, "hull", "--json", "--out", str(tmp_path / "h"))
    assert code == 0
    d = json.loads(out)
    for k in ("length_m", "diameter_m", "volume_m3", "displacement_kg", "wetted_area_m2",
              "centre_of_buoyancy_x_m", "prismatic_coefficient"):
        assert k in d
    assert (tmp_path / "h" / "hull.png").stat().st_size > 1000


GLIDE_KEYS = ("status", "glide_angle_deg", "pitch_deg", "aoa_deg", "speed_mps",
              "horizontal_speed_mps", "horizontal_speed_kn", "vertical_speed_mps", "ballast_kg",
              "ballast_volume_l", "moving_mass_offset_m", "lift_n", "drag_n", "active_limits")


@pytest.mark.parametrize("args", [["--target-speed-kn", "2"], ["--ballast-kg", "1.5"],
                                  ["--ballast-kg", "1.5", "--pitch-deg", "-35"],
                                  ["--ballast-kg", "-1.5", "--glide-angle-deg", "36"],
                                  ["--target-speed-kn", "2", "--direction", "climb"]])
def test_glide_json(capsys, args):
    code, out, _ = run(capsys, "glide", "--json", *args)
    assert code == 0, out
    d = json.loads(out)
    assert set(GLIDE_KEYS) <= set(d)
    assert d["status"] == "ok"


def test_glide_target_speed_value(capsys):
    _, out, _ = run(capsys, "glide", "--target-speed-kn", "2", "--json")
    d = json.loads(out)
    assert d["horizontal_speed_kn"] == pytest.approx(2.0, rel=1e-6)
    assert d["ballast_kg"] == pytest.approx(1.523, abs=2e-3)


def test_unreachable_target_exit_3(capsys):
    code, out, err = run(capsys, "glide", "--vehicle", "kiost_ug400_cd029",
                         "--target-speed-kn", "2", "--json")
    assert code == 3
    d = json.loads(out)
    assert d["status"] == "infeasible"
    assert "needs 2.59 kg" in d["message"] and "best reachable is 1.76 kn" in d["message"]
    assert err.count("\n") == 1 and "Traceback" not in err


def test_state_beyond_limits_exit_3(capsys):
    code, out, _ = run(capsys, "glide", "--ballast-kg", "2.0", "--pitch-deg", "-20", "--json")
    assert code == 3
    assert json.loads(out)["status"] == "infeasible"


BAD_ARGS = [
    (["glide", "--ballast-kg", "abc"], "--ballast-kg 'abc': must be a number"),
    (["glide"], "give --ballast-kg"),
    (["glide", "--ballast-kg", "1", "--target-speed-kn", "2"], "not both"),
    (["glide", "--target-speed-kn", "-2"], "--target-speed-kn -2: must be > 0"),
    (["glide", "--ballast-kg", "1", "--pitch-deg", "120"], "--pitch-deg 120: must be in"),
    (["glide", "--ballast-kg", "1", "--glide-angle-deg", "30"], "(-90, 0) for a heavy"),
    (["glide", "--ballast-kg", "0"], "--ballast-kg 0"),
    (["glide", "--ballast-kg", "nan"], "must be a finite number"),
    (["vehicle", "--vehicle", "nope"], "unknown vehicle"),
    (["hull", "--vehicle", "/no/such.toml"], "no such file"),
    (["bogus"], "invalid choice: 'bogus'"),
    (["polar"], "--out DIR is required"),
    (["optimize", "--degree", "0"], "--degree 0: must be an integer from 1 to 6"),
]


@pytest.mark.parametrize("argv,msg", BAD_ARGS, ids=[" ".join(a[0]) for a in BAD_ARGS])
def test_bad_arguments_exit_2(capsys, argv, msg):
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert msg in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_bad_vehicle_file_writes_nothing(capsys, tmp_path, kiost_text):
    bad = tmp_path / "bad.toml"
    bad.write_text(kiost_text.replace("pitch_limit_deg = 40.0", "pitch_limit_deg = 120.0"))
    out_dir = tmp_path / "rep"
    code, out, err = run(capsys, "report", "--vehicle", str(bad), "--out", str(out_dir),
                         "--json")
    assert code == 2
    assert "pitch_limit_deg = 120.0: must be a number > 0 and <= 90" in err
    assert json.loads(out)["status"] == "bad_input"
    assert not out_dir.exists()


def test_existing_output_not_overwritten_on_bad_input(capsys, tmp_path):
    out_dir = tmp_path / "h"
    assert run(capsys, "hull", "--out", str(out_dir))[0] == 0
    before = (out_dir / "hull.png").read_bytes()
    code, _, _ = run(capsys, "hull", "--vehicle", "nope", "--out", str(out_dir))
    assert code == 2
    assert (out_dir / "hull.png").read_bytes() == before


def test_polar_files(capsys, tmp_path):
    code, _, _ = run(capsys, "polar", "--out", str(tmp_path), "--json", "--points", "50")
    assert code == 0
    header = (tmp_path / "polar_glide_angle.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["ballast_kg", "ballast_volume_l", "glide_angle_deg"]
    assert "horizontal_speed_kn" in header and "admissible" in header
    assert (tmp_path / "polar_ballast.png").stat().st_size > 1000


def test_console_script_no_traceback():
    """The installed entry point, as a user runs it."""
    p = subprocess.run([sys.executable, "-m", "glider_ocp", "glide", "--ballast-kg", "x"],
                       capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and p.stderr.count("\n") == 1


def test_library_errors_name_quantities_and_the_cli_names_options(capsys):
    """The library says which quantity is wrong; the CLI names the option the user gave."""
    from glider_ocp.simulation import simulate

    with pytest.raises(InputError) as e:
        simulate("kiost_ug400", depth=900.0)
    assert str(e.value).startswith("depth 900.0: must be in (0, 400] m")
    assert "--" not in str(e.value)
    assert e.value.field == "depth"
    assert main(["simulate", "--depth", "900"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("glider-ocp: --depth 900.0: must be in (0, 400] m")
    assert len(err.splitlines()) == 1


def test_ctrl_c_stops_the_run_writes_nothing_and_exits_130(tmp_path, capsys):
    """Ctrl-C during the cycle solve (IPOPT catches it inside CasADi): exit 130, no folder."""
    import os
    import signal
    import threading
    import time

    out = tmp_path / "o"
    timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT))
    t0 = time.monotonic()
    timer.start()
    try:
        rc = main(["optimize", "--problem", "sizing", "--out", str(out)])
    finally:
        timer.cancel()
    assert time.monotonic() - t0 > 1.0  # the run was still going when Ctrl-C came
    assert rc == 130
    assert not out.exists()
    assert "interrupted" in capsys.readouterr().err


@pytest.mark.parametrize("argv, name", [(["glide", "--ballast-kg", "1"], "glide.json"),
                                        (["vehicle"], "vehicle.json")])
def test_out_writes_the_result_as_json(argv, name, tmp_path, capsys):
    assert main([*argv, "--json", "--out", str(tmp_path)]) == 0
    printed = json.loads(capsys.readouterr().out)
    written = json.loads((tmp_path / name).read_text())
    assert printed["files"][0] == str(tmp_path / name)  # vehicle also writes its inputs CSV
    del printed["files"]
    assert written == printed


def test_common_options_may_come_before_or_after_the_command(tmp_path, capsys):
    assert main(["--vehicle", "slocum_g2", "--json", "vehicle"]) == 0
    before = json.loads(capsys.readouterr().out)
    assert main(["vehicle", "--vehicle", "slocum_g2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == before and before["name"] == "slocum_g2"
    assert main(["--out", str(tmp_path / "h"), "hull"]) == 0
    assert (tmp_path / "h" / "hull.png").exists()
    capsys.readouterr()


def test_top_level_help_names_commands_vehicles_exit_codes_and_examples(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    for word in ("optimize", "export-c", "kiost_ug400", "slocum_g2", "exit status", "130",
                 "examples:", "glider-ocp glide --target-speed-kn 2"):
        assert word in text
    assert "``" not in text and ":class:" not in text  # no reST markup


def test_every_option_has_a_help_line():
    import argparse

    from glider_ocp.app.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    missing = [f"{name} {' '.join(act.option_strings)}" for name, sp in sub.choices.items()
               for act in sp._actions if not isinstance(act, argparse._HelpAction)
               and not act.help]
    assert not missing, missing
