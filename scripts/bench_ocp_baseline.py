"""Benchmark: the core cycle OCP against an older commit, in one run (issue 28, target 1).

The older commit (default 56e0899, before the whole-vehicle energy, the regularisation and
the density profile) is checked out into a temporary git worktree; each figure is measured
by a worker subprocess with ``PYTHONPATH`` on that tree or on this one, alternately, so that
both see the same load. The problem is ``optimize``'s default (kiost_ug400, speed objective,
250 m, collocation at the default degree, the steady-glide guess), solved cold ``--repeat``
times per worker; the figure is the least IPOPT wall time (``CycleResult.solve_time``; the
least is the one least disturbed by the other load),
the iteration count and the optimum (mean horizontal speed).

Targets: iterations <= 30 and solve time <= 1.2 x the old commit's at 100 and 200
intervals, the optimum equal to 1e-4 relative. The load average is printed beside each
figure (8 developers share the 2 cores).

Run: python scripts/bench_ocp_baseline.py [--against 56e0899] [--intervals 100 200]
         [--rounds 3] [--repeat 3] [--keep]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from oldtree import old_tree

ROOT = Path(__file__).resolve().parent.parent

#: The worker: solves the default cycle cold and prints one JSON line (the same public API,
#: make_optimizer / problem_values / solve, exists in both trees).
WORKER = r"""
import json, sys, time
from glider_ocp import GliderModel, load_vehicle
from glider_ocp.ocp import make_optimizer
N, repeat = int(sys.argv[1]), int(sys.argv[2])
model = GliderModel(load_vehicle("kiost_ug400"))
t0 = time.perf_counter()
opt = make_optimizer(model, "speed", intervals=N)
build = time.perf_counter() - t0
q = opt.problem_values(depth=250.0)
times, its = [], []
for _ in range(repeat):
    r = opt.solve(None, q, verify=False)
    times.append(r.solve_time)
    its.append(r.iterations)
print(json.dumps({"build_s": build, "solve_s": sorted(times), "iterations": its,
                  "status": r.status, "speed_mps": r.mean_horizontal_speed,
                  "energy_j": r.energy}))
"""


def run_worker(tree: Path, intervals: int, repeat: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", WORKER, str(intervals), str(repeat)],
                         cwd=tree, env=env, capture_output=True, text=True, timeout=900)
    if out.returncode:
        raise RuntimeError(f"worker in {tree} failed: {out.stderr.strip()[-2000:]}")
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["load"] = os.getloadavg()[0]
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default="56e0899")
    ap.add_argument("--intervals", type=int, nargs="+", default=[100, 200])
    ap.add_argument("--rounds", type=int, default=3, help="old/new worker pairs per grid")
    ap.add_argument("--repeat", type=int, default=3, help="cold solves per worker")
    ap.add_argument("--keep", action="store_true", help="keep the temporary worktree")
    a = ap.parse_args()
    with old_tree(a.against, a.keep, "glider-ocp-baseline-") as old:
        print(f"baseline {a.against} in {old}; this tree {ROOT}")
        print(f"{'N':>4} {'commit':>8} {'iter':>5} {'solve s':>8} {'ratio':>6} "
              f"{'speed m/s':>10} {'rel diff':>9} {'load':>5}")
        for n in a.intervals:
            ratios = []
            for _ in range(a.rounds):
                ro = run_worker(old, n, a.repeat)
                rn = run_worker(ROOT, n, a.repeat)
                to, tn = min(ro["solve_s"]), min(rn["solve_s"])
                ratios.append(tn / to)
                diff = rn["speed_mps"] / ro["speed_mps"] - 1
                print(f"{n:4d} {a.against:>8} {ro['iterations'][0]:5d} {to:8.3f} {'':>6} "
                      f"{ro['speed_mps']:10.6f} {'':>9} {ro['load']:5.2f}")
                print(f"{n:4d} {'this':>8} {rn['iterations'][0]:5d} {tn:8.3f} "
                      f"{tn / to:6.2f} {rn['speed_mps']:10.6f} {diff:9.1e} {rn['load']:5.2f}")
            print(f"{n:4d} median ratio this/{a.against}: {statistics.median(ratios):.2f} "
                  f"(target <= 1.2), rounds {', '.join(f'{r:.2f}' for r in ratios)}")


if __name__ == "__main__":
    main()
