"""The main job: the report's files and its 'where we differ' numbers."""

from __future__ import annotations

import json

import pytest

from glider_ocp.app.cli import main


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main(["report", "--out", str(out), "--json"]) == 0
    return out


def test_report_files(report):
    text = (report / "report.md").read_text()
    for fig in ("hull.png", "fig2_drag_speed.png", "fig5_path_angle_aoa.png",
                "fig6_speed_path_angle.png", "fig7_cos_sqrt_sin.png", "fig8_speed_ballast.png"):
        assert (report / fig).stat().st_size > 5000
        assert f"({fig})" in text
    assert "## Where we differ from the paper" in text


def test_report_numbers(report):
    res = json.loads((report / "results.json").read_text())
    diff = res["differences"]
    assert diff["fig7_peak_deg"] == pytest.approx(35.26, abs=0.005)
    assert diff["fig7_peak_value"] == pytest.approx(0.6204, abs=5e-5)
    assert diff["cd_frontal_of_5p4N"] == pytest.approx(0.171, abs=1e-3)
    assert diff["drag_at_1mps_cd029_n"] == pytest.approx(9.15, abs=0.01)
    b5, b9 = diff["ballast_for_target_kg"][0], diff["ballast_for_target_cd029_lifted_kg"]
    assert b9 / b5 == pytest.approx(1.7, abs=0.05)  # REFERENCES: a factor of 1.7
    assert diff["w_for_target_mps"] == pytest.approx(0.73, abs=0.01)


def test_report_sizes_the_bladder_for_2_kn(report):
    """The report's 2 kn sizing, verified by CVODES, needs close to twice the steady
    glide's ballast volume for 2 kn (the straight legs are nearly steady glides)."""
    res = json.loads((report / "results.json").read_text())
    siz = res["cycle"]["sizing"]
    assert siz["status"] == "ok"
    steady_l = res["differences"]["ballast_for_target_kg"][0] / 1.025  # kg -> L at ~1025
    assert siz["bladder_capacity_l"] == pytest.approx(2 * steady_l, rel=0.1)
    assert "### Sizing for 2.0 kn" in (report / "report.md").read_text()


def test_results_keys_are_identifiers(report):
    """results.json keys are identifiers (display strings were keys before); only the
    generated file names under codegen.files are file names."""
    import re

    res = json.loads((report / "results.json").read_text())
    bad = []

    def walk(obj, path):
        if isinstance(obj, dict):
            for k, v in obj.items():
                if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", k) and path != "/codegen/files":
                    bad.append(f"{path}/{k}")
                walk(v, f"{path}/{k}")
        elif isinstance(obj, list):
            for v in obj:
                walk(v, path)

    walk(res, "")
    assert not bad, bad
    glide = res["glide"]
    assert set(glide["drag_readings"]) == {"file", "cd029_frontal"}
    assert glide["ballast_for_target_file"]["status"] == "ok"


def test_the_report_of_another_vehicle_speaks_of_that_vehicle(tmp_path):
    """The comparison with the paper belongs to the KIOST glider: a Slocum's report has no
    paper drag point, Cd 0.29 reading, paper sea trial or 'where we differ' section."""
    out = tmp_path / "slocum"
    assert main(["report", "--vehicle", "slocum_g2", "--out", str(out)]) == 0
    text = (out / "report.md").read_text()
    import re

    for word in ("paper", "Cd 0.29", "5.4 N", "KIOST", "Where we differ"):
        assert word not in text, word
    assert not re.search(r"(?<![\d.])2(\.0+)? kn", text)  # the KIOST's design speed
    assert "0.60 kn" in text  # its own design speed
    res = json.loads((out / "results.json").read_text())
    assert list(res["glide"]["drag_readings"]) == ["file"] and "differences" not in res
