"""Benchmark: one steady-glide optimisation once built, and a 1000-point polar.

Targets (issue 2, 2 cores): <= 5 ms per optimisation, <= 1 s for the polar. The baseline in
the same run is the same polar done point by point with IPOPT (the NLP with m0 and xi fixed
by bounds), so the ratio shows what the mapped Newton solve buys.

Run: python scripts/bench_steady.py
"""

from __future__ import annotations

import time

import numpy as np

from glider_ocp import GliderModel, SteadyGlide, load_vehicle
from glider_ocp.units import kn_to_mps


def best_of(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    sg = SteadyGlide(GliderModel(load_vehicle("kiost_ug400")))
    t0 = time.perf_counter()
    sg.min_ballast(kn_to_mps(2.0))
    build = time.perf_counter() - t0
    n = 200
    t_opt = best_of(lambda: [sg.min_ballast(kn_to_mps(2.0)) for _ in range(n)]) / n
    t_best = best_of(lambda: [sg.best_angle(1.5) for _ in range(n)]) / n
    xi = -np.deg2rad(np.linspace(15, 80, 1000))
    sg.polar(1.5, xi)  # builds the mapped root-finder
    t_polar = best_of(lambda: sg.polar(1.5, xi))
    t_ipopt_polar = best_of(lambda: [sg.state(1.5, glide_angle=float(x), method="ipopt")
                                     for x in xi[::10]], repeat=2) * 10
    print(f"first solve incl. NLP build        : {build * 1e3:8.2f} ms")
    print(f"min-ballast optimisation (built)   : {t_opt * 1e3:8.3f} ms  (target <= 5 ms)")
    print(f"best-angle optimisation (built)    : {t_best * 1e3:8.3f} ms  (target <= 5 ms)")
    print(f"1000-point polar (mapped Newton)   : {t_polar * 1e3:8.2f} ms  (target <= 1000 ms)")
    print(f"1000-point polar, IPOPT per point  : {t_ipopt_polar * 1e3:8.2f} ms  (baseline)")
    print(f"ratio baseline / mapped            : {t_ipopt_polar / t_polar:8.1f}x")


if __name__ == "__main__":
    main()
