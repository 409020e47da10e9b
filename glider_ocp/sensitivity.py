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
tolerance and settles it on the linearised KKT system, merges a bound stated twice (a bound
and an equality on the same variable, e.g. the initial state) and keeps constraints that
others structurally imply out of the KKT matrix, polishes the IPOPT point by Newton's method
on the active-set KKT system (IPOPT stops at a barrier parameter of ~1e-9, whose interior
offsets would otherwise blur the derivatives), checks LICQ, strict complementarity and the
inertia of the KKT matrix, gives the one-sided derivatives where a weakly active constraint
moves, and refuses (:class:`SensitivityRefused`) rather than return numbers that may be
wrong. Dense numpy linear algebra serves small systems (SVD for LICQ, eigenvalues of the
reduced Hessian); OCP-sized ones get one sparse LDL' factorisation (``casadi.ldl``) of an
equilibrated quasi-definite form of the KKT matrix, bordered as the active set grows, every
solve refined against the exact KKT matrix and checked by its residual.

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
#: Largest relative residual of an accepted KKT solve.
SOLVE_TOL = 1e-8
#: Relative residual the refinement of a sensitivity solve aims at (the sensitivities are then
#: accurate to about 1e-9 relative).
SOLVE_TOL_REFINE = 1e-10
#: Most updates of the active set from the linearised KKT system per round.
MAX_PREDICT = 6
#: Largest relative difference of one-sided derivatives treated as none (see
#: :meth:`KKTSensitivity.sensitivities`).
KINK_TOL = 1e-6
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

    Dense (n + m <= :data:`DENSE_MAX`): numpy least squares on K (minimum-norm multipliers
    when C has dependent rows), SVD of C for LICQ, eigenvalues of the reduced Hessian.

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

    def __init__(self, H: ca.DM, C: ca.DM):
        self.n, self.m0 = H.size1(), C.size1()
        self.m = self.m0
        self.dense = self.n + self.m0 <= DENSE_MAX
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
                if _DEBUG:
                    print("  refine", np.array2string(res, precision=1), file=sys.stderr)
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
    """

    def __init__(self, nlp: dict | None, lbg, ubg, solver: ca.Function | None = None,
                 tol_active: float = 1e-7, tol_mult: float = 1e-9, strict_licq: bool = False):
        self.lbg = np.asarray(lbg, float).ravel()
        self.ubg = np.asarray(ubg, float).ravel()
        self.tol_active, self.tol_mult, self.strict_licq = tol_active, tol_mult, strict_licq
        self._nlp = nlp
        self._dir1: ca.Function | None = None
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
        Ht = self._hess(x, p, 1.0, lam_g)  # the upper triangle
        return ca.triu2symm(Ht) if Ht.sparsity().is_triu() else Ht

    def _eval(self, x, p, lam_g):
        """f, g, grad_x (f + lam_g' g), grad_p (f + lam_g' g), dg/dx."""
        fv, gv, gx, gp = self._grad(x, p, 1.0, lam_g)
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
                fv, gv, gx, _ = self._grad(xs, ps, 1.0, lam)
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
        return _KKTFactor(H, C)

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
        n = self.nx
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
            for _pred in range(MAX_PREDICT + 1):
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
                if _DEBUG:
                    print("predict", _pred, enter_g.tolist(), enter_x.tolist(), leave_g, leave_x,
                          file=sys.stderr)
                if not (len(enter_g) or len(enter_x) or leave_g or leave_x):
                    break
                # a constraint that re-enters after leaving: the prediction cycles
                if _pred == MAX_PREDICT or left_g[enter_g].any() or left_x[enter_x].any():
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
                if _DEBUG:
                    print("polish", _round, _it, kkt_res, res_n, t, len(eff_g), len(eff_x),
                          fresh, file=sys.stderr)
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
                           "one_sided": KINK_TOL},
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
            if self.nx + len(act_g) + len(act_x) > DENSE_MAX:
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
        """f, g, grad_x (f + lam_g' g)."""
        fv, gv, gx, _ = self._grad(x, p, 1.0, lam_g)
        return float(fv), np.array(gv).ravel(), np.array(gx).ravel()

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
        agree within :data:`KINK_TOL` relative (or ``out_floor``, n_out x k, absolute), their
        mean is returned. Otherwise the derivative is one-sided: ``one_sided="refuse"``
        refuses, naming the constraint, the parameter and the two values; ``"report"``
        returns ``dx`` as the mean and adds ``dx_right``, ``dx_left`` and ``kinked`` (n_out x
        k, true where the two differ).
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
        sol, res_cols = pt.factor.solve(rhs, tol=SOLVE_TOL_REFINE)
        res = float(np.max(res_cols)) if k else 0.0
        dependent = "the active constraints are linearly dependent and move apart with the " \
                    "parameters (the active set changes)"
        if not res < SOLVE_TOL:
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
        _, _, gfx, _ = self._grad(pt.x, pt.p, 1.0, np.zeros(self.ng))
        df = np.array(gfx).ravel() @ dx + fpD
        env = np.array(self._grad(pt.x, pt.p, 1.0, pt.lam_g)[3]).ravel() @ D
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
        Y, res_w = pt.factor.solve(np.vstack([Cw.T, np.zeros((m, nw))]), tol=SOLVE_TOL_REFINE)
        if not np.max(res_w) < SOLVE_TOL:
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
        floor = (1e-3 * KINK_TOL * np.max(size, axis=0, keepdims=True)
                 if out_floor is None else np.asarray(out_floor, float))
        rel = np.where(diff > floor, diff / np.maximum(size, 1e-300), 0.0)
        bad = diff > KINK_TOL * size + floor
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
    one_sided : dict
        output -> parameter -> {"right", "left"} where a weakly active constraint makes the
        derivative one-sided (those ``jacobian`` entries are NaN).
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
    one_sided: dict = field(default_factory=dict)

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

    def central(self) -> np.ndarray:
        """``jacobian`` with each one-sided entry replaced by the mean of its two sides (the
        limit of central differences)."""
        J = self.jacobian.copy()
        names = [q.name for q in self.parameters]
        for o, row in self.one_sided.items():
            for q, v in row.items():
                J[self.output_names.index(o), names.index(q)] = 0.5 * (v["right"] + v["left"])
        return J

    def table(self, kind: str = "jacobian") -> dict[str, dict[str, float]]:
        M = self.jacobian if kind == "jacobian" else self.elasticity
        return {o: {q.name: float(M[i, j]) for j, q in enumerate(self.parameters)}
                for i, o in enumerate(self.outputs)}

    def propagate(self, std: dict[str, float]) -> dict[str, float]:
        """First-order standard deviations of the outputs for independent parameter errors.

        sigma_y^2 = sum_j (dy/dtheta_j sigma_j)^2, sigma_j in the parameter's named unit; NaN
        where a one-sided derivative meets a nonzero sigma.
        """
        s = np.array([std.get(q.name, 0.0) for q in self.parameters])
        with np.errstate(invalid="ignore"):  # a one-sided derivative (NaN) with sigma 0 is void
            terms = np.where(s[None, :] != 0, (self.jacobian * s[None, :]) ** 2, 0.0)
        return {o: float(np.sqrt(np.sum(terms[i]))) for i, o in enumerate(self.outputs)}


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
        lo, hi = self.sg.bounds(self.direction)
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
            lo, hi = self.sg.bounds(self.direction)
            i = STEADY_VARS.index("m0")
            lo[i] = hi[i] = float(ballast_kg)
            prob = {"w_speed": 1.0, "w_ballast": 0.0, "direction": self.direction,
                    "u_target": 0.0}
        else:
            raise InputError(f"mode {mode}: must be min_ballast or best_angle")
        self.prob = prob
        self.lbx, self.ubx = lo / self.scale, hi / self.scale
        self.q = PROBLEM_PARAMS.pack(prob)
        n_lim = len(self.sg.limit_names)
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

    def bound_direction(self, params: list[Parameter], x=None) -> np.ndarray | None:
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
        z = self.sg.guess(m0g, -d * math.radians(35), p)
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
                 dof: str = "3dof", degree: int | None = None):
        from .ocp import PROBLEM_PARAMS, make_optimizer

        self.model = model
        self.opt = optimizer or make_optimizer(model, objective, dof, method, intervals,
                                               degree=degree)
        self.q = self.opt.problem_values() if q is None else np.asarray(q, float)
        self.qvars = PROBLEM_PARAMS
        self.lbx, self.ubx = self.opt.bounds(model.p0, self.q)
        self.lbg, self.ubg = self.opt.lbg, self.opt.ubg
        npar = len(model.params)
        Pb = ca.SX.sym("P", npar + len(PROBLEM_PARAMS))
        lo, hi = self.opt.bounds_function(Pb[:npar], Pb[npar:])
        self._bounds_jac = ca.Function("bounds_jac", [Pb],
                                       [ca.jacobian(lo, Pb), ca.jacobian(hi, Pb)])
        t0 = time.perf_counter()
        self.kkt = KKTSensitivity(self.opt.nlp_dict, self.lbg, self.ubg, solver=self.opt.nlp)
        self.kkt.prepare()  # the mixed derivatives, once per problem
        L = self.opt.layout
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

    def bound_direction(self, params: list[Parameter], x: np.ndarray) -> np.ndarray | None:
        """d(bound)/d(theta) of each variable on the side it sits nearer to (n x k).

        The box limits of the cycle (pitch, moving-mass travel and speed, bladder, pump and
        valve flow, depth band) are the variables' bounds and move with their parameters.
        """
        D = ca.DM(np.column_stack([q.direction for q in params]))
        dl, du = (np.array(ca.mtimes(M, D)) for M in self._bounds_jac(self.p_nominal))
        if not (dl.any() or du.any()):
            return None
        upper = np.abs(x - self.ubx) < np.abs(x - self.lbx)
        return np.where(upper[:, None], du, dl)

    def solve(self, pfull: np.ndarray, warm: bool = False, shift=None) -> dict:
        npar = len(self.model.params)
        res = self.opt.solve(pfull[:npar], pfull[npar:], warm=warm, verify=False)
        if not res.ok:
            return {"ok": False, "status": res.message}
        lbx, ubx = self.opt.bounds(pfull[:npar], pfull[npar:])
        return {"ok": True, "status": "ok", "x": res.w_opt, "lam_g": res.dual["lam_g"],
                "lam_x": res.dual["lam_x"], "f": res.objective_value, "lbx": lbx,
                "ubx": ubx, "result": res}

    def tight_solve(self, pfull: np.ndarray, sol: dict) -> dict:
        """Warm-started IPOPT re-solve at tol 1e-12 from ``sol`` (for the KKT polish)."""
        if not hasattr(self, "_tight"):
            # CycleOptimizer.nlpsol reuses the nominal solver's derivative functions
            self._tight = self.opt.nlpsol("cycle_tight", {
                "ipopt.tol": 1e-12, "ipopt.acceptable_tol": 1e-10, "ipopt.max_iter": 500,
                "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-8,
                "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_mult_bound_push": 1e-9,
                "ipopt.warm_start_slack_bound_push": 1e-9})
        npar = len(self.model.params)
        lbx, ubx = self.opt.bounds(pfull[:npar], pfull[npar:])
        out = self._tight(x0=sol["x"], lam_x0=sol["lam_x"], lam_g0=sol["lam_g"], p=pfull,
                          lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg)
        ok = bool(self._tight.stats()["success"])
        return {"ok": ok, "status": self._tight.stats()["return_status"],
                "x": np.array(out["x"]).ravel(), "lam_g": np.array(out["lam_g"]).ravel(),
                "lam_x": np.array(out["lam_x"]).ravel(), "lbx": lbx, "ubx": ubx}

    def outputs(self, x, pfull):
        y, jx, jp = self._out(x, pfull)
        f, _, gf, gp = (np.array(v).ravel()
                        for v in self.kkt._grad(x, pfull, 1.0, np.zeros(self.kkt.ng)))
        return (np.concatenate([np.array(y).ravel(), f]), np.vstack([np.array(jx), gf[None]]),
                np.vstack([np.array(jp), gp[None]]))

    def x_si_scale(self) -> np.ndarray:
        """SI value per scaled NLP variable."""
        L = self.opt.layout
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

    Where a weakly active constraint gives way on one side only, the derivative of an output
    is one-sided: that ``jacobian`` entry is NaN and ``one_sided`` holds its right and left
    values (``central()`` their mean); every other entry is two-sided.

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
    B = problem.bound_direction(params, pt.x) if params else None
    y, jx, jp = problem.outputs(pt.x, pfull)
    # one-sided derivatives that differ by less than KINK_TOL in elasticity count as equal
    th = np.array([abs(q.nominal) or 1.0 for q in params])
    floor = KINK_TOL * (np.abs(y)[:, None] + 1e-300) / th[None, :]
    try:
        s = problem.kkt.sensitivities(pt, D, B, [q.name for q in params], out_jac=jx,
                                      out_floor=floor, one_sided="report")
    except SensitivityRefused as exc:
        msg = str(exc)
        for i, o in enumerate(problem.output_names):
            msg = msg.replace(f"d output {i} /", f"d {o} /")
        raise InfeasibleError(f"sensitivities refused: {msg}",
                              {"status": "refused", "assumptions": pt.assumptions}) from None
    Jy = jx @ s["dx"] + jp @ D
    one_sided: dict[str, dict[str, dict[str, float]]] = {}
    if "kinked" in s and s["kinked"].any():
        # a weakly active constraint gives way on one side only: no two-sided derivative
        Jr, Jl = jx @ s["dx_right"] + jp @ D, jx @ s["dx_left"] + jp @ D
        for i, j in zip(*np.nonzero(s["kinked"]), strict=True):
            one_sided.setdefault(problem.output_names[i], {})[params[j].name] = {
                "right": float(Jr[i, j]), "left": float(Jl[i, j])}
        Jy = np.where(s["kinked"], np.nan, Jy)
    t2 = time.perf_counter()
    assumptions = dict(pt.assumptions)
    assumptions["kkt_solve_residual"] = s["residual"]
    i_obj = problem.output_names.index("objective")
    env = s["df_envelope"]
    rel = np.abs(env - Jy[i_obj]) / np.maximum(np.abs(env), 1e-12 * max(abs(y[i_obj]), 1e-300))
    assumptions["envelope_check_max_rel_error"] = float(np.nanmax(rel)) if rel.size else 0.0
    units = {"jacobian": "d output / d parameter, each in the unit its name states "
                         "(deg, kn, kg, L ...); names without a unit suffix are SI",
             "parameters": {q.name: q.unit for q in params},
             "outputs": dict(zip(problem.output_names, problem.output_units, strict=True))}
    return SensitivityResult(problem.name, dict(zip(problem.output_names, map(float, y),
                                                    strict=True)),
                             params, Jy, s["dx"] * problem.x_si_scale()[:, None], assumptions,
                             env, {"solve_s": t_solve, "sensitivity_s": t2 - t1}, units,
                             one_sided)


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


