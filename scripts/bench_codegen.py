"""Benchmark: the generated C entry points against their in-process CasADi calls, same run.

Exports dynamics, simulator and steady for a vehicle into a temporary folder (or ``--out``),
verifies them (C against CasADi on random valid inputs), then times, each beside the
in-process CasADi Function call of the same Function:

* ``glider_rk4_step``: one 6-DOF RK4 step over 0.1 s (target <= 2 us);
* ``glider_simulate``: the 3-DOF closed-loop sea-trial cycle, 1900 s at 0.1 s
  (19000 steps; target <= 10 ms); the 6-DOF figure is 19000 times the generated RK4 step,
  beside the in-process ``mapaccum`` simulator of the same step (no JIT);
* ``glider_steady_angle``: a steady-glide solve (target <= 50 us), also beside the
  package's own ``SteadyGlide.state`` (Newton, from Python);
* the cycle OCP: the IPOPT solve from Python (collocation, ``--ocp-intervals``) and, with
  ``--ocp``, the generated ``sqpmethod``+``qrqp`` code run by the example program with a time
  limit (see :mod:`glider_ocp.codegen` for why it is opt-in).

C times come from ``glider_example --bench`` (clock_gettime around repeated calls), the
CasADi times from ``Function.__call__`` in this process.

Run: ``python scripts/bench_codegen.py [--vehicle kiost_ug400] [--out DIR] [--ocp]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from glider_ocp import GliderModel, SteadyGlide, load_vehicle
from glider_ocp.codegen import EXAMPLE, _time, export_c, verify_export
from glider_ocp.integrators import simulator

TARGETS_US = {"glider_rk4_step": 2.0, "glider_simulate": 10000.0, "glider_steady_angle": 50.0}


def bench_ocp(model: GliderModel, intervals: int, run_c: bool, out: Path,
              timeout: float) -> dict:
    """IPOPT from Python on the cycle OCP; optionally the generated sqpmethod in C."""
    from glider_ocp.codegen import VehicleExport, build, find_compiler

    ve = VehicleExport(model, ocp_intervals=intervals)
    opt = ve.cycle_optimizer
    q = opt.problem_values()
    r = opt.solve(model.p0, q, verify=False)
    res: dict[str, object] = {"intervals": intervals, "ipopt_status": r.status,
                              "ipopt_iterations": r.iterations, "ipopt_solve_s": r.solve_time}
    if not run_c:
        res["c"] = "not run (pass --ocp)"
        return res
    ex = export_c(model, out / "ocp", ["ocp"], ocp_intervals=intervals)
    res["c_compile_s"] = build(find_compiler(), ex.out, ["ocp"])
    t0 = time.perf_counter()
    try:
        p = subprocess.run([str(ex.out / EXAMPLE), "--ocp"], capture_output=True, text=True,
                           timeout=timeout, cwd=ex.out)
        res["c_solve_s"] = time.perf_counter() - t0
        res["c_output"] = p.stdout[-400:]
    except subprocess.TimeoutExpired:
        res["c_solve_s"] = f"> {timeout:g} (stopped)"
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vehicle", default="kiost_ug400")
    ap.add_argument("--out", type=Path, default=None, help="export folder (default: temporary)")
    ap.add_argument("--ocp", action="store_true", help="also build and run the generated OCP")
    ap.add_argument("--ocp-intervals", type=int, default=10)
    ap.add_argument("--ocp-timeout", type=float, default=120.0, help="[s]")
    args = ap.parse_args()
    model = GliderModel(load_vehicle(args.vehicle))
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        ex = export_c(model, out / "code")
        ver = verify_export(ex, n_samples=3, bench_reps=100000)
        figures: dict[str, dict[str, float]] = {}
        for ep in ex.entry_points:
            t = ver["timings"][ep.name]
            casadi_t = _time(lambda *a, f=ep.function: f(*a), ep.design, 0.5, 100000)
            figures[ep.name] = {"c_us": 1e6 * t["c_s"], "casadi_us": 1e6 * casadi_t,
                                "max_rel_error": ver["errors"][ep.name]}
        sg = SteadyGlide(model)
        xi, m0 = (float(np.ravel(v)[0]) for v in
                  next(e for e in ex.entry_points if e.name == "glider_steady_angle").design[:2])
        figures["glider_steady_angle"]["package_newton_us"] = 1e6 * _time(
            lambda: sg.state(m0, glide_angle=xi), (), 0.5, 10000)
        step = next(e for e in ex.entry_points if e.name == "glider_rk4_step")
        sim6 = simulator(step.function, 19000)
        x0, u0, p0 = step.design
        t0 = time.perf_counter()
        sim6(x0, np.repeat(np.asarray(u0)[:, None], 19000, axis=1), p0)
        figures["6dof_cycle_19000_rk4_steps"] = {
            "c_us": 19000 * figures["glider_rk4_step"]["c_us"],
            "casadi_us": 1e6 * (time.perf_counter() - t0)}
        ocp = bench_ocp(model, args.ocp_intervals, args.ocp, out, args.ocp_timeout)
    report = {"vehicle": model.vehicle.name, "status": ver["status"],
              "compile_time_s": ver["compile_time_s"], "max_rel_error": ver["max_rel_error"],
              "figures": figures, "targets_us": TARGETS_US, "ocp": ocp}
    print(f"{'entry point':32s} {'C [us]':>12s} {'CasADi [us]':>12s} {'target [us]':>12s}")
    for name, f in figures.items():
        tgt = TARGETS_US.get(name)
        print(f"{name:32s} {f['c_us']:12.3f} {f['casadi_us']:12.3f} "
              f"{'' if tgt is None else f'{tgt:12g}'}")
    print(json.dumps(report, indent=1, default=str))


if __name__ == "__main__":
    main()
