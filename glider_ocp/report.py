"""The main job: the full design analysis of a vehicle as markdown, PNG figures and JSON.

:func:`write_report` runs every section in :data:`SECTIONS`; each section takes a
:class:`ReportContext` and returns its markdown, its figures and its numbers, so that later
capabilities add a section without touching the others.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .errors import InfeasibleError
from .geometry import MyringHull, hull_summary
from .model import GliderModel, vehicle_summary
from .plots import (
    new_axes,
    plot_cos_sqrt_sin,
    plot_drag_speed,
    plot_hull,
    plot_path_angle_aoa,
    plot_speed_ballast,
    plot_speed_path_angle,
)
from .steady import SteadyGlide
from .units import KNOT, deg_to_rad, m3_to_l, mps_to_kn, rad_to_deg

#: The paper's stated mean drag coefficient, read on the frontal area (REFERENCES sec. 1).
PAPER_CD = 0.29
#: The paper's drag point: 5.4 N at 1.0 m/s (Fig. 2).
PAPER_DRAG_POINT = (1.0, 5.4)
_DRAG_PARAM = {"quadratic": "K_D0", "merckelbach": "Cd0", "seaglider": "b"}


def drag_reading(model: GliderModel, K_D0: float) -> np.ndarray:
    """Parameter vector whose zero-lift drag at the design speed is K_D0 V^2 [kg/m].

    Scales the family's parasitic-drag parameter (K_D0, Cd0 or b) and nothing else.
    """
    name = _DRAG_PARAM[model.vehicle.family]
    now = model.quadratic_coefficients()["K_D0"]
    return model.pvec(**{name: model.values[name] * K_D0 / now})


@dataclass
class ReportContext:
    """What the sections share: the model, its solvers, the output folder."""

    model: GliderModel
    out: Path
    results: dict = field(default_factory=dict)
    files: list[str] = field(default_factory=list)

    @cached_property
    def steady(self) -> SteadyGlide:
        return SteadyGlide(self.model)

    @cached_property
    def hull(self) -> MyringHull:
        return MyringHull.from_vehicle(self.model.vehicle)

    @cached_property
    def readings(self) -> dict[str, np.ndarray]:
        """The vehicle's own drag, and the paper's Cd 0.29 on the frontal area."""
        rho = self.model.values["rho"]
        k_cd = 0.5 * rho * PAPER_CD * float(self.hull.frontal_area())
        own = self.model.quadratic_coefficients()["K_D0"]
        return {f"K_D0 = {own:.3g} kg/m (file)": self.model.p0,
                f"K_D0 = {k_cd:.3g} kg/m (Cd 0.29 frontal)": drag_reading(self.model, k_cd)}

    def figure(self, name: str, fig) -> str:
        from .cli import save_figure

        save_figure(fig, self.out / name)
        self.files.append(str(self.out / name))
        return name


Section = Callable[[ReportContext], str]


def section_hull(ctx: ReportContext) -> str:
    m = ctx.model
    hs = hull_summary(ctx.hull, m.values["rho"])
    ctx.results["hull"] = hs
    fig, ax = new_axes(size=(8, 2.4))
    plot_hull(ax, ctx.hull, f"{m.vehicle.name}: Myring hull (Myring 1976 tail form)")
    img = ctx.figure("hull.png", fig)
    rows = "\n".join(f"| {k} | {v:.4g} |" for k, v in hs.items())
    return (f"## Hull\n\n![hull]({img})\n\n| quantity | value |\n|---|---|\n{rows}\n\n"
            f"The glider is trimmed neutral at mid-swing: displaced volume "
            f"{m.vehicle.displaced_volume:.4f} m3 = mass / rho.\n")


def section_coefficients(ctx: ReportContext) -> str:
    m = ctx.model
    summ = vehicle_summary(m)
    keys = ("K_D0", "K_D", "K_L0", "K_L", "K_M0", "K_M", "K_q")
    ctx.results["vehicle"] = {k: v for k, v in summ.items() if k != "values"}
    rows = "\n".join(f"| {k} | {summ[k]:.4g} |" for k in keys)
    am = ", ".join(f"{x:.3g}" for x in summ["added_mass_kg"])
    # Fig. 2: drag against speed under both readings
    v = np.linspace(0.2, 1.1, 50)
    drags = {}
    for name, p in ctx.readings.items():
        drags[name] = np.array([float(m.force_function(vi, 0.0, 0.0, p)[1]) for vi in v])
    fig, ax = new_axes()
    plot_drag_speed(ax, v, drags, {"paper Fig. 2: 5.4 N at 1 m/s": PAPER_DRAG_POINT})
    img2 = ctx.figure("fig2_drag_speed.png", fig)
    # Fig. 5: glide-path angle against angle of attack
    a = np.deg2rad(np.linspace(0.3, 10, 80))
    xis = {}
    for name, p in ctx.readings.items():
        LD = [m.force_function(m.design_speed, ai, 0.0, p) for ai in a]
        xis[name] = np.array([-math.atan(float(d) / float(lift)) for lift, d, _ in LD])
    fig, ax = new_axes()
    plot_path_angle_aoa(ax, a, xis)
    img5 = ctx.figure("fig5_path_angle_aoa.png", fig)
    return (f"## Hydrodynamic coefficients\n\nFamily `{m.vehicle.family}`; equivalent "
            f"quadratic coefficients at the design speed {m.design_speed:.4g} m/s:\n\n"
            f"| coefficient | SI value |\n|---|---|\n{rows}\n\nAdded mass (x, y, z): {am} kg "
            f"({m.sources['added_mass_z']}).\n\n![drag]({img2})\n\n"
            "Fig. 2 redone: drag against speed. The paper's drag point and its stated "
            "Cd = 0.29 are two different vehicles unless the reference area is 0.036 m2.\n\n"
            f"![path angle]({img5})\n\nFig. 5 redone: |xi| = atan(D/L) against alpha.\n")


def _fmt_glide(r) -> str:
    if not r.ok:
        return f"not reachable: {r.message}"
    d = r.to_dict()
    return (f"{d['ballast_kg']:.3f} kg ({d['ballast_volume_l']:.3f} L), glide "
            f"{d['glide_angle_deg']:.2f} deg, pitch {d['pitch_deg']:.2f} deg, alpha "
            f"{d['aoa_deg']:.2f} deg, V {d['speed_mps']:.3f} m/s, w "
            f"{d['vertical_speed_mps']:.3f} m/s, moving mass {d['moving_mass_offset_m']:.3f} m")


def section_glide(ctx: ReportContext) -> str:
    m, sg = ctx.model, ctx.steady
    target = m.design_speed
    res: dict[str, object] = {"target_speed_kn": mps_to_kn(target)}
    lines = []
    two_kn = {}
    for name, p in ctx.readings.items():
        r = sg.min_ballast(target, 1.0, p)
        two_kn[name] = r
        res[f"ballast_for_target: {name}"] = r.to_dict()
        lines.append(f"| {name} | {_fmt_glide(r)} |")
    first = next(iter(two_kn.values()))
    best_full = sg.max_speed(1.0)
    res["fastest_within_limits"] = best_full.to_dict()
    best_at = sg.best_angle(first.x["m0"]) if first.ok else None
    if best_at is not None:
        res["best_angle_at_target_ballast"] = best_at.to_dict()
    climb = sg.min_ballast(target, -1.0)
    res["ballast_for_target_climb"] = climb.to_dict()
    ctx.results["glide"] = res
    # Fig. 6: speeds against glide angle at the target ballast (or full ballast)
    hi = m.vehicle.ballast_limits[1]
    m0 = first.x["m0"] if first.ok else hi
    xi = -np.deg2rad(np.linspace(15, 85, 141))
    pol = sg.polar(m0, xi)
    fig, ax = new_axes()
    plot_speed_path_angle(ax, pol, f"({m0:.2f} kg)")
    img6 = ctx.figure("fig6_speed_path_angle.png", fig)
    fig, ax = new_axes()
    plot_cos_sqrt_sin(ax)
    img7 = ctx.figure("fig7_cos_sqrt_sin.png", fig)
    # Fig. 8: best horizontal speed against ballast, both readings
    ballast = np.linspace(0.05 * hi, hi, 20)
    speeds = {}
    for name, p in ctx.readings.items():
        u = []
        for b in ballast:
            r = sg.best_angle(float(b), p)
            u.append(r.horizontal_speed if r.ok else np.nan)
        speeds[name] = np.array(u)
    fig, ax = new_axes()
    plot_speed_ballast(ax, ballast, speeds, m.values["rho"], target)
    img8 = ctx.figure("fig8_speed_ballast.png", fig)
    res["fig8"] = {"ballast_kg": ballast.tolist(),
                   **{k: v.tolist() for k, v in speeds.items()}}
    return (f"## Steady glide\n\nLeast ballast that holds {mps_to_kn(target):.2f} kn "
            "horizontal on the dive, within the pitch, angle-of-attack, moving-mass and "
            f"ballast limits:\n\n| drag reading | result |\n|---|---|\n" + "\n".join(lines)
            + f"\n\nThe climb mirrors the dive: {_fmt_glide(climb)}.\n\n"
            f"Fastest steady dive within every limit: {_fmt_glide(best_full)}, "
            f"{mps_to_kn(best_full.horizontal_speed) if best_full.ok else math.nan:.2f} kn "
            f"horizontal (active limits: {', '.join(best_full.active_limits) or 'none'}).\n\n"
            + (f"Best glide angle at the {mps_to_kn(target):.2f} kn ballast: "
               f"{_fmt_glide(best_at)}.\n\n" if best_at is not None and best_at.ok else "")
            + f"![speeds]({img6})\n\nFig. 6 redone (grey: beyond a vehicle limit).\n\n"
            f"![cos sqrt sin]({img7})\n\nFig. 7 redone.\n\n![speed ballast]({img8})\n\n"
            "Fig. 8 redone: best horizontal speed against ballast.\n")


def section_differences(ctx: ReportContext) -> str:
    m = ctx.model
    z = math.atan(1 / math.sqrt(2))
    peak = math.cos(z) * math.sqrt(math.sin(z))
    zz = np.linspace(0.0, math.pi / 2, 20001)
    f = np.cos(zz) * np.sqrt(np.sin(zz))
    band = zz[f >= 0.987 * f.max()]
    hull = ctx.hull
    d, c, lf, length = (float(hull.diameter), float(hull.tail_length),
                        float(hull.nose_section + hull.mid_length), float(hull.length))
    t = math.tan(float(hull.tail_angle))
    # the paper's eq. (2) at x = l: its (x - l)^2 term vanishes, its (x - l_f)^3 term does not
    r_paper_end = d / 2 + (d / c**2 - t / c) * (length - lf) ** 3
    rho = m.values["rho"]
    af = float(hull.frontal_area())
    cd_frontal = 5.4 / (0.5 * rho * af * 1.0)
    d_cd = 0.5 * rho * PAPER_CD * af
    glide = ctx.results.get("glide", {})
    readings = [v for k, v in glide.items() if k.startswith("ballast_for_target:")]
    b = [r.get("ballast_kg", math.nan) if r.get("status") == "ok" else math.nan for r in readings]
    need_cd = ctx.steady.min_ballast(m.design_speed, 1.0, _lifted(ctx, ctx.readings),
                                     diagnose=False)
    b_cd = need_cd.x["m0"] if need_cd.ok else math.nan
    w_2kn = readings[0].get("vertical_speed_mps", math.nan) if readings else math.nan
    cycle_2kn = 2 * 255 / w_2kn if w_2kn and w_2kn > 0 else math.nan
    rows = [
        ("Eq. (3): path angle", "zeta = -tan(D/L)",
         "tan(xi) = -D/L (x force balance), i.e. abs(xi) = atan(D/L)"),
        ("Eq. (7) / Fig. 7: peak of cos z sqrt(sin z)", "0.657 at 34 deg",
         f"{peak:.4f} at {math.degrees(z):.2f} deg; within 1.3 % over "
         f"{math.degrees(band[0]):.1f}-{math.degrees(band[-1]):.1f} deg"),
        ("Cd 0.29 against 5.4 N at 1 m/s", "both stated",
         f"5.4 N is Cd {cd_frontal:.3f} on the frontal area {af:.4f} m2; Cd 0.29 is "
         f"{d_cd:.2f} N at 1 m/s; implied area {5.4 / (0.5 * rho * PAPER_CD):.4f} m2"),
        ("Ballast for 2 kn under the two readings", "not separated",
         f"{b[0] if b else math.nan:.3f} kg against {b_cd:.3f} kg (ratio "
         f"{b_cd / b[0] if b and b[0] else math.nan:.2f}) with the vehicle's limits lifted "
         "where needed"),
        ("Eq. (8)", "heave equation twice, sway missing",
         "full 6-DOF set as in eq. (11) (dynamics section)"),
        ("Eq. (11) yaw", "up", "ur"),
        ("Eq. (14)", "repeats eq. (13); eqs. (22)-(24) cited but absent",
         "bladder volume and its centre modelled explicitly (bladder_x_m)"),
        ("Eq. (2): Myring tail", "written in (x - l) and (x - l_f)",
         f"Myring's form in the distance into the tail; the printed form gives r(l) = "
         f"{r_paper_end:.3f} m instead of 0"),
        ("Sea-trial consistency", "2.11 kn, ~1900 s per 250 m cycle",
         f"2 kn at the optimum needs w = {w_2kn:.3f} m/s, about {cycle_2kn:.0f} s per "
         "255 m cycle; 1900 s means a mean abs(w) of 0.27 m/s (0.8-1.0 kn through the water)"),
        ("Eq. (15) speed", "u = dz/dt / (-sin theta)",
         "ignores the angle of attack and vertical water motion; judged on real data in the "
         "validation section"),
    ]
    ctx.results["differences"] = {
        "fig7_peak_deg": math.degrees(z), "fig7_peak_value": peak,
        "cd_frontal_of_5p4N": cd_frontal, "drag_at_1mps_cd029_n": d_cd,
        "ballast_for_target_kg": b, "ballast_for_target_cd029_lifted_kg": b_cd,
        "w_for_target_mps": w_2kn, "cycle_time_for_target_s": cycle_2kn,
        "paper_tail_radius_at_end_m": r_paper_end,
    }
    table = "\n".join(f"| {a} | {p} | {o} |" for a, p, o in rows)
    return ("## Where we differ from the paper\n\n| item | paper | this package |\n"
            f"|---|---|---|\n{table}\n")


def section_dynamics(ctx: ReportContext) -> str:
    """The simulated sea trial (on-board controller, 250 m, +-40 deg) beside the paper's."""
    from .simulation import plot_depth, plot_pitch, plot_speed, simulate

    m = ctx.model
    depth = min(250.0, 0.9 * m.values["depth_rating"])
    res = simulate(m, depth=depth, pitch_deg=min(40.0, m.vehicle.values["pitch_limit_deg"]))
    s = res.summary()
    ctx.results["dynamics"] = s
    fig, axes = new_axes(3, 1, size=(8, 2.4))
    plot_depth(axes[0], res)
    plot_pitch(axes[1], res)
    plot_speed(axes[2], res)
    img = ctx.figure("sea_trial_simulated.png", fig)
    w_mean = 2 * 255.0 / 1900.0
    rows = [
        ("cycle time [s]", "about 1900", f"{s['cycle_time_s']:.0f}"),
        ("deepest point [m]", "about 260", f"{s['max_depth_m']:.0f}"),
        ("peak speed [kn]", "2.11 (eq. 15)", f"{s['peak_speed_kn']:.2f} true, "
                                             f"{s['eq15_peak_speed_kn']:.2f} by eq. (15)"),
        ("mean speed dive / climb [kn]", "about 1.8 / 1.5",
         f"{s['mean_speed_kn_dive']:.2f} / {s['mean_speed_kn_climb']:.2f}"),
        ("pump energy [J]", "not given", f"{s['energy_j']:.0f}"),
        ("eq. (15) bias [%]", "not given", f"{s['eq15_bias_pct']:+.1f}"),
    ]
    table = "\n".join(f"| {a} | {p} | {o} |" for a, p, o in rows)
    return ("## Dynamics: the sea trial simulated\n\n"
            f"The on-board controller (pump to dive, inflect at {depth:.0f} m, pump back, hold "
            "+-40 deg with the moving mass) flies the 3-DOF model with the vehicle's actuator "
            f"limits.\n\n![sea trial]({img})\n\n| quantity | paper | simulated |\n|---|---|---|"
            f"\n{table}\n\nConsistency (REFERENCES sec. 1): 2 x 255 m in 1900 s is a mean "
            f"abs(w) of {w_mean:.2f} m/s, i.e. 0.8-1.0 kn through the water at 30-40 deg; the "
            "simulated engine needs about "
            f"{m.values['ballast_capacity'] / m.values['pump_flow']:.0f} s to swing the bladder "
            "at the surface flow, and its flow falls with depth, so the climb's pitch lags as "
            "in the paper. 2.11 kn is a peak of the depth-rate estimator, not a cycle mean.\n")