def finite_differences(problem, res: SensitivityResult, rel_step: float | None = None,
                       warm_from: dict | None = None, tight: bool = False) -> np.ndarray:
    """Central differences of re-solves: (y(theta + h) - y(theta - h)) / 2h, h = rel |theta|.

    Warm-started from the nominal optimum (the cycle) or from its point (the glide).
    ``tight`` (the cycle): re-solves at IPOPT tol 1e-12 (``tight_solve``, from ``warm_from``)
    instead of the optimizer's 1e-7, which leaves the pump schedule and so the energy loose
    by far more than the derivatives' size; default step 1e-4 then, else 1e-3.
    Raises :class:`~glider_ocp.errors.InfeasibleError` when a re-solve fails.
    """
    tight = tight and hasattr(problem, "tight_solve") and warm_from is not None
    rel_step = (1e-4 if tight else 1e-3) if rel_step is None else rel_step
    pfull = problem.p_nominal
    out = np.zeros_like(res.jacobian)
    x_nom = warm_from["x"] if warm_from else None
    for j, q in enumerate(res.parameters):
        h = rel_step * (abs(q.nominal) if q.nominal else 1.0)
        ys = []
        for sgn in (1, -1):
            p, shift = _perturbed(problem, res.parameters, j, sgn * h, pfull)
            if tight:
                s = problem.tight_solve(p, warm_from)
            else:
                if not isinstance(problem, GlideProblem) and warm_from is not None:
                    problem.opt.last_solution = {k: warm_from[k] for k in ("x", "lam_x", "lam_g")}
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
            problem.opt.last_solution = {kk: warm_from[kk] for kk in ("x", "lam_x", "lam_g")}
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
    from .app.commands.optimize import add_optimize_arguments

    parser.add_argument("--problem", choices=("glide", "cycle"), default="glide",
                        help="glide: the steady glide (default); cycle: the cycle OCP")
    parser.add_argument("--ballast-kg", type=float, default=None,
                        help="glide: best angle for this ballast [kg] (else least ballast)")
    parser.add_argument("--direction", choices=("dive", "climb"), default="dive",
                        help="glide with --target-speed-kn (default dive)")
    # the cycle's options, as in optimize (its --problem replaced by ours)
    add_optimize_arguments(parser, with_problem=False)
    parser.add_argument("--params", default=None,
                        help="comma-separated parameter names (default: a standard set)")
    parser.add_argument("--std", default=None,
                        help="parameter standard deviations NAME=VALUE,... (named units)")
    parser.add_argument("--monte-carlo", type=int, default=0, metavar="N",
                        help="with --std: N warm-started re-solves to check the propagation")
    parser.add_argument("--fd-check", action="store_true",
                        help="check every derivative against central differences of re-solves "
                             "(cycle: at IPOPT tol 1e-12)")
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
    from .ocp import DEFAULT_INTERVALS, NO_TIME_BUDGET, RANGE_TIME_BUDGET, make_optimizer

    intervals = DEFAULT_INTERVALS if args.intervals is None else args.intervals
    opt = make_optimizer(model, args.objective, args.model, args.method, intervals,
                         degree=getattr(args, "degree", None))
    tgt = None if args.target_speed_kn is None else args.target_speed_kn * KNOT
    budget = args.time_budget_s  # as optimize: 1 h for range, else practically none
    if budget is None:
        budget = RANGE_TIME_BUDGET if args.objective == "range" else NO_TIME_BUDGET
    q = opt.problem_values(args.depth, args.top_depth, tgt, args.energy_budget_j, budget)
    return CycleProblem(model, opt, q)


