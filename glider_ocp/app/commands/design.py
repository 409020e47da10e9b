"""``glider-ocp design``: the vehicle and its dive-climb schedule optimised together.

Decisions (``--vary``, default all but the wing sweep) are vehicle-file keys with bounds
(``--bounds KEY=LOW:HIGH``, file units; ``mass_kg=:HIGH`` is the transport limit on the
mass). With ``--out``: ``<vehicle>_designed.toml`` (the optimal vehicle), ``comparison.csv``
(every decision, the objective, mass, displacement and coefficients against the starting
vehicle), ``schedule.csv`` (the designed vehicle's cycle), ``sensitivity.csv`` (the optimum
against the fixed assumptions) and, with ``--pareto N``, ``pareto.csv`` and ``pareto.png``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ...design import (
    DECISIONS,
    DEFAULT_VARY,
    LIMIT_KEYS,
    MAX_PARETO,
    OBJECTIVE_UNITS,
    OBJECTIVES,
    CoDesign,
    DesignSpace,
    vehicle_text,
)
from ...design.study import (
    assumption_sensitivity,
    front_speeds,
    pareto_front,
    pareto_speeds,
)
from ...errors import InfeasibleError, InputError
from ...ocp import PROBLEM_PARAMS
from ...units import kn_to_mps, mps_to_kn
from ...vehicle import KEY_UNITS
from ..files import check_outputs, prepare_out, safe_name, save_figure, write_csv, write_text
from ..plots import new_axes, plot_design_pareto
from .common import Progress, add_ctd, add_progress, finite, model_of, with_profile

NAME = "design"
HELP = "co-design: hull, wings, engine, battery and schedule optimised together"
#: Most collocation intervals of a co-design's cycle.
MAX_INTERVALS = 200


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--objective", choices=OBJECTIVES, default="range",
                        help="range (km on the battery, as endurance's range_km), "
                             "energy_per_km (J/km, as optimize's energy_per_km_j) at the "
                             "target speed, or speed (kn; default range)")
    parser.add_argument("--target-speed-kn", type=finite("--target-speed-kn", positive=True),
                        default=None, help="mean horizontal speed to hold [kn] (default: the "
                                           "vehicle's design speed; unused by speed)")
    parser.add_argument("--depth", type=finite("--depth"), default=250.0,
                        help="bottom of the cycle [m] (default 250)")
    parser.add_argument("--top-depth", type=finite("--top-depth"), default=3.0,
                        help="top of the cycle [m] (default 3)")
    parser.add_argument("--vary", default=None, metavar="KEY,...",
                        help="decisions, vehicle-file keys (default all but wing_sweep_deg: "
                             f"{', '.join(DEFAULT_VARY)})")
    parser.add_argument("--bounds", default=None, metavar="KEY=LOW:HIGH,...",
                        help="KEY=LOW:HIGH,... in the file's units (either side may be empty: "
                             "the default); mass_kg=:HIGH the transport limit (default: the "
                             "starting vehicle's size and mass are the upper bounds)")
    add_progress(parser)
    parser.add_argument("--pareto", type=int, default=None, metavar="N",
                        help=f"N points (2 to {MAX_PARETO}) of the range-optimal designs' "
                             "speed against range, over 0.6-1.2 x the target speed")
    parser.add_argument("--intervals", type=int, default=100,
                        help=f"collocation intervals of the cycle, even, 10 to {MAX_INTERVALS} "
                             "(default 100, optimize's)")
    add_ctd(parser)


def parse_vary(text: str | None) -> tuple[str, ...]:
    if text is None:
        return DEFAULT_VARY
    names = tuple(dict.fromkeys(s.strip() for s in text.split(",") if s.strip()))
    bad = [n for n in names if n not in DECISIONS]
    if bad or not names:
        raise InputError.of("vary", text, f"comma-separated keys among {', '.join(DECISIONS)}")
    return names


def parse_bounds(text: str | None, vehicle_values: dict) -> dict[str, tuple[float, float]]:
    """``KEY=LOW:HIGH,...`` -> {key: (low, high)}, an empty side the default's."""
    out: dict[str, tuple[float, float]] = {}
    if not text:
        return out
    allowed = f"KEY=LOW:HIGH with KEY among {', '.join([*DECISIONS, *LIMIT_KEYS])}"
    for item in text.split(","):
        if not item.strip():
            continue
        key, sep, rng = item.partition("=")
        key = key.strip()
        lo_t, sep2, hi_t = rng.partition(":")
        if not sep or not sep2 or (key not in DECISIONS and key not in LIMIT_KEYS):
            raise InputError.of("bounds", item, allowed)
        if key in DECISIONS:
            dlo, dhi = DECISIONS[key].bounds(vehicle_values[key])
        else:
            dlo, dhi = 0.0, vehicle_values[key]
        try:
            lo = float(lo_t) if lo_t.strip() else dlo
            hi = float(hi_t) if hi_t.strip() else dhi
        except ValueError:
            raise InputError.of("bounds", item, allowed) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise InputError.of("bounds", item, "finite LOW <= HIGH")
        out[key] = (lo, hi)
    return out


def designed_name(model) -> str:
    """``<vehicle>_designed``: the vehicle's name (user text) reduced to a safe file name."""
    return safe_name(model.vehicle.name, f"--vehicle {model.vehicle.source or ''}: name",
                     "vehicle name") + "_designed"


