"""The sparse KKT path: dependent active constraints, bordering, one-sided derivatives."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from glider_ocp.sensitivity import KKTSensitivity, KKTSettings, SensitivityRefused
from glider_ocp.solvers import QUIET

N = 700  # n + m above KKTSettings.dense_max (600): the sparse path
#: The chain on which the sparse path (forced by a lower dense_max) is compared with the
#: dense one: the dense least squares costs O((n + m)^3), 13 s of SVDs at N; the two paths'
#: agreement does not depend on the chain's length, only the default switch to sparse does
#: (checked at N)
N_DENSE = 150


def _chain(duplicate: bool = True, N: int = N):
    """min sum (x_i - 2 p0 sin(i/20))^2 + sum (x_{i+1} - x_i)^2  s.t. x_i + x_{i+1}/2 <= p1,
    x_0 = 0.3 (an equality beside the bound x_0 >= 0.3), one inequality stated twice
    (numerically dependent) and x_top <= 0.6 p1 stated twice (structurally dependent)."""
    x, p = ca.SX.sym("x", N), ca.SX.sym("p", 2)
    a = 2 * np.sin(np.arange(N) / 20.0)
    f = ca.sumsqr(x - p[0] * a) + ca.sumsqr(x[1:] - x[:-1])
    rows = [x[i] + 0.5 * x[i + 1] - p[1] for i in range(N - 1)]
    top = int(np.argmax(a[:-1] + 0.5 * a[1:]))  # active for sure
    if duplicate:
        rows += [x[top] + 0.5 * x[top + 1] - p[1], x[top] - 0.6 * p[1], 2 * x[top] - 1.2 * p[1]]
    g = ca.vertcat(*rows, x[0])
    lbg = np.concatenate([np.full(len(rows), -np.inf), [0.3]])
    ubg = np.concatenate([np.zeros(len(rows)), [0.3]])
    lbx = np.full(N, -np.inf)
    lbx[0] = 0.3
    return {"x": x, "p": p, "f": f, "g": g}, lbg, ubg, lbx, np.full(N, np.inf)


def _solve(kkt, p, lbg, ubg, lbx, ubx, x0=None):
    sol = kkt.solver(x0=np.zeros(kkt.nx) if x0 is None else x0, p=p, lbg=lbg, ubg=ubg,
                     lbx=lbx, ubx=ubx)
    assert kkt.solver.stats()["success"]
    return {k: np.array(sol[k]).ravel() for k in ("x", "lam_g", "lam_x")}


def _kkt(nlp, lbg, ubg, settings: KKTSettings | None = None):
    tight = ca.nlpsol("chain", "ipopt", nlp, replace(QUIET, tol=1e-12).options())
    return KKTSensitivity(nlp, lbg, ubg, solver=tight, settings=settings)


def test_sparse_path_with_dependent_constraints_matches_fd_and_dense():
    nlp, lbg, ubg, lbx, ubx = _chain()
    kkt = _kkt(nlp, lbg, ubg)
    p0 = np.array([1.0, 1.5])
    sol = _solve(kkt, p0, lbg, ubg, lbx, ubx)
    pt = kkt.analyse(sol["x"], p0, sol["lam_g"], sol["lam_x"], lbx, ubx)
    a = pt.assumptions
    assert "sparse" in a["linear_solver"]
    # the single-variable limit stated twice: one is implied by the other; the repeated
    # two-variable one is found dependent by the probe; the bound is merged into the equality
    implied = a["licq_check"]["implied_by_dependent"]
    assert len(implied["g"]) == 1 and not a["licq"] and a["duplicate_bounds_merged"] == 1
    assert a["second_order_sufficient"] and a["kkt_residual"] < 1e-9
    D = np.eye(2)
    dx = kkt.sensitivities(pt, D, names=["p0", "p1"])["dx"]
    # central differences of tight re-solves
    for j in range(2):
        h = 1e-5
        xp = _solve(kkt, p0 + h * D[:, j], lbg, ubg, lbx, ubx, sol["x"])["x"]
        xm = _solve(kkt, p0 - h * D[:, j], lbg, ubg, lbx, ubx, sol["x"])["x"]
        fd = (xp - xm) / (2 * h)
        assert np.abs(fd - dx[:, j]).max() <= 1e-5 * np.abs(fd).max()
    # the dense path (least squares, no rows dropped) gives the same derivatives as the
    # sparse one (forced below its default size, see N_DENSE) on the same dependent set
    nlp, lbg, ubg, lbx, ubx = _chain(N=N_DENSE)
    kkt = _kkt(nlp, lbg, ubg, KKTSettings(dense_max=N_DENSE // 2))
    sol = _solve(kkt, p0, lbg, ubg, lbx, ubx)
    pt = kkt.analyse(sol["x"], p0, sol["lam_g"], sol["lam_x"], lbx, ubx)
    assert "sparse" in pt.assumptions["linear_solver"]
    assert len(pt.assumptions["licq_check"]["implied_by_dependent"]["g"]) == 1
    dx = kkt.sensitivities(pt, D, names=["p0", "p1"])["dx"]
    kkt_d = KKTSensitivity(nlp, lbg, ubg, solver=kkt.solver,
                           settings=KKTSettings(dense_max=10**6))
    pt_d = kkt_d.analyse(sol["x"], p0, sol["lam_g"], sol["lam_x"], lbx, ubx)
    assert "dense" in pt_d.assumptions["linear_solver"]
    dx_d = kkt_d.sensitivities(pt_d, D, names=["p0", "p1"])["dx"]
    assert np.abs(dx_d - dx).max() <= 1e-8 * np.abs(dx).max()


def test_weakly_active_bound_gives_one_sided_derivatives():
    # separable: x_i = c_i p unless x_j <= 1 binds; at p = 1, c_j = 1: weakly active
    x, p = ca.SX.sym("x", N), ca.SX.sym("p")
    c = 0.5 + 0.5 * np.cos(np.arange(N) / 7.0)
    j = 0
    c[j] = 1.0
    nlp = {"x": x, "p": p, "f": ca.sumsqr(x - c * p), "g": x[1:] - x[:-1] - 10.0}
    lbg, ubg = np.full(N - 1, -np.inf), np.zeros(N - 1)
    lbx, ubx = np.full(N, -np.inf), np.full(N, np.inf)
    ubx[j] = 1.0
    kkt = _kkt(nlp, lbg, ubg)
    sol = _solve(kkt, [1.0], lbg, ubg, lbx, ubx)
    pt = kkt.analyse(sol["x"], [1.0], sol["lam_g"], sol["lam_x"], lbx, ubx)
    assert j in pt.assumptions["weakly_active"]["x"]
    assert not pt.assumptions["strict_complementarity"]
    with pytest.raises(SensitivityRefused, match="one-sided"):
        kkt.sensitivities(pt, np.ones((1, 1)), names=["p"])
    s = kkt.sensitivities(pt, np.ones((1, 1)), names=["p"], one_sided="report")
    right, left = s["dx_right"][:, 0], s["dx_left"][:, 0]
    assert right[j] == pytest.approx(0.0, abs=1e-9)  # p up: held by its bound
    assert left[j] == pytest.approx(1.0, abs=1e-9)   # p down: free
    others = np.arange(N) != j
    assert np.allclose(right[others], c[others]) and np.allclose(left[others], c[others])
    assert s["kinked"][j, 0] and s["kinked"].sum() == 1


def test_one_sided_entries_in_the_result():
    from glider_ocp.sensitivity import Parameter, SensitivityResult

    pars = [Parameter(n, "-", 2.0, np.zeros(1), "primary") for n in ("a", "b")]
    J = np.array([[1.0, np.nan], [3.0, 4.0]])
    res = SensitivityResult("cycle", {"y": 1.0, "z": 2.0}, pars, J, np.zeros((1, 2)), {},
                            np.zeros(2), one_sided={"y": {"b": {"right": 2.0, "left": 1.0}}})
    assert res.central()[0, 1] == pytest.approx(1.5)
    std = res.propagate({"a": 0.1})  # the one-sided entry meets sigma 0: no harm
    assert std["y"] == pytest.approx(0.1) and std["z"] == pytest.approx(0.3)
    assert np.isnan(res.propagate({"b": 0.1})["y"])
