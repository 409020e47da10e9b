"""Dynamics, actuators and integrators against independent references."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from glider_ocp import GliderModel, InputError, SteadyGlide, load_vehicle
from glider_ocp.actuators import ActuatorConfig, actuator_rhs, pump_flow_limit
from glider_ocp.dynamics import GliderDynamics, mass_properties
from glider_ocp.integrators import collocation_step, cvodes_reference, rk4_step, run, simulator

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def model():
    return GliderModel(load_vehicle("kiost_ug400"))


@pytest.fixture(scope="module")
def dyn3(model):
    return GliderDynamics(model, "3dof")


@pytest.fixture(scope="module")
def dyn6(model):
    return GliderDynamics(model, "6dof")


@pytest.fixture(scope="module")
def glides(model):
    sg = SteadyGlide(model)
    out = [sg.min_ballast(1.0289, 1.0), sg.min_ballast(0.8, -1.0),
           sg.state(2.0, pitch=-math.radians(40)), sg.state(-1.0, pitch=math.radians(30))]
    assert all(g.ok for g in out)
    return out


@pytest.mark.parametrize("which", ["3dof", "6dof"])
def test_steady_glide_is_equilibrium(which, dyn3, dyn6, glides, model):
    dyn = dyn3 if which == "3dof" else dyn6
    moving = {"x", "y", "z"}
    for g in glides:
        x, u = dyn.from_steady(g, depth=120.0)
        xd = dyn.states.unpack(np.array(dyn.f(x, u, model.p0)))
        res = max(abs(v) for k, v in xd.items() if k not in moving)
        assert res <= 1e-8, (which, g.x, xd)
        assert xd["x"] == pytest.approx(g.horizontal_speed, rel=1e-10)
        assert xd["z"] == pytest.approx(g.vertical_speed, rel=1e-10)


def test_6dof_in_plane_reproduces_3dof(dyn3, dyn6, model):
    rng = np.random.default_rng(1)
    for _ in range(20):
        s = {"z": rng.uniform(5, 300), "theta": rng.uniform(-0.8, 0.8),
             "u": rng.uniform(0.1, 1.8), "w": rng.uniform(-0.3, 0.3),
             "q": rng.uniform(-0.05, 0.05), "rp1": rng.uniform(-0.1, 0.1),
             "dV": rng.uniform(-2e-3, 2e-3)}
        c = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-2e-3, 2e-3), 0.0])
        x3 = dyn3.state_vector(**s)
        x6 = dyn6.state_vector(**s)
        d3 = dyn3.states.unpack(np.array(dyn3.f(x3, c, model.p0)))
        d6 = dyn6.states.unpack(np.array(dyn6.f(x6, c, model.p0)))
        for k, v in d3.items():
            assert d6[k] == pytest.approx(v, rel=1e-10, abs=1e-12), k
        for k in ("y", "phi", "psi", "v", "p", "r"):
            assert d6[k] == 0.0


def test_numpy_rhs_agrees(dyn6, model):
    """The benchmark's independent numpy right-hand side matches the CasADi one."""
    spec = importlib.util.spec_from_file_location("bench", ROOT / "scripts" / "bench_simulate.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    rng = np.random.default_rng(2)
    pd = model.values
    for _ in range(10):
        s = {"z": rng.uniform(0.1, 300), "phi": rng.uniform(-0.3, 0.3),
             "theta": rng.uniform(-0.8, 0.8), "psi": rng.uniform(-3, 3),
             "u": rng.uniform(0.1, 1.8), "v": rng.uniform(-0.2, 0.2),
             "w": rng.uniform(-0.3, 0.3), "p": rng.uniform(-0.1, 0.1),
             "q": rng.uniform(-0.05, 0.05), "r": rng.uniform(-0.05, 0.05),
             "rp1": rng.uniform(-0.1, 0.1), "dV": rng.uniform(-2e-3, 2e-3),
             "rudder": rng.uniform(-0.4, 0.4)}
        x = dyn6.state_vector(**s)
        c = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-3e-3, 3e-3), rng.uniform(-1, 1)])
        ref = bench.numpy_rhs(0.0, x, c, pd)
        got = np.array(dyn6.f(x, c, model.p0)).ravel()
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-12)


