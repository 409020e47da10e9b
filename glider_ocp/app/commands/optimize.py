"""``glider-ocp optimize``: optimal ballast and pitch schedules over cycles."""

from __future__ import annotations

import argparse
from dataclasses import replace

from ...errors import InfeasibleError, InputError
from ...missions.endurance import MAX_YOS_PER_SURFACING
from ...ocp import (
    COLLOCATION_DEGREE,
    COURSE_OBJECTIVES,
    DEFAULT_INTERVALS,
    FALLBACK_DEGREE,
    GRID_REFINEMENT,
    GUESSES,
    MAX_DEGREE,
    RANGE_TIME_BUDGET,
    SIZING_TIME_FACTOR,
    SPEED_HOLDS,
    RefinementPolicy,
    default_time_budget,
    solve_cycle,
)
from ...ocp.strategy import ENERGY_BUDGET, ENERGY_SPEED_FRACTION, RANGE_REFUSAL
from ...units import deg_to_rad, kn_to_mps
from ..files import prepare_out, save_figure, write_csv
from ..plots import new_axes, plot_pitch_schedule, plot_schedule
from .common import (
    add_ctd,
    add_current,
    add_hotel,
    finite,
    model_of,
    vehicle_request,
    with_profile,
)

NAME = "optimize"
HELP = "optimal ballast and pitch schedules over cycles"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_optimize_arguments(parser)


def add_cycle_arguments(parser: argparse.ArgumentParser) -> None:
    """The cycle's options (all but ``--problem``), shared with ``sensitivity``."""
    add_optimize_arguments(parser, with_problem=False)


def add_optimize_arguments(parser: argparse.ArgumentParser,
                           with_problem: bool = True) -> None:
    """Options of ``glider-ocp optimize`` (without ``--problem``: the cycle's options, which
    ``sensitivity`` shares)."""
    if with_problem:
        parser.add_argument("--problem", choices=("cycle", "sizing"), default="cycle",
                            help="cycle: best schedule; sizing: least bladder for the target "
                                 "speed (default cycle)")
        parser.add_argument("--speed-hold", choices=SPEED_HOLDS, default="legs",
                            help="sizing: hold the target speed at every node of the straight "
                                 "legs (the middle half of the depth band), or only on their "
                                 "mean (default legs)")
        add_ctd(parser)
        add_current(parser)
        parser.add_argument("--course-deg", type=finite("--course-deg"), default=None,
                            help="the course to make good [deg], clockwise from north, for "
                                 "the course objectives (default 0)")
        parser.add_argument("--yos-per-surfacing", type=int, default=1,
                            help="cycles flown between two surfacings: they share its time "
                                 "and energy (default 1)")
    course = COURSE_OBJECTIVES if with_problem else ()
    parser.add_argument("--objective", choices=("speed", "energy", "range", *course),
                        default="speed",
                        help="for --problem cycle (default speed)" + (
                            "; speed_made_good and energy_made_good: along --course-deg in "
                            "the current, the surfacing included, one heading per cycle "
                            "(3-DOF)" if with_problem else ""))
    add_hotel(parser)
    parser.add_argument("--depth", type=finite("--depth"), default=250.0,
                        help="bottom of the cycle [m] (default 250)")
    parser.add_argument("--top-depth", type=finite("--top-depth"), default=3.0,
                        help="top of the cycle [m] (default 3, below the surface layer)")
    parser.add_argument("--target-speed-kn", type=finite("--target-speed-kn"), default=None,
                        help="mean (energy) or straight-leg (sizing) horizontal speed [kn] "
                             f"(default: for energy {100 * ENERGY_SPEED_FRACTION:.0f} %% of "
                             "the fastest cycle's mean, for sizing the vehicle's design speed; "
                             "unused by speed and range)")
    parser.add_argument("--energy-budget-j", type=finite("--energy-budget-j"),
                        default=ENERGY_BUDGET,
                        help="the whole vehicle's energy per cycle (actuators, hotel load, "
                             "its share of the surfacing) for --objective range [J] (default "
                             f"{ENERGY_BUDGET:.0f}; a budget below "
                             f"{100 * RANGE_REFUSAL:.0f} %% of the cheapest cycle's, estimated "
                             "by a quick solve, is refused at once with the least workable "
                             "value)")
    parser.add_argument("--time-budget-s", type=finite("--time-budget-s"), default=None,
                        help=f"longest cycle time [s] (default {RANGE_TIME_BUDGET:.0f} for "
                             f"range, {SIZING_TIME_FACTOR:g} x the fastest cycle's time for "
                             "sizing, else none)")
    parser.add_argument("--model", choices=("3dof", "6dof"), default="3dof",
                        help="dynamics of the cycle: 3dof (vertical plane, default) or 6dof")
    parser.add_argument("--method", choices=("shooting", "collocation"), default="collocation",
                        help="transcription: collocation (Gauss-Legendre, default) or multiple "
                             "shooting (one implicit Gauss-Legendre step of --degree points an "
                             "interval, its stage equations solved by Newton's method inside "
                             "the step: collocation's discretisation with the stage unknowns "
                             "eliminated, the same optimum)")
    parser.add_argument("--intervals", type=int, default=None,
                        help=f"intervals, even, >= 10 (default {DEFAULT_INTERVALS}; "
                             f"solved again on {GRID_REFINEMENT} x as many when the cycle "
                             "still fails the re-simulation check)")
    parser.add_argument("--degree", type=int, default=None,
                        help="collocation points per interval (Gauss-Legendre, order 2 x "
                             f"degree), 1 to {MAX_DEGREE} (default {COLLOCATION_DEGREE}; "
                             f"solved again at {FALLBACK_DEGREE} when that cycle fails the "
                             "re-simulation check; for shooting the points of its step, not "
                             "raised)")
    parser.add_argument("--guess", choices=GUESSES, default="steady",
                        help="initial guess: straight steady glides, or a simulated cycle of "
                             "the sea-trial controller (default steady)")


