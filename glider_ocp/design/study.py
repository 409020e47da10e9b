"""Studies of a co-design optimum: the Pareto front of speed against range over target
speeds, and the optimum's sensitivities to the fixed assumptions.

The front's points are co-designs at a sequence of target speeds, each warm-started from its
neighbour's optimum (design, schedule and multipliers). The sensitivities are those of the
co-design NLP's optimum to its parameters theta (payload mass, hotel load, drag-error
factor), by the implicit function theorem of :class:`glider_ocp.sensitivity.KKTSensitivity`
(the package's KKT machinery, on this NLP): d(objective)/d(theta) and d(decision)/d(theta).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..ocp import PROBLEM_PARAMS
from ..sensitivity import KKTSensitivity, SensitivityRefused
from ..solvers import TIGHT
from ..units import mps_to_kn
from .codesign import MAX_PARETO, CoDesign, DesignResult, Reach
from .physics import ASSUMPTION_UNITS, ASSUMPTIONS

#: The Pareto front's target speeds span these factors of the requested target.
PARETO_SPAN = (0.6, 1.2)


@dataclass
class ParetoPoint:
    target_speed_kn: float
    status: str
    speed_kn: float = math.nan
    range_km: float = math.nan
    baseline_range_km: float = math.nan
    design: dict = field(default_factory=dict)
    iterations: int = 0
    solve_time: float = 0.0

    def to_dict(self) -> dict:
        def num(x):
            return float(x) if math.isfinite(x) else None
        return {"target_speed_kn": self.target_speed_kn, "status": self.status,
                "speed_kn": num(self.speed_kn), "range_km": num(self.range_km),
                "baseline_range_km": num(self.baseline_range_km), "design": self.design,
                "iterations": self.iterations, "solve_time_s": self.solve_time}


def pareto_speeds(target_kn: float, n: int, top_kn: float | None = None) -> np.ndarray:
    """``n`` target speeds [kn], evenly over :data:`PARETO_SPAN` of the target, the top at
    most ``top_kn`` (the reachable end, :func:`front_speeds`); the inner point nearest the
    target is the target itself (the front passes through the requested design, already
    solved), the ends kept."""
    if isinstance(n, bool) or not isinstance(n, int) or not 2 <= n <= MAX_PARETO:
        raise InputError.of("pareto", repr(n), f"an integer from 2 to {MAX_PARETO}")
    lo, hi = PARETO_SPAN[0] * target_kn, PARETO_SPAN[1] * target_kn
    if top_kn is not None and top_kn < hi:
        hi = max(top_kn, lo)
    speeds = np.linspace(lo, hi, n)
    if n > 2:
        k = 1 + int(np.argmin(np.abs(speeds[1:-1] - target_kn)))
        if speeds[k - 1] < target_kn < speeds[k + 1]:
            speeds[k] = target_kn
    return speeds


def front_speeds(cd: CoDesign, q: np.ndarray, n: int) -> tuple[np.ndarray, Reach | None]:
    """The target speeds [kn] of an ``n``-point front about the target of ``q``
    (:func:`pareto_speeds`), the top within the reach: when the starting vehicle's fastest
    cycle is slower than the span's top, the top is at most
    :attr:`~.codesign.ReachSettings.front_fraction` of the fastest design found
    (:meth:`CoDesign.reach`; a point beyond it would take hundreds of iterations to fail).
    Returns the speeds and that reach (None when not needed or not found)."""
    target_kn = mps_to_kn(PROBLEM_PARAMS.unpack(q)["target_speed"])
    pareto_speeds(target_kn, n)  # checks n
    fast = cd.fastest(q)
    if fast.ok and mps_to_kn(fast.mean_horizontal_speed) >= PARETO_SPAN[1] * target_kn:
        return pareto_speeds(target_kn, n), None
    r = cd.reach(q)
    if not r.ok:
        return pareto_speeds(target_kn, n), None
    return pareto_speeds(target_kn, n, cd.reach_settings.front_fraction
                         * mps_to_kn(r.speed)), r


def pareto_front(cd: CoDesign, q: np.ndarray, speeds_kn, start: DesignResult | None = None,
                 baseline: bool = True,
                 progress: Callable[[int, int, ParetoPoint], None] | None = None
                 ) -> list[ParetoPoint]:
    """Range-optimal co-designs at each target speed (``cd`` of objective ``range``), from
    the point nearest ``start`` (a solved co-design, whose optimum starts it, or is it when
    the speeds are the same) outward, each started from the starting vehicle's own cycle at
    that speed where it flies it (a design of its own, capped), from the fastest design's
    cycle where it does not (:meth:`CoDesign.reach`, capped), else (or when that fails)
    warm-started from its neighbour (the nearest that solved) within a budget of iterations
    (``PARETO_POINT_BUDGET``); every point is tried (``incomplete`` only without any
    start). ``baseline``: also the starting vehicle's own range at each speed (its cycle
    alone)."""
    if cd.objective != "range":
        raise InputError.of("objective", cd.objective, "the Pareto front is of range")
    speeds = [float(s) for s in speeds_kn]
    it = PROBLEM_PARAMS.index("target_speed")
    pts: list[ParetoPoint | None] = [None] * len(speeds)
    q_start = PROBLEM_PARAMS.unpack(q)["target_speed"]
    i0 = int(np.argmin([abs(s - mps_to_kn(q_start)) for s in speeds]))
    done = 0

    def solve_at(i: int, warm: dict | None) -> tuple[ParetoPoint, dict | None]:
        nonlocal done
        qi = q.copy()
        qi[it] = speeds[i] * (q_start / mps_to_kn(q_start))
        t0 = time.perf_counter()
        base = None
        reuse = (start is not None and start.ok and start.cycle is not None
                 and abs(qi[it] - q_start) <= 1e-9 * q_start)
        if (baseline or warm is None) and not reuse:
            base = cd.start_cycle(qi)
        if reuse:  # the start is this point's optimum: not solved again
            res = start
        elif warm is None:
            res = cd.solve(qi, check=False, baseline=base)
        elif not base[0].ok and base[1] is not None and base[1].ok \
                and base[1].mean_horizontal_speed < qi[it]:
            # beyond the starting vehicle: from the fastest design's cycle (a feasible
            # schedule; capped), and the neighbour's optimum (within its budget) only when
            # that fails
            res = cd.solve(qi, check=False, baseline=base, fallback=False)
            if not res.ok:
                again = cd.solve(qi, check=False, start=warm, fallback=False, baseline=base)
                again.iterations += res.iterations
                res = again
        elif base is not None and base[0].ok:
            # the starting vehicle flies this speed: its own cycle starts a design of its own
            # (capped: 60-250 iterations, where the continuation from a neighbour 0.4 kn away
            # took 400-500), and the neighbour's optimum only when that fails
            res = cd.solve(qi, check=False, baseline=base, fallback=False)
            if not res.ok:
                again = cd.solve(qi, check=False, start=warm, fallback=False, baseline=base)
                again.iterations += res.iterations
                res = again
        else:
            res = cd.solve(qi, check=False, start=warm, fallback=False,
                           baseline=base if base is not None else (_NoBase(), None))
        pt = ParetoPoint(speeds[i], res.status, iterations=res.iterations,
                         solve_time=time.perf_counter() - t0)
        if res.ok:
            pt.speed_kn = mps_to_kn(res.cycle.mean_horizontal_speed)
            pt.range_km = res.objective_value
            pt.design = {k: v["value"] for k, v in res.design.items()}
        if baseline:
            pt.baseline_range_km = res.baseline_objective_value
        if reuse:
            pt.iterations, pt.solve_time = 0, time.perf_counter() - t0
        done += 1
        if progress is not None:
            progress(done, len(speeds), pt)
        return pt, (res.sol if res.ok else None)

    first = start.sol if start is not None and start.ok else None
    pts[i0], sol0 = solve_at(i0, first)
    for direction in (1, -1):
        warm = sol0
        i = i0 + direction
        while 0 <= i < len(speeds):
            if warm is None:
                pts[i] = ParetoPoint(speeds[i], "incomplete")
            else:  # a failed point: the next one starts from the last that solved
                pts[i], sol = solve_at(i, warm)
                warm = sol if sol is not None else warm
            i += direction
    return [p for p in pts if p is not None]


class _NoBase:
    """A baseline placeholder when it is not wanted (no solve)."""

    ok = False
    status = "incomplete"
    message = ""


@dataclass
class AssumptionSensitivity:
    """d(objective)/d(assumption) and d(decision)/d(assumption) at a co-design optimum."""

    status: str
    message: str = ""
    nominal: dict = field(default_factory=dict)
    objective: dict = field(default_factory=dict)
    elasticity: dict = field(default_factory=dict)
    decisions: dict = field(default_factory=dict)
    time: float = 0.0

    def to_dict(self) -> dict:
        return {"status": self.status, "message": self.message, "nominal": self.nominal,
                "units": {k: f"objective unit per {u}" for k, u in ASSUMPTION_UNITS.items()},
                "d_objective": self.objective, "elasticity": self.elasticity,
                "d_decisions": self.decisions, "time_s": self.time}


def assumption_sensitivity(cd: CoDesign, res: DesignResult) -> AssumptionSensitivity:
    """Sensitivities of the optimum ``res`` of ``cd`` to :data:`.physics.ASSUMPTIONS` by
    the KKT machinery (:class:`glider_ocp.sensitivity.KKTSensitivity` on the co-design NLP;
    with a tol-1e-12 warm re-solve when its polish refuses IPOPT's point). The objective's
    derivative is that of the NLP objective f mapped to the design objective (range ~ 1/f,
    energy per km = 1000 f, speed = -f/kn; the small regularisation terms of f aside)."""
    t0 = time.perf_counter()
    if not res.ok or res.sol is None:
        return AssumptionSensitivity("failed", "no optimum to differentiate")
    sol = res.sol
    kkt = KKTSensitivity(cd.nlp, cd.lbg, cd.ubg, solver=cd.solver)
    pt = None
    why = ""
    try:
        pt = kkt.analyse(sol["x"], sol["p"], sol["lam_g"], sol["lam_x"], sol["lbx"], sol["ubx"])
    except SensitivityRefused as exc:
        why = str(exc)
        tight = cd.nlpsol("codesign_tight", TIGHT)
        out = tight(x0=sol["x"], lam_x0=sol["lam_x"], lam_g0=sol["lam_g"], p=sol["p"],
                    lbx=sol["lbx"], ubx=sol["ubx"], lbg=cd.lbg, ubg=cd.ubg)
        if tight.stats()["success"]:
            try:
                pt = kkt.analyse(np.array(out["x"]).ravel(), sol["p"],
                                 np.array(out["lam_g"]).ravel(), np.array(out["lam_x"]).ravel(),
                                 sol["lbx"], sol["ubx"])
            except SensitivityRefused as exc2:
                why = str(exc2)
    if pt is None:
        return AssumptionSensitivity("refused", f"sensitivities refused: {why}",
                                     time=time.perf_counter() - t0)
    nth = len(ASSUMPTIONS)
    D = np.zeros((len(sol["p"]), nth))
    D[:nth, :nth] = np.eye(nth)
    try:
        s = kkt.sensitivities(pt, D, names=list(ASSUMPTIONS), one_sided="report")
    except SensitivityRefused as exc:
        return AssumptionSensitivity("refused", f"sensitivities refused: {exc}",
                                     time=time.perf_counter() - t0)
    f = pt.f
    y = cd.objective_from_f(f)
    if cd.objective == "range":
        dy = -y / f * s["df"]
    elif cd.objective == "energy_per_km":
        dy = 1000.0 * s["df"]
    else:
        dy = cd.objective_from_f(1.0) * s["df"]
    th = sol["p"][:nth]
    dm = cd.map
    out = AssumptionSensitivity("ok", nominal=dict(zip(ASSUMPTIONS, map(float, th),
                                                       strict=True)))
    from ..units import from_si
    for j, a in enumerate(ASSUMPTIONS):
        out.objective[a] = float(dy[j])
        out.elasticity[a] = float(dy[j] * th[j] / y) if y else math.nan
        out.decisions[a] = {k: float(from_si(k, s["dx"][i, j] * dm.scale[i]))
                            for i, k in enumerate(dm.names)}
    if "kinked" in s and np.any(s["kinked"]):
        out.message = "some decision derivatives are one-sided (a bound or limit is about to " \
                      "become active): their mean is given"
    out.time = time.perf_counter() - t0
    return out


__all__ = ["PARETO_SPAN", "AssumptionSensitivity", "ParetoPoint", "assumption_sensitivity",
           "front_speeds", "pareto_front", "pareto_speeds"]
