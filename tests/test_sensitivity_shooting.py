"""Sensitivities of the cycle optimum with implicit multiple shooting (issue 28): equal to
collocation's on the same grid and degree (the same discretisation with the stage unknowns
eliminated), and to central differences of tight re-solves; the refinement policy raises
the shooting step's degree as it does collocation's; a Monte-Carlo recipe rebuilds the
shooting problem at its own degree."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from glider_ocp.ocp import FALLBACK_DEGREE, MultipleShooting, RefinementPolicy, make_optimizer
from glider_ocp.sensitivity import CycleProblem, finite_differences, relative_error, sensitivity
from glider_ocp.sweep.montecarlo import recipe_of

N = 20
PARAMS = ["K_D0", "mass_kg", "depth_m"]


@pytest.fixture(scope="module")
def solved(kiost):
    """(problem, optimum, sensitivities) of the speed cycle by shooting and by collocation."""
    out = {}
    for method in ("shooting", "collocation"):
        prob = CycleProblem(kiost, make_optimizer(kiost, "speed", "3dof", method, N))
        sol = prob.solve(prob.p_nominal)
        assert sol["ok"], method
        out[method] = (prob, sol, sensitivity(prob, PARAMS, sol))
    return out


def test_shooting_equals_collocation(solved):
    """The same NLP condensed: the same optimum and the same derivatives (to the KKT
    solves' accuracy, far below the methods' difference, which is none here)."""
    _, _, rs = solved["shooting"]
    _, _, rc = solved["collocation"]
    assert rs.output_names == rc.output_names
    y = np.array(list(rc.outputs.values()))
    np.testing.assert_allclose(list(rs.outputs.values()), y, rtol=1e-7)
    scale = np.abs(rc.jacobian) + 1e-6 * np.abs(y)[:, None]
    assert np.max(np.abs(rs.jacobian - rc.jacobian) / scale) < 1e-6
    # the sparse factorisation serves every cycle, small grids too
    assert "sparse" in rs.assumptions["linear_solver"]
    assert rs.assumptions["envelope_check_max_rel_error"] < 1e-6


def test_shooting_against_finite_differences(solved):
    """Central differences of tight (tol 1e-12) re-solves by shooting itself."""
    prob, sol, res = solved["shooting"]
    J_fd = finite_differences(prob, res, warm_from=sol, tight=True)
    rel = relative_error(res.central(), J_fd, np.array(list(res.outputs.values())),
                         res.parameters)
    assert np.max(rel) < 1e-3, rel


def test_policy_raises_the_shooting_degree():
    """Implicit shooting's step has a degree (order 2d): a failed check retries it at the
    fall-back degree as collocation does; RK4 and a degree the caller fixed are kept."""
    pol = RefinementPolicy()
    assert pol.steps("shooting", 100, None) == pol.steps("collocation", 100, None) == [
        (100, FALLBACK_DEGREE)]
    assert pol.steps("shooting", 100, 4) == []
    assert pol.steps("shooting_rk4", 100, None) == []
    grid = RefinementPolicy(refine_grid=True)
    assert grid.steps("shooting", 40, None) == [(40, FALLBACK_DEGREE),
                                                (40 * grid.grid_refinement, FALLBACK_DEGREE)]
    assert grid.steps("shooting_rk4", 40, None) == [(40 * grid.grid_refinement, None)]


def test_monte_carlo_recipe_keeps_the_shooting_degree(kiost):
    """The worker's rebuilt problem is the shooting problem at its own degree (not the
    default), and RK4 shooting, whose substeps the recipe cannot state, stays local."""
    opt = make_optimizer(kiost, "speed", "3dof", "shooting", 10, degree=3)
    prob = CycleProblem(kiost, opt)
    rec = recipe_of(prob, None, [])
    s = dict(rec.settings)
    assert (s["method"], s["degree"], s["intervals"]) == ("shooting", 3, 10)
    again = rec.build().problem.opt.method
    assert (again.name, again.degree, again.rk is not None) == ("shooting", 3, True)
    # (a stand-in: building an RK4 optimizer of enough substeps takes most of a minute)
    rk4 = SimpleNamespace(name="cycle", model=kiost,
                          opt=SimpleNamespace(method=MultipleShooting(10, 2, "rk4")))
    assert recipe_of(rk4, None, []) is None
