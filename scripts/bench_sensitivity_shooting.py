"""Benchmark: ``sensitivity --problem cycle`` by shooting against collocation, old code
against new, alternated in one run (issue 28).

Usage (from the repository root; OLD a checkout of the baseline, e.g.
``git worktree add /tmp/hsens_old 8eeefaf``)::

    python3 scripts/bench_sensitivity_shooting.py --old /tmp/hsens_old --new . \\
        --intervals 20 100 --repeat 2

Each run is ``python3 -m glider_ocp sensitivity --problem cycle --method M --intervals N
--json`` with ``PYTHONPATH`` at the tree; reported: the command's own ``sensitivity_s``
(the KKT analysis and the derivatives, solve excluded), the wall time of the whole command,
and the headline derivative d(mean speed)/d(K_D0) (old and new must agree). The ratios are
within one run: timings on a shared machine are noisy, so read them with ``uptime``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time


def run(tree: str, method: str, intervals: int) -> dict:
    tree = os.path.abspath(tree)
    env = {**os.environ, "PYTHONPATH": tree}
    cmd = [sys.executable, "-m", "glider_ocp", "sensitivity", "--problem", "cycle",
           "--method", method, "--intervals", str(intervals), "--json"]
    t0 = time.perf_counter()
    # run in the tree: ``python3 -m`` puts the working directory first on sys.path
    out = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1:], "wall_s": wall}
    d = json.loads(out.stdout)
    return {"sensitivity_s": d["timings_s"]["sensitivity_s"], "wall_s": wall,
            "dv_dKD0": d["jacobian"]["mean_horizontal_speed_kn"]["K_D0"],
            "solver": d["assumptions"]["linear_solver"].split(" (")[0][:14]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", required=True)
    ap.add_argument("--new", default=".")
    ap.add_argument("--intervals", type=int, nargs="+", default=[20, 100])
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()
    print(f"load: {os.getloadavg()}", flush=True)
    for n in a.intervals:
        for _ in range(a.repeat):
            row = {}
            for tag, tree in (("old", a.old), ("new", a.new)):  # alternated
                for method in ("shooting", "collocation"):
                    row[f"{tag} {method}"] = run(tree, method, n)
            print(f"N={n}: " + json.dumps(row), flush=True)
            o, w = row["old shooting"], row["new shooting"]
            c = row["new collocation"]
            if all("sensitivity_s" in r for r in (o, w, c)):
                speedup = o["sensitivity_s"] / w["sensitivity_s"]
                print(f"  shooting sensitivity_s old/new {speedup:.1f}x; "
                      f"new shooting/collocation {w['sensitivity_s'] / c['sensitivity_s']:.2f}x "
                      f"(wall {w['wall_s'] / c['wall_s']:.2f}x)", flush=True)
    print(f"load: {os.getloadavg()}")


if __name__ == "__main__":
    main()
