"""Transcriptions of the cycle problem into an NLP: the method owns the discretisation.

:class:`MultipleShooting` (one implicit collocation step an interval, its stage equations
solved by Newton's method inside the step; or RK4, ``substeps`` per interval) and
:class:`Collocation` (Gauss-Legendre or Radau points) are laid on a
:class:`~glider_ocp.ocp.grid.CycleGrid`; each turns the problem's dynamics into defects (and
collocation residuals) with a ``map`` over the stages. :class:`NlpLayout` is the order of
the NLP's decision variables, and :func:`stage_derivatives` assembles IPOPT's derivative
functions stage by stage (for the implicit shooting step by the implicit function theorem,
:func:`condensed_derivatives`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import InputError
from ..integrators import lagrange_basis, rk4_step
from .grid import CycleGrid
from .problem import PROBLEM_PARAMS, CycleProblem

#: Longest RK4 substep [s] of the shooting method (the KIOST heave mode is near -3 1/s).
RK4_MAX_STEP = 0.7
#: Gauss-Legendre points per collocation interval (order 2d). Degree 2 (order 4) passes the
#: CVODES re-simulation on every built-in vehicle at 100 and 200 intervals (largest final
#: position error 0.22 m, Seaglider's 1000 m cycle at 100 intervals; 1.5 mm for the KIOST
#: 250 m cycle) in about half the time of degree 3; degree 1 (the implicit midpoint rule)
#: is faster again but misses the check on Seaglider's 1000 m cycle at 100 intervals (11 m).
COLLOCATION_DEGREE = 2
#: Highest collocation degree accepted.
MAX_DEGREE = 6
#: Longest phase [s] of a transcription without a stability limit (collocation, implicit
#: shooting).
UNLIMITED_PHASE = 1e5
#: Integration schemes of :class:`MultipleShooting`.
SHOOTING_SCHEMES = ("legendre", "radau", "rk4")
#: The root-finder of the implicit shooting step's stage equations, and its options: the
#: scaled residual to 1e-12 (a glider's stiff heave/pitch mode is nearly linear, so Newton's
#: method takes 1-4 iterations even on 200 s steps; "fast_newton" costs about two thirds of
#: "newton"'s); a step whose Newton iteration fails shows in the CVODES re-simulation check.
NEWTON_SOLVER = "fast_newton"
NEWTON_OPTIONS = {"abstol": 1e-12, "abstolStep": 1e-14, "max_iter": 50,
                  "error_on_fail": False}


def check_degree(degree) -> int:
    """The collocation degree, or :class:`InputError` naming the allowed range."""
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) \
            or not 1 <= degree <= MAX_DEGREE:
        raise InputError(f"degree {degree}: must be an integer from 1 to {MAX_DEGREE}",
                         field="degree")
    return int(degree)


def _grid(intervals: int | CycleGrid) -> CycleGrid:
    return intervals if isinstance(intervals, CycleGrid) else CycleGrid(intervals)


class StepMemo(ca.Callback):
    """The implicit shooting step over every interval, (X, U, P, X_next) -> (Zh, X_end),
    remembering its last evaluation.

    IPOPT evaluates the constraints, their Jacobian and the Lagrangian's Hessian at the same
    point: the Newton solves (the same in all three) are done once, the last outputs
    returned again for bit-identical inputs. At a new point Newton may also start from the
    last root (``steps``' last input; :meth:`MultipleShooting.step` takes the best start by
    residual, and the root does not depend on it). Derivatives: ``steps``' own, with no
    start given (zeros).
    """

    def __init__(self, name: str, steps: ca.Function):
        ca.Callback.__init__(self)
        self._fun, self._key, self._out = steps, None, None
        n = steps.n_in() - 1
        ins = [ca.MX.sym(steps.name_in(i), steps.sparsity_in(i)) for i in range(n)]
        self._none = ca.DM.zeros(steps.sparsity_in(n))
        self._plain = ca.Function(f"{name}_plain", ins, steps.call([*ins, self._none]))
        self.construct(name, {})

    def get_n_in(self):
        return self._plain.n_in()

    def get_n_out(self):
        return self._plain.n_out()

    def get_sparsity_in(self, i):
        return self._plain.sparsity_in(i)

    def get_sparsity_out(self, i):
        return self._plain.sparsity_out(i)

    def has_forward(self, nfwd):
        return True

    def has_reverse(self, nadj):
        return True

    def get_forward(self, nfwd, name, inames, onames, opts):
        return self._derivative(self._plain.forward(nfwd), name, inames, onames)

    def get_reverse(self, nadj, name, inames, onames, opts):
        return self._derivative(self._plain.reverse(nadj), name, inames, onames)

    @staticmethod
    def _derivative(d: ca.Function, name, inames, onames) -> ca.Function:
        ins = [ca.MX.sym(f"i{i}", d.sparsity_in(i)) for i in range(d.n_in())]
        return ca.Function(name, ins, d.call(ins), inames, onames)

    def eval(self, args):
        key = [np.array(a) for a in args]
        if self._key is None or not all(np.array_equal(a, b)
                                        for a, b in zip(key, self._key, strict=True)):
            start = self._none if self._out is None else self._out[0]
            self._out, self._key = self._fun.call([*args, start]), key
        return self._out


class MultipleShooting:
    """Multiple shooting: the node states and controls are the NLP's only unknowns, each
    interval integrated by ``substeps`` steps of ``scheme``, the intervals mapped.

    ``scheme`` "legendre" (the default) or "radau": one implicit collocation step per
    substep, the Runge-Kutta method of :class:`Collocation` of the same ``degree`` (Gauss
    points, order 2d, A-stable; Radau IIA, order 2d - 1, L-stable). Its stage equations
    (the collocation residuals of :meth:`Collocation.stage`, written once) are solved inside
    the step by Newton's method (CasADi ``rootfinder``; the start: :meth:`step`), once per
    point for IPOPT's three evaluations (:class:`StepMemo`); the derivatives of the step
    are those of the implicit function, J = e_v - e_z G_z^-1 G_v, and the Hessian of the
    condensed Lagrangian (:func:`condensed_derivatives`). Being
    stiffly stable, the step has no step-size limit: one step an interval, the phases
    uncapped. On the same grid and degree it is the collocation NLP with the stage unknowns
    eliminated, so both reach the same optimum.

    ``scheme`` "rk4": explicit RK4 (``substeps`` per interval), stable only for
    h |lambda| < 2.8, so the phases are capped (:meth:`max_phase_duration`).

    Parameters
    ----------
    intervals : int or CycleGrid
        The grid, or its number of intervals (even, >= 10).
    substeps : int
        Steps per interval, >= 1.
    scheme : {"legendre", "radau", "rk4"}
    degree : int
        Collocation points of the implicit step, 1 to :data:`MAX_DEGREE` (unused by RK4).
    """

    name = "shooting"

    def __init__(self, intervals: int | CycleGrid = 200, substeps: int = 1,
                 scheme: str = "legendre", degree: int = COLLOCATION_DEGREE):
        if scheme not in SHOOTING_SCHEMES:
            raise InputError(f"scheme {scheme!r}: must be one of {', '.join(SHOOTING_SCHEMES)}",
                             field="scheme")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) \
                or substeps < 1:
            raise InputError(f"substeps {substeps!r}: must be an integer >= 1",
                             field="substeps")
        self.grid = _grid(intervals)
        self.intervals, self.substeps, self.scheme = (self.grid.intervals, int(substeps),
                                                      scheme)
        self.degree = check_degree(degree)
        #: the collocation method whose step this is (None for RK4)
        self.rk = None if scheme == "rk4" else Collocation(self.grid, self.degree, scheme)
        self._memos: list[StepMemo] = []  # alive as long as the Functions that call them

    def memo_step(self, problem: CycleProblem) -> ca.Function:
        """The step mapped over the intervals, as a :class:`StepMemo`."""
        memo = StepMemo(f"shoot_steps_{len(self._memos)}",
                        self.step(problem).map(self.intervals))
        self._memos.append(memo)
        return memo

    def defects(self, problem: CycleProblem, X, U, Pext):
        """Continuity constraints X_{k+1} - F(X_k, U_k), scaled; no extra variables."""
        if self.rk is None:
            F = rk4_step(problem.f_tau, 1.0, self.substeps).map(self.intervals)
            return X[:, 1:] - F(X[:, :-1], U, Pext), None
        F = self.step(problem).map(self.intervals)
        _, xend = F(X[:, :-1], U, Pext, X[:, 1:], ca.DM.zeros(F.sparsity_in(4)))
        return X[:, 1:] - xend, None

    def extra(self, problem: CycleProblem):
        return 0

    @staticmethod
    def collocated(problem: CycleProblem) -> list[int]:
        """No state has interior unknowns among the NLP's variables."""
        return []

    def hidden_scale(self, problem: CycleProblem) -> np.ndarray:
        """Scales of the step's own unknowns (the collocation states of every substep, SI);
        empty for RK4."""
        if self.rk is None:
            return np.zeros(0)
        col = Collocation.collocated(problem)
        return np.tile(problem.states.scale[col], self.degree * self.substeps)

    def implicit_stage(self, problem: CycleProblem) -> ca.Function:
        """(x_k, zh, u_k, [p; h]) -> (G, x at the interval's end): the stage equations G = 0
        of the ``substeps`` collocation steps (:meth:`Collocation.stage`, each over h /
        substeps, chained), in the scaled unknowns zh and divided by their scales."""
        cst = self.rk.stage(problem)
        zsc = self.hidden_scale(problem)
        nx, nu = len(problem.states), len(problem.controls)
        xk, uk = ca.SX.sym("xk", nx), ca.SX.sym("uk", nu)
        zh, pk = ca.SX.sym("zh", zsc.size), ca.SX.sym("pk", problem.f_tau.size1_in(2))
        m = zsc.size // self.substeps
        sub = ca.vertcat(pk[:-1], pk[-1] / self.substeps)
        x, G = xk, []
        for s in range(self.substeps):
            sl = slice(s * m, (s + 1) * m)
            R, x = cst(x, zh[sl] * zsc[sl], uk, sub)
            G.append(R / zsc[sl])
        return ca.Function("shoot_stage", [xk, zh, uk, pk], [ca.vertcat(*G), x])

    def step(self, problem: CycleProblem) -> ca.Function:
        """(x_k, u_k, [p; h], x_guess, zh_guess) -> (zh, x at the interval's end), SI: the
        implicit step, its stage equations solved by Newton's method (scaled unknowns zh;
        :data:`NEWTON_SOLVER`, :data:`NEWTON_OPTIONS`).

        Newton starts from the best (smallest residual) of the node state held, the
        straight line from x_k to ``x_guess`` (the next node, in multiple shooting: near
        the optimum 3 iterations against 6 held) and ``zh_guess`` (zeros when there is
        none: a poor start never wins). The root, and so the step and its derivatives,
        do not depend on the start."""
        g = self.implicit_stage(problem)
        rf = ca.rootfinder("shoot_newton", NEWTON_SOLVER, g, {**NEWTON_OPTIONS,
                                                                "implicit_input": 1})
        col = Collocation.collocated(problem)
        sx = ca.DM(problem.states.scale[col])
        xk, xg = ca.MX.sym("xk", g.size1_in(0)), ca.MX.sym("xg", g.size1_in(0))
        uk, pk = ca.MX.sym("uk", g.size1_in(2)), ca.MX.sym("pk", g.size1_in(3))
        zg = ca.MX.sym("zg", g.size1_in(1))
        held = ca.repmat(xk[col] / sx, self.degree * self.substeps, 1)
        ts = [(s + t) / self.substeps for s in range(self.substeps) for t in self.rk.tau[1:]]
        line = ca.vertcat(*[(xk[col] + t * (xg[col] - xk[col])) / sx for t in ts])
        z0, r0 = held, ca.norm_inf(g(xk, held, uk, pk)[0])
        for cand in (line, zg):
            r = ca.norm_inf(g(xk, cand, uk, pk)[0])
            z0, r0 = ca.if_else(r < r0, cand, z0), ca.if_else(r < r0, r, r0)
        zh, xend = rf(xk, z0, uk, pk)
        return ca.Function("shoot_step", [xk, uk, pk, xg, zg], [zh, xend],
                           ["x", "u", "p", "x_guess", "zh_guess"], ["zh", "xf"])

    def stage(self, problem: CycleProblem) -> ca.Function:
        """(x_k, [], u_k, [p; h]) -> (no residuals, x at the interval's end), SI: the step,
        in the signature of :meth:`Collocation.stage`."""
        nx, nu = len(problem.states), len(problem.controls)
        npe = problem.f_tau.size1_in(2)
        if self.rk is None:
            F = rk4_step(problem.f_tau, 1.0, self.substeps)
            xk, uk = ca.SX.sym("xk", nx), ca.SX.sym("uk", nu)
            zk, pk = ca.SX.sym("zk", 0), ca.SX.sym("pk", npe)
            return ca.Function("rk4_stage", [xk, zk, uk, pk], [ca.SX(0, 1), F(xk, uk, pk)])
        F = self.step(problem)
        xk, uk = ca.MX.sym("xk", nx), ca.MX.sym("uk", nu)
        zk, pk = ca.MX.sym("zk", 0), ca.MX.sym("pk", npe)
        xf = F(xk, uk, pk, xk, ca.DM.zeros(F.sparsity_in(4)))[1]
        return ca.Function("shoot_stage", [xk, zk, uk, pk], [ca.MX(0, 1), xf])

    def max_phase_duration(self) -> float:
        """Longest phase [s]: none for the implicit step (:data:`UNLIMITED_PHASE`); explicit
        RK4 is stable for h |lambda| < 2.8, so its phases are capped to keep the longest
        substep below :data:`RK4_MAX_STEP` (an active cap shows in the result)."""
        if self.rk is not None:
            return UNLIMITED_PHASE
        return self.substeps * RK4_MAX_STEP / self.grid.longest_fraction()


