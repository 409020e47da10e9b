"""Simulation limits (issue 16): the early inflection, the abort at the depth rating, the
trimmed start, the limits check and its exit 3, the sea trial's buoyancy setting.

References are independent of the code under test: the paper's trial (250 m command,
250-260 m reached, ~1900 s cycle; REFERENCES sec. 1), the vehicle file's limits and the
series' own samples.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from glider_ocp import load_vehicle
from glider_ocp.app.cli import main
from glider_ocp.results import STATUSES
from glider_ocp.simulation import ControllerConfig, sea_trial, simulate


def test_default_run_reaches_the_paper_depth_within_limits(run3, veh):
    """The paper's trial: a 250 m command reached 250-260 m (it flew to 329 m before)."""
    s = run3.summary()
    assert run3.status == "ok" and s["limits_exceeded"] == []
    c = run3.series
    assert 250.0 <= np.max(c["depth_m"]) <= 260.0
    # |pitch| stays at the vehicle's limit (it overshot to 42.5 deg before)
    assert np.max(np.abs(c["pitch_deg"])) <= veh.values["pitch_limit_deg"] + 0.5
    assert not s["emergency_climb"]
    # convention: the summary's ballast range is the ballast's (positive heavy): the dive's
    # heavy end and the climb's light end of the engine
    half = 0.5 * veh.si["ballast_capacity"] * 1e3
    assert s["ballast_range_l"] == pytest.approx([-half, half])
    assert s["ballast_range_l"] == [np.min(c["ballast_volume_l"]), np.max(c["ballast_volume_l"])]
    assert np.all(c["ballast_volume_l"][(c["phase"] == 0) & (c["depth_m"] > 100)] > 0)


@pytest.mark.parametrize("name,depth,model", [
    ("kiost_ug400", 100.0, "3dof"), ("kiost_ug400_cd029", 250.0, "3dof"),
    ("slocum_g2", 150.0, "3dof"), ("seaglider_sg542", 500.0, "3dof"),
    ("kiost_ug400", 400.0, "6dof"),
])
def test_inflection_lands_near_the_command(name, depth, model):
    """The lead lands every vehicle within a few % of the command, never far short, and a
    command at the rating (kiost_ug400, 400 m) does not exceed it (519 m before)."""
    r = simulate(name, depth=depth, pitch_deg=40.0 if name != "slocum_g2" else 26.0,
                 model=model, cycles=1)
    reached = float(np.max(r.series["depth_m"]))
    assert 0.98 * depth <= reached <= 1.03 * depth, reached
    assert reached <= load_vehicle(name).values["depth_rating_m"]
    assert r.status == "ok", r.message


def test_start_is_trimmed_and_pitch_goes_smoothly_to_the_dive(run3):
    """At rest at the surface the vehicle starts in its static equilibrium; the pitch then
    falls toward the dive pitch without the old jump (0 -> +29 deg in 10 s)."""
    c = run3.series
    p = c["pitch_deg"][:31]
    assert abs(p[1] - p[0]) < 0.5  # in equilibrium at t = 0
    assert np.max(p) <= p[0] + 0.1
    assert np.all(np.diff(p) <= 0.05)  # no reversal on the way down
    assert p[-1] < p[0] - 5


def test_limits_check_reports_the_series_worst_values(veh, tmp_path):
    """A 260 m rating and no pitch gain: the glider passes the rating, climbs in emergency,
    and the run says so with the worst value, read here from the series itself."""
    shallow = veh.with_values(depth_rating_m=260.0)
    r = simulate(shallow, depth=250, controller=ControllerConfig(kp_pitch=0.0))
    assert r.status == "limits_exceeded" and r.status in STATUSES
    c = r.series
    found = {e["limit"]: e for e in r.summary()["limits_exceeded"]}
    i = int(np.argmax(c["depth_m"]))
    assert c["depth_m"][i] > 260.0
    assert found["depth_rating"]["value"] == pytest.approx(c["depth_m"][i])
    assert found["depth_rating"]["time_s"] == pytest.approx(c["time_s"][i])
    assert found["depth_rating"]["allowed"] == 260.0 and found["depth_rating"]["unit"] == "m"
    em = np.nonzero(c["phase"] == 3)[0]
    assert em.size and found["emergency_climb"]["value"] == pytest.approx(c["depth_m"][em[0]])
    assert c["depth_m"][em[0]] >= 260.0 - 1.0  # the abort starts at the rating
    # the emergency climb commands the full light bladder and ends at the surface
    assert np.all(c["bladder_cmd_l"][em] == pytest.approx(2.0))
    assert c["depth_m"][-1] <= 1.0 + 1e-9
    for name in found:
        assert name in r.message
    json.dumps(r.summary())


