"""Exact parametric sensitivities of every optimum, and what parameter uncertainty does to them.

For an NLP ``min f(x, p) s.t. lbg <= g(x, p) <= ubg, lbx <= x <= ubx`` solved at ``x*`` with
multipliers ``lam_g, lam_x`` (CasADi's sign convention: the Lagrangian is
L = f + lam_g' g + lam_x' x), the optimum is a smooth function of p where the active set is
fixed, the active constraint gradients are linearly independent (LICQ), every active
inequality has a nonzero multiplier (strict complementarity) and the reduced Hessian is
positive definite (second-order sufficiency). With the active constraints c_A(x, p) = b_A
(equalities, active inequalities, active bounds), the implicit function theorem on the KKT
system gives::

    [ H    A'] [dx/dp  ]     [ H_xp ]
    [ A    0 ] [dnu/dp ] = - [ A_p  ],     H = d2L/dx2, A = dc_A/dx, H_xp = d2L/dx dp,

and the envelope theorem gives the objective's gradient from the multipliers alone,
df*/dp = dL/dp = df/dp + lam_g' dg/dp, a cross-check of the first.

:class:`KKTSensitivity` does this for any CasADi NLP: it identifies the active set with a
tolerance, merges a bound stated twice (a bound and an equality on the same variable, e.g.
the initial state), polishes the IPOPT point by Newton's method on the active-set KKT system
(IPOPT stops at a barrier parameter of ~1e-9, whose interior offsets would otherwise blur
the derivatives), checks LICQ, strict complementarity and the inertia of the KKT matrix, and
refuses (:class:`SensitivityRefused`) rather than return numbers that may be wrong. Dense
numpy linear algebra serves small systems (SVD for LICQ, eigenvalues of the reduced Hessian);
CasADi's sparse LU (``csparse``) and its LDL' inertia (``ldl``) serve OCP-sized ones, every
solve checked by its residual.

On top: :func:`glide_sensitivity` (the steady glide, :class:`~glider_ocp.steady.SteadyGlide`)
and :func:`cycle_sensitivity` (the dive-climb cycle OCP with free phase durations,
:class:`~glider_ocp.ocp.CycleOptimizer`), parameters by their public names
(:func:`resolve_parameters`), elasticities, first-order uncertainty propagation and its
Monte-Carlo check, finite-difference checks by re-solving, :func:`trajectory_sensitivity`
of a simulation, the ``glider-ocp sensitivity`` command and the report section.

Units: ``jacobian[output][parameter]`` is d(output)/d(parameter), each in the unit its name
states (``glide_angle_deg`` in degrees, ``pitch_limit_deg`` per degree, ``mean_horizontal_
speed_kn`` in knots); names without a unit suffix (K_D0 [kg/m], K_L [kg/m/rad], ...) are SI.
Elasticities (d y / d p) (p / y) are dimensionless.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .errors import InfeasibleError, InputError
from .model import GliderModel
from .units import KNOT, to_si

# ---------------------------------------------------------------------------------------------
# the KKT machinery
# ---------------------------------------------------------------------------------------------

#: Largest KKT system solved with dense numpy linear algebra.
DENSE_MAX = 600
_DEBUG = False


class SensitivityRefusedError(Exception):
    """The assumptions of the implicit function theorem fail at this optimum (with why)."""

    def __init__(self, message: str, assumptions: dict | None = None):
        super().__init__(message)
        self.assumptions = assumptions or {}


SensitivityRefused = SensitivityRefusedError


@dataclass
class KKTPoint:
    """A polished KKT point with its active set and the checks of the IFT's assumptions.

    Attributes
    ----------
    x : numpy.ndarray
        The polished primal point (the NLP's own, possibly scaled, variables).
    lam_g, lam_x : numpy.ndarray
        Multipliers (CasADi's sign convention), zero on inactive constraints.
    active_g, active_x : numpy.ndarray
        Indices of the active constraints g and of the active (or fixing) bounds.
    assumptions : dict
        Active-set size, LICQ, strict complementarity, weakly active and duplicate
        constraints, second-order sufficiency (inertia), the polish's KKT residual.
    """

    x: np.ndarray
    p: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    active_g: np.ndarray
    active_x: np.ndarray
    f: float
    assumptions: dict = field(default_factory=dict)
    factor: object = None
    C: object = None


class KKTSensitivity:
    """Parametric sensitivities of one NLP's optima by the implicit function theorem.

    Parameters
    ----------
    nlp : dict or None
        ``{"x", "p", "f", "g"}`` CasADi expressions (SX or MX). With ``solver`` it serves
        only the mixed derivatives d(grad_x L, g, f)/dp along parameter directions (forward
        over reverse, no expansion, so that an OCP's ``map`` stays a map).
    lbg, ubg : array_like
        Constraint bounds (constants; ``lbg == ubg`` marks an equality).
    solver : casadi.Function, optional
        An ``nlpsol`` built on ``nlp``: its derivative functions (``nlp_hess_l``,
        ``nlp_jac_g``, ``nlp_grad``) are re-used instead of being derived again.
    tol_active : float
        A constraint within this distance of its bound (in the NLP's scaling) is at its bound.
    tol_mult : float
        Multipliers below this magnitude count as zero (weakly active when at the bound).
    strict_licq : bool
        Refuse whenever the active constraint gradients are dependent. Otherwise a dependent
        set is accepted when the KKT system stays consistent (the dependency is structural:
        e.g. an energy state held at zero by its bound and by an idle pump whose flow is at
        its own bound); the primal sensitivities are then unique, the multipliers not.
    """

    def __init__(self, nlp: dict | None, lbg, ubg, solver: ca.Function | None = None,
                 tol_active: float = 1e-7, tol_mult: float = 1e-9, strict_licq: bool = False):
        self.lbg = np.asarray(lbg, float).ravel()
        self.ubg = np.asarray(ubg, float).ravel()
        self.tol_active, self.tol_mult, self.strict_licq = tol_active, tol_mult, strict_licq
        self._nlp = nlp
        self._dir_cache: dict[int, ca.Function] = {}
        if solver is None:
            if nlp is None:
                raise ValueError("give nlp or solver")
            solver = ca.nlpsol("kkt_nlp", "ipopt", nlp, {"print_time": False,
                                                          "ipopt.print_level": 0,
                                                          "ipopt.sb": "yes"})
        self.solver = solver
        self.nx, self.np_ = solver.size1_in("x0"), solver.size1_in("p")
        self.ng = solver.size1_out("g")
        self._hess = solver.get_function("nlp_hess_l")
        self._jac = solver.get_function("nlp_jac_g")
        self._grad = solver.get_function("nlp_grad")

    # -- evaluation helpers ------------------------------------------------------------------
    def _H(self, x, p, lam_g) -> ca.DM:
        Ht = self._hess(x, p, 1.0, lam_g)
        return Ht + Ht.T - ca.diag(ca.diag(Ht))

    def _eval(self, x, p, lam_g):
        """f, g, grad_x (f + lam_g' g), grad_p (f + lam_g' g), dg/dx."""
        fv, gv, gx, gp = self._grad(x, p, 1.0, lam_g)
        _, A = self._jac(x, p)
        return float(fv), np.array(gv).ravel(), np.array(gx).ravel(), np.array(gp).ravel(), A

    def directional(self, k: int) -> ca.Function:
        """(x, p, lam_g, D) -> d/dp [grad_x L; g; f] D for k directions D (np x k)."""
        if k in self._dir_cache:
            return self._dir_cache[k]
        if self._nlp is not None:
            x, p, f, g = (self._nlp[n] for n in ("x", "p", "f", "g"))
            kind = ca.MX if isinstance(x, ca.MX) else ca.SX
            lam = kind.sym("lam_g", self.ng)
            D = kind.sym("D", self.np_, k)
            gx = ca.gradient(f + ca.dot(lam, g), x)
            F = ca.Function("kkt_dir", [x, p, lam, D],
                            [ca.jtimes(ca.vertcat(gx, g, f), p, D)])
        else:
            xs, ps = ca.SX.sym("x", self.nx), ca.SX.sym("p", self.np_)
            lam, D = ca.SX.sym("lam_g", self.ng), ca.SX.sym("D", self.np_, k)
            fv, gv, gx, _ = self._grad(xs, ps, 1.0, lam)
            F = ca.Function("kkt_dir", [xs, ps, lam, D],
                            [ca.jtimes(ca.vertcat(gx, gv, fv), ps, D)])
        self._dir_cache[k] = F
        return F

    # -- active set --------------------------------------------------------------------------
    def _classify(self, vals, lo, hi, lam) -> np.ndarray:
        """Indices of the active constraints of one block (equalities always)."""
        eq = lo == hi
        dlo, dhi = np.abs(vals - lo), np.abs(vals - hi)
        dist = np.where(lam < 0, dlo, np.where(lam > 0, dhi, np.minimum(dlo, dhi)))
        lam_abs = np.abs(lam)
        # IPOPT's interior point: dist * |lam| ~ mu; active where the multiplier dominates
        return np.where(eq | ((lam_abs > self.tol_mult) & (lam_abs > dist)))[0]

    def _duplicates(self, A: ca.DM, act_g: np.ndarray, act_x: np.ndarray) -> dict[int, int]:
        """Active bounds on variables that an active single-variable equality already fixes.

        A bound and an equality on the same variable (the initial energy: E_0 >= 0 and
        E_0 = 0) are one constraint stated twice; the bound is dropped (its multiplier moves
        to the equality's). Returns {variable: equality row}.
        """
        eqrows = [int(i) for i in act_g if self.lbg[i] == self.ubg[i]]
        if not eqrows or not len(act_x):
            return {}
        sp = A[eqrows, :].sparsity()
        colind, row = sp.colind(), sp.row()
        counts = np.bincount(np.asarray(row, int), minlength=len(eqrows))
        single = {}
        for j in act_x:
            for k in range(colind[j], colind[j + 1]):
                if counts[row[k]] == 1:
                    single[int(j)] = eqrows[row[k]]
                    break
        return single

    def _kkt(self, H: ca.DM, A: ca.DM, act_g, act_x) -> tuple[ca.DM, ca.DM]:
        n = self.nx
        E = ca.DM(ca.Sparsity.triplet(len(act_x), n, list(range(len(act_x))),
                                      [int(j) for j in act_x]), 1.0)
        C = ca.vertcat(A[[int(i) for i in act_g], :], E)
        m = C.size1()
        return ca.blockcat([[H, C.T], [C, ca.DM(m, m)]]), C

    def factor(self, K: ca.DM, n: int) -> _KKTFactor:
        """A factorisation of the KKT matrix K (n primal rows) with verified solves."""
        # the class is defined below; Python resolves the name at call time
        return _KKTFactor(K, n)

    # -- analysis ----------------------------------------------------------------------------
    def analyse(self, x, p, lam_g, lam_x, lbx, ubx, max_rounds: int = 6) -> KKTPoint:
        """Active set, polish and checks at an IPOPT solution; raises :class:`SensitivityRefused`.

        Newton's method on the active-set KKT system F(x, nu) = [grad_x L + lam_x; c_A - b_A]
        = 0; a constraint whose multiplier takes the wrong sign leaves the set, one violated
        after the polish enters it, and the polish repeats. Constraints at their bound with a
        zero multiplier are *weakly active*: kept out of the set and checked in
        :meth:`sensitivities` (they must not move to first order).
        """
        x = np.asarray(x, float).copy()
        p = np.asarray(p, float)
        lbx, ubx = np.asarray(lbx, float), np.asarray(ubx, float)
        lam_g = np.asarray(lam_g, float).copy()
        lam_x = np.asarray(lam_x, float).copy()
        f, gv, gx, _, A = self._eval(x, p, lam_g)
        act_g = self._classify(gv, self.lbg, self.ubg, lam_g)
        act_x = self._classify(x, lbx, ubx, lam_x)
        log: list[str] = []
        dup: dict[int, int] = {}
        kkt_res = math.nan
        for _round in range(max_rounds):
            dup = self._duplicates(A, act_g, act_x)
            act_x = np.setdiff1d(act_x, list(dup)).astype(int)
            for j, i in dup.items():  # the bound's multiplier moves to the equality
                col = A[i, j]
                lam_g[i] += float(lam_x[j]) / float(col) if float(col) else 0.0
            keep_g = np.zeros(self.ng, bool)
            keep_g[act_g] = True
            keep_x = np.zeros(self.nx, bool)
            keep_x[act_x] = True
            lam_g[~keep_g] = 0.0
            lam_x[~keep_x] = 0.0
            bnd_g = _side(gv, self.lbg, self.ubg, lam_g)
            bnd_x = _side(x, lbx, ubx, lam_x)
            f, gv, gx, _, A = self._eval(x, p, lam_g)

            def resid(x, lam_g, lam_x, gv, gx, bnd_g=bnd_g, bnd_x=bnd_x, act_g=act_g,
                      act_x=act_x):
                return np.concatenate([gx + lam_x, gv[act_g] - bnd_g[act_g],
                                       x[act_x] - bnd_x[act_x]])

            r = resid(x, lam_g, lam_x, gv, gx)
            kkt_res = float(np.max(np.abs(r))) if r.size else 0.0
            for _it in range(8):
                if kkt_res < 1e-10:
                    break
                H = self._H(x, p, lam_g)
                K, _ = self._kkt(H, A, act_g, act_x)
                step, sres = self.factor(K, self.nx).solve(-r, refine=4, residual=True,
                                                           strict=True)
                t = 1.0
                for _ls in range(8):  # backtracking on the KKT residual
                    xn = x + t * step[: self.nx]
                    lgn, lxn = lam_g.copy(), lam_x.copy()
                    lgn[act_g] += t * step[self.nx: self.nx + len(act_g)]
                    lxn[act_x] += t * step[self.nx + len(act_g):]
                    fn, gvn, gxn, _gpn, An = self._eval(xn, p, lgn)
                    rn = resid(xn, lgn, lxn, gvn, gxn)
                    res_n = float(np.max(np.abs(rn)))
                    if res_n < kkt_res:
                        break
                    t *= 0.5
                if _DEBUG:
                    print("polish", _round, _it, kkt_res, res_n, t, len(act_g), len(act_x), sres,
                          file=sys.stderr)
                if not res_n < kkt_res:
                    break
                stalled = t < 0.1
                x, lam_g, lam_x, f, gv, gx, A, r = xn, lgn, lxn, fn, gvn, gxn, An, rn
                kkt_res = res_n
                if stalled:  # the active set is wrong: re-check it first
                    break
            # re-check the active set after the polish
            ineq_g = act_g[self.lbg[act_g] < self.ubg[act_g]]
            wrong_g = [int(i) for i in ineq_g
                       if _wrong_sign(gv[i], self.lbg[i], self.ubg[i], lam_g[i], self.tol_mult)]
            wrong_x = [int(j) for j in act_x if lbx[j] < ubx[j]
                       and _wrong_sign(x[j], lbx[j], ubx[j], lam_x[j], self.tol_mult)]
            out_g = np.setdiff1d(np.arange(self.ng), act_g)
            out_x = np.setdiff1d(np.arange(self.nx), np.union1d(act_x, list(dup)))
            viol_g = out_g[(gv[out_g] < self.lbg[out_g] - self.tol_active)
                           | (gv[out_g] > self.ubg[out_g] + self.tol_active)]
            viol_x = out_x[(x[out_x] < lbx[out_x] - self.tol_active)
                           | (x[out_x] > ubx[out_x] + self.tol_active)]
            if not (wrong_g or wrong_x or len(viol_g) or len(viol_x)):
                break
            log.append(f"round {_round + 1}: {len(wrong_g) + len(wrong_x)} left, "
                       f"{len(viol_g) + len(viol_x)} entered")
            act_g = np.union1d(np.setdiff1d(act_g, wrong_g), viol_g).astype(int)
            act_x = np.union1d(np.setdiff1d(act_x, wrong_x), viol_x).astype(int)
        else:
            raise SensitivityRefused("the active set does not settle: the optimum sits where "
                                     "the active set changes")
        # weakly active: at the bound with a zero multiplier -> out of the set, checked later
        ineq_g = act_g[self.lbg[act_g] < self.ubg[act_g]]
        small_g = [int(i) for i in ineq_g if abs(lam_g[i]) <= self.tol_mult]
        small_x = [int(j) for j in act_x if lbx[j] < ubx[j] and abs(lam_x[j]) <= self.tol_mult]
        act_g = np.setdiff1d(act_g, small_g).astype(int)
        act_x = np.setdiff1d(act_x, small_x).astype(int)
        out_g = np.setdiff1d(np.arange(self.ng), act_g)
        out_x = np.setdiff1d(np.arange(self.nx), np.union1d(act_x, list(dup)))
        near_g = out_g[np.minimum(np.abs(gv[out_g] - self.lbg[out_g]),
                                  np.abs(gv[out_g] - self.ubg[out_g])) <= self.tol_active]
        near_x = out_x[np.minimum(np.abs(x[out_x] - lbx[out_x]),
                                  np.abs(x[out_x] - ubx[out_x])) <= self.tol_active]
        weak = {"g": sorted(set(small_g) | {int(i) for i in near_g}),
                "x": sorted(set(small_x) | {int(j) for j in near_x})}
        H = self._H(x, p, lam_g)
        K, C = self._kkt(H, A, act_g, act_x)
        fac = self.factor(K, self.nx)
        smin, smax = fac.active_jacobian_singular_values(C)
        licq = bool(C.size1() == 0 or smin > 1e-9 * max(smax, 1.0))
        sosc = fac.second_order(C, H)
        ineq_g = act_g[self.lbg[act_g] < self.ubg[act_g]]
        ineq_x = act_x[lbx[act_x] < ubx[act_x]]
        mults = np.concatenate([np.abs(lam_g[ineq_g]), np.abs(lam_x[ineq_x])])
        assumptions = {
            "active_set_size": int(C.size1()),
            "active_equalities": int(len(act_g) - len(ineq_g)),
            "active_inequalities": len(ineq_g),
            "active_bounds": len(act_x),
            "duplicate_bounds_merged": len(dup),
            "licq": licq,
            "active_jacobian_singular_values": {"min": smin, "max": smax},
            "strict_complementarity": not (weak["g"] or weak["x"]),
            "smallest_active_inequality_multiplier": (float(np.min(mults)) if mults.size
                                                      else None),
            "weakly_active": weak,
            "second_order_sufficient": sosc,
            "kkt_residual": kkt_res,
            "polish": log or ["active set unchanged"],
            "linear_solver": fac.kind,
            "tolerances": {"active": self.tol_active, "multiplier": self.tol_mult},
        }
        reasons = []
        if not licq and self.strict_licq:
            reasons.append("LICQ fails: the active constraint gradients are linearly dependent "
                           f"(smallest singular value {smin:.3g})")
        if sosc is False:
            reasons.append("second-order sufficiency fails: the reduced Hessian is not "
                           "positive definite")
        if not kkt_res < 1e-6:
            reasons.append(f"the KKT residual after polishing is {kkt_res:.3g}")
        if reasons:
            raise SensitivityRefused("; ".join(reasons), assumptions)
        return KKTPoint(x, p, lam_g, lam_x, act_g, act_x, float(f), assumptions, fac, C)

    def sensitivities(self, pt: KKTPoint, D: np.ndarray, dbound_x: np.ndarray | None = None,
                      names: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """dx/dtheta, df/dtheta along parameter directions D (np x k), checked.

        ``dbound_x`` (nx x k) moves bounds with the parameters (a variable fixed by its
        bounds, e.g. the ballast of a best-angle glide). Returns ``dx`` (nx x k), ``df`` (k,
        chain rule), ``df_envelope`` (k, from the multipliers: dL/dp D + lam_x' dbound) and
        ``residual``. Refuses when the KKT system is inconsistent (dependent active
        constraints that move apart) or a weakly active constraint would move (the
        derivative is then one-sided), naming the constraint and the parameter.
        """
        D = np.asarray(D, float).reshape(self.np_, -1)
        k = D.shape[1]
        names = list(names) if names is not None else [f"p{j}" for j in range(k)]
        dd = np.array(self.directional(k)(pt.x, pt.p, pt.lam_g, D)).reshape(-1, k)
        Lxp, gpD, fpD = dd[: self.nx], dd[self.nx: self.nx + self.ng], dd[-1]
        rhs_x = np.zeros((len(pt.active_x), k))
        if dbound_x is not None:
            rhs_x = np.asarray(dbound_x, float)[pt.active_x, :]
        rhs = -np.vstack([Lxp, gpD[pt.active_g, :], -rhs_x])
        sol, res = pt.factor.solve(rhs, refine=10, residual=True, strict=True)
        if not res < 1e-8:
            why = ("the active constraints are linearly dependent and move apart with the "
                   "parameters (the active set changes)" if not pt.assumptions["licq"]
                   else "the KKT solve is inaccurate")
            raise SensitivityRefused(f"{why} (relative residual {res:.3g})", pt.assumptions)
        dx = sol[: self.nx]
        # weakly active constraints must stay at their bound to first order
        weak = pt.assumptions["weakly_active"]
        moving = []
        if weak["g"]:
            Aw = np.array(self._jac(pt.x, pt.p)[1][weak["g"], :])
            mot = Aw @ dx + gpD[weak["g"], :]
            moving += [(f"g[{i}]", names[j]) for (r, i) in enumerate(weak["g"])
                       for j in range(k) if abs(mot[r, j]) > 1e-7 * max(1.0, np.abs(dx).max())]
        for j in weak["x"]:
            mot = dx[j] - (dbound_x[j] if dbound_x is not None else 0.0)
            moving += [(f"x[{j}]", names[c]) for c in range(k)
                       if abs(mot[c]) > 1e-7 * max(1.0, np.abs(dx).max())]
        if moving:
            what = ", ".join(f"{c} under {q}" for c, q in moving[:6])
            raise SensitivityRefused(
                f"strict complementarity fails: {len(moving)} weakly active constraint(s) "
                f"(at the bound with a zero multiplier) would move ({what}); the derivative "
                "is one-sided", pt.assumptions)
        _, _, gfx, _ = self._grad(pt.x, pt.p, 1.0, np.zeros(self.ng))
        df = np.array(gfx).ravel() @ dx + fpD
        env = np.array(self._grad(pt.x, pt.p, 1.0, pt.lam_g)[3]).ravel() @ D
        if dbound_x is not None:  # bound multipliers price a moving bound
            env = env - pt.lam_x @ np.asarray(dbound_x, float)
        pt.assumptions["weakly_active_implied"] = bool(weak["g"] or weak["x"])
        return {"dx": dx, "df": df, "df_envelope": env, "residual": res}


class _KKTFactor:
    """KKT matrix K = [[H, C'], [C, 0]] factorised once, solves refined against K itself.

    Small systems (<= :data:`DENSE_MAX`): numpy least squares (a dependent C still gives the
    minimum-norm multipliers). Large: CasADi's sparse LDL' (no pivoting) of the regularised
    K_r = [[H + eps I, C'], [C, -eps I]], then iterative refinement x += K_r^-1 (b - K x),
    which converges to a solution of K x = b whenever that system is consistent; eps is
    tried from :data:`EPS_LIST` until the residual against the exact K is below 1e-10. The
    residual is always returned: a wrong factorisation cannot pass silently (CasADi's MUMPS
    and CSparse return wrong numbers, or none, on these singular KKT matrices).
    """

    EPS_LIST = (1e-6, 1e-5, 1e-7, 1e-4, 1e-8)

    def __init__(self, K: ca.DM, n: int):
        self.K, self.n, self.m = K, n, K.size1() - n
        self._eps_i = 0
        if K.size1() <= DENSE_MAX:
            self.kind = "dense (numpy)"
            self.Kd = np.array(K)
            return
        self._factorise()

    def _factorise(self) -> None:
        eps = self.EPS_LIST[self._eps_i]
        self.kind = f"sparse LDL' (casadi ldl), regularised eps={eps:g}, refined"
        self.Kr = self.K + ca.diagcat(eps * ca.DM.eye(self.n), -eps * ca.DM.eye(self.m))
        self.ls = ca.Linsol("kkt_ldl", "ldl", self.Kr.sparsity())
        self.ls.sfact(self.Kr)
        self.ls.nfact(self.Kr)

    def _raw(self, b: np.ndarray) -> np.ndarray:
        if self.kind.startswith("dense"):
            return np.linalg.lstsq(self.Kd, b, rcond=1e-13)[0]
        return np.array(self.ls.solve(self.Kr, ca.DM(b))).reshape(b.shape)

    def _mul(self, x: np.ndarray) -> np.ndarray:
        if self.kind.startswith("dense"):
            return self.Kd @ x
        return np.array(ca.mtimes(self.K, ca.DM(x))).reshape(x.shape)

    def _refined(self, b, refine, scale):
        with np.errstate(all="ignore"):
            x = self._raw(b)
            res = float(np.max(np.abs(self._mul(x) - b))) / scale
            for _ in range(refine):
                if not res > 1e-12:
                    break
                x = x + self._raw(b - self._mul(x))
                res = float(np.max(np.abs(self._mul(x) - b))) / scale
        return x, (res if math.isfinite(res) else math.inf)

    def solve(self, b: np.ndarray, refine: int = 3, residual: bool = False,
              strict: bool = False):
        """x with K x = b (refined); with ``residual`` also max|K x - b| / max|b|.

        ``strict``: try the other regularisations until the residual is below 1e-10.
        """
        b = np.asarray(b, float)
        if not b.size:
            return (b.copy(), 0.0) if residual else b.copy()
        scale = max(float(np.max(np.abs(b))), 1e-300)
        x, res = self._refined(b, refine, scale)
        best = (x, res)
        while (strict and not self.kind.startswith("dense") and res > 1e-10
               and self._eps_i + 1 < len(self.EPS_LIST)):
            self._eps_i += 1
            self._factorise()
            x, res = self._refined(b, max(refine, 10), scale)
            if res < best[1]:
                best = (x, res)
        return best if residual else best[0]

    def inertia_negative(self) -> int | None:
        """Negative eigenvalues of the regularised K (sparse only): m when the reduced
        Hessian is positive definite."""
        if self.kind.startswith("dense"):
            return None
        return int(self.ls.neig(self.Kr))

    def active_jacobian_singular_values(self, C: ca.DM) -> tuple[float, float]:
        """(smallest, largest) singular value of the active Jacobian C (dense), or estimates
        of those of the KKT matrix K (sparse: inverse iteration, Gershgorin bound)."""
        m = C.size1()
        if m == 0:
            return math.inf, 0.0
        if self.kind.startswith("dense"):
            s = np.linalg.svd(np.array(C), compute_uv=False)
            return (float(s[-1]) if len(s) == m else 0.0), float(s[0])
        # sparse: inverse iteration with the KKT factorisation; K is nonsingular iff C has
        # full row rank and the reduced Hessian is nonsingular, so a singular K (smallest
        # singular value at the regularisation's floor) flags dependent constraints
        v = np.random.default_rng(0).standard_normal(self.K.size1())
        lam = math.inf
        for _ in range(6):
            w = self._refined(v, 1, 1.0)[0]
            nrm = float(np.linalg.norm(w))
            if not math.isfinite(nrm) or nrm == 0:
                return 0.0, math.nan
            lam = float(np.linalg.norm(v)) / nrm
            v = w / nrm
        smax = float(np.max(np.abs(np.array(ca.sum2(ca.fabs(self.K))))))  # Gershgorin
        eps = self.EPS_LIST[self._eps_i]
        return (0.0 if lam < 10 * eps else lam), smax

    def second_order(self, C: ca.DM, H: ca.DM) -> bool | None:
        """Is the reduced Hessian Z' H Z positive definite (Z spanning null(C))?

        Dense: eigenvalues of Z' H Z. Sparse: the inertia of the regularised K (Gould 1985:
        m negative eigenvalues iff Z' H Z > 0 when C has full rank); None when unknown.
        """
        if not self.kind.startswith("dense"):
            neg = self.inertia_negative()
            return None if neg is None else bool(neg == self.m)
        n = self.n
        if C.size1():
            _, s, vt = np.linalg.svd(np.array(C))
            rank = int(np.sum(s > 1e-10 * max(s[0], 1.0)))
            Z = vt[rank:].T
        else:
            Z = np.eye(n)
        if Z.shape[1] == 0:
            return True
        red = Z.T @ np.array(H) @ Z
        return bool(np.all(np.linalg.eigvalsh(0.5 * (red + red.T)) > 1e-12))


def _side(vals, lo, hi, lam):
    """The bound each active constraint sits on (by multiplier sign, else the nearer one)."""
    near = np.where(np.abs(vals - hi) < np.abs(vals - lo), hi, lo)
    out = np.where(lam > 0, hi, np.where(lam < 0, lo, near))
    return np.where(np.isfinite(out), out, np.where(np.isfinite(lo), lo, hi))


def _wrong_sign(val, lo, hi, lam, tol) -> bool:
    """An active inequality whose multiplier pulls the wrong way (it wants to leave)."""
    at_hi = abs(val - hi) <= abs(val - lo)
    return bool(lam < -tol if at_hi else lam > tol)


# ---------------------------------------------------------------------------------------------
# parameters by public name
# ---------------------------------------------------------------------------------------------

#: Summary names (``glider-ocp vehicle --json``) that are derived, with their rule.
_SUMMARY = {
    "mass_kg": ("mass", 1.0, "kg"),
    "rho_kgm3": ("rho", 1.0, "kg/m^3"),
    "depth_rating_m": ("depth_rating", 1.0, "m"),
    "pitch_limit_deg": ("pitch_limit", math.pi / 180, "deg"),
    "aoa_limit_deg": ("aoa_limit", math.pi / 180, "deg"),
    "design_speed_mps": ("design_speed", 1.0, "m/s"),
}
#: The family parameter that carries each equivalent quadratic coefficient.
_FAMILY_K = {"merckelbach": {"K_D0": "Cd0", "K_D": "Cd1_hull", "K_L": "ah"},
             "seaglider": {"K_D0": "b", "K_D": "c", "K_L": "a"}}
_K_UNITS = {"K_D0": "kg/m", "K_D": "kg/m/rad^2", "K_L0": "kg/m", "K_L": "kg/m/rad",
            "K_M0": "kg", "K_M": "kg/rad", "K_q": "kg m^2/s"}


@dataclass(frozen=True)
class Parameter:
    """A sensitivity parameter theta: a public name and its direction in the NLP's p.

    ``direction`` is dp/dtheta over [vehicle SI parameters; problem parameters], so that
    p(theta + h) = p + h direction (exactly for every primary parameter, to first order for
    derived ones). ``bound`` names an NLP variable whose bounds move with theta (per unit).
    """

    name: str
    unit: str
    nominal: float
    direction: np.ndarray
    rule: str
    bound: tuple[str, float] | None = None


def vehicle_parameter_names(model: GliderModel) -> list[str]:
    """Every vehicle parameter name usable as a sensitivity parameter for this model."""
    from .vehicle import FIELDS

    fam = model.vehicle.family
    names = [*(n for n in _K_UNITS if n in model.params or n in _FAMILY_K.get(fam, {})),
             *_SUMMARY, "displaced_volume_m3", "ballast_capacity_kg"]
    names += [k for k in model.vehicle.values if k in FIELDS and k not in names]
    names += [n for n in model.params.names if n not in names]
    return list(dict.fromkeys(names))


def resolve_parameters(model: GliderModel, names: Sequence[str],
                       problem: dict[str, tuple[int, float, float, str]],
                       bounds: dict[str, tuple[str, float, float, str]] | None = None
                       ) -> list[Parameter]:
    """Public parameter names -> :class:`Parameter` directions in p = [vehicle; problem].

    Parameters
    ----------
    model : GliderModel
    names : sequence of str
        ``vehicle --json`` names (K_D0, mass_kg, ballast_capacity_kg, ...), vehicle-file keys
        (moving_mass_kg, Cd0, ...), SI parameter names, or names in ``problem``/``bounds``.
    problem : dict
        name -> (index in the problem vector, nominal [unit], d(SI)/d(unit), unit).
    bounds : dict, optional
        name -> (NLP variable name, nominal, d(variable)/d(unit), unit) for parameters that
        act through a variable's bounds.

    Notes
    -----
    Derived names: ``displaced_volume_m3`` = mass/rho moves the mass at fixed rho;
    ``ballast_capacity_kg`` = rho C / 2 moves the volume swing C (dC = 2/rho per kg);
    for the merckelbach and seaglider families the equivalent coefficients K_D0, K_D and K_L
    (at the design speed) move the family's parasitic-drag (Cd0, b), induced-drag
    (Cd1_hull, c) and lift (ah, a) parameter by dp = 1 / (dK/dp), chain rule through
    :attr:`GliderModel.quadratic_function`; their K_L0 is zero by construction (refused).
    """
    from .vehicle import FIELDS

    bounds = bounds or {}
    problem = dict(problem)
    nq = int(problem.pop("__size__", (0,))[0])
    nq = max(nq, max((v[0] + 1 for v in problem.values()), default=0))
    npar = len(model.params)
    vals = model.values
    allowed = [*vehicle_parameter_names(model), *problem, *bounds]
    fam = model.vehicle.family
    out = []
    for name in names:
        d = np.zeros(npar + nq)
        bound = None
        if name in problem:
            i, nom, fac, unit = problem[name]
            d[npar + i] = fac
            rule = "problem parameter"
        elif name in bounds:
            var, nom, fac, unit = bounds[name]
            bound = (var, fac)
            rule = f"moves the bounds of {var}"
        elif name in _K_UNITS and ((name in model.params and fam == "quadratic")
                                   or name in ("K_M0", "K_M", "K_q")):
            d[model.params.index(name)] = 1.0
            nom, unit, rule = vals[name], _K_UNITS[name], "primary"
        elif name in _K_UNITS:
            carrier = _FAMILY_K.get(fam, {}).get(name)
            if carrier is None:
                raise InputError(f"--params {name}: the {fam} family has no parameter that "
                                 f"moves {name}; allowed: {', '.join(allowed)}")
            J = _k_jacobian(model)
            row = J[list(_K_UNITS).index(name)]
            j = model.params.index(carrier)
            if row[j] == 0:
                raise InputError(f"--params {name}: does not depend on {carrier} here")
            d[j] = 1.0 / row[j]
            nom = model.quadratic_coefficients()[name]
            unit = _K_UNITS[name]
            rule = f"derived: moves {carrier} by 1/(d{name}/d{carrier}) at the design speed"
        elif name in _SUMMARY:
            si, fac, unit = _SUMMARY[name]
            d[model.params.index(si)] = fac
            nom, rule = vals[si] / fac, "primary" if fac == 1.0 else f"{si} per {unit}"
        elif name == "displaced_volume_m3":
            d[model.params.index("mass")] = vals["rho"]
            nom, unit, rule = vals["mass"] / vals["rho"], "m^3", "derived: mass = rho V"
        elif name == "ballast_capacity_kg":
            d[model.params.index("ballast_capacity")] = 2.0 / vals["rho"]
            nom, unit = 0.5 * vals["rho"] * vals["ballast_capacity"], "kg"
            rule = "derived: rho C / 2, moves the volume swing C"
        elif name in model.vehicle.values and name in FIELDS:
            si = FIELDS[name].si_name
            fac = to_si(name, 1.0)
            d[model.params.index(si)] = fac
            nom, unit, rule = model.vehicle.values[name], name.split("_")[-1], "vehicle key"
        elif name in model.params:
            d[model.params.index(name)] = 1.0
            nom, unit, rule = vals[name], model.params[name].unit, "SI parameter"
        else:
            raise InputError(f"--params {name}: unknown parameter; allowed: "
                             f"{', '.join(allowed)}")
        out.append(Parameter(name, unit, float(nom), d, rule, bound))
    return out


def _k_jacobian(model: GliderModel) -> np.ndarray:
    """d K / d p at the design speed (7 x npar)."""
    ps = ca.SX.sym("p", len(model.params))
    K = model.quadratic_function(model.design_speed, ps)
    J = ca.Function("dK", [ps], [ca.jacobian(K, ps)])
    return np.array(J(model.p0))


# ---------------------------------------------------------------------------------------------
# problems: the steady glide and the cycle
# ---------------------------------------------------------------------------------------------

@dataclass
class SensitivityResult:
    """Sensitivities of one optimum's outputs with respect to named parameters.

    Attributes
    ----------
    outputs : dict
        Output name -> value (in the unit its name states).
    parameters : list of Parameter
    jacobian : numpy.ndarray
        (n_outputs, n_parameters): d output / d parameter, units as named.
    dx : numpy.ndarray
        d (NLP variables, SI) / d parameter (states, controls, phase durations ...).
    assumptions : dict
    objective_envelope : numpy.ndarray
        df*/dtheta from the multipliers (envelope theorem), beside ``jacobian``'s row
        ``objective`` from the chain rule.
    """

    problem: str
    outputs: dict[str, float]
    parameters: list[Parameter]
    jacobian: np.ndarray
    dx: np.ndarray
    assumptions: dict
    objective_envelope: np.ndarray
    timings: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)

    @property
    def output_names(self) -> list[str]:
        return list(self.outputs)

    @property
    def elasticity(self) -> np.ndarray:
        """(d y / d p) (p / y): dimensionless; NaN where y = 0."""
        y = np.array(list(self.outputs.values()))
        th = np.array([q.nominal for q in self.parameters])
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(y[:, None] != 0, self.jacobian * th[None, :] / y[:, None], np.nan)

    def table(self, kind: str = "jacobian") -> dict[str, dict[str, float]]:
        M = self.jacobian if kind == "jacobian" else self.elasticity
        return {o: {q.name: float(M[i, j]) for j, q in enumerate(self.parameters)}
                for i, o in enumerate(self.outputs)}

    def propagate(self, std: dict[str, float]) -> dict[str, float]:
        """First-order standard deviations of the outputs for independent parameter errors.

        sigma_y^2 = sum_j (dy/dtheta_j sigma_j)^2, sigma_j in the parameter's named unit.
        """
        s = np.array([std.get(q.name, 0.0) for q in self.parameters])
        return {o: float(np.sqrt(np.sum((self.jacobian[i] * s) ** 2)))
                for i, o in enumerate(self.outputs)}


class GlideProblem:
    """The steady-glide NLP of :class:`~glider_ocp.steady.SteadyGlide` for one mode.

    ``mode`` ``"min_ballast"`` (the least ballast holding ``target_speed`` [m/s]) or
    ``"best_angle"`` (the fastest glide for ``ballast_kg``; its ballast is fixed by the
    bounds of m0, so ``ballast_kg`` is a bound parameter).
    """

    name = "glide"
    output_names = ("ballast_kg", "ballast_volume_l", "glide_angle_deg", "pitch_deg", "aoa_deg",
                    "speed_mps", "horizontal_speed_mps", "horizontal_speed_kn",
                    "vertical_speed_mps", "moving_mass_offset_m", "objective")
    output_units = ("kg", "L", "deg", "deg", "deg", "m/s", "m/s", "kn", "m/s", "m", "-")

    def __init__(self, model: GliderModel, mode: str = "min_ballast",
                 target_speed: float | None = None, ballast_kg: float | None = None,
                 direction: float = 1.0):
        from .steady import PROBLEM_PARAMS, STEADY_VARS, SteadyGlide

        self.model, self.mode, self.direction = model, mode, float(direction)
        self.sg = SteadyGlide(model)
        self.vars, self.qvars = STEADY_VARS, PROBLEM_PARAMS
        self.scale = STEADY_VARS.scale
        lo, hi = self.sg._bounds(self.direction)
        if mode == "min_ballast":
            ts = model.design_speed if target_speed is None else float(target_speed)
            if not ts > 0:
                raise InputError(f"--target-speed-kn {ts / KNOT:g}: must be > 0")
            prob = {"w_speed": 0.0, "w_ballast": 1.0, "direction": self.direction,
                    "u_target": ts}
        elif mode == "best_angle":
            if ballast_kg is None or ballast_kg == 0:
                raise InputError("--ballast-kg 0: a neutral glider does not glide; give m0 != 0")
            self.direction = 1.0 if ballast_kg > 0 else -1.0
            lo, hi = self.sg._bounds(self.direction)
            i = STEADY_VARS.index("m0")
            lo[i] = hi[i] = float(ballast_kg)
            prob = {"w_speed": 1.0, "w_ballast": 0.0, "direction": self.direction,
                    "u_target": 0.0}
        else:
            raise InputError(f"mode {mode}: must be min_ballast or best_angle")
        self.prob = prob
        self.lbx, self.ubx = lo / self.scale, hi / self.scale
        self.q = PROBLEM_PARAMS.pack(prob)
        n_lim = len(self.sg._limit_names)
        self.lbg = np.zeros(4 + n_lim)
        self.ubg = np.concatenate([np.zeros(4), np.full(n_lim, np.inf)])
        zs = ca.SX.sym("z", len(STEADY_VARS))
        ps = ca.SX.sym("p", len(model.params) + len(PROBLEM_PARAMS))
        nlp_f = self.sg.nlp  # built once
        self.kkt = KKTSensitivity(None, self.lbg, self.ubg, solver=nlp_f)
        x = STEADY_VARS.split(zs * self.scale)
        p = model.params.split(ps[: len(model.params)])
        uh = x.V * ca.cos(x.xi)
        qn = PROBLEM_PARAMS.split(ps[len(model.params):])
        obj = (-qn.w_speed * uh + qn.w_ballast * qn.direction * x.m0 / (p.mass * 0.01))
        deg = 180 / math.pi
        y = ca.vertcat(x.m0, 1e3 * x.m0 / p.rho, deg * x.xi, deg * x.theta, deg * x.alpha, x.V,
                       uh, uh / KNOT, -x.V * ca.sin(x.xi), x.rp1, obj)
        self._out = ca.Function("glide_outputs", [zs, ps],
                                [y, ca.jacobian(y, zs), ca.jacobian(y, ps)])

    @property
    def p_nominal(self) -> np.ndarray:
        return np.concatenate([self.model.p0, self.q])

    def problem_names(self) -> dict:
        from .steady import PROBLEM_PARAMS

        out = {"__size__": (len(PROBLEM_PARAMS),)}
        if self.mode == "min_ballast":
            i = PROBLEM_PARAMS.index("u_target")
            ts = self.prob["u_target"]
            out.update({"target_speed_mps": (i, ts, 1.0, "m/s"),
                        "target_speed_kn": (i, ts / KNOT, KNOT, "kn"),
                        "u_target": (i, ts, 1.0, "m/s")})
        return out

    def bound_names(self) -> dict:
        if self.mode == "best_angle":
            i = self.vars.index("m0")
            return {"ballast_kg": ("m0", self.lbx[i] * self.scale[i], 1.0 / self.scale[i], "kg")}
        return {}

    def bound_direction(self, params: list[Parameter]) -> np.ndarray | None:
        if not any(q.bound for q in params):
            return None
        B = np.zeros((len(self.scale), len(params)))
        for j, q in enumerate(params):
            if q.bound:
                B[self.vars.index(q.bound[0]), j] = q.bound[1]
        return B

    def solve(self, pfull: np.ndarray, x0: np.ndarray | None = None, lam=None,
              shift: np.ndarray | None = None) -> dict:
        """One IPOPT solve (scaled x); ``shift`` moves the bounds (scaled)."""
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        if shift is not None:
            lbx, ubx = lbx + shift, ubx + shift
        if x0 is None:
            x0 = self._x0(pfull)
        args = {"x0": np.clip(x0, lbx, ubx), "p": pfull, "lbx": lbx, "ubx": ubx,
                "lbg": self.lbg, "ubg": self.ubg}
        sol = self.sg.nlp(**args)
        st = self.sg.nlp.stats()
        return {"ok": bool(st["success"]), "status": st["return_status"],
                "x": np.array(sol["x"]).ravel(), "lam_g": np.array(sol["lam_g"]).ravel(),
                "lam_x": np.array(sol["lam_x"]).ravel(), "f": float(sol["f"]),
                "lbx": lbx, "ubx": ubx}

    def _x0(self, pfull) -> np.ndarray:
        p = pfull[: len(self.model.params)]
        d = self.direction
        m0g = (self.lbx[self.vars.index("m0")] * self.scale[self.vars.index("m0")]
               if self.mode == "best_angle" else 0.5 * d * self.model.vehicle.ballast_capacity_kg)
        z = self.sg._guess(m0g, -d * math.radians(35), p)
        return np.array([z[0], z[1], -d * math.radians(35), z[2], m0g, 0.0]) / self.scale

    def outputs(self, x: np.ndarray, pfull: np.ndarray):
        y, jx, jp = self._out(x, pfull)
        return np.array(y).ravel(), np.array(jx), np.array(jp)

    def x_si_scale(self) -> np.ndarray:
        return self.scale

    def failure_message(self, pfull) -> str:
        p = pfull[: len(self.model.params)]
        if self.mode == "min_ballast":
            return self.sg.diagnose_target(self.prob["u_target"], self.direction, p)
        return f"no admissible steady glide with {self.lbx[4]:g} kg"


class CycleProblem:
    """The dive-climb cycle OCP of :class:`~glider_ocp.ocp.CycleOptimizer`.

    The NLP's variables include the two phase durations (free final time); outputs are
    functions of the nodes and durations: cycle_time_s = T1 + T2, horizontal_distance_m =
    x(T), mean_horizontal_speed_kn = x(T) / T / kn, energy_j = E(T), dive_time_s,
    climb_time_s, and the objective value.
    """

    name = "cycle"
    output_names = ("cycle_time_s", "dive_time_s", "climb_time_s", "horizontal_distance_m",
                    "mean_horizontal_speed_kn", "energy_j", "objective")
    output_units = ("s", "s", "s", "m", "kn", "J", "-")

    def __init__(self, model: GliderModel, optimizer=None, q: np.ndarray | None = None,
                 objective: str = "speed", intervals: int = 200, method: str = "collocation",
                 dof: str = "3dof"):
        from .ocp import PROBLEM_PARAMS, make_optimizer

        self.model = model
        self.opt = optimizer or make_optimizer(model, objective, dof, method, intervals)
        self.q = self.opt.problem_values() if q is None else np.asarray(q, float)
        self.qvars = PROBLEM_PARAMS
        self.lbx, self.ubx = self.opt.bounds()
        self.lbg, self.ubg = self.opt.lbg, self.opt.ubg
        t0 = time.perf_counter()
        self.kkt = KKTSensitivity(self.opt.nlp_dict, self.lbg, self.ubg, solver=self.opt.nlp)
        L = self.opt._layout
        N, nx, nu, nz = L["N"], L["nx"], L["nu"], L["nz"]
        st = self.opt.problem.states
        self.iT = nx * (N + 1) + nu * N + nz * N
        n = self.opt.nlp_dict["x"].numel()
        w = ca.SX.sym("w", n)
        P = ca.SX.sym("P", len(model.params) + len(PROBLEM_PARAMS))
        sx = st.scale
        dist = w[N * nx + st.index("x")] * sx[st.index("x")]
        energy = w[N * nx + st.index("energy")] * sx[st.index("energy")]
        T1, T2 = 1000 * w[self.iT], 1000 * w[self.iT + 1]
        y = ca.vertcat(T1 + T2, T1, T2, dist, dist / (T1 + T2) / KNOT, energy)
        self._out = ca.Function("cycle_outputs", [w, P],
                                [y, ca.jacobian(y, w), ca.jacobian(y, P)])
        self.build_time = time.perf_counter() - t0
        self._scale = np.ones(n)

    @property
    def p_nominal(self) -> np.ndarray:
        return np.concatenate([self.model.p0, self.q])

    def problem_names(self) -> dict:
        qn = self.qvars
        v = qn.unpack(self.q)
        out = {"__size__": (len(qn),)}
        for name, unit in (("depth", "m"), ("top_depth", "m"), ("target_speed", "mps"),
                           ("energy_budget", "j"), ("time_budget", "s")):
            out[f"{name}_{unit}"] = (qn.index(name), v[name], 1.0, unit)
        out["target_speed_kn"] = (qn.index("target_speed"), v["target_speed"] / KNOT, KNOT, "kn")
        return out

    def bound_names(self) -> dict:
        return {}

    def bound_direction(self, params) -> None:
        return None

    def solve(self, pfull: np.ndarray, warm: bool = False, shift=None) -> dict:
        npar = len(self.model.params)
        res = self.opt.solve(pfull[:npar], pfull[npar:], warm=warm, verify=False)
        if not res.ok:
            return {"ok": False, "status": res.message}
        return {"ok": True, "status": "ok", "x": res.w_opt, "lam_g": res.dual["lam_g"],
                "lam_x": res.dual["lam_x"], "f": res.objective_value, "lbx": self.lbx,
                "ubx": self.ubx, "result": res}

    def tight_solve(self, pfull: np.ndarray, sol: dict) -> dict:
        """Warm-started IPOPT re-solve at tol 1e-12 from ``sol`` (for the KKT polish)."""
        if not hasattr(self, "_tight"):
            from .ocp import Collocation

            opts = {"expand": isinstance(self.opt.method, Collocation), "print_time": False,
                    "error_on_fail": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                    "ipopt.tol": 1e-12, "ipopt.acceptable_tol": 1e-10,
                    "ipopt.max_iter": 500, "ipopt.warm_start_init_point": "yes",
                    "ipopt.mu_init": 1e-8, "ipopt.warm_start_bound_push": 1e-9,
                    "ipopt.warm_start_mult_bound_push": 1e-9,
                    "ipopt.warm_start_slack_bound_push": 1e-9}
            self._tight = ca.nlpsol("cycle_tight", "ipopt", self.opt.nlp_dict, opts)
        out = self._tight(x0=sol["x"], lam_x0=sol["lam_x"], lam_g0=sol["lam_g"], p=pfull,
                          lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        ok = bool(self._tight.stats()["success"])
        return {"ok": ok, "status": self._tight.stats()["return_status"],
                "x": np.array(out["x"]).ravel(), "lam_g": np.array(out["lam_g"]).ravel(),
                "lam_x": np.array(out["lam_x"]).ravel(), "lbx": self.lbx, "ubx": self.ubx}

    def outputs(self, x, pfull):
        y, jx, jp = self._out(x, pfull)
        f, _, gf, gp = (np.array(v).ravel()
                        for v in self.kkt._grad(x, pfull, 1.0, np.zeros(self.kkt.ng)))
        return (np.concatenate([np.array(y).ravel(), f]), np.vstack([np.array(jx), gf[None]]),
                np.vstack([np.array(jp), gp[None]]))

    def x_si_scale(self) -> np.ndarray:
        """SI value per scaled NLP variable."""
        L = self.opt._layout
        pr = self.opt.problem
        N, nz = L["N"], L["nz"]
        parts = [np.tile(pr.states.scale, N + 1), np.tile(pr.controls.scale, N),
                 np.ones(nz * N), np.full(2, 1000.0)]
        if L["sizing"]:
            parts.append(np.array([1e-3, 1e-5]))
        return np.concatenate(parts)

    def failure_message(self, pfull) -> str:
        return "the cycle optimisation failed"


def sensitivity(problem, names: Sequence[str], sol: dict | None = None) -> SensitivityResult:
    """Sensitivities of ``problem``'s optimum (solved here unless ``sol`` is given).

    Raises
    ------
    InfeasibleError
        The solve fails, or the implicit function theorem's assumptions do not hold (the
        reason in the message, the checks in ``result["assumptions"]``).
    """
    t0 = time.perf_counter()
    params = resolve_parameters(problem.model, names, problem.problem_names(),
                                problem.bound_names())
    pfull = problem.p_nominal
    if sol is None:
        sol = problem.solve(pfull)
    t_solve = time.perf_counter() - t0
    if not sol["ok"]:
        raise InfeasibleError(problem.failure_message(pfull) + f" ({sol['status']})",
                              {"status": "infeasible"})
    t1 = time.perf_counter()
    try:
        pt = problem.kkt.analyse(sol["x"], pfull, sol["lam_g"], sol["lam_x"], sol["lbx"],
                                 sol["ubx"])
    except SensitivityRefused as exc:
        pt = None
        first = exc
    if pt is None and hasattr(problem, "tight_solve"):
        # the Newton polish did not converge from IPOPT's point: tighten IPOPT instead
        # (warm start, tol 1e-12), then analyse again
        tight = problem.tight_solve(pfull, sol)
        if tight["ok"]:
            try:
                pt = problem.kkt.analyse(tight["x"], pfull, tight["lam_g"], tight["lam_x"],
                                         tight["lbx"], tight["ubx"])
                pt.assumptions["polish"] = [*pt.assumptions["polish"],
                                            "re-solved with IPOPT tol 1e-12 first"]
            except SensitivityRefused as exc:
                first = exc
    if pt is None:
        raise InfeasibleError(f"sensitivities refused: {first}",
                              {"status": "refused", "assumptions": first.assumptions})
    D = np.column_stack([q.direction for q in params]) if params else np.zeros((len(pfull), 0))
    B = problem.bound_direction(params)
    try:
        s = problem.kkt.sensitivities(pt, D, B, [q.name for q in params])
    except SensitivityRefused as exc:
        raise InfeasibleError(f"sensitivities refused: {exc}",
                              {"status": "refused", "assumptions": pt.assumptions}) from None
    y, jx, jp = problem.outputs(pt.x, pfull)
    Jy = jx @ s["dx"] + jp @ D
    t2 = time.perf_counter()
    assumptions = dict(pt.assumptions)
    assumptions["kkt_solve_residual"] = s["residual"]
    i_obj = problem.output_names.index("objective")
    env = s["df_envelope"]
    rel = np.abs(env - Jy[i_obj]) / np.maximum(np.abs(env), 1e-12 * max(abs(y[i_obj]), 1e-300))
    assumptions["envelope_check_max_rel_error"] = float(np.max(rel)) if rel.size else 0.0
    units = {"jacobian": "d output / d parameter, each in the unit its name states "
                         "(deg, kn, kg, L ...); names without a unit suffix are SI",
             "parameters": {q.name: q.unit for q in params},
             "outputs": dict(zip(problem.output_names, problem.output_units, strict=True))}
    return SensitivityResult(problem.name, dict(zip(problem.output_names, map(float, y),
                                                    strict=True)),
                             params, Jy, s["dx"] * problem.x_si_scale()[:, None], assumptions,
                             env, {"solve_s": t_solve, "sensitivity_s": t2 - t1}, units)


# ---------------------------------------------------------------------------------------------
# checks: finite differences, Monte Carlo
# ---------------------------------------------------------------------------------------------

def _perturbed(problem, params, j: int, h: float, pfull: np.ndarray):
    q = params[j]
    p = pfull + h * q.direction
    shift = None
    if q.bound is not None:
        shift = np.zeros(len(problem.lbx))
        shift[problem.vars.index(q.bound[0])] = h * q.bound[1]
    return p, shift


def _solve_at(problem, p, shift, x0=None, warm=False):
    if isinstance(problem, GlideProblem):
        return problem.solve(p, x0=x0, shift=shift)
    return problem.solve(p, warm=warm)


def finite_differences(problem, res: SensitivityResult, rel_step: float = 1e-3,
                       warm_from: dict | None = None) -> np.ndarray:
    """Central differences of re-solves: (y(theta + h) - y(theta - h)) / 2h, h = rel |theta|.

    Warm-started from the nominal optimum (the cycle) or from its point (the glide).
    Raises :class:`~glider_ocp.errors.InfeasibleError` when a re-solve fails.
    """
    pfull = problem.p_nominal
    out = np.zeros_like(res.jacobian)
    x_nom = warm_from["x"] if warm_from else None
    for j, q in enumerate(res.parameters):
        h = rel_step * (abs(q.nominal) if q.nominal else 1.0)
        ys = []
        for sgn in (1, -1):
            p, shift = _perturbed(problem, res.parameters, j, sgn * h, pfull)
            if not isinstance(problem, GlideProblem) and warm_from is not None:
                problem.opt._last = {k: warm_from[k] for k in ("x", "lam_x", "lam_g")}
            s = _solve_at(problem, p, shift, x0=x_nom, warm=warm_from is not None)
            if not s["ok"]:
                raise InfeasibleError(f"finite-difference re-solve for {q.name} failed "
                                      f"({s['status']})")
            ys.append(problem.outputs(s["x"], p)[0])
        out[:, j] = (ys[0] - ys[1]) / (2 * h)
    return out


def relative_error(J: np.ndarray, J_fd: np.ndarray, y: np.ndarray,
                   params: list[Parameter]) -> np.ndarray:
    """|J - J_fd| / max(|J_fd|, |J|, floor), floor = 1e-5 |y| / |theta|.

    The floor counts derivatives whose elasticity is below 1e-5 as zero (their finite
    differences are re-solve noise).
    """
    th = np.array([abs(q.nominal) or 1.0 for q in params])
    floor = 1e-5 * (np.abs(y)[:, None] + 1e-12) / th[None, :]
    return np.abs(J - J_fd) / np.maximum(np.maximum(np.abs(J_fd), np.abs(J)), floor)


def monte_carlo(problem, res: SensitivityResult, std: dict[str, float], n: int,
                seed: int = 0, progress: bool | None = None,
                warm_from: dict | None = None) -> dict:
    """Sample the parameters (independent normals), re-solve warm-started, return the stds.

    Returns ``{"std": output -> sample std, "mean": ..., "samples": n_ok, "failed": n_bad}``.
    A progress bar goes to stderr when stderr is a TTY or ``progress`` is true.
    """
    rng = np.random.default_rng(seed)
    pfull = problem.p_nominal
    sig = np.array([std.get(q.name, 0.0) for q in res.parameters])
    show = sys.stderr.isatty() if progress is None else progress
    Y, bad = [], 0
    x_nom = warm_from["x"] if warm_from else None
    for k in range(n):
        delta = rng.standard_normal(len(sig)) * sig
        p = pfull.copy()
        shift = None
        for j in range(len(res.parameters)):
            p2, sh = _perturbed(problem, res.parameters, j, delta[j], pfull)
            p += p2 - pfull
            if sh is not None:
                shift = sh if shift is None else shift + sh
        if not isinstance(problem, GlideProblem) and warm_from is not None:
            problem.opt._last = {kk: warm_from[kk] for kk in ("x", "lam_x", "lam_g")}
        s = _solve_at(problem, p, shift, x0=x_nom, warm=warm_from is not None)
        if s["ok"]:
            Y.append(problem.outputs(s["x"], p)[0])
        else:
            bad += 1
        if show:
            done = int(30 * (k + 1) / n)
            sys.stderr.write(f"\rmonte carlo [{'#' * done}{'.' * (30 - done)}] {k + 1}/{n}")
            sys.stderr.flush()
    if show:
        sys.stderr.write("\n")
    Y = np.array(Y)
    names = list(res.outputs)
    if len(Y) < 2:
        raise InfeasibleError(f"monte carlo: only {len(Y)} of {n} re-solves succeeded")
    return {"std": dict(zip(names, map(float, Y.std(axis=0, ddof=1)), strict=True)),
            "mean": dict(zip(names, map(float, Y.mean(axis=0)), strict=True)),
            "samples": len(Y), "failed": int(bad)}


# ---------------------------------------------------------------------------------------------
# trajectory sensitivities of a simulation
# ---------------------------------------------------------------------------------------------

def trajectory_sensitivity(model: GliderModel, x0: np.ndarray, u: np.ndarray, dt: float,
                           steps: int, p: np.ndarray | None = None, dof: str = "3dof",
                           substeps: int = 1) -> dict[str, np.ndarray]:
    """Final state of an RK4 simulation and its Jacobians w.r.t. x0 and p (exact AD).

    The simulator is :func:`~glider_ocp.integrators.simulator` (``mapaccum`` of
    :func:`~glider_ocp.integrators.rk4_step` on :class:`~glider_ocp.dynamics.GliderDynamics`),
    the control held; d x_N / d x0 and d x_N / d p are ``ca.jacobian`` of its last column.

    Returns ``{"xf", "dxf_dx0" (nx x nx), "dxf_dp" (nx x np), "sim"}``.
    """
    from .dynamics import GliderDynamics
    from .integrators import rk4_step, simulator

    dyn = GliderDynamics(model, dof)
    sim = simulator(rk4_step(dyn.f, dt, substeps), steps)
    nx, npar = len(dyn.states), len(model.params)
    xs, ps = ca.MX.sym("x0", nx), ca.MX.sym("p", npar)
    U = ca.DM(np.repeat(np.asarray(u, float).reshape(-1, 1), steps, axis=1))
    xf = sim(xs, U, ps)[:, -1]
    F = ca.Function("traj_sens", [xs, ps], [xf, ca.jacobian(xf, xs), ca.jacobian(xf, ps)])
    pv = model.p0 if p is None else np.asarray(p, float)
    a, b, c = F(np.asarray(x0, float), pv)
    end = ca.Function("xf", [xs, ps], [xf])
    return {"xf": np.array(a).ravel(), "dxf_dx0": np.array(b), "dxf_dp": np.array(c),
            "final_state": end, "states": dyn.states.names}


# ---------------------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------------------

DEFAULT_PARAMS = {"glide": ["K_D0", "K_D", "K_L", "K_M", "mass_kg", "rho_kgm3",
                            "ballast_capacity_kg", "pitch_limit_deg", "target_speed_kn"],
                  "cycle": ["K_D0", "K_D", "K_L", "K_M", "mass_kg", "rho_kgm3",
                            "ballast_capacity_kg", "pitch_limit_deg", "moving_mass_kg", "depth_m"]}


def add_sensitivity_arguments(parser) -> None:
    """Options of ``glider-ocp sensitivity`` (with those of ``glide`` and ``optimize``)."""
    from .ocp import add_optimize_arguments

    parser.add_argument("--problem", choices=("glide", "cycle"), default="glide",
                        help="glide: the steady glide (default); cycle: the cycle OCP")
    parser.add_argument("--ballast-kg", type=float, default=None,
                        help="glide: best angle for this ballast [kg] (else least ballast)")
    parser.add_argument("--direction", choices=("dive", "climb"), default="dive",
                        help="glide with --target-speed-kn (default dive)")
    # the cycle's options, as in optimize (its --problem replaced by ours)
    sub = type(parser)(add_help=False)
    add_optimize_arguments(sub)
    for act in sub._actions:
        if act.dest in ("problem", "help"):
            continue
        parser._add_action(act)
    parser.add_argument("--params", default=None,
                        help="comma-separated parameter names (default: a standard set)")
    parser.add_argument("--std", default=None,
                        help="parameter standard deviations NAME=VALUE,... (named units)")
    parser.add_argument("--monte-carlo", type=int, default=0, metavar="N",
                        help="with --std: N warm-started re-solves to check the propagation")
    parser.add_argument("--fd-check", action="store_true",
                        help="check every derivative against central differences of re-solves")
    parser.add_argument("--progress", action="store_true",
                        help="show the Monte-Carlo progress bar even when stderr is no TTY")


def parse_std(text: str | None, allowed: Sequence[str]) -> dict[str, float]:
    """``"K_D0=0.5,mass_kg=0.1"`` -> {name: std}; InputError on bad syntax or names."""
    if not text:
        return {}
    out = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            raise InputError(f"--std {item!r}: must be NAME=VALUE (e.g. K_D0=0.5)")
        k, v = (s.strip() for s in item.split("=", 1))
        try:
            x = float(v)
        except ValueError:
            raise InputError(f"--std {item!r}: {v!r} is not a number") from None
        if not (math.isfinite(x) and x >= 0):
            raise InputError(f"--std {item!r}: must be a finite number >= 0")
        if k not in allowed:
            raise InputError(f"--std {k}: not among --params ({', '.join(allowed)})")
        out[k] = x
    return out


def build_problem(model: GliderModel, args):
    """The glide or cycle problem the CLI arguments describe."""
    if args.problem == "glide":
        if getattr(args, "ballast_kg", None) is not None:
            return GlideProblem(model, "best_angle", ballast_kg=args.ballast_kg)
        ts = None if args.target_speed_kn is None else args.target_speed_kn * KNOT
        return GlideProblem(model, "min_ballast", target_speed=ts,
                            direction=1.0 if args.direction == "dive" else -1.0)
    from .ocp import make_optimizer

    opt = make_optimizer(model, args.objective, args.model, args.method, args.intervals)
    tgt = None if args.target_speed_kn is None else args.target_speed_kn * KNOT
    q = opt.problem_values(args.depth, args.top_depth, tgt, args.energy_budget_j,
                           args.time_budget_s)
    return CycleProblem(model, opt, q)


def run_sensitivity(args) -> dict:
    """``glider-ocp sensitivity``: sensitivities, elasticities, propagation, checks, files."""
    from .cli import prepare_out
    from .vehicle import load_vehicle

    if args.monte_carlo < 0:
        raise InputError(f"--monte-carlo {args.monte_carlo}: must be >= 0")
    if args.monte_carlo and not args.std:
        raise InputError("--monte-carlo N needs --std NAME=VALUE,...")
    names = ([s.strip() for s in args.params.split(",") if s.strip()] if args.params
             else None)
    model = GliderModel(load_vehicle(args.vehicle))
    problem = build_problem(model, args)
    if names is None:
        allowed = set(vehicle_parameter_names(model)) | set(problem.problem_names())
        names = [n for n in DEFAULT_PARAMS[problem.name] if n in allowed]
    if not names:
        raise InputError("--params: give at least one parameter name")
    # validate names and --std before any solve
    params = resolve_parameters(model, names, problem.problem_names(), problem.bound_names())
    std = parse_std(args.std, [q.name for q in params])
    sol = problem.solve(problem.p_nominal)
    res = sensitivity(problem, names, sol)
    out: dict[str, object] = {
        "status": "ok", "problem": problem.name,
        "parameters": {q.name: q.nominal for q in res.parameters},
        "parameter_rules": {q.name: q.rule for q in res.parameters},
        "outputs": res.outputs,
        "jacobian": res.table("jacobian"),
        "elasticity": res.table("elasticity"),
        "objective_envelope": {q.name: float(v) for q, v in zip(res.parameters,
                                                              res.objective_envelope,
                                                              strict=True)},
        "assumptions": res.assumptions,
        "units": res.units,
        "ranking": ranking(res),
        "timings_s": res.timings,
    }
    if args.fd_check:
        J_fd = finite_differences(problem, res, warm_from=sol)
        rel = relative_error(res.jacobian, J_fd, np.array(list(res.outputs.values())),
                             res.parameters)
        out["fd_check"] = float(np.max(rel))
        out["fd_check_detail"] = {o: {q.name: float(rel[i, j])
                                      for j, q in enumerate(res.parameters)}
                                  for i, o in enumerate(res.outputs)}
    if std:
        out["propagated_std"] = res.propagate(std)
        if args.monte_carlo:
            mc = monte_carlo(problem, res, std, args.monte_carlo,
                             progress=True if args.progress else None, warm_from=sol)
            out["monte_carlo_std"] = mc["std"]
            out["monte_carlo"] = {"samples": mc["samples"], "failed": mc["failed"],
                                  "mean": mc["mean"]}
    if prepare_out(args.out):
        out["files"] = write_files(res, args.out)
    return out


def ranking(res: SensitivityResult, output: str | None = None) -> list[dict]:
    """Parameters ranked by |elasticity| of one output (default: the headline output)."""
    if output is None:
        output = "ballast_kg" if res.problem == "glide" else "mean_horizontal_speed_kn"
    i = res.output_names.index(output)
    E = res.elasticity[i]
    order = np.argsort(-np.nan_to_num(np.abs(E)))
    return [{"parameter": res.parameters[j].name, "output": output,
             "elasticity": float(E[j]), "derivative": float(res.jacobian[i, j])}
            for j in order]


def write_files(res: SensitivityResult, out) -> list[str]:
    """``sensitivity_elasticity.csv`` (output x parameter) and ``sensitivity_tornado.png``."""
    from .cli import atomic_write, save_figure

    path = out / "sensitivity_elasticity.csv"

    def w(tmp):
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            wr = csv.writer(fh)
            wr.writerow(["output", *(q.name for q in res.parameters)])
            for i, o in enumerate(res.outputs):
                wr.writerow([o, *(f"{v:.10g}" for v in res.elasticity[i])])
    atomic_write(path, w)
    fig = tornado(res)
    save_figure(fig, out / "sensitivity_tornado.png")
    return [str(path), str(out / "sensitivity_tornado.png")]


def tornado(res: SensitivityResult, output: str | None = None, swing: float = 0.1,
            title: str | None = None):
    """Tornado plot: the output's first-order change for each parameter moved by +-swing."""
    from .plots import new_axes

    rows = ranking(res, output)
    out_name = rows[0]["output"] if rows else (output or "")
    y0 = res.outputs[out_name]
    fig, ax = new_axes(size=(6.4, 0.35 * max(len(rows), 4) + 1.2))
    labels = []
    for k, r in enumerate(reversed(rows)):
        e = 0.0 if not math.isfinite(r["elasticity"]) else r["elasticity"]
        lo, hi = -e * swing * 100, e * swing * 100
        ax.barh(k, hi, color="C3" if hi > 0 else "C0")
        ax.barh(k, lo, color="C0" if hi > 0 else "C3")
        labels.append(r["parameter"])
    ax.set_yticks(range(len(labels)))
    ax.set_yticklabels(labels)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel(f"change of {out_name} [%] for a parameter {100 * swing:.0f} % up (red) / "
                  "down (blue)")
    ax.set_title(title or f"{res.problem}: {out_name} = {y0:.4g} (first order)")
    return fig


# ---------------------------------------------------------------------------------------------
# report section
# ---------------------------------------------------------------------------------------------

REPORT_PARAMS = ["K_D0", "K_D", "K_L", "K_M", "mass_kg", "rho_kgm3", "ballast_capacity_kg",
                 "pitch_limit_deg", "aoa_limit_deg", "moving_mass_travel_max",
                 "target_speed_kn"]


def report_section(ctx) -> str:
    """Sensitivity section: what the design-speed glide depends on, and the drag ambiguity.

    The least ballast for the design speed (the steady glide, a fraction of a second):
    ranked elasticities, a tornado plot, and the first-order and exact move of the design
    between the paper's two drag readings (the K_D0 of 5.4 N at 1 m/s against Cd 0.29).
    """
    m = ctx.model
    prob = GlideProblem(m, "min_ballast")
    allowed = set(vehicle_parameter_names(m)) | set(prob.problem_names())
    names = [n for n in REPORT_PARAMS if n in allowed]
    try:
        res = sensitivity(prob, names)
    except InfeasibleError as exc:
        ctx.results["sensitivity"] = {"status": "refused", "message": str(exc)}
        return f"## Sensitivity of the design\n\nNot available: {exc}.\n"
    rank = ranking(res)
    fig = tornado(res, title=f"least ballast for {m.design_speed / KNOT:.2f} kn")
    img = ctx.figure("sensitivity_tornado.png", fig)
    # the drag ambiguity: the paper's two readings of K_D0
    K = m.quadratic_coefficients()["K_D0"]
    readings = getattr(ctx, "readings", None)
    k_alt = None
    if readings:
        keys = list(readings)
        if len(keys) > 1:
            k_alt = m.quadratic_coefficients(p=readings[keys[-1]])["K_D0"]
    i_b = res.output_names.index("ballast_kg")
    j_k = [q.name for q in res.parameters].index("K_D0") if "K_D0" in names else None
    lines = [f"| {r['parameter']} | {r['elasticity']:.3g} | {r['derivative']:.4g} |"
             for r in rank]
    drag = ""
    rj = {}
    if j_k is not None and k_alt is not None:
        dK = k_alt - K
        first = res.outputs["ballast_kg"] + res.jacobian[i_b, j_k] * dK
        lifted = None
        if ctx.results.get("differences", {}).get("ballast_for_target_cd029_lifted_kg"):
            lifted = ctx.results["differences"]["ballast_for_target_cd029_lifted_kg"]
        drag = (f"\n\nThe paper's drag ambiguity: K_D0 = {K:.3g} kg/m (5.4 N at 1 m/s) against "
                f"{k_alt:.3g} kg/m (Cd 0.29 on the frontal area), a change of {dK:+.3g} kg/m. "
                f"To first order the 2 kn ballast moves from {res.outputs['ballast_kg']:.3f} kg "
                f"by {res.jacobian[i_b, j_k] * dK:+.3f} kg to {first:.3f} kg"
                + (f"; the exact re-solve with the limits lifted needs {lifted:.3f} kg"
                   if isinstance(lifted, float) and math.isfinite(lifted) else "")
                + f" (the engine holds {m.vehicle.ballast_limits[1]:.3g} kg).")
        rj = {"K_D0_file": K, "K_D0_cd029": k_alt, "ballast_first_order_kg": first}
    a = res.assumptions
    ctx.results["sensitivity"] = {"status": "ok", "outputs": res.outputs,
                                  "elasticity": res.table("elasticity"),
                                  "jacobian": res.table("jacobian"),
                                  "ranking": rank, "assumptions": a, **rj}
    top = ", ".join(f"{r['parameter']} ({r['elasticity']:+.2f})" for r in rank[:3])
    return (f"## Sensitivity of the design\n\nExact sensitivities of the least ballast for "
            f"{m.design_speed / KNOT:.2f} kn (implicit function theorem on the KKT system of "
            f"the steady-glide NLP; active set of {a['active_set_size']} constraints, LICQ "
            f"{'holds' if a['licq'] else 'fails'}, strict complementarity "
            f"{'holds' if a['strict_complementarity'] else 'fails'}). The design depends "
            f"most on {top} (elasticities: % change of the ballast per % change of the "
            "parameter).\n\n| parameter | elasticity of ballast | d ballast / d parameter |\n"
            "|---|---|---|\n" + "\n".join(lines) + f"\n\n![tornado]({img})" + drag + "\n")