def drop_unused(request: dict, objective: str) -> dict:
    """A cycle's request without what its objective does not use: the target speed (used
    by energy and sizing), the energy budget (range) and the course (the course
    objectives)."""
    unused = []
    if objective not in ("energy", "sizing"):
        unused += ["target_speed_kn", "target_speed_default"]
    if objective != "range":
        unused.append("energy_budget_j")
    if objective not in COURSE_OBJECTIVES:
        unused.append("course_deg")
    for k in unused:
        request.pop(k, None)
    return request


def run(args: argparse.Namespace, policy: RefinementPolicy | None = None) -> dict:
    """``glider-ocp optimize``: solve, verify, write the schedule and plots. ``policy``:
    the grid and degree defaults and their refinement (default :class:`RefinementPolicy`;
    the grid is refined only when ``--intervals`` is not given)."""
    objective = "sizing" if args.problem == "sizing" else args.objective
    time_given = args.time_budget_s is not None
    if args.time_budget_s is None:
        args.time_budget_s = default_time_budget(objective)
    if args.target_speed_kn is not None and not args.target_speed_kn > 0:
        raise InputError(f"--target-speed-kn {args.target_speed_kn:g}: must be > 0")
    if args.time_budget_s is not None and args.time_budget_s <= 0:
        raise InputError(f"--time-budget-s {args.time_budget_s:g}: must be > 0")
    model = model_of(args)
    tgt = None if args.target_speed_kn is None else kn_to_mps(args.target_speed_kn)
    yos = getattr(args, "yos_per_surfacing", 1)
    if not 1 <= yos <= MAX_YOS_PER_SURFACING:
        raise InputError.of("yos_per_surfacing", str(yos),
                            f"an integer in [1, {MAX_YOS_PER_SURFACING}]")
    qv = {"depth": args.depth, "top_depth": args.top_depth, "target_speed": tgt,
          "energy_budget": args.energy_budget_j, "time_budget": args.time_budget_s,
          "surface_share": 1.0 / yos,
          "course": deg_to_rad(getattr(args, "course_deg", None) or 0.0)}
    if getattr(args, "course_deg", None) is not None and objective not in COURSE_OBJECTIVES:
        raise InputError(f"--course-deg {args.course_deg:g}: only the course objectives "
                         f"({', '.join(COURSE_OBJECTIVES)}) make good a course",
                         field="course_deg")
    policy = replace(policy or RefinementPolicy(), refine_grid=args.intervals is None)
    intervals = policy.default_intervals if args.intervals is None else args.intervals
    hold = getattr(args, "speed_hold", "legs")
    res, opt = solve_cycle(model, objective, qv, args.model, args.method, intervals,
                           guess=getattr(args, "guess", "steady"),
                           degree=getattr(args, "degree", None), policy=policy,
                           speed_hold=hold)
    out = res.to_dict()
    out.update({"method": args.method, "intervals": opt.method.intervals})
    if args.method in ("collocation", "shooting"):  # shooting: its step's points
        out["collocation_degree"] = opt.method.degree
    if "request" in out:  # every setting the cycle was solved with, defaults included
        out["request"].update({
            "problem": args.problem, "objective": objective, "model": args.model,
            "method": args.method, "intervals": opt.method.intervals,
            "collocation_degree": getattr(opt.method, "degree", None),
            "guess": getattr(args, "guess", "steady"), **vehicle_request(model),
            "hotel_w": model.values["hotel_power"], "yos_per_surfacing": yos,
            "target_speed_default": (None if args.target_speed_kn is not None else
                                     f"{ENERGY_SPEED_FRACTION:.0%} of the fastest cycle's mean"
                                     if objective == "energy" else "the vehicle's design speed"
                                     if objective == "sizing" else "unused"),
            "time_budget_default": (None if time_given else
                                    f"{SIZING_TIME_FACTOR:g} x the fastest cycle's time"
                                    if objective == "sizing" else
                                    f"{RANGE_TIME_BUDGET:.0f} s" if objective == "range"
                                    else "none")})
        if objective == "sizing":
            out["request"]["speed_hold"] = hold
        drop_unused(out["request"], objective)
    if not res.ok:
        raise InfeasibleError(res.message, out)
    if prepare_out(args.out):
        write_csv(args.out / "schedule.csv", res.columns())
        fig, axes = new_axes(4, 1, size=(8, 2.2))
        plot_schedule(axes, res)
        save_figure(fig, args.out / "schedule.png")
        fig, axes = new_axes(2, 1, size=(8, 2.4))
        plot_pitch_schedule(axes, res, rate_limit=model.values["moving_mass_speed"])
        save_figure(fig, args.out / "schedule_pitch.png")
        out["files"] = [str(args.out / n) for n in ("schedule.csv", "schedule.png",
                                                    "schedule_pitch.png")]
    return with_profile(out, model)