def section_cycle(ctx: ReportContext) -> str:
    """The speed-optimal cycle beside the controller's, and the 2 kn sizing."""
    from .ocp import plot_schedule, solve_cycle

    m = ctx.model
    depth = min(250.0, 0.9 * m.values["depth_rating"])
    res, opt = solve_cycle(m, "speed", {"depth": depth}, intervals=100)
    out: dict[str, object] = {"speed": res.to_dict()}
    text = "## Optimal cycle\n\n"
    if res.ok:
        fig, axes = new_axes(4, 1, size=(8, 2.2))
        plot_schedule(axes, res)
        img = ctx.figure("optimal_cycle.png", fig)
        d = res.to_dict()
        sim = ctx.results.get("dynamics", {})
        text += (f"Fastest periodic cycle between 3 m and {depth:.0f} m (3-DOF, collocation, "
                 f"100 intervals, degree {opt.method.degree}, verified by CVODES to "
                 f"{d['resim_final_error']:.1e} m): "
                 f"{d['cycle_time_s']:.0f} s, {d['horizontal_distance_m']:.0f} m, a mean of "
                 f"{d['mean_horizontal_speed_kn']:.2f} kn horizontal, "
                 f"{d['energy_j']:.0f} J of pump energy")
        if sim:
            text += (f"; the on-board controller's cycle makes "
                     f"{sim.get('mean_horizontal_speed_kn', math.nan):.2f} kn in "
                     f"{sim.get('cycle_time_s', math.nan):.0f} s")
        text += f".\n\n![optimal cycle]({img})\n\n"
    else:
        text += f"No optimal cycle: {res.message}\n\n"
    # the paper's design question with the dynamics: the least bladder for the design speed
    tgt = m.design_speed
    siz, _ = solve_cycle(m, "sizing", {"depth": depth, "target_speed": tgt}, intervals=100,
                         speed_result=res)
    out["sizing"] = siz.to_dict()
    text += f"### Sizing for {mps_to_kn(tgt):.1f} kn\n\n"
    if siz.ok:
        steady = SteadyGlide(m).min_ballast(tgt, diagnose=False)
        twice = (f" (twice the steady glide's {m3_to_l(steady.x['m0'] / m.values['rho']):.2f} L "
                 f"for that speed: {2 * m3_to_l(steady.x['m0'] / m.values['rho']):.2f} L)"
                 if steady.ok else "")
        have = m3_to_l(m.values["ballast_capacity"])
        text += (f"The smallest bladder with which the cycle holds {mps_to_kn(tgt):.1f} kn "
                 f"horizontal on its straight legs (the middle half of the depth band), within "
                 f"the pitch, angle-of-attack, moving-mass and pump limits and verified by "
                 f"CVODES: **{siz.to_dict()['bladder_capacity_l']:.2f} L**{twice}, with at "
                 f"most {siz.to_dict()['pump_flow_ccs']:.1f} cc/s of pump flow (the capacity "
                 f"is the bladder's whole swing, heavy to light); this vehicle's spans "
                 f"{have:.2f} L. The sized cycle takes {siz.cycle_time:.0f} s "
                 f"(`glider-ocp optimize --problem sizing --depth {depth:g} "
                 f"--target-speed-kn {mps_to_kn(tgt):.1f}`).\n\n")
    else:
        text += f"No sizing: {siz.message}\n\n"
    ctx.results["cycle"] = out
    return text


