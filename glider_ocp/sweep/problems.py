"""The problems a sweep solves, point by point, on the package's own entry points.

A problem is a small picklable description (:class:`SweepProblem`: the vehicle file's text,
the problem's options, the swept names) that a worker turns into a solver once
(:meth:`SweepProblem.build`, cached per process by :func:`glider_ocp.sweep.engine.solver_for`)
and then feeds point after point:

* ``glide``: :class:`~glider_ocp.steady.SteadyGlide` (the least ballast for a speed, the
  best angle for a ballast, or a given state), at a depth through
  :func:`~glider_ocp.statics.at_depth`, as ``glider-ocp glide`` solves it;
* ``cycle`` and ``sizing``: :class:`~glider_ocp.ocp.CycleOptimizer` built by
  :func:`~glider_ocp.ocp.make_optimizer` once per worker; the speed-optimal cycle first and
  the other objectives from it, as :func:`~glider_ocp.ocp.solve_cycle` does, each solve
  warm-started from the neighbouring point's optimum (primal and multipliers), the result
  verified by the CVODES re-simulation, a cycle that fails it solved once more at the
  fall-back degree when the degree is free;
* ``endurance``: :func:`glider_ocp.missions.endurance.endurance`.

A point's row holds the problem's JSON keys (numbers; nested objects flattened with ``_``),
its ``message`` and ``status``.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..model import GliderModel
from ..vehicle import Vehicle, parse_vehicle
from .params import VehicleParameters, vehicle_names

__all__ = ["PROBLEMS", "PROBLEM_PARAMETERS", "SweepProblem", "headline", "unit_of"]

#: The problems a sweep solves.
PROBLEMS = ("glide", "cycle", "sizing", "endurance")
#: Each problem's own parameters a sweep can vary, with their units.
PROBLEM_PARAMETERS: dict[str, dict[str, str]] = {
    "glide": {"target_speed_kn": "kn", "ballast_kg": "kg", "glide_angle_deg": "deg",
              "pitch_deg": "deg", "depth_m": "m"},
    "cycle": {"depth_m": "m", "top_depth_m": "m", "target_speed_kn": "kn",
              "energy_budget_j": "J", "time_budget_s": "s"},
    "sizing": {"depth_m": "m", "top_depth_m": "m", "target_speed_kn": "kn",
               "time_budget_s": "s"},
    "endurance": {"depth_m": "m", "hotel_w": "W", "battery_wh": "Wh",
                  "yos_per_surfacing": "1"},
}

#: Units of the JSON keys, by the suffix of their name (longest first).
_SUFFIX_UNITS = (("_j_per_km", "J/km"), ("_kgm3", "kg/m^3"), ("_mps", "m/s"),
                 ("_ccs", "cc/s"), ("_days", "d"), ("_deg", "deg"), ("_kg", "kg"),
                 ("_km", "km"), ("_kn", "kn"), ("_wh", "Wh"), ("_l", "L"), ("_j", "J"),
                 ("_n", "N"), ("_w", "W"), ("_s", "s"), ("_m", "m"))


#: Units of the keys whose name does not end in one.
_KEY_UNITS = {"resim_final_error": "m", "point_wall_s": "s", "iterations": "1"}


def unit_of(key: str) -> str:
    """The unit of a JSON key from its name (``"1"``: a number without one); a flattened
    key (``energy_breakdown_j_pump``) has its parent's (``energy_breakdown_j``)."""
    if key in _KEY_UNITS:
        return _KEY_UNITS[key]
    if key.startswith("breakdown_") or ("_per_km" in key and key.endswith("_j")):
        return "J/km"  # endurance's breakdown per consumer, the energy per km
    parts = key.split("_")
    for n in range(len(parts), 0, -1):
        unit = next((u for sfx, u in _SUFFIX_UNITS if "_".join(parts[:n]).endswith(sfx)),
                    None)
        if unit is not None:
            return unit
    return "1"


