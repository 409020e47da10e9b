"""CONVENTION.md at the CLI's edges: ballast positive heavy, the bladder volume positive
light, the capacity the engine's whole swing; and `vehicle`'s inputs and stability keys."""

from __future__ import annotations

import csv
import json

import pytest

from glider_ocp.app.cli import main


def _json(capsys, *argv):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("name", ["kiost_ug400", "seaglider_sg542"])
def test_vehicle_capacity_is_the_whole_swing(capsys, name):
    d = _json(capsys, "vehicle", "--vehicle", name)
    v = d["values"]
    rho, C = v["rho_kg_per_m3"], v["ballast_capacity_l"] * 1e-3
    assert d["ballast_capacity_l"] == v["ballast_capacity_l"]
    assert d["ballast_capacity_kg"] == pytest.approx(rho * C, rel=1e-12)
    lo, hi = d["ballast_limits_kg"]
    assert hi - lo == pytest.approx(d["ballast_capacity_kg"], rel=1e-12)  # the two ends
    assert d["max_ballast_kg"] == hi > 0 > lo
    # the neutral offset (the SG542's 155 cc) moves the ends, not the swing
    assert hi == pytest.approx(rho * (C / 2 - v["neutral_offset_l"] * 1e-3), rel=1e-12)


def test_vehicle_lists_every_input_with_unit_source_and_stability(capsys, tmp_path):
    d = _json(capsys, "vehicle", "--vehicle", "slocum_g2", "--out", str(tmp_path))
    assert set(d["value_units"]) == set(d["values"]) == set(d["value_sources"])
    assert d["value_units"]["pump_flow_cc_per_s"] == "cc/s"
    assert d["value_units"]["ballast_capacity_l"] == "L"
    assert d["value_sources"]["moving_mass_travel_max_m"] == "spec: +-1 inch (shallow)"
    assert d["value_sources"]["nose_offset_m"].startswith("not in the file")
    assert d["value_sources"]["added_inertia_yy_kg_m2"].startswith("estimated")
    s = d["stability"]
    assert s["bg_m"] > 0 and s["pitch_stiffness_nm_per_rad"] > 0
    assert s["authority"]["dive"]["status"] == "ok"
    rows = list(csv.DictReader((tmp_path / "vehicle_inputs.csv").open()))
    assert [r["key"] for r in rows] == list(d["values"])
    assert json.loads((tmp_path / "vehicle.json").read_text())["stability"] == s


def test_kiost_sources_follow_continued_comments():
    """A comment opening with several spaces continues the key above it: both share it."""
    from glider_ocp import load_vehicle
    from glider_ocp.app.report.glider import file_sources

    src = file_sources(load_vehicle("kiost_ug400").text)
    assert src["nose_length_m"] == src["tail_length_m"]
    assert src["tail_length_m"].startswith("assumed: with tail 0.8 m")
    assert src["tail_length_m"].endswith("i.e. the paper's 108 kg")
    assert src["K_D_kg_per_m_rad2"].endswith("(hydro.estimate_quadratic)")
    assert src["length_m"] == "paper Table 2"


def test_glide_and_polar_give_the_bladder_volume(capsys, tmp_path):
    d = _json(capsys, "glide", "--target-speed-kn", "2")
    assert d["ballast_kg"] > 0 and d["ballast_volume_l"] > 0  # a dive: heavy
    assert d["bladder_volume_l"] == -d["ballast_volume_l"]
    assert main(["polar", "--out", str(tmp_path), "--points", "10"]) == 0
    capsys.readouterr()
    for f in ("polar_glide_angle.csv", "polar_ballast.csv"):
        for r in csv.DictReader((tmp_path / f).open()):
            assert float(r["bladder_volume_l"]) == -float(r["ballast_volume_l"])
            assert float(r["ballast_kg"]) > 0
