"""The co-design NLP: the vehicle's design decisions and the periodic dive-climb schedule in
one NLP, with exact derivatives.

The cycle OCP (:class:`~glider_ocp.ocp.CycleOptimizer`) takes the vehicle's parameters p at
solve time. Here they become expressions p = P(d, theta) of the design decisions d
(:class:`.physics.DesignMap`) and of the fixed assumptions theta (payload mass, hotel load,
drag-error factor), and the NLP's variables are [d; w], w the cycle NLP's (its own
transcription, reused whole: ``CycleOptimizer.nlp_function`` and ``bounds_function``). The
bounds of w that depend on p (the bladder's volume on the capacity, the pump's flow on its
size) become constraint rows; the design's own limits (:meth:`.physics.DesignMap.expressions`)
are rows too. Its parameters are [theta; q], q the cycle problem's (depth band, target speed).

Objectives (the units and definitions of ``optimize`` and ``endurance``):

* ``range`` [km]: battery energy x usable fraction / (cycle energy / cycle distance), the
  ``range_km`` of ``endurance`` with the cycle OCP's energy, at a mean horizontal speed of at
  least the target (cycle objective ``energy``, divided by the battery energy);
* ``energy_per_km`` [J/km]: ``optimize``'s ``energy_per_km_j`` at the target speed;
* ``speed`` [kn]: the cycle's mean horizontal speed (cycle objective ``speed``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from ..errors import InputError
from ..model import GliderModel
from ..ocp import (
    COLLOCATION_DEGREE,
    DEFAULT_INTERVALS,
    PROBLEM_PARAMS,
    CycleResult,
    make_optimizer,
    solve_cycle,
)
from ..solvers import STEADY, TIGHT, WARM, IpoptSettings, shared_nlpsol
from ..units import KNOT, mps_to_kn
from .physics import ASSUMPTIONS, DECISIONS, OBJECTIVE_UNITS, DesignMap, DesignSpace

#: The design objectives and the cycle objective each one solves.
OBJECTIVES = ("range", "energy_per_km", "speed")
CYCLE_OBJECTIVE = {"range": "energy", "energy_per_km": "energy", "speed": "speed"}
#: A decision within this fraction of its bound range is reported at the bound.
AT_BOUND_TOL = 1e-4
#: The designed vehicle's own cycle must reproduce the co-design's objective within this.
REPRODUCE_TOL = 0.01
#: IPOPT settings of a co-design solve (the cold cycle preset with more room: the design
#: moves the cycle far from its start).
DESIGN_COLD = IpoptSettings(tol=1e-7, acceptable_tol=1e-5, acceptable_iter=8, max_iter=400,
                            linear_solver="mumps", mumps_scaling=0, mu_strategy="adaptive",
                            adaptive_mu_globalization="never-monotone-mode",
                            honor_original_bounds=True, show_eval_warnings=False,
                            max_wall_time=60.0)
#: A co-design whose starting vehicle cannot hold the target speed starts at this fraction
#: of the starting vehicle's fastest mean and steps to the target by at most
#: HOMOTOPY_STEP [m/s] (0.1 kn) per solve, each warm-started from the last.
HOMOTOPY_START = 0.97
#: IPOPT of the speed bound (:meth:`CoDesign.speed_bound`): the steady glide's settings.
SPEED_BOUND_IPOPT = STEADY
#: Iterations of a direct co-design solve before the continuation takes over (and of a
#: Pareto point: one farther than its neighbour's reach fails in seconds).
DIRECT_MAX_ITER = 150
#: Iterations a Pareto point continued from its neighbour may take in all (the continuation's
#: steps together): a point beyond it fails, marked, instead of taking minutes (one took
#: 1758 iterations before it failed).
PARETO_POINT_BUDGET = 400
#: Wall-time cap [s] of those capped solves: a safety net only (the iteration cap bounds
#: them; at 10 s, under load, points failed that solve in 30 iterations).
CAPPED_WALL_TIME = 60.0
HOMOTOPY_STEP = 0.0514
HOMOTOPY_MIN_STEP = 0.005
#: Most points of a Pareto front.
MAX_PARETO = 40


@dataclass(frozen=True)
class ReachSettings:
    """How the fastest design within the bounds is found (:meth:`CoDesign.reach`).

    ``intervals``: the coarse grid of its speed co-design (a few seconds to build and solve);
    ``max_iter``: that solve's iteration cap; ``min_margin``: the least relative margin above
    the figure before a target is refused; ``grid_factor``: the margin is at least this
    times the relative difference between the coarse optimum and the same design's fastest
    cycle on the request's grid (the coarse grid's error); ``front_fraction``: a Pareto
    front ends at most at this fraction of the figure (a range co-design right at the
    fastest design has a feasible set of one point: IPOPT takes hundreds of iterations);
    ``above_max_iter``: the iteration cap of a co-design at a target above the figure but
    within its margin (likely infeasible: such iterations cost several times a feasible
    one's)."""

    intervals: int = 16
    max_iter: int = 150
    min_margin: float = 0.01
    grid_factor: float = 2.0
    front_fraction: float = 0.98
    above_max_iter: int = 20


@dataclass
class Reach:
    """The fastest design found within the bounds: a speed co-design (mean horizontal speed
    of the cycle over the decisions and the schedule) on a coarse grid, its design's fastest
    cycle re-solved on the request's grid and re-simulated. It is the best found (a local
    optimum), not a bound: the bound is :meth:`CoDesign.speed_bound`'s steady glide.

    ``speed`` / ``coarse_speed`` [m/s]: the fine and coarse figures; ``margin``: the
    relative margin a target must exceed ``speed`` by to be refused; ``d``: the decisions
    (scaled); ``cycle``: the fine cycle (its ``w_opt`` starts co-designs near it)."""

    status: str
    message: str = ""
    speed: float = math.nan
    coarse_speed: float = math.nan
    margin: float = math.nan
    steady_bound: float = math.nan
    intervals: int = 0
    d: np.ndarray | None = None
    design: dict = field(default_factory=dict)
    cycle: CycleResult | None = None
    time: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def limit(self) -> float:
        """The speed [m/s] above which a target is refused (inf when no figure)."""
        return self.speed * (1 + self.margin) if self.ok else math.inf

    def to_dict(self) -> dict:
        return {"status": self.status, "message": self.message, "kind": "best_found",
                "mean_speed_kn": _num(mps_to_kn(self.speed)),
                "coarse_mean_speed_kn": _num(mps_to_kn(self.coarse_speed)),
                "coarse_intervals": self.intervals, "margin": _num(self.margin),
                "refused_above_kn": _num(mps_to_kn(self.limit)),
                "steady_bound_kn": _num(mps_to_kn(self.steady_bound)),
                "design": self.design, "time_s": self.time}


def objective_value(objective: str, res: CycleResult, battery_energy: float,
                    usable: float) -> float:
    """The design objective's value [km, J/km or kn] of a solved cycle (see module doc)."""
    if objective == "speed":
        return mps_to_kn(res.mean_horizontal_speed)
    e_per_m = res.energy / res.distance
    if objective == "energy_per_km":
        return 1000.0 * e_per_m
    return battery_energy * usable / e_per_m / 1000.0


@dataclass
class DesignResult:
    """A co-design optimum (numbers meaningful only with status ``ok``).

    ``design``: decision key -> {value, unit, start, lower, upper, at_bound} (file units).
    ``figures`` / ``start_figures``: mass breakdown, displacement, coefficients of the
    design and of the starting vehicle (same map). ``cycle``: the designed vehicle's cycle
    at fixed design (the co-design's, re-simulated); ``check``: the designed vehicle solved
    on its own by the ``optimize`` path.
    """

    status: str
    objective: str
    message: str = ""
    objective_value: float = math.nan
    baseline_objective_value: float = math.nan
    check_objective_value: float = math.nan
    design: dict = field(default_factory=dict)
    figures: dict = field(default_factory=dict)
    start_figures: dict = field(default_factory=dict)
    limits: dict = field(default_factory=dict)
    cycle: CycleResult | None = None
    baseline: CycleResult | None = None
    d: np.ndarray | None = None
    p: np.ndarray | None = None
    q: np.ndarray | None = None
    iterations: int = 0
    solve_time: float = 0.0
    build_time: float = 0.0
    sol: dict | None = None
    reach: Reach | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def to_dict(self) -> dict:
        out = {"status": self.status, "objective": self.objective, "message": self.message,
               "objective_unit": OBJECTIVE_UNITS[self.objective],
               "baseline_objective_value": _num(self.baseline_objective_value)}
        if self.reach is not None:
            out["reach"] = self.reach.to_dict()
        if self.d is None:
            return out
        out.update({
            "objective_value": _num(self.objective_value),
            "check_objective_value": _num(self.check_objective_value),
            "design": self.design, "figures": self.figures,
            "start_figures": self.start_figures,
            "active_limits": [k for k, v in self.limits.items() if v < 1e-5],
            "iterations": self.iterations, "solve_time_s": self.solve_time,
            "build_time_s": self.build_time})
        if self.cycle is not None and self.cycle.status in ("ok", "verification_failed"):
            c = self.cycle.to_dict()
            out["cycle"] = {k: c[k] for k in (
                "cycle_time_s", "horizontal_distance_m", "mean_horizontal_speed_kn",
                "energy_j", "energy_per_km_j", "resim_final_error", "max_constraint_violation")
                if k in c}
        return out


def _num(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


class CoDesign:
    """The co-design NLP for one vehicle, objective and transcription, built once.

    Parameters
    ----------
    model : GliderModel
        The starting vehicle (quadratic family, constant density).
    objective : {"range", "energy_per_km", "speed"}
    space : DesignSpace, optional
        Decisions, their bounds, the mass model and the limits.
    intervals, degree : int
        The cycle's collocation grid (``optimize``'s defaults).
    reach : ReachSettings, optional
        How the fastest design is found (:meth:`reach`).
    design_map : DesignMap, optional
        The map of ``model`` and ``space`` when already built (another co-design's: it
        takes a second to compose); ``space`` is then its.
    ipopt : IpoptSettings
        The cold solve's settings (:data:`DESIGN_COLD`).
    """

    def __init__(self, model: GliderModel, objective: str = "range",
                 space: DesignSpace | None = None, intervals: int = DEFAULT_INTERVALS,
                 degree: int = COLLOCATION_DEGREE, reach: ReachSettings | None = None,
                 design_map: DesignMap | None = None, ipopt: IpoptSettings = DESIGN_COLD):
        if objective not in OBJECTIVES:
            raise InputError.of("objective", objective, f"one of {', '.join(OBJECTIVES)}")
        t0 = time.perf_counter()
        self.model, self.objective = model, objective
        if design_map is not None and design_map.model is not model:
            raise ValueError("design_map is of another vehicle model")
        self.map = DesignMap(model, space) if design_map is None else design_map
        self.intervals, self.degree = intervals, degree
        self.ipopt = ipopt
        self.opt = make_optimizer(model, CYCLE_OBJECTIVE[objective], "3dof", "collocation",
                                  intervals, degree=degree)
        self.build_time = time.perf_counter() - t0
        self._built = False  # the co-design NLP: built on first use (__getattr__), so that
        # a request beyond every design (speed_bound) is refused without it (10-40 s)
        self.last: dict | None = None
        self._fastest: dict[tuple, CycleResult] = {}
        self._speed_bound: tuple[float, dict] | None = None
        self.reach_settings = ReachSettings() if reach is None else reach
        self._reach: dict[tuple, Reach] = {}
        self._speed_opt = None  # the fastest cycle's optimizer on this grid (built once)

    #: The attributes :meth:`_build` makes (the co-design NLP and its solvers).
    _BUILT = ("nlp", "solver", "lbg", "ubg", "idx_lo", "idx_hi", "nd", "nw", "n_cycle_g",
              "f_function", "_warm", "_tight", "_caps", "_nlp_function", "_derivatives")

    def __getattr__(self, name: str):
        if name in CoDesign._BUILT and not self.__dict__.get("_built", True):
            t0 = time.perf_counter()
            self._built = True
            self._build()
            self.build_time += time.perf_counter() - t0
            return getattr(self, name)
        raise AttributeError(name)

    # -- NLP -------------------------------------------------------------------------------
    def _build(self) -> None:
        opt, dm = self.opt, self.map
        F = opt.nlp_function.expand()
        nw = F.size1_in(0)
        nd, nth, nq = len(dm.names), len(ASSUMPTIONS), len(PROBLEM_PARAMS)
        d, w = ca.SX.sym("d", nd), ca.SX.sym("w", nw)
        th, q = ca.SX.sym("theta", nth), ca.SX.sym("q", nq)
        p = dm.params(d, th)
        J, g = F(w, ca.vertcat(p, q))
        lo, hi = opt.bounds_function(p, q)
        # the cycle's bounds that move with the design become rows
        self.idx_lo = sorted(set(ca.jacobian(lo, d).sparsity().get_triplet()[0]))
        self.idx_hi = sorted(set(ca.jacobian(hi, d).sparsity().get_triplet()[0]))
        rows_lo = w[self.idx_lo] - lo[self.idx_lo]
        rows_hi = hi[self.idx_hi] - w[self.idx_hi]
        h = dm.limits(d, th)
        batt = p[self.model.params.index("battery_energy")]
        f = J * self.model.values["battery_energy"] / batt if self.objective == "range" else J
        self.nd, self.nw = nd, nw
        self.n_cycle_g = g.numel()
        x = ca.vertcat(d, w)
        self.nlp = {"x": x, "p": ca.vertcat(th, q), "f": f,
                    "g": ca.vertcat(g, rows_lo, rows_hi, h)}
        nr = len(self.idx_lo) + len(self.idx_hi) + h.numel()
        self.lbg = np.concatenate([opt.lbg, np.zeros(nr)])
        self.ubg = np.concatenate([opt.ubg, np.full(nr, np.inf)])
        self._nlp_function = ca.Function("codesign_nlp", [x, self.nlp["p"]],
                                         [f, self.nlp["g"]], ["x", "p"], ["f", "g"])
        self._derivatives: dict[str, ca.Function] = {}
        self.solver = self.nlpsol("codesign", self.ipopt)
        self._warm = None
        self._tight = None
        self._caps: dict[int, ca.Function] = {}
        self.f_function = ca.Function("codesign_f", [x, self.nlp["p"]], [f])

    def nlpsol(self, name: str, settings: IpoptSettings | dict) -> ca.Function:
        """An IPOPT solver of the co-design NLP with ``settings``. The derivatives (gradient,
        constraint Jacobian, Lagrangian Hessian) are generated once, by the first solver,
        and shared by every later one (a capped, warm or tight solver): 10 s at 100
        intervals each otherwise, under a second so."""
        opts = settings.options() if isinstance(settings, IpoptSettings) else dict(settings)
        return shared_nlpsol(name, self._nlp_function, opts, self._derivatives)

    @property
    def warm_solver(self) -> ca.Function:
        if self._warm is None:
            opts = WARM.options()
            opts["ipopt.max_iter"] = 300
            self._warm = self.nlpsol("codesign_warm", opts)
        return self._warm

    def _capped(self, max_iter: int) -> ca.Function:
        """The cold solver with at most ``max_iter`` iterations (built once per cap)."""
        if max_iter not in self._caps:
            opts = self.ipopt.options()
            opts["ipopt.max_iter"] = int(max_iter)
            opts["ipopt.max_wall_time"] = CAPPED_WALL_TIME
            self._caps[max_iter] = self.nlpsol(f"codesign_{max_iter}", opts)
        return self._caps[max_iter]

    def bounds(self, q: np.ndarray, fixed: np.ndarray | None = None):
        """(lbx, ubx) of [d; w]: the decisions' bounds (or ``fixed``), the cycle's bounds at
        the start (those that move with the design are rows: free here)."""
        dm = self.map
        lw, uw = self.opt.bounds(self.model.p0, q)
        lw[self.idx_lo] = -np.inf
        uw[self.idx_hi] = np.inf
        if fixed is None:
            ld, ud = dm.si_lower / dm.scale, dm.si_upper / dm.scale
        else:
            ld = ud = np.asarray(fixed, float)
        return np.concatenate([ld, lw]), np.concatenate([ud, uw])

    def problem_values(self, depth: float = 250.0, top_depth: float = 3.0,
                       target_speed: float | None = None) -> np.ndarray:
        return self.opt.problem_values(depth, top_depth, target_speed)

    # -- solves ----------------------------------------------------------------------------
    def speed_bound(self, theta: np.ndarray | None = None) -> tuple[float, dict]:
        """An upper bound [m/s] of the mean horizontal speed of any cycle of any design
        within the bounds: the fastest steady glide over the decisions and the glide (one
        small NLP, solved once: a second), down and up, the larger. A cycle's mean is a time
        average of its horizontal speed, which its turns only lower. Returns the bound and
        the decisions of the fastest glide (file units)."""
        from ..statics import steady_residual
        from ..steady import PROBLEM_PARAMS as STEADY_PROBLEM
        from ..steady import STEADY_VARS, SteadyGlide

        if self._speed_bound is not None:
            return self._speed_bound
        dm, sg = self.map, SteadyGlide(self.model)
        th = dm.theta0 if theta is None else np.asarray(theta, float)
        nd = len(dm.names)
        d = ca.SX.sym("d", nd)
        zs = ca.SX.sym("z", len(STEADY_VARS))
        x = STEADY_VARS.split(zs * STEADY_VARS.scale)
        p = self.model.params.split(dm.params(d, th))
        best, arg = 0.0, {}
        for direction in (1.0, -1.0):
            prob = STEADY_PROBLEM.split(STEADY_PROBLEM.pack(
                {"w_speed": 1.0, "w_ballast": 0.0, "direction": direction, "u_target": 0.0}))
            lim = [e for n, e in sg.limit_expressions(x, p, prob) if n != "target_speed"]
            g = ca.vertcat(steady_residual(self.model, x, p), *lim, dm.limits(d, th))
            nlp = {"x": ca.vertcat(d, zs), "f": -x.V * ca.cos(x.xi), "g": g}
            solver = ca.nlpsol("design_speed_bound", "ipopt", nlp,
                               SPEED_BOUND_IPOPT.options())
            lo, hi = sg.bounds(direction)
            m0g = 0.25 * direction * self.model.vehicle.ballast_capacity_kg
            z = sg.guess(m0g, -direction * math.radians(35), self.model.p0)
            z0 = np.array([z[0], z[1], -direction * math.radians(35), z[2], m0g, 0.0])
            ld, ud = dm.si_lower / dm.scale, dm.si_upper / dm.scale
            sol = solver(x0=np.concatenate([dm.d0, np.clip(z0, lo, hi) / STEADY_VARS.scale]),
                         lbx=np.concatenate([ld, lo / STEADY_VARS.scale]),
                         ubx=np.concatenate([ud, hi / STEADY_VARS.scale]),
                         lbg=np.concatenate([np.zeros(4), np.zeros(g.numel() - 4)]),
                         ubg=np.concatenate([np.zeros(4), np.full(g.numel() - 4, np.inf)]))
            if not solver.stats()["success"]:
                return math.inf, {}  # no bound: the co-design decides
            v = -float(sol["f"])
            if v > best:
                best = v
                arg = dm.file_values(np.array(sol["x"]).ravel()[:nd])
        self._speed_bound = (best, arg)
        return self._speed_bound

    def reach(self, q: np.ndarray, theta: np.ndarray | None = None) -> Reach:
        """The fastest design found within the bounds for the depth band of ``q``
        (:class:`Reach`), solved once per band and assumptions: the speed co-design on
        :attr:`ReachSettings.intervals` intervals from the starting vehicle and its fastest
        cycle there (capped at ``max_iter``), then that design's fastest cycle on this
        grid (from the coarse cycle, re-simulated with CVODES). The margin is the coarse
        grid's error measured so (at least ``min_margin``)."""
        rs = self.reach_settings
        th = self.map.theta0 if theta is None else np.asarray(theta, float)
        key = self._reach_key(q, theta)
        if key in self._reach:
            return self._reach[key]
        t0 = time.perf_counter()
        out = Reach("failed", intervals=rs.intervals, steady_bound=self.speed_bound(theta)[0])
        self._reach[key] = out
        cs = CoDesign(self.model, "speed", intervals=rs.intervals, degree=self.degree,
                      reach=rs, design_map=self.map,
                      ipopt=replace(self.ipopt, max_iter=rs.max_iter))
        base = cs.opt.solve(self.model.p0, q, verify=False)  # its own speed optimizer
        if base.status not in ("ok", "verification_failed"):
            out.message = f"the starting vehicle's fastest coarse cycle: {base.status}"
            out.time = time.perf_counter() - t0
            return out
        sol = cs.solve_nlp(q, np.concatenate([cs.map.d0, base.w_opt]), th)
        if not sol["ok"]:
            out.message = f"the speed co-design: {sol['return_status']}"
            out.time = time.perf_counter() - t0
            return out
        coarse = cs.cycle_of(sol, q, verify=False)
        d = sol["x"][:cs.nd]
        p = self.map.p(d, th)
        opt = self.speed_optimizer()
        fine = opt.solve(p, q, start=coarse) if coarse.status == "ok" else None
        if fine is None or not fine.ok:
            fine = opt.solve(p, q)
        out.time = time.perf_counter() - t0
        if not fine.ok:
            out.message = f"the fastest design's cycle on {self.intervals} intervals: " \
                          f"{fine.status} {fine.message}"
            return out
        v, vc = fine.mean_horizontal_speed, cs.objective_from_f(sol["f"]) * KNOT
        if coarse.status == "ok":
            vc = coarse.mean_horizontal_speed
        out.status, out.speed, out.coarse_speed, out.d, out.cycle = "ok", v, vc, d, fine
        out.margin = max(rs.min_margin, rs.grid_factor * abs(vc / v - 1))
        out.design = self.map.file_values(d)
        return out

    def _reach_key(self, q: np.ndarray, theta) -> tuple:
        th = self.map.theta0 if theta is None else np.asarray(theta, float)
        qv = PROBLEM_PARAMS.unpack(q)
        return (qv["depth"], qv["top_depth"], tuple(th))

    def speed_optimizer(self):
        """The fastest cycle's optimizer on this grid (built once, parameters at solve
        time)."""
        if self._speed_opt is None:
            self._speed_opt = make_optimizer(self.model, "speed", "3dof", "collocation",
                                             self.intervals, degree=self.degree)
        return self._speed_opt

    def _reach_message(self, q: np.ndarray, r: Reach, fast: CycleResult,
                       tried: str = "") -> str:
        """The refusal of a target beyond the fastest design found ``r``, with the figure,
        its design, the steady bound and what would work."""
        v = float(q[PROBLEM_PARAMS.index("target_speed")])
        return (f"no design found within the bounds flies a mean of {mps_to_kn(v):.2f} kn "
                f"to {PROBLEM_PARAMS.unpack(q)['depth']:g} m{tried}: the fastest design found "
                f"(the best found, not a bound: a speed co-design on {r.intervals} "
                f"intervals, its cycle re-solved on {self.intervals}) averages "
                f"{mps_to_kn(r.speed):.3f} kn ("
                + ", ".join(f"{k} {x:.4g}" for k, x in r.design.items())
                + f"); the bound, the fastest steady glide of any design, is "
                f"{mps_to_kn(r.steady_bound):.2f} kn; the starting vehicle's fastest cycle "
                f"averages {mps_to_kn(fast.mean_horizontal_speed):.3f} kn: try a target "
                f"below {mps_to_kn(r.speed):.2f} kn or wider --bounds")

    def _beyond_bounds(self, q: np.ndarray, theta, fast) -> str:
        """The refusal of a target beyond :meth:`speed_bound` ("" when within it), with
        what would work (and the starting vehicle's fastest cycle, when solved); when the
        starting vehicle's fastest cycle ``fast`` is below the target, also of a target
        beyond :meth:`reach`'s fastest design found (by more than its margin)."""
        v = float(q[PROBLEM_PARAMS.index("target_speed")])
        bound, at = self.speed_bound(theta)
        if not v > bound:
            if fast is None or not getattr(fast, "ok", False) \
                    or not v > fast.mean_horizontal_speed:
                return ""
            r = self.reach(q, theta)
            if not v > r.limit:
                return ""
            return self._reach_message(q, r, fast)
        msg = (f"no design within the bounds flies a mean of {mps_to_kn(v):.2f} kn: the "
               f"fastest steady glide of any of them is {mps_to_kn(bound):.2f} kn (a cycle's "
               "mean is below its fastest glide; that design: "
               + ", ".join(f"{k} {x:.4g}" for k, x in at.items()) + ")")
        if fast is not None:
            msg += (f"; the starting vehicle's fastest cycle averages "
                    f"{mps_to_kn(fast.mean_horizontal_speed):.2f} kn")
        return msg + f": try a target below {mps_to_kn(bound):.2f} kn or wider --bounds"

    def fastest(self, q: np.ndarray) -> CycleResult:
        """The starting vehicle's fastest cycle for the depth band of ``q`` (solved once)."""
        qv = PROBLEM_PARAMS.unpack(q)
        band = (qv["depth"], qv["top_depth"])
        fast = self._fastest.get(band)
        if fast is None:
            fast, opt = solve_cycle(self.model, "speed",
                                    {"depth": qv["depth"], "top_depth": qv["top_depth"],
                                     "target_speed": qv["target_speed"]},
                                    intervals=self.intervals, degree=self.degree)
            if self._speed_opt is None and opt.method.intervals == self.intervals \
                    and getattr(opt.method, "degree", None) == self.degree:
                self._speed_opt = opt  # reused by reach()
            self._fastest[band] = fast
        return fast

    def start_cycle(self, q: np.ndarray) -> tuple[CycleResult, CycleResult | None]:
        """The starting vehicle's own optimum (the baseline) and, when that fails, its
        fastest cycle to start the co-design from (None when the baseline solved). The
        fastest cycle of a depth band is solved once and reused (``solve_cycle``'s
        ``speed_result``)."""
        qv = PROBLEM_PARAMS.unpack(q)
        qd = {"depth": qv["depth"], "top_depth": qv["top_depth"],
              "target_speed": qv["target_speed"]}
        fast = self.fastest(q)
        if self.objective == "speed":
            return fast, None
        if fast.ok and qv["target_speed"] > fast.mean_horizontal_speed:
            # beyond the starting vehicle's fastest mean no cycle of it holds the target
            # (solve_cycle would still try within its margin, for tens of seconds)
            base = CycleResult("infeasible", CYCLE_OBJECTIVE[self.objective])
            base.message = (f"a mean horizontal speed of {mps_to_kn(qv['target_speed']):.2f} "
                            f"kn is beyond its fastest cycle's mean, "
                            f"{mps_to_kn(fast.mean_horizontal_speed):.2f} kn")
            return base, fast
        base, _ = solve_cycle(self.model, CYCLE_OBJECTIVE[self.objective], qd,
                              intervals=self.intervals, degree=self.degree,
                              speed_result=fast if fast.ok else None)
        if base.ok:
            return base, None
        return base, fast if fast.status in ("ok", "verification_failed") else None

    def solve_nlp(self, q: np.ndarray, x0: np.ndarray, theta: np.ndarray | None = None,
                  lam: dict | None = None, fixed: np.ndarray | None = None,
                  fallback: bool = True, max_iter: int | None = None) -> dict:
        """One IPOPT solve of the co-design NLP; ``lam`` (lam_x, lam_g) warm-starts, and a
        warm start that fails is repeated cold from the same point (``fallback``);
        ``max_iter`` caps a cold solve's iterations (default :data:`DESIGN_COLD`'s)."""
        th = self.map.theta0 if theta is None else np.asarray(theta, float)
        lbx, ubx = self.bounds(q, fixed)
        x0 = np.clip(x0, lbx, ubx)
        args = {"x0": x0, "p": np.concatenate([th, q]), "lbx": lbx, "ubx": ubx,
                "lbg": self.lbg, "ubg": self.ubg}
        solver = self.solver if max_iter is None else self._capped(max_iter)
        if lam is not None:
            args.update(lam_x0=lam["lam_x"], lam_g0=lam["lam_g"])
            solver = self.warm_solver
        t0 = time.perf_counter()
        sol = solver(**args)
        st = solver.stats()
        out = {"ok": bool(st["success"]), "return_status": st["return_status"],
               "iterations": int(st.get("iter_count", 0)), "time": time.perf_counter() - t0,
               "x": np.array(sol["x"]).ravel(), "lam_x": np.array(sol["lam_x"]).ravel(),
               "lam_g": np.array(sol["lam_g"]).ravel(), "f": float(sol["f"]),
               "lbx": lbx, "ubx": ubx, "p": args["p"]}
        if not out["ok"] and lam is not None and fallback:  # once more, cold
            again = self.solve_nlp(q, x0, theta, None, fixed)
            again["iterations"] += out["iterations"]
            again["time"] += out["time"]
            return again
        if out["ok"]:
            self.last = out
        return out

    def _continuation(self, q: np.ndarray, x0: np.ndarray, theta, v_start: float,
                      max_iter: int | None = None, from_optimum: bool = False,
                      budget: int | None = None) -> dict:
        """Co-designs at target speeds from ``v_start`` to ``q``'s (up or down) in steps of
        at most :data:`HOMOTOPY_STEP`, each started from the last's optimum (its primal
        point with the adaptive barrier; when that fails, its multipliers too with the warm
        preset; then half the step, down to :data:`HOMOTOPY_MIN_STEP`); ``from_optimum``:
        ``x0`` is already the optimum at ``v_start`` (not solved again). Returns the last
        solve's result (its iterations and time the sum of all). ``max_iter`` caps each
        solve, ``budget`` all of them together (a front's point: it fails rather than
        taking minutes)."""
        it = PROBLEM_PARAMS.index("target_speed")
        v_end = float(q[it])
        n = max(1, math.ceil(abs(v_end - v_start) / HOMOTOPY_STEP))
        step = (v_end - v_start) / n
        iters, wall, last = 0, 0.0, None
        halvings = 1 if max_iter is not None else 4  # capped (a front's point): cut losses
        v_done = v_start if from_optimum else None
        v = v_start + step if from_optimum else v_start
        sol = None
        while True:
            qi = q.copy()
            qi[it] = v
            # from the last primal point with the cold (adaptive barrier) solver: with its
            # multipliers and the warm preset's small barrier parameter a step of 0.1 kn took
            # 70-160 iterations, from the primal point alone 25-30
            sol = self.solve_nlp(qi, x0, theta, max_iter=max_iter)
            if not sol["ok"] and last is not None and "Infeasible" not in sol["return_status"]:
                iters, wall = iters + sol["iterations"], wall + sol["time"]
                sol = self.solve_nlp(qi, x0, theta, {"lam_x": last["lam_x"],
                                                     "lam_g": last["lam_g"]}, fallback=False,
                                     max_iter=max_iter)
            iters, wall = iters + sol["iterations"], wall + sol["time"]
            if sol["ok"]:
                last, x0, v_done = sol, sol["x"], v
                if v == v_end:
                    break
                if budget is not None and iters >= budget:
                    sol = {**sol, "ok": False, "return_status": (
                        f"Maximum_Iterations_Exceeded (the point's budget, {budget} "
                        f"iterations, spent at {mps_to_kn(v):.3f} kn)")}
                    break
                v = v_end if abs(v_end - v) <= abs(step) * (1 + 1e-9) else v + step
            elif (v_done is None or abs(step) / 2 < HOMOTOPY_MIN_STEP or not halvings
                  or (budget is not None and iters >= budget)):
                break
            else:  # back to the last target solved, half the step
                halvings -= 1
                step /= 2
                v = v_end if abs(v_end - v_done) <= abs(step) * (1 + 1e-9) else v_done + step
        sol["iterations"], sol["time"] = iters, wall
        return sol

    def _from_reach(self, q: np.ndarray, theta, reach: Reach, max_iter: int) -> dict:
        """The co-design at ``q`` from the fastest design's cycle (it holds the target: a
        feasible schedule), with the starting vehicle's decisions, half-way to the fastest
        design's, then the fastest design's (each capped at ``max_iter``; which one
        converges depends on the target: on the KIOST glider at 2 kn the first in 33
        iterations where the starting vehicle's own fastest cycle failed in 150), the first
        that solves; iterations and time add up. A target above the figure (within its
        margin) is tried from the fastest design alone, within
        :attr:`ReachSettings.above_max_iter`."""
        d0 = self.map.d0
        iters, wall, sol = 0, 0.0, None
        above = q[PROBLEM_PARAMS.index("target_speed")] > reach.speed
        if above:
            max_iter = min(max_iter, self.reach_settings.above_max_iter)
        for d in (reach.d,) if above else (d0, 0.5 * (d0 + reach.d), reach.d):
            sol = self.solve_nlp(q, np.concatenate([d, reach.cycle.w_opt]), theta,
                                 fallback=False, max_iter=max_iter)
            iters, wall = iters + sol["iterations"], wall + sol["time"]
            if sol["ok"]:
                break
        sol["iterations"], sol["time"] = iters, wall
        return sol

    def _diagnose(self, sol: dict, q: np.ndarray, fastest) -> str:
        """A user-facing reason for a failed co-design: IPOPT's verdict, the design limits
        its last point breaks, and what the starting vehicle reaches."""
        nth = len(ASSUMPTIONS)
        qv = PROBLEM_PARAMS.unpack(q)
        what = ("no design within the bounds found" if "Infeasible" in sol["return_status"]
                else "the co-design did not converge")
        lim = self.map.limit_values(sol["x"][:self.nd], sol["p"][:nth])
        broken = [k for k, v in lim.items() if v < -1e-6]
        msg = (f"{what} ({sol['return_status']}) for "
               + (f"a mean of {mps_to_kn(qv['target_speed']):.2f} kn " if self.objective != "speed"
                  else "")
               + f"to {qv['depth']:g} m")
        if broken:
            msg += f"; its last point breaks the design limits {', '.join(broken)}"
        if fastest is not None and getattr(fastest, "ok", False) and self.objective != "speed":
            msg += (f"; the starting vehicle's fastest cycle averages "
                    f"{mps_to_kn(fastest.mean_horizontal_speed):.2f} kn")
        return msg + ": try wider --bounds, more decisions (--vary) or a lower target"

    def cycle_of(self, sol: dict, q: np.ndarray, verify: bool = True) -> CycleResult:
        """The cycle of a co-design solution at its fixed design: the cycle optimizer's own
        solve warm-started from it (it converges at once), re-simulated with CVODES."""
        nd = self.nd
        p = self.map.p(sol["x"][:nd], sol["p"][:len(ASSUMPTIONS)])
        lam_x = sol["lam_x"][nd:].copy()
        lg = sol["lam_g"]
        n = self.n_cycle_g
        lam_x[self.idx_lo] += lg[n:n + len(self.idx_lo)]
        lam_x[self.idx_hi] -= lg[n + len(self.idx_lo):n + len(self.idx_lo) + len(self.idx_hi)]
        self.opt.last_solution = {"x": sol["x"][nd:], "lam_x": lam_x, "lam_g": lg[:n]}
        return self.opt.solve(p, q, warm=True, verify=verify)

    def value_of(self, res: CycleResult, p: np.ndarray) -> float:
        v = self.model.params.unpack(p)
        return objective_value(self.objective, res, v["battery_energy"],
                               v["battery_usable_fraction"])

    def solve(self, q: np.ndarray, theta: np.ndarray | None = None,
              check: bool = True, start: dict | None = None,
              baseline: tuple | None = None, fallback: bool = True) -> DesignResult:
        """The co-design for problem parameters ``q``: the baseline cycle of the starting
        vehicle first (it is the start; its fastest cycle when it cannot hold the target),
        then the co-design NLP, the designed cycle re-simulated, and (``check``) the designed
        vehicle solved on its own through the ``optimize`` path, which must reproduce the
        objective within :data:`REPRODUCE_TOL`."""
        from .vehicle_file import designed_vehicle

        dm = self.map
        res = DesignResult("solver_failed", self.objective, build_time=self.build_time, q=q)
        t0 = time.perf_counter()
        it = PROBLEM_PARAMS.index("target_speed")
        if self.objective != "speed" and baseline is None and start is None:
            refusal = self._beyond_bounds(q, theta, None)
            if refusal:  # no design flies it: refused before any cycle is solved
                res.status, res.message = "infeasible", refusal
                res.solve_time = time.perf_counter() - t0
                return res
        base, fast = baseline if baseline is not None else self.start_cycle(q)
        res.baseline = base
        if base.ok:
            res.baseline_objective_value = self.value_of(base, self.model.p0)
        if start is not None:  # its primal point (see _continuation: multipliers slow it)
            x0, lam = start["x"], None
        else:
            cyc = base if base.ok else fast
            if cyc is None:
                res.message = f"the starting vehicle has no cycle to start from: {base.message}"
                return res
            x0, lam = np.concatenate([dm.d0, cyc.w_opt]), None
        beyond = (start is None and not base.ok and self.objective != "speed"
                  and fast.mean_horizontal_speed < q[it])
        if self.objective != "speed" and fast is not None and getattr(fast, "ok", False) \
                and fast.mean_horizontal_speed < q[it]:
            refusal = self._beyond_bounds(q, theta, fast)
            res.reach = (self.reach(q, theta) if beyond and not refusal
                         else self._reach.get(self._reach_key(q, theta)))
            if refusal:  # no design flies it: refused at once, with what would work
                res.status, res.message = "infeasible", refusal
                res.solve_time = time.perf_counter() - t0
                return res
        cap = DIRECT_MAX_ITER if beyond or not fallback else None
        v_from = start["p"][len(ASSUMPTIONS) + it] if start is not None else q[it]
        reach = res.reach if beyond and res.reach is not None and res.reach.ok else None
        if reach is not None:
            # the fastest design found holds the target: co-designs started from its cycle
            sol = self._from_reach(q, theta, reach, cap)
        elif abs(q[it] - v_from) > HOMOTOPY_STEP and self.objective != "speed":
            # from a neighbour's optimum farther than a step: continued in steps
            sol = self._continuation(q, x0, theta, v_from, max_iter=cap, from_optimum=True,
                                     budget=PARETO_POINT_BUDGET if start is not None else None)
        else:
            sol = self.solve_nlp(q, x0, theta, lam, fallback=fallback, max_iter=cap)
        if beyond and not sol["ok"] and fallback and (reach is None or q[it] <= reach.speed):
            # the start cannot hold the target and the direct solves failed: continue the
            # co-design from a target it holds (just below its fastest cycle's mean)
            first = sol
            sol = self._continuation(q, x0, theta, HOMOTOPY_START * fast.mean_horizontal_speed)
            sol["iterations"] += first["iterations"]
            sol["time"] += first["time"]
        res.iterations, res.solve_time = sol["iterations"], time.perf_counter() - t0
        res.build_time = self.build_time  # the NLP built on first use
        res.sol = sol
        if not sol["ok"]:
            res.status = "infeasible" if "Infeasible" in sol["return_status"] else "solver_failed"
            qv = PROBLEM_PARAMS.unpack(q)
            res.message = self._diagnose(sol, q, self._fastest.get((qv["depth"],
                                                                    qv["top_depth"])))
            if reach is not None and q[it] > reach.speed:  # within its margin, not reached
                res.status = "infeasible"
                res.message = self._reach_message(
                    q, reach, fast, f" (beyond the fastest design found, within its margin: "
                    f"the co-design from it did not reach it, {sol['return_status']})")
            return res
        d = sol["x"][:self.nd]
        th = sol["p"][:len(ASSUMPTIONS)]
        res.d, res.p = d, dm.p(d, th)
        res.figures = dm.figure_values(d, th)
        res.start_figures = dm.figure_values(dm.d0, th)
        res.limits = dm.limit_values(d, th)
        vals = dm.file_values(d)
        span = dm.upper - dm.lower
        for i, k in enumerate(dm.names):
            v = vals[k]
            at = ("lower" if v - dm.lower[i] <= AT_BOUND_TOL * max(span[i], 1e-12) else
                  "upper" if dm.upper[i] - v <= AT_BOUND_TOL * max(span[i], 1e-12) else None)
            res.design[k] = {"value": v, "unit": DECISIONS[k].unit,
                             "start": dm.model.vehicle.values[k], "lower": float(dm.lower[i]),
                             "upper": float(dm.upper[i]), "at_bound": at}
        cyc = self.cycle_of(sol, q)
        res.cycle = cyc
        res.solve_time = time.perf_counter() - t0
        if not cyc.ok:
            res.status, res.message = cyc.status, f"designed cycle: {cyc.message}"
            return res
        res.objective_value = self.value_of(cyc, res.p)
        res.status = "ok"
        if check:
            veh = designed_vehicle(self, res)
            qv = PROBLEM_PARAMS.unpack(q)
            alone, _ = solve_cycle(GliderModel(veh), CYCLE_OBJECTIVE[self.objective],
                                   {"depth": qv["depth"], "top_depth": qv["top_depth"],
                                    "target_speed": qv["target_speed"]},
                                   intervals=self.intervals, degree=self.degree)
            if alone.ok:
                res.check_objective_value = self.value_of(alone, GliderModel(veh).p0)
            rel = abs(res.check_objective_value / res.objective_value - 1)
            if not rel <= REPRODUCE_TOL:
                res.status = "verification_failed"
                res.message = (f"the designed vehicle solved on its own gives "
                               f"{res.check_objective_value:.6g} against the co-design's "
                               f"{res.objective_value:.6g} ({alone.status} {alone.message})")
            res.solve_time = time.perf_counter() - t0
        return res

    # -- derivatives -----------------------------------------------------------------------
    def reduced_gradient(self, q: np.ndarray, d: np.ndarray,
                         start: dict) -> tuple[float, np.ndarray]:
        """(f*(d), df*/dd): the optimal cycle's objective f* at the fixed design ``d``
        (scaled) and its exact gradient in the scaled decisions, from the multipliers of the
        decisions held by their bounds (envelope theorem: df*/dd = -lam_x). Solved from
        ``start`` (a co-design solution) to IPOPT tol 1e-10, so that finite differences of
        f* are meaningful."""
        if self._tight is None:
            opts = TIGHT.options()
            opts["ipopt.tol"] = 1e-10
            self._tight = self.nlpsol("codesign_tight", opts)
        lbx, ubx = self.bounds(q, d)
        x0 = np.clip(np.concatenate([d, start["x"][self.nd:]]), lbx, ubx)
        sol = self._tight(x0=x0, lam_x0=start["lam_x"], lam_g0=start["lam_g"],
                          p=np.concatenate([self.map.theta0, q]), lbx=lbx, ubx=ubx,
                          lbg=self.lbg, ubg=self.ubg)
        if not self._tight.stats()["success"]:
            raise RuntimeError(self._tight.stats()["return_status"])
        return float(sol["f"]), -np.array(sol["lam_x"]).ravel()[:self.nd]

    def start_gradient(self, q: np.ndarray, base: CycleResult) -> dict[str, float]:
        """d(objective)/d(decision) at the starting vehicle [objective unit per file unit],
        its schedule re-optimised (the exact reduced gradient, :meth:`reduced_gradient`, from
        its own optimal cycle ``base``); the design's own limits (trim, transport) aside: it
        says what each decision is worth where the design starts."""
        d0 = self.map.d0
        sol = self.solve_nlp(q, np.concatenate([d0, base.w_opt]), fixed=d0)
        if not sol["ok"]:
            raise RuntimeError(sol["return_status"])
        f, grad = self.reduced_gradient(q, d0, sol)
        y = self.objective_from_f(f)
        dy_df = (-y / f if self.objective == "range" else
                 1000.0 if self.objective == "energy_per_km" else -1.0 / KNOT)
        from ..units import to_si

        return {k: float(dy_df * grad[i] / self.map.scale[i] * to_si(k, 1.0))
                for i, k in enumerate(self.map.names)}

    def objective_from_f(self, f: float) -> float:
        """The objective value [km, J/km, kn] of an NLP value f (regularisation aside)."""
        if self.objective == "speed":
            return -f / KNOT
        if self.objective == "energy_per_km":
            return 1000.0 * f
        v = self.model.values
        return v["battery_energy"] * v["battery_usable_fraction"] / f / 1000.0

