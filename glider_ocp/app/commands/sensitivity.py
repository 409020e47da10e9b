"""``glider-ocp sensitivity``: exact sensitivities of optima.

The glide or cycle problem the options describe (:func:`build_problem`), its optimum checked
as ``optimize`` checks a cycle (re-simulation, then the finer transcriptions of
:func:`~glider_ocp.ocp.refinement_steps`), its sensitivities, elasticities and ranking, with
``--std`` the propagated standard deviations (and with ``--monte-carlo`` their Monte-Carlo
check), with ``--fd-check`` finite differences of re-solves; with ``--out`` the elasticity
table as CSV and the tornado plot.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from ...errors import InfeasibleError, InputError
from ...model import GliderModel
from ...ocp import (
    RefinementPolicy,
    check_energy_budget,
    default_time_budget,
    make_optimizer,
)
from ...ocp.strategy import ENERGY_SPEED_FRACTION
from ...sensitivity import (
    DEFAULT_PARAMS,
    CycleProblem,
    GlideProblem,
    SensitivityResult,
    finite_differences,
    monte_carlo,
    parse_std,
    relative_error,
    resolve_parameters,
    sensitivity,
    vehicle_parameter_names,
)
from ...sweep import EngineSettings
from ...sweep.montecarlo import sample_solver
from ...units import KNOT
from ..files import prepare_out, save_figure, write_csv
from ..plots import plot_tornado, tornado_axes
from .common import finite, model_of, progress_bar, vehicle_request
from .optimize import add_cycle_arguments, drop_unused

#: Most Monte-Carlo samples: a glide re-solve takes milliseconds, a cycle's about 0.2 s
#: (10000 cycles: about half an hour, with a progress bar).
MAX_MONTE_CARLO = {"glide": 1_000_000, "cycle": 10_000}
#: Most Monte-Carlo samples on a dask cluster (--scheduler ADDRESS), either problem: 10^6
#: cycles are about a quarter of an hour on 32 nodes of 16 cores (scripts/bench_sweep.py).
MAX_MONTE_CARLO_CLUSTER = 1_000_000
NAME = "sensitivity"
HELP = "exact sensitivities of optima"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``glider-ocp sensitivity`` (with those of ``glide`` and ``optimize``)."""
    parser.add_argument("--problem", choices=("glide", "cycle"), default="glide",
                        help="glide: the steady glide (default); cycle: the cycle OCP")
    parser.add_argument("--ballast-kg", type=finite("--ballast-kg"), default=None,
                        help="glide: best angle for this ballast [kg] (else least ballast)")
    parser.add_argument("--direction", choices=("dive", "climb"), default="dive",
                        help="glide with --target-speed-kn (default dive)")
    # the cycle's options, as in optimize (its --problem replaced by ours)
    add_cycle_arguments(parser)
    for action in parser._actions:  # the glide's meaning of the shared option
        if action.dest == "target_speed_kn":
            action.help += ("; glide: the least ballast's horizontal speed, default the "
                            "vehicle's design speed")
    parser.add_argument("--params", default=None,
                        help="comma-separated parameter names (default for glide: "
                             f"{','.join(DEFAULT_PARAMS['glide'])}; for cycle: "
                             f"{','.join(DEFAULT_PARAMS['cycle'])}; those the vehicle has)")
    parser.add_argument("--std", default=None,
                        help="parameter standard deviations NAME=VALUE,... (named units; "
                             "default none: no propagation)")
    parser.add_argument("--monte-carlo", type=int, default=0, metavar="N",
                        help="with --std: N warm-started re-solves to check the propagation "
                             "(default 0)")
    parser.add_argument("--fd-check", action="store_true",
                        help="check every derivative against central differences of re-solves "
                             "(cycle: at IPOPT tol 1e-12)")
    parser.add_argument("--progress", action="store_true",
                        help="show the Monte-Carlo progress bar even when stderr is no TTY "
                             "or with --json")
    parser.add_argument("--workers", type=int, default=1,
                        help="Monte Carlo: local worker processes of the sweep engine (default "
                             "1: in this process), or the LocalCluster's with --scheduler local")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS|local",
                        help="Monte Carlo on dask.distributed: tcp://HOST:PORT or local (needs "
                             "the distributed extra; default none: --workers local processes)")


