"""The generic KKT machinery: parametric sensitivities of any NLP's optimum.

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

:class:`KKTSensitivity` does this for any CasADi NLP {x, p, f, g} with its bounds and a
solution (primal point and multipliers), nothing problem-specific: it identifies the active
set with a tolerance and settles it on the linearised KKT system, merges a bound stated twice
(a bound and an equality on the same variable, e.g. the initial state) and keeps constraints
that others structurally imply out of the KKT matrix, polishes the IPOPT point by Newton's
method on the active-set KKT system (IPOPT stops at a barrier parameter of ~1e-9, whose
interior offsets would otherwise blur the derivatives), checks LICQ, strict complementarity
and the inertia of the KKT matrix, gives the one-sided derivatives where a weakly active
constraint moves (a small LCP, :func:`_lcp`), and refuses (:class:`SensitivityRefusedError`)
rather than return numbers that may be wrong. Dense numpy linear algebra serves small systems
(SVD for LICQ, eigenvalues of the reduced Hessian); larger ones get one sparse LDL'
factorisation (``casadi.ldl``) of an equilibrated quasi-definite form of the KKT matrix,
bordered as the active set grows, every solve refined against the exact KKT matrix and
checked by its residual. The knobs are the fields of :class:`KKTSettings`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..solvers import QUIET

__all__ = ["DENSE_MAX", "KINK_TOL", "MAX_PREDICT", "SOLVE_TOL", "SOLVE_TOL_REFINE", "KKTPoint",
           "KKTSensitivity", "KKTSettings", "SensitivityRefused", "SensitivityRefusedError"]

#: Largest KKT system solved with dense numpy linear algebra (default of
#: :attr:`KKTSettings.dense_max`).
DENSE_MAX = 600
#: Largest relative residual of an accepted KKT solve (default of
#: :attr:`KKTSettings.solve_tol`).
SOLVE_TOL = 1e-8
#: Relative residual the refinement of a sensitivity solve aims at (the sensitivities are then
#: accurate to about 1e-9 relative; default of :attr:`KKTSettings.solve_tol_refine`).
SOLVE_TOL_REFINE = 1e-10
#: Most updates of the active set from the linearised KKT system per round (default of
#: :attr:`KKTSettings.max_predict`).
MAX_PREDICT = 6
#: Largest relative difference of one-sided derivatives treated as none (see
#: :meth:`KKTSensitivity.sensitivities`; default of :attr:`KKTSettings.kink_tol`).
KINK_TOL = 1e-6


@dataclass(frozen=True)
class KKTSettings:
    """The knobs of :class:`KKTSensitivity` (defaults: the module constants).

    ``dataclasses.replace(KKTSettings(), dense_max=10**6)`` gives a variant.
    """

    #: Largest KKT system (primal variables + active constraints) solved with dense numpy
    #: linear algebra; larger ones get the sparse LDL' factorisation.
    dense_max: int = DENSE_MAX
    #: Largest relative residual sum|K x - b| / sum|b| of an accepted KKT solve; a larger one
    #: refuses.
    solve_tol: float = SOLVE_TOL
    #: Relative residual the iterative refinement of a sensitivity solve aims at.
    solve_tol_refine: float = SOLVE_TOL_REFINE
    #: Most updates of the active set from the linearised KKT system per round of
    #: :meth:`KKTSensitivity.analyse`.
    max_predict: int = MAX_PREDICT
    #: Largest relative difference of the right and left derivatives of an output treated as
    #: none (the derivative is then two-sided, their mean).
    kink_tol: float = KINK_TOL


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
    duplicates : list of int
        Bounds merged into an equality on the same variable (kept out of the set).
    weak_side : dict
        +1 (at the lower bound) or -1 (upper) for each weakly active ``"g"``, and for each
        weakly active or duplicate ``"x"`` (in that order).
    layout : list
        The order of the active constraints in ``factor`` and ``C``: [("g" | "x", indices)].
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
    duplicates: list = field(default_factory=list)
    weak_side: dict = field(default_factory=dict)
    layout: list = field(default_factory=list)


class _KKTFactor:
    """Solves with the KKT matrix K = [[H, C'], [C, 0]] (n primal rows, m active constraints).

    Dense (n + m <= ``dense_max``, :attr:`KKTSettings.dense_max`): numpy least squares on K
    (minimum-norm multipliers when C has dependent rows), SVD of C for LICQ, eigenvalues of
    the reduced Hessian.

    Sparse: one LDL' factorisation (``casadi.ldl``: AMD ordering, no pivoting) of the
    quasi-definite M = [[H_s + rho C_s'C_s, C_s'], [C_s, -eps I]] of the equilibrated K_s =
    S K S (Ruiz scaling), which factorises stably in any order once H_s + rho C_s'C_s > 0
    (Vanderbei 1995; rho makes it so wherever the reduced Hessian is positive definite).
    K_s z = b is equivalent to [[H_s + rho C_s'C_s, C_s'], [C_s, 0]] z = [b1 + rho C_s'b2; b2],
    which M matches up to eps: refinement against K gains about two digits per step, also
    when C has dependent rows (for a consistent b; the primal part is then unique).
    Constraints that join the set later (rows B below C0) are bordered on by their Schur
    complement S = B~ M^-1 B~' (B~ = [B, 0]), and the factorisation of a nearby point serves
    as well: every solve is refined against the exact current K and returns its residual.
    (CasADi 3.8's MUMPS returns wrong solutions on indefinite KKT matrices without a warning,
    unless they are quasi-definite; its sparse LU and QR fill in to seconds or minutes.)

    By Sylvester's law M has exactly m negative eigenvalues iff H + (rho + 1/eps) C'C > 0, i.e.
    iff the reduced Hessian is positive definite (to O(eps)): second-order sufficiency from
    the pivots of M and the eigenvalues of S. LICQ: K z = [0; v] with a random v is
    consistent iff C has full row rank.
    """

    RHO = 1.0
    EPS = 1e-8
    SCALING_PASSES = 3

    def __init__(self, H: ca.DM, C: ca.DM, dense_max: int = DENSE_MAX):
        self.n, self.m0 = H.size1(), C.size1()
        self.m = self.m0
        self.dense = self.n + self.m0 <= dense_max
        self.nb, self.B = 0, None
        self.K = None
        if self.dense:
            self.kind = "dense (numpy)"
            self.set_matrix(H, C)
            return
        self._factorise(H, C)

    def _factorise(self, H: ca.DM, C: ca.DM) -> None:
        n, m = self.n, self.m0
        # symmetric equilibration (Ruiz, row 2-norms): K_s = S K S
        (hr, hc, hv), (cr, cc, cv) = _triplets(H), _triplets(C)
        s1, s2 = np.ones(n), np.ones(m)
        for _ in range(self.SCALING_PASSES):
            ah, ac = (hv * s1[hr] * s1[hc]) ** 2, (cv * s2[cr] * s1[cc]) ** 2
            rx = np.bincount(hr, ah, n) + np.bincount(cc, ac, n)
            ry = np.bincount(cr, ac, m)
            s1 = s1 / np.sqrt(np.sqrt(np.where(rx > 0, rx, 1.0)))
            s2 = s2 / np.sqrt(np.sqrt(np.where(ry > 0, ry, 1.0)))
        Hs = ca.DM(H.sparsity(), hv * s1[hr] * s1[hc])
        Cs = ca.DM(C.sparsity(), cv * s2[cr] * s1[cc])
        S1 = ca.DM(ca.Sparsity.diag(n), s1)
        S2 = ca.DM(ca.Sparsity.diag(m), s2)
        if m:
            CtC = ca.mtimes(Cs.T, Cs)
            hmax = float(np.max(np.abs(hv) * s1[hr] * s1[hc])) if len(hv) else 0.0
            cmax = float(np.max(np.bincount(cc, (cv * s2[cr] * s1[cc]) ** 2, n)))
            rho = self.RHO * max(hmax, 1e-12) / max(cmax, 1e-300)
        else:
            CtC, rho = ca.DM(n, n), 0.0
        for _ in range(3):
            M = (ca.blockcat([[Hs + rho * CtC, Cs.T], [Cs, -self.EPS * ca.DM.eye(m)]]) if m
                 else Hs)
            D, LT, perm = ca.ldl(M, True)
            d = np.array(D).ravel()
            if np.all(np.isfinite(d)) and np.all(d != 0):
                break
            rho = 100 * rho if rho else 1.0
        else:
            raise SensitivityRefused("the KKT matrix has zero pivots whatever the "
                                     "regularisation")
        self.rho, self.D, self.LT, self.perm = rho, D, LT, perm
        self.negative0 = int(np.sum(d < 0))
        # K z = b  <=>  K_s (S^-1 z) = S b  <=>  [[H_s + rho C_s'C_s, C_s'], [C_s, 0]] S^-1 z
        # = T S b,  T = [[I, rho C_s'], [0, I]]; M differs from that matrix by -eps I
        self.pre = (ca.blockcat([[S1, rho * ca.mtimes(Cs.T, S2)], [ca.DM(m, n), S2]]) if m
                    else S1)
        self.post = ca.diagcat(S1, S2) if m else S1
        self.ops = (self.pre, self.post, None, None, None)
        self.kind = (f"sparse LDL' (casadi.ldl) of the equilibrated quasi-definite KKT matrix, "
                     f"rho {rho:.3g}, eps {self.EPS:g}, refined")

    def _base(self, R: ca.DM) -> ca.DM:
        """One pass of the factorisation: ~K0^-1 R (R: n + m0 rows)."""
        z = ca.ldl_solve(ca.mtimes(self.pre, R), self.D, self.LT, self.perm)
        return ca.mtimes(self.post, z)

    def border(self, B: ca.DM) -> None:
        """Rows B (nb x n) of constraints that joined the set after the factorisation.

        The bordered solve [z; w] = [z1 - W w; w], z1 = K0^-1 r, w = S^-1 (B z1 - s),
        W = K0^-1 [B'; 0], S = B W, runs as a few products on the whole right-hand side
        [r; s] (no slicing).
        """
        self.nb, self.B = B.size1(), B
        if self.dense:
            return
        n, m0, nb = self.n, self.m0, self.nb
        N0 = n + m0
        if not nb:
            self.ops = (self.pre, self.post, None, None, None)
            return
        W = self._base(ca.vertcat(B.T, ca.DM(m0, nb)))
        S = np.array(ca.mtimes(B, W[:n, :]))
        self.S = 0.5 * (S + S.T)
        Sp = ca.DM(np.linalg.pinv(self.S, rcond=1e-12, hermitian=True))
        eye = ca.DM(ca.Sparsity.diag(nb), 1.0)
        Gy = ca.mtimes(Sp, ca.horzcat(ca.mtimes(B, self.post[:n, :n]), ca.DM(nb, m0)))
        Gs = -ca.horzcat(ca.DM(nb, N0), Sp)
        # [z; w] = post Y - [W; -I] w,  w = Gy Y + Gs [r; s]
        self.ops = (ca.horzcat(self.pre, ca.DM(N0, nb)), ca.vertcat(self.post, ca.DM(nb, N0)),
                    Gy, Gs, ca.vertcat(W, -eye))

    def set_matrix(self, H: ca.DM, C: ca.DM) -> None:
        """Solve with K = [[H, C'], [C, 0]]: C holds the factorisation's rows, then the
        bordered ones (the factorisation may be of a nearby point)."""
        m = C.size1()
        self.m = m
        self.K = ca.blockcat([[H, C.T], [C, ca.DM(m, m)]])
        self.Kc = C
        if self.dense:
            self.Kd = np.array(self.K)
            self.Hd = np.array(H)
            self._pinv = None

    def _apply(self, R: ca.DM) -> ca.DM:
        if self.dense:  # the minimum-norm solution (dependent rows of C allowed)
            if self._pinv is None:
                self._pinv = np.linalg.pinv(self.Kd, rcond=1e-13)
            return ca.DM(self._pinv @ np.array(R))
        pre, post, Gy, Gs, V = self.ops
        Y = ca.ldl_solve(ca.mtimes(pre, R), self.D, self.LT, self.perm)
        if Gy is None:
            return ca.mtimes(post, Y)
        return ca.mtimes(post, Y) - ca.mtimes(V, ca.mtimes(Gy, Y) + ca.mtimes(Gs, R))

    def apply(self, r: np.ndarray) -> np.ndarray:
        """An approximate K^-1 r: one pass of the factorisation (and of the border)."""
        return np.array(self._apply(ca.DM(r))).reshape(np.shape(r))

    def solve(self, b: np.ndarray, tol: float = 1e-12,
              maxit: int = 20) -> tuple[np.ndarray, np.ndarray]:
        """x with K x = b, and each column's relative residual sum|K x - b| / sum|b|.

        Refinement stops when every column has converged to ``tol`` or stopped improving.
        """
        b = np.asarray(b, float)
        Bn = b.reshape(b.shape[0], -1)
        k = Bn.shape[1]
        if not Bn.size:
            return b.copy(), np.zeros(k)
        scale = np.maximum(np.abs(Bn).sum(axis=0), 1e-300)
        B, K = ca.DM(Bn), self.K
        X, R = ca.DM.zeros(*Bn.shape), B
        res = np.full(k, np.inf)
        prev_X, prev_res = X, res
        with np.errstate(all="ignore"):
            for _ in range(maxit):
                X = X + self._apply(R)
                R = B - ca.mtimes(K, X)
                res = np.array(ca.sum1(ca.fabs(R))).ravel() / scale
                res = np.where(np.isfinite(res), res, np.inf)
                worse = res > prev_res
                if worse.any() or not np.any((res > tol) & (res < 0.25 * prev_res)):
                    break
                prev_X, prev_res = X, res
        if worse.any():  # the last step made some columns worse: keep their previous values
            X = ca.horzcat(*[prev_X[:, j] if worse[j] else X[:, j] for j in range(k)])
            res = np.where(worse, prev_res, res)
        return np.array(X).reshape(b.shape), res

    def second_order(self) -> bool | None:
        """Is the reduced Hessian Z' H Z positive definite (Z spanning null(C))?"""
        if not self.dense:
            extra = int(np.sum(np.linalg.eigvalsh(self.S) < -self.EPS)) if self.nb else 0
            return bool(self.negative0 + self.nb - extra == self.m0 + self.nb)
        C = np.array(self.Kc)
        if C.shape[0]:
            _, s, vt = np.linalg.svd(C)
            rank = int(np.sum(s > 1e-10 * max(s[0], 1.0)))
            Z = vt[rank:].T
        else:
            Z = np.eye(self.n)
        if Z.shape[1] == 0:
            return True
        red = Z.T @ self.Hd @ Z
        return bool(np.all(np.linalg.eigvalsh(0.5 * (red + red.T)) > 1e-12))

    def check(self) -> tuple[bool, dict]:
        """(LICQ, details); raises :class:`_StaleFactorError` when the solves are inaccurate.

        Dense: singular values of C. Sparse: a consistent system K z = K z0 (z0 random) must
        solve to 1e-10 (else the factorisation is stale or inaccurate), and K z = [0; v]
        (v random) solves iff the active constraint gradients are independent.
        """
        n, m = self.n, self.m
        if m == 0:
            return True, {"method": "no active constraints"}
        if self.dense:
            s = np.linalg.svd(np.array(self.Kc), compute_uv=False)
            smin, smax = (float(s[-1]) if len(s) == m else 0.0), float(s[0])
            return bool(smin > 1e-9 * max(smax, 1.0)), {
                "method": "singular values of the active Jacobian",
                "active_jacobian_singular_values": {"min": smin, "max": smax}}
        # two fixed, generic vectors (no random module: its import alone costs milliseconds)
        z0 = np.sin(1e3 * np.sqrt(np.arange(1.0, n + m + 1)))
        consistent = np.array(ca.mtimes(self.K, ca.DM(z0))).ravel()
        probe = np.concatenate([np.zeros(n), np.cos(1e3 * np.sqrt(np.arange(2.0, m + 2)))])
        _, res = self.solve(np.column_stack([consistent, probe]), tol=1e-10)
        if not res[0] < 1e-10:
            raise _StaleFactorError(res[0])
        return bool(res[1] < 1e-9), {
            "method": "a random multiplier probe K z = [0; v] solves iff C has full row rank",
            "probe_residual": float(res[1])}


class _StaleFactorError(Exception):
    """The factorisation does not solve the current KKT matrix accurately."""


def _lcp(q: np.ndarray, S: np.ndarray) -> np.ndarray | None:
    """w >= 0 with q + S w >= 0 and w'(q + S w) = 0 (S small, positive semidefinite).

    Principal pivoting with the least-index rule (Murty 1974); None if it does not settle.
    """
    k = len(q)
    tol = 1e-12 * max(float(np.max(np.abs(q))) if k else 0.0, 1e-300)
    basis = q < -tol
    for _ in range(20 * k + 20):
        w = np.zeros(k)
        idx = np.where(basis)[0]
        if len(idx):
            w[idx] = np.linalg.lstsq(S[np.ix_(idx, idx)], -q[idx], rcond=1e-12)[0]
        z = q + S @ w
        bad = np.where((basis & (w < -tol)) | (~basis & (z < -tol)))[0]
        if not len(bad):
            return np.maximum(w, 0.0)
        basis[bad[0]] = ~basis[bad[0]]
    return None


class KKTSensitivity:
    """Parametric sensitivities of one NLP's optima by the implicit function theorem.

    Parameters
    ----------
    nlp : dict or None
        ``{"x", "p", "f", "g"}`` CasADi expressions (SX or MX). With ``solver`` it serves
        only the mixed derivatives d(grad_x L, g, f)/dp along one parameter direction
        (forward over reverse), built once (:meth:`prepare`) and mapped over directions.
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
        its own bound; the implied constraints must then not move, or move only inward
        where their multiplier is zero); the primal sensitivities are then unique, the
        multipliers not.
    settings : KKTSettings, optional
        Dense/sparse threshold, solve tolerances, active-set updates, one-sided tolerance
        (default :class:`KKTSettings`, the module constants).

    Attributes
    ----------
    solver : casadi.Function
        The ``nlpsol`` (``solver`` or, without it, an IPOPT one on ``nlp`` with
        :data:`~glider_ocp.solvers.QUIET`'s options).
    nlp_grad : casadi.Function
        The solver's ``nlp_grad``: (x, p, lam_f, lam_g) -> (f, g, grad_x L, grad_p L) of
        L = lam_f f + lam_g' g.
    """

    def __init__(self, nlp: dict | None, lbg, ubg, solver: ca.Function | None = None,
                 tol_active: float = 1e-7, tol_mult: float = 1e-9, strict_licq: bool = False,
                 settings: KKTSettings | None = None):
        self.lbg = np.asarray(lbg, float).ravel()
        self.ubg = np.asarray(ubg, float).ravel()
        self.tol_active, self.tol_mult, self.strict_licq = tol_active, tol_mult, strict_licq
        self.settings = KKTSettings() if settings is None else settings
        self._nlp = nlp
        self._dir1: ca.Function | None = None
        self._dir_cache: dict[int, ca.Function] = {}
        if solver is None:
            if nlp is None:
                raise ValueError("give nlp or solver")
            solver = ca.nlpsol("kkt_nlp", "ipopt", nlp, QUIET.options())
        self.solver = solver
        self.nx, self.np_ = solver.size1_in("x0"), solver.size1_in("p")
        self.ng = solver.size1_out("g")
        self._hess = solver.get_function("nlp_hess_l")
        self._jac = solver.get_function("nlp_jac_g")
        self.nlp_grad = solver.get_function("nlp_grad")
        self._grad_f = solver.get_function("nlp_grad_f")

    # -- evaluation helpers ------------------------------------------------------------------
    def _H(self, x, p, lam_g) -> ca.DM:
        Ht = self._hess(x, p, 1.0, lam_g)  # the upper triangle
        return ca.triu2symm(Ht) if Ht.sparsity().is_triu() else Ht

    def _eval(self, x, p, lam_g):
        """f, g, grad_x (f + lam_g' g), grad_p (f + lam_g' g), dg/dx."""
        fv, gv, gx, gp = self.nlp_grad(x, p, 1.0, lam_g)
        _, A = self._jac(x, p)
        return float(fv), np.array(gv).ravel(), np.array(gx).ravel(), np.array(gp).ravel(), A

    def prepare(self) -> float:
        """Build the mixed-derivative function once (seconds for an OCP); returns the time."""
        t0 = time.perf_counter()
        if self._dir1 is None:
            if self._nlp is not None:
                x, p, f, g = (self._nlp[n] for n in ("x", "p", "f", "g"))
                kind = ca.MX if isinstance(x, ca.MX) else ca.SX
                lam = kind.sym("lam_g", self.ng)
                d = kind.sym("d", self.np_)
                gx = ca.gradient(f + ca.dot(lam, g), x)
                self._dir1 = ca.Function("kkt_dir", [x, p, lam, d],
                                         [ca.jtimes(ca.vertcat(gx, g, f), p, d)])
            else:
                xs, ps = ca.SX.sym("x", self.nx), ca.SX.sym("p", self.np_)
                lam, d = ca.SX.sym("lam_g", self.ng), ca.SX.sym("d", self.np_)
                fv, gv, gx, _ = self.nlp_grad(xs, ps, 1.0, lam)
                self._dir1 = ca.Function("kkt_dir", [xs, ps, lam, d],
                                         [ca.jtimes(ca.vertcat(gx, gv, fv), ps, d)])
        return time.perf_counter() - t0

    def directional(self, k: int) -> ca.Function:
        """(x, p, lam_g, D) -> d/dp [grad_x L; g; f] D for k directions D (np x k)."""
        if k not in self._dir_cache:
            self.prepare()
            self._dir_cache[k] = self._dir1.map(k)
        return self._dir_cache[k]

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

    def _layout_C(self, A: ca.DM, layout) -> ca.DM:
        """The active Jacobian in the order of ``layout`` ([("g" | "x", indices), ...])."""
        parts = []
        for kind, idx in layout:
            if not len(idx):
                continue
            if kind == "g":
                parts.append(A[[int(i) for i in idx], :])
            else:
                parts.append(ca.DM(ca.Sparsity.triplet(len(idx), self.nx, list(range(len(idx))),
                                                       [int(j) for j in idx]), 1.0))
        return ca.vertcat(*parts) if parts else ca.DM(0, self.nx)

    def _C(self, A: ca.DM, act_g, act_x) -> ca.DM:
        """The active Jacobian: rows act_g of dg/dx over unit rows of the bounds act_x."""
        return self._layout_C(A, [("g", act_g), ("x", act_x)])

    def factor(self, H: ca.DM, C: ca.DM) -> _KKTFactor:
        """A factorisation of K = [[H, C'], [C, 0]] with residual-checked solves."""
        return _KKTFactor(H, C, self.settings.dense_max)

    # -- analysis ----------------------------------------------------------------------------
    def analyse(self, x, p, lam_g, lam_x, lbx, ubx, max_rounds: int = 8) -> KKTPoint:
        """Active set, polish and checks at an IPOPT solution; raises :class:`SensitivityRefused`.

        Each round first settles the active set on the linearised KKT system (the step from
        the current set; constraints it would violate join, inequalities whose multiplier it
        would turn to the wrong sign leave: a few bordered solves on one factorisation), then
        polishes by Newton's method on F(x, nu) = [grad_x L + lam_x; c_A - b_A] = 0 (chord
        steps; refactorised only when they slow down), then re-checks the set at the polished
        point. Active constraints that are structurally implied by others (sparse systems:
        the unmatched rows of a Dulmage-Mendelsohn decomposition of the active Jacobian, with
        the active bounds held exactly: e.g. an idle pump's flow bound behind the energy bound
        it implies) are kept out of the KKT matrix with their multipliers fixed. The checks
        (LICQ of the rest, inertia) run at the polished point. Constraints at their bound with
        a zero multiplier are *weakly active*: kept out of the set and treated in
        :meth:`sensitivities`. Refuses when the set does not settle or the polish fails.
        """
        n, cfg = self.nx, self.settings
        lo_g, hi_g = self.lbg, self.ubg
        x = np.asarray(x, float).copy()
        p = np.asarray(p, float)
        lbx, ubx = np.asarray(lbx, float), np.asarray(ubx, float)
        lam_g = np.asarray(lam_g, float).copy()
        lam_x = np.asarray(lam_x, float).copy()
        f, gv, gx, _, A = self._eval(x, p, lam_g)
        act_g = self._classify(gv, lo_g, hi_g, lam_g)
        act_x = self._classify(x, lbx, ubx, lam_x)
        log: list[str] = []
        dup_all: dict[int, int] = {}
        kkt_res = math.nan
        state = {"fac": None, "base": None, "n_fact": 0, "moved": False, "set": None,
                 "implied": (np.zeros(0, int), np.zeros(0, int))}
        free_x = np.isfinite(lbx) | np.isfinite(ubx)
        ineq_g_all = lo_g < hi_g

        def prepare(act_g, act_x):
            """Zero the inactive multipliers, project the bounds, find the implied rows.

            An implied row keeps its multiplier (a valid split of a non-unique one) fixed.
            """
            lam_g[~_mask(act_g, self.ng)] = 0.0
            lam_x[~_mask(act_x, n)] = 0.0
            bnd_g = _side(gv, lo_g, hi_g, lam_g)
            bnd_x = _side(x, lbx, ubx, lam_x)
            x[act_x] = bnd_x[act_x]  # exactly on the bound
            A = self._jac(x, p)[1]
            eff_g, eff_x = self._effective(state, act_g, act_x, A)
            return eff_g, eff_x, bnd_g, bnd_x, A

        for _round in range(max_rounds):
            dup = self._duplicates(A, act_g, act_x)
            dup_all.update(dup)
            act_x = _minus(act_x, list(dup), n)
            for j, i in dup.items():  # the bound's multiplier moves to the equality
                col = float(A[i, j])
                lam_g[i] += float(lam_x[j]) / col if col else 0.0
            # 1. the active set of the linearised system
            left_g, left_x = np.zeros(self.ng, bool), np.zeros(n, bool)
            for _pred in range(cfg.max_predict + 1):
                eff_g, eff_x, bnd_g, bnd_x, A = prepare(act_g, act_x)
                f, gv, gx = self._eval_light(x, p, lam_g)
                layout = self._ready(state, eff_g, eff_x, x, p, lam_g, A)
                r = self._residual(layout, gx + lam_x, gv, bnd_g, x, bnd_x)
                step = state["fac"].apply(-r)
                dxs = step[:n]
                g_lin = gv + np.array(ca.mtimes(A, ca.DM(dxs))).ravel()
                x_lin = x + dxs
                lgn, lxn = lam_g.copy(), lam_x.copy()
                _add_multipliers(layout, step[n:], lgn, lxn)
                out_g = ~_mask(act_g, self.ng) & ineq_g_all
                out_x = ~(_mask(act_x, n) | _mask(list(dup_all), n)) & free_x
                tol = self.tol_active
                enter_g = np.where(out_g & ((g_lin < lo_g - tol) | (g_lin > hi_g + tol)))[0]
                enter_x = np.where(out_x & ((x_lin < lbx - tol) | (x_lin > ubx + tol)))[0]
                leave_g = [int(i) for i in eff_g if ineq_g_all[i] and _wrong_sign(
                    gv[i], lo_g[i], hi_g[i], lgn[i], self.tol_mult)]
                leave_x = [int(j) for j in eff_x if lbx[j] < ubx[j] and _wrong_sign(
                    x[j], lbx[j], ubx[j], lxn[j], self.tol_mult)]
                if not (len(enter_g) or len(enter_x) or leave_g or leave_x):
                    break
                # a constraint that re-enters after leaving: the prediction cycles
                if _pred == cfg.max_predict or left_g[enter_g].any() or left_x[enter_x].any():
                    raise SensitivityRefused("the active set does not settle on the linearised "
                                             "KKT system: the point is too far from a KKT point, "
                                             "or the optimum sits where the active set changes")
                left_g[leave_g] = True
                left_x[leave_x] = True
                log.append(f"linearised: {len(leave_g) + len(leave_x)} left, "
                           f"{len(enter_g) + len(enter_x)} entered")
                act_g = _plus(_minus(act_g, leave_g, self.ng), enter_g, self.ng)
                act_x = _plus(_minus(act_x, leave_x, n), enter_x, n)
            # 2. Newton's method (chord steps) on the KKT system of this set
            fresh = False
            for _it in range(20):
                r = self._residual(layout, gx + lam_x, gv, bnd_g, x, bnd_x)
                kkt_res = float(np.max(np.abs(r))) if r.size else 0.0
                if kkt_res < 1e-10:
                    break
                if state["fac"] is None:
                    A = self._jac(x, p)[1]
                    layout = self._ready(state, eff_g, eff_x, x, p, lam_g, A)
                    fresh = True
                fac = state["fac"]
                step = fac.apply(-r)
                t, res_n = 1.0, math.inf
                for _ls in range(6):  # backtracking on the KKT residual
                    xn = x + t * step[:n]
                    xn[act_x] = bnd_x[act_x]
                    lgn, lxn = lam_g.copy(), lam_x.copy()
                    _add_multipliers(layout, t * step[n:], lgn, lxn)
                    fn, gvn, gxn = self._eval_light(xn, p, lgn)
                    rn = self._residual(layout, gxn + lxn, gvn, bnd_g, xn, bnd_x)
                    res_n = float(np.max(np.abs(rn)))
                    if res_n < kkt_res:
                        break
                    t *= 0.5
                if not res_n < kkt_res:
                    if fresh:  # a Newton step that fails: the set is wrong
                        break
                    state["fac"] = None  # a stale chord step: factorise here
                    continue
                x[:], lam_g[:], lam_x[:] = xn, lgn, lxn
                f, gv, gx = fn, gvn, gxn
                state["moved"] = True
                slow = res_n > 0.5 * kkt_res
                kkt_res, fresh = res_n, False
                if t < 0.1:  # the active set is wrong: re-check it first
                    break
                if slow:
                    state["fac"] = None
            # 3. re-check the active set at the polished point
            A = self._jac(x, p)[1]
            wrong_g = [int(i) for i in eff_g if ineq_g_all[i] and _wrong_sign(
                gv[i], lo_g[i], hi_g[i], lam_g[i], self.tol_mult)]
            wrong_x = [int(j) for j in eff_x if lbx[j] < ubx[j]
                       and _wrong_sign(x[j], lbx[j], ubx[j], lam_x[j], self.tol_mult)]
            out_g = ~_mask(act_g, self.ng)
            out_x = ~(_mask(act_x, n) | _mask(list(dup_all), n))
            viol_g = np.where(out_g & ((gv < lo_g - self.tol_active)
                                       | (gv > hi_g + self.tol_active)))[0]
            viol_x = np.where(out_x & ((x < lbx - self.tol_active)
                                       | (x > ubx + self.tol_active)))[0]
            if not (wrong_g or wrong_x or len(viol_g) or len(viol_x)):
                break
            log.append(f"round {_round + 1}: {len(wrong_g) + len(wrong_x)} left, "
                       f"{len(viol_g) + len(viol_x)} entered")
            act_g = _plus(_minus(act_g, wrong_g, self.ng), viol_g, self.ng)
            act_x = _plus(_minus(act_x, wrong_x, n), viol_x, n)
        else:
            raise SensitivityRefused("the active set does not settle: the optimum sits where "
                                     "the active set changes")
        # weakly active: at the bound with a zero multiplier -> out of the set, checked later
        small_g = [int(i) for i in eff_g if ineq_g_all[i] and abs(lam_g[i]) <= self.tol_mult]
        small_x = [int(j) for j in eff_x if lbx[j] < ubx[j] and abs(lam_x[j]) <= self.tol_mult]
        if small_g or small_x:
            act_g = _minus(act_g, small_g, self.ng)
            act_x = _minus(act_x, small_x, n)
            eff_g, eff_x = self._effective(state, act_g, act_x, A)
        imp_g, imp_x = state["implied"]
        # implied rows with a multiplier (or equalities) stay put; the others are weakly active
        pin_g = [int(i) for i in imp_g if not ineq_g_all[i] or abs(lam_g[i]) > self.tol_mult]
        pin_x = [int(j) for j in imp_x if abs(lam_x[j]) > self.tol_mult]
        out_g = np.where(~_mask(act_g, self.ng))[0]
        out_x = np.where(~(_mask(act_x, n) | _mask(list(dup_all), n)))[0]
        near_g = out_g[np.minimum(np.abs(gv[out_g] - lo_g[out_g]),
                                  np.abs(gv[out_g] - hi_g[out_g])) <= self.tol_active]
        near_x = out_x[np.minimum(np.abs(x[out_x] - lbx[out_x]),
                                  np.abs(x[out_x] - ubx[out_x])) <= self.tol_active]
        weak = {"g": sorted(set(small_g) | {int(i) for i in near_g}),
                "x": sorted(set(small_x) | {int(j) for j in near_x})}
        implied = {"g": sorted(int(i) for i in imp_g if int(i) not in pin_g),
                   "x": sorted(int(j) for j in imp_x if int(j) not in pin_x)}
        dups = sorted(dup_all)
        wg = np.array(weak["g"] + implied["g"], int)
        wx = np.array(weak["x"] + implied["x"] + dups, int)
        weak_side = {"g": np.where(np.abs(gv[wg] - lo_g[wg])
                                   <= np.abs(gv[wg] - hi_g[wg]), 1.0, -1.0),
                     "x": np.where(np.abs(x[wx] - lbx[wx]) <= np.abs(x[wx] - ubx[wx]),
                                   1.0, -1.0)}
        # the checks at the polished point, on the last factorisation (of a nearby point, with
        # its border: refinement then takes ~7 steps instead of ~5, cheaper than factorising
        # afresh) as long as it solves accurately there
        H = self._H(x, p, lam_g)
        if state["fac"] is not None and state["fac"].dense:
            state["fac"] = None
        for _attempt in range(2):
            layout = self._ready(state, eff_g, eff_x, x, p, lam_g, A, H)
            fac = state["fac"]
            C = self._layout_C(A, layout)
            fac.set_matrix(H, C)
            try:
                licq, licq_info = fac.check()
                break
            except _StaleFactorError as exc:
                if _attempt:
                    raise SensitivityRefused(f"the KKT solves are inaccurate (relative "
                                             f"residual {exc.args[0]:.3g})") from None
                state["fac"] = None
        n_implied = len(imp_g) + len(imp_x)
        licq_reduced = bool(licq)  # without the constraints the others imply
        licq = bool(licq and not n_implied)
        sosc = fac.second_order()
        ineq_g = eff_g[ineq_g_all[eff_g]]
        ineq_x = eff_x[lbx[eff_x] < ubx[eff_x]]
        mults = np.concatenate([np.abs(lam_g[ineq_g]), np.abs(lam_x[ineq_x])])
        assumptions = {
            "active_set_size": int(C.size1()) + n_implied,
            "active_equalities": int(np.sum(~ineq_g_all[act_g])),
            "active_inequalities": int(np.sum(ineq_g_all[act_g])),
            "active_bounds": len(act_x),
            "duplicate_bounds_merged": len(dup_all),
            "licq": licq,
            "licq_without_implied": licq_reduced,
            "licq_note": ("" if licq else
                          f"{n_implied} active constraints are implied by the others (listed "
                          "under licq_check.implied_by_dependent); without them the active "
                          "set has full rank, so the sensitivities of the solution are unique "
                          "while those constraints' multipliers are not"
                          if licq_reduced else "the active constraints are dependent"),
            "licq_check": {**licq_info, "implied_by_dependent": {
                "g": sorted(int(i) for i in imp_g), "x": sorted(int(j) for j in imp_x)}},
            "strict_complementarity": not (weak["g"] or weak["x"]),
            "smallest_active_inequality_multiplier": (float(np.min(mults)) if mults.size
                                                      else None),
            "weakly_active": weak,
            "second_order_sufficient": sosc,
            "kkt_residual": kkt_res,
            "polish": log or ["active set unchanged"],
            "factorisations": state["n_fact"],
            "linear_solver": fac.kind,
            "tolerances": {"active": self.tol_active, "multiplier": self.tol_mult,
                           "one_sided": self.settings.kink_tol},
        }
        reasons = []
        if not licq and self.strict_licq:
            reasons.append("LICQ fails: the active constraint gradients are linearly dependent")
        if sosc is False:
            reasons.append("second-order sufficiency fails: the reduced Hessian is not "
                           "positive definite")
        if not kkt_res < 1e-6:
            reasons.append(f"the KKT residual after polishing is {kkt_res:.3g}")
        if reasons:
            raise SensitivityRefused("; ".join(reasons), assumptions)
        weak_side.update(pinned_g=pin_g, pinned_x=pin_x, implied_g=implied["g"],
                         implied_x=implied["x"])
        return KKTPoint(x, p, lam_g, lam_x, eff_g, eff_x, float(f), assumptions, fac, C,
                        dups, weak_side, layout)

    def _effective(self, state, act_g, act_x, A) -> tuple[np.ndarray, np.ndarray]:
        """The active set without the rows structurally implied by the others (sparse only).

        The unmatched rows of a maximum matching of the active Jacobian's pattern (exact
        zeros dropped, the bounds held exactly): equalities first, then inequalities, then
        bounds, so that a bound or an inequality is dropped rather than an equality.
        """
        key = (act_g.tobytes(), act_x.tobytes())
        if state["set"] != key:
            state["set"] = key
            imp = (np.zeros(0, int), np.zeros(0, int))
            if self.nx + len(act_g) + len(act_x) > self.settings.dense_max:
                eq = act_g[self.lbg[act_g] == self.ubg[act_g]]
                ineq = act_g[self.lbg[act_g] < self.ubg[act_g]]
                order = np.concatenate([eq, ineq])
                C = ca.sparsify(self._layout_C(A, [("g", order), ("x", act_x)]))
                btf = C.sparsity().btf()
                rows = np.asarray(btf[1], int)[btf[5][0]:btf[5][1]]
                ng = len(order)
                imp = (np.sort(order[rows[rows < ng]]), np.sort(act_x[rows[rows >= ng] - ng]))
            state["implied"] = imp
        imp_g, imp_x = state["implied"]
        return _minus(act_g, imp_g, self.ng), _minus(act_x, imp_x, self.nx)

    def _eval_light(self, x, p, lam_g):
        """f, g, grad_x (f + lam_g' g) = grad_f + (dg/dx)' lam_g from the solver's own
        gradient and constraint Jacobian (those IPOPT uses: for implicit shooting assembled
        stage by stage, where ``nlp_grad``'s reverse sweep through the steps' root-finders
        costs several times as much)."""
        fv, gf = self._grad_f(x, p)
        gv, A = self._jac(x, p)
        gx = np.array(gf).ravel() + np.array(ca.mtimes(A.T, ca.DM(lam_g))).ravel()
        return float(fv), np.array(gv).ravel(), gx

    def _ready(self, state, act_g, act_x, x, p, lam_g, A, H=None) -> list:
        """The factorisation for this set (a fresh one unless the last one's rows are all
        still active: the new rows bordered on), and the row layout it solves in."""
        fac, base = state["fac"], state["base"]
        if fac is None or not (np.all(_mask(act_g, self.ng)[base[0]])
                               and np.all(_mask(act_x, self.nx)[base[1]])):
            base = (np.asarray(act_g, int).copy(), np.asarray(act_x, int).copy())
            H = self._H(x, p, lam_g) if H is None else H
            fac = self.factor(H, self._C(A, *base))
            state.update(fac=fac, base=base, n_fact=state["n_fact"] + 1, moved=False, H=H)
        layout = [("g", base[0]), ("x", base[1]), ("g", _minus(act_g, base[0], self.ng)),
                  ("x", _minus(act_x, base[1], self.nx))]
        key = (tuple(layout[2][1]), tuple(layout[3][1]))
        if getattr(fac, "border_key", None) != key or (fac.dense and H is not None):
            fac.border(self._layout_C(A, layout[2:]))
            fac.border_key = key
            if fac.dense:  # the whole matrix, with the Hessian of the factorisation's point
                fac.set_matrix(state["H"] if H is None else H, self._layout_C(A, layout))
        return layout

    @staticmethod
    def _residual(layout, gradL, gv, bnd_g, x, bnd_x) -> np.ndarray:
        """KKT residual [grad_x L + lam_x; c_A - b_A] in the order of ``layout``."""
        parts = [gradL]
        for kind, idx in layout:
            parts.append(gv[idx] - bnd_g[idx] if kind == "g" else x[idx] - bnd_x[idx])
        return np.concatenate(parts)

    def sensitivities(self, pt: KKTPoint, D: np.ndarray, dbound_x: np.ndarray | None = None,
                      names: Sequence[str] | None = None, out_jac: np.ndarray | None = None,
                      out_floor: np.ndarray | None = None,
                      one_sided: str = "refuse") -> dict[str, np.ndarray]:
        """dx/dtheta, df/dtheta along parameter directions D (np x k), checked.

        ``dbound_x`` (nx x k) moves bounds with the parameters (a variable fixed by its
        bounds, e.g. the ballast of a best-angle glide). Returns ``dx`` (nx x k), ``df`` (k,
        chain rule), ``df_envelope`` (k, from the multipliers: dL/dp D + lam_x' dbound) and
        ``residual``. Refuses when the KKT system is inconsistent or a constraint implied by
        dependent ones would move (dependent active constraints that move apart).

        Weakly active constraints (at the bound, zero multiplier; also the implied and the
        merged ones): the derivative along +D and along -D each solve a small complementarity
        problem (the constraint stays free where it moves inward, joins the set where it
        would be violated; its gradient bordered onto the KKT system). Where the right and
        left derivatives of the outputs (``out_jac`` (n_out x nx) dx, default dx itself)
        agree within :attr:`KKTSettings.kink_tol` relative (or ``out_floor``, n_out x k,
        absolute), their mean is returned. Otherwise the derivative is one-sided:
        ``one_sided="refuse"`` refuses, naming the constraint, the parameter and the two
        values; ``"report"`` returns ``dx`` as the mean and adds ``dx_right``, ``dx_left``
        and ``kinked`` (n_out x k, true where the two differ).
        """
        n = self.nx
        D = np.asarray(D, float).reshape(self.np_, -1)
        k = D.shape[1]
        names = list(names) if names is not None else [f"p{j}" for j in range(k)]
        dd = np.array(self.directional(k)(pt.x, pt.p, pt.lam_g, D)).reshape(-1, k)
        Lxp, gpD, fpD = dd[:n], dd[n: n + self.ng], dd[-1]
        dbx = np.zeros((n, k)) if dbound_x is None else np.asarray(dbound_x, float)
        layout = pt.layout or [("g", pt.active_g), ("x", pt.active_x)]
        rhs = -np.vstack([Lxp, *(gpD[idx, :] if kind == "g" else -dbx[idx, :]
                                 for kind, idx in layout)])
        sol, res_cols = pt.factor.solve(rhs, tol=self.settings.solve_tol_refine)
        res = float(np.max(res_cols)) if k else 0.0
        dependent = "the active constraints are linearly dependent and move apart with the " \
                    "parameters (the active set changes)"
        if not res < self.settings.solve_tol:
            why = dependent if not pt.assumptions["licq"] else "the KKT solve is inaccurate"
            raise SensitivityRefused(f"{why} (relative residual {res:.3g})", pt.assumptions)
        dx = sol[:n]
        scale = np.maximum(np.abs(dx).max(axis=0), 1e-300)
        weak = pt.assumptions["weakly_active"]
        pin_g, pin_x = pt.weak_side.get("pinned_g", []), pt.weak_side.get("pinned_x", [])
        if pin_g or pin_x:  # implied rows that hold a multiplier must not move
            mot = np.vstack([np.array(self._jac(pt.x, pt.p)[1][pin_g, :]) @ dx + gpD[pin_g, :],
                             dx[pin_x] - dbx[pin_x]])
            if np.any(np.abs(mot) > 1e-8 * scale):
                raise SensitivityRefused(dependent, pt.assumptions)
        wg = list(weak["g"]) + list(pt.weak_side.get("implied_g", []))
        wx = (list(weak["x"]) + list(pt.weak_side.get("implied_x", []))
              + list(pt.duplicates))
        nw = len(wg) + len(wx)
        info = {"moving": 0, "max_relative_difference": 0.0}
        extra: dict[str, np.ndarray] = {}
        if nw:
            Cw = np.zeros((nw, n))
            if wg:
                Cw[: len(wg)] = np.array(self._jac(pt.x, pt.p)[1][wg, :])
            Cw[np.arange(len(wg), nw), wx] = 1.0
            sig = np.concatenate([pt.weak_side["g"], pt.weak_side["x"]])
            # oriented motion (>= 0 feasible) of the weakly active constraints
            mot = Cw @ dx
            if wg:
                mot[: len(wg)] += gpD[wg, :]
            if wx:
                mot[len(wg):] -= dbx[wx, :]
            mot *= sig[:, None]
            movers = np.abs(mot) > 1e-12 * scale[None, :]
            if movers.any():
                dx, info, extra = self._one_sided(pt, dx, mot, movers, Cw, sig, wg, wx, names,
                                                  out_jac, out_floor, one_sided == "report")
        _, _, gfx, _ = self.nlp_grad(pt.x, pt.p, 1.0, np.zeros(self.ng))
        df = np.array(gfx).ravel() @ dx + fpD
        env = np.array(self.nlp_grad(pt.x, pt.p, 1.0, pt.lam_g)[3]).ravel() @ D
        if dbound_x is not None:  # bound multipliers price a moving bound
            env = env - pt.lam_x @ dbx
        pt.assumptions["weakly_active_implied"] = bool(nw)
        pt.assumptions["one_sided"] = info
        return {"dx": dx, "df": df, "df_envelope": env, "residual": res, **extra}

    def _one_sided(self, pt, dx, mot, movers, Cw, sig, wg, wx, names, out_jac, out_floor,
                   report: bool):
        """Right and left derivatives with moving weakly active constraints; their mean."""
        n = dx.shape[0]
        nw = len(sig)
        m = pt.factor.K.size1() - n
        cfg = self.settings
        Y, res_w = pt.factor.solve(np.vstack([Cw.T, np.zeros((m, nw))]),
                                   tol=cfg.solve_tol_refine)
        if not np.max(res_w) < cfg.solve_tol:
            raise SensitivityRefused("the KKT solve for the weakly active constraints is "
                                     "inaccurate", pt.assumptions)
        Ys = Y[:n] * sig[None, :]
        S = Cw @ Ys * sig[:, None]
        S = 0.5 * (S + S.T)
        right, left = dx.copy(), dx.copy()
        for j in np.where(movers.any(axis=0))[0]:
            wp, wm = _lcp(mot[:, j], S), _lcp(-mot[:, j], S)
            if wp is None or wm is None:
                raise SensitivityRefused(
                    f"strict complementarity fails: the one-sided derivatives along "
                    f"{names[j]} with {nw} weakly active constraint(s) are not found",
                    pt.assumptions)
            right[:, j] = dx[:, j] + Ys @ wp
            left[:, j] = dx[:, j] - Ys @ wm
        J = np.eye(n) if out_jac is None else np.asarray(out_jac, float)
        yr, yl = J @ right, J @ left
        diff = np.abs(yr - yl)
        size = np.maximum(np.abs(yr), np.abs(yl))
        floor = (1e-3 * cfg.kink_tol * np.max(size, axis=0, keepdims=True)
                 if out_floor is None else np.asarray(out_floor, float))
        rel = np.where(diff > floor, diff / np.maximum(size, 1e-300), 0.0)
        bad = diff > cfg.kink_tol * size + floor
        info = {"moving": int(movers.any(axis=1).sum()),
                "max_relative_difference": float(np.max(rel))}
        info["one_sided_derivatives"] = int(bad.sum())
        if report:
            return 0.5 * (right + left), info, {"dx_right": right, "dx_left": left,
                                                "kinked": bad}
        if bad.any():
            i, j = np.unravel_index(np.argmax(np.where(bad, rel, -1.0)), bad.shape)
            what = ", ".join([(f"g[{wg[r]}]" if r < len(wg) else f"x[{wx[r - len(wg)]}]")
                              for r in np.where(movers[:, j])[0]][:6])
            oname = f"output {i}" if out_jac is not None else f"x[{i}]"
            raise SensitivityRefused(
                f"strict complementarity fails: weakly active constraint(s) (at the bound with "
                f"a zero multiplier) move under {names[j]} ({what}): the derivative is "
                f"one-sided, d {oname} / d {names[j]} = {yr[i, j]:.6g} from the right, "
                f"{yl[i, j]:.6g} from the left", pt.assumptions)
        return 0.5 * (right + left), info, {}


def _triplets(A: ca.DM) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows, columns, values) of A's nonzeros."""
    sp = A.sparsity()
    rows = np.array(sp.row(), int)
    cols = np.repeat(np.arange(A.size2()), np.diff(np.array(sp.colind(), int)))
    return rows, cols, np.array(A.nonzeros(), float)


def _mask(idx, size: int) -> np.ndarray:
    """Boolean mask of length size, true at idx."""
    out = np.zeros(size, bool)
    out[np.asarray(idx, int)] = True
    return out


def _minus(a, b, size: int) -> np.ndarray:
    """Sorted indices in a but not in b (all < size)."""
    return np.where(_mask(a, size) & ~_mask(b, size))[0]


def _plus(a, b, size: int) -> np.ndarray:
    """Sorted indices in a or b (all < size)."""
    return np.where(_mask(a, size) | _mask(b, size))[0]


def _add_multipliers(layout, dnu: np.ndarray, lam_g: np.ndarray, lam_x: np.ndarray) -> None:
    """lam += dnu, dnu in the order of ``layout`` (in place)."""
    k = 0
    for kind, idx in layout:
        (lam_g if kind == "g" else lam_x)[idx] += dnu[k: k + len(idx)]
        k += len(idx)


def _side(vals, lo, hi, lam):
    """The bound each active constraint sits on (by multiplier sign, else the nearer one)."""
    near = np.where(np.abs(vals - hi) < np.abs(vals - lo), hi, lo)
    out = np.where(lam > 0, hi, np.where(lam < 0, lo, near))
    return np.where(np.isfinite(out), out, np.where(np.isfinite(lo), lo, hi))


def _wrong_sign(val, lo, hi, lam, tol) -> bool:
    """An active inequality whose multiplier pulls the wrong way (it wants to leave)."""
    at_hi = abs(val - hi) <= abs(val - lo)
    return bool(lam < -tol if at_hi else lam > tol)

