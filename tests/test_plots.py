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


def test_tornado_bars_follow_the_elasticities_and_their_direction(kiost):
    """Each parameter's red bar is the output's change for the parameter 10 % up: e x 10 %,
    whatever its sign (it was coloured by sign); the blue bar the move down."""
    from glider_ocp.app.plots import plot_tornado, tornado_axes
    from glider_ocp.sensitivity import GlideProblem, ranking, sensitivity

    res = sensitivity(GlideProblem(kiost, "best_angle", ballast_kg=1.0),
                      ["K_D0", "K_L", "mass_kg", "rho_kgm3"])
    fig, ax = tornado_axes(res)
    plot_tornado(ax, res)
    rows = list(reversed(ranking(res)))
    bars = ax.patches
    assert len(bars) == 2 * len(rows)
    signs = set()
    for k, r in enumerate(rows):
        up, down = bars[2 * k], bars[2 * k + 1]
        assert up.get_width() == pytest.approx(10.0 * r["elasticity"])
        assert down.get_width() == pytest.approx(-10.0 * r["elasticity"])
        assert up.get_facecolor() == bars[0].get_facecolor() != down.get_facecolor()
        signs.add(np.sign(r["elasticity"]))
    assert {-1.0, 1.0} <= signs  # both signs are present: the test can tell
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["parameter 10 % up", "parameter 10 % down"]
    assert [t.get_text() for t in ax.get_yticklabels()] == [r["parameter"] for r in rows]
    plt.close(fig)


def test_eq15_is_drawn_with_gaps_where_it_is_undefined(kiost):
    """Where |pitch| < 10 deg eq. (15) reads 0 (the paper's rule, kept in the CSV): the plot
    leaves a gap there instead of drawing 0 kn."""
    from glider_ocp.app.plots import plot_speed
    from glider_ocp.simulation import simulate

    res = simulate(kiost, depth=60.0, pitch_deg=30.0)
    c = res.columns()
    zero = c["eq15_speed_mps"] == 0.0
    assert zero.any() and (~zero).any()
    fig, ax = new_axes()
    plot_speed(ax, res)
    line = next(ln for ln in ax.get_lines() if "eq. (15)" in ln.get_label())
    y = np.asarray(line.get_ydata(), float)
    assert np.all(np.isnan(y[zero])) and np.all(np.isfinite(y[~zero]))
    plt.close(fig)