def test_mass_properties_parallel_axis(model):
    p = model.numeric()
    for rp in (-0.1, 0.03, 0.1):
        mp = mass_properties(p, rp, 1e-3)
        inertia = np.array(ca.DM(mp.inertia))
        # direct: file inertia (mass at x = 0) + m_p [(y^2+z^2) - ...] change of the point mass
        r0, r1 = np.array([0, 0, p.moving_mass_z]), np.array([rp, 0, p.moving_mass_z])

        def point(r):
            return p.moving_mass * (r @ r * np.eye(3) - np.outer(r, r))

        base = np.diag([p.inertia_xx, p.inertia_yy, p.inertia_zz])
        np.testing.assert_allclose(inertia, base + point(r1) - point(r0), atol=1e-12)
        xg = float(ca.DM(mp.xg))
        assert xg * p.mass == pytest.approx((p.mass - p.moving_mass) * p.fixed_cg_x
                                            + p.moving_mass * rp)
        assert float(ca.DM(mp.xb)) == pytest.approx(p.bladder_x * 1e-3 / (p.mass / p.rho + 1e-3))


def test_neutral_trim_stays_put(dyn3, dyn6, model):
    p = model.numeric()
    rp_trim = -(p.mass - p.moving_mass) * p.fixed_cg_x / p.moving_mass
    for dyn in (dyn3, dyn6):
        x0 = dyn.state_vector(z=50.0, rp1=rp_trim)
        u = np.array([rp_trim, 0.0, 0.0])
        X = run(simulator(rk4_step(dyn.f, 0.5), 1200), x0, u, model.p0)
        assert np.max(np.abs(X - x0[:, None])) < 1e-12


def _perturbed(dyn, glide):
    x, u = dyn.from_steady(glide, depth=80.0)
    d = {"theta": 0.05, "w": 0.05, "q": 0.01}
    if dyn.dof == "6dof":
        d.update({"v": 0.05, "r": 0.01, "phi": 0.05})
    for k, v in d.items():
        x[dyn.states.index(k)] += v
    return x, u


@pytest.mark.parametrize("which", ["3dof", "6dof"])
def test_rk4_order_of_convergence(which, dyn3, dyn6, glides, model):
    """Least-squares slope of log(error) against log(h); reference RK4 at h_min / 16.

    The perturbation is chosen so that the |q| q, |v| v, ... cross-flow terms (whose second
    derivative jumps at zero) see few zero crossings; CVODES is checked against the reference.
    """
    dyn = dyn3 if which == "3dof" else dyn6
    x0, u = dyn.from_steady(glides[0], depth=80.0)
    pert = {"theta": -0.05, "q": 0.01, "w": 0.02}
    if which == "6dof":
        pert.update({"v": 0.02, "r": 0.01, "phi": 0.02, "p": 0.05})
    for k, v in pert.items():
        x0[dyn.states.index(k)] += v
    T = 4.0 if which == "3dof" else 2.0
    hs = [0.4, 0.2, 0.1, 0.05] if which == "3dof" else [0.02, 0.01, 0.005]
    ref = run(simulator(rk4_step(dyn.f, hs[-1] / 16), round(T / hs[-1] * 16)), x0, u,
              model.p0)[:, -1]
    cv = run(cvodes_reference(dyn.f, T, 1, rtol=1e-12, atol=1e-12), x0, u, model.p0)[:, -1]
    assert np.max(np.abs(cv - ref)) < 1e-8
    errs = [np.max(np.abs(run(simulator(rk4_step(dyn.f, h), round(T / h)), x0, u,
                                  model.p0)[:, -1] - ref)) for h in hs]
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert abs(slope - 4.0) <= 0.2, (errs, slope)


def test_collocation_step_agrees(dyn3, glides, model):
    x0, u = _perturbed(dyn3, glides[0])
    rad = collocation_step(dyn3.f, 0.25, degree=3)
    xr = run(simulator(rad, 40), x0, u, model.p0)[:, -1]
    ref = run(cvodes_reference(dyn3.f, 10.0, 1, rtol=1e-12, atol=1e-12), x0, u,
              model.p0)[:, -1]
    np.testing.assert_allclose(xr, ref, atol=2e-6)


