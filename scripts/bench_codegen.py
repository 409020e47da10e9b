"""Benchmark: the generated C entry points against their in-process CasADi calls, same run.

Exports dynamics, simulator and steady for a vehicle into a temporary folder (or ``--out``),
verifies them (C against CasADi on random valid inputs), then times, each beside the
in-process CasADi Function call of the same Function:

* ``glider_rk4_step``: one 6-DOF RK4 step over 0.1 s (target <= 2 us);
* ``glider_simulate``: the 3-DOF closed-loop sea-trial cycle, 1900 s at 0.1 s
  (19000 steps of ``glider_closed_loop_step`` in a C loop; target <= 10 ms). The 6-DOF
  figure is 19000 times the generated 6-DOF RK4 step, beside the in-process ``mapaccum``
  simulator of the same step (no JIT);
* ``glider_steady_angle``: a steady-glide solve (target <= 50 us), also beside the
  package's own ``SteadyGlide.state`` (Newton, from Python);
* ``glider_cycle_ocp`` (unless ``--no-ocp``): the cycle OCP by the generated IPOPT-linked C
  (collocation, ``--ocp-intervals``, default 100) beside ``CycleOptimizer.solve`` (IPOPT
  from Python) and the in-process CasADi Function of the same solver (target: C <= Python).
  Its C is about 0.9 MB (collocation degree 2) and takes about 15 s to compile.

C times come from ``glider_example --bench`` (wall clock, the fastest of chunks of about
0.5 ms of calls, so that other load on a shared machine does not inflate them) and from
``glider_example --bench --cpu`` (the thread's mean CPU time per call over the same chunks:
time the core spent on other processes is left out; for the 7 ms simulation, longer than the
scheduler's time slice, it is the steadier figure); the in-process times are taken like the
wall-clock C times. The load average is printed beside them.
``--native`` compiles with ``-O3 -march=native`` added (the exported Makefile stays
portable).

Run: ``python scripts/bench_codegen.py [--vehicle kiost_ug400] [--out DIR] [--native]
[--no-ocp] [--ocp-intervals 10]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from glider_ocp import GliderModel, SteadyGlide, load_vehicle
from glider_ocp.codegen import EXAMPLE, export_c, ipopt_available, time_call, verify_export
from glider_ocp.integrators import simulator

TARGETS_US = {"glider_rk4_step": 2.0, "glider_simulate": 10000.0, "glider_steady_angle": 50.0}
NATIVE = ("-O3", "-march=native")


def c_cpu_times(out: Path, reps: int, ocp: bool = False) -> dict[str, float]:
    """``glider_example --bench reps --cpu``: thread CPU seconds per call."""
    cmd = [str(out / EXAMPLE), "--bench", str(reps), "--cpu", *(["--ocp"] if ocp else [])]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=out, timeout=600)
    try:
        return {k: float(v) for k, v in json.loads(r.stdout).items()}
    except ValueError:
        return {}


def bench_ocp(model: GliderModel, intervals: int, out: Path, cflags) -> dict:
    """The generated IPOPT cycle OCP against CycleOptimizer.solve from Python."""
    ex = export_c(model, out / "ocp", ["ocp"], ocp_intervals=intervals, ocp_solver="ipopt")
    ver = verify_export(ex, n_samples=1, bench_reps=20, cflags=cflags)
    ep = ex.entry_points[0]
    opt = ep.reference
    npar = len(model.p0)
    pq = ep.design[1]
    runs = [opt.solve(pq[:npar], pq[npar:], verify=False) for _ in range(3)]
    t = ver["timings"][ep.name]
    cpu = c_cpu_times(ex.out, 20, ocp=True)
    return {"intervals": intervals, "status": ver["status"], "max_rel_error": ver["errors"],
            "compile_time_s": ver["compile_time_s"], "c_file_bytes":
            (ex.out / "glider_ocp.c").stat().st_size,
            "c_s": t.get("c_s"), "c_cpu_s": cpu.get(ep.name), "casadi_s": t["casadi_s"],
            "python_solve_s": min(r.solve_time for r in runs),
            "python_iterations": runs[0].iterations, "python_status": runs[0].status,
            "vs_solve": ver.get("ocp_vs_python", {})}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vehicle", default="kiost_ug400")
    ap.add_argument("--out", type=Path, default=None, help="export folder (default: temporary)")
    ap.add_argument("--native", action="store_true",
                    help=f"compile with {' '.join(NATIVE)} added (not portable)")
    ap.add_argument("--no-ocp", action="store_true", help="skip the cycle OCP (40 s compile)")
    ap.add_argument("--ocp-intervals", type=int, default=10)
    args = ap.parse_args()
    cflags = NATIVE if args.native else ()
    model = GliderModel(load_vehicle(args.vehicle))
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        ex = export_c(model, out / "code")
        ver = verify_export(ex, n_samples=3, bench_reps=100000, cflags=cflags)
        cpu = c_cpu_times(ex.out, 100000)
        figures: dict[str, dict[str, float]] = {}
        for ep in ex.entry_points:
            t = ver["timings"][ep.name]
            casadi_t = time_call(lambda *a, f=ep.function: f(*a), ep.design, 0.5, 100000)
            figures[ep.name] = {"c_us": 1e6 * t["c_s"],
                                "c_cpu_us": 1e6 * cpu.get(ep.name, np.nan),
                                "casadi_us": 1e6 * casadi_t,
                                "max_rel_error": ver["errors"][ep.name]}
        sg = SteadyGlide(model)
        xi, m0 = (float(np.ravel(v)[0]) for v in
                  next(e for e in ex.entry_points if e.name == "glider_steady_angle").design[:2])
        figures["glider_steady_angle"]["package_newton_us"] = 1e6 * time_call(
            lambda: sg.state(m0, glide_angle=xi), (), 0.5, 10000)
        step = next(e for e in ex.entry_points if e.name == "glider_rk4_step")
        sim6 = simulator(step.function, 19000)
        x0, u0, p0 = step.design
        U = np.repeat(np.asarray(u0)[:, None], 19000, axis=1)
        sim6_t = time_call(lambda: sim6(x0, U, p0), (), 0.0, 3)
        figures["6dof_cycle_19000_rk4_steps"] = {
            "c_us": 19000 * figures["glider_rk4_step"]["c_us"],
            "c_cpu_us": 19000 * figures["glider_rk4_step"]["c_cpu_us"],
            "casadi_us": 1e6 * sim6_t}
        ocp = None if args.no_ocp or not ipopt_available() else \
            bench_ocp(model, args.ocp_intervals, out, cflags)
    report = {"vehicle": model.vehicle.name, "status": ver["status"],
              "cflags": ver["cflags"], "compile_time_s": ver["compile_time_s"],
              "max_rel_error": ver["max_rel_error"], "figures": figures,
              "targets_us": TARGETS_US, "ocp": ocp,
              "load_average_1min": [load0[0], os.getloadavg()[0]], "cpus": os.cpu_count()}
    print(f"load average (1 min) {load0[0]:.2f} -> {os.getloadavg()[0]:.2f} on "
          f"{os.cpu_count()} CPUs; flags {' '.join(ver['cflags'])}")
    print(f"{'entry point':30s} {'C [us]':>11s} {'C cpu [us]':>11s} {'CasADi [us]':>12s} "
          f"{'target [us]':>11s}")
    for name, f in figures.items():
        tgt = TARGETS_US.get(name)
        print(f"{name:30s} {f['c_us']:11.3f} {f['c_cpu_us']:11.3f} {f['casadi_us']:12.3f} "
              f"{'' if tgt is None else f'{tgt:11g}'}")
    if ocp:
        print(f"glider_cycle_ocp ({ocp['intervals']} intervals, IPOPT): C {ocp['c_s']:.3f} s "
              f"(cpu {ocp['c_cpu_s']:.3f} s), in-process CasADi {ocp['casadi_s']:.3f} s, "
              f"CycleOptimizer.solve {ocp['python_solve_s']:.3f} s "
              f"({ocp['python_iterations']} iterations); rel. error vs the Python solve "
              f"{ocp['vs_solve'].get('rel_error_vs_solve')}; compiled in "
              f"{ocp['compile_time_s']:.0f} s")
    print(json.dumps(report, indent=1, default=str))


if __name__ == "__main__":
    main()
