"""The solver of a cycle problem: IPOPT on a transcribed :class:`~.problem.CycleProblem`,
built once.

:class:`CycleOptimizer` assembles the NLP from the problem (dynamics, path rows, boundary
conditions, objective and its constraints) and the method's transcription on its grid, and
solves it for vehicle and problem parameters passed at solve time: cold (from a guess, with a
fall-back), from a given cycle, or warm from the last optimum. The IPOPT options come from the
presets of :mod:`glider_ocp.solvers`.
"""

from __future__ import annotations

import time
from functools import cached_property

import casadi as ca
import numpy as np

from .. import energy
from ..actuators import ballast_range
from ..errors import InputError
from ..solvers import (
    COLD,
    FALLBACK,
    OCP_BASE,
    SHOOTING_COLD,
    WARM,
    IpoptSettings,
    shared_nlpsol,
    solve_with_fallback,
)
from ..variables import VarSet
from .grid import CycleGrid
from .guesses import GUESSES, simulation_guess, steady_guess
from .problem import NO_TIME_BUDGET, OCP_CONTROLS, PROBLEM_PARAMS, CycleProblem
from .result import CycleResult
from .transcription import Collocation, MultipleShooting, NlpLayout, stage_derivatives
from .verify import CycleVerifier

#: Shortest phase the NLP allows [s] (the longest is the method's).
MIN_PHASE = 10.0


