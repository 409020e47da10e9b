"""The statics layer and the parameter catalogue, against independent statements."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from glider_ocp import GliderModel, SteadyGlide, load_vehicle
from glider_ocp.model import FAMILY_CARRIERS, QUADRATIC_UNITS, carrier, si_unit
from glider_ocp.statics import hull_volume, hydrostatic_pressure, net_buoyancy, steady_guess
from glider_ocp.vehicle import FAMILIES, FIELDS, builtin_vehicles


def _guess_by_hand(K, xi, m0, g):
    """The guess as the steady glide wrote it before statics (math, no CasADi)."""
    t = math.tan(xi) if abs(math.tan(xi)) > 1e-3 else math.copysign(1e-3, xi)
    alpha = -(K["K_D0"] + K["K_L0"] * t) / (K["K_L"] * t) if K["K_L"] > 0 else 0.0
    alpha = float(np.clip(alpha, -0.3, 0.3))
    kd = K["K_D0"] + K["K_D"] * alpha**2
    V = math.sqrt(max(abs(m0) * g * abs(math.sin(xi)), 1e-6) / kd)
    return V, alpha, xi + alpha


@pytest.mark.parametrize("xi", [-1.2, -0.6, -0.2, -1e-4, 0.0, 3e-4, 0.3, 0.9])
@pytest.mark.parametrize("m0", [-1.5, -0.2, 0.3, 2.0])
def test_steady_guess_matches_the_hand_formula(kiost, xi, m0):
    K = kiost.quadratic_coefficients()
    got = [float(v) for v in steady_guess(K, xi, m0, 9.81)]
    assert got == pytest.approx(_guess_by_hand(K, xi, m0, 9.81), rel=1e-12, abs=1e-15)


def test_steady_guess_is_finite_without_drag_or_lift():
    K = {"K_D0": 0.0, "K_D": 0.0, "K_L0": 0.0, "K_L": 0.0}
    V, alpha, theta = (float(v) for v in steady_guess(K, -0.5, 1.0, 9.81))
    assert math.isfinite(V) and alpha == 0.0 and theta == -0.5


def test_steady_guess_is_symbolic(kiost):
    xi, m0 = ca.SX.sym("xi"), ca.SX.sym("m0")
    f = ca.Function("g", [xi, m0], list(steady_guess(kiost.quadratic_coefficients(), xi, m0,
                                                       9.81)))
    assert float(f(-0.6, 1.0)[0]) == pytest.approx(
        _guess_by_hand(kiost.quadratic_coefficients(), -0.6, 1.0, 9.81)[0])


def test_buoyancy_law_is_gliderflights():
    """gliderflight (Merckelbach 2019): F = g (rho (V (1 - eps P) + dV) - m)."""
    rho, g, V, eps, dV, m = 1025.0, 9.81, 0.06, 5e-10, 2e-4, 61.3
    P = hydrostatic_pressure(rho, g, 500.0)
    assert float(P) == pytest.approx(rho * g * 500.0)
    F = net_buoyancy(rho, hull_volume(V, eps, P) + dV, m, g)
    assert float(F) == pytest.approx(g * (rho * (V * (1 - eps * rho * g * 500.0) + dV) - m))
    assert float(hydrostatic_pressure(rho, g, -3.0)) == 0.0  # above the surface: none


def test_catalogue_units_agree_with_the_vehicle_schema():
    si = {f.si_name: f.si_unit for f in FIELDS.values()}
    for k, unit in QUADRATIC_UNITS.items():
        if k in si:
            assert si[k] == unit, k
    for name, unit in si.items():
        assert si_unit(name) == unit
    with pytest.raises(KeyError):
        si_unit("no_such_parameter")


@pytest.mark.parametrize("name", builtin_vehicles())
def test_every_carrier_is_a_parameter_of_its_family(name):
    model = GliderModel(load_vehicle(name))
    assert set(FAMILY_CARRIERS) == set(FAMILIES)
    for K in ("K_D0", "K_D", "K_L"):
        c = carrier(model.vehicle.family, K)
        assert c in model.params
        # moving the carrier moves that K at the design speed
        up = model.quadratic_coefficients(p=model.pvec(**{c: model.values[c] * 1.1}))
        assert up[K] != pytest.approx(model.quadratic_coefficients()[K], rel=1e-6)


def test_lifted_limits(kiost):
    p = kiost.lifted()
    v = kiost.params.unpack(p)
    assert v["ballast_capacity"] == pytest.approx(20 * kiost.values["ballast_capacity"])
    assert v["pitch_limit"] == pytest.approx(math.radians(89))
    assert v["moving_mass_travel_max"] == pytest.approx(0.5 * kiost.values["length"])
    keep = kiost.params.unpack(kiost.lifted(pitch=False, moving_mass=False, ballast_factor=1))
    assert keep == kiost.values


# -- static stability margins ------------------------------------------------------------------
@pytest.mark.parametrize("name", builtin_vehicles())
def test_bg_and_pitch_stiffness_by_hand_from_the_file(name):
    """BG and m g BG from the vehicle file's own numbers (as written, units in the keys)."""
    from glider_ocp.statics import stability_margins

    model = GliderModel(load_vehicle(name))
    f = model.vehicle.values
    mass, mm = f["mass_kg"], f["moving_mass_kg"]
    bg = ((mass - mm) * f["fixed_cg_z_m"] + mm * f["moving_mass_z_m"]) / mass
    s = stability_margins(model, SteadyGlide(model))
    assert s["bg_m"] == pytest.approx(bg, rel=1e-12)
    assert s["pitch_stiffness_nm_per_rad"] == pytest.approx(mass * f["g_m_per_s2"] * bg,
                                                            rel=1e-12)
    x_fwd = ((mass - mm) * f["fixed_cg_x_m"] + mm * f["moving_mass_travel_max_m"]) / mass
    assert s["cg_x_m"]["travel_max"] == pytest.approx(x_fwd, rel=1e-12, abs=1e-15)
    # at rest the gravity moment vanishes at the static pitch: tan(theta) = -x_G / BG
    th = math.radians(s["static_pitch_deg"]["travel_max"])
    assert math.tan(th) == pytest.approx(-x_fwd / bg, rel=1e-9)
    # its gain at the centre: d theta / d x = -(mm / mass) / bg [rad/m], per cm in degrees
    gain = math.degrees(-(mm / mass) / bg) / 100
    assert s["static_pitch_gain_deg_per_cm"] == pytest.approx(gain, rel=1e-12)
    # the moment slope at the design speed: a central difference of the force model's
    # moment plus the Munk moment (m_f3 - m_f1) V^2 cos(a) sin(a)
    V, h = model.design_speed, 1e-5
    mf = model.values["added_mass_z"] - model.values["added_mass_x"]

    def moment(a):
        return (float(model.force_function(V, a, 0.0, model.p0)[2])
                + mf * V**2 * math.cos(a) * math.sin(a))

    slope = (moment(h) - moment(-h)) / (2 * h)
    assert s["total_pitch_slope_nm_per_rad"] == pytest.approx(slope, rel=1e-6)
    assert s["statically_stable_in_pitch"] == (slope < 0)


