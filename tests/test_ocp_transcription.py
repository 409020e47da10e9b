"""The cycle OCP's transcriptions: collocation steps, quadrature states, stage-assembled
derivatives, the grid and the NLP layout."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from glider_ocp.ocp import (
    Collocation,
    CycleGrid,
    CycleOptimizer,
    CycleProblem,
    MultipleShooting,
    make_optimizer,
)


@pytest.mark.parametrize("scheme", ["legendre", "radau"])
def test_collocation_step_against_the_exponential(scheme):
    """One collocation step of x' = lam x against exp(lam h): order 2d (Gauss) or 2d - 1
    (Radau IIA); and Radau damps a stiff mode (R(-inf) = 0) where Gauss keeps |R| -> 1."""
    c = Collocation(10, 3, scheme)
    order = 6 if scheme == "legendre" else 5

    def step(z):  # [C^T - z I] on the interior points, x0 = 1, then the end value
        A = c.C[1:, 1:].T - z * np.eye(3)
        xi = np.linalg.solve(A, -c.C[0, 1:])
        return c.D[0] + c.D[1:] @ xi

    errs = [abs(step(-h) - math.exp(-h)) for h in (0.2, 0.1)]
    assert math.log2(errs[0] / errs[1]) == pytest.approx(order + 1, abs=0.3)
    stiff = abs(step(-1e4))
    assert (stiff < 1e-3) if scheme == "radau" else (stiff > 0.99)

def test_eliminated_states_match_full_collocation(kiost):
    """The collocation stage with the position and energy as quadratures equals collocating
    all nine states: solved by a root-finder on the full equations."""
    pr = CycleProblem(kiost, "speed")
    c = Collocation(10, 3)
    nx, d = len(pr.states), c.degree
    x0 = pr.states.pack({"x": 0.0, "z": 60.0, "theta": -0.5, "u": 0.45, "w": 0.04,
                         "q": 0.01, "rp1": 0.02, "dV": -4e-4, "energy": 100.0})
    u0 = pr.controls.pack({"rp1_rate": 1.5e-3, "q_pump": 4e-6, "q_valve": 0.0})
    pe = np.concatenate([kiost.p0, [3.0]])  # a 3 s interval
    Zf = ca.SX.sym("Z", nx, d)
    pts = [ca.DM(x0)] + [Zf[:, j] for j in range(d)]
    res = [sum(c.C[r, j] * pts[r] for r in range(d + 1)) - pr.f_tau(pts[j], u0, pe)
           for j in range(1, d + 1)]
    solve = ca.rootfinder("full", "newton", ca.Function("r", [ca.vec(Zf)], [ca.vertcat(*res)]))
    zf = np.array(solve(np.tile(x0, d))).reshape(d, nx)
    end = c.D[0] * x0 + sum(c.D[j + 1] * zf[j] for j in range(d))
    col = Collocation.collocated(pr)
    assert [pr.states.names[i] for i in col] == ["z", "theta", "u", "w", "q", "rp1", "dV"]
    R, xend = c.stage(pr)(x0, zf[:, col].ravel(), u0, pe)
    assert np.max(np.abs(np.array(R))) < 1e-9
    np.testing.assert_allclose(np.array(xend).ravel(), end, rtol=1e-11, atol=1e-11)

@pytest.mark.parametrize("objective, method", [("speed", "collocation"),
                                               ("sizing", "collocation"),
                                               ("speed", "shooting"),
                                               ("sizing", "shooting"),
                                               ("speed", "shooting_rk4")])
def test_stage_derivatives_equal_whole_nlp_ad(kiost, objective, method):
    """Gradient, Jacobian and Hessian assembled stage by stage equal CasADi's AD of the whole
    NLP (SX for collocation, MX for shooting: for the implicit step CasADi's own derivatives
    of its root-finder) at a random point, random multipliers; so does the constraint value
    returned beside the Jacobian."""
    meth = (Collocation(20) if method == "collocation" else MultipleShooting(20, 8, "rk4")
            if method == "shooting_rk4" else MultipleShooting(20))
    opt = CycleOptimizer(CycleProblem(kiost, objective), meth)
    nd = opt.nlp_dict
    ref = ca.nlpsol("ref", "ipopt", nd, {"print_time": False, "ipopt.print_level": 0})
    rng = np.random.default_rng(1)
    q = opt.problem_values(depth=40.0)  # short phases: RK4 steps of about 0.5 s
    x = opt.initial_guess(kiost.p0, q) * (1 + 0.05 * rng.standard_normal(nd["x"].numel()))
    p = np.concatenate([kiost.p0, q])
    lam = rng.standard_normal(nd["g"].numel())
    for key, name, args in (("grad_f", "nlp_grad_f", [x, p]), ("jac_g", "nlp_jac_g", [x, p]),
                            ("hess_lag", "nlp_hess_l", [x, p, 0.7, lam])):
        # .call: a single-output Function called directly returns the matrix itself
        mine = np.array(ca.densify(opt.derivatives[key].call(args)[-1]))
        theirs = np.array(ca.densify(ref.get_function(name).call(args)[-1]))
        if key == "hess_lag":
            mine, theirs = np.triu(mine), np.triu(theirs)
        assert np.all(np.isfinite(theirs)) and np.abs(theirs).max() > 0
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-10 * np.abs(theirs).max())
    g_jac = np.array(opt.derivatives["jac_g"](x, p)[0]).ravel()
    np.testing.assert_allclose(g_jac, np.array(opt.nlp_function(x, p)[1]).ravel(), rtol=0,
                               atol=1e-12)


def test_grid_resample_and_layout_round_trip(kiost):
    """A cycle's scaled variables unpack to what was packed; resampling onto the same grid
    passes the cycle through, onto a finer one keeps the end states."""
    opt = make_optimizer(kiost, "speed", intervals=10)
    q = opt.problem_values(depth=40.0)
    X, U, T, K = opt.steady_guess(kiost.p0, q)
    X2, U2, T2, K2 = opt.layout.unpack(opt.problem, opt.pack(X, U, T, K))
    np.testing.assert_allclose(X2, X, rtol=1e-15)
    np.testing.assert_allclose(T2, T, rtol=1e-15)
    np.testing.assert_allclose(U2, U, atol=0)
    assert K2 is None and opt.layout["N"] == opt.layout.N == 10
    grid = opt.grid
    t = grid.times(T)
    assert grid.resample(t, X, U, T)[0] is X
    fine = CycleGrid(20)
    Xf, Uf = fine.resample(t, X, U, T)
    assert Xf.shape == (X.shape[0], 21) and Uf.shape == (U.shape[0], 20)
    np.testing.assert_allclose(Xf[:, 0], X[:, 0])
    np.testing.assert_allclose(Xf[:, -1], X[:, -1])
    assert fine.times(T)[-1] == pytest.approx(t[-1])
