"""Range and endurance of steady yos (issue 18, items 1-2), against analytic relations."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from glider_ocp import GliderModel, load_vehicle
from glider_ocp.app.cli import main
from glider_ocp.missions.endurance import endurance
from glider_ocp.units import KNOT


@pytest.fixture(scope="module")
def sg():
    return endurance(GliderModel(load_vehicle("seaglider_sg542")), depth=900.0)


def test_the_speed_of_greatest_range_rises_with_the_hotel_load(sg):
    """The hotel load costs energy per km as 1 / speed, the pump and the surface do not
    depend on it per yo: the more hotel load, the faster the best-range speed."""
    speeds = [sg.best(h)["speed_kn"] for h in sorted(sg.curves)]
    assert len(speeds) == 4 and all(a < b for a, b in itertools.pairwise(speeds))


def test_the_energy_per_km_adds_up(sg):
    """range = battery x 3600 x usable / energy per km; the consumers sum to it; the hotel's
    share is P_hotel / u (the yo's own mean speed below the surface: analytic; the hotel
    load at the surface is the surfacing's, as in the optimal cycles' breakdown)."""
    d = sg.to_dict()
    assert d["range_km"] * 1000 == pytest.approx(
        d["battery_wh"] * 3600 * d["usable_fraction"] / d["energy_per_km_j"] * 1000)
    assert sum(d["breakdown"].values()) == pytest.approx(d["energy_per_km_j"])
    c = sg.curves[sg.hotel_w]
    assert np.allclose(c["hotel_j_per_km"], sg.hotel_w / (c["yo_speed_kn"] * KNOT) * 1000.0)
    # endurance = range / mean speed
    assert np.allclose(c["endurance_days"] * 86400, c["range_km"] * 1000 / (c["speed_kn"]
                                                                          * KNOT))


def test_a_steady_yos_energy_is_its_glides_powers_times_their_times(sg):
    """Model once: the study's yo energy comes from glider_ocp.energy; here it is computed by
    hand from the yo's two steady glides (solved again one at a time, SteadyGlide.state, at
    the best-range yo's ballast and glide angle): the pump at its rated flow and its power
    rho g D Q / eta for the time it takes to swing 2 m0 / rho at the bottom, the moving mass's
    rated power for the time it takes to travel between the two trims and back, two valve
    operations, the hotel load for the whole period and the surface power for the surfacing
    (Seaglider, 900 m)."""
    from glider_ocp.steady import SteadyGlide

    m = GliderModel(load_vehicle("seaglider_sg542"))
    pn = m.numeric(m.p0)
    b = sg.best()
    m0, xi, D = b["ballast_kg"], np.radians(b["glide_angle_deg"]), sg.depth_m
    steady = SteadyGlide(m)
    down, up = steady.state(m0, glide_angle=-xi), steady.state(-m0, glide_angle=xi)
    assert down.ok and up.ok
    t_pump = 2 * m0 / pn.rho / pn.pump_flow  # [s] at the rated flow
    e_pump = pn.rho * pn.g * D * pn.pump_flow / pn.pump_efficiency * t_pump
    t_mass = 2 * abs(down.x["rp1"] - up.x["rp1"]) / pn.moving_mass_speed
    e_motors = pn.moving_mass_power * t_mass + 2 * pn.valve_energy
    t_yo = D / abs(down.vertical_speed) + D / abs(up.vertical_speed)
    ts = pn.surface_time
    e = e_pump + e_motors + sg.hotel_w * (t_yo + ts) + pn.surface_power * ts
    km = 2 * D / np.tan(xi) / 1000.0
    assert b["energy_per_km_j"] == pytest.approx(e / km, rel=1e-7)
    assert b["pump_j_per_km"] == pytest.approx(e_pump / km, rel=1e-9)
    assert b["motors_j_per_km"] == pytest.approx(e_motors / km, rel=1e-6)
    assert b["hotel_j_per_km"] == pytest.approx(sg.hotel_w * t_yo / km, rel=1e-7)
    assert b["surface_j_per_km"] == pytest.approx((sg.hotel_w + pn.surface_power) * ts / km,
                                                  rel=1e-12)
    assert b["speed_kn"] == pytest.approx(km * 1000 / (t_yo + ts) / KNOT, rel=1e-7)


def test_endurance_command(tmp_path, capsys):
    out = tmp_path / "e"
    assert main(["--vehicle", "slocum_g2", "--json", "endurance", "--hotel-w", "1",
                 "--battery-wh", "1000", "--depth", "100", "--out", str(out)]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("range_km", "endurance_days", "best_range_speed_kn", "energy_per_km_j",
              "hotel_w", "battery_wh", "usable_fraction", "breakdown"):
        assert k in d
    assert d["hotel_w"] == 1 and d["battery_wh"] == 1000
    assert (out / "endurance.csv").exists() and (out / "endurance.png").exists()
    assert main(["endurance", "--depth", "5000"]) == 2


def test_yos_between_surfacings_share_the_surface_cost():
    """n yos per surfacing: the surface energy per km falls n-fold at the same speed
    level (at the fastest glide of each ballast, the yo's distance is the same, its surface
    share is 1/n: analytic); at the glide angles of greatest range the cheaper surfacing
    favours shorter yos, and the range grows either way."""
    m = GliderModel(load_vehicle("slocum_g2"))
    one, ten = (endurance(m, depth=100.0, yos_per_surfacing=n, glide="fastest")
                for n in (1, 10))
    a, b = one.curves[one.hotel_w], ten.curves[ten.hotel_w]
    assert np.allclose(b["surface_j_per_km"], a["surface_j_per_km"] / 10.0)
    assert ten.to_dict()["range_km"] > one.to_dict()["range_km"]
    one, ten = (endurance(m, depth=100.0, yos_per_surfacing=n) for n in (1, 10))
    assert ten.to_dict()["range_km"] > one.to_dict()["range_km"]


def test_the_slocum_curve_is_one_smooth_branch():
    """Issue 27 item 4: each ballast flies its glide angle of greatest range (refined on
    the grid), so that the range against speed rises to one maximum and falls after it (it
    zig-zagged 883 <-> 913 km as the angle flipped between 18.4 and 20.4 deg), the angle
    changes smoothly from level to level, and the best range is the refined optimum between
    the levels; the yo's own speed (dive and climb) is above the mission speed (the
    surfacing's time included) by exactly the surface time's share."""
    m = GliderModel(load_vehicle("slocum_g2"))
    res = endurance(m, depth=100.0)
    c = res.curves[res.hotel_w]
    r, k = c["range_km"], int(np.argmax(c["range_km"]))
    assert np.all(np.diff(r[:k + 1]) > 0) and np.all(np.diff(r[k:]) < 0)
    assert np.max(np.abs(np.diff(c["glide_angle_deg"]))) < 0.8
    assert c["refined_optimum"][k] == 1.0 and res.best()["refined_optimum"] == 1.0
    d = res.to_dict()
    assert d["best_range_mission_speed_kn"] == d["best_range_speed_kn"]
    ts, ps = m.values["surface_time"], m.values["surface_power"] + res.hotel_w
    # one yo: X = (P_hotel + P_surface) t_s / (surface J per m); X / u_mission - X / u_yo = t_s
    X = ps * ts / (c["surface_j_per_km"] / 1000.0)
    np.testing.assert_allclose(X / (c["mission_speed_kn"] * KNOT)
                               - X / (c["yo_speed_kn"] * KNOT), ts, rtol=1e-9)
    assert np.all(c["yo_speed_kn"] > c["mission_speed_kn"])


def test_batched_glides_are_the_single_newton_solves():
    """SteadyGlide.glides (the endurance's batched Newton) against SteadyGlide.state (the
    rootfinder, one pair at a time): the same states, the same admissible pairs."""
    from glider_ocp.steady import SteadyGlide

    sg = SteadyGlide(GliderModel(load_vehicle("seaglider_sg542")))
    rng = np.random.default_rng(1)
    m0 = rng.uniform(0.05, 0.4, 40) * rng.choice([-1, 1], 40)
    xi = -np.sign(m0) * np.radians(rng.uniform(5, 60, 40))
    g = sg.glides(m0, xi)
    for k in range(40):
        s = sg.state(float(m0[k]), glide_angle=float(xi[k]))
        assert bool(g["ok"][k]) == s.ok
        if s.ok:
            assert g["V"][k] == pytest.approx(s.x["V"], rel=1e-8)
            assert g["theta"][k] == pytest.approx(s.x["theta"], abs=1e-8)
            assert g["rp1"][k] == pytest.approx(s.x["rp1"], abs=1e-9)
    assert 5 < int(np.sum(g["ok"])) < 40


def test_the_best_cycle_is_flown_by_the_optimize_command_it_prints(capsys):
    """Issue 27 item 2: endurance's best-range optimal cycle names the ``optimize`` command
    that flies it (the energy objective holding its yo speed); that command's energy per km
    is the cycle's within 1 %, and its mean speed the cycle's yo speed."""
    import shlex

    from glider_ocp.missions.plans import cycle_endurance

    m = GliderModel(load_vehicle("kiost_ug400"))
    steady = endurance(m, depth=100.0, hotel_loads=[]).best()
    cyc = cycle_endurance(m, 100.0, levels=1, intervals=40,
                          best_speed=steady["yo_speed_kn"] * KNOT)
    assert cyc.ok, cyc.message
    cyc.vehicle_arg = "kiost_ug400"
    d = cyc.to_dict()
    argv = shlex.split(d["optimize_command"])[1:]
    assert main([*argv, "--json"]) == 0
    o = json.loads(capsys.readouterr().out)
    assert o["energy_per_km_j"] == pytest.approx(d["energy_per_km_j"], rel=0.01)
    assert o["mean_horizontal_speed_kn"] == pytest.approx(d["best_range_yo_speed_kn"],
                                                          rel=0.01)
    assert d["best_range_yo_speed_kn"] > d["best_range_mission_speed_kn"]


def test_the_best_range_cycle_from_the_steady_yo_is_the_one_from_the_fastest_cycle(
        monkeypatch):
    """Issue 28 target 4: the best-range optimal cycle solved cold from the steady best-range
    yo alone (no fastest cycle first) is the cycle the continuation from the fastest cycle
    finds: the same energy per km and yo speed (Slocum G2, 100 m, 40 intervals)."""
    import math

    from glider_ocp.missions import plans
    from glider_ocp.missions.plans import cycle_endurance

    m = GliderModel(load_vehicle("slocum_g2"))
    b = endurance(m, depth=100.0, hotel_loads=[]).best()
    kw = {"levels": 1, "intervals": 40, "best_speed": b["yo_speed_kn"] * KNOT}
    via_fastest = cycle_endurance(m, 100.0, **kw)

    def no_fastest(*a, **k):
        raise AssertionError("the fastest cycle was solved")

    monkeypatch.setattr(plans, "solve_cycle", no_fastest)
    from_yo = cycle_endurance(m, 100.0, **kw,
                              best_yo=(b["ballast_kg"], math.radians(b["glide_angle_deg"])))
    assert via_fastest.ok and from_yo.ok, (via_fastest.message, from_yo.message)
    a, c = via_fastest.best(), from_yo.best()
    assert c["energy_per_km_j"] == pytest.approx(a["energy_per_km_j"], rel=1e-3)
    assert c["yo_speed_kn"] == pytest.approx(a["yo_speed_kn"], rel=1e-3)
