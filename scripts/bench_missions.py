"""Benchmark: missions (issue 18): ``endurance`` and a 10-waypoint ``plan``.

Targets (2 cores): each under 10 s. The same-run baseline is one cold cycle solve of the
speed objective on the planner's grid (40 intervals): the figures say how many such solves
each study costs.

Run: python scripts/bench_missions.py [--vehicle kiost_ug400] [--depth 200]
(``scripts/bench_endurance.py``: the command end to end against an older commit.)
"""

from __future__ import annotations

import argparse
import math
import os
import time

from glider_ocp import GliderModel, load_vehicle
from glider_ocp.flow import CurrentProfile
from glider_ocp.missions.endurance import endurance
from glider_ocp.missions.plans import MissionPlanner, PlanSettings, cycle_endurance, rhumb_point
from glider_ocp.ocp import solve_cycle
from glider_ocp.units import KNOT


def timed(f):
    t = time.perf_counter()
    out = f()
    return out, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--vehicle", default="kiost_ug400")
    ap.add_argument("--depth", type=float, default=200.0)
    ap.add_argument("--skip-plans", action="store_true")
    a = ap.parse_args()
    model = GliderModel(load_vehicle(a.vehicle))
    (base, _), t_base = timed(lambda: solve_cycle(model, "speed", {"depth": a.depth},
                                                  intervals=40))
    print(f"baseline: one cold speed cycle, 40 intervals: {t_base:.2f} s ({base.status})")
    steady, t_st = timed(lambda: endurance(model, depth=a.depth))
    print(f"endurance, steady yos (24 levels x 4 hotel loads, refined): {t_st:.2f} s "
          f"({t_st / t_base:.1f} x baseline) {steady.status}")
    b = steady.best()
    phase = a.depth / math.tan(math.radians(b["glide_angle_deg"])) / (b["yo_speed_kn"] * KNOT)
    yo = (b["ballast_kg"], math.radians(b["glide_angle_deg"]))
    cyc, t_cy = timed(lambda: cycle_endurance(model, a.depth, levels=1, intervals=60,
                                              best_speed=b["yo_speed_kn"] * KNOT,
                                              best_phase=phase, best_yo=yo))
    print(f"endurance, the best-range optimal cycle (as the command): {t_cy:.2f} s "
          f"({t_cy / t_base:.1f} x baseline) {cyc.status}")
    print(f"  `glider-ocp endurance` total: {t_st + t_cy:.2f} s (target < 10 s; Seaglider "
          f"900 m <= 5 s), load {os.getloadavg()[0]:.1f}")
    if a.skip_plans:
        return
    start = (math.radians(35.0), math.radians(129.0))
    wps, here = [], start
    for k in range(10):  # a zig-zag survey line, 3-8 km legs
        here = rhumb_point(here, [0.3, 2.0, 4.2, 5.5, 1.0][k % 5], 3000.0 + 500.0 * k)
        wps.append(here)
    for cur in (None, CurrentProfile.constant(0.15, -0.05)):
        m = GliderModel(load_vehicle(a.vehicle), current=cur)
        plan, t_pl = timed(lambda m=m: MissionPlanner(m, PlanSettings(depth=a.depth)).plan(
            start, wps, forecast_hours=12))
        print(f"plan, 10 waypoints, {'no current' if cur is None else cur.source}: "
              f"{t_pl:.2f} s ({t_pl / t_base:.1f} x baseline, target < 10 s) {plan.status}, "
              f"ETA {plan.eta / 3600:.1f} h, {plan.energy / 3.6e6:.3f} kWh")


if __name__ == "__main__":
    main()
