"""Verifying the generated code: every entry point against its CasADi Function, timings.

:func:`verify_export` compiles the sources (:func:`~.build.build`), loads the library with
ctypes, compares every entry point with the in-process CasADi Function on random valid
inputs (relative error <= :data:`TOL_PLAIN` for plain functions, <= :data:`TOL_SOLVER` for
solvers; the cycle OCP also with :meth:`CycleOptimizer.solve
<glider_ocp.ocp.CycleOptimizer.solve>`), builds and runs the example program and times each
entry point in C (``glider_example --bench N``: the fastest of many chunks of about 0.5 ms
of calls, so that a busy shared machine does not inflate the figure; the in-process CasADi
figures are timed alike, :func:`time_call`). :class:`ExportResult` is what an export wrote
and, with verification, what it proved.
"""

from __future__ import annotations

import ctypes
import json
import math
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import InfeasibleError
from .build import CFunction, build, find_compiler, sanitizer_supported
from .emit import BENCH_CHUNK_S, BENCH_MIN_CHUNKS, BENCH_TOTAL_S, CFLAGS, EXAMPLE, LIBNAME
from .entrypoints import OCP_NOT_EVALUATED, EntryPoint

__all__ = ["TOL_PLAIN", "TOL_SOLVER", "ExportResult", "casadi_call", "rel_error",
           "run_sanitized", "run_valgrind", "time_call", "verify_export"]

#: Tolerances of the verification: plain functions, solvers (relative, infinity norm).
TOL_PLAIN, TOL_SOLVER = 1e-12, 1e-6


@dataclass
class ExportResult:
    """What an export wrote and, with verification, what it proved."""

    out: Path
    regenerated: bool
    manifest: dict
    entry_points: list[EntryPoint] = field(default_factory=list)
    verification: dict | None = None

    def to_dict(self) -> dict[str, object]:
        files = {f: (self.out / f).stat().st_size for f in self.manifest["files"]
                 if (self.out / f).is_file()}
        for extra in (LIBNAME, EXAMPLE):
            if (self.out / extra).is_file():
                files[extra] = (self.out / extra).stat().st_size
        d: dict[str, object] = {"status": "ok", "out": str(self.out),
                                "regenerated": self.regenerated,
                                "targets": self.manifest["targets"],
                                "entry_points": [e["name"] for e in self.manifest["functions"]],
                                "files": files, "model_hash": self.manifest["model_hash"]}
        if "ocp" in self.manifest:
            d["ocp"] = self.manifest["ocp"]
        if self.verification is not None:
            d.update(self.verification)
            if self.verification.get("status") != "ok":
                d["status"] = self.verification["status"]
        return d


def rel_error(a, b) -> float:
    """max |a - b| / max(|b|_inf, 1e-300) (NaN in the same places counts as equal)."""
    a, b = np.ravel(np.asarray(a, float)), np.ravel(np.asarray(b, float))
    same_nan = np.isnan(a) & np.isnan(b)
    a, b = a[~same_nan], b[~same_nan]
    if a.size == 0:
        return 0.0
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))



def casadi_call(f: ca.Function, inputs) -> list[np.ndarray]:
    """The outputs of ``f`` at ``inputs`` (numpy, each reshaped to its input's shape)."""
    out = f.call([ca.DM(np.asarray(v, float).reshape(f.size_in(k), order="F"))
                  for k, v in enumerate(inputs)])
    return [np.array(o.full()) for o in out]



def time_call(fn, inputs, budget: float = BENCH_TOTAL_S, max_reps: int = 100000) -> float:
    """Seconds per call of ``fn(*inputs)`` timed as ``glider_example --bench`` times the C:
    the fastest chunk of about :data:`BENCH_CHUNK_S` of calls within ``budget`` seconds (at
    least :data:`BENCH_MIN_CHUNKS` chunks, at most ``max_reps`` calls), after a warm-up."""
    t0 = time.perf_counter()
    fn(*inputs)
    first = time.perf_counter() - t0
    n = max(1, min(max_reps, int(BENCH_CHUNK_S / first) if first > 0 else 1000))
    best, calls, chunks, start = math.inf, 0, 0, time.perf_counter()
    while calls < max_reps and (time.perf_counter() - start < budget
                                or chunks < BENCH_MIN_CHUNKS):
        t0 = time.perf_counter()
        for _ in range(n):
            fn(*inputs)
        best = min(best, (time.perf_counter() - t0) / n)
        calls += n
        chunks += 1
    return best


