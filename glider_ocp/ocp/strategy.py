"""How a cycle request is solved: which transcription, from which start, what to try when a
cycle fails its check, and what to tell the user when none flies.

:func:`solve_cycle` solves the speed-optimal cycle first (the robust one to find from straight
steady glides) and continues the other objectives from it; a cycle that fails the CVODES
re-simulation check is solved again on the finer transcriptions of a
:class:`RefinementPolicy`; a failed request is diagnosed by :func:`diagnose_cycle`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TypeVar

import numpy as np

from ..errors import InputError
from ..flow import course_components
from ..model import GliderModel
from ..solvers import IpoptSettings
from ..steady import SteadyGlide
from ..units import m3_to_l, mps_to_kn
from .grid import CycleGrid, phase_grid, turn_ratio
from .optimizer import CycleOptimizer
from .problem import (
    COURSE_OBJECTIVES,
    NO_TIME_BUDGET,
    PROBLEM_PARAMS,
    CycleProblem,
    default_time_budget,
)
from .result import CycleResult
from .transcription import (
    COLLOCATION_DEGREE,
    RK4_MAX_STEP,
    Collocation,
    MultipleShooting,
    check_degree,
)

#: The state a refinement loop carries (a cycle and its optimizer, or a sensitivity problem).
T = TypeVar("T")

#: An energy cycle is attempted up to this factor of the fastest cycle's mean speed (solved
#: on the same grid, from which the energy solve starts: beyond a local maximum of the mean
#: the energy problem is infeasible around that start, and IPOPT says so only after a long
#: search, e.g. 173 iterations, 39 s, at 1.75 kn against the KIOST glider's 1.72 kn at 250
#: m, inside the former 2 % margin; 0.5 % covers the speed solve's tolerance).
FASTEST_MARGIN = 1.005
#: The energy budget per cycle of a range request when none is given [J].
ENERGY_BUDGET = 2e4
#: An energy cycle asked without a target speed holds this fraction of the fastest cycle's
#: mean horizontal speed.
ENERGY_SPEED_FRACTION = 0.9
#: Sizing keeps the cycle within this factor of the fastest cycle's time.
SIZING_TIME_FACTOR = 1.5
#: When the default degree's cycle fails the re-simulation check, :func:`solve_cycle` solves
#: it once more at this degree, from the failed cycle (Seaglider's sizing for 0.88 kn at
#: 500 m and 100 intervals misses by 4.6 m at degree 2, passes at degree 3).
FALLBACK_DEGREE = 3
#: The methods whose accuracy a degree sets, raised to FALLBACK_DEGREE on a failed check:
#: collocation and implicit shooting (one Gauss-Legendre step an interval, the collocation
#: stage of that degree, order 2d); RK4 shooting has none.
DEGREE_METHODS = ("collocation", "shooting")
#: Intervals of the quick solve that estimates the least pump energy of a cycle within its
#: time budget (:func:`least_cycle_energy`): about a second; within 4 % of 100 intervals' on
#: the KIOST glider's cycles to 100 and 250 m in 2000 and 3600 s.
LEAST_ENERGY_INTERVALS = 20
#: A range request whose energy budget is below this fraction of that estimate is refused at
#: once (the estimate's own error is within a few per cent); the least workable budget named
#: is :data:`LEAST_ENERGY_MARGIN` times the estimate.
RANGE_REFUSAL = 0.9
LEAST_ENERGY_MARGIN = 1.05
#: Intervals of the CLI's cycle problems when ``--intervals`` is not given.
DEFAULT_INTERVALS = 100
#: A cycle that still fails the re-simulation check at :data:`FALLBACK_DEGREE` is solved
#: once more on this many times the intervals, when the grid is not the user's (Seaglider's
#: sizing for 0.8 kn at 1000 m misses by 3.3 m at 100 intervals: about 80 s an interval).
GRID_REFINEMENT = 2


@dataclass(frozen=True)
class RefinementPolicy:
    """The transcriptions :func:`solve_cycle` tries in turn on a cycle that fails the
    re-simulation check."""

    #: Collocation degree of the first solve when the caller leaves the degree free.
    default_degree: int = COLLOCATION_DEGREE
    #: Collocation degree of the next solve, when the caller left the degree free.
    fallback_degree: int = FALLBACK_DEGREE
    #: Factor on the intervals of the solve after that, when the grid is free.
    grid_refinement: int = GRID_REFINEMENT
    #: Is the grid free (the caller did not fix the intervals)?
    refine_grid: bool = False
    #: Intervals of the first solve when the caller leaves the grid free (the CLI's).
    default_intervals: int = DEFAULT_INTERVALS

    def steps(self, method: str, intervals: int,
              degree: int | None) -> list[tuple[int, int | None]]:
        """The finer transcriptions, (intervals, degree), to try in turn: the fall-back
        degree when the degree is free (``degree`` None) and the method has one
        (:data:`DEGREE_METHODS`: collocation, and implicit shooting, whose step is the
        collocation stage of that degree), then
        ``grid_refinement`` x the intervals when the grid is free. What the caller fixed is
        kept (a degree None in a step: the caller's, None)."""
        auto = degree is None and method in DEGREE_METHODS
        steps = [(intervals, self.fallback_degree)] if auto else []
        if self.refine_grid:
            steps.append((self.grid_refinement * intervals,
                          self.fallback_degree if auto else degree))
        return steps

    def refine(self, method: str, intervals: int, degree: int | None, state: T,
               attempt: Callable[[int, int | None, T], T], failed: Callable[[T], bool]) -> T:
        """The one refinement loop (of :func:`solve_cycle` and of the sensitivity command):
        ``state = attempt(n, d, state)`` for each of :meth:`steps` while ``failed(state)``."""
        for n, d in self.steps(method, intervals, degree):
            if not failed(state):
                break
            state = attempt(n, d, state)
        return state


def refinement_steps(method: str, intervals: int, degree: int | None,
                     refine_grid: bool) -> list[tuple[int, int | None]]:
    """The finer transcriptions, (intervals, degree), to try in turn on a cycle that fails
    the re-simulation check: :data:`FALLBACK_DEGREE` when the degree (of collocation or of
    implicit shooting, :data:`DEGREE_METHODS`) is the default (``degree`` None), then
    :data:`GRID_REFINEMENT` x the intervals when the grid is free (``refine_grid``). What
    the caller fixed is kept. (The default :class:`RefinementPolicy`'s
    :meth:`~RefinementPolicy.steps`.)"""
    return RefinementPolicy(refine_grid=refine_grid).steps(method, intervals, degree)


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
                   ipopt_options: dict | IpoptSettings | None = None,
                   depth_hint: float = 250.0,
                   degree: int | None = None,
                   speed_hold: str = "legs",
                   phase_hint: float | None = None) -> CycleOptimizer:
    """A built optimizer for one problem, transcription and solver.

    ``method`` "collocation", "shooting" (multiple shooting with one implicit Gauss-Legendre
    step an interval, :class:`MultipleShooting`) or "shooting_rk4" (multiple shooting with
    RK4, its substeps sized by :func:`shooting_substeps` for ``depth_hint`` [m]); ``degree``
    the collocation's, or the points of the shooting step (None: :data:`COLLOCATION_DEGREE`;
    checked whatever the method, although RK4 has no use for it); ``speed_hold`` sizing's
    (:class:`CycleProblem`);
    ``phase_hint`` [s] the expected duration of a phase, which clusters the grid's
    intervals at the turns more when the phases are long (:func:`~.grid.turn_ratio`).
    """
    degree = check_degree(COLLOCATION_DEGREE if degree is None else degree)
    grid = CycleGrid(intervals, None if phase_hint is None
                     else turn_ratio(intervals // 2, phase_hint))
    if method == "shooting":
        meth = MultipleShooting(grid, 1, "legendre", degree)
    elif method == "shooting_rk4":
        meth = MultipleShooting(grid, shooting_substeps(model, intervals, depth_hint), "rk4")
    else:
        meth = Collocation(grid, degree)
    return CycleOptimizer(CycleProblem(model, objective, dof, speed_hold=speed_hold), meth,
                          ipopt_options)


def least_cycle_energy(model: GliderModel, q: np.ndarray, dof: str = "3dof",
                       p: np.ndarray | None = None) -> float:
    """An estimate of the least pump energy [J] of one cycle of the request ``q`` (problem
    parameters, SI) within its time budget: the fastest cycle, then the cheapest within the
    budget from it (objective ``least_energy``), both on :data:`LEAST_ENERGY_INTERVALS`
    intervals, without the re-simulation check (about a second). NaN when either solve fails.
    """
    speed = make_optimizer(model, "speed", dof, intervals=LEAST_ENERGY_INTERVALS)
    first = speed.solve(p, q, verify=False)
    if not first.ok:
        return math.nan
    cheap = make_optimizer(model, "least_energy", dof, intervals=LEAST_ENERGY_INTERVALS)
    res = cheap.solve(p, q, start=first, verify=False)
    return res.energy if res.ok else math.nan


def check_energy_budget(model: GliderModel, q: np.ndarray, dof: str = "3dof",
                        p: np.ndarray | None = None) -> float:
    """Refuse (:class:`InputError` on ``energy_budget_j``) a range request whose energy budget
    is below :data:`RANGE_REFUSAL` x :func:`least_cycle_energy`, naming the least workable
    budget; returns the estimate (NaN when unknown: nothing is refused)."""
    qv = PROBLEM_PARAMS.unpack(q)
    least = least_cycle_energy(model, q, dof, p)
    if math.isfinite(least) and qv["energy_budget"] < RANGE_REFUSAL * least:
        tb = qv["time_budget"]
        raise InputError.of(
            "energy_budget_j", f"{qv['energy_budget']:g}",
            f"too small for one cycle to {qv['depth']:g} m within {tb:.0f} s: the cheapest such "
            f"cycle needs about {least:.0f} J of pump energy (a quick solve on "
            f"{LEAST_ENERGY_INTERVALS} intervals), so the least workable budget is "
            f"{math.ceil(LEAST_ENERGY_MARGIN * least)} J (a longer time budget or a shallower "
            "depth needs less)")
    return least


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
        free = model.lifted(p, ballast_factor=100.0, pitch=False, moving_mass=False)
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


def solve_cycle(model: GliderModel, objective: str, q_values: dict, dof: str = "3dof",
                method: str = "collocation", intervals: int = 200,
                p: np.ndarray | None = None, guess: str = "steady",
                degree: int | None = None,
                speed_result: CycleResult | None = None,
                refine_grid: bool = False,
                policy: RefinementPolicy | None = None,
                speed_hold: str = "legs") -> tuple[CycleResult, CycleOptimizer]:
    """Solve one cycle problem; other objectives than speed start from the speed optimum.

    The speed-optimal cycle is the robust one to find from straight steady glides; energy,
    range and sizing cycles are then continued from it (a homotopy in the objective). When
    that fails the request is diagnosed (:func:`diagnose_cycle`). ``guess`` is the initial
    guess of the speed solve (see :meth:`CycleOptimizer.solve`). ``speed_result``: the
    speed-optimal cycle of the same vehicle, grid and depth band, when already solved (it is
    then not solved again; one solved for other vehicle parameters, another depth band or on
    another grid or model is ignored).

    A cycle that fails the re-simulation check is solved again, from it, while there is a
    finer transcription to try (``policy``, by default :class:`RefinementPolicy`'s):
    ``degree`` None (collocation) means the policy's ``default_degree``
    (:data:`COLLOCATION_DEGREE`), then its ``fallback_degree`` (:data:`FALLBACK_DEGREE`);
    ``refine_grid`` (or the policy's) then allows ``grid_refinement``
    (:data:`GRID_REFINEMENT`) times the intervals (the CLI sets it when ``--intervals`` is
    not given). A degree or grid the caller fixed is kept. The returned optimizer is the one
    of the returned cycle; times and iterations add up over the attempts. ``speed_hold``:
    sizing's, "legs" (the target at every straight-leg node) or "mean" (:class:`CycleProblem`).
    """
    p = model.p0 if p is None else p
    policy = RefinementPolicy() if policy is None else policy
    if refine_grid and not policy.refine_grid:
        policy = replace(policy, refine_grid=True)
    first_degree = policy.default_degree if degree is None else degree

    def refine(res: CycleResult, opt: CycleOptimizer, q: np.ndarray):
        def grid(o: CycleOptimizer) -> str:
            return f"{o.method.intervals} intervals" + (
                f" at degree {o.method.degree}" if method in DEGREE_METHODS else "")

        tried = [grid(opt)]

        def attempt(n: int, d: int | None, state):
            res, opt = state
            finer = make_optimizer(model, opt.problem.objective, dof, method, n,
                                   degree=policy.default_degree if d is None else d,
                                   speed_hold=speed_hold)
            again = finer.solve(p, q, start=res)
            again.solve_time += res.solve_time
            again.iterations += res.iterations
            tried.append(grid(finer))
            if again.status in ("ok", "verification_failed"):
                return again, finer
            # the next step starts from the last cycle that flew, as this one did
            res.solve_time, res.iterations = again.solve_time, again.iterations
            res.message += f" (on {tried[-1]}: {again.status} {again.message})"
            return res, opt

        res, opt = policy.refine(method, intervals, degree, (res, opt), attempt,
                                 lambda state: state[0].status == "verification_failed")
        if res.status == "verification_failed" and len(tried) > 1:
            res.message += f" (tried {', '.join(tried)})"
        return res, opt

    speed = make_optimizer(model, "speed", dof, method, intervals, degree=first_degree)
    if objective == "range" and q_values.get("time_budget") is None:
        q_values = {**q_values, "time_budget": default_time_budget("range")}
    q = speed.problem_values(**{k: v for k, v in q_values.items() if v is not None})
    least = check_energy_budget(model, q, dof, p) if objective == "range" else math.nan
    tgt = PROBLEM_PARAMS.unpack(q)["target_speed"]
    # an energy cycle without a target speed holds ENERGY_SPEED_FRACTION of the fastest
    # cycle's mean (the design speed is often beyond any cycle's mean: the turns cost time)
    energy_default = objective == "energy" and q_values.get("target_speed") is None
    glides = best_steady_glides(SteadyGlide(model), p)
    steady = max(glides, key=lambda g: g.horizontal_speed) if glides else None
    if (objective == "energy" and not energy_default and len(glides) == 2
            and tgt > steady.horizontal_speed):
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
                                     best=best) + _least(least)
        return res, speed
    if objective == "speed":
        return refine(first, speed, q)
    if objective in COURSE_OBJECTIVES and first.ok:
        why = course_refusal(model, q, first)
        if why:
            return CycleResult("infeasible", objective, message=why), speed
    if energy_default and first.ok:
        tgt = ENERGY_SPEED_FRACTION * first.mean_horizontal_speed
        q[PROBLEM_PARAMS.index("target_speed")] = tgt
    if objective == "energy" and first.ok and tgt > FASTEST_MARGIN * first.mean_horizontal_speed:
        # beyond the fastest cycle's mean (a local optimum, hence the margin) the energy
        # problem is infeasible: IPOPT would take hundreds of iterations to say so
        res = CycleResult("infeasible", objective)
        res.message = diagnose_cycle(CycleProblem(model, objective, dof, speed_hold=speed_hold),
                                     res, p, q, best=first)
        return res, speed
    opt = make_optimizer(model, objective, dof, method, intervals, degree=first_degree,
                         speed_hold=speed_hold)
    if objective == "sizing" and q_values.get("time_budget") is None and first.ok:
        # the least capacity is reached by ever longer turns at the bottom: keep the cycle
        # within SIZING_TIME_FACTOR times the fastest one's
        q = speed.problem_values(**{**q_values,
                                    "time_budget": SIZING_TIME_FACTOR * first.cycle_time})
    res = opt.solve(p, q, start=first)
    if res.status in ("infeasible", "solver_failed"):
        why = course_refusal(model, q, first, surfacing=True) \
            if objective in COURSE_OBJECTIVES and first.ok else None
        res.message = why or (diagnose_cycle(opt.problem, res, p, q, best=first)
                              + _least(least))
    return refine(res, opt, q)


def course_requirement(model: GliderModel, top: float, bottom: float,
                       course: float) -> tuple[float, float, float]:
    """The depth-averaged current over a yo's band [top, bottom] [m] along and across the
    ``course`` [rad] (starboard positive) [m/s], and the least through-water speed that
    makes the course good forwards [m/s]: sqrt(c_along^2 + c_cross^2) against a head
    current, |c_cross| otherwise (0, 0, 0 without a current)."""
    cur = model.current
    if cur is None:
        return 0.0, 0.0, 0.0
    e, n = cur.mean(top, bottom)
    al, cr = course_components(e, n, course)
    return al, cr, (math.hypot(al, cr) if al < 0 else abs(cr))


def course_refusal(model: GliderModel, q: np.ndarray, fastest: CycleResult,
                   surfacing: bool = False) -> str | None:
    """Why no cycle makes the course of ``q`` good in the model's current, when the fastest
    cycle through the water is too slow for it (None when it is not).

    Without ``surfacing`` the test is the one that cannot refuse a cycle that flies: the
    fastest mean through the water against the least speed the current asks for. With it,
    the current also carries the glider through its share of the surfacing, when it does not
    fly: the fastest cycle's v T against need (T + s t_s) (the current at the surface taken
    as the yo's mean). A longer cycle than the fastest one spreads the surfacing over more
    flight, so this second test only explains a cycle that failed."""
    qv = PROBLEM_PARAMS.unpack(q)
    al, cr, need = course_requirement(model, qv["top_depth"], qv["depth"], qv["course"])
    v, T = fastest.mean_horizontal_speed, fastest.cycle_time
    ts = qv["surface_share"] * model.values["surface_time"] if surfacing else 0.0
    if need * (T + ts) < v * T:
        return None
    if not surfacing:
        return (f"course {math.degrees(qv['course']) % 360:.0f} deg cannot be made good: "
                f"the current over the yo to {qv['depth']:g} m runs {al:+.2f} m/s along it "
                f"and {cr:+.2f} m/s across, so it needs a through-water speed above "
                f"{need:.2f} m/s; the fastest cycle flies {v:.2f} m/s")
    return (f"course {math.degrees(qv['course']) % 360:.0f} deg is likely out of reach: the "
            f"current over the yo to {qv['depth']:g} m runs {al:+.2f} m/s along it and "
            f"{cr:+.2f} m/s across, so flying {T:.0f} s and drifting {ts:.0f} s at the "
            f"surface a cycle needs a through-water speed above {need * (T + ts) / T:.2f} m/s; "
            f"the fastest cycle flies {v:.2f} m/s, so it stems about {v * T / (T + ts):.2f} "
            f"m/s with its surfacing (a longer cycle a little more): fly against a weaker "
            f"current, or surface less often (--yos-per-surfacing)")


def _least(least: float) -> str:
    """The range diagnosis's note of the least energy estimate (none when unknown)."""
    if not math.isfinite(least):
        return ""
    return (f"; but the cheapest cycle within the time budget needs only about {least:.0f} J "
            f"(a quick solve on {LEAST_ENERGY_INTERVALS} intervals): try --energy-budget-j "
            f"{math.ceil(LEAST_ENERGY_MARGIN * least)}")