def condensed_derivatives(e: ca.SX, G: ca.SX, v: ca.SX, z: ca.SX, lam: ca.SX,
                          args: list[ca.SX]) -> tuple[ca.Function, ca.Function]:
    """Jacobian and Lagrangian Hessian of e(v, z(v)), z(v) the implicit function G(v, z) = 0.

    With S = dz/dv = -G_z^-1 G_v (the implicit function theorem): J = e_v + e_z S. With the
    adjoint mu = -G_z^-T e_z^T lam and Lambda = lam^T e + mu^T G (mu held),
    H = [I; S]^T grad^2_(v,z) Lambda [I; S], the Hessian of lam^T e(v, z(v)) (the reduced
    Hessian of the stage's equality-constrained Lagrangian).

    The partial derivatives are SX (``args`` the inputs e and G depend on, v among them);
    the solves with G_z and the products are numeric (MX, dense: a fraction of the
    operations of a symbolic solve). Returns ``jac(*args, z) -> J`` (dense) and
    ``hess(*args, z, lam) ->`` the nonzeros of triu(H) (dense upper triangle).
    """
    nv, nz = v.numel(), z.numel()
    vz = ca.vertcat(v, z)
    mu = ca.SX.sym("mu", G.numel())
    parts = ca.Function("ift_parts", [*args, z], [ca.densify(ca.jacobian(G, z)),
                                                  ca.densify(ca.jacobian(G, v)),
                                                  ca.densify(ca.jacobian(e, z)),
                                                  ca.densify(ca.jacobian(e, v))])
    hlag = ca.Function("ift_hlag", [*args, z, lam, mu],
                       [ca.densify(ca.hessian(ca.dot(lam, e) + ca.dot(mu, G), vz)[0])])
    am = [ca.MX.sym(f"a{i}", a.sparsity()) for i, a in enumerate(args)]
    zm, lm = ca.MX.sym("z", nz), ca.MX.sym("lam", e.numel())
    Gz, Gv, ez, ev = parts(*am, zm)
    S = -ca.solve(Gz, Gv)
    J = ev + ca.mtimes(ez, S)
    jac = ca.Function("ift_jac", [*am, zm], [J])
    mum = -ca.solve(Gz.T, ca.mtimes(ez.T, lm))
    Tm = ca.vertcat(ca.DM.eye(nv), S)
    H = ca.mtimes([Tm.T, hlag(*am, zm, lm, mum), Tm])
    up = ca.Sparsity.upper(nv)
    hess = ca.Function("ift_hess", [*am, zm, lm], [ca.project(H, up).nz[:]])
    return jac, hess