def build_problem(model: GliderModel, args: argparse.Namespace,
                  policy: RefinementPolicy | None = None) -> GlideProblem | CycleProblem:
    """The glide or cycle problem the CLI arguments describe (a cycle's grid and degree,
    when not given, are ``policy``'s defaults)."""
    if args.problem == "glide":
        if getattr(args, "ballast_kg", None) is not None:
            return GlideProblem(model, "best_angle", ballast_kg=args.ballast_kg)
        ts = None if args.target_speed_kn is None else args.target_speed_kn * KNOT
        return GlideProblem(model, "min_ballast", target_speed=ts,
                            direction=1.0 if args.direction == "dive" else -1.0)
    policy = policy or RefinementPolicy()
    intervals = policy.default_intervals if args.intervals is None else args.intervals
    degree = getattr(args, "degree", None)
    opt = make_optimizer(model, args.objective, args.model, args.method, intervals,
                         degree=policy.default_degree if degree is None else degree)
    tgt = None if args.target_speed_kn is None else args.target_speed_kn * KNOT
    budget = args.time_budget_s  # as optimize's
    if budget is None:
        budget = default_time_budget(args.objective)
    if args.objective == "energy" and tgt is None:
        # as optimize's default: the energy cycle holds a fraction of the fastest cycle's mean
        # (the design speed is often beyond any cycle's)
        fastest = opt if args.objective == "speed" else make_optimizer(
            model, "speed", args.model, args.method, intervals,
            degree=policy.default_degree if degree is None else degree)
        first = fastest.solve(None, fastest.problem_values(args.depth, args.top_depth),
                              verify=False)
        if first.ok:
            tgt = ENERGY_SPEED_FRACTION * first.mean_horizontal_speed
    q = opt.problem_values(args.depth, args.top_depth, tgt, args.energy_budget_j, budget)
    if args.objective == "range":  # as optimize: a budget no cycle flies is refused at once
        check_energy_budget(model, q, args.model)
    return CycleProblem(model, opt, q)


def run(args: argparse.Namespace, policy: RefinementPolicy | None = None) -> dict:
    """``glider-ocp sensitivity``: sensitivities, elasticities, propagation, checks, files.
    A cycle is verified and refined as ``optimize`` does it (``policy``, default
    :class:`RefinementPolicy`; the grid only when ``--intervals`` is not given)."""
    cluster = getattr(args, "scheduler", None) not in (None, "local")
    cap = MAX_MONTE_CARLO_CLUSTER if cluster else MAX_MONTE_CARLO[args.problem]
    if not 0 <= args.monte_carlo <= cap:
        raise InputError(f"--monte-carlo {args.monte_carlo}: must be in [0, {cap}] for a "
                         f"{args.problem} (each sample is a warm re-solve: about "
                         f"{'0.2 s' if args.problem == 'cycle' else '5 ms'}"
                         + ("" if cluster else f"; up to {MAX_MONTE_CARLO_CLUSTER} on a "
                            "dask cluster, --scheduler tcp://HOST:PORT") + ")")
    if args.monte_carlo and not args.std:
        raise InputError("--monte-carlo N needs --std NAME=VALUE,...")
    # where the Monte-Carlo re-solves run (checked before any solve)
    settings = EngineSettings(args.workers, args.scheduler)
    names = ([s.strip() for s in args.params.split(",") if s.strip()] if args.params
             else None)
    model = model_of(args)
    policy = replace(policy or RefinementPolicy(), refine_grid=args.intervals is None)
    problem = build_problem(model, args, policy)
    if names is None:
        allowed = set(vehicle_parameter_names(model)) | set(problem.problem_names())
        names = [n for n in DEFAULT_PARAMS[problem.name] if n in allowed]
    if not names:
        raise InputError("--params: give at least one parameter name")
    # validate names and --std before any solve
    params = resolve_parameters(model, names, problem.problem_names(), problem.bound_names())
    std = parse_std(args.std, [q.name for q in params])
    sol = problem.solve(problem.p_nominal)
    check = verify_cycle(problem, sol)
    # as optimize: a cycle that fails the re-simulation check on the default transcription
    # is solved again at the fall-back degree, then on the finer grid, where the user left
    # them free; the sensitivities are taken of the first optimum that passes

    def attempt(n: int, d: int | None, state):
        finer = argparse.Namespace(**{**vars(args), "intervals": n, "degree": d})
        again = build_problem(model, finer, policy)
        s = again.solve(again.p_nominal)
        return again, s, verify_cycle(again, s)

    base = policy.default_intervals if args.intervals is None else args.intervals
    problem, sol, check = policy.refine(
        args.method, base, getattr(args, "degree", None), (problem, sol, check), attempt,
        lambda state: bool(state[2]) and state[2]["status"] == "verification_failed")
    if check and check["status"] != "ok":
        # as optimize: no numbers for a cycle that does not fly as planned
        raise InfeasibleError(sol["result"].message, {"status": check["status"],
                                                      "verification": check})
    res = sensitivity(problem, names, sol)
    out = res.to_dict()
    if check:
        out["verification"] = check
    if isinstance(problem, CycleProblem):  # the request solved, defaults included
        out["request"] = drop_unused({**sol["result"].to_dict().get("request", {}),
                                      "objective": args.objective, "model": args.model,
                                      "method": args.method, **vehicle_request(model)},
                                     args.objective)
    if args.fd_check:
        J_fd = finite_differences(problem, res, warm_from=sol, tight=True)
        rel = relative_error(res.central(), J_fd, np.array(list(res.outputs.values())),
                             res.parameters)
        out["fd_check"] = float(np.max(rel))
        out["fd_check_detail"] = {o: {q.name: float(rel[i, j])
                                      for j, q in enumerate(res.parameters)}
                                  for i, o in enumerate(res.outputs)}
    if std:
        out["propagated_std"] = res.propagate(std)
        if args.monte_carlo:
            show = args.progress or (not args.json and sys.stderr.isatty())
            with progress_bar(args.monte_carlo, show) as bar:
                solve = sample_solver(problem, res.parameters, sol, settings, bar.update)
                mc = monte_carlo(problem, res, std, args.monte_carlo, warm_from=sol,
                                 solve_samples=solve)
            out["monte_carlo_std"] = mc["std"]
            out["monte_carlo"] = {"samples": mc["samples"], "failed": mc["failed"],
                                  "mean": mc["mean"]}
    if prepare_out(args.out):
        out["files"] = write_files(res, args.out)
    return out