def _lifted(ctx: ReportContext, readings: dict[str, np.ndarray]) -> np.ndarray:
    """The Cd 0.29 reading with the ballast and moving-mass limits lifted."""
    p = list(readings.values())[-1].copy()
    names = ctx.model.params
    half = 0.5 * ctx.model.values["length"]
    p[names.index("ballast_capacity")] *= 20
    p[names.index("moving_mass_travel_min")] = -half
    p[names.index("moving_mass_travel_max")] = half
    return p


def _late(module: str, name: str = "report_section") -> Section:
    """A section defined in a later module (imported when the report runs)."""
    def run(ctx: ReportContext) -> str:
        mod = __import__(f"glider_ocp.{module}", fromlist=[name])
        return getattr(mod, name)(ctx)
    run.__name__ = f"{module}.{name}"
    return run


#: The report's sections, in order. Later capabilities append theirs.
SECTIONS: list[Section] = [section_hull, section_coefficients, section_glide,
                           section_differences, section_dynamics, section_cycle,
                           _late("sensitivity"), _late("calibration"), _late("codegen")]


def write_report(model: GliderModel, out: Path) -> dict:
    """Run every section, write ``report.md``, the PNGs and ``results.json`` into ``out``."""
    from .cli import atomic_write, write_json

    ctx = ReportContext(model, Path(out))
    parts = [f"# glider_ocp design report: {model.vehicle.name}\n\n{model.vehicle.description}\n"]
    for section in SECTIONS:
        parts.append(section(ctx))
    text = "\n".join(parts)
    atomic_write(ctx.out / "report.md", lambda tmp: tmp.write_text(text, encoding="utf-8"))
    ctx.results["status"] = "ok"
    write_json(ctx.out / "results.json", ctx.results)
    return {"status": "ok", "report": str(ctx.out / "report.md"),
            "results": str(ctx.out / "results.json"), "figures": ctx.files,
            "ballast_for_target_kg": {
                name: (r["ballast_kg"] if r.get("status") == "ok" else r.get("message"))
                for name, r in ((k.split(": ", 1)[1], v)
                                for k, v in ctx.results["glide"].items()
                                if k.startswith("ballast_for_target:"))}}


