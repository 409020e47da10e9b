"""The plots show what their CSV holds: the plotted data read back from the axes."""

from __future__ import annotations

import csv

import matplotlib.pyplot as plt
import numpy as np
import pytest

from glider_ocp.app.commands.polar import polar_files
from glider_ocp.app.plots import new_axes, plot_polar_levels
from glider_ocp.units import KNOT


def test_polar_plot_draws_every_level_of_its_csv_and_only_admissible_points_solid(
        kiost, kiost_glide, tmp_path):
    out = polar_files(kiost, tmp_path, n=30)
    assert out["points_per_curve"] == 30 and out["points"] == 4 * 30 + 30
    rows = list(csv.DictReader((tmp_path / "polar_glide_angle.csv").open()))
    levels = sorted({float(r["ballast_kg"]) for r in rows})
    assert len(levels) == 4
    polars = {f"{b:g}": kiost_glide.polar(b, -np.deg2rad(np.linspace(10, 85, 30)))
              for b in levels}
    fig, ax = new_axes()
    plot_polar_levels(ax, polars)
    solid = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-" and len(ln.get_xdata())]
    assert [ln.get_label() for ln in solid] == list(polars)  # one solid curve per level
    for ln, b in zip(solid, levels, strict=True):
        mine = [r for r in rows if float(r["ballast_kg"]) == b]
        y = np.asarray(ln.get_ydata(), float)
        for r, yy in zip(mine, y, strict=True):
            if r["admissible"] == "1":
                assert yy == pytest.approx(abs(float(r["horizontal_speed_mps"])) / KNOT)
            else:
                assert np.isnan(yy)  # beyond a limit: not on the solid curve
    assert any("beyond a vehicle limit" in t.get_text() for t in ax.get_legend().get_texts())
    plt.close(fig)