@pytest.mark.parametrize("name", ["kiost_ug400", "slocum_g2", "seaglider_sg542"])
def test_pitch_authority_is_the_steady_glide_at_the_travel_end(name):
    """The reported pitch, held at full ballast, puts the steady glide's moving mass at the
    end of its travel (the steady solver's own Newton at that pitch); the margin's sign
    agrees with where the pitch limit needs the moving mass."""
    from glider_ocp.statics import pitch_authority

    model = GliderModel(load_vehicle(name))
    sg = SteadyGlide(model)
    lo, hi = model.vehicle.ballast_limits
    for d, m0, end in ((1.0, hi, model.values["moving_mass_travel_max"]),
                       (-1.0, lo, model.values["moving_mass_travel_min"])):
        a = pitch_authority(model, sg, d)
        assert a["status"] == "ok" and a["ballast_kg"] == pytest.approx(m0)
        r = sg.state(m0, pitch=math.radians(a["pitch_deg"]))
        assert r.x["rp1"] == pytest.approx(end, abs=1e-9)
        assert a["speed_mps"] == pytest.approx(r.x["V"], rel=1e-8)
        assert a["pitch_deg"] * d < 0  # a dive pitches the nose down
        needs = a["travel_for_pitch_limit_m"]
        assert (a["margin_deg"] > 0) == (d * needs < d * end), (a, needs)