def polar_files(model: GliderModel, out: Path, n: int = 200) -> dict:
    """Glide polars as CSV and PNG: against glide angle at four ballasts, and against ballast.

    Columns: ballast_kg, ballast_volume_l, glide_angle_deg, pitch_deg, aoa_deg, speed_mps,
    horizontal_speed_mps, horizontal_speed_kn, vertical_speed_mps, moving_mass_offset_m,
    admissible (1 within every vehicle limit).
    """
    from .cli import save_figure, write_csv

    sg = SteadyGlide(model)
    rho = model.values["rho"]
    hi = model.vehicle.ballast_limits[1]
    xi = -np.deg2rad(np.linspace(10, 85, n))
    ballasts = hi * np.array([0.25, 0.5, 0.75, 1.0])
    cols: dict[str, list] = {k: [] for k in (
        "ballast_kg", "ballast_volume_l", "glide_angle_deg", "pitch_deg", "aoa_deg",
        "speed_mps", "horizontal_speed_mps", "horizontal_speed_kn", "vertical_speed_mps",
        "moving_mass_offset_m", "admissible")}
    fig, ax = new_axes()
    for b in ballasts:
        pol = sg.polar(float(b), xi)
        if b == hi:
            plot_speed_path_angle(ax, pol, f"({b:.2f} kg)")
        cols["ballast_kg"] += list(pol["ballast_kg"])
        cols["ballast_volume_l"] += list(m3_to_l(pol["ballast_kg"] / rho))
        cols["glide_angle_deg"] += list(np.rad2deg(pol["glide_angle"]))
        cols["pitch_deg"] += list(np.rad2deg(pol["theta"]))
        cols["aoa_deg"] += list(np.rad2deg(pol["alpha"]))
        cols["speed_mps"] += list(pol["V"])
        cols["horizontal_speed_mps"] += list(pol["horizontal_speed"])
        cols["horizontal_speed_kn"] += list(pol["horizontal_speed"] / KNOT)
        cols["vertical_speed_mps"] += list(pol["vertical_speed"])
        cols["moving_mass_offset_m"] += list(pol["rp1"])
        cols["admissible"] += list(pol["admissible"].astype(float))
    write_csv(out / "polar_glide_angle.csv", cols)
    save_figure(fig, out / "polar_glide_angle.png")
    # against ballast at a fixed glide angle of 35 deg, and the best angle per ballast
    bal = np.linspace(0.02 * hi, hi, n)
    pol = sg.polar(bal, -deg_to_rad(35.26))
    best = [sg.best_angle(float(b)) for b in bal[:: max(1, n // 40)]]
    fig, ax = new_axes()
    plot_speed_ballast(ax, bal, {"at 35.26 deg": pol["horizontal_speed"]}, rho,
                       model.design_speed)
    ax.plot(m3_to_l(np.array([r.x.get("m0", np.nan) for r in best]) / rho),
            [r.horizontal_speed / KNOT if r.ok else np.nan for r in best], "o", ms=3,
            label="best angle")
    ax.legend()
    write_csv(out / "polar_ballast.csv", {
        "ballast_kg": bal, "ballast_volume_l": m3_to_l(bal / rho),
        "glide_angle_deg": np.rad2deg(pol["glide_angle"]), "pitch_deg": np.rad2deg(pol["theta"]),
        "aoa_deg": np.rad2deg(pol["alpha"]), "speed_mps": pol["V"],
        "horizontal_speed_mps": pol["horizontal_speed"],
        "horizontal_speed_kn": pol["horizontal_speed"] / KNOT,
        "vertical_speed_mps": pol["vertical_speed"], "moving_mass_offset_m": pol["rp1"],
        "admissible": pol["admissible"].astype(float)})
    save_figure(fig, out / "polar_ballast.png")
    files = [str(out / f) for f in ("polar_glide_angle.csv", "polar_glide_angle.png",
                                    "polar_ballast.csv", "polar_ballast.png")]
    if not np.any(pol["admissible"]):
        raise InfeasibleError("no admissible steady glide on the polar grid")
    return {"status": "ok", "files": files, "points": int(len(cols["ballast_kg"]) + n),
            "best_glide_angle_deg": rad_to_deg(sg.max_speed(1.0).x.get("xi", math.nan))}