def test_cvodes_and_rk4_agree_over_dive_cycle(dyn3, model):
    """Open-loop dive and climb (commands of a dive/climb schedule), 700 s."""
    p = model.numeric()
    sg = SteadyGlide(model)
    half = 0.5 * p.ballast_capacity
    dive = sg.state(p.rho * half, pitch=-math.radians(40))
    climb = sg.state(-p.rho * half, pitch=math.radians(40))
    x0, _ = dyn3.from_steady(dive, depth=30.0)
    n = 140
    U = np.zeros((3, n))
    U[0, :50], U[1, :50] = dive.x["rp1"], -half
    U[0, 50:], U[1, 50:] = climb.x["rp1"], half
    dt = 5.0
    X_rk = run(simulator(rk4_step(dyn3.f, dt, substeps=50), n), x0, U, model.p0)
    X_cv = run(cvodes_reference(dyn3.f, dt, n, rtol=1e-9, atol=1e-10), x0, U, model.p0)
    iz, ith = dyn3.states.index("z"), dyn3.states.index("theta")
    assert np.max(X_rk[iz]) > 150
    assert np.max(np.abs(X_rk[iz] - X_cv[iz])) < 1e-3
    assert np.max(np.abs(X_rk[ith] - X_cv[ith])) < 1e-5


def test_actuator_limits_and_pump_law(model):
    p = model.numeric()
    cfg = ActuatorConfig()
    a = type("A", (), {"rp1": 0.0, "dV": 0.0, "rudder": 0.0, "energy": 0.0})
    c = type("C", (), {"rp1_cmd": 5.0, "dV_cmd": 1.0, "rudder_cmd": -3.0})
    for depth in (0.0, 50.0, 250.0, 400.0):
        rates, out = actuator_rhs(p, a, c, depth, cfg)
        dp = p.rho * p.g * depth
        q = min(p.pump_flow, p.pump_max_power / dp) if dp > 0 else p.pump_flow
        assert float(rates["dV"]) == pytest.approx(q)
        assert float(pump_flow_limit(p, depth)) == pytest.approx(q)
        assert float(rates["rp1"]) == pytest.approx(p.moving_mass_speed)
        assert float(rates["rudder"]) == pytest.approx(-cfg.rudder_rate)
        assert float(out["pump_power"]) == pytest.approx(dp * q / p.pump_efficiency)
        assert float(out["pump_power"]) <= p.pump_max_power / p.pump_efficiency + 1e-9
        assert all(float(out[k]) == 1.0 for k in ("sat_rp1", "sat_ballast", "sat_rudder"))


def test_saturated_commands_keep_states_within_limits(dyn6, model):
    p = model.numeric()
    x0 = dyn6.state_vector(z=100.0, u=0.5)
    U = np.zeros((3, 400))
    U[:, :200] = np.array([[1.0], [1.0], [2.0]])
    U[:, 200:] = np.array([[-1.0], [-1.0], [-2.0]])
    X = run(simulator(rk4_step(dyn6.f, 1.0, substeps=20), 400), x0, U, model.p0)
    s = dyn6.states
    rp, dv, rd = X[s.index("rp1")], X[s.index("dV")], X[s.index("rudder")]
    assert rp.max() <= p.moving_mass_travel_max + 1e-12
    assert rp.min() >= p.moving_mass_travel_min - 1e-12
    assert dv.max() <= 0.5 * p.ballast_capacity + 1e-12
    assert dv.min() >= -0.5 * p.ballast_capacity - 1e-12
    assert np.max(np.abs(rd)) <= ActuatorConfig().rudder_limit + 1e-12
    assert rp.max() == pytest.approx(p.moving_mass_travel_max, abs=1e-9)


def test_bad_input_raises(model):
    with pytest.raises(InputError):
        GliderDynamics(model, "4dof")
    dyn = GliderDynamics(model, "3dof")
    with pytest.raises(InputError):
        rk4_step(dyn.f, -0.1)
    with pytest.raises(InputError):
        rk4_step(dyn.f, 0.1, substeps=0)
    with pytest.raises(InputError):
        dyn.state_vector(altitude=3.0)
    with pytest.raises(InputError):
        ActuatorConfig(rudder_rate=-1.0).check(0.1)
    with pytest.raises(InputError):
        ActuatorConfig(servo_gain=50.0).check(0.1)
