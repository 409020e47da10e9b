"""Mission planning: the yos that make good a route of waypoints against the current.

A route is flown leg by leg, each on a rhumb line (a constant course, as a glider steers
between two waypoints). On each leg the glider flies the cycle of the cycle OCP that
makes good the leg's course in the current (:data:`~glider_ocp.ocp.COURSE_OBJECTIVES`:
``time`` maximises the speed made good, ``energy`` minimises the energy per km made good),
one heading per cycle with the crab that holds the course (:meth:`CycleProblem.made_good`),
and surfaces after each cycle (``yos_per_surfacing`` cycles per surfacing share it). Per
leg (SI)::

    cycles     = distance / made_good       (full_cycles, the last partial_cycle in part)
    surfacings = ceil(cycles / n)           (n yos per surfacing; the waypoint's the last)
    duration   = cycles T + surfacings t_s
    energy     = cycles (E_cycle - E_s / n) + surfacings E_s
                 (the whole vehicle's, :meth:`cycle_energy`; E_s one surfacing's energy:
                 the partial cycle surfaces in full)

The surfacings lie on the course line at every ``made_good`` metres: the crab closes the
drift across the course by the end of each cycle. A leg whose course cannot be held, or is
not made good forwards, in the current is refused with the least through-water speed it
needs (from the depth-averaged current over the yo: sqrt(c_cross^2 + c_along^2) against a
head current, |c_cross| otherwise) against the fastest cycle's.

Forecast (:meth:`MissionPlan.forecast`): the surfacings within a horizon from the last fix,
each with a 1-sigma error ellipse of the covariance of the hindcast's error model
(:func:`glider_ocp.missions.hindcast.prediction_covariance`, the one checked on real dives)::

    Sigma(t) = s_fix^2 I + (s_c^2 t^2 + q (a t^2 + t^3 / 3)) I
             + s_u^2 X X^T + s_psi^2 (J X)(J X)^T         (J the quarter turn)

a fix error s_fix, a current error s_c per component held over the horizon (a bias: it
grows with t), the current's change since it was measured (a random walk of rate q that
started a time a before the fix: the prior of :class:`~glider_ocp.missions.hindcast.ErrorModel`
unless the plan was given one), and the calibrated model's through-water errors along and
across the through-water displacement X (each leg's along its heading psi): a relative speed
error s_u and a heading error s_psi. The 95 % ellipse is 2.45 times the 1-sigma one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InfeasibleError, InputError
from ..model import GliderModel
from ..ocp import (
    PROBLEM_PARAMS,
    CycleResult,
    course_refusal,
    course_requirement,
    solve_cycle,
)
from ..results import jsonable
from ..units import KNOT
from .endurance import best_range_cycle, best_range_keys
from .hindcast import ErrorModel, ellipse, prediction_covariance

#: Earth's mean radius [m] (IUGG).
EARTH_RADIUS = 6_371_008.8
#: Most waypoints of a route, and the longest leg [m].
MAX_WAYPOINTS = 100
MAX_LEG = 2.0e6
#: Longest forecast [h].
MAX_FORECAST_HOURS = 240.0
#: Most surfacings a plan lists (a longer route is refused: plan it in parts).
MAX_SURFACINGS = 20_000
#: The objectives of a plan and the cycle objective each flies.
PLAN_OBJECTIVES = {"time": "speed_made_good", "energy": "energy_made_good"}


# -- rhumb lines ---------------------------------------------------------------------------
def _stretched(lat: float) -> float:
    return math.log(math.tan(math.pi / 4 + lat / 2))


def rhumb(start: tuple[float, float], end: tuple[float, float]) -> tuple[float, float]:
    """Distance [m] and course [rad, clockwise from north] of the rhumb line between two
    (lat, lon) points [rad] on a sphere of :data:`EARTH_RADIUS`."""
    (la1, lo1), (la2, lo2) = start, end
    dla = la2 - la1
    dlo = (lo2 - lo1 + math.pi) % (2 * math.pi) - math.pi
    dpsi = _stretched(la2) - _stretched(la1)
    qq = dla / dpsi if abs(dpsi) > 1e-12 else math.cos(la1)
    dist = math.hypot(dla, qq * dlo) * EARTH_RADIUS
    return dist, math.atan2(dlo, dpsi) % (2 * math.pi)


def rhumb_point(start: tuple[float, float], course: float, dist: float) -> tuple[float, float]:
    """The (lat, lon) [rad] ``dist`` [m] from ``start`` along the rhumb line of ``course``."""
    la1, lo1 = start
    d = dist / EARTH_RADIUS
    la2 = la1 + d * math.cos(course)
    la2 = max(min(la2, math.pi / 2 - 1e-9), -math.pi / 2 + 1e-9)
    dpsi = _stretched(la2) - _stretched(la1)
    qq = (la2 - la1) / dpsi if abs(dpsi) > 1e-12 else math.cos(la1)
    lo2 = lo1 + d * math.sin(course) / qq
    return la2, (lo2 + math.pi) % (2 * math.pi) - math.pi


def parse_position(text: str, field: str) -> tuple[float, float]:
    """``"LAT,LON"`` in decimal degrees -> (lat, lon) [rad], checked."""
    parts = text.split(",")
    try:
        lat, lon = (float(p) for p in parts)
    except ValueError:
        raise InputError.of(field, text, "LAT,LON in decimal degrees (e.g. 35.1,129.2)") \
            from None
    if not (math.isfinite(lat) and math.isfinite(lon) and -85 <= lat <= 85
            and -180 <= lon <= 360):
        raise InputError.of(field, text, "a latitude in [-85, 85] and a longitude in "
                            "[-180, 360] degrees")
    return math.radians(lat), math.radians(lon)


def parse_waypoints(text: str) -> list[tuple[float, float]]:
    """``"LAT,LON;LAT,LON;..."`` -> [(lat, lon)] [rad], at most :data:`MAX_WAYPOINTS`."""
    items = [t.strip() for t in text.split(";") if t.strip()]
    if not items:
        raise InputError.of("waypoints", repr(text), "at least one LAT,LON")
    if len(items) > MAX_WAYPOINTS:
        raise InputError.of("waypoints", f"{len(items)} waypoints",
                            f"at most {MAX_WAYPOINTS}")
    return [parse_position(t, "waypoints") for t in items]


# -- settings and results -------------------------------------------------------------------
@dataclass(frozen=True)
class PlanSettings:
    """What a plan flies and how it is solved.

    Parameters
    ----------
    objective : {"time", "energy"}
        Fastest (speed made good) or cheapest (energy per km made good) cycles.
    depth, top_depth : float
        The yo's depth band [m].
    depths : tuple of float, optional
        Candidate yo depths [m]: each leg flies the best of them (default ``depth`` only).
    yos_per_surfacing : int
        Cycles between two surfacings.
    intervals : int
        Intervals of the cycle OCP.
    battery_wh : float, optional
        Battery energy [Wh] (default the vehicle file's); the plan uses its usable fraction.
    speed_std : float
        Relative error of the calibrated through-water speed (forecast) [-].
    heading_std : float
        Heading error (forecast) [rad].
    fix_std : float
        GPS fix error of the last fix (forecast) [m].
    current_std : float, optional
        Current error per component [m/s] (forecast; default the profile's, else 0.02 m/s,
        the field's stated accuracy of depth-averaged currents).
    """

    objective: str = "time"
    depth: float = 200.0
    top_depth: float = 3.0
    depths: tuple = ()
    yos_per_surfacing: int = 1
    intervals: int = 40
    battery_wh: float | None = None
    speed_std: float = 0.05
    heading_std: float = math.radians(2.0)
    fix_std: float = 10.0
    current_std: float | None = None

    def check(self, model: GliderModel) -> None:
        if self.objective not in PLAN_OBJECTIVES:
            raise InputError.of("objective", self.objective,
                                f"one of {', '.join(PLAN_OBJECTIVES)}")
        rating = model.values["depth_rating"]
        for d in self.candidate_depths:
            if not (math.isfinite(d) and self.top_depth + 10 <= d <= rating):
                raise InputError.of("depths" if self.depths else "depth", f"{d:g}",
                                    f"in [{self.top_depth + 10:g}, {rating:g}] m (the "
                                    "vehicle's rating)")
        if len(self.candidate_depths) > 5:
            raise InputError.of("depths", f"{len(self.candidate_depths)} depths", "at most 5")
        for name, v, hi in (("speed_std", self.speed_std, 1.0),
                            ("heading_std_deg", math.degrees(self.heading_std), 90.0),
                            ("fix_std_m", self.fix_std, 1e4)):
            if not (math.isfinite(v) and 0 <= v <= hi):
                raise InputError.of(name, f"{v:g}", f"in [0, {hi:g}]")
        if self.current_std is not None and not (
                math.isfinite(self.current_std) and 0 <= self.current_std <= 3.0):
            raise InputError.of("current_std_mps", f"{self.current_std:g}",
                                "in [0, 3] m/s")
        if self.battery_wh is not None and not (
                math.isfinite(self.battery_wh) and 0 < self.battery_wh <= 1e6):
            raise InputError.of("battery_wh", f"{self.battery_wh:g}", "in (0, 1e6] Wh")

    @property
    def candidate_depths(self) -> tuple:
        return tuple(self.depths) or (self.depth,)


@dataclass
class Leg:
    """One leg of a plan (SI; angles in rad)."""

    start: tuple[float, float]
    end: tuple[float, float]
    distance: float
    course: float
    cycle: CycleResult
    depth: float
    #: (time since the plan's start [s], lat, lon [rad], battery energy used [J]) of every
    #: surfacing on the leg, the waypoint last
    surfacings: list = field(default_factory=list)

    @property
    def made_good(self) -> float:
        return self.cycle.made_good["along"]

    @property
    def period(self) -> float:
        return self.cycle.made_good["period"]

    @property
    def cycles(self) -> float:
        """Cycles flown, the last (:attr:`partial_cycle`) counted by the share flown."""
        return self.distance / self.made_good

    @property
    def full_cycles(self) -> int:
        return math.floor(self.cycles + 1e-9)

    @property
    def partial_cycle(self) -> float:
        """The share of its made-good distance the last, partial cycle flies (0: none)."""
        return max(self.cycles - self.full_cycles, 0.0)

    @property
    def share(self) -> float:
        """Surfacings per cycle (1 / yos per surfacing)."""
        return PROBLEM_PARAMS.unpack(self.cycle.q)["surface_share"]

    @property
    def surfacing_count(self) -> int:
        """Surfacings on the leg: after every 1 / share cycles, and at the waypoint."""
        return max(math.ceil(self.cycles * self.share - 1e-9), 1)

    @property
    def surface_time(self) -> float:
        """One surfacing's time [s]."""
        return (self.period - self.cycle.cycle_time) / self.share

    @property
    def surface_energy(self) -> float:
        """One surfacing's energy [J] (the cycle's share of it is in its ``energy_j``)."""
        return self.cycle.energy_parts.get("surface", 0.0) / self.share

    def at_cycles(self, f: float, surfacings: int) -> tuple[float, float]:
        """(time [s], energy [J]) after ``f`` cycles and ``surfacings`` surfacings."""
        dive = self.cycle.energy - self.share * self.surface_energy
        return (f * self.cycle.cycle_time + surfacings * self.surface_time,
                f * dive + surfacings * self.surface_energy)

    @property
    def duration(self) -> float:
        return self.at_cycles(self.cycles, self.surfacing_count)[0]

    @property
    def energy(self) -> float:
        return self.at_cycles(self.cycles, self.surfacing_count)[1]

    @property
    def heading(self) -> float:
        return (self.course + self.cycle.made_good["crab"]) % (2 * math.pi)

    @property
    def speed_made_good(self) -> float:
        return self.made_good / self.period

    def to_dict(self) -> dict[str, object]:
        cols = self.cycle.columns()
        legs = self.cycle.leg_mask()  # the straight legs' pitch, not the turns'
        dive = cols["pitch_deg"][legs & (cols["vertical_speed_mps"] > 0)]
        climb = cols["pitch_deg"][legs & (cols["vertical_speed_mps"] < 0)]
        return {
            "start": [math.degrees(self.start[0]), math.degrees(self.start[1])],
            "end": [math.degrees(self.end[0]), math.degrees(self.end[1])],
            "distance_m": self.distance, "duration_s": self.duration, "energy_j": self.energy,
            "speed_made_good_mps": self.speed_made_good,
            "course_deg": math.degrees(self.course),
            "heading_deg": math.degrees(self.heading),
            "crab_deg": math.degrees(self.cycle.made_good["crab"]),
            "depth_m": self.depth,
            "top_depth_m": PROBLEM_PARAMS.unpack(self.cycle.q)["top_depth"],
            "cycles": self.cycles, "full_cycles": self.full_cycles,
            "partial_cycle": self.partial_cycle, "cycle_time_s": self.cycle.cycle_time,
            "period_s": self.period, "made_good_per_cycle_m": self.made_good,
            "energy_per_cycle_j": self.cycle.energy,
            "energy_breakdown_per_cycle_j": dict(self.cycle.energy_parts),
            "pitch_dive_deg": float(np.median(dive)) if dive.size else None,
            "pitch_climb_deg": float(np.median(climb)) if climb.size else None,
            "ballast_swing_l": float(np.ptp(cols["ballast_volume_l"])),
            "surfacings": len(self.surfacings),
        }


@dataclass
class MissionPlan:
    """A planned route: its legs, ETA, energy and battery, and (when asked) a forecast."""

    status: str
    message: str
    objective: str
    legs: list[Leg]
    battery_wh: float
    usable_fraction: float
    settings: PlanSettings
    current: object = None
    forecast_hours: float | None = None
    solve_time: float = 0.0
    #: the forecast's current-change rate q [m^2/s^3] (default the error model's prior) and
    #: the age of the current at the start [s] (:func:`prediction_covariance`)
    forecast_q: float | None = None
    forecast_lead_s: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def eta(self) -> float:
        return sum(leg.duration for leg in self.legs)

    @property
    def energy(self) -> float:
        return sum(leg.energy for leg in self.legs)

    @property
    def battery_left_wh(self) -> float:
        """The usable battery energy left at the last waypoint [Wh]."""
        return self.battery_wh * self.usable_fraction - self.energy / 3600.0

    def surfacings(self) -> list[tuple]:
        return [s for leg in self.legs for s in leg.surfacings]

    def error_model(self) -> ErrorModel:
        """The forecast's error model (:class:`~glider_ocp.missions.hindcast.ErrorModel`,
        the one the hindcast checks on real dives) with this plan's settings."""
        s = self.settings
        return ErrorModel(gps_error_m=s.fix_std, speed_std=s.speed_std,
                          heading_std=s.heading_std)

    def forecast(self, hours: float) -> list[dict]:
        """The surfacings within ``hours`` of the start (the last fix), each with its 1-sigma
        error ellipse (:func:`~glider_ocp.missions.hindcast.prediction_covariance`: the fix,
        the current's error held over the horizon, its change since it was measured
        (``forecast_lead_s`` before the start, at the rate ``forecast_q`` or the prior), the
        through-water errors): ``time_s``, ``lat``, ``lon`` [deg], ``ellipse_major_m``,
        ``ellipse_minor_m``, ``ellipse_angle_deg`` (the major axis, clockwise from north)."""
        s = self.settings
        sc = (s.current_std if s.current_std is not None else
              (self.current.std if self.current is not None and self.current.std > 0
               else 0.02))
        errors = self.error_model()
        out, x_tw = [], np.zeros(2)
        for leg in self.legs:
            tw = leg.cycle.made_good["through_water"]
            h = leg.heading
            along = np.array([math.sin(h), math.cos(h)])  # (east, north)
            for j, (t, la, lo, _) in enumerate(leg.surfacings, start=1):
                if t > hours * 3600.0 + 1e-6:
                    return out
                # the through-water displacement so far: each leg's along its heading,
                # the cycles flown by this surfacing (the last, partial one in part)
                X = x_tw + tw * min(j / leg.share, leg.cycles) * along
                cov = prediction_covariance(
                    errors, fix_std_start=s.fix_std, fix_std_end=0.0, duration_s=t,
                    through_water=X, current_std=sc, lead_s=self.forecast_lead_s,
                    q=self.forecast_q)
                major, minor, angle = ellipse(cov)
                out.append({"time_s": t, "lat": math.degrees(la), "lon": math.degrees(lo),
                            "ellipse_major_m": major, "ellipse_minor_m": minor,
                            "ellipse_angle_deg": angle})
            x_tw = x_tw + tw * leg.cycles * along
        return out

    def to_dict(self) -> dict[str, object]:
        out: dict[str, object] = {"status": self.status, "message": self.message,
                                  "objective": self.objective}
        if not self.legs:
            return jsonable(out)
        out.update({
            "legs": [leg.to_dict() for leg in self.legs], "eta_s": self.eta,
            "eta_h": self.eta / 3600.0, "energy_j": self.energy,
            "battery_wh": self.battery_wh, "usable_fraction": self.usable_fraction,
            "battery_left_wh": self.battery_left_wh,
            "distance_m": sum(leg.distance for leg in self.legs),
            "surfacings": len(self.surfacings()), "solve_time_s": self.solve_time})
        if self.current is not None:
            out["current_profile"] = self.current.summary()
        if self.forecast_hours is not None:
            out["forecast"] = {"hours": self.forecast_hours,
                               "sigma": "1-sigma ellipses; x 2.45 for 95 %",
                               "surfacings": self.forecast(self.forecast_hours)}
            if self.eta < self.forecast_hours * 3600.0:
                out["forecast"]["note"] = (f"the route ends after {self.eta / 3600:.1f} h: "
                                           "the forecast stops at the last waypoint")
        return jsonable(out)

    def schedules(self) -> dict[str, np.ndarray]:
        """Every leg's cycle schedule (:meth:`CycleResult.columns`), one after another, with
        a ``leg`` column (1-based): the pump and moving-mass schedule each leg flies."""
        parts = []
        for i, leg in enumerate(self.legs):
            c = leg.cycle.columns()
            parts.append({"leg": np.full(len(c["time_s"]), i + 1.0), **c})
        if not parts:
            return {}
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    def columns(self) -> dict[str, np.ndarray]:
        """One row per surfacing: leg, time, position, energy used and battery left."""
        rows = [(i + 1, t, math.degrees(la), math.degrees(lo), e,
                 self.battery_wh * self.usable_fraction - e / 3600.0)
                for i, leg in enumerate(self.legs) for t, la, lo, e in leg.surfacings]
        names = ("leg", "time_s", "lat_deg", "lon_deg", "energy_used_j", "battery_left_wh")
        arr = np.array(rows, float).reshape(-1, len(names))
        return {n: arr[:, k] for k, n in enumerate(names)}


# -- the planner ---------------------------------------------------------------------------
class MissionPlanner:
    """Plans routes for one model (its current included) with one set of settings; the
    cycle solvers are built once per depth and warm-started leg after leg."""

    def __init__(self, model: GliderModel, settings: PlanSettings | None = None,
                 progress=None):
        self.model = model
        self.settings = settings or PlanSettings()
        self.settings.check(model)
        self.progress = progress
        self._speed: dict[float, CycleResult] = {}
        self._opt: dict[float, tuple] = {}
        self.solve_time = 0.0

    def _fastest(self, depth: float) -> CycleResult:
        """The fastest cycle through the water at ``depth`` (the reference of a refusal)."""
        if depth not in self._speed:
            s = self.settings
            res, _ = solve_cycle(self.model, "speed", {"depth": depth,
                                                       "top_depth": s.top_depth},
                                 intervals=s.intervals)
            self.solve_time += res.solve_time
            if not res.ok:
                raise InfeasibleError(f"no cycle to {depth:g} m flies: {res.message}",
                                      {"status": res.status})
            self._speed[depth] = res
        return self._speed[depth]

    def leg_cycle(self, depth: float, course: float) -> CycleResult:
        """The cycle of the plan's objective along ``course`` [rad] with yos to ``depth``."""
        s = self.settings
        objective = PLAN_OBJECTIVES[s.objective]
        fastest = self._fastest(depth)
        _, _, need = course_requirement(self.model, s.top_depth, depth, course)
        v_tw = fastest.mean_horizontal_speed
        q = fastest.q.copy()
        q[PROBLEM_PARAMS.index("course")] = course
        q[PROBLEM_PARAMS.index("surface_share")] = 1.0 / s.yos_per_surfacing
        if course_refusal(self.model, q, fastest):  # certain: refused before a solve
            raise InfeasibleError(
                f"the leg: {course_refusal(self.model, q, fastest)}",
                {"status": "infeasible", "needed_speed_mps": need,
                 "fastest_speed_mps": v_tw, "course_deg": math.degrees(course)})
        qv = {"depth": depth, "top_depth": s.top_depth, "course": course,
              "surface_share": 1.0 / s.yos_per_surfacing}
        res = None
        if depth in self._opt:
            opt, last = self._opt[depth]
            q = opt.problem_values(**qv)
            res = opt.solve(None, q, warm=True)
            if not res.ok:
                res = opt.solve(None, q, start=last)
        if res is None or not res.ok:
            res, opt = solve_cycle(self.model, objective, qv, intervals=s.intervals,
                                   speed_result=fastest)
        self.solve_time += res.solve_time
        if not res.ok:
            raise InfeasibleError(
                f"the leg on course {math.degrees(course):.0f} deg: no {s.objective} cycle "
                f"makes it good with yos to {depth:g} m: {res.message}",
                {"status": res.status})
        self._opt[depth] = (opt, res)
        return res

    def plan(self, start: tuple[float, float], waypoints: list[tuple[float, float]],
             forecast_hours: float | None = None) -> MissionPlan:
        """The plan from ``start`` (lat, lon) [rad] through ``waypoints``."""
        s, v = self.settings, self.model.values
        if not waypoints:
            raise InputError.of("waypoints", "none", "at least one LAT,LON")
        if len(waypoints) > MAX_WAYPOINTS:
            raise InputError.of("waypoints", f"{len(waypoints)} waypoints",
                                f"at most {MAX_WAYPOINTS}")
        if forecast_hours is not None and not (
                math.isfinite(forecast_hours) and 0 < forecast_hours <= MAX_FORECAST_HOURS):
            raise InputError.of("forecast_hours", f"{forecast_hours:g}",
                                f"in (0, {MAX_FORECAST_HOURS:g}] h")
        battery = float(v["battery_energy"] / 3600.0 if s.battery_wh is None
                        else s.battery_wh)
        legs, t, used, here = [], 0.0, 0.0, start
        n_surf = 0
        for k, wp in enumerate(waypoints):
            dist, course = rhumb(here, wp)
            if dist > MAX_LEG:
                raise InputError.of("waypoints", f"a leg of {dist / 1000:.0f} km",
                                    f"legs of at most {MAX_LEG / 1000:.0f} km")
            if dist < 1.0:  # the same point again: nothing to fly
                here = wp
                continue
            best = None
            for depth in s.candidate_depths:
                try:
                    res = self.leg_cycle(depth, course)
                except InfeasibleError as exc:
                    raise InfeasibleError(
                        f"leg {k + 1} of {len(waypoints)} (to {math.degrees(wp[0]):.4f},"
                        f"{math.degrees(wp[1]):.4f}): {exc}", exc.result) from None
                key = (res.made_good["along"] / res.made_good["period"] if s.objective == "time"
                       else -res.energy / res.made_good["along"])
                if best is None or key > best[0]:
                    best = (key, depth, res)
            _, depth, res = best
            leg = Leg(here, wp, dist, course, res, depth)
            n = leg.cycles
            if n_surf + math.ceil(n) > MAX_SURFACINGS:
                raise InputError.of("waypoints", f"more than {MAX_SURFACINGS} surfacings",
                                    "a shorter route (plan it in parts)")
            for j in range(1, leg.surfacing_count + 1):
                f = min(j / leg.share, n)
                la, lo = rhumb_point(here, course, f * leg.made_good) if f < n else wp
                dt, de = leg.at_cycles(f, j)
                leg.surfacings.append((t + dt, la, lo, used + de))
            n_surf += len(leg.surfacings)
            t += leg.duration
            used += leg.energy
            legs.append(leg)
            here = wp
            if self.progress:
                self.progress(k + 1, len(waypoints))
        plan = MissionPlan("ok", "", s.objective, legs, battery,
                           float(v["battery_usable_fraction"]), s, self.model.current,
                           forecast_hours, self.solve_time)
        if not legs:
            plan.status, plan.message = "ok", "every waypoint is the start: nothing to fly"
        elif plan.battery_left_wh < 0:
            plan.status = "limits_exceeded"  # the battery
            gone = next(sf for sf in plan.surfacings()
                        if sf[3] / 3600.0 > battery * plan.usable_fraction)
            plan.message = (f"the route needs {plan.energy / 3600:.4g} Wh, more than the "
                            f"{battery * plan.usable_fraction:.4g} Wh usable of {battery:.4g} "
                            f"Wh: the battery runs out by {gone[0] / 86400:.1f} days, near "
                            f"{math.degrees(gone[1]):.4f},{math.degrees(gone[2]):.4f}")
        return plan


# -- endurance of optimal cycles ------------------------------------------------------------
#: Most speed levels of an optimal-cycle endurance study.
MAX_CYCLE_LEVELS = 20


@dataclass
class CycleEndurance:
    """Range and endurance of optimal cycles against speed (one hotel load).

    ``rows``: one dict per speed level with ``target_speed_kn``, ``speed_kn`` (the mean
    horizontal speed, the surfacing's share of time included, as the steady yos'),
    ``range_km``, ``endurance_days``, ``energy_per_km_j`` and the breakdown
    ``{pump, motors, hotel, surface}_j_per_km``; levels whose cycle failed are left out
    (``failed`` counts them).
    """

    status: str
    message: str
    depth_m: float
    hotel_w: float
    rows: list = field(default_factory=list)
    failed: int = 0
    messages: list = field(default_factory=list)
    yos_per_surfacing: int = 1
    intervals: int = 40
    top_depth: float = 3.0

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def best(self) -> dict:
        return max(self.rows, key=lambda r: r["range_km"])

    #: The vehicle argument of :meth:`optimize_command` (the CLI sets what the user gave).
    vehicle_arg: str = "kiost_ug400"

    def optimize_command(self, row: dict) -> str:
        """The ``optimize`` command that flies a row's cycle: the energy objective holding
        its yo speed (``yo_speed_kn``, the dive and climb only), on the same grid."""
        import shlex

        args = ["glider-ocp", "optimize", "--vehicle", self.vehicle_arg, "--objective",
                "energy", "--depth", f"{self.depth_m:g}", "--top-depth", f"{self.top_depth:g}",
                "--target-speed-kn", f"{row['yo_speed_kn']:.6f}", "--intervals",
                str(self.intervals), "--hotel-w", f"{self.hotel_w:g}"]
        if self.yos_per_surfacing != 1:
            args += ["--yos-per-surfacing", str(self.yos_per_surfacing)]
        return " ".join(shlex.quote(a) for a in args)

    def to_dict(self) -> dict[str, object]:
        out = {"status": self.status, "message": self.message, "depth_m": self.depth_m,
               "hotel_w": self.hotel_w, "levels": len(self.rows), "failed": self.failed}
        if self.rows:
            b = self.best()
            out.update(best_range_keys(b))
            out["optimize_command"] = self.optimize_command(b)
        return jsonable(out)


def cycle_endurance(model: GliderModel, depth: float, battery_wh: float | None = None,
                    levels: int = 5, yos_per_surfacing: int = 1, intervals: int = 40,
                    top_depth: float = 3.0, progress=None,
                    speeds=None, best_speed: float | None = None,
                    best_phase: float | None = None,
                    best_yo: tuple[float, float] | None = None) -> CycleEndurance:
    """Range and endurance of the energy-optimal cycles (:class:`CycleProblem` objective
    ``energy``: the least whole-vehicle energy per km at a mean speed), warm-started one from
    the last, or at the given target ``speeds`` [m/s] (each solved, none skipped). The
    vehicle's hotel load and battery are the model's (``battery_wh`` replaces the battery).
    range = E_battery f_usable / (E / x); mission speed = x / (T + t_s / n), yo speed x / T.

    Without ``speeds``: first the cycle of greatest range (the energy objective with its
    target below the optimum, so that it does not bind: 80 % of ``best_speed`` [m/s], the
    steady yos' best yo speed, lowered again while it binds; without ``best_speed`` 60 % of
    the fastest cycle's mean), then ``levels - 1`` cycles at target speeds between it and
    95 % of the fastest cycle's mean (slower cycles than the best-range one fly less far and
    last no longer per km: they are not asked for). ``best_phase`` [s]: the expected
    duration of its dive (the steady yo's), which clusters the grid at the turns
    (``make_optimizer``'s ``phase_hint``). ``best_yo``: the steady best-range yo's (ballast
    [kg], glide angle [rad]); with it and ``best_speed`` a single level (``levels`` 1) is
    solved from that yo alone (:func:`best_range_cycle`), the fastest cycle only when that
    fails."""
    from ..ocp import make_optimizer

    if speeds is not None:
        speeds = [float(v) for v in speeds]
        if not 1 <= len(speeds) <= MAX_CYCLE_LEVELS or not all(
                math.isfinite(v) and v > 0 for v in speeds):
            raise InputError.of("cycle_speeds_kn", ", ".join(f"{v / KNOT:g}" for v in speeds),
                                f"1 to {MAX_CYCLE_LEVELS} speeds > 0")
        levels = len(speeds)
    if not (isinstance(levels, int) and 1 <= levels <= MAX_CYCLE_LEVELS):
        raise InputError.of("cycles", repr(levels), f"an integer in [1, {MAX_CYCLE_LEVELS}]")
    v = model.values
    batt = float(v["battery_energy"] / 3600.0 if battery_wh is None else battery_wh)
    share = 1.0 / yos_per_surfacing
    base = {"depth": depth, "top_depth": top_depth, "surface_share": share}
    hotel = float(v["hotel_power"])
    usable = float(v["battery_usable_fraction"])
    out = CycleEndurance("ok", "", depth, hotel, yos_per_surfacing=yos_per_surfacing,
                         intervals=intervals, top_depth=top_depth)
    first = None
    if speeds is None and levels == 1 and best_speed and best_yo is not None:
        # the best-range cycle alone, from the steady best-range yo, without the fastest
        # cycle first (the loop below lowers its target from it while the target binds); the
        # fastest cycle first when it does not converge (a cycle that converged but misses
        # the re-simulation check on the finest transcription is the answer: another start
        # misses it alike)
        first = best_range_cycle(model, depth, top_depth, share, intervals, 0.8 * best_speed,
                                 best_yo, best_phase)
        if first is not None and first.status not in ("ok", "verification_failed"):
            first = None
    fastest = None
    if first is None:
        fastest, _ = solve_cycle(model, "speed", base, intervals=intervals)
        if not fastest.ok:
            return CycleEndurance(fastest.status, f"no cycle to {depth:g} m flies: "
                                  f"{fastest.message}", depth, hotel)
    vmax = fastest.mean_horizontal_speed if fastest is not None else math.inf
    opt = None

    def solve(target, start):
        nonlocal opt
        if opt is None:
            opt = make_optimizer(model, "energy", intervals=intervals, phase_hint=best_phase)
        q = opt.problem_values(depth=depth, top_depth=top_depth, target_speed=float(target),
                               surface_share=share)
        res = opt.solve(None, q, start=start)
        if not res.ok:  # the robust path: from the fastest cycle, on finer grids if need be
            res, _ = solve_cycle(model, "energy", {**base, "target_speed": float(target)},
                                 intervals=intervals, speed_result=fastest, refine_grid=True)
        return res

    def add(res, target, best=False):
        km = res.distance / 1000.0
        period = res.cycle_time + share * v["surface_time"]
        e_km = res.energy / km
        rng = batt * 3600.0 * usable / e_km
        row = {"target_speed_kn": float(target / KNOT),
               "speed_kn": res.distance / period / KNOT,
               "yo_speed_kn": res.mean_horizontal_speed / KNOT,
               "mission_speed_kn": res.distance / period / KNOT,
               "range_km": rng,
               "endurance_days": rng * 1000.0 / (res.distance / period) / 86400.0,
               "energy_per_km_j": e_km, "best_range": 1.0 if best else 0.0}
        row.update({f"{c}_j_per_km": e / km for c, e in res.energy_parts.items()})
        out.rows.append(row)

    def fail(what, res):
        out.failed += 1
        out.messages.append(f"{what}: {res.status} ({res.message})")

    if speeds is None:
        target = 0.8 * best_speed if best_speed else 0.6 * vmax
        last = fastest
        for _ in range(4):  # the target must not bind: then the cycle is the best one
            res = first if first is not None else solve(min(target, 0.95 * vmax), last)
            first = None
            if not res.ok or res.mean_horizontal_speed > 1.001 * target:
                break
            last, target = res, 0.7 * target
        if not res.ok:
            fail("the cycle of greatest range", res)
            fracs = []
        else:
            add(res, target, best=True)
            lo = res.mean_horizontal_speed
            fracs = [f for f in np.linspace(0.95 * vmax, lo, levels)[:-1] / vmax
                     if f * vmax > 1.01 * lo] if levels > 1 else []
            last = res
        if progress:
            progress(1, levels)
    else:
        fracs, last = [t / vmax for t in speeds], fastest
    for k, frac in enumerate(fracs):
        res = solve(frac * vmax, last)
        if not res.ok:
            fail(f"{frac:.0%} of the fastest mean", res)
            continue
        last = res
        add(res, frac * vmax)
        if progress:
            progress(k + 2, levels)
    if not out.rows:
        out.status = "infeasible" if any("infeasible" in m for m in out.messages) \
            else "solver_failed"
        out.message = "no speed level gave a cycle: " + "; ".join(out.messages)
    elif out.failed:
        # the best range may lie among the levels that failed: not a number to rely on
        out.status = "incomplete"
        out.message = (f"{out.failed} of the speed levels failed, so the best range may lie "
                       f"among them: {'; '.join(out.messages)}")
    return out

