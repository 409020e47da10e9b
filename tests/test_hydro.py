"""Hydrodynamic families, conversions between them and estimates from geometry."""

from __future__ import annotations

import math

import pytest

from glider_ocp import GliderModel, load_vehicle
from glider_ocp.hydro import (
    HydroModel,
    family_from_quadratic,
    lamb_factors,
    wing_lift_slope,
)


def test_lamb_factors_reference():
    """REFERENCES sec. 1: l/d = 7.86 gives k1 = 0.030, k2 = 0.943, k' = 0.835."""
    k1, k2, kp = lamb_factors(2.2, 0.28)
    assert k1 == pytest.approx(0.030, abs=6e-4)
    assert k2 == pytest.approx(0.943, abs=6e-4)
    assert kp == pytest.approx(0.835, abs=6e-4)


def test_lamb_factors_sphere_limit():
    """A sphere has k1 = k2 = 1/2 and no rotational added inertia."""
    k1, k2, kp = lamb_factors(1.0, 0.99999)
    assert k1 == pytest.approx(0.5, abs=1e-3) and k2 == pytest.approx(0.5, abs=1e-3)
    assert kp == pytest.approx(0.0, abs=1e-3)


def test_kiost_added_mass_matches_reference(kiost):
    """About 3.3 kg axial and 102 kg hull heave added mass (REFERENCES sec. 1)."""
    v = kiost.values
    assert v["added_mass_x"] == pytest.approx(3.3, abs=0.15)
    hull_heave = 0.943 * 1025 * 0.1057
    assert v["added_mass_y"] == pytest.approx(hull_heave, rel=0.01)
    assert v["added_mass_z"] > v["added_mass_y"]  # wings add heave added mass


def test_wing_lift_slope_limits():
    """High aspect ratio tends to 2 pi; the formula at AR 7, 43 deg (gliderflight default)."""
    assert float(wing_lift_slope(1e6, 0.0)) == pytest.approx(2 * math.pi, rel=1e-4)
    ar, sw = 7.0, math.radians(43)
    expect = 2 * math.pi * ar / (2 + math.sqrt(ar**2 * (1 + math.tan(sw) ** 2) + 4))
    assert float(wing_lift_slope(ar, sw)) == pytest.approx(expect)


@pytest.mark.parametrize("name", ["slocum_g2", "seaglider_sg542"])
def test_quadratic_equivalent_reproduces_forces_at_its_speed(name):
    m = GliderModel(load_vehicle(name))
    V = 0.4
    K = m.quadratic_coefficients(V)
    for a in (0.0, 0.02, -0.05):
        L, D, _ = (float(x) for x in m.force_function(V, a, 0.0, m.p0))
        assert L == pytest.approx((K["K_L0"] + K["K_L"] * a) * V**2, rel=1e-10, abs=1e-12)
        assert D == pytest.approx((K["K_D0"] + K["K_D"] * a**2) * V**2, rel=1e-10)


def test_seaglider_drag_is_not_quadratic_in_speed():
    """D ~ q^(3/4): the equivalent K_D0 falls with speed as V^(-1/2)."""
    m = GliderModel(load_vehicle("seaglider_sg542"))
    k1 = m.quadratic_coefficients(0.25)["K_D0"]
    k2 = m.quadratic_coefficients(1.0)["K_D0"]
    assert k1 / k2 == pytest.approx(2.0, rel=1e-9)
    # REFERENCES sec. 2: SG542 is about 6.4 kg/m at 0.3 m/s
    assert m.quadratic_coefficients(0.3)["K_D0"] == pytest.approx(6.4, rel=0.05)


@pytest.mark.parametrize("family", ["merckelbach", "seaglider"])
def test_conversion_round_trip(family):
    src = GliderModel(load_vehicle("kiost_ug400"))
    V, rho = 1.0, src.values["rho"]
    K = src.quadratic_coefficients(V)
    fixed = {"reference_area": 0.1, "aspect_ratio": 7.0, "wing_sweep": math.radians(43),
             "oswald_e": 0.8, "length_ref": 1.8}
    coeffs = family_from_quadratic(family, K, V, rho, fixed)
    from types import SimpleNamespace

    p = SimpleNamespace(rho=rho, **fixed, **coeffs, K_M0=0, K_M=0, K_q=0)
    for a in (0.0, 0.03):
        L, D = HydroModel(family).lift_drag(p, V, a)
        assert float(L) == pytest.approx((K["K_L0"] + K["K_L"] * a) * V**2, rel=1e-9, abs=1e-9)
        assert float(D) == pytest.approx((K["K_D0"] + K["K_D"] * a**2) * V**2, rel=1e-9)