def verify_export(res: ExportResult, n_samples: int = 3, seed: int = 0,
                  bench_reps: int = 200, sanitize: bool = False, cflags=()) -> dict:
    """Compile, load with ctypes, compare with CasADi, run and time the example.

    Parameters
    ----------
    res : ExportResult
    n_samples : int
        Random valid inputs per entry point (plus the design point; one for the cycle OCP).
    bench_reps : int
        At most this many calls per entry point in the C timing (``glider_example --bench``,
        the fastest chunk: see :data:`BENCH_CHUNK_S`).
    sanitize : bool
        Also build and run the example with ``-fsanitize=address,undefined``.
    cflags : sequence of str
        Compiler flags added to :data:`CFLAGS` (e.g. ``-O3 -march=native``).

    Returns
    -------
    dict
        ``status``, ``compile_time_s``, ``max_rel_error``, ``errors`` (per entry point),
        ``timings`` (per entry point: ``c_s`` from the example, ``ctypes_s``, ``casadi_s``,
        each the fastest chunk of calls), ``example_output``; with the IPOPT cycle OCP also
        ``ocp_vs_python`` (the comparison with :meth:`CycleOptimizer.solve`).
    """
    out = res.out
    cc = find_compiler()
    targets = res.manifest["targets"]
    solver = res.manifest.get("ocp", {}).get("solver")
    ocp_evaluated = "ocp" in targets and solver == "ipopt"
    t_build = build(cc, out, targets, flags=cflags, solver=solver)
    lib = ctypes.CDLL(str((out / LIBNAME).resolve()))
    rng = np.random.default_rng(seed)
    errors: dict[str, float] = {}
    skipped: dict[str, str] = {}
    timings: dict[str, dict[str, float]] = {}
    ocp: dict[str, object] = {}
    worst_ratio = 0.0
    for ep in res.entry_points:
        cf = CFunction(lib, ep)
        if cf.work != ep.work():
            raise InfeasibleError(f"{ep.name}: work sizes of the loaded library {cf.work} "
                                  f"differ from the documented {ep.work()}")
        if ep.target == "ocp" and not ocp_evaluated:
            skipped[ep.name] = OCP_NOT_EVALUATED
            continue
        n = n_samples if ep.target != "ocp" else min(n_samples, 1)
        cases = [ep.design] + ([ep.sample(rng) for _ in range(n)] if ep.sample else [])
        err = 0.0
        for inputs in cases:
            err = max(err, _compare(cf, ep.function, inputs))
        if ep.target == "ocp":
            ocp = _compare_ocp_solve(cf, ep)
            err = max(err, ocp["rel_error_vs_solve"])
        errors[ep.name] = err
        tol = TOL_PLAIN if ep.kind == "plain" else TOL_SOLVER
        worst_ratio = max(worst_ratio, err / tol)
        budget = 0.05 if ep.target != "ocp" else 0.0
        timings[ep.name] = {"ctypes_s": time_call(cf, ep.design, budget, 2000),
                            "casadi_s": time_call(lambda *a, f=ep.function: f(*a), ep.design,
                                              budget, 2000)}
    exe = str((out / EXAMPLE).resolve())
    extra = ["--ocp"] if ocp_evaluated else []
    run = subprocess.run([exe, *extra], capture_output=True, text=True, cwd=out, timeout=600)
    if run.returncode != 0:
        raise InfeasibleError(f"{EXAMPLE} failed (exit {run.returncode}): "
                              f"{(run.stderr or run.stdout).strip()[:200]}")
    bench = subprocess.run([exe, "--bench", str(bench_reps), *extra], capture_output=True,
                           text=True, cwd=out, timeout=600)
    try:
        c_times = json.loads(bench.stdout)
    except ValueError:
        c_times = {}
    for name, t in c_times.items():
        timings.setdefault(name, {})["c_s"] = float(t)
    if ocp:
        ocp["c_solve_s"] = timings.get("glider_cycle_ocp", {}).get("c_s")
    status = "ok" if worst_ratio <= 1.0 else "verification_failed"
    result = {"status": status, "compiler": cc, "cflags": [*CFLAGS, *cflags],
              "compile_time_s": t_build,
              "max_rel_error": max(errors.values()) if errors else 0.0,
              "errors": errors, "timings": timings, "not_evaluated": skipped,
              "example": EXAMPLE, "example_output": run.stdout}
    if ocp:
        result["ocp_vs_python"] = ocp
    if sanitize:
        result["sanitizers"] = run_sanitized(res, cc)
    if status != "ok":
        bad = [n for n, e in errors.items()
               if e > (TOL_PLAIN if next(x for x in res.entry_points if x.name == n).kind
                       == "plain" else TOL_SOLVER)]
        result["message"] = f"C and CasADi differ beyond tolerance in {', '.join(bad)}"
    return result