def headline(problem: SweepProblem) -> str:
    """The output a study's plots show: the problem's answer."""
    if problem.name == "glide":
        o = problem.options
        given = set(problem.names) | {k for k, v in o.items() if v is not None}
        return "ballast_kg" if "target_speed_kn" in given else "horizontal_speed_kn"
    if problem.name == "sizing":
        return "bladder_capacity_l"
    if problem.name == "endurance":
        return "range_km"
    return {"speed": "mean_horizontal_speed_kn", "energy": "energy_j",
            "range": "horizontal_distance_m"}[problem.options.get("objective", "speed")]


def _flat(out: dict) -> dict:
    """The numbers of a JSON object, nested objects flattened with ``_`` (lists dropped)."""
    row = {}
    for k, v in out.items():
        if isinstance(v, bool):
            continue
        if isinstance(v, int | float):
            row[k] = float(v)
        elif isinstance(v, dict) and k != "request":
            for k2, v2 in v.items():
                if isinstance(v2, int | float) and not isinstance(v2, bool):
                    row[f"{k}_{k2}"] = float(v2)
    row["message"] = str(out.get("message", "") or "")
    row["status"] = str(out.get("status", "failed"))
    return row


@dataclass(frozen=True)
class SweepProblem:
    """A problem to solve at every point of a study (picklable: it travels with the tasks).

    Attributes
    ----------
    name : str
        One of :data:`PROBLEMS`.
    vehicle_text, vehicle_source : str
        The vehicle file (TOML text) and where it came from.
    names : tuple of str
        The swept parameters (vehicle ones by public name, the problem's own of
        :data:`PROBLEM_PARAMETERS`), in the order of a point's values.
    options : dict
        The problem's fixed options (the command's, in its units).
    """

    name: str
    vehicle_text: str
    vehicle_source: str
    names: tuple[str, ...]
    options: dict = field(default_factory=dict, hash=False, compare=False)
    #: the ocean: a density profile (:class:`~glider_ocp.seawater.DensityProfile`) and a
    #: current (:class:`~glider_ocp.flow.CurrentProfile`), None for the file's constant rho
    #: and still water
    density: object = field(default=None, hash=False, compare=False)
    current: object = field(default=None, hash=False, compare=False)

    def key(self) -> tuple:
        """What a built solver depends on (the worker's cache key)."""
        return (self.name, self.vehicle_text, self.names,
                tuple(sorted((k, repr(v)) for k, v in self.options.items())),
                None if self.density is None else self.density.key,
                None if self.current is None else self.current.key())

    def model(self) -> GliderModel:
        """The base model: the vehicle in the problem's ocean."""
        return GliderModel(self.vehicle(), density=self.density, current=self.current)

    def vehicle(self) -> Vehicle:
        return parse_vehicle(self.vehicle_text, self.vehicle_source)

    def split(self, model: GliderModel) -> tuple[list[str], list[str]]:
        """The swept names as (vehicle parameters, problem parameters); :class:`InputError`
        (field ``param``) for a name that is neither."""
        own = PROBLEM_PARAMETERS[self.name]
        veh = vehicle_names(model)
        vn, pn = [], []
        for n in self.names:
            if n in own:
                pn.append(n)
            elif n in veh:
                vn.append(n)
            else:
                raise InputError.of(
                    "param", n, f"unknown parameter; the {self.name} problem takes "
                    f"{', '.join(own)}, or a vehicle parameter: {', '.join(veh)}")
        return vn, pn

    def build(self):
        """The solver of this problem (once per worker)."""
        cls = {"glide": GlideSolver, "cycle": CycleSolver, "sizing": CycleSolver,
               "endurance": EnduranceSolver}[self.name]
        return cls(self)


