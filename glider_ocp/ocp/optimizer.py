"""Trajectory optimisation: pump and moving-mass schedules over dive-climb cycles.

Three separate parts, as in rockit:

* the **problem** (:class:`CycleProblem`): the dynamics of :class:`~glider_ocp.dynamics.
  GliderDynamics` with the actuators written as rates (moving-mass velocity, pump flow,
  valve flow) so that their limits are bounds of the node variables or smooth path
  constraints, the objective, the path and boundary constraints, and the problem
  parameters (:data:`PROBLEM_PARAMS`);
* the **transcription** (:class:`MultipleShooting` with RK4, :class:`Collocation` with
  Legendre points), which turns the problem into an NLP with a ``map`` over the stages;
* the **solver** (:class:`CycleOptimizer`): IPOPT on that NLP, built once; vehicle and
  problem parameters are passed at solve time, and a solve can warm-start from the last.

A cycle is two phases of free duration: the dive from the top of the depth band to its
bottom, and the climb back. Every state but the horizontal position and the energy is
periodic, so the schedule can be flown cycle after cycle. The top of the band defaults to
3 m, below the surface layer of the dynamics (the hull fully submerged); the surface
interval itself is not part of the cycle.

The optimum is re-simulated with CVODES under the same piecewise-constant controls; a
schedule whose re-simulation misses the optimum or breaks a limit is not a success.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import cached_property
from types import SimpleNamespace

import casadi as ca
import numpy as np

from .actuators import ballast_range
from .dynamics import GliderDynamics
from .errors import InputError
from .integrators import cvodes_integrator, lagrange_basis, rk4_step
from .model import GliderModel
from .steady import SteadyGlide
from .units import KNOT, deg_to_rad, l_to_m3, m3_to_cc, m3_to_l, mps_to_kn, rad_to_deg
from .variables import Var, VarSet

OBJECTIVES = ("speed", "energy", "range", "sizing")
#: Initial guesses of a cold solve.
GUESSES = ("steady", "simulation")
#: IPOPT settings shared by the cold and the warm solver.
IPOPT_OPTIONS = {"print_time": False, "error_on_fail": False, "show_eval_warnings": False,
                 "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-7,
                 "ipopt.acceptable_tol": 1e-5, "ipopt.acceptable_iter": 8,
                 "ipopt.max_iter": 600, "ipopt.linear_solver": "mumps",
                 "ipopt.mumps_scaling": 0, "ipopt.honor_original_bounds": "yes"}
#: IPOPT settings of a cold solve: the adaptive barrier update without its monotone
#: safeguard takes 21-41 iterations on the default cycles (3-DOF and 6-DOF, 100-200
#: intervals), against 50-150 for the monotone update, whose count swings with rounding.
#: MUMPS runs unscaled (``mumps_scaling`` 0; with its default scaling the 6-DOF cycle at
#: 200 intervals does not converge in minutes), which makes each factorisation slow when
#: the iterates diverge: a cold solve that has not converged within 80 iterations or 30 s
#: is repeated with the monotone update and MUMPS's diagonal scaling
#: (:data:`FALLBACK_OPTIONS`) before it counts as failed.
COLD_OPTIONS = {"ipopt.mu_strategy": "adaptive",
                "ipopt.adaptive_mu_globalization": "never-monotone-mode",
                "ipopt.max_iter": 80, "ipopt.max_wall_time": 30.0}
#: The fall-back's scaling is the warm solver's (``mumps_scaling`` 1): with MUMPS's default
#: (77) a factorisation of the 6-DOF cycle at 200 intervals does not finish in minutes (the
#: 6-DOF sizing for 1.65 kn at 400 m hung there; with 1 it solves in 79 iterations, 11 s),
#: and on the 24 3-DOF cycles of the built-in vehicles (four objectives, two depths each)
#: both give the same answers. The wall-time cap stops a fall-back that goes nowhere.
FALLBACK_OPTIONS = {"ipopt.mu_strategy": "monotone", "ipopt.mumps_scaling": 1,
                    "ipopt.max_wall_time": 120.0}
#: Default cycle-time budget of the range objective [s].
RANGE_TIME_BUDGET = 3600.0
#: The time budget of the other objectives unless given [s]: practically none.
NO_TIME_BUDGET = 1e5
#: An energy cycle is attempted up to this factor of the fastest cycle's mean speed.
FASTEST_MARGIN = 1.02
#: Sizing keeps the cycle within this factor of the fastest cycle's time.
SIZING_TIME_FACTOR = 1.5
#: Longest RK4 substep [s] of the shooting method (the KIOST heave mode is near -3 1/s).
RK4_MAX_STEP = 0.7
#: Gauss-Legendre points per collocation interval (order 2d). Degree 2 (order 4) passes the
#: CVODES re-simulation on every built-in vehicle at 100 and 200 intervals (largest final
#: position error 0.22 m, Seaglider's 1000 m cycle at 100 intervals; 1.5 mm for the KIOST
#: 250 m cycle) in about half the time of degree 3; degree 1 (the implicit midpoint rule)
#: is faster again but misses the check on Seaglider's 1000 m cycle at 100 intervals (11 m).
COLLOCATION_DEGREE = 2
#: When the default degree's cycle fails the re-simulation check, :func:`solve_cycle` solves
#: it once more at this degree, from the failed cycle (Seaglider's sizing for 0.88 kn at
#: 500 m and 100 intervals misses by 4.6 m at degree 2, passes at degree 3).
FALLBACK_DEGREE = 3
MAX_DEGREE = 6
#: Intervals of the CLI's cycle problems when ``--intervals`` is not given.
DEFAULT_INTERVALS = 100
#: A cycle that still fails the re-simulation check at :data:`FALLBACK_DEGREE` is solved
#: once more on this many times the intervals, when the grid is not the user's (Seaglider's
#: sizing for 0.8 kn at 1000 m misses by 3.3 m at 100 intervals: about 80 s an interval).
GRID_REFINEMENT = 2


def check_degree(degree) -> int:
    """The collocation degree, or :class:`InputError` naming the allowed range."""
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) \
            or not 1 <= degree <= MAX_DEGREE:
        raise InputError(f"--degree {degree}: must be an integer from 1 to {MAX_DEGREE}")
    return int(degree)

#: Actuator states of the OCP (the rudder is held at zero: the cycle is flown straight).
OCP_ACTUATOR_STATES = VarSet([
    Var("rp1", "m", scale=0.05, description="moving-mass position, forward positive"),
    Var("dV", "m^3", scale=1e-3, description="bladder volume relative to neutral, + lighter"),
    Var("energy", "J", 0.0, np.inf, 1e4, "pump energy used"),
])
#: Controls of the OCP: rates, so that every actuator limit is a smooth constraint.
OCP_CONTROLS = VarSet([
    Var("rp1_rate", "m/s", scale=2e-3, description="moving-mass velocity"),
    Var("q_pump", "m^3/s", 0.0, np.inf, 1e-5, "pump flow into the bladder"),
    Var("q_valve", "m^3/s", 0.0, np.inf, 1e-5, "valve flow out of the bladder"),
])
#: Parameters of the problem (beside the vehicle's), passed at solve time.
PROBLEM_PARAMS = VarSet([
    Var("depth", "m", description="bottom of the depth band"),
    Var("top_depth", "m", description="top of the depth band"),
    Var("target_speed", "m/s", description="required mean (energy) or straight-leg (sizing) "
                                           "horizontal speed"),
    Var("energy_budget", "J", description="energy per cycle (range)"),
    Var("time_budget", "s", description="longest cycle time"),
])
#: Path constraints g(x, u) >= 0, each normalised, with the limit each one expresses.
PATH_LIMITS = ("pitch_limit", "pitch_limit", "aoa_limit", "aoa_limit", "moving_mass_travel",
               "moving_mass_travel", "ballast_capacity", "ballast_capacity",
               "moving_mass_speed", "moving_mass_speed", "pump_flow", "pump_power",
               "valve_flow", "depth_band", "depth_band")


#: Normalising scale of each box limit in :meth:`CycleProblem.path` (a parameter's name or m).
BOX_SCALE = {"theta": "pitch_limit", "rp1": "travel", "dV": "ballast_capacity",
             "z": 100.0, "rp1_rate": "moving_mass_speed", "q_pump": "pump_cap",
             "q_valve": "valve_flow"}


def phase_grid(n: int, ratio: float | None = None) -> np.ndarray:
    """Fractions of a phase's duration for its n intervals, finer at both ends.

    The turns (inflections) sit at the ends of each phase, where the pitch swings within
    seconds; the straight leg in the middle needs less resolution. Interval k gets a weight
    1 + (ratio - 1) sin(pi (k + 1/2) / n): the middle ones are ``ratio`` times the end ones.
    The default ratio, max(1, 200 / n), keeps the shortest interval near a fiftieth of a
    phase whatever n (finer grids need no clustering, and tiny end intervals slow IPOPT).
    """
    if ratio is None:
        ratio = max(1.0, 200.0 / n)
    w = 1 + (ratio - 1) * np.sin(np.pi * (np.arange(n) + 0.5) / n)
    return w / w.sum()


def time_grid(T: np.ndarray, N: int, n1: int) -> np.ndarray:
    """Node times [s] of a two-phase cycle of durations T = (T1, T2)."""
    t1 = np.concatenate([[0.0], np.cumsum(T[0] * phase_grid(n1))])
    t2 = T[0] + np.cumsum(T[1] * phase_grid(N - n1))
    return np.concatenate([t1, t2])


@dataclass(frozen=True)
class CycleProblem:
    """A dive-climb cycle problem.

    Parameters
    ----------
    model : GliderModel
    objective : {"speed", "energy", "range", "sizing"}
        ``speed``: maximise x(T)/T. ``energy``: minimise E(T)/x(T) with x(T)/T >= target.
        ``range``: maximise x(T) with E(T) <= energy budget and T <= time budget (the
        distance grows without bound in time, so the CLI defaults the budget to 1 h).
        ``sizing``: minimise the bladder capacity C, with the vehicle's pump (the flow the
        schedule uses at most is reported as the pump flow it needs), with the horizontal
        speed >= target on average over the straight parts (the middle half of the depth
        band).
    dof : {"3dof", "6dof"}
    """

    model: GliderModel
    objective: str = "speed"
    dof: str = "3dof"

    def __post_init__(self):
        if self.objective not in OBJECTIVES:
            raise InputError(f"--objective {self.objective}: must be one of "
                             f"{', '.join(OBJECTIVES[:3])} (or --problem sizing)")

    @cached_property
    def dynamics(self) -> GliderDynamics:
        return GliderDynamics(self.model, self.dof)

    @cached_property
    def states(self) -> VarSet:
        return VarSet([*self.dynamics.rigid, *OCP_ACTUATOR_STATES])

    @property
    def controls(self) -> VarSet:
        return OCP_CONTROLS

    @property
    def params(self) -> VarSet:
        return self.model.params

    # -- symbolic pieces -------------------------------------------------------------------
    def rhs(self, x: SimpleNamespace, u: SimpleNamespace, p: SimpleNamespace):
        """State rates of the OCP model (dict by state name), SI.

        Rigid body from :meth:`GliderDynamics.rigid_rhs`; rp1' = rp1_rate,
        dV' = q_pump - q_valve, E' = rho g z q_pump / eta (the pump's electrical power).
        """
        a = SimpleNamespace(rp1=x.rp1, dV=x.dV, rudder=0.0)
        rates, _ = self.dynamics.rigid_rhs(x, a, p)
        rates["rp1"] = u.rp1_rate
        rates["dV"] = u.q_pump - u.q_valve
        rates["energy"] = p.rho * p.g * ca.fmax(x.z, 0.0) * u.q_pump / p.pump_efficiency
        return rates

    @cached_property
    def f(self) -> ca.Function:
        """f(x, u, p) -> x_dot, SI."""
        xs, x = self.states.sym("x")
        us, u = self.controls.sym("u")
        ps, p = self.params.sym("p")
        return ca.Function("f_cycle", [xs, us, ps], [self.states.stack(self.rhs(x, u, p))],
                           ["x", "u", "p"], ["xdot"])

    @cached_property
    def f_tau(self) -> ca.Function:
        """Time-scaled rates dt * f(x, u, p) on tau in [0, 1], p_ext = [p; dt]."""
        xs = ca.SX.sym("x", len(self.states))
        us = ca.SX.sym("u", len(self.controls))
        pe = ca.SX.sym("pe", len(self.params) + 1)
        return ca.Function("f_tau", [xs, us, pe], [pe[-1] * self.f(xs, us, pe[:-1])],
                           ["x", "u", "p"], ["xdot"])

    def box(self, p, capacity, pump_cap, prob) -> dict[str, tuple]:
        """Limits that bound one state or control each: name -> (lower, upper), SI.

        Pitch |theta| <= pitch limit, the moving-mass travel, the bladder volume between the
        ``capacity`` limits, the depth band, the moving-mass speed, the pump flow up to
        ``pump_cap`` and the valve flow. The NLP imposes them as bounds of its variables at
        the nodes (no constraint rows; in sizing the bladder volume stays a row, its capacity
        being a variable); :meth:`path` states them all as normalised constraints.
        """
        lo_v, hi_v = capacity
        return {"theta": (-p.pitch_limit, p.pitch_limit),
                "rp1": (p.moving_mass_travel_min, p.moving_mass_travel_max),
                "dV": (lo_v, hi_v),
                "z": (prob.top_depth, prob.depth),
                "rp1_rate": (-p.moving_mass_speed, p.moving_mass_speed),
                "q_pump": (0.0, pump_cap),
                "q_valve": (0.0, p.valve_flow)}

    def nonlinear_path(self, x, u, p):
        """Path constraints that couple variables (all >= 0): the angle of attack within
        +-aoa_limit (|w| <= tan(aoa) u) and the pump's power rho g z Q <= P_max."""
        ta = ca.tan(p.aoa_limit)
        dp = p.rho * p.g * ca.fmax(x.z, 0.0)
        return [(ta * x.u - x.w) / (ta * 0.5), (ta * x.u + x.w) / (ta * 0.5),
                1 - dp * u.q_pump / p.pump_max_power]

    def path(self, x, u, p, capacity, pump_cap, prob):
        """Every path constraint (all >= 0), normalised, in the order of :data:`PATH_LIMITS`.

        The box limits of :meth:`box` as (upper - v) / s and (v - lower) / s beside
        :meth:`nonlinear_path`; the verification checks the re-simulation against these.
        """
        box = self.box(p, capacity, pump_cap, prob)
        val = {**vars(x), **vars(u)}
        scale = {"travel": p.moving_mass_travel_max - p.moving_mass_travel_min,
                 "pump_cap": pump_cap}

        def both(name):
            s = BOX_SCALE[name]
            if isinstance(s, str):
                s = scale[s] if s in scale else getattr(p, s)
            lo, hi = box[name]
            return [(hi - val[name]) / s, (val[name] - lo) / s]

        aoa_lo, aoa_hi, power = self.nonlinear_path(x, u, p)
        th, travel, vol, speed = (both(n) for n in ("theta", "rp1", "dV", "rp1_rate"))
        return [*th, aoa_lo, aoa_hi, *travel, *vol, *speed,
                both("q_pump")[0], power, both("q_valve")[0], *both("z")[::-1]]


class MultipleShooting:
    """Multiple shooting with RK4 (``substeps`` per interval), the stages mapped."""

    name = "shooting"

    def __init__(self, intervals: int = 200, substeps: int = 8):
        if intervals < 10 or intervals % 2:
            raise InputError(f"--intervals {intervals}: must be an even number >= 10")
        self.intervals, self.substeps = int(intervals), int(substeps)

    def defects(self, problem: CycleProblem, X, U, Pext):
        """Continuity constraints X_{k+1} - F(X_k, U_k), scaled; no extra variables."""
        F = rk4_step(problem.f_tau, 1.0, self.substeps).map(self.intervals)
        return X[:, 1:] - F(X[:, :-1], U, Pext), None

    def extra(self, problem: CycleProblem):
        return 0

    @staticmethod
    def collocated(problem: CycleProblem) -> list[int]:
        """No state has interior unknowns."""
        return []

    def stage(self, problem: CycleProblem) -> ca.Function:
        """(x_k, [], u_k, [p; h]) -> (no residuals, x at the interval's end), SI: the RK4
        substeps, in the signature of :meth:`Collocation.stage`."""
        F = rk4_step(problem.f_tau, 1.0, self.substeps)
        xk, uk = ca.SX.sym("xk", F.size1_in(0)), ca.SX.sym("uk", F.size1_in(1))
        zk, pk = ca.SX.sym("zk", 0), ca.SX.sym("pk", F.size1_in(2))
        return ca.Function("rk4_stage", [xk, zk, uk, pk], [ca.SX(0, 1), F(xk, uk, pk)])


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
    """

    name = "collocation"

    def __init__(self, intervals: int = 200, degree: int = COLLOCATION_DEGREE,
                 scheme: str = "legendre"):
        if intervals < 10 or intervals % 2:
            raise InputError(f"--intervals {intervals}: must be an even number >= 10")
        self.intervals, self.degree, self.scheme = int(intervals), check_degree(degree), scheme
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


@dataclass
class CycleResult:
    """An optimal cycle with its status and its re-simulation check.

    ``status``: ``"ok"``, ``"infeasible"``, ``"solver_failed"`` or ``"verification_failed"``.
    Numbers other than the diagnosis are only meaningful with ``"ok"``; :meth:`to_dict`
    drops them otherwise.
    """

    status: str
    objective: str
    message: str = ""
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    X: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    U: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    states: VarSet | None = None
    cycle_time: float = math.nan
    distance: float = math.nan
    energy: float = math.nan
    max_constraint_violation: float = math.nan
    resim_final_error: float = math.nan
    iterations: int = 0
    solve_time: float = 0.0
    capacity: float = math.nan
    pump_flow: float = math.nan
    rho: float = math.nan
    objective_value: float = math.nan
    w_opt: np.ndarray | None = None
    dual: dict | None = None
    #: the vehicle and problem parameters it was solved for (SI)
    p: np.ndarray | None = None
    q: np.ndarray | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def mean_horizontal_speed(self) -> float:
        return self.distance / self.cycle_time

    def x(self, name: str) -> np.ndarray:
        """A state's time series (SI)."""
        return self.X[self.states.index(name)]

    def to_dict(self) -> dict[str, object]:
        """The CLI's JSON object."""
        out: dict[str, object] = {"status": self.status, "objective": self.objective,
                                  "message": self.message}
        if not self.ok and self.status != "verification_failed":
            return out
        out.update({
            "cycle_time_s": self.cycle_time,
            "horizontal_distance_m": self.distance,
            "mean_horizontal_speed_kn": mps_to_kn(self.mean_horizontal_speed),
            "energy_j": self.energy,
            "energy_per_km_j": self.energy / (self.distance / 1000.0),
            "max_constraint_violation": self.max_constraint_violation,
            "resim_final_error": self.resim_final_error,
            "iterations": self.iterations,
            "solve_time_s": self.solve_time,
        })
        if self.objective == "sizing":
            out["bladder_capacity_l"] = m3_to_l(self.capacity)
            out["pump_flow_ccs"] = m3_to_cc(self.pump_flow)
        return out

    def columns(self) -> dict[str, np.ndarray]:
        """The schedule as named columns with units (CSV)."""
        u = np.hstack([self.U, self.U[:, -1:]])
        th, uu, ww = self.x("theta"), self.x("u"), self.x("w")
        xdot = uu * np.cos(th) + ww * np.sin(th)
        zdot = -uu * np.sin(th) + ww * np.cos(th)
        return {
            "time_s": self.t,
            "pump_flow_ccs": m3_to_cc(u[OCP_CONTROLS.index("q_pump")]),
            "valve_flow_ccs": m3_to_cc(u[OCP_CONTROLS.index("q_valve")]),
            "ballast_volume_l": m3_to_l(self.x("dV")),
            "moving_mass_m": self.x("rp1"),
            "moving_mass_rate_mps": u[OCP_CONTROLS.index("rp1_rate")],
            "pitch_deg": np.rad2deg(th),
            "aoa_deg": np.rad2deg(np.arctan2(ww, uu)),
            "depth_m": self.x("z"),
            "x_m": self.x("x"),
            "speed_mps": np.hypot(uu, ww),
            "horizontal_speed_mps": xdot,
            "vertical_speed_mps": zdot,
            "horizontal_speed_kn": xdot / KNOT,
            "energy_j": self.x("energy"),
        }


class CycleOptimizer:
    """IPOPT on a transcribed cycle problem, built once.

    Parameters
    ----------
    problem : CycleProblem
    method : MultipleShooting or Collocation
    ipopt_options : dict, optional
    """

    def __init__(self, problem: CycleProblem, method: MultipleShooting | Collocation,
                 ipopt_options: dict | None = None):
        self.problem = problem
        self.method = method
        self._ipopt_options = ipopt_options or {}
        self.last_solution: dict | None = None
        t0 = time.perf_counter()
        self._build()
        self.build_time = time.perf_counter() - t0

    # -- NLP ---------------------------------------------------------------------------------
    def _build(self) -> None:
        pr, meth = self.problem, self.method
        N = meth.intervals
        n1 = N // 2
        nx, nu, npar = len(pr.states), len(pr.controls), len(pr.params)
        sx, su = pr.states.scale, pr.controls.scale
        sizing = pr.objective == "sizing"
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
        f1, f2 = phase_grid(n1), phase_grid(N - n1)
        dt = ca.horzcat(T1 * ca.DM(f1).T, T2 * ca.DM(f2).T)
        Pext = ca.vertcat(ca.repmat(P, 1, N), dt)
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
        # path constraints at every node (the last node with the last control)
        xs, x = pr.states.sym("x")
        us, u = pr.controls.sym("u")
        ps, p = pr.params.sym("p")
        qs, prob = PROBLEM_PARAMS.sym("q")
        cap_s = ca.SX.sym("cap", 2)  # [capacity C, pump flow cap]
        # the box limits are bounds of the node variables (bounds(p, q)); the rows left are
        # the coupled limits, and in sizing the bladder volume, whose capacity is a variable
        rows = [i for i, n in enumerate(PATH_LIMITS) if n in ("aoa_limit", "pump_power")
                or (sizing and n == "ballast_capacity")]
        full = pr.path(x, u, p, (-0.5 * cap_s[0], 0.5 * cap_s[0]), cap_s[1], prob)
        h = ca.vertcat(*[full[i] for i in rows])
        hnode = ca.Function("path", [xs, us, ps, cap_s, qs], [h])
        hf = hnode.map(N + 1)
        cap = self._capacity(P, Ks[0] if sizing else None)
        Ulast = ca.horzcat(U, U[:, -1])
        H = hf(X, Ulast, ca.repmat(P, 1, N + 1), ca.repmat(cap, 1, N + 1),
               ca.repmat(Q, 1, N + 1))
        g_list.append(ca.vec(H))
        n_path = H.numel()
        # boundary conditions
        st = pr.states
        qn = PROBLEM_PARAMS
        top, bottom = Q[qn.index("top_depth")], Q[qn.index("depth")]
        bnd = [(X[st.index("z"), 0] - top) / 100, (X[st.index("z"), n1] - bottom) / 100,
               (X[st.index("z"), N] - top) / 100, X[st.index("x"), 0] / 100,
               X[st.index("energy"), 0] / 1e4]
        # every state but position and energy is periodic; not the heading: with the rudder
        # at zero and the sway, roll and yaw rates periodic, psi(T) = psi(0) follows, and
        # stating it again makes the equality Jacobian rank deficient (IPOPT then fails)
        periodic = [n for n in st.names if n not in ("x", "z", "energy", "y", "psi")]
        if pr.dof == "6dof":
            bnd += [X[st.index("y"), 0] / 100, X[st.index("psi"), 0]]
        for n in periodic:
            i = st.index(n)
            bnd.append((X[i, N] - X[i, 0]) / sx[i])
        g_list.append(ca.vertcat(*bnd))
        n_eq += len(bnd)
        n_bnd = len(bnd)
        # objective and problem-specific constraints
        dist = X[st.index("x"), N]
        energy = X[st.index("energy"), N]
        Ttot = T1 + T2
        extra_g, extra_lo, extra_hi = [], [], []
        tgt = Q[qn.index("target_speed")]
        if pr.objective == "speed":
            J = -dist / Ttot
        elif pr.objective == "energy":
            J = energy / dist  # J/m
            extra_g.append(dist / Ttot - tgt)
            extra_lo.append(0.0)
            extra_hi.append(np.inf)
        elif pr.objective == "range":
            J = -dist / 1000.0
            extra_g.append((Q[qn.index("energy_budget")] - energy) / 1e4)
            extra_lo.append(0.0)
            extra_hi.append(np.inf)
        else:  # sizing
            # Ks[1] is fixed at zero by its bounds; the small time term picks the quickest
            # of the cycles that need the least capacity (time is otherwise free)
            J = Ks[0] + 1e-2 * Ks[1] ** 2 + 1e-2 * Ttot / 1000.0
            # straight legs: the middle half of the depth band, smoothly (5 m sigmoids), so
            # that the turns may take what depth they need at both ends
            z = X[st.index("z"), :]
            za = top + 0.25 * (bottom - top)
            zb = top + 0.75 * (bottom - top)
            inside = 1 / (1 + ca.exp(-(z - za) / 5.0)) / (1 + ca.exp(-(zb - z) / 5.0))
            th, uu, ww = (X[st.index(n), :N] for n in ("theta", "u", "w"))
            uh = uu * ca.cos(th) + ww * ca.sin(th)
            wgt = inside[:N] * dt
            # the mean horizontal speed over the straight legs (one well-posed constraint;
            # a node-wise bound is degenerate at the optimum) at least the target, stated as
            # sum (u_h - target) w >= 0 (per 1000 s): a sum of node terms, so that its Hessian
            # stays sparse (the quotient sum(u_h w) / sum(w) couples every node with every
            # other: a dense block of ~800^2 that cost 25 s to build and slowed MUMPS 5x)
            extra_g.append(ca.sum2((uh - tgt) * wgt) / (tgt * 1000.0))
            extra_lo.append(0.0)
            extra_hi.append(np.inf)
        extra_g.append((Q[qn.index("time_budget")] - Ttot) / 1000.0)
        extra_lo.append(0.0)
        extra_hi.append(np.inf)
        # light regularisation: smooth controls, no simultaneous pump and valve
        dU = Us[:, 1:] - Us[:, :-1]
        J = J + 1e-6 * ca.sumsqr(dU) + 1e-6 * ca.sum2(Us[OCP_CONTROLS.index("q_valve"), :]
                                                     * Us[OCP_CONTROLS.index("q_pump"), :])
        parts = [ca.vec(Xs), ca.vec(Us)] + ([ca.vec(Zs)] if Zs is not None else []) + [Ts]
        if sizing:
            parts.append(Ks)
        w = ca.vertcat(*parts)
        g = ca.vertcat(*g_list, *[ca.vec(e) for e in extra_g])
        self._n_eq, self._n_path = n_eq, n_path
        # bounds in the order of g: defects (and collocation residuals), path, boundary, extra
        self.lbg = np.concatenate([np.zeros(n_eq - n_bnd), np.zeros(n_path),
                                    np.zeros(n_bnd), np.asarray(extra_lo, float)])
        self.ubg = np.concatenate([np.zeros(n_eq - n_bnd), np.full(n_path, np.inf),
                                    np.zeros(n_bnd), np.asarray(extra_hi, float)])
        self.layout = {"N": N, "n1": n1, "nx": nx, "nu": nu, "nz": nz, "sizing": sizing}
        #: (lbx, ubx) = bounds_function(p, q): the scaled variables' bounds, symbolic in p, q
        self.bounds_function = self._bounds_function(ps, qs, sizing)
        pq = ca.vertcat(P, Q)
        self._derivatives: dict[str, ca.Function] = {}
        # f and g as one MX function of mapped SX stages: cheap to build and to hand to
        # nlpsol (an expanded SX copy of the whole NLP costs about 1 s per solver built)
        self.nlp_function = ca.Function("cycle_nlp", [w, pq], [J, g], ["x", "p"], ["f", "g"])
        # the derivatives are assembled from the stages' (_stage_derivatives): for
        # collocation and for the RK4 substeps of shooting, whose MX Hessian over the whole
        # NLP costs about 2 s per evaluation at 40 intervals
        n_mapped = n_eq - n_bnd + n_path
        rest = ca.Function("cycle_rest", [w, pq], [J, g[n_mapped:]]).expand()
        self._derivatives = self._stage_derivatives(hnode, rest, n_mapped)
        self.nlp = self.nlpsol("cycle", {**COLD_OPTIONS, **self._ipopt_options})
        self._w_sym = w
        self._fun_outputs = ca.Function("outs", [w, P, Q], [dist, energy, Ttot, J])

    def _capacity(self, P, k0=None):
        """[bladder capacity C, pump-flow cap] of the path rows: the vehicle's, or in sizing
        the free capacity 1e-3 k0 (k0 its scaled variable) with the vehicle's pump, whose
        flow the schedule uses at most is reported as the pump flow it needs."""
        pn = self.problem.params
        c = P[pn.index("ballast_capacity")] if k0 is None else 1e-3 * k0
        return ca.vertcat(c, P[pn.index("pump_flow")])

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

    def _stage_derivatives(self, hnode: ca.Function, rest: ca.Function,
                           n_mapped: int) -> dict[str, ca.Function]:
        """IPOPT's derivative functions of the NLP, assembled stage by stage.

        The Lagrangian is a sum over intervals (collocation residuals and defects, or the RK4
        substeps of shooting) and nodes
        (path rows) of small functions of their own variables, plus a few global terms
        (objective, boundary and budget rows). Each small function is differentiated once
        in SX and mapped; its Jacobian and Hessian entries are scattered to their global
        places (Hessian entries that several stages share, such as the phase durations',
        summed). This gives the same matrices as AD of the whole expanded NLP (a test
        checks it) and builds in a fraction of its time.
        """
        pr, meth, L = self.problem, self.method, self.layout
        N, n1, nx, nu, nz = L["N"], L["n1"], L["nx"], L["nu"], L["nz"]
        F = self.nlp_function
        nw, ng, npar = F.size1_in(0), F.size_out(1)[0], len(pr.params)
        sx, su = pr.states.scale, pr.controls.scale
        zsc = np.tile(sx[meth.collocated(pr)], getattr(meth, "degree", 0))
        offU, offZ = nx * (N + 1), nx * (N + 1) + nu * N
        offT = offZ + nz * N
        # one interval in scaled variables: e = [residuals / z scale; -x_end / x scale]
        xs, zs, us = ca.SX.sym("xs", nx), ca.SX.sym("zs", nz), ca.SX.sym("us", nu)
        ts, frac, P = ca.SX.sym("ts"), ca.SX.sym("frac"), ca.SX.sym("P", npar)
        R, xend = meth.stage(pr)(xs * sx, zs * zsc, us * su, ca.vertcat(P, 1000 * ts * frac))
        e = ca.vertcat(R / zsc, -xend / sx) if nz else -xend / sx
        v = ca.vertcat(xs, zs, us, ts)
        lam = ca.SX.sym("lam", e.numel())
        He = ca.triu(ca.hessian(ca.dot(lam, e), v)[0])
        Je = ca.jacobian(e, v)
        stage_j = ca.Function("stage_j", [xs, zs, us, ts, frac, P], [Je.nz[:]]).map(N)
        stage_h = ca.Function("stage_h", [xs, zs, us, ts, frac, P, lam], [He.nz[:]]).map(N)
        # one node's path rows; in sizing the capacity variable enters them
        sizing = L["sizing"]
        kk = ca.SX.sym("kk", 1 if sizing else 0)
        Q = ca.SX.sym("Q", len(PROBLEM_PARAMS))
        cap = self._capacity(P, kk[0] if sizing else None)
        h = hnode(xs * sx, us * su, P, cap, Q)
        vn = ca.vertcat(xs, us, kk)
        mu = ca.SX.sym("mu", h.numel())
        Hh = ca.triu(ca.hessian(ca.dot(mu, h), vn)[0])
        Jh = ca.jacobian(h, vn)
        ks = [kk] if sizing else []  # no empty input: its broadcast breaks generated C
        node_j = ca.Function("node_j", [xs, us, P, Q, *ks], [Jh.nz[:]]).map(N + 1)
        node_h = ca.Function("node_h", [xs, us, P, Q, mu, *ks], [Hh.nz[:]]).map(N + 1)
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
        fr = ca.DM(np.concatenate([phase_grid(n1), phase_grid(N - n1)])).T
        Pv, Qv = pq[:npar], pq[npar:]
        lam_e = ca.vertcat(ca.reshape(lam_g[nx * N:nx * N + nz * N], nz, N),
                           ca.reshape(lam_g[:nx * N], nx, N))
        Kk = [w[offT + 2]] if sizing else []
        mu_v = ca.reshape(lam_g[nx * N + nz * N:n_mapped], nh, N + 1)
        Ul = ca.horzcat(Us, Us[:, -1])
        Jst, Hst = (stage_j(Xs[:, :N], Zs, Us, Tk, fr, Pv),
                    stage_h(Xs[:, :N], Zs, Us, Tk, fr, Pv, lam_e))
        Jnd, Hnd = node_j(Xs, Ul, Pv, Qv, *Kk), node_h(Xs, Ul, Pv, Qv, mu_v, *Kk)
        Jrs, Hrs = rest_j(w, pq), rest_h(w, pq, lam_f, lam_g[n_mapped:])
        # Jacobian: stage blocks, the defects' identity in x_{k+1}, path blocks, the rest
        r1, c1 = scatter(Je.sparsity(), row_e, col_v)
        r3, c3 = scatter(Jh.sparsity(), row_n, col_n)
        r4, c4 = (np.array(a, dtype=int) for a in J_rest.sparsity().get_triplet())
        jac = assemble(np.concatenate([r1, np.arange(nx * N), r3, r4 + n_mapped]),
                       np.concatenate([c1, nx + np.arange(nx * N), c3, c4]), (ng, nw),
                       ca.vertcat(ca.vec(Jst), ca.DM.ones(nx * N), ca.vec(Jnd), Jrs))
        # Hessian (upper triangle): entries shared by several blocks are summed
        r1, c1 = scatter(He.sparsity(), col_v, col_v)
        r3, c3 = scatter(Hh.sparsity(), col_n, col_n)
        r4, c4 = (np.array(a, dtype=int) for a in H_rest.sparsity().get_triplet())
        rr, cc = np.concatenate([r1, r3, r4]), np.concatenate([c1, c3, c4])
        hess = assemble(np.minimum(rr, cc), np.maximum(rr, cc), (nw, nw),
                        ca.vertcat(ca.vec(Hst), ca.vec(Hnd), Hrs))
        return {
            "grad_f": grad_f,
            "jac_g": ca.Function("nlp_jac_g", [w, pq], [F(w, pq)[1], jac], ["x", "p"],
                                 ["g", "jac_g_x"]),
            "hess_lag": ca.Function("nlp_hess_l", [w, pq, lam_f, lam_g], [hess],
                                    ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
        }

    def nlpsol(self, name: str, options: dict | None = None,
               plugin: str = "ipopt") -> ca.Function:
        """An ``nlpsol`` on the NLP (f and g as one MX function of the mapped stages) with
        :data:`IPOPT_OPTIONS` updated by ``options``.

        The derivative functions (gradient, constraint Jacobian, Lagrangian Hessian) are
        generated once, by the first solver, and reused by every later one (a warm-start, a
        tight-tolerance or a code-generation solver), so that those cost milliseconds to
        build and take the same numbers as the first.
        """
        opts = {**IPOPT_OPTIONS, **(options or {})} if plugin == "ipopt" else dict(options or {})
        opts.update(self._derivatives)
        solver = ca.nlpsol(name, plugin, self.nlp_function, opts)
        if not self._derivatives:
            self._derivatives = {key: solver.get_function(fname) for key, fname in
                                 (("grad_f", "nlp_grad_f"), ("jac_g", "nlp_jac_g"),
                                  ("hess_lag", "nlp_hess_l"))}
        return solver

    # -- helpers -----------------------------------------------------------------------------
    def _unpack(self, wopt: np.ndarray):
        L = self.layout
        N, nx, nu, nz = L["N"], L["nx"], L["nu"], L["nz"]
        i = 0
        Xs = wopt[i:i + nx * (N + 1)].reshape((N + 1, nx)).T
        i += nx * (N + 1)
        Us = wopt[i:i + nu * N].reshape((N, nu)).T
        i += nu * N
        i += nz * N
        T = 1000.0 * wopt[i:i + 2]
        i += 2
        K = wopt[i:i + 2] * np.array([1e-3, 1e-5]) if L["sizing"] else None
        X = Xs * self.problem.states.scale[:, None]
        U = Us * self.problem.controls.scale[:, None]
        return X, U, T, K

    def initial_guess(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Scaled initial guess x0 of the NLP from the steady glides (:meth:`steady_guess`)."""
        return self._pack_guess(*self.steady_guess(p, q))

    def _pack_guess(self, X, U, T, K=None, Z=None) -> np.ndarray:
        pr = self.problem
        N = self.layout["N"]
        Xs = X / pr.states.scale[:, None]
        Us = U / pr.controls.scale[:, None]
        parts = [Xs.T.ravel(), Us.T.ravel()]
        if self.layout["nz"]:
            if Z is None:
                Z = np.tile(Xs[self.method.collocated(pr), :-1], (self.method.degree, 1))
            parts.append(Z.T.ravel())
        parts.append(np.asarray(T) / 1000.0)
        if self.layout["sizing"]:
            parts.append(np.asarray(K) / np.array([1e-3, 1e-5]))
        out = np.concatenate(parts)
        assert out.size == self._w_sym.numel(), (out.size, self._w_sym.numel(), N)
        return out

    def resample(self, start: CycleResult):
        """(X, U, T, K) of a solved cycle on this optimizer's grid.

        The same grid passes through; another one (a coarser cycle refined) is interpolated
        phase by phase: the states linearly at the new nodes, the piecewise-constant controls
        by the interval that holds each new interval's midpoint.
        """
        N, n1 = self.layout["N"], self.layout["n1"]
        ns = start.X.shape[1] - 1
        t1 = start.t[ns // 2]
        T = np.array([t1, start.cycle_time - t1])
        K = np.array([start.capacity, 0.0])
        if ns == N:
            return start.X, start.U, T, K
        t = time_grid(T, N, n1)
        X = np.vstack([np.interp(t, start.t, row) for row in start.X])
        k = np.searchsorted(start.t, 0.5 * (t[1:] + t[:-1]), side="right") - 1
        return X, start.U[:, np.clip(k, 0, ns - 1)], T, K

    def _bounds_function(self, ps: ca.SX, qs: ca.SX, sizing: bool) -> ca.Function:
        """(lbx, ubx) of the scaled decision variables as a function of (p, q).

        The variables' own bounds intersected, at the nodes, with the box limits of
        :meth:`CycleProblem.box` (all but the bladder volume in sizing, where the capacity
        is a variable and the volume a constraint row).
        """
        pr, L = self.problem, self.layout
        N, nz = L["N"], L["nz"]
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
        t_max = 100.0  # phase durations, scaled by 1000 s
        if isinstance(self.method, MultipleShooting):
            # explicit RK4 is stable for h |lambda| < 2.8: cap the phases so that the longest
            # substep stays below RK4_MAX_STEP (an active cap shows in the result)
            t_max = self.method.substeps * RK4_MAX_STEP / phase_grid(L["n1"]).max() / 1000.0
        lo = [ca.repmat(lx, N + 1, 1), ca.repmat(lu, N, 1), ca.DM.ones(nz * N) * -np.inf,
              ca.DM([0.01, 0.01])]
        hi = [ca.repmat(ux, N + 1, 1), ca.repmat(uu, N, 1), ca.DM.ones(nz * N) * np.inf,
              ca.DM([t_max, t_max])]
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
                       time_budget: float = NO_TIME_BUDGET) -> np.ndarray:
        """The problem-parameter vector (SI)."""
        model = self.problem.model
        if target_speed is None:
            target_speed = model.design_speed
        rating = model.values["depth_rating"]
        if not top_depth + 10.0 <= depth <= rating:
            raise InputError(f"--depth {depth:g}: must be between {top_depth + 10:g} m and the "
                             f"vehicle's rating {rating:g} m")
        if not target_speed > 0:
            raise InputError(f"--target-speed-kn {mps_to_kn(target_speed):g}: must be > 0")
        if not energy_budget > 0:
            raise InputError(f"--energy-budget-j {energy_budget:g}: must be > 0")
        return PROBLEM_PARAMS.pack({"depth": depth, "top_depth": top_depth,
                                    "target_speed": target_speed,
                                    "energy_budget": energy_budget,
                                    "time_budget": time_budget})

    def steady_guess(self, p: np.ndarray, q: np.ndarray):
        """Initial guess: straight steady glides down and up (the steady-glide solver)."""
        pr = self.problem
        model = pr.model
        sg = SteadyGlide(model)
        qv = PROBLEM_PARAMS.unpack(q)
        N = self.layout["N"]
        n1 = self.layout["n1"]
        if pr.objective in ("energy", "sizing"):
            dive = sg.min_ballast(qv["target_speed"], 1.0, p, diagnose=False)
            if not dive.ok:
                dive = sg.max_speed(1.0, p)
        else:
            dive = sg.max_speed(1.0, p)
        if not dive.ok:
            raise InputError("no steady glide is admissible for this vehicle: nothing to start "
                             f"the cycle from ({dive.message})")
        climb = sg.state(-dive.x["m0"], glide_angle=-dive.x["xi"], p=p)
        if not climb.ok:
            climb = sg.max_speed(-1.0, p)
        rho = model.numeric(p).rho
        span = qv["depth"] - qv["top_depth"]
        T1, T2 = span / dive.vertical_speed, span / -climb.vertical_speed
        X = np.zeros((len(pr.states), N + 1))
        st = pr.states
        t = time_grid(np.array([T1, T2]), N, n1)
        for k in range(N + 1):
            g = dive if k <= n1 else climb
            X[st.index("theta"), k] = g.x["theta"]
            X[st.index("u"), k] = g.x["V"] * math.cos(g.x["alpha"])
            X[st.index("w"), k] = g.x["V"] * math.sin(g.x["alpha"])
            X[st.index("rp1"), k] = g.x["rp1"]
            X[st.index("dV"), k] = -g.x["m0"] / rho
        X[st.index("z")] = np.where(t <= T1, qv["top_depth"] + span * t / T1,
                                    qv["depth"] - span * (t - T1) / T2)
        X[st.index("x")] = np.where(t <= T1, dive.horizontal_speed * t,
                                    dive.horizontal_speed * T1 + climb.horizontal_speed * (t - T1))
        U = np.zeros((len(pr.controls), N))
        K = None
        if self.layout["sizing"]:
            K = np.array([2 * abs(dive.x["m0"]) / rho, 0.0])
        return X, U, np.array([T1, T2]), K

    def simulation_guess(self, p: np.ndarray, q: np.ndarray, pitch_deg: float | None = None):
        """Initial guess: one cycle of the sea-trial controller, simulated (3-DOF).

        The closed-loop simulation (:func:`~glider_ocp.simulation.simulate`) dives to the
        bottom of the band at ``pitch_deg`` (default: the pitch of the fastest steady glide,
        within 10 deg and the pitch limit); its deepest point splits the dive from the climb,
        the time series is interpolated onto the OCP grid, the depth is clipped to the band,
        and the controls are the simulated moving-mass rate and pump/valve flows.
        """
        from .simulation import simulate

        pr = self.problem
        model = pr.model
        qv = PROBLEM_PARAMS.unpack(q)
        pn = model.numeric(p)
        lim = rad_to_deg(pn.pitch_limit)
        if pitch_deg is None:
            best = SteadyGlide(model).max_speed(1.0, p)
            pitch_deg = abs(rad_to_deg(best.x["theta"])) if best.ok else 35.0
        pitch_deg = min(max(pitch_deg, 10.0), lim)
        sim = simulate(model, depth=qv["depth"], pitch_deg=pitch_deg, cycles=1, dt=0.1,
                       output_dt=1.0, p=p)
        if sim.status != "ok":
            raise InputError(f"the simulation for the initial guess failed: {sim.message}")
        c = sim.columns
        t, z = c["time_s"], c["depth_m"]
        below = np.nonzero(z >= qv["top_depth"])[0]
        i0, i2 = int(below[0]), int(below[-1])
        i1 = i0 + int(np.argmax(z[i0:i2 + 1]))
        T = np.array([t[i1] - t[i0], t[i2] - t[i1]])
        N, n1 = self.layout["N"], self.layout["n1"]
        tg = t[i0] + time_grid(T, N, n1)
        st = pr.states
        X = np.zeros((len(st), N + 1))
        src = {"x": c["x_m"] - c["x_m"][i0], "z": np.clip(z, qv["top_depth"], qv["depth"]),
               "theta": deg_to_rad(c["pitch_deg"]), "u": c["u_mps"], "w": c["w_mps"],
               "q": deg_to_rad(c["pitch_rate_deg_per_s"]), "rp1": c["moving_mass_m"],
               "dV": l_to_m3(c["ballast_volume_l"]),
               "energy": c["energy_j"] - c["energy_j"][i0]}
        for name, col in src.items():
            X[st.index(name)] = np.interp(tg, t, col)
        dt = np.diff(tg)
        U = np.zeros((len(pr.controls), N))
        U[OCP_CONTROLS.index("rp1_rate")] = np.diff(X[st.index("rp1")]) / dt
        ddv = np.diff(X[st.index("dV")]) / dt
        U[OCP_CONTROLS.index("q_pump")] = np.maximum(ddv, 0.0)
        U[OCP_CONTROLS.index("q_valve")] = np.maximum(-ddv, 0.0)
        K = None
        if self.layout["sizing"]:
            K = np.array([2 * float(np.max(np.abs(X[st.index("dV")]))), 0.0])
        return X, U, T, K

    # -- solve -------------------------------------------------------------------------------
    def solve(self, p: np.ndarray | None = None, q: np.ndarray | None = None,
              warm: bool = False, verify: bool = True,
              start: CycleResult | None = None, guess: str = "steady") -> CycleResult:
        """Solve for vehicle parameters ``p`` and problem parameters ``q`` (SI).

        The initial guess is the last solution (``warm``), a given cycle (``start``, e.g.
        the speed-optimal one on the same grid), or ``guess``: ``"steady"`` (straight steady
        glides, :meth:`steady_guess`) or ``"simulation"`` (a simulated cycle of the sea-trial
        controller, :meth:`simulation_guess`).
        """
        if guess not in GUESSES:
            raise InputError(f"--guess {guess}: must be one of {', '.join(GUESSES)}")
        pr = self.problem
        p = pr.model.p0 if p is None else np.asarray(p, float)
        q = self.problem_values() if q is None else np.asarray(q, float)
        lbx, ubx = self.bounds(p, q)
        args = {"p": np.concatenate([p, q]), "lbx": lbx, "ubx": ubx, "lbg": self.lbg,
                "ubg": self.ubg}
        if warm and self.last_solution is not None:
            args.update(x0=self.last_solution["x"], lam_x0=self.last_solution["lam_x"],
                        lam_g0=self.last_solution["lam_g"])
            solver = self._warm_solver
        elif start is not None and start.status in ("ok", "verification_failed"):
            args["x0"] = self._pack_guess(*self.resample(start))
            solver = self.nlp
        else:
            make = self.simulation_guess if guess == "simulation" else self.steady_guess
            args["x0"] = self._pack_guess(*make(p, q))
            solver = self.nlp
        t0 = time.perf_counter()
        sol = solver(**args)
        stats = solver.stats()
        iterations = int(stats.get("iter_count", 0))
        if not stats["success"] and solver is self.nlp and self._fallback_differs:
            # the cold solve's fast barrier strategy has no safeguard: repeat it monotone
            solver = self._fallback_solver
            sol = solver(**args)
            stats = solver.stats()
            iterations += int(stats.get("iter_count", 0))
        wall = time.perf_counter() - t0
        res = CycleResult(status="ok", objective=pr.objective, states=pr.states,
                          iterations=iterations, solve_time=wall,
                          rho=pr.model.numeric(p).rho, p=p.copy(), q=q.copy())
        if not stats["success"]:
            rs = stats["return_status"]
            res.status = "infeasible" if "Infeasible" in rs else "solver_failed"
            res.message = rs
            return res
        wopt = np.array(sol["x"]).ravel()
        self.last_solution = {"x": wopt, "lam_x": np.array(sol["lam_x"]).ravel(),
                      "lam_g": np.array(sol["lam_g"]).ravel()}
        X, U, T, K = self._unpack(wopt)
        N, n1 = self.layout["N"], self.layout["n1"]
        res.t = time_grid(T, N, n1)
        res.X, res.U = X, U
        res.cycle_time = float(T.sum())
        res.distance = float(X[pr.states.index("x"), -1])
        res.energy = float(X[pr.states.index("energy"), -1])
        res.objective_value = float(sol["f"])
        res.w_opt = wopt
        res.dual = {"lam_g": self.last_solution["lam_g"], "lam_x": self.last_solution["lam_x"]}
        if K is not None:
            res.capacity = float(K[0])
            res.pump_flow = float(np.max(U[OCP_CONTROLS.index("q_pump")]))
        else:
            res.capacity = float(pr.model.numeric(p).ballast_capacity)
            res.pump_flow = float(np.max(U[OCP_CONTROLS.index("q_pump")]))
        if verify:
            self.verify(res, p, q)
        return res

    @property
    def _fallback_differs(self) -> bool:
        """Does the fall-back change anything (not when the user fixed the barrier update)?"""
        return "ipopt.mu_strategy" not in self._ipopt_options

    @cached_property
    def _fallback_solver(self) -> ca.Function:
        return self.nlpsol("cycle_fallback", {**FALLBACK_OPTIONS, **self._ipopt_options})

    @cached_property
    def _warm_solver(self) -> ca.Function:
        # from a neighbouring optimum the adaptive barrier update needs a third of the
        # iterations of the monotone one (4 against 12 on the default cycle at degree 3,
        # K_D0 + 1 %)
        opts = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6,
                "ipopt.mu_strategy": "adaptive",
                "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_mult_bound_push": 1e-9,
                "ipopt.warm_start_slack_bound_push": 1e-9,
                # from a neighbouring optimum MUMPS's diagonal scaling pays: 0.15 s against
                # 0.2-0.5 s unscaled at 100 intervals (3-DOF), similar at 200 and in 6-DOF;
                # not its default (77), on which a 6-DOF re-solve at 200 intervals took 755 s
                # for one iteration
                "ipopt.linear_solver": "mumps", "ipopt.mumps_scaling": 1,
                "ipopt.max_wall_time": 30.0}
        opts.update(self._ipopt_options)
        return self.nlpsol("cycle_warm", opts)

    # -- verification ------------------------------------------------------------------------
    @cached_property
    def _cvodes(self) -> ca.Function:
        integ = cvodes_integrator(self.problem.f_tau, 1.0, name="cycle_cvodes")
        return integ.mapaccum("cycle_resim", self.layout["N"])

    @cached_property
    def _path_numeric(self) -> ca.Function:
        pr = self.problem
        xs, x = pr.states.sym("x")
        us, u = pr.controls.sym("u")
        ps, p = pr.params.sym("p")
        qs, prob = PROBLEM_PARAMS.sym("q")
        cap = ca.SX.sym("cap", 2)
        lohi = (-0.5 * cap[0], 0.5 * cap[0]) if self.layout["sizing"] else ballast_range(p)
        return ca.Function("path_n", [xs, us, ps, cap, qs],
                           [ca.vertcat(*pr.path(x, u, p, lohi, cap[1], prob))])

    def verify(self, res: CycleResult, p: np.ndarray, q: np.ndarray) -> None:
        """Re-simulate the controls with CVODES; record the errors; fail if they are large.

        ``resim_final_error``: largest |x| or |z| error at the end of the cycle [m].
        ``max_constraint_violation``: largest violation of a path constraint on the
        re-simulated nodes, as a fraction of its limit; above 1 % the schedule fails.
        """
        N = self.layout["N"]
        dt = np.diff(res.t)
        Pext = np.vstack([np.repeat(p[:, None], N, axis=1), dt[None, :]])
        Xr = np.array(self._cvodes(x0=res.X[:, 0], u=res.U, p=Pext)["xf"])
        Xr = np.hstack([res.X[:, :1], Xr])
        st = self.problem.states
        err = max(abs(Xr[st.index("x"), -1] - res.X[st.index("x"), -1]),
                  abs(Xr[st.index("z"), -1] - res.X[st.index("z"), -1]))
        cap = np.array([res.capacity, res.pump_flow if self.layout["sizing"]
                        else self.problem.model.numeric(p).pump_flow])
        Ul = np.hstack([res.U, res.U[:, -1:]])
        viol = 0.0
        for k in range(N + 1):
            h = np.array(self._path_numeric(Xr[:, k], Ul[:, k], p, cap, q)).ravel()
            viol = max(viol, float(np.max(-h)))
        res.resim_final_error = float(err)
        res.max_constraint_violation = max(viol, 0.0)
        tol = max(1.0, 1e-3 * abs(res.distance))
        if err > tol or viol > 1e-2:
            res.status = "verification_failed"
            res.message = (f"re-simulation with CVODES misses the optimum: final position error "
                           f"{err:.3g} m (tolerance {tol:.3g} m), largest constraint violation "
                           f"{viol:.3g}: refine --intervals or raise --degree")


def best_steady_glides(sg: SteadyGlide, p: np.ndarray) -> list:
    """The fastest admissible steady dive and climb (those that exist). A cycle's mean
    horizontal speed stays below the faster (they differ when the neutral point is off the
    bladder's middle, as on Seaglider)."""
    return [g for g in (sg.max_speed(1.0, p), sg.max_speed(-1.0, p)) if g.ok]


def diagnose_cycle(problem: CycleProblem, res: CycleResult, p: np.ndarray, q: np.ndarray,
                   best: CycleResult | None = None) -> str:
    """A user-facing reason for a failed cycle request, with the closest feasible value."""
    model = problem.model
    qv = PROBLEM_PARAMS.unpack(q)
    sg = SteadyGlide(model)
    tgt = qv["target_speed"]
    speeds = [g.horizontal_speed for g in best_steady_glides(sg, p)]
    steady_best = mps_to_kn(max(speeds)) if speeds else math.nan
    hint = ""
    if problem.dof == "6dof" and res.status in ("solver_failed", "infeasible"):
        # the uncontrolled lateral modes make the 6-DOF KKT system ill-conditioned (measured
        # on the default cycle: 100, 160 and 200 intervals solve)
        hint = ("; the 6-DOF cycle is the harder problem: try --model 3dof, or --intervals "
                "100 (the default) if you changed it")
    reach = ""
    if best is not None and best.ok:
        reach = (f"; the fastest cycle reaches a mean of "
                 f"{mps_to_kn(best.mean_horizontal_speed):.2f} kn: ask for at most that, "
                 "or lift the pitch or ballast limits")
    if problem.objective == "sizing":
        # the steady dive with the capacity free (it is what sizing chooses)
        free = np.array(p, float)
        free[model.params.index("ballast_capacity")] *= 100.0
        dive = sg.min_ballast(tgt, 1.0, free)
        if dive.ok:
            rho = model.numeric(p).rho
            steady = (f"a steady dive holds it with {abs(dive.x['m0']):.3g} kg "
                      f"({m3_to_l(abs(dive.x['m0']) / rho):.3g} L) of ballast")
        else:
            steady = f"steady dives: {dive.message}"
        if res.status == "solver_failed" or dive.ok:
            # not shown infeasible, or not for want of capacity: claim no more than known
            return (f"no sizing cycle found ({res.message}) although {steady}; the cycle is "
                    f"held within {qv['time_budget']:.0f} s (by default {SIZING_TIME_FACTOR:g} "
                    f"x the fastest cycle's time; a longer --time-budget-s may help){hint}")
        return (f"no bladder capacity holds {mps_to_kn(tgt):.2f} kn on the straight legs "
                f"within the pitch, angle-of-attack and moving-mass limits: "
                f"{sg.diagnose_target(tgt, 1.0, p)}")
    if problem.objective == "energy" and res.status == "solver_failed":
        # not shown infeasible: say what the steady glides say of the target, claim no more
        st = [sg.min_ballast(tgt, d, p, diagnose=False).ok for d in (1.0, -1.0)]
        steady = ("steady dives and climbs both reach it" if all(st) else
                  "a steady climb reaches it, a dive does not" if st[1] else
                  "a steady dive reaches it, a climb does not" if st[0] else
                  "neither a steady dive nor a climb reaches it")
        return (f"the energy cycle did not converge ({res.message}), so it is not known "
                f"whether a mean of {mps_to_kn(tgt):.2f} kn can be held ({steady}){reach}"
                f"{hint}")
    if problem.objective == "energy":
        msg = sg.min_ballast(tgt, 1.0, p)
        why = msg.message if not msg.ok else (
            "the inflections cost more time than the straight legs can make up")
        return (f"a mean horizontal speed of {mps_to_kn(tgt):.2f} kn is out of reach: {why}"
                f"{reach} (steady glide at best: {steady_best:.2f} kn)")
    tb, eb = qv["time_budget"], qv["energy_budget"]
    if best is not None and best.ok and res.status == "infeasible":
        # the budgets: the fastest cycle without them is a schedule known to fly; it fits
        # any budgets at least as large as its own time and energy
        need = []
        if best.cycle_time > tb:
            need.append(f"--time-budget-s {math.ceil(best.cycle_time)}")
        if problem.objective == "range" and best.energy > eb:
            need.append(f"--energy-budget-j {math.ceil(best.energy)}")
        if need:
            budgets = [f"{tb:.0f} s"] + ([f"{eb:.0f} J"] if problem.objective == "range"
                                         else [])
            return (f"no {problem.objective} cycle to {qv['depth']:g} m found within "
                    f"{' and '.join(budgets)}: the fastest cycle "
                    f"({mps_to_kn(best.mean_horizontal_speed):.2f} kn) takes "
                    f"{best.cycle_time:.0f} s and uses {best.energy:.0f} J of pump energy, so "
                    f"it flies with {' and '.join(need)} (a slower cycle may need less "
                    "energy; a shallower --depth needs less of both)")
    return (f"{problem.objective} cycle not found ({res.message}); the steady glide reaches "
            f"{steady_best:.2f} kn within the limits{hint}")


# -- CLI ------------------------------------------------------------------------------------
def add_optimize_arguments(parser, with_problem: bool = True) -> None:
    """Options of ``glider-ocp optimize`` (without ``--problem``: the cycle's options, which
    ``sensitivity`` shares)."""
    if with_problem:
        parser.add_argument("--problem", choices=("cycle", "sizing"), default="cycle",
                            help="cycle: best schedule; sizing: least bladder for the target "
                                 "speed")
    parser.add_argument("--objective", choices=("speed", "energy", "range"), default="speed",
                        help="for --problem cycle (default speed)")
    parser.add_argument("--depth", type=float, default=250.0, help="bottom of the cycle [m]")
    parser.add_argument("--top-depth", type=float, default=3.0,
                        help="top of the cycle [m] (default 3, below the surface layer)")
    parser.add_argument("--target-speed-kn", type=float, default=None,
                        help="mean (energy) or straight-leg (sizing) horizontal speed [kn] "
                             "(default: the vehicle's design speed)")
    parser.add_argument("--energy-budget-j", type=float, default=2e4,
                        help="pump energy per cycle for --objective range [J]")
    parser.add_argument("--time-budget-s", type=float, default=None,
                        help="longest cycle time [s] (default 3600 for range, else none)")
    parser.add_argument("--model", choices=("3dof", "6dof"), default="3dof")
    parser.add_argument("--method", choices=("shooting", "collocation"), default="collocation")
    parser.add_argument("--intervals", type=int, default=None,
                        help=f"intervals, even, >= 10 (default {DEFAULT_INTERVALS}; "
                             f"solved again on {GRID_REFINEMENT} x as many when the cycle "
                             "still fails the re-simulation check)")
    parser.add_argument("--degree", type=int, default=None,
                        help="collocation points per interval (Gauss-Legendre, order 2 x "
                             f"degree), 1 to {MAX_DEGREE} (default {COLLOCATION_DEGREE}; "
                             f"solved again at {FALLBACK_DEGREE} when that cycle fails the "
                             "re-simulation check; ignored by shooting)")
    parser.add_argument("--guess", choices=GUESSES, default="steady",
                        help="initial guess: straight steady glides, or a simulated cycle of "
                             "the sea-trial controller (default steady)")


def shooting_substeps(model: GliderModel, intervals: int, depth: float = 250.0,
                      max_step: float = RK4_MAX_STEP) -> int:
    """RK4 substeps per shooting interval that keep the step below ``max_step`` [s].

    The heave / short-period mode of a glider is fast (eigenvalues near -3 1/s for the KIOST
    glider), and explicit RK4 is stable only for h |lambda| < 2.8. The cycle time is
    estimated from the steady glide at full ballast and the engine's swing times.
    """
    sg = SteadyGlide(model).max_speed(1.0)
    w = sg.vertical_speed if sg.ok else 0.3
    v = model.values
    T = (2 * depth / max(w, 0.05) + v["ballast_capacity"] / v["pump_flow"]
         + v["ballast_capacity"] / v["valve_flow"])
    longest = 0.5 * T * float(phase_grid(intervals // 2).max())
    return max(2, math.ceil(1.5 * longest / max_step))  # 50 % margin on the estimate


def make_optimizer(model: GliderModel, objective: str, dof: str = "3dof",
                   method: str = "collocation", intervals: int = 200,
                   ipopt_options: dict | None = None,
                   depth_hint: float = 250.0,
                   degree: int | None = None) -> CycleOptimizer:
    """A built optimizer for one problem, transcription and solver.

    ``depth_hint`` [m] only sizes the RK4 substeps of the shooting method; ``degree`` is the
    collocation's (None: :data:`COLLOCATION_DEGREE`; checked whatever the method, although
    shooting has no use for it).
    """
    degree = check_degree(COLLOCATION_DEGREE if degree is None else degree)
    if method == "shooting":
        meth = MultipleShooting(intervals, shooting_substeps(model, intervals, depth_hint))
    else:
        meth = Collocation(intervals, degree)
    return CycleOptimizer(CycleProblem(model, objective, dof), meth, ipopt_options)


def refinement_steps(method: str, intervals: int, degree: int | None,
                     refine_grid: bool) -> list[tuple[int, int | None]]:
    """The finer transcriptions, (intervals, degree), to try in turn on a cycle that fails
    the re-simulation check: :data:`FALLBACK_DEGREE` when the collocation degree is the
    default (``degree`` None), then :data:`GRID_REFINEMENT` x the intervals when the grid is
    free (``refine_grid``). What the caller fixed is kept."""
    auto = degree is None and method == "collocation"
    steps = [(intervals, FALLBACK_DEGREE)] if auto else []
    if refine_grid:
        steps.append((GRID_REFINEMENT * intervals, FALLBACK_DEGREE if auto else degree))
    return steps


def solve_cycle(model: GliderModel, objective: str, q_values: dict, dof: str = "3dof",
                method: str = "collocation", intervals: int = 200,
                p: np.ndarray | None = None, guess: str = "steady",
                degree: int | None = None,
                speed_result: CycleResult | None = None,
                refine_grid: bool = False) -> tuple[CycleResult, CycleOptimizer]:
    """Solve one cycle problem; other objectives than speed start from the speed optimum.

    The speed-optimal cycle is the robust one to find from straight steady glides; energy,
    range and sizing cycles are then continued from it (a homotopy in the objective). When
    that fails the request is diagnosed (:func:`diagnose_cycle`). ``guess`` is the initial
    guess of the speed solve (see :meth:`CycleOptimizer.solve`). ``speed_result``: the
    speed-optimal cycle of the same vehicle, grid and depth band, when already solved (it is
    then not solved again; one solved for other vehicle parameters, another depth band or on
    another grid or model is ignored).

    A cycle that fails the re-simulation check is solved again, from it, while there is a
    finer transcription to try: ``degree`` None (collocation) means
    :data:`COLLOCATION_DEGREE`, then :data:`FALLBACK_DEGREE`; ``refine_grid`` then allows
    :data:`GRID_REFINEMENT` times the intervals (the CLI sets it when ``--intervals`` is not
    given). A degree or grid the caller fixed is kept. The returned optimizer is the one of
    the returned cycle; times and iterations add up over the attempts.
    """
    p = model.p0 if p is None else p

    def refine(res: CycleResult, opt: CycleOptimizer, q: np.ndarray):
        def grid(o: CycleOptimizer) -> str:
            return f"{o.method.intervals} intervals" + (
                f" at degree {o.method.degree}" if method == "collocation" else "")

        tried = [grid(opt)]
        for n, d in refinement_steps(method, intervals, degree, refine_grid):
            if res.status != "verification_failed":
                break
            finer = make_optimizer(model, opt.problem.objective, dof, method, n, degree=d)
            again = finer.solve(p, q, start=res)
            again.solve_time += res.solve_time
            again.iterations += res.iterations
            tried.append(grid(finer))
            if again.status in ("ok", "verification_failed"):
                res, opt = again, finer
            else:  # the next step starts from the last cycle that flew, as this one did
                res.solve_time, res.iterations = again.solve_time, again.iterations
                res.message += f" (on {tried[-1]}: {again.status} {again.message})"
        if res.status == "verification_failed" and len(tried) > 1:
            res.message += f" (tried {', '.join(tried)})"
        return res, opt

    speed = make_optimizer(model, "speed", dof, method, intervals, degree=degree)
    q = speed.problem_values(**{k: v for k, v in q_values.items() if v is not None})
    tgt = PROBLEM_PARAMS.unpack(q)["target_speed"]
    glides = best_steady_glides(SteadyGlide(model), p)
    steady = max(glides, key=lambda g: g.horizontal_speed) if glides else None
    if objective == "energy" and len(glides) == 2 and tgt > steady.horizontal_speed:
        # faster on average than both best steady glides: say so without a solve
        res = CycleResult("infeasible", objective)
        leg = "dive" if steady is glides[0] else "climb"
        res.message = (f"a mean horizontal speed of {mps_to_kn(tgt):.2f} kn is out of reach: "
                       f"even the steady glide peaks at {mps_to_kn(steady.horizontal_speed):.2f}"
                       f" kn ({leg}) within the limits ({', '.join(steady.active_limits)}), and "
                       "the turns cost more")
        return res, speed
    band = [PROBLEM_PARAMS.index("depth"), PROBLEM_PARAMS.index("top_depth")]
    i_tb = PROBLEM_PARAMS.index("time_budget")
    budget = q[i_tb] < NO_TIME_BUDGET
    q_free = q.copy()
    q_free[i_tb] = NO_TIME_BUDGET
    if (speed_result is not None and speed_result.ok and objective != "speed"
            and speed_result.X.shape == (len(speed.problem.states), intervals + 1)
            and speed_result.p is not None and np.array_equal(speed_result.p, p)
            and np.array_equal(speed_result.q[band], q[band])):
        first = speed_result
    else:
        # the fastest cycle first, without a time budget: it is also the answer within a
        # budget that it keeps, and otherwise the reference of the diagnosis (verified only
        # where it is the answer: against the budget, once it is known to keep it)
        first = speed.solve(p, q_free if budget else q,
                            verify=objective == "speed" and not budget, guess=guess)
    fastest = first
    if budget and first.ok:
        if first.cycle_time > q[i_tb]:
            first = speed.solve(p, q, verify=objective == "speed", start=fastest)
            if fastest is not speed_result:  # the attempts of this call add up
                first.solve_time += fastest.solve_time
                first.iterations += fastest.iterations
        elif objective == "speed":
            speed.verify(first, p, q)
    if (objective == "speed" and first.status in ("infeasible", "solver_failed")) or (
            objective == "range" and first.status == "infeasible"):
        # range adds the energy budget to the speed problem's constraints: it fails too
        res = first if objective == "speed" else CycleResult(
            first.status, objective, solve_time=first.solve_time, iterations=first.iterations)
        best = None
        if fastest is not first and fastest.ok:
            speed.verify(fastest, p, q_free)  # the message says it flies: check that
            best = fastest if fastest.ok else None
        res.message = diagnose_cycle(CycleProblem(model, objective, dof), first, p, q,
                                     best=best)
        return res, speed
    if objective == "speed":
        return refine(first, speed, q)
    if objective == "energy" and first.ok and tgt > FASTEST_MARGIN * first.mean_horizontal_speed:
        # beyond the fastest cycle's mean (a local optimum, hence the margin) the energy
        # problem is infeasible: IPOPT would take hundreds of iterations to say so
        res = CycleResult("infeasible", objective)
        res.message = diagnose_cycle(CycleProblem(model, objective, dof), res, p, q, best=first)
        return res, speed
    opt = make_optimizer(model, objective, dof, method, intervals, degree=degree)
    if objective == "sizing" and q_values.get("time_budget") is None and first.ok:
        # the least capacity is reached by ever longer turns at the bottom: keep the cycle
        # within SIZING_TIME_FACTOR times the fastest one's
        q = speed.problem_values(**{**q_values,
                                    "time_budget": SIZING_TIME_FACTOR * first.cycle_time})
    res = opt.solve(p, q, start=first)
    if res.status in ("infeasible", "solver_failed"):
        res.message = diagnose_cycle(opt.problem, res, p, q, best=first)
    return refine(res, opt, q)


def run_optimize(args) -> dict:
    """``glider-ocp optimize``: solve, verify, write the schedule and plots."""
    from .app.files import prepare_out, save_figure, write_csv
    from .app.plots import new_axes, plot_schedule
    from .errors import InfeasibleError
    from .units import kn_to_mps
    from .vehicle import load_vehicle

    objective = "sizing" if args.problem == "sizing" else args.objective
    if args.time_budget_s is None:
        # distance per cycle grows without bound in time (ever shallower glides): range needs
        # a finite cycle time; the others do not
        args.time_budget_s = {"range": RANGE_TIME_BUDGET,
                              "sizing": None}.get(objective, NO_TIME_BUDGET)
    for name, val in (("--depth", args.depth), ("--energy-budget-j", args.energy_budget_j),
                      ("--time-budget-s", args.time_budget_s), ("--top-depth", args.top_depth)):
        if val is not None and not math.isfinite(val):
            raise InputError(f"{name} {val}: must be a finite number")
    if args.top_depth < 1.5:
        raise InputError(f"--top-depth {args.top_depth:g}: must be >= 1.5 m (below the surface "
                         "layer)")
    if args.target_speed_kn is not None and not args.target_speed_kn > 0:
        raise InputError(f"--target-speed-kn {args.target_speed_kn:g}: must be > 0")
    if args.time_budget_s is not None and args.time_budget_s <= 0:
        raise InputError(f"--time-budget-s {args.time_budget_s:g}: must be > 0")
    model = GliderModel(load_vehicle(args.vehicle))
    tgt = None if args.target_speed_kn is None else kn_to_mps(args.target_speed_kn)
    qv = {"depth": args.depth, "top_depth": args.top_depth, "target_speed": tgt,
          "energy_budget": args.energy_budget_j, "time_budget": args.time_budget_s}
    intervals = DEFAULT_INTERVALS if args.intervals is None else args.intervals
    res, opt = solve_cycle(model, objective, qv, args.model, args.method, intervals,
                           guess=getattr(args, "guess", "steady"),
                           degree=getattr(args, "degree", None),
                           refine_grid=args.intervals is None)
    out = res.to_dict()
    out.update({"method": args.method, "intervals": opt.method.intervals})
    if args.method == "collocation":
        out["collocation_degree"] = opt.method.degree
    if not res.ok:
        raise InfeasibleError(res.message, out)
    if prepare_out(args.out):
        write_csv(args.out / "schedule.csv", res.columns())
        fig, axes = new_axes(4, 1, size=(8, 2.2))
        plot_schedule(axes, res)
        save_figure(fig, args.out / "schedule.png")
        out["files"] = [str(args.out / "schedule.csv"), str(args.out / "schedule.png")]
    return out
