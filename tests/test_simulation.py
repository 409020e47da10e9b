"""The sea-trial scenario, its outputs, the CLI hooks and bad input."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from glider_ocp import InputError
from glider_ocp.actuators import ActuatorConfig
from glider_ocp.app.commands.simulate import add_arguments as add_simulate_arguments
from glider_ocp.app.commands.simulate import run as run_simulate
from glider_ocp.simulation import ControllerConfig, simulate

COLUMNS = ("time_s", "x_m", "y_m", "depth_m", "u_mps", "v_mps", "w_mps", "speed_mps",
           "horizontal_speed_mps", "pitch_deg", "roll_deg", "heading_deg", "aoa_deg",
           "ballast_volume_l", "moving_mass_m", "rudder_deg", "pump_power_w", "energy_j")
KEYS = ("status", "cycle_time_s", "max_depth_m", "peak_speed_kn", "mean_horizontal_speed_kn",
        "mean_speed_kn_dive", "mean_speed_kn_climb", "energy_j", "eq15_peak_speed_kn",
        "eq15_mean_speed_kn", "eq15_bias_pct")


def test_scenario_columns_and_summary(run3, veh):
    assert run3.status == "ok"
    c = run3.series
    for k in COLUMNS:
        assert k in c and len(c[k]) == len(c["time_s"])
    dt = np.diff(c["time_s"])
    np.testing.assert_allclose(dt, 1.0, atol=1e-9)
    s = run3.summary()
    for k in KEYS:
        assert k in s
    json.dumps(s)
    assert s["max_depth_m"] >= 250
    assert 300 < s["cycle_time_s"] < 3000
    assert c["depth_m"][-1] <= 1.0 + 1e-9
    assert np.all(np.diff(c["energy_j"]) >= -1e-9)
    assert s["energy_j"] > 0


def test_limits_hold_in_every_sample(run3, veh):
    c = run3.series
    si = veh.si
    half = 0.5 * si["ballast_capacity"] * 1e3
    assert np.all(np.abs(c["ballast_volume_l"]) <= half + 1e-9)
    # convention: ballast positive heavy (net weight in water), bladder positive light
    np.testing.assert_array_equal(c["bladder_volume_l"], -c["ballast_volume_l"])
    np.testing.assert_array_equal(c["bladder_cmd_l"], -c["ballast_cmd_l"])
    dive = (c["phase"] == 0) & (c["depth_m"] > 50)
    assert np.all(c["ballast_volume_l"][dive] > 0) and np.all(c["net_buoyancy_kg"][dive] > 0)
    assert np.all(c["moving_mass_m"] <= si["moving_mass_travel_max"] + 1e-12)
    assert np.all(c["moving_mass_m"] >= si["moving_mass_travel_min"] - 1e-12)
    assert np.all(np.abs(c["rudder_deg"]) <= math.degrees(ActuatorConfig().rudder_limit) + 1e-9)
    assert np.all(c["pump_power_w"] <= si["pump_max_power"] / si["pump_efficiency"] + 1e-9)
    # the moving-mass command does go beyond the travel, and the saturation shows
    assert np.any(c["sat_rp1"] > 0)
    assert np.any(c["sat_ballast_rate"] > 0)


def test_eq15_against_its_definition(run3):
    c = run3.series
    i = np.nonzero(np.abs(c["pitch_deg"]) >= 10)[0]
    i = i[i > 0]
    dz = c["depth_m"][i] - c["depth_m"][i - 1]
    np.testing.assert_allclose(c["eq15_speed_mps"][i], dz / -np.sin(np.radians(c["pitch_deg"][i])))
    assert np.all(c["eq15_speed_mps"][np.abs(c["pitch_deg"]) < 10] == 0)
    s = run3.summary()
    # steady part of the dive: eq. (15) reads V sin(theta - alpha) / sin(theta) (>= V)
    assert abs(s["eq15_bias_pct"]) < 10


def test_6dof_reproduces_3dof_without_lateral_motion(run3, veh):
    r6 = simulate(veh, depth=250, pitch_deg=40, model="6dof")
    n = min(len(r6.series["time_s"]), len(run3.series["time_s"])) - 1  # bar the last sample
    # same physics; the 6-DOF takes two RK4 substeps per 0.1 s (roll mode), the 3-DOF one
    for k in ("depth_m", "pitch_deg", "speed_mps", "ballast_volume_l"):
        np.testing.assert_allclose(r6.series[k][:n], run3.series[k][:n], atol=1e-3)
    assert np.max(np.abs(r6.series["roll_deg"])) == 0


def test_heading_hold_and_two_cycles(veh):
    r = simulate(veh, depth=60, pitch_deg=30, model="6dof", cycles=2,
                 controller=ControllerConfig(heading=math.radians(30)))
    assert r.status == "ok"
    assert len(r.info["cycle_end_times_s"]) == 2
    c = r.series
    late = c["time_s"] > 0.5 * c["time_s"][-1]
    assert np.max(np.abs(c["heading_deg"][late] - 30)) < 2
    assert np.max(np.abs(c["rudder_deg"])) <= 25 + 1e-9


def test_cli_hooks(tmp_path):
    ap = argparse.ArgumentParser()
    ap.add_argument("--vehicle", default="kiost_ug400")
    ap.add_argument("--out", default=None)
    add_simulate_arguments(ap)
    args = ap.parse_args(["--depth", "80", "--pitch-deg", "35"])
    args.out = tmp_path
    s = run_simulate(args)
    json.dumps(s)
    assert s["status"] == "ok"
    for f in ("simulation.csv", "depth.png", "pitch.png", "speed.png"):
        assert (tmp_path / f).stat().st_size > 0
    header = (tmp_path / "simulation.csv").read_text().splitlines()[0].split(",")
    assert "depth_m" in header and "pump_power_w" in header


@pytest.mark.parametrize("kw", [
    {"depth": -5.0}, {"depth": 500.0}, {"depth": float("nan")}, {"pitch_deg": 60.0},
    {"pitch_deg": 5.0}, {"model": "2dof"}, {"cycles": 0}, {"cycles": 1.5}, {"dt": 5.0},
    {"controller": ControllerConfig(ballast_fraction=1.5)},
    {"controller": ControllerConfig(kp_pitch=-1.0)},
])
def test_bad_commands_raise(veh, kw):
    with pytest.raises(InputError):
        simulate(veh, **kw)


def test_bad_vehicle_values_raise(veh):
    with pytest.raises(InputError):
        veh.with_values(mass_kg=-1.0)
    shallow = veh.with_values(depth_rating_m=100.0)
    with pytest.raises(InputError, match="depth_rating"):
        simulate(shallow, depth=250)
    low = veh.with_values(pitch_limit_deg=30.0)
    with pytest.raises(InputError, match="pitch_limit"):
        simulate(low, pitch_deg=40)


def test_jit_leaves_nothing_in_the_working_directory(veh, tmp_path, monkeypatch):
    """The just-in-time compiled step writes its C and object files to the temp dir."""
    monkeypatch.chdir(tmp_path)
    r = simulate(veh, depth=50, pitch_deg=30, model="3dof")
    assert r.status == "ok"
    assert list(tmp_path.iterdir()) == []
