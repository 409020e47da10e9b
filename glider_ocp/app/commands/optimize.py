"""``glider-ocp optimize``: optimal ballast and pitch schedules over cycles."""

from __future__ import annotations

import argparse
from dataclasses import replace

from ...errors import InfeasibleError, InputError
from ...ocp import (
    COLLOCATION_DEGREE,
    DEFAULT_INTERVALS,
    FALLBACK_DEGREE,
    GRID_REFINEMENT,
    GUESSES,
    MAX_DEGREE,
    RefinementPolicy,
    default_time_budget,
    solve_cycle,
)
from ...units import kn_to_mps
from ..files import prepare_out, save_figure, write_csv
from ..plots import new_axes, plot_schedule
from .common import finite, model_of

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
                                 "speed")
    parser.add_argument("--objective", choices=("speed", "energy", "range"), default="speed",
                        help="for --problem cycle (default speed)")
    parser.add_argument("--depth", type=finite("--depth"), default=250.0,
                        help="bottom of the cycle [m] (default 250)")
    parser.add_argument("--top-depth", type=finite("--top-depth"), default=3.0,
                        help="top of the cycle [m] (default 3, below the surface layer)")
    parser.add_argument("--target-speed-kn", type=finite("--target-speed-kn"), default=None,
                        help="mean (energy) or straight-leg (sizing) horizontal speed [kn] "
                             "(default: for energy 90 %% of the fastest cycle's mean, for "
                             "sizing the vehicle's design speed)")
    parser.add_argument("--energy-budget-j", type=finite("--energy-budget-j"), default=2e4,
                        help="pump energy per cycle for --objective range [J] (default 20000)")
    parser.add_argument("--time-budget-s", type=finite("--time-budget-s"), default=None,
                        help="longest cycle time [s] (default 3600 for range, else none)")
    parser.add_argument("--model", choices=("3dof", "6dof"), default="3dof",
                        help="dynamics of the cycle: 3dof (vertical plane, default) or 6dof")
    parser.add_argument("--method", choices=("shooting", "collocation"), default="collocation",
                        help="transcription: collocation (Gauss-Legendre, default) or multiple "
                             "shooting with RK4")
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


def run(args: argparse.Namespace, policy: RefinementPolicy | None = None) -> dict:
    """``glider-ocp optimize``: solve, verify, write the schedule and plots. ``policy``:
    the grid and degree defaults and their refinement (default :class:`RefinementPolicy`;
    the grid is refined only when ``--intervals`` is not given)."""
    objective = "sizing" if args.problem == "sizing" else args.objective
    if args.time_budget_s is None:
        args.time_budget_s = default_time_budget(objective)
    if args.target_speed_kn is not None and not args.target_speed_kn > 0:
        raise InputError(f"--target-speed-kn {args.target_speed_kn:g}: must be > 0")
    if args.time_budget_s is not None and args.time_budget_s <= 0:
        raise InputError(f"--time-budget-s {args.time_budget_s:g}: must be > 0")
    model = model_of(args)
    tgt = None if args.target_speed_kn is None else kn_to_mps(args.target_speed_kn)
    qv = {"depth": args.depth, "top_depth": args.top_depth, "target_speed": tgt,
          "energy_budget": args.energy_budget_j, "time_budget": args.time_budget_s}
    policy = replace(policy or RefinementPolicy(), refine_grid=args.intervals is None)
    intervals = policy.default_intervals if args.intervals is None else args.intervals
    res, opt = solve_cycle(model, objective, qv, args.model, args.method, intervals,
                           guess=getattr(args, "guess", "steady"),
                           degree=getattr(args, "degree", None), policy=policy)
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
