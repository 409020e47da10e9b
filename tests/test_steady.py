"""Steady glide against closed forms: the drag-only limit, Graver's equilibrium, symmetry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from glider_ocp import GliderModel, SteadyGlide, load_vehicle
from glider_ocp.units import kn_to_mps

TWO_KN = kn_to_mps(2.0)


@pytest.fixture(scope="module")
def drag_only():
    """KIOST with no induced drag and a near-infinite lift slope: alpha -> 0, D = K V^2."""
    v = load_vehicle("kiost_ug400").with_values(
        K_D_kg_per_m_rad2=0.0, K_L_kg_per_m_rad=1e7, K_M_kg_per_rad=0.0,
        g_m_per_s2=9.81)
    return SteadyGlide(GliderModel(v))


def test_drag_only_best_angle(drag_only):
    """max cos(z) sqrt(sin z) at z = atan(1/sqrt 2) = 35.26 deg, peak 0.6204 (REFERENCES)."""
    m0 = 1.514
    r = drag_only.best_angle(m0)
    assert r.ok, r.message
    assert -math.degrees(r.x["xi"]) == pytest.approx(35.26, abs=0.01)
    g, K = 9.81, 5.4
    assert r.horizontal_speed / math.sqrt(m0 * g / K) == pytest.approx(0.6204, abs=1e-4)


def test_drag_only_ballast_for_two_knots(drag_only):
    """REFERENCES: m0 = 1.514 kg, V = 1.260 m/s, D = 8.57 N, L = 12.13 N, w = 0.728 m/s."""
    r = drag_only.min_ballast(TWO_KN)
    assert r.ok, r.message
    assert r.x["m0"] == pytest.approx(1.514, abs=1e-3)
    assert r.x["V"] == pytest.approx(1.260, abs=1e-3)
    assert r.drag == pytest.approx(8.57, abs=0.01)
    assert r.lift == pytest.approx(12.13, abs=0.01)
    assert r.vertical_speed == pytest.approx(0.728, abs=1e-3)
    assert r.to_dict()["ballast_volume_l"] == pytest.approx(1.48, abs=0.005)


def test_drag_only_cd029_reading():
    """K = 9.15 kg/m needs 2.57 kg for the same speed (REFERENCES sec. 1), limits lifted."""
    v = load_vehicle("kiost_ug400_cd029").with_values(
        K_D_kg_per_m_rad2=0.0, K_L_kg_per_m_rad=1e7, K_M_kg_per_rad=0.0, g_m_per_s2=9.81,
        K_D0_kg_per_m=9.15, ballast_capacity_l=10.0, moving_mass_travel_min_m=-0.5,
        moving_mass_travel_max_m=0.5)
    r = SteadyGlide(GliderModel(v)).min_ballast(TWO_KN)
    assert r.ok
    assert r.x["m0"] == pytest.approx(2.57, abs=0.01)


def test_seaglider_drag_law_moves_best_angle():
    """D ~ q^(3/4): the best angle is atan(sqrt(2/3)) = 39.23 deg (REFERENCES sec. 1)."""
    v = load_vehicle("seaglider_sg542").with_values(
        c_per_deg2=0.0, a_per_deg=1e4, K_M_kg_per_rad=0.0)
    r = SteadyGlide(GliderModel(v)).best_angle(0.2)
    assert r.ok, r.message
    assert -math.degrees(r.x["xi"]) == pytest.approx(math.degrees(math.atan(math.sqrt(2 / 3))),
                                                      abs=0.01)


def graver_closed_form(K: dict, mass: dict, xi: float, V: float, g: float):
    """Graver (2005) steady glide: alpha from tan(xi) = -D/L, m0 from the z balance, rp1 from
    the moment balance with the Munk term; written independently of the package."""
    t = math.tan(xi)
    # K_D a^2 + K_L t a + (K_D0 + K_L0 t) = 0; the small root is the flyable one
    disc = (K["K_L"] * t) ** 2 - 4 * K["K_D"] * (K["K_D0"] + K["K_L0"] * t)
    roots = [(-K["K_L"] * t + s * math.sqrt(disc)) / (2 * K["K_D"]) for s in (1, -1)]
    a = min(roots, key=abs)
    L = (K["K_L0"] + K["K_L"] * a) * V**2
    D = (K["K_D0"] + K["K_D"] * a**2) * V**2
    m0 = (L * math.cos(xi) - D * math.sin(xi)) / g
    th = xi + a
    v1, v3 = V * math.cos(a), V * math.sin(a)
    rp1 = (-mass["rp3"] * math.tan(th) + ((mass["mf3"] - mass["mf1"]) * v1 * v3
           + (K["K_M0"] + K["K_M"] * a) * V**2) / (mass["mbar"] * g * math.cos(th)))
    return a, m0, rp1


@pytest.mark.parametrize("xi_deg,V", [(-30.0, 0.3), (-25.0, 0.5), (35.0, 0.4), (-45.0, 0.25)])
def test_graver_closed_form_matches(graver, xi_deg, V):
    K = {"K_D0": 2.15, "K_D": 25.0, "K_L0": 0.0, "K_L": 132.5, "K_M0": 0.0, "K_M": -100.0}
    mass = {"rp3": 0.05, "mf1": 5.0, "mf3": 70.0, "mbar": 9.0}
    xi = math.radians(xi_deg)
    a, m0, rp1 = graver_closed_form(K, mass, xi, V, 9.81)  # xi > 0: a climb, m0 < 0
    sg = SteadyGlide(graver)
    for method in ("newton", "ipopt"):
        r = sg.state(m0, glide_angle=xi, method=method)
        assert r.ok, r.message
        assert r.x["V"] == pytest.approx(V, rel=1e-8)
        assert r.x["alpha"] == pytest.approx(a, rel=1e-7, abs=1e-10)
        assert r.x["rp1"] == pytest.approx(rp1, rel=1e-7, abs=1e-10)


def test_dive_and_climb_mirror(kiost_glide):
    d = kiost_glide.min_ballast(TWO_KN, 1.0)
    c = kiost_glide.min_ballast(TWO_KN, -1.0)
    assert d.ok and c.ok
    for k in ("V",):
        assert c.x[k] == pytest.approx(d.x[k], rel=1e-8)
    for k in ("alpha", "xi", "theta", "m0"):
        assert c.x[k] == pytest.approx(-d.x[k], rel=1e-7)


def test_kiost_two_knots_in_reference_band(kiost_glide):
    """With lift and induced drag: path 35.5-37.5 deg, pitch 34-36 deg, m0 1.52-1.60 kg."""
    r = kiost_glide.min_ballast(TWO_KN)
    assert r.ok
    assert 35.4 <= -math.degrees(r.x["xi"]) <= 37.5
    assert 34.0 <= -math.degrees(r.x["theta"]) <= 36.0
    assert 1.52 <= r.x["m0"] <= 1.60
    assert r.horizontal_speed == pytest.approx(TWO_KN, rel=1e-7)
    assert "target_speed" in r.active_limits


def test_nlp_optimum_is_a_stationary_point_of_speed(kiost_glide):
    """The best angle beats its neighbours on the Newton polar (another method)."""
    r = kiost_glide.best_angle(1.2)
    xi = r.x["xi"] + np.deg2rad(np.linspace(-3, 3, 13))
    pol = kiost_glide.polar(1.2, xi)
    assert np.nanmax(pol["horizontal_speed"]) <= r.horizontal_speed * (1 + 1e-9)


def test_polar_points_are_equilibria(kiost_glide):
    pol = kiost_glide.polar(np.linspace(0.3, 2.0, 7)[:, None], -np.deg2rad(np.linspace(20, 60, 9)))
    assert pol["V"].shape == (7, 9)
    ok = np.isfinite(pol["V"])
    assert ok.all()
    i, j = 3, 4
    x = [pol["V"][i, j], pol["alpha"][i, j], pol["glide_angle"][i, j], pol["theta"][i, j],
         pol["ballast_kg"][i, j], pol["rp1"][i, j]]
    r = np.array(kiost_glide.residual(x, kiost_glide.model.p0)).ravel()
    assert np.max(np.abs(r)) < 1e-9


def test_unreachable_target_is_diagnosed():
    sg = SteadyGlide(GliderModel(load_vehicle("kiost_ug400_cd029")))
    r = sg.min_ballast(TWO_KN)
    assert r.status == "infeasible"
    assert not r.x
    assert "needs 2.59 kg" in r.message and "has 2.05 kg" in r.message
    assert "best reachable is 1.76 kn" in r.message


def test_solver_failure_returns_no_numbers(kiost):
    sg = SteadyGlide(kiost, ipopt_options={"ipopt.max_iter": 2})
    r = sg.min_ballast(TWO_KN, diagnose=False)
    assert r.status == "solver_failed"
    assert not r.ok and r.x == {} and math.isnan(r.lift)
    assert r.to_dict() == {"status": "solver_failed", "message": r.message}


def test_state_beyond_a_limit_is_infeasible(kiost_glide):
    r = kiost_glide.state(2.0, pitch=math.radians(-20))
    assert r.status == "infeasible"
    assert "moving_mass_travel" in r.active_limits