class Collocation:
    """Direct collocation of a given degree, the stages mapped.

    ``scheme`` "legendre" (Gauss points, order 2d, the default) or "radau" (Radau IIA,
    order 2d - 1, L-stable: it damps modes far faster than an interval, such as the 6-DOF
    roll mode, which Gauss points carry undamped with |R(-inf)| = 1).

    States no rate depends on (the horizontal position, the energy; y in 6-DOF) get no
    collocation unknowns: the collocation method (a Runge-Kutta method with weights b)
    integrates them as quadratures, x_{k+1} = x_k + h sum_j b_j f(tau_j), exactly. On the
    3-DOF cycle this leaves 7 of the 9 states to collocate. (The moving mass and the bladder,
    linear in tau with the piecewise-constant rates, could go too; but their node equations
    then make the bladder bounds, the flow bounds and the defects dependent wherever the
    bladder rests at a limit, and the sensitivities of such cycles are refused.)

    Parameters
    ----------
    intervals : int or CycleGrid
        The grid, or its number of intervals (even, >= 10).
    degree : int
        Collocation points per interval, 1 to :data:`MAX_DEGREE`.
    scheme : {"legendre", "radau"}
    """

    name = "collocation"

    def __init__(self, intervals: int | CycleGrid = 200, degree: int = COLLOCATION_DEGREE,
                 scheme: str = "legendre"):
        self.grid = _grid(intervals)
        self.intervals, self.degree, self.scheme = (self.grid.intervals, check_degree(degree),
                                                    scheme)
        tau = [0.0, *ca.collocation_points(self.degree, scheme)]
        self.tau = np.array(tau)
        self.C, self.D = lagrange_basis(tau)
        # the Runge-Kutta weights of the scheme: M z = h f - c0 x_k, z = x_k + h M^-1 f
        M = self.C[1:, 1:].T
        self.b = np.linalg.solve(M.T, self.D[1:])

    @staticmethod
    def collocated(problem: CycleProblem) -> list[int]:
        """Indices of the states that get collocation unknowns (see the class doc)."""
        dep = np.array(ca.DM(problem.f_tau.sparsity_jac(0, 0), 1)) != 0
        return [i for i in range(dep.shape[0]) if dep[:, i].any()]

    def extra(self, problem: CycleProblem) -> int:
        return len(self.collocated(problem)) * self.degree

    def stage(self, problem: CycleProblem) -> ca.Function:
        """(x_k, z_k, u_k, [p; h]) -> (collocation residuals, x at the interval's end), SI."""
        nx, d = len(problem.states), self.degree
        col = self.collocated(problem)
        nc = len(col)
        xk, uk = ca.SX.sym("xk", nx), ca.SX.sym("uk", len(problem.controls))
        zk, pk = ca.SX.sym("zk", nc * d), ca.SX.sym("pk", problem.f_tau.size1_in(2))
        pts, rates = [xk], []
        for j in range(1, d + 1):
            xj = [xk[i] for i in range(nx)]  # the quadrature states' values are never read
            for n, i in enumerate(col):
                xj[i] = zk[(j - 1) * nc + n]
            pts.append(ca.vertcat(*xj))
            rates.append(problem.f_tau(pts[j], uk, pk))
        res = []
        for j in range(1, d + 1):
            xp = sum(self.C[r, j] * pts[r][col] for r in range(d + 1))
            res.append(xp - rates[j - 1][col])
        xend = xk + sum(self.b[j] * rates[j] for j in range(d))
        xcol = sum(self.D[r] * pts[r][col] for r in range(d + 1))
        xend = ca.vertcat(*[xcol[col.index(i)] if i in col else xend[i] for i in range(nx)])
        return ca.Function("coll_stage", [xk, zk, uk, pk], [ca.vertcat(*res), xend])

    def defects(self, problem: CycleProblem, X, U, Pext, Z=None):
        R, Xend = self.stage(problem).map(self.intervals)(X[:, :-1], Z, U, Pext)
        return X[:, 1:] - Xend, R

    def max_phase_duration(self) -> float:
        """Longest phase [s]: collocation has no stability limit (:data:`UNLIMITED_PHASE`)."""
        return UNLIMITED_PHASE


