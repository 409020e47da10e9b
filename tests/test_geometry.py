"""Myring hull against an independent numpy profile integrated by scipy quadrature."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from glider_ocp.errors import InfeasibleError
from glider_ocp.geometry import MyringHull, fit_myring, hull_summary


def numpy_myring(x, length, d, a, c, n, theta):
    """Myring (1976) profile written again, from the paper's definitions, for cross-checks."""
    lf = length - c
    if x <= a:
        return 0.5 * d * (1 - ((x - a) / a) ** 2) ** (1 / n)
    if x <= lf:
        return 0.5 * d
    xi = x - lf
    t = math.tan(theta)
    return 0.5 * d - (3 * d / (2 * c**2) - t / c) * xi**2 + (d / c**3 - t / c**2) * xi**3


CASES = [(2.2, 0.28, 0.5, 0.8, 2.0, 25.0), (2.2, 0.28, 0.45, 0.7, 1.3, 18.0),
         (1.386, 0.191, 0.191, 0.541, 2.0, 25.0), (1.8, 0.3, 0.4, 0.9, 3.0, 12.0)]


@pytest.mark.parametrize("length,d,a,c,n,tdeg", CASES)
def test_integrals_match_quadrature(length, d, a, c, n, tdeg):
    l = length  # noqa: E741 - Myring's symbol
    th = math.radians(tdeg)
    hull = MyringHull(l, d, a, c, n, th)

    def r(x):
        return numpy_myring(x, l, d, a, c, n, th)

    pts = [a, l - c]
    vol = quad(lambda x: math.pi * r(x) ** 2, 0, l, points=pts, limit=200)[0]
    mom = quad(lambda x: x * math.pi * r(x) ** 2, 0, l, points=pts, limit=200)[0]
    h = 1e-7

    def ds(x):
        dr = (r(min(x + h, l)) - r(max(x - h, 0))) / (min(x + h, l) - max(x - h, 0))
        return 2 * math.pi * r(x) * math.sqrt(1 + dr**2)

    area = quad(ds, 1e-9, l - 1e-9, points=pts, limit=400)[0]
    assert float(hull.volume()) == pytest.approx(vol, rel=1e-7)
    assert float(hull.centre_of_buoyancy()) == pytest.approx(mom / vol, rel=1e-7)
    assert float(hull.wetted_area()) == pytest.approx(area, rel=1e-4)
    cp = vol / (math.pi * d**2 / 4 * l)
    assert float(hull.prismatic_coefficient()) == pytest.approx(cp, rel=1e-7)


def test_remus_volume_published():
    """Prestero (2001): REMUS Myring parameters give 0.0317 m3."""
    hull = MyringHull(0.191 + 0.654 + 0.541, 0.191, 0.191, 0.541, 2.0, math.radians(25))
    assert float(hull.volume()) == pytest.approx(0.0317, abs=5e-5)


def test_kiost_hull_consistent_with_reference_range(kiost):
    """REFERENCES sec. 1: 2.2 m x 0.28 m REMUS-like Myring hull, ~108-117 kg, C_p 0.78-0.84."""
    s = hull_summary(MyringHull.from_vehicle(kiost.vehicle), 1025.0)
    assert 107 <= s["displacement_kg"] <= 117
    assert 0.77 <= s["prismatic_coefficient"] <= 0.84
    assert s["wetted_area_m2"] == pytest.approx(1.70, abs=0.06)


def test_tail_closes_with_its_angle():
    th = math.radians(25)
    hull = MyringHull(2.2, 0.28, 0.5, 0.8, 2.0, th)
    x, r = hull.profile(2001)
    assert r[0] == pytest.approx(0.0, abs=1e-12)
    assert r[-1] == pytest.approx(0.0, abs=1e-12)
    assert np.max(r) == pytest.approx(0.14)
    slope = (r[-1] - r[-2]) / (x[-1] - x[-2])
    assert slope == pytest.approx(-math.tan(th), rel=2e-3)


def test_fit_hits_target_volume():
    target = 108.0 / 1025.0
    hull = fit_myring(2.2, 0.28, target, 0.45, 0.7)
    assert float(hull.volume()) == pytest.approx(target, rel=1e-6)
    with pytest.raises(InfeasibleError, match="reachable"):
        fit_myring(2.2, 0.28, 0.2, 0.45, 0.7)