class _Solver:
    """What every problem's solver shares: the model of a point, chunk walking."""

    #: Does a solve take a warm start (the state of its neighbour's optimum)?
    warm = False

    def __init__(self, problem: SweepProblem):
        self.problem = problem
        self.base = problem.model()
        vn, pn = problem.split(self.base)
        self.vparams = VehicleParameters(self.base, vn)
        self.iv = [problem.names.index(n) for n in vn]
        self.ip = {n: problem.names.index(n) for n in pn}

    def point(self, values) -> tuple[GliderModel, dict]:
        """The point's model and its problem options (the fixed ones, the swept ones set)."""
        model = self.vparams.model([values[i] for i in self.iv])
        opts = dict(self.problem.options)
        opts.update({n: float(values[i]) for n, i in self.ip.items()})
        return model, opts

    def solve(self, values, state=None) -> tuple[dict, object]:
        """(row, state) of one point; ``state``: the neighbour's (warm start) or None."""
        raise NotImplementedError

    def solve_chunk(self, chunk) -> list[tuple[int, dict]]:
        """Every point of a chunk in its order, each from its neighbour's optimum (a failed
        warm solve retried cold before it is recorded)."""
        from ..errors import check_interrupt

        rows, state = [], None
        for i, values in zip(chunk.indices, chunk.values, strict=True):
            check_interrupt()
            t0 = time.perf_counter()
            row, new = self._guarded(values, state)
            if row["status"] != "ok" and state is not None:
                row, new = self._guarded(values, None)
                row["retried_cold"] = 1.0
            row["point_wall_s"] = time.perf_counter() - t0
            if row["status"] == "ok" and self.warm:
                state = new
            rows.append((int(i), row))
        return rows

    def _guarded(self, values, state):
        try:
            return self.solve(values, state)
        except InputError as exc:
            return {"message": str(exc), "status": "bad_input"}, None
        except (ArithmeticError, RuntimeError, ValueError) as exc:
            msg = " ".join(str(exc).split())[:300]
            return {"message": f"{type(exc).__name__}: {msg}", "status": "failed"}, None


class GlideSolver(_Solver):
    """The steady glide of ``glider-ocp glide`` (its options: ``target_speed_kn``,
    ``ballast_kg``, ``glide_angle_deg``, ``pitch_deg``, ``direction``, ``depth_m``)."""

    def __init__(self, problem: SweepProblem):
        from ..steady import SteadyGlide

        super().__init__(problem)
        self.sg = SteadyGlide(self.base)
        given = {k for k, v in problem.options.items() if v is not None} | set(self.ip)
        if "target_speed_kn" in given and "ballast_kg" in given:
            raise InputError("glide: give either ballast_kg or target_speed_kn, not both",
                             field="param")
        if "target_speed_kn" not in given and "ballast_kg" not in given:
            raise InputError("glide: give --target-speed-kn (or sweep target_speed_kn) or "
                             "--ballast-kg (or sweep ballast_kg)", field="param")
        if "target_speed_kn" in given and given & {"glide_angle_deg", "pitch_deg"}:
            raise InputError("glide: glide_angle_deg and pitch_deg go with ballast_kg",
                             field="param")
        if {"glide_angle_deg", "pitch_deg"} <= given:
            raise InputError("glide: give at most one of glide_angle_deg and pitch_deg",
                             field="param")

    def solve(self, values, state=None):
        from ..statics import at_depth
        from ..units import deg_to_rad, kn_to_mps

        model, o = self.point(values)
        sg = copy.copy(self.sg)  # the built NLP, the point's vehicle for guesses and messages
        sg.model = model
        p, dm = model.p0, 0.0
        depth = o.get("depth_m")
        if depth is not None:
            if not 0 <= depth <= model.values["depth_rating"]:
                raise InputError.of("depth_m", f"{depth:g}", f"must be in [0, "
                                    f"{model.values['depth_rating']:g}] m (the depth rating)")
            p, dm = at_depth(model, model.p0, depth)
        if o.get("target_speed_kn") is not None:
            if not o["target_speed_kn"] > 0:
                raise InputError.of("target_speed_kn", f"{o['target_speed_kn']:g}",
                                    "must be > 0")
            d = 1.0 if o.get("direction", "dive") == "dive" else -1.0
            res = sg.min_ballast(kn_to_mps(o["target_speed_kn"]), d, p)
        elif o.get("glide_angle_deg") is not None or o.get("pitch_deg") is not None:
            if o.get("pitch_deg") is not None and not -90 < o["pitch_deg"] < 90:
                raise InputError.of("pitch_deg", f"{o['pitch_deg']:g}", "must be in (-90, 90)")
            res = sg.state(o["ballast_kg"] + dm,
                           glide_angle=None if o.get("glide_angle_deg") is None
                           else deg_to_rad(o["glide_angle_deg"]),
                           pitch=None if o.get("pitch_deg") is None
                           else deg_to_rad(o["pitch_deg"]), p=p)
        else:
            res = sg.best_angle(o["ballast_kg"] + dm, p)
        out = res.to_dict()
        if res.ok and depth is not None:  # as the glide command: the engine's ballast
            rho_z = float(model.numeric(p).rho)
            out["net_buoyancy_kg"] = out["ballast_kg"]
            out["hull_weight_kg"] = dm
            out["ballast_kg"] = out["ballast_kg"] - dm
            out["ballast_volume_l"] = out["ballast_kg"] / rho_z * 1e3
            out["water_density_kgm3"] = rho_z
        if res.ok:
            out["bladder_volume_l"] = -out["ballast_volume_l"]
        return _flat(out), None