#: Scales of the sizing variables (capacity [m^3], its companion fixed at zero).
SIZING_SCALE = np.array([1e-3, 1e-5])


@dataclass(frozen=True)
class NlpLayout:
    """The order of the NLP's scaled decision variables: the states X (nx x (N + 1), node by
    node), the controls U (nu x N), the collocation unknowns Z (nz x N), the phase durations
    T (2, per 1000 s) and, in sizing, the capacity variables K (2).

    ``layout["N"]`` etc. read a field by name (as the dict this class replaces).
    """

    #: Intervals, and those of the dive.
    N: int
    n1: int
    #: States, controls and collocation unknowns per interval.
    nx: int
    nu: int
    nz: int
    #: Is the capacity a variable (the sizing objective)?
    sizing: bool

    def __getitem__(self, name: str):
        return getattr(self, name)

    @property
    def size(self) -> int:
        """Number of decision variables."""
        return (self.nx * (self.N + 1) + self.nu * self.N + self.nz * self.N + 2
                + (2 if self.sizing else 0))

    def pack(self, problem: CycleProblem, method: MultipleShooting | Collocation, X, U, T,
             K=None, Z=None) -> np.ndarray:
        """The scaled variable vector of states X and controls U (SI), phase durations T
        [s], sizing variables K ([m^3, m^3/s]) and collocation unknowns Z (scaled; default:
        the node states held over each interval)."""
        Xs = X / problem.states.scale[:, None]
        Us = U / problem.controls.scale[:, None]
        parts = [Xs.T.ravel(), Us.T.ravel()]
        if self.nz:
            if Z is None:
                Z = np.tile(Xs[method.collocated(problem), :-1], (method.degree, 1))
            parts.append(Z.T.ravel())
        parts.append(np.asarray(T) / 1000.0)
        if self.sizing:
            parts.append(np.asarray(K) / SIZING_SCALE)
        out = np.concatenate(parts)
        assert out.size == self.size, (out.size, self.size, self.N)
        return out

    def unpack(self, problem: CycleProblem, w: np.ndarray):
        """(X, U, T, K) of a scaled variable vector: SI states and controls, T [s], K (None
        but in sizing)."""
        N, nx, nu, nz = self.N, self.nx, self.nu, self.nz
        i = 0
        Xs = w[i:i + nx * (N + 1)].reshape((N + 1, nx)).T
        i += nx * (N + 1)
        Us = w[i:i + nu * N].reshape((N, nu)).T
        i += nu * N
        i += nz * N
        T = 1000.0 * w[i:i + 2]
        i += 2
        K = w[i:i + 2] * SIZING_SCALE if self.sizing else None
        X = Xs * problem.states.scale[:, None]
        U = Us * problem.controls.scale[:, None]
        return X, U, T, K


