"""``glider-ocp hull``: Myring hull figures, and a profile plot with ``--out``."""

from __future__ import annotations

import argparse

from ...geometry import MyringHull, hull_summary
from ..files import prepare_out, save_figure
from ..plots import new_axes, plot_hull
from .common import model_of

NAME = "hull"
HELP = "Myring hull figures (and a profile plot with --out)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """No options beyond the common ones."""


def run(args: argparse.Namespace) -> dict:
    model = model_of(args)
    hull = MyringHull.from_vehicle(model.vehicle)
    out = {"status": "ok", **hull_summary(hull, model.values["rho"])}
    if prepare_out(args.out):
        fig, ax = new_axes(size=(8, 2.5))
        plot_hull(ax, hull, f"{model.vehicle.name}: Myring hull")
        save_figure(fig, args.out / "hull.png")
        out["files"] = [str(args.out / "hull.png")]
    return out