class CycleSolver(_Solver):
    """The cycle of ``glider-ocp optimize`` (options ``objective``, ``depth_m``,
    ``top_depth_m``, ``target_speed_kn``, ``energy_budget_j``, ``time_budget_s``, ``model``,
    ``method``, ``intervals``, ``degree``, ``guess``, ``speed_hold``), built once."""

    warm = True

    def __init__(self, problem: SweepProblem):
        from ..ocp import DEFAULT_INTERVALS, FALLBACK_DEGREE, make_optimizer
        from ..ocp.strategy import COLLOCATION_DEGREE

        super().__init__(problem)
        o = problem.options
        self.objective = "sizing" if problem.name == "sizing" else o.get("objective", "speed")
        self.dof, self.method = o.get("model", "3dof"), o.get("method", "collocation")
        self.intervals = int(o.get("intervals") or DEFAULT_INTERVALS)
        self.degree_free = o.get("degree") is None and self.method == "collocation"
        degree = COLLOCATION_DEGREE if o.get("degree") is None else int(o["degree"])
        hold = o.get("speed_hold", "legs")
        self.speed = make_optimizer(self.base, "speed", self.dof, self.method, self.intervals,
                                    degree=degree, depth_hint=float(o.get("depth_m", 250.0)))
        self.opt = self.speed if self.objective == "speed" else make_optimizer(
            self.base, self.objective, self.dof, self.method, self.intervals, degree=degree,
            depth_hint=float(o.get("depth_m", 250.0)), speed_hold=hold)
        self._fallback = None
        self._make = lambda obj: make_optimizer(
            self.base, obj, self.dof, self.method, self.intervals, degree=FALLBACK_DEGREE,
            speed_hold=hold)

    def _q(self, opts: dict, model: GliderModel, **over) -> np.ndarray:
        from ..ocp import default_time_budget
        from ..units import kn_to_mps

        tb = opts.get("time_budget_s")
        if tb is None:
            tb = default_time_budget(self.objective)
        ts = opts.get("target_speed_kn")
        kw = {"depth": float(opts.get("depth_m", 250.0)),
              "top_depth": float(opts.get("top_depth_m", 3.0)),
              "target_speed": None if ts is None else kn_to_mps(ts),
              "energy_budget": float(opts.get("energy_budget_j", 2e4))}
        if tb is not None:
            kw["time_budget"] = float(tb)
        kw.update(over)
        for k, v in kw.items():
            if k in ("target_speed", "time_budget") and v is not None and not v > 0:
                raise InputError.of(f"{k}_{'kn' if k == 'target_speed' else 's'}", v,
                                    "must be > 0")
        return self.opt.problem_values(**{k: v for k, v in kw.items() if v is not None})

    @staticmethod
    def _run(opt, p, q, warm_from, start=None, guess="steady"):
        if warm_from is not None:
            opt.last_solution = warm_from
            return opt.solve(p, q, warm=True, verify=False)
        return opt.solve(p, q, verify=False, start=start, guess=guess)

    def solve(self, values, state=None):
        from ..ocp import NO_TIME_BUDGET, PROBLEM_PARAMS, SIZING_TIME_FACTOR, CycleResult
        from ..ocp.strategy import ENERGY_SPEED_FRACTION, FASTEST_MARGIN, diagnose_cycle

        model, o = self.point(values)
        p = model.p0
        state = state or {}
        guess = o.get("guess", "steady")
        q = self._q(o, model)
        if self.objective == "speed":
            res = self._run(self.speed, p, q, state.get("speed"), guess=guess)
            opt, new = self.speed, {"speed": self.speed.last_solution}
        else:
            q_free = q.copy()
            q_free[PROBLEM_PARAMS.index("time_budget")] = NO_TIME_BUDGET
            first = self._run(self.speed, p, q_free, state.get("speed"), guess=guess)
            new = {"speed": self.speed.last_solution}
            if not first.ok:
                return _flat({**first.to_dict(), "message": "the fastest cycle, from which "
                              f"the {self.objective} cycle starts: {first.message}"}), None
            if self.objective == "energy" and o.get("target_speed_kn") is None:
                q[PROBLEM_PARAMS.index("target_speed")] = (ENERGY_SPEED_FRACTION
                                                           * first.mean_horizontal_speed)
            if self.objective == "sizing" and o.get("time_budget_s") is None:
                q[PROBLEM_PARAMS.index("time_budget")] = SIZING_TIME_FACTOR * first.cycle_time
            if self.objective == "energy" and q[PROBLEM_PARAMS.index("target_speed")] > \
                    FASTEST_MARGIN * first.mean_horizontal_speed:
                # beyond the fastest cycle's mean: refused at once, as solve_cycle does
                # (IPOPT takes tens of seconds to find it infeasible)
                res = CycleResult("infeasible", self.objective)
                res.message = diagnose_cycle(self.opt.problem, res, p, q, best=first)
                return _flat(res.to_dict()), new
            res = self._run(self.opt, p, q, state.get("obj"), start=first)
            opt = self.opt
            new["obj"] = self.opt.last_solution
        if res.ok:
            opt.verify(res, p, q)
            if res.status == "verification_failed" and self.degree_free:
                # as optimize: once more at the fall-back degree, from the failed cycle
                if self._fallback is None:
                    self._fallback = self._make(self.objective)
                again = self._fallback.solve(p, q, start=res)
                if again.ok:
                    self._fallback.verify(again, p, q)
                if again.status in ("ok", "verification_failed"):
                    again.solve_time += res.solve_time
                    again.iterations += res.iterations
                    res, opt = again, self._fallback
        out = res.to_dict()
        if res.status in ("ok", "verification_failed"):
            out["intervals"] = opt.method.intervals
            if self.method == "collocation":
                out["collocation_degree"] = opt.method.degree
        ok = res.ok and opt is not self._fallback
        return _flat(out), (new if ok else None)


class EnduranceSolver(_Solver):
    """``glider-ocp endurance`` (options ``depth_m``, ``hotel_w``, ``battery_wh``,
    ``yos_per_surfacing``)."""

    def solve(self, values, state=None):
        from ..missions.endurance import endurance

        model, o = self.point(values)
        depth = o.get("depth_m")
        if depth is None:
            depth = min(1000.0, 0.9 * model.values["depth_rating"])
        yos = o.get("yos_per_surfacing", 1)
        if isinstance(yos, float):
            if yos != math.floor(yos):
                raise InputError.of("yos_per_surfacing", f"{yos:g}", "must be an integer")
            yos = int(yos)
        res = endurance(model, depth=float(depth), hotel_w=o.get("hotel_w"),
                        battery_wh=o.get("battery_wh"), yos_per_surfacing=yos)
        out = res.to_dict()
        out.pop("best_range_speed_kn_by_hotel_w", None)
        return _flat(out), None
