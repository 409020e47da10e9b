"""Benchmark: exact sensitivities of the default cycle optimum against the cold solve and
against finite differences by re-solving, in the same run.

    python scripts/bench_sensitivity.py [--intervals 200]

Sensitivities of the speed-optimal cycle (collocation, the CLI's default 200 intervals) with
respect to 10 parameters: polish and checks of the KKT point, one KKT solve for all ten
directions, the outputs by the chain rule. Finite differences: two warm-started re-solves per
parameter (central). Targets: sensitivities <= 1x the cold solve, >= 20x faster than FD.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from glider_ocp import GliderModel, load_vehicle
from glider_ocp.ocp import make_optimizer
from glider_ocp.sensitivity import CycleProblem, finite_differences, relative_error, sensitivity

PARAMS = ["K_D0", "K_D", "K_L", "K_M", "mass_kg", "rho_kgm3", "ballast_capacity_kg",
          "pitch_limit_deg", "moving_mass_kg", "depth_m"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--intervals", type=int, default=100)
    ap.add_argument("--vehicle", default="kiost_ug400")
    args = ap.parse_args()
    model = GliderModel(load_vehicle(args.vehicle))
    t0 = time.perf_counter()
    opt = make_optimizer(model, "speed", intervals=args.intervals)
    t_build = time.perf_counter() - t0
    prob = CycleProblem(model, opt)
    t0 = time.perf_counter()
    res_cold = opt.solve()
    t_cold = time.perf_counter() - t0
    sol = prob.solve(prob.p_nominal)  # the optimum the sensitivities start from
    t0 = time.perf_counter()
    res = sensitivity(prob, PARAMS, sol)
    t_sens = time.perf_counter() - t0
    t0 = time.perf_counter()
    J_fd = finite_differences(prob, res, warm_from=sol)
    t_fd = time.perf_counter() - t0
    rel = relative_error(res.jacobian, J_fd, np.array(list(res.outputs.values())),
                         res.parameters)
    i = res.output_names.index("mean_horizontal_speed_kn")
    a = res.assumptions
    print(f"cycle: {args.intervals} intervals, {len(sol['x'])} variables, "
          f"{len(prob.lbg)} constraints; cold solve status {res_cold.status}")
    print(f"build (optimizer)            {t_build:8.3f} s")
    print(f"cold solve (incl. verify)    {t_cold:8.3f} s")
    print(f"sensitivities, 10 parameters {t_sens:8.3f} s   ({t_sens / t_cold:.2f}x the cold "
          "solve; target <= 1x)")
    print(f"finite differences (20 warm re-solves) {t_fd:8.3f} s   (sensitivities "
          f"{t_fd / t_sens:.1f}x faster; target >= 20x)")
    print(f"active set {a['active_set_size']}, LICQ {a['licq']}, strict complementarity "
          f"{a['strict_complementarity']}, KKT residual {a['kkt_residual']:.2e}, "
          f"solver {a['linear_solver']}")
    print(f"largest relative difference to FD: all outputs {rel.max():.2e}; mean speed "
          f"{rel[i].max():.2e} (FD of re-solves at IPOPT's tol 1e-8)")
    print("elasticities of the mean horizontal speed:")
    for j, q in enumerate(res.parameters):
        print(f"  {q.name:22s} {res.elasticity[i, j]:+.4f}")


if __name__ == "__main__":
    main()