def _compare(cf: CFunction, f: ca.Function, inputs) -> float:
    """Relative error of the C against the in-process Function; a solver that fails in both
    agrees (0), in one only disagrees (inf)."""
    try:
        ref = casadi_call(f, inputs)
    except RuntimeError:
        ref = None
    try:
        got = cf(*inputs)
    except InfeasibleError:
        got = None
    if ref is None or got is None:
        return 0.0 if ref is None and got is None else math.inf
    return max(rel_error(a, b) for a, b in zip(got, ref, strict=True))


def _compare_ocp_solve(cf: CFunction, ep: EntryPoint) -> dict[str, object]:
    """The C cycle OCP at the design point against the package's own Python solve."""
    opt = ep.reference
    w0, pq = ep.design
    npar = pq.size - len(opt.problem_values())
    r = opt.solve(pq[:npar], pq[npar:], verify=False)
    w, f = cf(w0, pq)
    if not r.ok:
        return {"rel_error_vs_solve": math.inf, "python_status": r.status}
    return {"rel_error_vs_solve": max(rel_error(w, r.w_opt),
                                      rel_error(f, [r.objective_value])),
            "python_status": r.status, "python_iterations": r.iterations,
            "python_solve_s": r.solve_time,
            "mean_horizontal_speed_mps": r.mean_horizontal_speed}


def run_sanitized(res: ExportResult, cc: str) -> dict:
    """Build the example with -fsanitize=address,undefined and run it."""
    if not sanitizer_supported(cc):
        return {"status": "unsupported"}
    out = res.out
    exe = out / f"{EXAMPLE}_asan"
    build(cc, out, res.manifest["targets"], flags=("-O1", "-g", "-fsanitize=address,undefined",
                                                   "-fno-omit-frame-pointer",
                                                   "-fno-sanitize-recover=all"),
          suffix="_asan", library=False, solver=res.manifest.get("ocp", {}).get("solver"))
    r = subprocess.run([str(exe.resolve())], capture_output=True, text=True, cwd=out,
                       timeout=600)
    return {"status": "ok" if r.returncode == 0 else "failed", "returncode": r.returncode,
            "stderr": r.stderr[-2000:]}


def run_valgrind(res: ExportResult) -> dict:
    """Run the example under valgrind (memcheck); ``status`` "unavailable" without it."""
    vg = shutil.which("valgrind")
    if vg is None:
        return {"status": "unavailable"}
    r = subprocess.run([vg, "--error-exitcode=99", "--leak-check=full", "-q",
                        str((res.out / EXAMPLE).resolve())], capture_output=True, text=True,
                       cwd=res.out, timeout=900)
    return {"status": "ok" if r.returncode == 0 else "failed", "returncode": r.returncode,
            "stderr": r.stderr[-2000:]}