def test_aoa_checked_on_flying_samples_only(veh, run3):
    """The angle of attack counts only where the glider flies (at rest at the surface it is
    meaningless); a 1 deg limit is exceeded by the series' own worst flying sample."""
    tight = veh.with_values(aoa_limit_deg=1.0)
    r = simulate(tight, depth=250)
    c = r.series
    fly = (c["speed_mps"] >= r.info["flying_speed_mps"]) & (c["depth_m"] > 2.0)
    worst = np.max(np.abs(c["aoa_deg"][fly]))
    e = {x["limit"]: x for x in r.info["limits_exceeded"]}["aoa_limit"]
    assert e["value"] == pytest.approx(worst) and e["allowed"] == 1.0
    assert r.status == "limits_exceeded"
    # the same flight at the file's 10 deg limit passes, though at rest aoa reaches 90 deg
    assert np.max(np.abs(run3.series["aoa_deg"])) > 10.0
    assert run3.ok


def test_cli_exits_3_and_still_writes_the_outputs(veh, tmp_path, capsys):
    from importlib.resources import files
    text = (files("glider_ocp") / "models" / "kiost_ug400.toml").read_text()
    assert "depth_rating_m = 400.0" in text
    path = tmp_path / "shallow.toml"
    path.write_text(text.replace("depth_rating_m = 400.0", "depth_rating_m = 260.0"))
    out = tmp_path / "out"
    rc = main(["simulate", "--vehicle", str(path), "--kp-pitch", "0", "--out", str(out),
               "--json"])
    assert rc == 3
    cap = capsys.readouterr()
    payload = json.loads(cap.out)
    assert payload["status"] == "limits_exceeded"
    assert "depth_rating" in cap.err and len(cap.err.strip().splitlines()) == 1
    for f in ("simulation.csv", "depth.png", "pitch.png", "speed.png", "engine.png"):
        assert (out / f).stat().st_size > 0
    header = (out / "simulation.csv").read_text().splitlines()[0].split(",")
    assert "bladder_volume_l" in header and "ballast_volume_l" in header


def test_sea_trial_setting_gives_the_paper_cycle(veh):
    """The 1-D search finds the share of the engine that gives ~1900 s at 250 m, +-40 deg,
    reaching the trial's 250-260 m; the ballast follows from the vehicle's own capacity."""
    t = sea_trial(veh)
    d = t.to_dict()
    assert t.ok, t.message
    assert d["cycle_time_s"] == pytest.approx(1900.0, rel=0.005)
    assert 250.0 <= d["max_depth_m"] <= 260.0
    si = veh.si
    side = si["ballast_capacity"] / 2  # neutral_offset 0: each side is half the swing
    assert d["ballast_volume_l"] == pytest.approx(1e3 * t.ballast_fraction * side)
    assert d["ballast_kg"] == pytest.approx(si["rho"] * t.ballast_fraction * side)
    assert d["ballast_capacity_l"] == pytest.approx(4.0)
    assert 0 < d["swing_used_l"] < d["ballast_capacity_l"]
    # the run at that setting is the simulation's own, with the dive's ballast held
    c = t.simulation.series
    dive = (c["phase"] == 0) & (c["depth_m"] > 100)
    assert np.allclose(c["ballast_volume_l"][dive], d["ballast_volume_l"], atol=1e-6)
    assert math.isfinite(d["mean_speed_kn_dive"])