def verify_cycle(problem: GlideProblem | CycleProblem, sol: dict) -> dict | None:
    """The CVODES re-simulation check of a cycle optimum (None for a glide or a failed solve):
    status, final position error [m], largest constraint violation and the degree."""
    if not isinstance(problem, CycleProblem) or not sol["ok"]:
        return None
    res = sol["result"]
    npar = len(problem.model.params)
    pfull = problem.p_nominal
    problem.opt.verify(res, pfull[:npar], pfull[npar:])
    return {"status": res.status, "resim_final_error": res.resim_final_error,
            "max_constraint_violation": res.max_constraint_violation,
            "collocation_degree": (None if getattr(problem.opt.method, "scheme", "") == "rk4"
                                   else getattr(problem.opt.method, "degree", None)),
            "intervals": problem.opt.method.intervals}


def write_files(res: SensitivityResult, out: Path) -> list[str]:
    """``sensitivity_elasticity.csv`` (a row per output, a column per parameter, every value
    at full float64 precision) and ``sensitivity_tornado.png``."""
    out = Path(out)
    path = out / "sensitivity_elasticity.csv"
    write_csv(path, res.columns())
    fig, ax = tornado_axes(res)
    plot_tornado(ax, res)
    save_figure(fig, out / "sensitivity_tornado.png")
    return [str(path), str(out / "sensitivity_tornado.png")]


def _num(x, scale: float = 1.0) -> str:
    """A readable number: 4 significant digits, rounding noise (below 1e-9 of ``scale``)
    as 0, never "-0" (an elasticity, dimensionless, takes ``scale`` 1: below 1e-9 is 0)."""
    if x is None:
        return "n/a"
    x = float(x)
    if not np.isfinite(x):
        return "one-sided" if np.isnan(x) else str(x)
    if abs(x) <= 1e-9 * max(scale, 1e-300):
        return "0"
    text = f"{x:.4g}"
    return "0" if text in ("-0", "0") else text


def human(out: dict) -> str:
    """The human-readable form of the command's result: the outputs at the optimum, a table
    of elasticities (output by parameter), the ranking and the assumptions in words."""
    el = out.get("elasticity", {})
    params = list(out.get("parameters", {}))
    lines = [f"sensitivities of the {out.get('problem', '?')} optimum: {out.get('status')}", "",
             "at the optimum:"]
    lines += [f"  {k:<28} {_num(v)}" for k, v in out.get("outputs", {}).items()]
    lines += ["", "elasticities, d ln(output) / d ln(parameter):",
              "  " + f"{'output':<28}" + "".join(f"{q:>14}" for q in params)]
    for o, row in el.items():
        lines.append("  " + f"{o:<28}" + "".join(f"{_num(row.get(q)):>14}" for q in params))
    rank = out.get("ranking", [])
    if rank:
        lines += ["", f"ranked by |elasticity| of {rank[0]['output']}: " + ", ".join(
            f"{r['parameter']} {_num(r['elasticity'])}"
            for r in rank)]
    a = out.get("assumptions", {})
    if a:
        licq = "yes" if a.get("licq") else ("yes once the implied constraints are set aside"
                                            if a.get("licq_without_implied") else "no")
        yes = {True: "yes", False: "no"}
        lines += ["", "assumptions of the implicit function theorem:",
                  f"  independent active constraints (LICQ): {licq}",
                  f"  strict complementarity: {yes[bool(a.get('strict_complementarity'))]}",
                  f"  second-order sufficient: {yes[bool(a.get('second_order_sufficient'))]}"]
        if a.get("licq_note"):
            lines.append(f"  ({a['licq_note']})")
    for key in ("fd_check", "propagated_std", "monte_carlo_std", "verification", "files"):
        if key in out:
            lines.append(f"{key}: {out[key]}")
    return "\n".join(lines)
