"""Benchmark: one co-design solve and a Pareto front, beside the cycle OCP alone; and, with
``--compare OLD``, the ``design`` command's refusals and front before/after in one run.

Library mode (default). On the KIOST glider's mission (2 kn, 250 m, range objective, every
default decision, ``optimize``'s 100 collocation intervals) it times, in the same run:

* the baseline: the starting vehicle's own cycle by ``solve_cycle`` (the ``optimize``
  path), the reference of the ratios;
* the co-design NLP's build (the cycle NLP expanded, the design map composed);
* one co-design solve (baseline cycle, the fastest design found, co-design NLP,
  re-simulation, the designed vehicle re-solved on its own through the optimize path);
* a Pareto front of speed against range (``--points``, default 4) over 0.6-1.2 x the
  target within the reach, each point started as ``pareto_front`` does, with the starting
  vehicle's own range at each (target: 4 points and the whole command <= 60 s).

Compare mode (issue 28 targets 3 and 5). ``--compare OLD`` is a checkout of the old code
(e.g. ``git worktree add /tmp/old 9ac4b5a``); each case is the CLI run as a subprocess with
``PYTHONPATH`` at OLD, then at this tree (alternated, ``--repeat`` times), timed in wall
and CPU seconds (the child's user + system), with its exit code and status:

* ``refuse_20kn``: ``design --target-speed-kn 20`` (beyond the steady-glide bound);
* ``refuse_3.3kn``: ``design --target-speed-kn 3.3`` (below that bound, beyond every
  cycle: target <= 10 s);
* ``near_reach_2.3kn``: ``design --target-speed-kn 2.3`` (just under the fastest design
  found, 2.37 kn: must be solved, not refused);
* ``pareto4``: ``design --pareto 4`` (target <= 60 s, every point ok);
* ``optimize_2.0kn`` / ``optimize_1.75kn``: ``optimize --problem cycle --objective energy``
  beyond the fastest cycle (1.72 kn), outside and inside the former 2 % margin;
* ``sweep_beyond``: ``sweep --problem cycle --objective energy`` over 1.75-2.5 kn (3
  points, all beyond the fastest cycle).

A case of the old code that runs past ``--timeout`` is stopped and reported as such.

Run: ``python scripts/bench_design.py [--vehicle kiost_ug400] [--intervals 100]
[--points 4]`` or ``python scripts/bench_design.py --compare /tmp/old [--cases a,b]
[--repeat 1] [--timeout 600]``. Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The compare mode's cases: name -> CLI arguments (after ``python -m glider_ocp``).
CASES = {
    "refuse_20kn": ["design", "--target-speed-kn", "20", "--json"],
    "refuse_3.3kn": ["design", "--target-speed-kn", "3.3", "--json"],
    "near_reach_2.3kn": ["design", "--target-speed-kn", "2.3", "--json"],
    "pareto4": ["design", "--pareto", "4", "--json"],
    "optimize_2.0kn": ["optimize", "--problem", "cycle", "--objective", "energy",
                       "--target-speed-kn", "2.0", "--json"],
    "optimize_1.75kn": ["optimize", "--problem", "cycle", "--objective", "energy",
                        "--target-speed-kn", "1.75", "--json"],
    "sweep_beyond": ["sweep", "--vehicle", "kiost_ug400", "--problem", "cycle", "--objective",
                     "energy", "--param", "target_speed_kn=1.75:2.5:3", "--depth-m", "250",
                     "--intervals", "100", "--workers", "1", "--out", "{tmp}", "--json"],
}


def run_case(tree: Path, argv: list[str], timeout: float) -> dict:
    """One CLI run with PYTHONPATH at ``tree``: wall and CPU seconds, exit code, status."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    tmp = tempfile.mkdtemp(prefix="bench_design_")
    argv = [str(Path(tmp) / "out") if a == "{tmp}" else a for a in argv]
    before = os.times()
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "glider_ocp", *argv], env=env, cwd=tree,
                           capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"wall_s": time.perf_counter() - t0, "timed_out": True, "rc": None}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    wall = time.perf_counter() - t0
    after = os.times()
    out = {"wall_s": wall, "cpu_s": (after.children_user - before.children_user)
           + (after.children_system - before.children_system), "rc": p.returncode}
    try:
        d = json.loads(p.stdout)
    except ValueError:
        out["stderr"] = p.stderr.strip().splitlines()[-1:] if p.stderr else []
        return out
    out["status"] = d.get("status")
    out["message"] = (d.get("message") or "")[:160]
    if "pareto" in d:
        out["pareto"] = [(round(q["target_speed_kn"], 3), q["status"], q["range_km"],
                          q["iterations"]) for q in d["pareto"]]
    if d.get("objective_value") is not None:
        out["objective_value"] = d["objective_value"]
    if "reach" in d:
        out["reach_kn"] = d["reach"].get("mean_speed_kn")
    return out