class CycleOptimizer:
    """IPOPT on a transcribed cycle problem, built once.

    Parameters
    ----------
    problem : CycleProblem
    method : MultipleShooting or Collocation
    ipopt_options : dict or IpoptSettings, optional
        A dict: raw IPOPT/CasADi options laid over every preset this optimizer uses
        (:data:`~glider_ocp.solvers.COLD`, :data:`~glider_ocp.solvers.FALLBACK`,
        :data:`~glider_ocp.solvers.WARM`); fixing ``"ipopt.mu_strategy"`` drops the
        fall-back. An :class:`~glider_ocp.solvers.IpoptSettings`: the cold solve's settings
        instead of :data:`~glider_ocp.solvers.COLD` (the fall-back dropped when it is
        already monotone).
    """

    def __init__(self, problem: CycleProblem, method: MultipleShooting | Collocation,
                 ipopt_options: dict | IpoptSettings | None = None):
        self.problem = problem
        self.method = method
        if isinstance(ipopt_options, IpoptSettings):
            self._cold_options = ipopt_options.options()
            self._fallback_options = (None if ipopt_options.mu_strategy == "monotone"
                                      else FALLBACK.options())
            self._warm_options = WARM.options()
        else:
            raw = dict(ipopt_options or {})
            # implicit shooting starts monotone and falls back to the adaptive update
            # (solvers.SHOOTING_COLD); collocation and RK4 the other way round
            implicit = getattr(method, "rk", None) is not None
            cold, fallback = (SHOOTING_COLD, COLD) if implicit else (COLD, FALLBACK)
            self._cold_options = cold.options(**raw)
            # the fall-back changes nothing when the user fixed the barrier update
            self._fallback_options = (None if "ipopt.mu_strategy" in raw
                                      else fallback.options(**raw))
            self._warm_options = WARM.options(**raw)
        self.last_solution: dict | None = None
        t0 = time.perf_counter()
        self._build()
        self.build_time = time.perf_counter() - t0

    @property
    def solver_options(self) -> dict[str, dict | None]:
        """The option dicts of the ``cold``, ``fallback`` (None: no fall-back) and ``warm``
        solvers (copies)."""
        return {"cold": dict(self._cold_options),
                "fallback": None if self._fallback_options is None
                else dict(self._fallback_options),
                "warm": dict(self._warm_options)}

    @property
    def grid(self) -> CycleGrid:
        """The method's grid."""
        return self.method.grid

    # -- NLP ---------------------------------------------------------------------------------
    def _build(self) -> None:
        pr, meth = self.problem, self.method
        N, n1 = self.grid.intervals, self.grid.n1
        nx, nu, npar = len(pr.states), len(pr.controls), len(pr.params)
        sx, su = pr.states.scale, pr.controls.scale
        sizing = pr.sizing
        # decision variables (scaled): X, U, [Z], T1, T2 (phase durations), [C, Q]
        Xs = ca.MX.sym("X", nx, N + 1)
        Us = ca.MX.sym("U", nu, N)
        nz = meth.extra(pr)
        Zs = ca.MX.sym("Z", nz, N) if nz else None
        Ts = ca.MX.sym("T", 2)
        Ks = ca.MX.sym("K", 2) if sizing else None
        P = ca.MX.sym("p", npar)
        Q = ca.MX.sym("q", len(PROBLEM_PARAMS))
        X = Xs * ca.DM(sx)
        U = Us * ca.DM(su)
        T1, T2 = 1000.0 * Ts[0], 1000.0 * Ts[1]
        f1, f2 = self.grid.phase_fractions()
        dt = ca.horzcat(T1 * ca.DM(f1).T, T2 * ca.DM(f2).T)
        Pext = ca.vertcat(ca.repmat(P, 1, N), dt)
        # the method's defects (and collocation residuals)
        if Zs is not None:
            zsc = np.tile(sx[meth.collocated(pr)], meth.degree)
            Zsc = Zs * ca.DM(zsc)
            gaps, R = meth.defects(pr, X, U, Pext, Zsc)
        else:
            gaps, R = meth.defects(pr, X, U, Pext)
        g_list = [ca.vec(gaps / ca.DM(sx))]
        if R is not None:
            g_list.append(ca.vec(R / ca.DM(zsc)))
        n_eq = sum(gi.shape[0] for gi in g_list)
        # the problem's path constraints at every node (the last node with the last control)
        xs, x = pr.states.sym("x")
        us, u = pr.controls.sym("u")
        ps, p = pr.params.sym("p")
        qs, prob = PROBLEM_PARAMS.sym("q")
        cap_s = ca.SX.sym("cap", 2)  # [capacity C, pump flow cap]
        # the box limits are bounds of the node variables (bounds(p, q)); the rows left are
        # the coupled limits, and in sizing the bladder volume, whose capacity is a variable
        rows = pr.path_rows()
        full = pr.path(x, u, p, (-0.5 * cap_s[0], 0.5 * cap_s[0]), cap_s[1], prob)
        h = ca.vertcat(*[full[i] for i in rows])
        hnode = ca.Function("path", [xs, us, ps, cap_s, qs], [h])
        hf = hnode.map(N + 1)
        cap = pr.capacity(P, Ks[0] if sizing else None)
        Ulast = ca.horzcat(U, U[:, -1])
        H = hf(X, Ulast, ca.repmat(P, 1, N + 1), ca.repmat(cap, 1, N + 1),
               ca.repmat(Q, 1, N + 1))
        g_list.append(ca.vec(H))
        n_path = H.numel()
        # the problem's boundary conditions
        bnd = pr.boundary(X, Q, n1)
        g_list.append(ca.vertcat(*bnd))
        n_eq += len(bnd)
        n_bnd = len(bnd)
        # the problem's objective and its constraints (the time budget among them)
        J = pr.cost(X, Us, (T1, T2), Ks, P, Q)
        extra_g, extra_lo, extra_hi = pr.constraints(X, (T1, T2), dt, Q, P)
        parts = [ca.vec(Xs), ca.vec(Us)] + ([ca.vec(Zs)] if Zs is not None else []) + [Ts]
        if sizing:
            parts.append(Ks)
        w = ca.vertcat(*parts)
        g = ca.vertcat(*g_list, *[ca.vec(e) for e in extra_g])
        # bounds in the order of g: defects (and collocation residuals), path, boundary, extra
        self.lbg = np.concatenate([np.zeros(n_eq - n_bnd), np.zeros(n_path),
                                    np.zeros(n_bnd), np.asarray(extra_lo, float)])
        self.ubg = np.concatenate([np.zeros(n_eq - n_bnd), np.full(n_path, np.inf),
                                    np.zeros(n_bnd), np.asarray(extra_hi, float)])
        #: the order of the decision variables (``layout["N"]`` etc. also work)
        self.layout = NlpLayout(N=N, n1=n1, nx=nx, nu=nu, nz=nz, sizing=sizing)
        #: (lbx, ubx) = bounds_function(p, q): the scaled variables' bounds, symbolic in p, q
        self.bounds_function = self._bounds_function(ps, qs, sizing)
        pq = ca.vertcat(P, Q)
        self._derivatives: dict[str, ca.Function] = {}
        # f and g as one MX function of mapped SX stages: cheap to build and to hand to
        # nlpsol (an expanded SX copy of the whole NLP costs about 1 s per solver built)
        self.nlp_function = ca.Function("cycle_nlp", [w, pq], [J, g], ["x", "p"], ["f", "g"])
        # the derivatives are assembled from the stages' (stage_derivatives): for
        # collocation, for the RK4 substeps of shooting, whose MX Hessian over the whole
        # NLP costs about 2 s per evaluation at 40 intervals, and for the implicit shooting
        # step (the implicit function theorem at its Newton root)
        n_mapped = n_eq - n_bnd + n_path
        rest = ca.Function("cycle_rest", [w, pq], [J, g[n_mapped:]]).expand()
        self._derivatives = stage_derivatives(pr, meth, self.layout, self.nlp_function, hnode,
                                              rest, n_mapped)
        #: the cold solver
        self.nlp = self.nlpsol("cycle", self._cold_options)

    @property
    def derivatives(self) -> dict[str, ca.Function]:
        """IPOPT's derivative functions of the NLP (``grad_f``, ``jac_g``, ``hess_lag``),
        assembled stage by stage and shared by every solver of this optimizer; for implicit
        shooting also ``nlp``, the solvers' f and g (the values of :attr:`nlp_function`,
        each Newton solve done once per point)."""
        return dict(self._derivatives)

    @cached_property
    def nlp_dict(self) -> dict[str, ca.SX | ca.MX]:
        """The NLP as expressions: x (scaled decision variables), p = [vehicle; problem], f, g
        (SX for collocation, MX for shooting); built on first use (sensitivities, C export)."""
        F = self.nlp_function
        Sym = ca.MX
        if isinstance(self.method, Collocation):
            F, Sym = F.expand(), ca.SX
        x, p = Sym.sym("w", F.size1_in(0)), Sym.sym("p", F.size1_in(1))
        f, g = F(x, p)
        return {"x": x, "p": p, "f": f, "g": g}

    def nlpsol(self, name: str, options: dict | IpoptSettings | None = None,
               plugin: str = "ipopt") -> ca.Function:
        """An ``nlpsol`` on the NLP (f and g as one MX function of the mapped stages) with
        :data:`~glider_ocp.solvers.OCP_BASE`'s options updated by ``options`` (a dict of raw
        options, or an :class:`~glider_ocp.solvers.IpoptSettings` whose options are taken
        whole).

        The derivative functions (gradient, constraint Jacobian, Lagrangian Hessian) are
        generated once, by the first solver, and reused by every later one (a warm-start, a
        tight-tolerance or a code-generation solver), so that those cost milliseconds to
        build and take the same numbers as the first.
        """
        if isinstance(options, IpoptSettings):
            opts = options.options()
        elif plugin == "ipopt":
            opts = OCP_BASE.options(**(options or {}))
        else:
            opts = dict(options or {})
        # f and g: implicit shooting's through its memo of the Newton solves (the same
        # values as nlp_function's), else nlp_function
        if "nlp" in self._derivatives:
            shared = {k: f for k, f in self._derivatives.items() if k != "nlp"}
            return shared_nlpsol(name, self._derivatives["nlp"], opts, shared, plugin)
        return shared_nlpsol(name, self.nlp_function, opts, self._derivatives, plugin)

    @cached_property
    def _fallback_solver(self) -> ca.Function | None:
        """The cold solve's fall-back (None when it would change nothing)."""
        if self._fallback_options is None:
            return None
        return self.nlpsol("cycle_fallback", self._fallback_options)

    @cached_property
    def _warm_solver(self) -> ca.Function:
        # from a neighbouring optimum the adaptive barrier update needs a third of the
        # iterations of the monotone one (4 against 12 on the default cycle at degree 3,
        # K_D0 + 1 %); MUMPS's diagonal scaling pays: 0.15 s against 0.2-0.5 s unscaled at
        # 100 intervals (3-DOF), similar at 200 and in 6-DOF (solvers.WARM)
        return self.nlpsol("cycle_warm", self._warm_options)

    # -- bounds and parameters ---------------------------------------------------------------
    def _bounds_function(self, ps: ca.SX, qs: ca.SX, sizing: bool) -> ca.Function:
        """(lbx, ubx) of the scaled decision variables as a function of (p, q).

        The variables' own bounds intersected, at the nodes, with the box limits of
        :meth:`CycleProblem.box` (all but the bladder volume in sizing, where the capacity
        is a variable and the volume a constraint row), the vehicle's least pitch on the
        straight legs (:meth:`CycleProblem.min_pitch_nodes`); the phase durations between
        :data:`MIN_PHASE` and the method's longest phase.
        """
        pr, L = self.problem, self.layout
        N, nz = L.N, L.nz
        p, prob = pr.params.split(ps), PROBLEM_PARAMS.split(qs)
        box = pr.box(p, ballast_range(p), p.pump_flow, prob)
        if sizing:
            del box["dV"]

        def node(vs: VarSet):
            lo, hi = [], []
            for v in vs:
                b_lo, b_hi = box.get(v.name, (-np.inf, np.inf))
                lo.append(ca.fmax(v.lower, b_lo) / v.scale)
                hi.append(ca.fmin(v.upper, b_hi) / v.scale)
            return ca.vertcat(*lo), ca.vertcat(*hi)

        lx, ux = node(pr.states)
        lu, uu = node(pr.controls)
        # phase durations, scaled by 1000 s
        t_max = self.method.max_phase_duration() / 1000.0
        t_min = MIN_PHASE / 1000.0
        # the least pitch on the straight legs (CycleProblem.min_pitch_nodes)
        xl, xh = [lx] * (N + 1), [ux] * (N + 1)
        ith, sth = pr.states.index("theta"), pr.states["theta"].scale
        one = ca.DM.zeros(len(pr.states))
        one[ith] = 1.0
        least = ca.fmin(p.min_pitch, p.pitch_limit) / sth
        for k, sign in pr.min_pitch_nodes(self.grid.phase_fractions()):
            if sign < 0:
                xh[k] = ux + one * (ca.fmin(ux[ith], -least) - ux[ith])
            else:
                xl[k] = lx + one * (ca.fmax(lx[ith], least) - lx[ith])
        lo = [*xl, ca.repmat(lu, N, 1), ca.DM.ones(nz * N) * -np.inf, ca.DM([t_min, t_min])]
        hi = [*xh, ca.repmat(uu, N, 1), ca.DM.ones(nz * N) * np.inf, ca.DM([t_max, t_max])]
        if sizing:
            lo.append(ca.DM([0.0, 0.0]))
            hi.append(ca.DM([np.inf, 0.0]))
        return ca.Function("cycle_bounds", [ps, qs], [ca.vertcat(*lo), ca.vertcat(*hi)],
                           ["p", "q"], ["lbx", "ubx"])

    def bounds(self, p: np.ndarray | None = None,
               q: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(lbx, ubx) of the scaled decision variables for vehicle ``p`` and problem ``q``
        (default: the vehicle's nominal values and :meth:`problem_values`)."""
        p = self.problem.model.p0 if p is None else p
        q = self.problem_values() if q is None else q
        lo, hi = self.bounds_function(p, q)
        return np.array(lo).ravel(), np.array(hi).ravel()

    def problem_values(self, depth: float = 250.0, top_depth: float = 3.0,
                       target_speed: float | None = None, energy_budget: float = 2e4,
                       time_budget: float = NO_TIME_BUDGET, surface_share: float = 1.0,
                       course: float = 0.0) -> np.ndarray:
        """The problem-parameter vector (SI): :meth:`CycleProblem.values`."""
        return self.problem.values(depth, top_depth, target_speed, energy_budget, time_budget,
                                   surface_share, course)

    # -- initial guesses ---------------------------------------------------------------------
    def initial_guess(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Scaled initial guess x0 of the NLP from the steady glides (:meth:`steady_guess`)."""
        return self.pack(*self.steady_guess(p, q))

    def pack(self, X, U, T, K=None, Z=None) -> np.ndarray:
        """The scaled variable vector of a cycle (:meth:`NlpLayout.pack`)."""
        return self.layout.pack(self.problem, self.method, X, U, T, K, Z)

    def steady_guess(self, p: np.ndarray, q: np.ndarray):
        """Initial guess: straight steady glides down and up (:func:`.guesses.steady_guess`)."""
        return steady_guess(self.problem, self.grid, p, q)

    def simulation_guess(self, p: np.ndarray, q: np.ndarray, pitch_deg: float | None = None):
        """Initial guess: one cycle of the sea-trial controller, simulated (3-DOF;
        :func:`.guesses.simulation_guess`)."""
        return simulation_guess(self.problem, self.grid, p, q, pitch_deg)

    def resample(self, start: CycleResult):
        """(X, U, T, K) of a solved cycle on this optimizer's grid (:meth:`CycleGrid.resample`:
        the same grid passes through, another one is interpolated phase by phase)."""
        ns = start.X.shape[1] - 1
        t1 = start.t[ns // 2]
        T = np.array([t1, start.cycle_time - t1])
        K = np.array([start.capacity, 0.0])
        X, U = self.grid.resample(start.t, start.X, start.U, T)
        return X, U, T, K

    # -- solve -------------------------------------------------------------------------------
    def solve(self, p: np.ndarray | None = None, q: np.ndarray | None = None,
              warm: bool = False, verify: bool = True,
              start: CycleResult | tuple | None = None, guess: str = "steady") -> CycleResult:
        """Solve for vehicle parameters ``p`` and problem parameters ``q`` (SI).

        The initial guess is the last solution (``warm``), a given cycle (``start``, e.g.
        the speed-optimal one on the same grid; or a guess on this grid, (X, U, T, K) as
        :func:`.guesses.steady_guess` returns), or ``guess``: ``"steady"`` (straight steady
        glides, :meth:`steady_guess`) or ``"simulation"`` (a simulated cycle of the sea-trial
        controller, :meth:`simulation_guess`). A cold solve that does not succeed is repeated
        from the same start with :data:`~glider_ocp.solvers.FALLBACK`
        (:func:`~glider_ocp.solvers.solve_with_fallback`).
        """
        if guess not in GUESSES:
            raise InputError(f"guess {guess}: must be one of {', '.join(GUESSES)}", field="guess")
        pr = self.problem
        p = pr.model.p0 if p is None else np.asarray(p, float)
        q = self.problem_values() if q is None else np.asarray(q, float)
        lbx, ubx = self.bounds(p, q)
        args = {"p": np.concatenate([p, q]), "lbx": lbx, "ubx": ubx, "lbg": self.lbg,
                "ubg": self.ubg}
        fallback = None
        if warm and self.last_solution is not None:
            args.update(x0=self.last_solution["x"], lam_x0=self.last_solution["lam_x"],
                        lam_g0=self.last_solution["lam_g"])
            solver = self._warm_solver
        else:
            if isinstance(start, tuple):  # a guess on this grid, (X, U, T, K) in SI
                args["x0"] = self.pack(*start)
            elif start is not None and start.status in ("ok", "verification_failed"):
                args["x0"] = self.pack(*self.resample(start))
            else:
                make = self.simulation_guess if guess == "simulation" else self.steady_guess
                args["x0"] = self.pack(*make(p, q))
            # the cold solve's fast barrier strategy has no safeguard: repeat it monotone
            solver, fallback = self.nlp, self._fallback_solver
        run = solve_with_fallback(solver, fallback, **args)
        res = CycleResult(status="ok", objective=pr.objective, states=pr.states,
                          iterations=run.iterations, solve_time=run.wall_time,
                          rho=pr.model.numeric(p).rho, p=p.copy(), q=q.copy(),
                          speed_hold=pr.speed_hold)
        if not run.success:
            rs = run.stats["return_status"]
            res.status = "infeasible" if "Infeasible" in rs else "solver_failed"
            res.message = rs
            return res
        sol = run.sol
        wopt = np.array(sol["x"]).ravel()
        self.last_solution = {"x": wopt, "lam_x": np.array(sol["lam_x"]).ravel(),
                              "lam_g": np.array(sol["lam_g"]).ravel()}
        X, U, T, K = self.layout.unpack(pr, wopt)
        res.t = self.grid.times(T)
        res.X, res.U = X, U
        res.cycle_time = float(T.sum())
        res.distance = float(X[pr.states.index("x"), -1])
        res.energy = float(pr.cycle_energy(X[:, -1], res.cycle_time, p, q))
        res.energy_series = self.energy_series(X, U, res.t, p, q)
        res.energy_parts = energy.breakdown(res.energy_series)
        res.made_good = {k: float(v) for k, v in
                         pr.made_good(X[:, -1], res.cycle_time, p, q).items()}
        res.objective_value = float(sol["f"])
        res.w_opt = wopt
        res.dual = {"lam_g": self.last_solution["lam_g"], "lam_x": self.last_solution["lam_x"]}
        if K is not None:
            res.capacity = float(K[0])
        else:
            res.capacity = float(pr.model.numeric(p).ballast_capacity)
        res.pump_flow = float(np.max(U[OCP_CONTROLS.index("q_pump")]))
        if verify:
            self.verify(res, p, q)
        return res

    @cached_property
    def _power(self) -> ca.Function:
        pr = self.problem
        xs, x = pr.states.sym("x")
        us, u = pr.controls.sym("u")
        ps, p = pr.params.sym("p")
        pw = pr.actuator_power(x, u, p)
        return ca.Function("actuator_power", [xs, us, ps], [pw["pump"], pw["motors"]]).map(
            self.grid.intervals + 1)

    def energy_series(self, X, U, t, p, q) -> dict[str, np.ndarray]:
        """The cycle's energy since its start at every node [J]
        (:func:`glider_ocp.energy.cumulative`): the valve at the top and at the bottom
        inflection, the cycle's share of the surfacing at its end; the last node's
        ``energy_j`` is :meth:`CycleProblem.cycle_energy`."""
        pr = self.problem
        Ul = np.hstack([U, U[:, -1:]])
        pump, motors = (np.asarray(a).ravel() for a in self._power(X, Ul, np.tile(p, (
            len(t), 1)).T))
        bottom = int(np.argmax(X[pr.states.index("z")]))
        valve = np.where(np.arange(len(t)) >= bottom, 2.0, 1.0)
        share = PROBLEM_PARAMS.unpack(q)["surface_share"]
        surf = np.zeros(len(t))
        surf[-1] = share
        return energy.cumulative(pr.params.split(np.asarray(p, dtype=float)), t,
                                 X[pr.states.index("energy")], pump, motors, valve, surf)

    def energy_breakdown(self, X, U, t, p, q) -> dict[str, float]:
        """The cycle's energy by consumer [J] (:meth:`CycleProblem.energy_parts`), the
        actuators' share split into pump and motors by integrating their powers over the
        schedule (trapezoid, each interval at its control); the two sum to the energy state."""
        return energy.breakdown(self.energy_series(X, U, t, p, q))

    # -- verification ------------------------------------------------------------------------
    @cached_property
    def verifier(self) -> CycleVerifier:
        """The CVODES re-simulation check of this optimizer's cycles."""
        return CycleVerifier(self.problem, self.grid.intervals)

    def verify(self, res: CycleResult, p: np.ndarray, q: np.ndarray) -> None:
        """Re-simulate the controls with CVODES; record the errors; fail if they are large
        (:class:`~.verify.CycleVerifier`)."""
        self.verifier(res, p, q)

