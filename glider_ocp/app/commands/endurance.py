"""``glider-ocp endurance``: range and endurance against speed from the energy model.

With ``--out``, writes ``endurance.csv`` (one row per hotel load and speed level) and
``endurance.png`` (range against speed, one curve per hotel load).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ...errors import InputError
from ...missions.endurance import GLIDES, endurance
from ...missions.plans import MAX_CYCLE_LEVELS, cycle_endurance
from ...units import kn_to_mps
from ..files import write_csv, write_table_and_plot
from ..plots import plot_endurance
from .common import (
    DEFAULT_VEHICLE,
    Progress,
    add_ctd,
    add_progress,
    deliver,
    finite,
    model_of,
    with_profile,
)

#: Intervals of the optimal cycles: 60 with the grid clustered at the turns pass the CVODES
#: check on the Seaglider's 13 h best-range yo to 900 m (0.4 m; 40 missed by 1 m and 5 % of
#: the angle-of-attack limit at the turns).
CYCLE_INTERVALS = 60

NAME = "endurance"
HELP = "range and endurance against speed: steady yos and the vehicle's energy model"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--hotel-w", type=finite("--hotel-w"), default=None,
                        help="hotel load [W] (default: the vehicle file's hotel_power_w)")
    parser.add_argument("--battery-wh", type=finite("--battery-wh"), default=None,
                        help="battery energy [Wh] (default: the vehicle file's "
                             "battery_energy_wh)")
    parser.add_argument("--depth", type=finite("--depth"), default=None,
                        help="yo depth [m] (default: 90 %% of the depth rating, at most 1000)")
    parser.add_argument("--yos-per-surfacing", type=int, default=1,
                        help="yos flown between two surfacings (default 1)")
    parser.add_argument("--cycles", type=int, default=1,
                        help="optimal cycles (the cycle OCP's least energy per km at a mean "
                             "speed, at the vehicle's hotel load): the one of greatest range, "
                             "then levels up to 95 %% of the fastest cycle's mean; 0 for "
                             "steady yos only (default 1: the best-range cycle, at most 20)")
    parser.add_argument("--cycle-speeds-kn", default=None, metavar="S1,S2,...",
                        help="the optimal cycles at these mean speeds [kn] instead of "
                             "--cycles levels (default none)")
    parser.add_argument("--glide", choices=GLIDES, default="best_range",
                        help="the glide angle of each ballast's steady yo: that of greatest "
                             "range, or its fastest (the report's published-range table) "
                             "(default best_range)")
    add_progress(parser)
    add_ctd(parser)


def run(args: argparse.Namespace) -> dict:
    model = model_of(args)
    depth = args.depth if args.depth is not None else min(1000.0,
                                                           0.9 * model.values["depth_rating"])
    res = endurance(model, depth=depth, hotel_w=args.hotel_w, battery_wh=args.battery_wh,
                    yos_per_surfacing=args.yos_per_surfacing,
                    glide=getattr(args, "glide", "best_range"))
    if not 0 <= args.cycles <= MAX_CYCLE_LEVELS:
        raise InputError.of("cycles", str(args.cycles), f"an integer in [0, "
                            f"{MAX_CYCLE_LEVELS}] (0: steady yos only)")
    speeds = None
    if args.cycle_speeds_kn is not None:
        try:
            speeds = [kn_to_mps(float(t)) for t in args.cycle_speeds_kn.split(",")]
        except ValueError:
            raise InputError.of("cycle_speeds_kn", args.cycle_speeds_kn,
                                "comma-separated speeds [kn]") from None
    if (args.cycles or speeds) and res.ok:
        best = res.best()
        with Progress(args, "endurance cycles", unit="cycle") as bar:
            res.cycles = cycle_endurance(model, min(depth, model.values["depth_rating"]),
                                         args.battery_wh, args.cycles or 1,
                                         args.yos_per_surfacing, speeds=speeds,
                                         intervals=CYCLE_INTERVALS,
                                         best_speed=kn_to_mps(best["yo_speed_kn"]),
                                         best_phase=depth / math.tan(math.radians(
                                             best["glide_angle_deg"])) / kn_to_mps(
                                             best["yo_speed_kn"]), progress=bar,
                                         best_yo=(best["ballast_kg"],
                                                  math.radians(best["glide_angle_deg"])))
        res.cycles.vehicle_arg = args.vehicle or DEFAULT_VEHICLE
        if not res.cycles.ok:  # asked for, not all there: the study is not one to rely on
            res.status = "incomplete"
            res.message = f"the optimal cycles: {res.cycles.status}: {res.cycles.message}"
    return with_profile(deliver(res, args, write_outputs), model)


def write_outputs(res, out: Path) -> list[Path]:
    """``endurance.csv`` and ``endurance.png`` into ``out`` (created), and with optimal
    cycles ``endurance_cycles.csv`` (one row per speed level)."""
    files = write_table_and_plot(out, "endurance", res, plot_endurance, size=(8, 4.5))
    if res.cycles is not None and res.cycles.rows:
        import numpy as np

        rows = res.cycles.rows
        write_csv(out / "endurance_cycles.csv",
                  {k: np.array([r[k] for r in rows], float) for k in rows[0]})
        files.append(out / "endurance_cycles.csv")
    return files