def compare(a: argparse.Namespace) -> None:
    old = Path(a.compare).resolve()
    names = list(CASES) if a.cases is None else [c.strip() for c in a.cases.split(",")]
    bad = [n for n in names if n not in CASES]
    if bad:
        raise SystemExit(f"--cases {','.join(bad)}: must be among {', '.join(CASES)}")
    out = {"old": str(old), "new": str(ROOT), "load_average_start": os.getloadavg(),
           "cases": {}}
    for name in names:
        runs = {"old": [], "new": []}
        for _ in range(a.repeat):
            for which, tree in (("old", old), ("new", ROOT)):
                r = run_case(tree, CASES[name], a.timeout)
                r["load_average"] = os.getloadavg()[0]
                runs[which].append(r)
                print(f"{name} {which}: {r.get('wall_s', 0):.1f} s rc={r.get('rc')} "
                      f"{r.get('status')}", file=sys.stderr, flush=True)
        wo = min(r["wall_s"] for r in runs["old"])
        wn = min(r["wall_s"] for r in runs["new"])
        co = [r["cpu_s"] for r in runs["old"] if "cpu_s" in r]
        cn = [r["cpu_s"] for r in runs["new"] if "cpu_s" in r]
        out["cases"][name] = {
            "argv": CASES[name], "old": runs["old"], "new": runs["new"],
            "wall_ratio_new_to_old": wn / wo,
            "cpu_ratio_new_to_old": min(cn) / min(co) if co and cn else None,
            "old_timed_out": any(r.get("timed_out") for r in runs["old"])}
    out["load_average_end"] = os.getloadavg()
    print(json.dumps(out, indent=1, default=float))


def library(a: argparse.Namespace) -> None:
    from glider_ocp.design import CoDesign
    from glider_ocp.design.study import front_speeds, pareto_front
    from glider_ocp.model import GliderModel
    from glider_ocp.ocp import solve_cycle
    from glider_ocp.units import kn_to_mps
    from glider_ocp.vehicle import load_vehicle

    model = GliderModel(load_vehicle(a.vehicle))
    tgt = kn_to_mps(a.target_speed_kn)
    t0 = time.perf_counter()
    base, _ = solve_cycle(model, "speed", {"depth": a.depth}, intervals=a.intervals)
    t_base = time.perf_counter() - t0
    t0 = time.perf_counter()
    cd = CoDesign(model, "range", intervals=a.intervals)
    t_build = time.perf_counter() - t0
    q = cd.problem_values(a.depth, 3.0, tgt)
    t0 = time.perf_counter()
    res = cd.solve(q)
    t_solve = time.perf_counter() - t0
    t0 = time.perf_counter()
    speeds, reach = front_speeds(cd, q, a.points)
    pts = pareto_front(cd, q, speeds, start=res)
    t_front = time.perf_counter() - t0
    out = {
        "vehicle": a.vehicle, "intervals": a.intervals, "load_average": os.getloadavg()[0],
        "baseline_speed_cycle_s": t_base, "baseline_status": base.status,
        "codesign_build_s": t_build, "codesign_solve_s": t_solve,
        "codesign_nlp_build_s": cd.build_time,
        "codesign_total_s": t_build + t_solve, "codesign_target_s": 30.0,
        "codesign_status": res.status, "codesign_iterations": res.iterations,
        "range_km": res.objective_value, "check_range_km": res.check_objective_value,
        "reach_kn": None if reach is None else reach.to_dict()["mean_speed_kn"],
        "ratio_codesign_to_cycle": (t_build + t_solve) / t_base,
        "pareto_points": a.points, "pareto_s": t_front, "pareto_target_s": 60.0,
        "pareto_ok": sum(p.status == "ok" for p in pts),
        "pareto": [(round(p.target_speed_kn, 3), p.status, p.range_km, p.baseline_range_km,
                    p.iterations, round(p.solve_time, 2)) for p in pts],
    }
    print(json.dumps(out, indent=1, default=float))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default="kiost_ug400")
    ap.add_argument("--intervals", type=int, default=100)
    ap.add_argument("--points", type=int, default=4)
    ap.add_argument("--target-speed-kn", type=float, default=2.0)
    ap.add_argument("--depth", type=float, default=250.0)
    ap.add_argument("--compare", default=None, metavar="OLD",
                    help="a checkout of the old code: run the CLI cases old/new alternated")
    ap.add_argument("--cases", default=None, help=f"comma-separated among {', '.join(CASES)}")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=600.0,
                    help="seconds before a case is stopped (default 600)")
    a = ap.parse_args()
    if a.compare is not None:
        compare(a)
    else:
        library(a)


if __name__ == "__main__":
    main()