def run_sensitivity(args) -> dict:
    """``glider-ocp sensitivity``: sensitivities, elasticities, propagation, checks, files."""
    from .app.files import prepare_out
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
    check = _verify_cycle(problem, sol)
    # as optimize: a cycle that fails the re-simulation check on the default transcription
    # is solved again at the fall-back degree, then on the finer grid, where the user left
    # them free; the sensitivities are taken of the first optimum that passes
    from .ocp import DEFAULT_INTERVALS, refinement_steps

    free_grid = getattr(args, "intervals", None) is None
    base = DEFAULT_INTERVALS if free_grid else args.intervals
    for n, d in refinement_steps(args.method, base, getattr(args, "degree", None), free_grid):
        if not (check and check["status"] == "verification_failed"):
            break
        args.intervals, args.degree = n, d
        problem = build_problem(model, args)
        sol = problem.solve(problem.p_nominal)
        check = _verify_cycle(problem, sol)
    if check and check["status"] != "ok":
        # as optimize: no numbers for a cycle that does not fly as planned
        raise InfeasibleError(sol["result"].message, {"status": check["status"],
                                                      "verification": check})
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
    if res.one_sided:
        out["one_sided"] = res.one_sided
    if check:
        out["verification"] = check
    if args.fd_check:
        J_fd = finite_differences(problem, res, warm_from=sol, tight=True)
        rel = relative_error(res.central(), J_fd, np.array(list(res.outputs.values())),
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


def _verify_cycle(problem, sol: dict) -> dict | None:
    """The CVODES re-simulation check of a cycle optimum (None for a glide or a failed solve):
    status, final position error [m], largest constraint violation and the degree."""
    if not isinstance(problem, CycleProblem) or not sol["ok"]:
        return None
    res = sol["result"]
    npar = len(problem.model.params)
    pfull = problem.p_nominal
    problem.opt.verify(res, pfull[:npar], pfull[npar:])
    return {"status": res.status, "resim_final_error": res.resim_final_error,
            "max_constraint_violation": res.max_constraint_violation,
            "collocation_degree": getattr(problem.opt.method, "degree", None),
            "intervals": problem.opt.method.intervals}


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
    from .app.files import atomic_write, save_figure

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
    from .app.plots import new_axes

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