def run(args: argparse.Namespace) -> dict:
    model = model_of(args)
    if args.out is not None:  # refused now, not after the solve
        check_outputs(args.out, [f"{designed_name(model)}.toml", "comparison.csv",
                                 "schedule.csv", "sensitivity.csv", "pareto.csv", "pareto.png"])
    if not (isinstance(args.intervals, int) and 10 <= args.intervals <= MAX_INTERVALS
            and args.intervals % 2 == 0):
        raise InputError.of("intervals", repr(args.intervals),
                            f"an even integer from 10 to {MAX_INTERVALS}")
    if args.pareto is not None:
        pareto_speeds(1.0, args.pareto)  # checks N
    space = DesignSpace(vary=parse_vary(args.vary),
                        bounds=parse_bounds(args.bounds, model.vehicle.values))
    with Progress(args, "design", unit="stage", total=2) as bar:  # build, solve
        cd = CoDesign(model, args.objective, space, intervals=args.intervals)
        bar(1)
        tgt = None if args.target_speed_kn is None else kn_to_mps(args.target_speed_kn)
        q = cd.problem_values(args.depth, args.top_depth, tgt)
        target = PROBLEM_PARAMS.unpack(q)["target_speed"]
        res = cd.solve(q)
        bar(2)
    out = res.to_dict()
    out["request"] = {"objective": args.objective, "depth_m": args.depth,
                      "top_depth_m": args.top_depth,
                      "target_speed_kn": mps_to_kn(target) if args.objective != "speed"
                      else None, "vary": list(space.vary), "intervals": args.intervals,
                      "vehicle": model.vehicle.name}
    if res.baseline is not None and not res.baseline.ok:
        out["baseline_message"] = (f"the starting vehicle alone: {res.baseline.status} "
                                   f"{res.baseline.message}")
    out["vehicle_file"] = None
    if not res.ok:
        raise InfeasibleError(res.message or f"status {res.status}", out)
    sens = assumption_sensitivity(cd, res)
    out["sensitivity"] = sens.to_dict()
    if res.baseline is not None and res.baseline.ok:
        try:
            out["start_gradient"] = cd.start_gradient(q, res.baseline)
        except RuntimeError as exc:  # a number not to be relied on: left out, with why
            out["start_gradient_message"] = f"not available: {exc}"
    pts = None
    if args.pareto is not None:
        front = cd if args.objective == "range" else CoDesign(model, "range",
                                                             intervals=args.intervals,
                                                             design_map=cd.map)
        speeds, reach = front_speeds(front, q, args.pareto)
        if reach is not None:
            out["reach"] = reach.to_dict()
        with Progress(args, "pareto", unit="design", total=len(speeds)) as bar:
            pts = pareto_front(front, q, speeds, start=res if front is cd else None,
                               progress=bar)
        out["pareto"] = [p.to_dict() for p in pts]
    if prepare_out(args.out):
        out["files"] = [str(f) for f in write_outputs(cd, res, sens, pts, Path(args.out))]
        out["vehicle_file"] = out["files"][0]
    failed = [p for p in pts or [] if p.status != "ok"]
    if failed:  # the front is not one to rely on: its files are written, failures marked
        out["status"] = "incomplete"
        out["message"] = (f"{len(failed)} of the {len(pts)} Pareto points failed: "
                          + ", ".join(f"{p.target_speed_kn:.3g} kn {p.status}" for p in failed)
                          + " (marked in pareto.csv and pareto.png)")
        raise InfeasibleError(out["message"], with_profile(out, model), keep_outputs=True)
    return with_profile(out, model)


def comparison_columns(res) -> dict[str, list]:
    """The comparison table: every decision, the objective, mass, displacement and the
    derived figures, starting vehicle against designed."""
    rows = [("objective_" + res.objective, OBJECTIVE_UNITS[res.objective],
             res.baseline_objective_value, res.objective_value)]
    for k, v in res.design.items():
        rows.append((k, v["unit"], v["start"], v["value"]))
    for k, v in res.figures.items():
        unit = next((u[0] for sfx, u in KEY_UNITS.items() if k.endswith(sfx)), "-")
        rows.append((k, unit, res.start_figures[k], v))
    change = [100 * (b / a - 1) if a and math.isfinite(a) and math.isfinite(b) else math.nan
              for _, _, a, b in rows]
    return {"quantity": [r[0] for r in rows], "unit": [r[1] for r in rows],
            "start": [r[2] for r in rows], "designed": [r[3] for r in rows],
            "change_pct": change}


def write_outputs(cd, res, sens, pts, out: Path) -> list[Path]:
    out = prepare_out(out)
    name = designed_name(cd.model)
    files = [out / f"{name}.toml", out / "comparison.csv", out / "schedule.csv"]
    write_text(files[0], vehicle_text(cd, res, name))
    write_csv(files[1], comparison_columns(res))
    write_csv(files[2], res.cycle.columns())
    if sens.status == "ok":
        f = out / "sensitivity.csv"
        cols = {"assumption": list(sens.objective), "nominal": list(sens.nominal.values()),
                "d_objective": list(sens.objective.values()),
                "elasticity": list(sens.elasticity.values())}
        for k in res.design:
            cols[f"d_{k}"] = [sens.decisions[a][k] for a in sens.objective]
        write_csv(f, cols)
        files.append(f)
    if pts:
        f = out / "pareto.csv"
        keys = list(res.design) if res.design else []
        cols = {"target_speed_kn": [p.target_speed_kn for p in pts],
                "status": [p.status for p in pts],
                "speed_kn": [p.speed_kn for p in pts], "range_km": [p.range_km for p in pts],
                "baseline_range_km": [p.baseline_range_km for p in pts]}
        for k in keys:
            cols[k] = [p.design.get(k, math.nan) for p in pts]
        write_csv(f, cols)
        fig, ax = new_axes(size=(7, 4))
        plot_design_pareto(ax, pts)
        save_figure(fig, out / "pareto.png")
        files += [f, out / "pareto.png"]
    return files
