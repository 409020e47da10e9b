"""Range and endurance of steady yos from the vehicle's energy model.

A yo to depth D glides down and up with the ballast m0 (heavy down, the same light up) at
a glide angle xi, and spends ``surface_time`` at the surface. ``glide="best_range"`` (the
default) flies each ballast at the glide angle of greatest range at the hotel load, among
:data:`ANGLES` angles from the ballast's fastest glide down to :data:`SHALLOWEST_GLIDE`
(those the vehicle's limits admit: a flatter glide needs a larger angle of attack and more
pitch authority); ``glide="fastest"`` at its fastest glide only. Per yo (SI)::

    T      = D / w_dive + D / w_climb                               [s], below the surface
    X      = D / tan|xi_dive| + D / tan|xi_climb|                   [m], horizontal
    E      = glider_ocp.energy.steady_yo: the one energy model's    [J]
             pump    rho g D (2 m0 / rho) / eta                     the swing at depth
             motors  P_mm 2 |rp1_dive - rp1_climb| / v_mm + 2 E_valve
             hotel   P_hotel T                                      below the surface
             surface (P_hotel + P_surface) t_s / n                  (GPS, telemetry)
    energy per km = E / (X / 1000);  range = E_battery f_usable / (E / X)
    endurance = range / (X / (T + t_s / n))

The pump's hydraulic work rho g D dV is done at the bottom of the yo (the valve lets the
oil back at the surface for free), at the engine's efficiency; n yos share one surfacing.
Steady glides come from :class:`glider_ocp.steady.SteadyGlide`; the glides the engine
cannot hold, that break a limit or that fly flatter than the vehicle's least pitch
(``min_pitch_deg``, which the cycle OCP holds on its legs) are left out. A stated
simplification: no turn, no inflection transients (the cycle OCP has them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np

from .. import energy
from ..errors import InputError
from ..model import GliderModel
from ..results import jsonable
from ..solvers import COLD
from ..steady import SteadyGlide
from ..units import KNOT

#: Most speed levels and hotel loads an endurance study takes.
MAX_LEVELS = 200
MAX_HOTEL_LOADS = 20


@dataclass
class EnduranceResult:
    """Range and endurance against speed, for one or more hotel loads.

    ``curves``: hotel load [W] -> dict of arrays ``ballast_kg``, ``speed_kn`` (horizontal),
    ``range_km``, ``endurance_days``, ``energy_per_km_j`` and the breakdown per consumer
    ``hotel_j_per_km`` (below the surface), ``pump_j_per_km``, ``surface_j_per_km`` (the
    surfacing's share: its hotel load, GPS and telemetry), ``motors_j_per_km`` (the moving
    mass and the valve): :func:`glider_ocp.energy.steady_yo`, the meanings of
    :func:`glider_ocp.energy.breakdown` (the optimal cycles', the simulator's).
    """

    status: str
    message: str
    depth_m: float
    battery_wh: float
    usable_fraction: float
    hotel_w: float
    curves: dict[float, dict[str, np.ndarray]] = field(default_factory=dict)
    yos: int = 1
    #: the optimal cycles' study at the same hotel load, when asked (a result with
    #: ``to_dict()`` and ``rows``: :func:`glider_ocp.missions.plans.cycle_endurance`)
    cycles: object = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def best(self, hotel: float | None = None) -> dict[str, float]:
        """The speed of greatest range at a hotel load (default the study's) and its
        figures."""
        c = self.curves[self.hotel_w if hotel is None else hotel]
        i = int(np.nanargmax(c["range_km"]))
        return {k: float(v[i]) for k, v in c.items()}

    def to_dict(self) -> dict[str, object]:
        out: dict[str, object] = {"status": self.status, "message": self.message,
                                  "depth_m": self.depth_m, "yos_per_surfacing": self.yos,
                                  "battery_wh": self.battery_wh,
                                  "usable_fraction": self.usable_fraction,
                                  "hotel_w": self.hotel_w}
        if not self.curves:
            return out
        b = self.best()
        out.update(best_range_keys(b))
        out.update({"best_range_glide_angle_deg": b["glide_angle_deg"],
                    "best_range_ballast_kg": b["ballast_kg"],
                    "speeds": SPEED_MEANINGS,
                    "best_range_speed_kn_by_hotel_w": {
                        f"{h:g}": self.best(h)["speed_kn"] for h in self.curves}})
        # a best range at an end of the ballast levels is where the study stops, not a
        # maximum: say so (the range rises beyond it)
        edge = {f"{h:g}": ("slowest" if i == 0 else "fastest") for h, c in self.curves.items()
                for i in [int(np.nanargmax(c["range_km"]))] if i in (0, len(c["range_km"]) - 1)}
        if edge:
            out["best_at_edge"] = edge
            out["note"] = ("at hotel loads " + ", ".join(f"{h} W ({e})" for h, e in
                                                         edge.items())
                           + " the best range is at an end of the ballast levels (5 % to 100 "
                           "% of the engine), so the range would rise beyond them")
        if self.cycles is not None:
            out["optimal_cycles"] = self.cycles.to_dict()
        return jsonable(out)

    def columns(self) -> dict[str, np.ndarray]:
        """One row per (hotel load, speed level)."""
        cols: dict[str, list] = {}
        for h, c in self.curves.items():
            cols.setdefault("hotel_w", []).extend([h] * len(c["speed_kn"]))
            for k, v in c.items():
                cols.setdefault(k, []).extend(list(v))
        return {k: np.asarray(v, float) for k, v in cols.items()}


#: Glide angles tried per ballast level, the shallowest and the steepest [rad]
#: (``glide="best_range"``): 2.5 deg apart, the best of them refined
#: (:data:`ANGLE_REFINEMENTS`).
ANGLES = 25
SHALLOWEST_GLIDE = math.radians(5.0)
STEEPEST_GLIDE = math.radians(65.0)
#: Halvings of the bracket of the best grid angle (:meth:`_YoStudy.best_angles`): to
#: 2.5 deg / 2^9, 0.005 deg.
ANGLE_REFINEMENTS = 9
#: The two speeds every endurance result names (JSON ``speeds``).
SPEED_MEANINGS = {
    "yo_speed_kn": "the yo's own mean horizontal speed, dive and climb only (what optimize "
                   "--target-speed-kn holds)",
    "mission_speed_kn": "distance over time with the surfacings (speed_kn, "
                        "best_range_speed_kn: what range / endurance is)"}
#: The columns of a curve (:attr:`EnduranceResult.curves`): ``speed_kn`` is the mission
#: speed (``mission_speed_kn``, the surfacings' time included), ``yo_speed_kn`` the yo's own
#: mean horizontal speed (the dive and the climb only: what ``optimize --target-speed-kn``
#: holds); ``refined_optimum`` is 1 on the best range refined between the ballast levels.
CURVE_COLUMNS = ("ballast_kg", "speed_kn", "range_km", "endurance_days", "energy_per_km_j",
                 "hotel_j_per_km", "pump_j_per_km", "surface_j_per_km", "motors_j_per_km",
                 "glide_angle_deg", "yo_speed_kn", "mission_speed_kn", "refined_optimum")
#: The glide-angle choices of :func:`endurance`.
GLIDES = ("best_range", "fastest")
#: Shallowest yo [m]: the glide needs the hull submerged by a few diameters.
MIN_DEPTH = 5.0
#: Most yos between two surfacings.
MAX_YOS_PER_SURFACING = 1000


def best_range_keys(b: dict) -> dict[str, object]:
    """The JSON keys of a study's best-range row ``b`` (a curve's row, steady or optimal):
    range, endurance, the mission and yo speeds, energy per km and its parts [J/km]."""
    return {"range_km": b["range_km"], "endurance_days": b["endurance_days"],
            "best_range_speed_kn": b["speed_kn"], "best_range_yo_speed_kn": b["yo_speed_kn"],
            "best_range_mission_speed_kn": b["mission_speed_kn"],
            "energy_per_km_j": b["energy_per_km_j"],
            "breakdown": {k[:-9]: b[k] for k in b if k.endswith("_j_per_km")}}


def endurance(model: GliderModel, depth: float = 200.0, hotel_w: float | None = None,
              battery_wh: float | None = None, hotel_loads=None, levels: int = 24,
              p: np.ndarray | None = None, yos_per_surfacing: int = 1,
              glide: str = "best_range") -> EnduranceResult:
    """Range and endurance of steady yos to ``depth`` [m] against speed.

    Parameters
    ----------
    model : GliderModel
    depth : float
        Yo depth [m], in (0, depth_rating].
    hotel_w, battery_wh : float, optional
        Hotel load [W] and battery energy [Wh] (default the vehicle file's ``[energy]``).
    hotel_loads : sequence, optional
        Further hotel loads [W] for the family of curves (default 0.5x, 2x and 4x).
    levels : int
        Ballast levels from 5 % to 100 % of the heavy side.
    yos_per_surfacing : int
        Yos flown between two surfacings (a Slocum on a shallow shelf flies several): the
        surface time and its energy are shared among them.
    glide : {"best_range", "fastest"}
        The glide angle of each ballast: that of greatest range at each hotel load (among
        :data:`ANGLES` from the fastest glide to :data:`SHALLOWEST_GLIDE`), or the fastest.
    """
    v = model.values
    pv = model.p0 if p is None else np.asarray(p, float)
    pn = model.numeric(pv)
    if not (math.isfinite(depth) and MIN_DEPTH <= depth <= v["depth_rating"]):
        raise InputError.of("depth", f"{depth:g}", f"must be in [{MIN_DEPTH:g}, "
                            f"{v['depth_rating']:g}] m (a yo deep enough to glide, within the "
                            "depth rating)")
    hotel = float(v["hotel_power"] if hotel_w is None else hotel_w)
    batt = float(v["battery_energy"] / 3600.0 if battery_wh is None else battery_wh)
    if not (math.isfinite(hotel) and 0 <= hotel <= 1000):
        raise InputError.of("hotel_w", f"{hotel:g}", "must be in [0, 1000] W")
    if not (math.isfinite(batt) and 0 < batt <= 1e6):
        raise InputError.of("battery_wh", f"{batt:g}", "must be in (0, 1e6] Wh")
    if isinstance(yos_per_surfacing, bool) or not (
            isinstance(yos_per_surfacing, int) and 1 <= yos_per_surfacing
            <= MAX_YOS_PER_SURFACING):
        raise InputError.of("yos_per_surfacing", repr(yos_per_surfacing),
                            f"must be an integer in [1, {MAX_YOS_PER_SURFACING}]")
    if glide not in GLIDES:
        raise InputError.of("glide", repr(glide), f"one of {', '.join(GLIDES)}")
    if not (isinstance(levels, int) and 2 <= levels <= MAX_LEVELS):
        raise InputError.of("levels", repr(levels), f"must be an integer in [2, {MAX_LEVELS}]")
    loads = sorted({hotel, *(hotel_loads if hotel_loads is not None
                             else (0.5 * hotel, 2 * hotel, 4 * hotel))})
    if len(loads) > MAX_HOTEL_LOADS:
        raise InputError.of("hotel_loads", str(len(loads)), f"at most {MAX_HOTEL_LOADS}")
    sg = SteadyGlide(model)
    heavy = model.vehicle.ballast_limits[1]
    m0s = np.linspace(0.05, 1.0, levels) * heavy
    study = _YoStudy(sg, pn, pv, depth, yos_per_surfacing)
    usable = float(v["battery_usable_fraction"])
    curves = {}
    if glide == "fastest":
        yos = [study.fastest(float(m0)) for m0 in m0s]
        if not any(y is not None for y in yos):
            return _no_glide(depth, batt, v, hotel)
        for h in loads:
            curves[h] = study.curve([y for y in yos if y is not None], h, batt, usable)
        return EnduranceResult("ok", "", depth, batt, usable, hotel, curves, yos_per_surfacing)
    grid = study.grid(m0s)  # every level at every angle, one batched solve
    if not np.any(grid["ok"]):
        return _no_glide(depth, batt, v, hotel)
    per_load = study.best_angles(grid, m0s, loads)
    # the best range between the levels, refined in the ballast (the least point of the
    # parabola through the best level and its neighbours), then in the angle
    refined = {}
    for h in loads:
        yos = [y for y in per_load[h] if y is not None]
        e = np.array([study.per_km(y, h) for y in yos])
        k = int(np.argmin(e))
        if 0 < k < len(yos) - 1:
            m_ref = _vertex([y["m0"] for y in yos[k - 1:k + 2]], e[k - 1:k + 2])
            if m_ref is not None:
                refined[h] = (m_ref, e[k])
    if refined:
        ms = sorted({m for m, _ in refined.values()})
        ref = study.best_angles(study.grid(np.array(ms)), ms, list(refined))
        for h, (m_ref, e_best) in refined.items():
            y = ref[h][ms.index(m_ref)]
            if y is not None and study.per_km(y, h) < e_best:
                per_load[h].append({**y, "refined": 1.0})
    for h in loads:
        curves[h] = study.curve([y for y in per_load[h] if y is not None], h, batt, usable)
    return EnduranceResult("ok", "", depth, batt, usable, hotel, curves, yos_per_surfacing)


def _no_glide(depth, batt, v, hotel) -> EnduranceResult:
    return EnduranceResult("infeasible", "no ballast level gives a steady glide within the "
                           "vehicle's limits both ways", depth, batt,
                           float(v["battery_usable_fraction"]), hotel)


def _vertex(x, y) -> float | None:
    """The abscissa of the least point of the parabola through three points (None when it
    opens downwards or falls outside them)."""
    (x0, x1, x2), (y0, y1, y2) = (float(a) for a in x), (float(b) for b in y)
    den = (x0 - x1) * (x0 - x2) * (x1 - x2)
    a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den
    b = (x2 ** 2 * (y0 - y1) + x1 ** 2 * (y2 - y0) + x0 ** 2 * (y1 - y2)) / den
    if not a > 0:
        return None
    xv = -b / (2 * a)
    return xv if min(x0, x2) < xv < max(x0, x2) else None


class _YoStudy:
    """The steady yos of one study: each a dive at ballast m0 and glide angle -xi and a climb
    at -m0 and +xi (a yo), solved in batches (:meth:`SteadyGlide.glides`)."""

    def __init__(self, sg: SteadyGlide, pn, pv, depth: float, n: int):
        self.sg, self.pn, self.pv, self.depth, self.n = sg, pn, pv, depth, n
        #: the least |pitch| a yo may fly [rad] (the vehicle's ``min_pitch_deg``, as the
        #: cycle OCP holds on its legs)
        self.min_pitch = float(pn.min_pitch)
        self._at: dict[float, SimpleNamespace] = {}  # the parameters at each hotel load

    def yos(self, m0, xi) -> list[dict | None]:
        """The yos of the pairs (m0 [kg] > 0, xi [rad] > 0): a dict of the yo's figures per
        pair (None where the dive or the climb has no admissible steady glide)."""
        m0, xi = np.broadcast_arrays(np.asarray(m0, float).ravel(),
                                     np.asarray(xi, float).ravel())
        # each pair solved once (the hotel loads' brackets share many)
        pairs, back = np.unique(np.stack([m0, xi], axis=1), axis=0, return_inverse=True)
        m0, xi = pairs[:, 0], pairs[:, 1]
        M = m0.size
        g = self.sg.glides(np.concatenate([m0, -m0]), np.concatenate([-xi, xi]), self.pv)
        out = []
        for i in range(M):
            if not (g["ok"][i] and g["ok"][M + i]) or min(
                    abs(g["theta"][i]), abs(g["theta"][M + i])) < self.min_pitch - 1e-9:
                out.append(None)  # no steady glide, or flatter than the least pitch
                continue
            out.append(self._yo(float(m0[i]), float(xi[i]), float(xi[i]), abs(g["w_v"][i]),
                                abs(g["w_v"][M + i]), g["rp1"][i] - g["rp1"][M + i]))
        return [out[k] for k in np.ravel(back)]

    def _yo(self, m0: float, xi_dive: float, xi_climb: float, w_dive: float, w_climb: float,
            drp1: float) -> dict:
        """The figures of the yo at ballast m0 [kg] gliding down at |xi_dive| and up at
        |xi_climb| [rad] at the vertical speeds w [m/s], its moving mass ``drp1`` [m] apart
        between the two glides: the times and the distance, and what the energy model
        (:func:`glider_ocp.energy.steady_yo`) takes of it."""
        D = self.depth
        return {"m0": m0, "xi": (xi_dive + xi_climb) / 2, "T_glide": D / w_dive + D / w_climb,
                "X": D / math.tan(xi_dive) + D / math.tan(xi_climb),
                "swing": 2 * m0 / self.pn.rho, "travel": 2 * abs(float(drp1))}

    def parts(self, yo, hotel: float) -> dict[str, float]:
        """The yo's energy by consumer at a hotel load [W] (:func:`glider_ocp.energy.steady_yo`:
        ``pump``, ``motors``, ``hotel``, ``surface``, ``energy_j``) [J]."""
        ph = self._at.get(hotel)
        if ph is None:
            ph = self._at[hotel] = SimpleNamespace(**{**vars(self.pn), "hotel_power": hotel})
        return energy.steady_yo(ph, self.depth, yo["swing"], yo["travel"], yo["T_glide"],
                                1.0 / self.n)

    def grid(self, m0s) -> dict:
        """Every ballast level at each of :data:`ANGLES` glide angles from
        :data:`SHALLOWEST_GLIDE` to :data:`STEEPEST_GLIDE`."""
        xis = np.linspace(SHALLOWEST_GLIDE, STEEPEST_GLIDE, ANGLES)
        mm, xx = np.meshgrid(np.asarray(m0s, float), xis, indexing="ij")
        yos = self.yos(mm.ravel(), xx.ravel())
        return {"xi": xis, "yos": [yos[k * ANGLES:(k + 1) * ANGLES] for k in range(len(m0s))],
                "ok": np.array([y is not None for y in yos])}

    def period(self, yo) -> float:
        return yo["T_glide"] + self.pn.surface_time / self.n

    def per_km(self, yo, hotel: float) -> float:
        """Whole-vehicle energy per km [J] of a yo at a hotel load [W]."""
        return self.parts(yo, hotel)["energy_j"] / (yo["X"] / 1000.0)

    def best_angles(self, grid: dict, m0s, hotels) -> dict[float, list[dict | None]]:
        """Each level's yo at its glide angle of greatest range, for each hotel load: the
        best angle of the grid, refined by halving the bracket of its two neighbours
        :data:`ANGLE_REFINEMENTS` times (both halves probed each time, every level and load
        in one batch; an inadmissible angle counts as the worst, so that a limit where the
        range is greatest is found as closely), so that neighbouring levels follow one
        branch."""
        xis = grid["xi"]
        best: dict[float, list] = {}
        brackets = []  # [hotel, level, (a, ya), (b, yb), (c, yc)], yb the best so far
        for h in hotels:
            best[h] = []
            for k, row in enumerate(grid["yos"]):
                e = [self.per_km(y, h) if y is not None else np.inf for y in row]
                i = int(np.argmin(e))
                if not np.isfinite(e[i]):
                    best[h].append(None)
                    continue
                best[h].append(row[i])
                a, c = max(i - 1, 0), min(i + 1, len(e) - 1)
                brackets.append([h, k, (xis[a], row[a]), (xis[i], row[i]), (xis[c], row[c])])
        for _ in range(ANGLE_REFINEMENTS if brackets else 0):
            probes = [((a[0] + b[0]) / 2, (b[0] + c[0]) / 2) for _, _, a, b, c in brackets]
            ys = self.yos([m0s[br[1]] for br in brackets for _ in (0, 1)],
                          [x for pr in probes for x in pr])
            for n, br in enumerate(brackets):
                h, k, a, b, c = br
                pts = [a, ((a[0] + b[0]) / 2, ys[2 * n]), b, ((b[0] + c[0]) / 2, ys[2 * n + 1]), c]
                e = [self.per_km(y, h) if y is not None else np.inf for _, y in pts]
                i = int(np.argmin(e[1:4])) + 1  # the best inner point (b itself on a tie)
                if e[i] >= e[2]:
                    i = 2
                br[2:] = [pts[i - 1], pts[i], pts[i + 1]]
                best[h][k] = pts[i][1]
        return best

    def fastest(self, m0: float) -> dict | None:
        """The level's yo at its fastest glides (down and up, by the steady optimiser)."""
        d, c = self.sg.best_angle(m0, self.pv), self.sg.best_angle(-m0, self.pv)
        if not (d.ok and c.ok) or min(abs(d.x["theta"]), abs(c.x["theta"])) < (
                self.min_pitch - 1e-9):
            return None
        return self._yo(m0, abs(d.x["xi"]), abs(c.x["xi"]), abs(d.vertical_speed),
                        abs(c.vertical_speed), d.x["rp1"] - c.x["rp1"])

    def curve(self, yos: list[dict], hotel: float, batt: float, usable: float) -> dict:
        """The curve's columns (sorted by speed) of the yos at a hotel load."""
        c: dict[str, list] = {k: [] for k in CURVE_COLUMNS}
        for yo in yos:
            T, X = self.period(yo), yo["X"]
            km = X / 1000.0
            parts = self.parts(yo, hotel)
            e_km = parts.pop("energy_j") / km
            rng = batt * 3600.0 * usable / e_km
            c["ballast_kg"].append(yo["m0"])
            c["speed_kn"].append(X / T / KNOT)
            c["range_km"].append(rng)
            c["endurance_days"].append(rng * 1000.0 / (X / T) / 86400.0)
            c["energy_per_km_j"].append(e_km)
            for k, e in parts.items():
                c[f"{k}_j_per_km"].append(e / km)
            c["glide_angle_deg"].append(math.degrees(yo["xi"]))
            c["yo_speed_kn"].append(X / yo["T_glide"] / KNOT)
            c["mission_speed_kn"].append(X / T / KNOT)
            c["refined_optimum"].append(yo.get("refined", 0.0))
        order = np.argsort(c["speed_kn"], kind="stable")  # a curve against speed
        return {k: np.asarray(val, float)[order] for k, val in c.items()}

