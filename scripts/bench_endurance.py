"""Benchmark: ``glider-ocp endurance`` end to end against an older commit, in one run (issue
28, target 4), and this tree's time per stage.

The older commit (default ``main``) is checked out into a temporary git worktree; both trees
are byte-compiled first (``compileall``: an installed package has its ``.pyc`` files, and
without them each run compiles every module again, about half a second), then the command
``python -m glider_ocp endurance --vehicle V [--depth D] --json`` runs alternately in a fresh
process on either tree, so that both see the same load: the figure is the wall time of the
whole process (the CLI's start included), the least of ``--rounds`` (the least disturbed by
the other load), with the JSON's status and ranges beside it.

Then this tree's stages, in one process: the CLI's import and parser, the vehicle model, the
steady yos (:func:`glider_ocp.missions.endurance.endurance`), the optimal cycle
(:func:`glider_ocp.missions.plans.cycle_endurance` as the command calls it) split into the
optimizers' builds, IPOPT and the CVODES re-simulation check.

Target: the Seaglider's 900 m curve in <= 5 s, every built-in's default ``ok``.

Run: python scripts/bench_endurance.py [--against main] [--rounds 3]
         [--cases kiost_ug400 slocum_g2 seaglider_sg542 seaglider_sg542:100] [--keep]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from oldtree import old_tree

ROOT = Path(__file__).resolve().parent.parent

#: This tree's stages in one process (prints one JSON line).
STAGES = r"""
import json, math, sys, time
t0 = time.perf_counter()
from glider_ocp.app.cli import build_parser
build_parser()
T = {"cli_start_s": time.perf_counter() - t0}
from glider_ocp import GliderModel, load_vehicle
from glider_ocp.missions.endurance import endurance
from glider_ocp.missions.plans import cycle_endurance
from glider_ocp.app.commands.endurance import CYCLE_INTERVALS
from glider_ocp.ocp import optimizer as om
from glider_ocp.units import KNOT
def timed(obj, name, key):
    f = getattr(obj, name)
    def g(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            T[key] = T.get(key, 0.0) + time.perf_counter() - t
    setattr(obj, name, g)
timed(om.CycleOptimizer, "_build", "cycle_build_s")
timed(om.CycleOptimizer, "verify", "cycle_verify_s")
timed(om, "solve_with_fallback", "cycle_ipopt_s")
vehicle, depth = sys.argv[1], sys.argv[2]
t = time.perf_counter()
model = GliderModel(load_vehicle(vehicle))
T["model_s"] = time.perf_counter() - t
depth = float(depth) if depth != "-" else min(1000.0, 0.9 * model.values["depth_rating"])
t = time.perf_counter()
res = endurance(model, depth=depth)
T["steady_yos_s"] = time.perf_counter() - t
b = res.best()
v = b["yo_speed_kn"] * KNOT
xi = math.radians(b["glide_angle_deg"])
t = time.perf_counter()
cyc = cycle_endurance(model, depth, None, 1, 1, intervals=CYCLE_INTERVALS, best_speed=v,
                      best_phase=depth / math.tan(xi) / v, best_yo=(b["ballast_kg"], xi))
T["cycles_s"] = time.perf_counter() - t
T["total_s"] = time.perf_counter() - t0
T["status"] = cyc.status
print(json.dumps(T))
"""


def compile_tree(tree: Path) -> None:
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(tree / "glider_ocp")],
                   check=True, capture_output=True)


def run_cli(tree: Path, vehicle: str, depth: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    argv = [sys.executable, "-m", "glider_ocp", "endurance", "--vehicle", vehicle, "--json"]
    if depth != "-":
        argv += ["--depth", depth]
    t = time.perf_counter()
    out = subprocess.run(argv, cwd=tree, env=env, capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - t
    try:
        d = json.loads(out.stdout)
    except json.JSONDecodeError:
        d = {"status": f"exit {out.returncode}: {out.stderr.strip()[-300:]}"}
    cyc = d.get("optimal_cycles") or {}
    return {"wall_s": wall, "exit": out.returncode, "status": d.get("status"),
            "range_km": d.get("range_km"), "cycle_range_km": cyc.get("range_km"),
            "load": os.getloadavg()[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default="main")
    ap.add_argument("--rounds", type=int, default=3, help="old/new process pairs per case")
    ap.add_argument("--cases", nargs="+", default=["kiost_ug400", "slocum_g2",
                                                   "seaglider_sg542"],
                    help="VEHICLE or VEHICLE:DEPTH (default: each built-in's default depth)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary worktree")
    a = ap.parse_args()
    with old_tree(a.against, a.keep, "glider-ocp-endurance-") as old:
        compile_tree(old)
        compile_tree(ROOT)
        print(f"baseline {a.against} in {old}; this tree {ROOT}")
        print(f"{'case':<22} {'tree':>8} {'wall s':>7} {'ratio':>6} {'status':>10} "
              f"{'steady km':>10} {'cycle km':>10} {'load':>5}")
        for case in a.cases:
            vehicle, _, depth = case.partition(":")
            depth = depth or "-"
            runs = {"old": [], "this": []}
            for _ in range(a.rounds):
                runs["old"].append(run_cli(old, vehicle, depth))
                runs["this"].append(run_cli(ROOT, vehicle, depth))
            best = {k: min(v, key=lambda r: r["wall_s"]) for k, v in runs.items()}
            for k, name in (("old", a.against), ("this", "this")):
                r = best[k]
                ratio = r["wall_s"] / best["old"]["wall_s"]
                print(f"{case:<22} {name:>8} {r['wall_s']:7.2f} {ratio:6.2f} "
                      f"{r['status']!s:>10} {r['range_km'] or 0:10.2f} "
                      f"{r['cycle_range_km'] or 0:10.3f} {r['load']:5.2f}")
            if best["this"]["status"] not in ("ok", "incomplete"):
                continue  # refused (the depth beyond the rating): no stages to time
            env = dict(os.environ, PYTHONPATH=str(ROOT))
            out = subprocess.run([sys.executable, "-c", STAGES, vehicle, depth], cwd=ROOT,
                                 env=env, capture_output=True, text=True, timeout=900)
            if out.returncode:
                print(f"  stages failed: {out.stderr.strip()[-500:]}")
                continue
            st = json.loads(out.stdout.strip().splitlines()[-1])
            print("  this tree's stages [s]: " + ", ".join(
                f"{k[:-2]} {v:.2f}" for k, v in st.items() if k.endswith("_s"))
                + f" ({st['status']})")


if __name__ == "__main__":
    main()
