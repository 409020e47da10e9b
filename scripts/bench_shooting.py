"""Benchmark: multiple shooting against collocation on the same cycle, grid and degree.

Issue 28, target 2: shooting within 3x of collocation's solve time at 100 and 200 intervals,
with a re-simulation error no worse than collocation's. For each vehicle and grid, in one
run and alternated (collocation, the implicit shooting, the old RK4 shooting; ``--rounds``
times), the speed-optimal cycle is solved cold from the steady-glide guess as ``optimize
--problem cycle --objective speed --depth D --intervals N --method M`` solves it (the same
model in the standard ocean, the command's request; for the speed objective
:func:`~glider_ocp.ocp.solve_cycle` is :func:`~glider_ocp.ocp.make_optimizer` and
:meth:`~glider_ocp.ocp.CycleOptimizer.solve` with the CVODES check, as here; ``optimize``
itself has no RK4 method). The table: iterations, ``other_s`` (the rest of the call:
building the NLP, the CVODES check), the solve time (the median over the rounds), its ratio
to collocation's, the mean speed, the optimum's relative difference from collocation's and
the CVODES final position error; the row ``colloc@shoot`` is collocation started from the
shooting optimum. The speed optimum is flat: at IPOPT's tol 1e-7 the two solves stop 2e-6 to
3e-5 apart in the objective (far below the discretisation's own error, the change from 100
to 200 intervals), each point with its own CVODES error; at tol 1e-10 they meet
(tests/test_shooting.py).

The methods: ``collocation`` (Gauss-Legendre, degree 2, the default), ``shooting`` (one
implicit Gauss-Legendre step of the same degree an interval, its stage equations solved by
Newton inside the step: ``--method shooting``), ``shooting_rk4`` (RK4 with the substeps
that keep it stable, the shooting of main before issue 28; about 90 s a solve at 100
intervals on a quiet machine, leave it out with ``--skip-rk4``).

Run: python scripts/bench_shooting.py [--intervals 100,200]
         [--vehicles kiost_ug400:250,seaglider_sg542:250] [--rounds 1] [--skip-rk4]
         [--timing-statistics]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from glider_ocp import GliderModel, load_vehicle
from glider_ocp.model import ocean_for
from glider_ocp.ocp import make_optimizer
from glider_ocp.units import mps_to_kn


def load() -> str:
    """The 1-minute load average (the run's context: others share the machine)."""
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:
        return "?"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--intervals", default="100,200", help="grids, comma-separated")
    ap.add_argument("--vehicles", default="kiost_ug400:250,seaglider_sg542:250",
                    help="vehicle:depth [m] pairs, comma-separated (250 m: optimize's default)")
    ap.add_argument("--rounds", type=int, default=1, help="alternated repetitions")
    ap.add_argument("--skip-rk4", action="store_true", help="leave out the RK4 shooting")
    ap.add_argument("--timing-statistics", action="store_true",
                    help="print IPOPT's timing statistics of every solve")
    a = ap.parse_args()
    methods = ["collocation", "shooting"] + ([] if a.skip_rk4 else ["shooting_rk4"])
    opts = {"ipopt.print_timing_statistics": "yes",
            "ipopt.print_level": 3} if a.timing_statistics else None
    print(f"load at start {load()}, {os.cpu_count()} cores")
    header = (f"{'vehicle':16s} {'depth':>5s} {'N':>4s} {'method':13s} {'status':8s} "
              f"{'iter':>4s} {'other_s':>7s} {'solve_s':>8s} {'ratio':>6s} "
              f"{'speed_kn':>9s} {'opt_diff':>9s} {'resim_err_m':>11s}")
    summary = []
    for spec in a.vehicles.split(","):
        name, depth = spec.split(":")
        vehicle = load_vehicle(name)
        model = GliderModel(vehicle, density=ocean_for(vehicle))  # optimize's default ocean
        for n in (int(s) for s in a.intervals.split(",")):
            runs = {m: [] for m in methods}
            for _ in range(a.rounds):
                for m in methods:  # alternated: each round solves every method once
                    t = time.perf_counter()
                    opt = make_optimizer(model, "speed", method=m, intervals=n,
                                         depth_hint=float(depth), ipopt_options=opts)
                    # optimize's request: the yo from 3 m, no budget
                    q = opt.problem_values(depth=float(depth), top_depth=3.0)
                    r = opt.solve(model.p0, q)
                    r.build_s = time.perf_counter() - t - r.solve_time
                    runs[m].append(r)
            base = statistics.median(r.solve_time for r in runs["collocation"])
            ref = runs["collocation"][-1]
            print(header)
            for m in methods:
                r = runs[m][-1]
                ts = statistics.median(x.solve_time for x in runs[m])
                diff = (abs(r.objective_value - ref.objective_value) / abs(ref.objective_value)
                        if r.ok and ref.ok else float("nan"))
                kn = mps_to_kn(r.mean_horizontal_speed) if r.ok else float("nan")
                print(f"{name:16s} {depth:>5s} {n:4d} {m:13s} {r.status:8s} {r.iterations:4d} "
                      f"{r.build_s:7.2f} {ts:8.2f} {ts / base:6.2f} {kn:9.5f} "
                      f"{diff:9.1e} {r.resim_final_error:11.2e}", flush=True)
                if m == "shooting":
                    # the optimum is flat: collocation started from shooting's, to compare
                    # the errors near one point
                    t = time.perf_counter()
                    c = make_optimizer(model, "speed", intervals=n)
                    same = c.solve(model.p0, q, start=r)
                    other = time.perf_counter() - t - same.solve_time
                    d = abs(same.objective_value - r.objective_value) / abs(r.objective_value)
                    print(f"{name:16s} {depth:>5s} {n:4d} {'colloc@shoot':13s} "
                          f"{same.status:8s} {same.iterations:4d} {other:7.2f} "
                          f"{same.solve_time:8.2f} {'':>6s} "
                          f"{mps_to_kn(same.mean_horizontal_speed):9.5f} {d:9.1e} "
                          f"{same.resim_final_error:11.2e}  (diff: from shooting's)")
                    summary.append((name, n, ts / base, r.resim_final_error,
                                    ref.resim_final_error, same.resim_final_error))
    print(f"load at end {load()}")
    print("target: shooting / collocation <= 3x, re-simulation error no worse than "
          "collocation's")
    for name, n, ratio, err, err_c, err_same in summary:
        ok = ratio <= 3.0 and err <= max(err_c, err_same) * (1 + 1e-3)
        print(f"  {name} {n} intervals: {ratio:.2f}x, error {err:.2e} m vs collocation's "
              f"{err_c:.2e} m ({err_same:.2e} m at shooting's optimum) "
              f"{'met' if ok else 'MISSED'}")


if __name__ == "__main__":
    main()
