"""The cycle OCP's regularisation, before and after (issue 16): the default speed cycle solved
with :class:`~glider_ocp.ocp.Regularisation` and with its legacy terms, their mean speed,
objective, pump energy, largest node-to-node pitch jump and largest pitch zig-zag near the
inflections, and the figure of both pitch schedules.

    python scripts/ocp_regularisation.py [OUT.png] [--depth 250] [--intervals 100]
"""

from __future__ import annotations

import argparse

import numpy as np

from glider_ocp import GliderModel, load_vehicle
from glider_ocp.app.files import save_figure
from glider_ocp.app.plots import new_axes, plot_pitch_schedule
from glider_ocp.ocp import Collocation, CycleOptimizer, CycleProblem, Regularisation
from glider_ocp.units import mps_to_kn


def zigzag(res) -> float:
    """The largest pitch reversal [deg] between neighbouring nodes off the straight legs."""
    d = np.diff(res.columns()["pitch_deg"])
    zz = np.minimum(np.abs(d[1:]), np.abs(d[:-1])) * (np.sign(d[1:]) != np.sign(d[:-1]))
    return float(np.max(zz[~res.leg_mask()[1:-1]], initial=0.0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", nargs="?", default="pitch_regularisation.png")
    ap.add_argument("--depth", type=float, default=250.0)
    ap.add_argument("--intervals", type=int, default=100)
    args = ap.parse_args()
    model = GliderModel(load_vehicle("kiost_ug400"))
    res = {}
    for name, reg in (("legacy", Regularisation.legacy()), ("default", Regularisation())):
        opt = CycleOptimizer(CycleProblem(model, "speed", regularisation=reg),
                             Collocation(args.intervals))
        res[name] = opt.solve(None, opt.problem_values(depth=args.depth))
        r = res[name]
        jump = float(np.max(np.abs(np.diff(r.columns()["pitch_deg"]))))
        print(f"{name:8s} {r.status}: {mps_to_kn(r.mean_horizontal_speed):.5f} kn, objective "
              f"{r.objective_value:.6f}, {r.energy:.0f} J, largest pitch jump {jump:.2f} deg, "
              f"largest zig-zag at the turns {zigzag(r):.2f} deg")
    a, b = res["default"], res["legacy"]
    print(f"objective change {100 * (a.objective_value / b.objective_value - 1):+.3f} %, "
          f"mean speed {100 * (a.mean_horizontal_speed / b.mean_horizontal_speed - 1):+.3f} %")
    fig, axes = new_axes(2, 1, size=(8, 2.6))
    plot_pitch_schedule(axes, a, before=b, rate_limit=model.values["moving_mass_speed"])
    save_figure(fig, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