#: The IPOPT settings of :func:`best_range_cycle`: the cold solve's with the monotone barrier
#: update and 150 iterations. From the steady best-range yo it converged in 24-92
#: iterations on the built-ins' best-range cycles (100 m to their default depths) and found
#: the lower of their optima; the adaptive update took 113 (Seaglider, 900 m) and 141 with
#: its fall-back (KIOST, 100 m), and found a cycle 6.6 % dearer per km on the Seaglider at
#: 500 m.
BEST_RANGE_SOLVE = replace(COLD, mu_strategy="monotone", max_iter=150)
#: From the cycle itself on a finer transcription the barrier starts small (17 iterations
#: against 41 for the Seaglider's 100 m cycle at degree 3).
REFINE_SOLVE = replace(BEST_RANGE_SOLVE, mu_init=1e-4)


def best_range_cycle(model: GliderModel, depth: float, top_depth: float, share: float,
                     intervals: int, target: float, yo: tuple[float, float],
                     phase: float | None = None):
    """The energy-optimal cycle (objective ``energy``, mean speed >= ``target`` [m/s]) solved
    cold from the steady yo ``yo`` = (ballast [kg], glide angle [rad]) laid on the grid
    (:func:`glider_ocp.ocp.guesses.yo_guess`; ``phase`` [s] clusters the grid at the turns),
    with :data:`BEST_RANGE_SOLVE`; a cycle that fails the re-simulation check is solved
    again from itself on the finer transcriptions of :class:`~glider_ocp.ocp.RefinementPolicy`
    (the grid free). None when the yo has no steady glide."""
    from ..ocp import RefinementPolicy, make_optimizer
    from ..ocp.guesses import yo_guess

    def build(n, degree=None, settings=BEST_RANGE_SOLVE):
        return make_optimizer(model, "energy", intervals=n, phase_hint=phase, degree=degree,
                              ipopt_options=settings)

    opt = build(intervals)
    q = opt.problem_values(depth=depth, top_depth=top_depth, target_speed=target,
                           surface_share=share)
    guess = yo_guess(opt.problem, opt.grid, model.p0, q, *yo)
    if guess is None:
        return None
    res = opt.solve(None, q, start=guess)
    policy = RefinementPolicy(refine_grid=True)
    tried = [f"{intervals} intervals at degree {policy.default_degree}"]

    def attempt(n, d, res):
        again = build(n, d, REFINE_SOLVE).solve(None, q, start=res)
        again.solve_time += res.solve_time
        again.iterations += res.iterations
        tried.append(f"{n} intervals at degree {d}")
        return again if again.status in ("ok", "verification_failed") else res

    res = policy.refine("collocation", intervals, None, res, attempt,
                        lambda r: r.status == "verification_failed")
    if res.status == "verification_failed" and len(tried) > 1:
        res.message += f" (tried {', '.join(tried)})"
    return res
