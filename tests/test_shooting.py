"""Multiple shooting with the implicit collocation step (issue 28): its order on a linear ODE
with a known solution, its stability where RK4 at the same step blows up, and the cycle
optimum against collocation's on the same grid (the same discretisation, condensed)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from glider_ocp.errors import InputError
from glider_ocp.integrators import rk4_step
from glider_ocp.ocp import RK4_MAX_STEP, MultipleShooting, make_optimizer


class _Names(list):
    """A state or control list with the scales the step reads."""

    def __init__(self, names, scale):
        super().__init__(names)
        self.scale = np.asarray(scale, dtype=float)


def linear_problem(A: np.ndarray, B: np.ndarray) -> SimpleNamespace:
    """x' = A x + B u, plus a quadrature state q' = x_0 (no rate depends on it), in the
    shape of a CycleProblem's dynamics: f_tau(x, u, [p; h]) = h f."""
    n = A.shape[0]
    x, u, pe = ca.SX.sym("x", n + 1), ca.SX.sym("u", 1), ca.SX.sym("pe", 2)
    rate = ca.vertcat(ca.mtimes(ca.DM(A), x[:n]) + ca.DM(B) * u, x[0])
    return SimpleNamespace(states=_Names([f"x{i}" for i in range(n + 1)], np.ones(n + 1)),
                           controls=_Names(["u"], [1.0]),
                           f_tau=ca.Function("f_tau", [x, u, pe], [pe[-1] * rate]))


def exact(A, B, x0, u, t):
    """The exact solution from x0 = [x; q] under the constant u: expm of the system
    augmented with the quadrature and the input."""
    n = A.shape[0]
    M = np.zeros((n + 2, n + 2))
    M[:n, :n], M[:n, n + 1] = A, B
    M[n, 0] = 1.0
    return (expm(M * t) @ np.concatenate([x0, [u]]))[:n + 1]


def shoot(meth: MultipleShooting, prob, x0, u, h, steps):
    F = meth.step(prob)
    x = np.array(x0, dtype=float)
    for _ in range(steps):
        x = np.array(F(x, u, [0.0, h], x, np.zeros(F.size1_in(4)))[1]).ravel()
    return x


OSC_A = np.array([[0.0, 1.0], [-4.0, -0.4]])  # a damped oscillator, omega 2 rad/s
OSC_B = np.array([0.0, 1.0])


@pytest.mark.parametrize("scheme, degree, order", [("legendre", 2, 4), ("radau", 2, 3),
                                                   ("legendre", 1, 2)])
def test_step_converges_at_its_order(scheme, degree, order):
    """Over 2 s of the forced oscillator the end error against expm falls as h^order
    (Gauss 2d, Radau IIA 2d - 1), the quadrature state's too."""
    prob = linear_problem(OSC_A, OSC_B)
    meth = MultipleShooting(10, scheme=scheme, degree=degree)
    x0, u = np.array([1.0, 0.0, 0.0]), 0.5
    ref = exact(OSC_A, OSC_B, x0, u, 2.0)
    errs = [np.abs(shoot(meth, prob, x0, u, 2.0 / n, n) - ref).max() for n in (8, 16)]
    assert math.log2(errs[0] / errs[1]) == pytest.approx(order, abs=0.3)


def test_substeps_chain_the_step():
    """Two substeps over h are two steps over h / 2."""
    prob = linear_problem(OSC_A, OSC_B)
    x0, u = np.array([1.0, 0.0, 0.0]), 0.5
    two = shoot(MultipleShooting(10, substeps=2), prob, x0, u, 0.5, 1)
    np.testing.assert_allclose(two, shoot(MultipleShooting(10), prob, x0, u, 0.25, 2),
                               rtol=0, atol=1e-12)


def test_step_is_stable_where_rk4_blows_up():
    """The glider's heave/pitch pair (eigenvalues -2.8 +- 1.5i 1/s) over 20 s steps, as a
    100-interval cycle takes them: RK4 (stable for h |lambda| < 2.8) grows without bound,
    the Gauss step (A-stable) decays, the Radau step (L-stable) damps it to nothing."""
    A = np.array([[-2.8, 1.5], [-1.5, -2.8]])
    assert np.allclose(sorted(np.linalg.eigvals(A).imag), [-1.5, 1.5])
    prob = linear_problem(A, np.zeros(2))
    x0 = np.array([1.0, 1.0, 0.0])
    rk = rk4_step(prob.f_tau, 1.0)
    x = x0.copy()
    for _ in range(30):
        x = np.array(rk(x, 0.0, [0.0, 20.0])).ravel()
    assert np.abs(x[:2]).max() > 1e20
    gauss = shoot(MultipleShooting(10), prob, x0, 0.0, 20.0, 30)
    radau = shoot(MultipleShooting(10, scheme="radau"), prob, x0, 0.0, 20.0, 30)
    assert np.abs(gauss[:2]).max() < 0.1
    assert np.abs(radau[:2]).max() < 1e-20
    # the quadrature of x_0 stays near the exact integral (the mode decays within a step)
    assert gauss[2] == pytest.approx(exact(A, np.zeros(2), x0, 0.0, 600.0)[2], abs=0.05)


def test_shooting_optimum_is_the_collocation_optimum(kiost):
    """On the same grid and degree the shooting NLP is the collocation NLP with the stage
    unknowns eliminated by Newton's method, so their KKT points are the same: collocation
    started from the shooting optimum stays there to the solvers' tolerance (tol 1e-10:
    measured 6e-11 in the objective, 7e-8 in the scaled states), and the CVODES
    re-simulation check passes with the same error; no stability cap on the phases."""
    tight = {"ipopt.tol": 1e-10, "ipopt.acceptable_iter": 0}
    s = make_optimizer(kiost, "speed", method="shooting", intervals=20, ipopt_options=tight)
    assert s.method.max_phase_duration() >= 1e5
    q = s.problem_values(depth=60.0)
    rs = s.solve(None, q)
    assert rs.ok, rs.message
    c = make_optimizer(kiost, "speed", method="collocation", intervals=20,
                       ipopt_options=tight)
    rc = c.solve(None, q, start=rs)
    assert rc.ok, rc.message
    assert rc.objective_value == pytest.approx(rs.objective_value, rel=1e-8)
    assert rc.cycle_time == pytest.approx(rs.cycle_time, rel=1e-6)
    sc = s.problem.states.scale[:, None]
    np.testing.assert_allclose(rc.X / sc, rs.X / sc, rtol=0, atol=1e-5)
    assert 0 < rs.resim_final_error < 1.0
    assert rs.resim_final_error == pytest.approx(rc.resim_final_error, rel=1e-4)


def test_rk4_shooting_is_kept_and_capped():
    """The old RK4 shooting stays available (``scheme="rk4"``, ``make_optimizer(...,
    "shooting_rk4")``), its phases capped to keep each substep within RK4's stability
    (h |lambda| < 2.8 at the heave mode's ~3 1/s: RK4_MAX_STEP)."""
    m = MultipleShooting(20, 8, "rk4")
    assert m.rk is None and m.hidden_scale(None).size == 0
    assert m.max_phase_duration() * m.grid.longest_fraction() / 8 == pytest.approx(
        RK4_MAX_STEP)
    assert MultipleShooting(20).max_phase_duration() >= 1e5


def test_bad_settings_are_refused():
    with pytest.raises(InputError, match="scheme 'euler'"):
        MultipleShooting(10, scheme="euler")
    with pytest.raises(InputError, match="substeps 0"):
        MultipleShooting(10, substeps=0)
    with pytest.raises(InputError, match="degree 9"):
        MultipleShooting(10, degree=9)
