"""Benchmark: the default 3-DOF cycle (kiost_ug400, 250 m, speed objective, 200 intervals).

Figures: NLP build time, cold solve (from the steady-glide guess), warm re-solve after a
1 % change of K_D0, and the 6-DOF cold solve. Targets (issue 4, 2 cores): build <= 1 s,
cold <= 0.5 s, warm <= 0.1 s, 6-DOF cold <= 10 s. The same-run baseline is the speed of the
straight-glide guess alone (what the solve adds to a steady-glide answer).

A table of the collocation degrees 1-3 (cold, warm, re-simulation error) follows: the
accuracy each buys against its time, on the same cycle.

Run: python scripts/bench_ocp.py [--intervals 200] [--method collocation|shooting]
         [--degree 2] [--skip-6dof] [--skip-degrees]
"""

from __future__ import annotations

import argparse
import time

from glider_ocp import GliderModel, load_vehicle
from glider_ocp.ocp import COLLOCATION_DEGREE, make_optimizer
from glider_ocp.units import mps_to_kn


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--intervals", type=int, default=200)
    ap.add_argument("--method", default="collocation")
    ap.add_argument("--intervals-6dof", type=int, default=200,
                    help="intervals of the 6-DOF cycle (default 200, as the 3-DOF one)")
    ap.add_argument("--degree", type=int, default=COLLOCATION_DEGREE)
    ap.add_argument("--skip-6dof", action="store_true")
    ap.add_argument("--skip-degrees", action="store_true", help="no table of degrees 1-3")
    a = ap.parse_args()
    model = GliderModel(load_vehicle("kiost_ug400"))
    t = time.perf_counter()
    opt = make_optimizer(model, "speed", method=a.method, intervals=a.intervals,
                         degree=a.degree)
    build = time.perf_counter() - t
    q = opt.problem_values(depth=250.0)
    t = time.perf_counter()
    x0 = opt.initial_guess(model.p0, q)
    guess = time.perf_counter() - t
    cold = opt.solve(model.p0, q)
    warm = opt.solve(model.pvec(K_D0=1.01 * model.values["K_D0"]), q, warm=True)
    deg = f", degree {a.degree}" if a.method == "collocation" else ""
    print(f"3-DOF {a.method}{deg}, {a.intervals} intervals, {x0.size} unknowns")
    print(f"  NLP build              : {build:8.3f} s   (target <= 1 s)")
    print(f"  steady-glide guess     : {guess:8.3f} s")
    print(f"  cold solve             : {cold.solve_time:8.3f} s   ({cold.iterations} iterations,"
          f" {cold.status}, {mps_to_kn(cold.mean_horizontal_speed):.4f} kn; target <= 0.5 s)")
    print(f"  warm re-solve, K_D0+1% : {warm.solve_time:8.3f} s   ({warm.iterations} iterations,"
          f" {warm.status}, {mps_to_kn(warm.mean_horizontal_speed):.4f} kn; target <= 0.1 s)")
    print(f"  ratio cold / warm      : {cold.solve_time / warm.solve_time:8.1f}x")
    print(f"  re-simulation error    : {cold.resim_final_error:.2e} m, violation "
          f"{cold.max_constraint_violation:.1e}")
    if not a.skip_6dof:
        t = time.perf_counter()
        opt6 = make_optimizer(model, "speed", dof="6dof", method=a.method,
                              intervals=a.intervals_6dof, degree=a.degree)
        b6 = time.perf_counter() - t
        r6 = opt6.solve(model.p0, q)
        print(f"6-DOF, {a.intervals_6dof} intervals: build {b6:.2f} s, cold solve "
              f"{r6.solve_time:.2f} s ({r6.iterations} "
              f"iterations, {r6.status}; target <= 10 s), "
              f"{mps_to_kn(r6.mean_horizontal_speed) if r6.ok else float('nan'):.4f} kn")
    if not a.skip_degrees and a.method == "collocation":
        print(f"3-DOF collocation degrees, {a.intervals} intervals (cold / warm re-solve, "
              "CVODES final position error, mean speed):")
        for d in (1, 2, 3):
            o = make_optimizer(model, "speed", intervals=a.intervals, degree=d)
            c = o.solve(model.p0, q)
            w = o.solve(model.pvec(K_D0=1.01 * model.values["K_D0"]), q, warm=True)
            print(f"  degree {d}: build {o.build_time:.2f} s, cold {c.solve_time:.3f} s "
                  f"({c.iterations} it), warm {w.solve_time:.3f} s ({w.iterations} it), "
                  f"error {c.resim_final_error:.1e} m, {mps_to_kn(c.mean_horizontal_speed):.5f}"
                  f" kn, {c.status}")


if __name__ == "__main__":
    main()