def stage_derivatives(problem: CycleProblem, method: MultipleShooting | Collocation,
                      layout: NlpLayout, nlp_function: ca.Function, hnode: ca.Function,
                      rest: ca.Function, n_mapped: int) -> dict[str, ca.Function]:
    """IPOPT's derivative functions of the NLP, assembled stage by stage.

    The Lagrangian is a sum over intervals (collocation residuals and defects, or the
    shooting steps: RK4 substeps differentiated in SX, the implicit step by
    :func:`condensed_derivatives` at its Newton root) and nodes
    (path rows) of small functions of their own variables, plus a few global terms
    (objective, boundary and budget rows). Each small function is differentiated once
    in SX and mapped; its Jacobian and Hessian entries are scattered to their global
    places (Hessian entries that several stages share, such as the phase durations',
    summed). This gives the same matrices as AD of the whole expanded NLP (a test
    checks it) and builds in a fraction of its time.
    """
    pr, meth, L = problem, method, layout
    N, n1, nx, nu, nz = L["N"], L["n1"], L["nx"], L["nu"], L["nz"]
    F = nlp_function
    nw, ng, npar = F.size1_in(0), F.size_out(1)[0], len(pr.params)
    sx, su = pr.states.scale, pr.controls.scale
    zsc = np.tile(sx[meth.collocated(pr)], getattr(meth, "degree", 0))
    offU, offZ = nx * (N + 1), nx * (N + 1) + nu * N
    offT = offZ + nz * N
    # one interval in scaled variables: e = [residuals / z scale; -x_end / x scale]
    xs, zs, us = ca.SX.sym("xs", nx), ca.SX.sym("zs", nz), ca.SX.sym("us", nu)
    ts, frac, P = ca.SX.sym("ts"), ca.SX.sym("frac"), ca.SX.sym("P", npar)
    pk = ca.vertcat(P, 1000 * ts * frac)
    v = ca.vertcat(xs, zs, us, ts)
    if getattr(meth, "rk", None) is not None:
        # implicit shooting: the step's stage unknowns zh solved by its Newton iteration
        # (MX), the derivatives of the implicit function from SX at (v, zh)
        zh = ca.SX.sym("zh", meth.hidden_scale(pr).size)
        G, xend = meth.implicit_stage(pr)(xs * sx, zh, us * su, pk)
        e = -xend / sx
        lam = ca.SX.sym("lam", e.numel())
        jz, hz = condensed_derivatives(e, G, v, zh, lam, [xs, zs, us, ts, frac, P])
        sp_j, sp_h = ca.Sparsity.dense(nx, v.numel()), ca.Sparsity.upper(v.numel())
        stage_j, stage_h = jz.map(N), hz.map(N)
        steps = meth.memo_step(pr)
    else:
        R, xend = meth.stage(pr)(xs * sx, zs * zsc, us * su, pk)
        e = ca.vertcat(R / zsc, -xend / sx) if nz else -xend / sx
        lam = ca.SX.sym("lam", e.numel())
        He = ca.triu(ca.hessian(ca.dot(lam, e), v)[0])
        Je = ca.jacobian(e, v)
        stage_j = ca.Function("stage_j", [xs, zs, us, ts, frac, P], [Je.nz[:]]).map(N)
        stage_h = ca.Function("stage_h", [xs, zs, us, ts, frac, P, lam], [He.nz[:]]).map(N)
        sp_j, sp_h = Je.sparsity(), He.sparsity()
        steps = None
    # one node's path rows; in sizing the capacity variable enters them
    sizing = L["sizing"]
    kk = ca.SX.sym("kk", 1 if sizing else 0)
    Q = ca.SX.sym("Q", len(PROBLEM_PARAMS))
    cap = pr.capacity(P, kk[0] if sizing else None)
    h = hnode(xs * sx, us * su, P, cap, Q)
    vn = ca.vertcat(xs, us, kk)
    mu = ca.SX.sym("mu", h.numel())
    Hh = ca.triu(ca.hessian(ca.dot(mu, h), vn)[0])
    Jh = ca.jacobian(h, vn)
    ks = [kk] if sizing else []  # no empty input: its broadcast breaks generated C
    node_j = ca.Function("node_j", [xs, us, P, Q, *ks], [Jh.nz[:]]).map(N + 1)
    node_h = ca.Function("node_h", [xs, us, P, Q, mu, *ks], [Hh.nz[:]]).map(N + 1)
    node_g = ca.Function("node_g", [xs, us, P, Q, *ks], [h]).map(N + 1)
    nh = h.numel()
    # the global rest: objective, boundary and budget rows (few variables each)
    ws, ps = ca.SX.sym("w", nw), ca.SX.sym("p", F.size1_in(1))
    lf_s, lr_s = ca.SX.sym("lam_f"), ca.SX.sym("lam_r", ng - n_mapped)
    f_s, g_rest = rest(ws, ps)
    H_rest = ca.triu(ca.hessian(lf_s * f_s + ca.dot(lr_s, g_rest), ws)[0])
    J_rest = ca.jacobian(g_rest, ws)
    rest_j = ca.Function("rest_j", [ws, ps], [J_rest.nz[:]])
    rest_h = ca.Function("rest_h", [ws, ps, lf_s, lr_s], [H_rest.nz[:]])
    grad_f = ca.Function("nlp_grad_f", [ws, ps], [f_s, ca.gradient(f_s, ws)], ["x", "p"],
                         ["f", "grad_f_x"])
    # global indices of each stage's and node's local variables and rows
    k = np.arange(N)
    col_v = np.vstack([k * nx + i for i in range(nx)] + [offZ + k * nz + i for i in range(nz)]
                      + [offU + k * nu + i for i in range(nu)] + [offT + (k >= n1)])
    row_e = np.vstack([nx * N + k * nz + i for i in range(nz)]
                      + [k * nx + i for i in range(nx)])
    kn = np.arange(N + 1)
    col_n = np.vstack([kn * nx + i for i in range(nx)]
                      + [offU + np.minimum(kn, N - 1) * nu + i for i in range(nu)]
                      + ([np.full(N + 1, offT + 2)] if sizing else []))
    row_n = np.vstack([nx * N + nz * N + kn * nh + i for i in range(nh)])

    def scatter(sp_local: ca.Sparsity, rows, cols):
        r, c = (np.array(a, dtype=int) for a in sp_local.get_triplet())
        return rows[r, :].T.ravel(), cols[c, :].T.ravel()

    def assemble(rr, cc, shape, vals: ca.MX) -> ca.MX:
        # column-major nonzeros of the (row, col) pattern, duplicates summed
        keys, inv = np.unique(cc * shape[0] + rr, return_inverse=True)
        S = ca.DM.triplet(inv.tolist(), list(range(inv.size)), ca.DM.ones(inv.size),
                          keys.size, inv.size)
        sp = ca.Sparsity.triplet(shape[0], shape[1], (keys % shape[0]).tolist(),
                                 (keys // shape[0]).tolist())
        return ca.MX(sp, ca.mtimes(S, vals))

    # symbolic evaluation on the NLP's variables
    w, pq = ca.MX.sym("x", nw), ca.MX.sym("p", F.size1_in(1))
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", ng)
    Xs = ca.reshape(w[:offU], nx, N + 1)
    Us = ca.reshape(w[offU:offZ], nu, N)
    Zs = ca.reshape(w[offZ:offT], nz, N)
    Tk = ca.horzcat(ca.repmat(w[offT], 1, n1), ca.repmat(w[offT + 1], 1, N - n1))
    fr = ca.DM(meth.grid.fractions()).T
    Pv, Qv = pq[:npar], pq[npar:]
    lam_e = ca.vertcat(ca.reshape(lam_g[nx * N:nx * N + nz * N], nz, N),
                       ca.reshape(lam_g[:nx * N], nx, N))
    Kk = [w[offT + 2]] if sizing else []
    mu_v = ca.reshape(lam_g[nx * N + nz * N:n_mapped], nh, N + 1)
    Ul = ca.horzcat(Us, Us[:, -1])
    if steps is not None:
        # the implicit step: its stage unknowns once for all three functions (StepMemo),
        # the constraints from its end states
        dts = 1000 * Tk * fr
        Zh, Xend = steps(Xs[:, :N] * sx, Us * su,
                         ca.vertcat(ca.repmat(Pv, 1, N), dts), Xs[:, 1:] * sx)
        Jst = stage_j(Xs[:, :N], Zs, Us, Tk, fr, Pv, Zh)
        Hst = stage_h(Xs[:, :N], Zs, Us, Tk, fr, Pv, Zh, lam_e)
        defects = Xs[:, 1:] - Xend / sx
        g_jac = ca.vertcat(ca.vec(defects), ca.vec(node_g(Xs, Ul, Pv, Qv, *Kk)),
                           rest(w, pq)[1])
    else:
        Jst, Hst = (stage_j(Xs[:, :N], Zs, Us, Tk, fr, Pv),
                    stage_h(Xs[:, :N], Zs, Us, Tk, fr, Pv, lam_e))
        g_jac = F(w, pq)[1]
    Jnd, Hnd = node_j(Xs, Ul, Pv, Qv, *Kk), node_h(Xs, Ul, Pv, Qv, mu_v, *Kk)
    Jrs, Hrs = rest_j(w, pq), rest_h(w, pq, lam_f, lam_g[n_mapped:])
    # Jacobian: stage blocks, the defects' identity in x_{k+1}, path blocks, the rest
    r1, c1 = scatter(sp_j, row_e, col_v)
    r3, c3 = scatter(Jh.sparsity(), row_n, col_n)
    r4, c4 = (np.array(a, dtype=int) for a in J_rest.sparsity().get_triplet())
    jac = assemble(np.concatenate([r1, np.arange(nx * N), r3, r4 + n_mapped]),
                   np.concatenate([c1, nx + np.arange(nx * N), c3, c4]), (ng, nw),
                   ca.vertcat(ca.vec(Jst), ca.DM.ones(nx * N), ca.vec(Jnd), Jrs))
    # Hessian (upper triangle): entries shared by several blocks are summed
    r1, c1 = scatter(sp_h, col_v, col_v)
    r3, c3 = scatter(Hh.sparsity(), col_n, col_n)
    r4, c4 = (np.array(a, dtype=int) for a in H_rest.sparsity().get_triplet())
    rr, cc = np.concatenate([r1, r3, r4]), np.concatenate([c1, c3, c4])
    hess = assemble(np.minimum(rr, cc), np.maximum(rr, cc), (nw, nw),
                    ca.vertcat(ca.vec(Hst), ca.vec(Hnd), Hrs))
    out = {} if steps is None else {
        # the solver's f and g (through StepMemo): the same values as nlp_function's
        "nlp": ca.Function("cycle_nlp_eval", [w, pq], [rest(w, pq)[0], g_jac], ["x", "p"],
                           ["f", "g"])}
    return out | {
        "grad_f": grad_f,
        "jac_g": ca.Function("nlp_jac_g", [w, pq], [g_jac, jac], ["x", "p"],
                             ["g", "jac_g_x"]),
        "hess_lag": ca.Function("nlp_hess_l", [w, pq, lam_f, lam_g], [hess],
                                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    }
