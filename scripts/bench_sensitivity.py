"""Benchmark: exact sensitivities of the default cycle optimum against the cold solve and
against finite differences by re-solving, in the same run.

    python scripts/bench_sensitivity.py [--intervals 200] [--degree 2] [--no-accuracy]

Sensitivities of the speed-optimal cycle (collocation, the CLI's default 100 intervals) with
respect to 10 parameters: active set, polish and checks of the KKT point, one KKT solve for
all ten directions, the outputs by the chain rule. The mixed derivatives d(grad L, g)/dp are
built once per problem (like the solver itself) and reported as build time. Finite
differences: two warm-started re-solves per parameter (central), as ``--fd-check`` does.
Targets: sensitivities <= 1x the cold solve, >= 20x faster than finite differences.

Accuracy: the warm re-solves stop at IPOPT's tolerance (1e-7), which leaves the pump
schedule, and so the pump energy, loose in directions the objective hardly sees; their
differences say more about that tolerance than about the sensitivities. The comparison that
tests the sensitivities uses central differences of re-solves at tolerance 1e-12 (step 1e-4
relative), relative to max(|derivative|, 1e-5 |output| / |parameter|); one-sided
derivatives (a weakly active constraint that gives way on one side) are compared by the mean
of their two sides, which is what central differences measure.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from glider_ocp import GliderModel, load_vehicle
from glider_ocp.ocp import COLLOCATION_DEGREE, make_optimizer
from glider_ocp.sensitivity import CycleProblem, finite_differences, relative_error, sensitivity

PARAMS = ["K_D0", "K_D", "K_L", "K_M", "mass_kg", "rho_kgm3", "ballast_capacity_kg",
          "pitch_limit_deg", "moving_mass_kg", "depth_m"]


def report(label: str, rel: np.ndarray, res) -> None:
    worst = np.unravel_index(np.nanargmax(rel), rel.shape)
    per_output = ", ".join(f"{o} {np.nanmax(rel[i]):.1e}" for i, o in enumerate(res.outputs))
    print(f"{label}: largest {np.nanmax(rel):.2e} ({res.output_names[worst[0]]} w.r.t. "
          f"{res.parameters[worst[1]].name})\n    per output: {per_output}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--intervals", type=int, default=100)
    ap.add_argument("--degree", type=int, default=COLLOCATION_DEGREE)
    ap.add_argument("--vehicle", default="kiost_ug400")
    ap.add_argument("--no-accuracy", action="store_true",
                    help="skip the comparison with tight (tol 1e-12) finite differences")
    args = ap.parse_args()
    model = GliderModel(load_vehicle(args.vehicle))
    t0 = time.perf_counter()
    opt = make_optimizer(model, "speed", intervals=args.intervals, degree=args.degree)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    prob = CycleProblem(model, opt)
    t_build_sens = time.perf_counter() - t0
    t0 = time.perf_counter()
    res_cold = opt.solve()
    t_cold = time.perf_counter() - t0
    sol = prob.solve(prob.p_nominal)  # the optimum the sensitivities start from
    t0 = time.perf_counter()
    res = sensitivity(prob, PARAMS, sol)
    t_sens = time.perf_counter() - t0
    repeats = []
    for _ in range(2):
        t0 = time.perf_counter()
        sensitivity(prob, PARAMS, sol)
        repeats.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    J_fd = finite_differences(prob, res, warm_from=sol)
    t_fd = time.perf_counter() - t0
    y = np.array(list(res.outputs.values()))
    a = res.assumptions
    print(f"cycle: {args.intervals} intervals, {len(sol['x'])} variables, "
          f"{len(prob.lbg)} constraints; cold solve status {res_cold.status}")
    print(f"build (optimizer)            {t_build:8.3f} s")
    print(f"build (sensitivity functions){t_build_sens:8.3f} s   (once per problem)")
    print(f"cold solve (incl. verify)    {t_cold:8.3f} s")
    print(f"sensitivities, 10 parameters {t_sens:8.3f} s   ({t_sens / t_cold:.2f}x the cold "
          f"solve; target <= 1x); repeated: {', '.join(f'{t:.3f}' for t in repeats)} s")
    print(f"finite differences (20 warm re-solves) {t_fd:8.3f} s   (sensitivities "
          f"{t_fd / t_sens:.1f}x faster; target >= 20x)")
    implied = a["licq_check"].get("implied_by_dependent", {})
    print(f"active set {a['active_set_size']} ({sum(map(len, implied.values()))} "
          f"implied by dependent ones), LICQ {a['licq']}, strict complementarity "
          f"{a['strict_complementarity']}, second order {a['second_order_sufficient']}, "
          f"KKT residual {a['kkt_residual']:.2e}, solve residual {a['kkt_solve_residual']:.1e}, "
          f"{a['factorisations']} factorisation(s); {a['linear_solver']}")
    print(f"polish: {'; '.join(a['polish'])}")
    if res.one_sided:
        print(f"one-sided derivatives (right / left): {res.one_sided}")
    J = res.central()
    report("difference to FD of the warm re-solves (IPOPT tol 1e-7)",
           relative_error(J, J_fd, y, res.parameters), res)
    if not args.no_accuracy:
        t0 = time.perf_counter()
        J_tight = finite_differences(prob, res, warm_from=sol, tight=True)
        t_tight = time.perf_counter() - t0
        report(f"difference to FD of tight re-solves (tol 1e-12, {t_tight:.2f} s: "
               f"sensitivities {t_tight / t_sens:.1f}x faster)",
               relative_error(J, J_tight, y, res.parameters), res)
    i = res.output_names.index("mean_horizontal_speed_kn")
    print("elasticities of the mean horizontal speed:")
    for j, q in enumerate(res.parameters):
        print(f"  {q.name:22s} {res.elasticity[i, j]:+.4f}")


if __name__ == "__main__":
    main()
