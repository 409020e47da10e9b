"""Every plot of the package. Each function draws on a given ``ax`` and returns it; none shows
or saves (:func:`glider_ocp.app.files.save_figure` writes the PNG).

Axis labels carry the display units (degrees, knots, litres); the data arrive in SI.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..geometry import MyringHull
from ..units import KNOT, LITRE

if TYPE_CHECKING:
    from ..ocp import CycleResult
    from ..simulation import SimulationResult


def new_axes(nrows: int = 1, ncols: int = 1, size=(6.4, 4.0)):
    """A figure and its axes (Agg backend)."""
    # matplotlib loads here, at the first plot: it is a second of every command's start
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, figsize=(size[0] * ncols, size[1] * nrows),
                             squeeze=False)
    return fig, axes.ravel() if axes.size > 1 else axes[0, 0]


def _dress(ax, xlabel: str, ylabel: str, title: str, legend: bool = False,
           fontsize: str | None = None):
    """Axis labels (with units), title, optional legend and a light grid; returns ``ax``."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    if legend:
        ax.legend(loc="best", fontsize=fontsize)
    ax.grid(True, alpha=0.3)
    return ax


def _eq15_gaps(u) -> np.ndarray:
    """Eq. (15)'s speed for drawing: its 0 where it is undefined (|pitch| < 10 deg, the
    paper's rule, kept in the data) drawn as a gap, not as a speed of 0."""
    u = np.asarray(u, dtype=float)
    return np.where(u == 0.0, np.nan, u)


def plot_hull(ax, hull: MyringHull, label: str = ""):
    """Myring profile r(x), mirrored."""
    x, r = hull.profile(400)
    ax.fill_between(x, -r, r, color="0.8")
    ax.plot(x, r, "k", x, -r, "k", lw=1)
    ax.set_aspect("equal")
    ax.set_xlabel("x from nose [m]")
    ax.set_ylabel("r [m]")
    ax.set_title(label or "Myring hull profile")
    return ax


def plot_drag_speed(ax, speeds: np.ndarray, drags: dict[str, np.ndarray], points=None):
    """Drag against speed for one or more models (paper Fig. 2)."""
    for name, d in drags.items():
        ax.plot(speeds, d, label=name)
    if points:
        for name, (v, d) in points.items():
            ax.plot(v, d, "o", label=name)
    return _dress(ax, "speed [m/s]", "drag [N]", "Drag against speed",
                  legend=True)


def plot_path_angle_aoa(ax, alpha: np.ndarray, xi: dict[str, np.ndarray]):
    """Glide-path angle against angle of attack, |xi| = atan(D/L) (paper Fig. 5)."""
    for name, x in xi.items():
        ax.plot(np.rad2deg(alpha), np.rad2deg(np.abs(x)), label=name)
    return _dress(ax, "angle of attack [deg]", "glide-path angle |xi| [deg]",
                  "Glide-path angle against angle of attack", legend=True)


def plot_polar_levels(ax, polars: dict[str, dict[str, np.ndarray]]):
    """Horizontal speed [kn] against the glide angle, one curve per ballast level: solid
    where the glide is within every vehicle limit, dashed where it is not; returns ``ax``."""
    for k, (label, pol) in enumerate(polars.items()):
        xi = np.rad2deg(np.abs(pol["glide_angle"]))
        u = np.abs(pol["horizontal_speed"]) / KNOT
        ok = pol["admissible"].astype(bool)
        color = f"C{k}"
        ax.plot(xi, np.where(ok, u, np.nan), "-", color=color, label=label)
        ax.plot(xi, np.where(ok, np.nan, u), "--", lw=0.8, color=color, alpha=0.6)
    ax.plot([], [], "--", color="0.4", lw=0.8, label="dashed: beyond a vehicle limit")
    return _dress(ax, "glide-path angle |xi| [deg]", "horizontal speed [kn]",
                  "Horizontal speed against glide angle, per ballast", legend=True,
                  fontsize="small")


def plot_speed_path_angle(ax, polar: dict[str, np.ndarray], label: str = ""):
    """Speed, horizontal and vertical speed against the glide angle (paper Fig. 6)."""
    xi = np.rad2deg(np.abs(polar["glide_angle"]))
    ok = polar["admissible"]
    for key, name, style in (("V", "speed", "-"), ("horizontal_speed", "horizontal", "--"),
                             ("vertical_speed", "vertical", ":")):
        y = np.abs(polar[key]) / KNOT
        ax.plot(xi, np.where(ok, np.nan, y), style, color="0.6")
        ax.plot(xi, np.where(ok, y, np.nan), style, label=f"{name} {label}".strip())
    ax.plot([], [], "-", color="0.6", label="grey: beyond a vehicle limit")
    return _dress(ax, "glide-path angle |xi| [deg]", "speed [kn]",
                  "Speeds against glide angle (grey: beyond a vehicle limit)",
                  legend=True, fontsize="small")


def plot_cos_sqrt_sin(ax, paper: bool = True):
    """cos(z) sqrt(sin z) against z, its true peak and the paper's (paper Fig. 7)."""
    z = np.linspace(0.0, np.pi / 2, 500)
    f = np.cos(z) * np.sqrt(np.sin(z))
    ax.plot(np.rad2deg(z), f)
    zs = np.arctan(1 / np.sqrt(2))
    ax.plot(np.rad2deg(zs), np.cos(zs) * np.sqrt(np.sin(zs)), "o",
            label=f"peak {np.rad2deg(zs):.2f} deg, {np.cos(zs) * np.sqrt(np.sin(zs)):.4f}")
    if paper:  # the paper's reading of the peak (REFERENCES: its eq. 7 error)
        ax.plot(34.0, 0.657, "x", label="paper: 34 deg, 0.657")
    return _dress(ax, "glide-path angle z [deg]", "cos z sqrt(sin z)",
                  "Horizontal-speed factor against glide angle", legend=True)


def plot_speed_ballast(ax, ballast: np.ndarray, speed: dict[str, np.ndarray], rho: float,
                       target: float | None = None):
    """Best horizontal speed against ballast (paper Fig. 8); ballast shown in litres."""
    for name, u in speed.items():
        ax.plot(ballast / rho / LITRE, u / KNOT, label=name)
    if target is not None:
        ax.axhline(target / KNOT, color="k", ls=":", label=f"target {target / KNOT:.2f} kn")
    return _dress(ax, "ballast [L]", "best horizontal speed [kn]",
                  "Horizontal speed against ballast", legend=True)


# -- simulation -------------------------------------------------------------------------------
# (the paper's Figs. 13, 14, 16)
def plot_depth(ax, result: SimulationResult):
    """Depth [m] against time [s] (paper Fig. 13); returns ``ax``."""
    c = result.series
    ax.plot(c["time_s"], c["depth_m"], lw=1.2, label="depth")
    if "depth_m" in result.info:
        ax.axhline(result.info["depth_m"], color="k", ls="--", lw=0.8, label="commanded")
    if "abort_depth_m" in result.info:
        ax.axhline(result.info["abort_depth_m"], color="C3", ls=":", lw=0.8,
                   label="abort (depth rating)")
    ax.invert_yaxis()
    return _dress(ax, "time [s]", "depth [m]", f"Depth ({result.model})", legend=True)


def plot_pitch(ax, result: SimulationResult):
    """Pitch and its target [deg] against time [s] (paper Fig. 14); returns ``ax``."""
    c = result.series
    ax.plot(c["time_s"], c["pitch_deg"], lw=1.2, label="pitch")
    if "pitch_ref_deg" in c:
        ax.plot(c["time_s"], c["pitch_ref_deg"], "k--", lw=0.8, label="reference")
    else:
        tgt = result.info.get("pitch_deg", 40.0)
        ref = np.where(c["phase"] == 1, tgt, np.where(c["phase"] == 0, -tgt, 0.0))
        ax.plot(c["time_s"], ref, "k--", lw=0.8, label="target")
    return _dress(ax, "time [s]", "pitch [deg]", "Pitch", legend=True)


def plot_speed(ax, result: SimulationResult):
    """Speed [kn]: true through-water and the eq. (15) estimate (paper Fig. 16); returns ax."""
    c = result.series
    ax.plot(c["time_s"], c["speed_mps"] / KNOT, lw=1.2, label="true speed")
    ax.plot(c["time_s"], _eq15_gaps(c["eq15_speed_mps"]) / KNOT, lw=0.8, alpha=0.8,
            label="eq. (15) from depth and pitch (gaps: |pitch| < 10 deg)")
    return _dress(ax, "time [s]", "speed [kn]", "Speed", legend=True)


def plot_engine(ax, result: SimulationResult):
    """Ballast [L] (positive heavy; the bladder is its negative) and its command, and the
    moving mass [m] on a second axis, against time [s]; returns ``ax``."""
    c = result.series
    ax.plot(c["time_s"], c["ballast_volume_l"], lw=1.2, label="ballast (left, + heavy)")
    ax.plot(c["time_s"], c["ballast_cmd_l"], "k--", lw=0.8, label="ballast command")
    ax2 = ax.twinx()
    ax2.plot(c["time_s"], c["moving_mass_m"], color="C1", lw=1.0, label="moving mass (right)")
    ax2.set_ylabel("moving mass [m]", color="C1")
    ax.legend(handles=[*ax.lines, *ax2.lines], loc="best", fontsize="small")
    ax.grid(alpha=0.3)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("ballast [L, + heavy]")
    ax.set_title("Buoyancy engine and moving mass")
    return ax


# -- optimal cycles ---------------------------------------------------------------------------
def plot_schedule(axes, res: CycleResult):
    """Depth, pitch, ballast and moving mass, and horizontal speed against time (4 axes)."""
    c = res.columns()
    t = c["time_s"]
    panels = (("depth_m", "depth [m]", True), ("pitch_deg", "pitch [deg]", False),
              ("ballast_volume_l", "ballast [L, + heavy]", False),
              ("horizontal_speed_kn", "horizontal speed [kn]", False))
    for ax, (key, label, invert) in zip(axes, panels, strict=True):
        ax.plot(t, c[key])
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if invert:
            ax.invert_yaxis()
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"Optimal cycle ({res.objective}): {res.cycle_time:.0f} s, "
                      f"{res.mean_horizontal_speed / KNOT:.2f} kn mean")
    axes[2].lines[0].set_label("ballast volume, + heavy (left)")
    ax2 = axes[2].twinx()
    ax2.plot(t, c["moving_mass_m"], color="C1", label="moving mass (right)")
    ax2.set_ylabel("moving mass [m]", color="C1")
    axes[2].legend(handles=[axes[2].lines[0], ax2.lines[0]], loc="best", fontsize="small")
    return axes


def plot_pitch_schedule(axes, res: CycleResult, before: CycleResult | None = None,
                        rate_limit: float | None = None):
    """The pitch at every node (top) and the moving-mass rate of every interval (bottom)
    against time, to show the schedule's smoothness at the inflections (2 axes).

    ``before``: another schedule of the same cycle drawn beside it (e.g. without the
    regularisation, :meth:`glider_ocp.ocp.Regularisation.legacy`); ``rate_limit`` [m/s]: the
    moving mass's speed limit, drawn dashed.
    """
    c = res.columns()
    runs = [("", c)] if before is None else [("before: ", before.columns()), ("", c)]
    for tag, col in runs:
        style = {"color": "0.6", "lw": 1.0} if tag else {"color": "C0"}
        label = f"{tag}{'without' if tag else 'with'} regularisation" if before else None
        axes[0].plot(col["time_s"], col["pitch_deg"], ".-", ms=3, label=label, **style)
        axes[1].step(col["time_s"], 1000 * col["moving_mass_rate_mps"], where="post",
                     label=label, **style)
    if rate_limit is not None:
        for sign in (1, -1):
            axes[1].axhline(sign * 1000 * rate_limit, ls="--", color="k", lw=0.8)
    axes[0].set_ylabel("pitch [deg]")
    axes[1].set_ylabel("moving-mass rate [mm/s]")
    axes[1].set_xlabel("time [s]")
    axes[0].set_title(f"Pitch schedule ({res.objective}): node by node")
    for ax in axes:
        ax.grid(alpha=0.3)
    if before is not None:
        axes[0].legend(loc="best", fontsize="small")
    return axes


# -- sensitivities ----------------------------------------------------------------------------
# (plots of glider_ocp.sensitivity results)
if TYPE_CHECKING:
    from ..sensitivity import SensitivityResult


def tornado_axes(res: SensitivityResult):
    """A figure and its axes sized for :func:`plot_tornado` of ``res`` (one bar per
    parameter)."""
    return new_axes(size=(6.4, 0.35 * max(len(res.parameters), 4) + 1.2))


def plot_tornado(ax, res: SensitivityResult, output: str | None = None, swing: float = 0.1,
                 title: str | None = None):
    """Tornado plot: the output's first-order change [%] for each parameter moved by +-swing
    (a fraction), parameters ranked by |elasticity| (default output: the headline one);
    returns ``ax``."""
    from ..sensitivity import ranking

    rows = ranking(res, output)
    out_name = rows[0]["output"] if rows else (output or "")
    y0 = res.outputs[out_name]
    labels = []
    up_label = f"parameter {100 * swing:.0f} % up"
    down_label = f"parameter {100 * swing:.0f} % down"
    for k, r in enumerate(reversed(rows)):
        e = 0.0 if not np.isfinite(r["elasticity"]) else r["elasticity"]
        # the bar of the move up is always red, the move down blue, whatever the sign
        ax.barh(k, e * swing * 100, color="C3", label=up_label if k == 0 else None)
        ax.barh(k, -e * swing * 100, color="C0", label=down_label if k == 0 else None)
        labels.append(r["parameter"])
    ax.set_yticks(range(len(labels)))
    ax.set_yticklabels(labels)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel(f"change of {out_name} [%] (first order)")
    if labels:
        ax.legend(loc="best", fontsize="small")
    ax.set_title(title or f"{res.problem}: {out_name} = {y0:.4g} (first order)")
    return ax



# -- calibration and speed --------------------------------------------------------------------
# (plots of glider_ocp.calibration results)
if TYPE_CHECKING:
    from ..calibration import FitResult, SpeedResult


def plot_depth_rate(ax, res: FitResult):
    """Measured and model depth rate [m/s] against time; returns ``ax``."""
    t = res.time - res.time[0]
    ax.plot(t, res.w_measured, ".", ms=1, color="0.6", label="measured (all)")
    u = res.used
    ax.plot(t[u], res.w_measured[u], ".", ms=1, color="k", label="measured (used)")
    ax.plot(t, res.w_model, "-", lw=0.6, color="C1", label="model")
    return _dress(ax, "time [s]", "depth rate w [m/s], down +",
                  "Depth rate: measured and flight model", legend=True, fontsize="small")


def plot_fit_speed(ax, res: FitResult):
    """Model through-water speed [m/s] and the measured one when present; returns ``ax``."""
    t = res.time - res.time[0]
    ax.plot(t, res.speed_model, "-", lw=0.6, color="C1", label="model")
    if res.speed_measured is not None:
        ax.plot(t, res.speed_measured, ".", ms=1, color="k", label="measured")
    return _dress(ax, "time [s]", "speed [m/s]", "Speed through the water", legend=True,
                  fontsize="small")


def plot_speed_scatter(ax, res: FitResult):
    """Model against measured speed on used samples (depth rate without a measured speed);
    returns ``ax``."""
    if res.speed_measured is not None:
        u = res.used & np.isfinite(res.speed_measured)
        ax.plot(res.speed_measured[u], res.speed_model[u], ".", ms=2, label="used samples")
        lim = [0, max(0.1, float(np.nanmax(res.speed_measured[u]) if u.any() else 1.0))]
        ax.plot(lim, lim, "k-", lw=0.5, label="model = measured")
        return _dress(ax, "measured speed [m/s]", "model speed [m/s]",
                      "Flight model against the measured speed", legend=True, fontsize="small")
    u = res.used
    ax.plot(res.w_measured[u], res.w_model[u], ".", ms=2, label="used samples")
    return _dress(ax, "measured w [m/s], down +", "model w [m/s], down +",
                  "Flight model against the measured depth rate", legend=True, fontsize="small")


def plot_speed_estimates(ax, sp: SpeedResult):
    """The three speed estimates (and the measured one) [m/s] against time; returns ``ax``."""
    t = sp.time - sp.time[0]
    for k, c in (("eq15", "C0"), ("steady", "C1"), ("dynamic", "C2")):
        y = _eq15_gaps(sp.eq15) if k == "eq15" else getattr(sp, k)
        ax.plot(t, y, "-", lw=0.6, color=c, label=k)
    if sp.measured is not None:
        ax.plot(t, sp.measured, ".", ms=1, color="k", label="measured")
    top = float(np.nanmax(np.r_[sp.eq15, sp.steady, sp.dynamic, 0.0]))
    ax.set_ylim(0, max(1.0, 1.05 * top))
    return _dress(ax, "time [s]", "speed [m/s]", "Speed through the water: three estimates",
                  legend=True, fontsize="small")


def plot_validation_speed(axes, time_s: np.ndarray, dvl: np.ndarray, eq15: np.ndarray,
                          model: np.ndarray, used: np.ndarray):
    """The report's DVL validation (2 axes): the DVL, eq. (15) on the used samples and the
    calibrated model's speed [m/s] against time [h], and both estimates against the DVL on
    the used samples that have one; returns ``axes``."""
    ax1, ax2 = axes
    t = (time_s - time_s[0]) / 3600.0
    ax1.plot(t, dvl, ".", ms=1, color="k", label="DVL")
    ax1.plot(t, np.where(used, eq15, np.nan), ".", ms=1, color="C0", alpha=0.5,
             label="eq. (15)")
    ax1.plot(t, model, "-", lw=0.6, color="C1", label="calibrated steady model")
    ax1.set_xlabel("time [h]")
    ax1.set_ylabel("speed through the water [m/s]")
    ax1.set_ylim(0, 0.8)
    ax1.legend(loc="upper right", fontsize="small", markerscale=5)
    s = used & np.isfinite(dvl)
    ax2.plot(dvl[s], eq15[s], ".", ms=1, color="C0", alpha=0.5, label="eq. (15)")
    ax2.plot(dvl[s], model[s], ".", ms=1, color="C1", label="model")
    ax2.plot([0, 0.8], [0, 0.8], "k-", lw=0.5)
    ax2.set_xlim(0, 0.8)
    ax2.set_ylim(0, 0.8)
    ax2.set_xlabel("DVL speed [m/s]")
    ax2.set_ylabel("estimated speed [m/s]")
    ax2.legend(loc="upper left", fontsize="small", markerscale=5)
    return axes


def plot_per_dive(ax, res, name: str):
    """One fitted parameter against the dive number with its standard error (the per-dive
    calibration's trend); dives whose fit is not ok are hollow. Returns ``ax``."""
    rows = [r for r in res.rows if name in r]
    d = np.array([r["dive"] for r in rows], float)
    v = np.array([r[name] for r in rows], float)
    e = np.array([r[name + "_std"] for r in rows], float)
    ok = np.array([r["status"] == "ok" for r in rows], bool)
    ax.errorbar(d[ok], v[ok], yerr=np.where(np.isfinite(e[ok]), e[ok], 0.0), fmt="o",
                ms=4, capsize=2, label="fit ok (+- 1 std error)")
    if (~ok).any():
        ax.plot(d[~ok], v[~ok], "o", mfc="none", color="C3", label="fit not ok")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    unit = res.to_dict()["units"].get(name, "-")
    return _dress(ax, "dive", f"{name} [{unit}]", f"{name} per dive", legend=True,
                  fontsize="small")


def plot_currents(ax, res):
    """Depth-averaged current east and north [m/s] per dive, ours with its standard
    deviation and the file's own estimate where it has one; returns ``ax``."""
    d = np.array([r["dive"] for r in res.dives], float)
    for k, c, lab in (("east", "C0", "east"), ("north", "C1", "north")):
        v = np.array([r[f"dac_{k}_mps"] for r in res.dives], float)
        s = np.array([r["dac_std_mps"] for r in res.dives], float)
        ref = np.array([r[f"reference_{k}_mps"] for r in res.dives], float)
        ax.errorbar(d, v, yerr=np.nan_to_num(s), fmt="o", color=c, capsize=2,
                    label=f"{lab}, GPS less the flight model (+- 1 std)")
        if np.isfinite(ref).any():
            ax.plot(d, ref, "x", color=c, ms=8, label=f"{lab}, the file's own estimate")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    return _dress(ax, "dive", "depth-averaged current [m/s]",
                  "Depth-averaged current per dive", legend=True, fontsize="small")


def plot_endurance(ax, res):
    """Range [km] against horizontal speed [kn], one curve per hotel load, the best-range
    speed of each marked; returns ``ax``."""
    for h, c in sorted(res.curves.items()):
        line, = ax.plot(c["speed_kn"], c["range_km"], "-", label=f"hotel {h:g} W")
        i = int(np.nanargmax(c["range_km"]))
        ax.plot(c["speed_kn"][i], c["range_km"][i], "o", color=line.get_color())
    ax.plot([], [], "ko", label="speed of greatest range")
    cyc = getattr(res, "cycles", None)
    if cyc is not None and cyc.rows:
        ax.plot([r["speed_kn"] for r in cyc.rows], [r["range_km"] for r in cyc.rows], "kx--",
                label=f"optimal cycles, hotel {cyc.hotel_w:g} W")
    return _dress(ax, "horizontal speed [kn]", "range [km]",
                  f"Range of yos to {res.depth_m:g} m, {res.battery_wh:g} Wh "
                  f"({res.usable_fraction:.0%} usable)", legend=True, fontsize="small")


def plot_plan(ax, plan):
    """A plan on a map (longitude, latitude [deg]): the start, the waypoints, the surfacings
    along each leg and, with a forecast, the 95 % error ellipses of the forecast surfacings
    (2.45 x the 1-sigma ones); returns ``ax``."""
    import math

    from matplotlib.patches import Ellipse

    c = plan.columns()
    pts = [plan.legs[0].start] + [leg.end for leg in plan.legs] if plan.legs else []
    lat = [math.degrees(p[0]) for p in pts]
    lon = [math.degrees(p[1]) for p in pts]
    ax.plot(lon, lat, "k--", lw=0.8, label="route (rhumb lines)")
    ax.plot(lon[1:], lat[1:], "rs", label="waypoints")
    if lon:
        ax.plot(lon[:1], lat[:1], "g^", ms=9, label="start (last fix)")
    ax.plot(c["lon_deg"], c["lat_deg"], ".", color="tab:blue", ms=4, label="surfacings")
    if plan.forecast_hours is not None:
        first = True
        for f in plan.forecast(plan.forecast_hours):
            m_per_deg = 111_195.0  # a degree of latitude on the mean sphere [m]
            coslat = math.cos(math.radians(f["lat"]))
            a, b = 2.45 * f["ellipse_major_m"], 2.45 * f["ellipse_minor_m"]
            ang = math.radians(f["ellipse_angle_deg"])  # clockwise from north
            # the ellipse in degrees: its axes projected on east and north
            w = 2 * math.hypot(a * math.sin(ang) / coslat, b * math.cos(ang)) / m_per_deg
            h = 2 * math.hypot(a * math.cos(ang), b * math.sin(ang) / coslat) / m_per_deg
            ax.add_patch(Ellipse((f["lon"], f["lat"]), w, h, fill=False, color="tab:orange",
                                 label=(f"95 % ellipses, {plan.forecast_hours:g} h forecast"
                                        if first else None)))
            first = False
    ax.set_aspect(1.0 / max(math.cos(math.radians(np.mean(lat) if lat else 0.0)), 0.1))
    return _dress(ax, "longitude [deg]", "latitude [deg]",
                  f"Plan ({plan.objective}): ETA {plan.eta / 3600:.1f} h, "
                  f"{plan.energy / 3.6e6:.2f} kWh, {plan.battery_left_wh:.0f} Wh left",
                  legend=True, fontsize="small")


def plot_sweep_lines(ax, x, y, ok, xlabel: str, ylabel: str):
    """A swept output against one parameter: the solved points joined, the points without
    a result marked on the axis (red crosses, their span shaded); returns ``ax``."""
    x, y, ok = np.asarray(x, float), np.asarray(y, float), np.asarray(ok, bool)
    ax.plot(x, np.where(ok, y, np.nan), "o-", ms=3, label="solved")
    if (~ok).any():
        y0 = np.nanmin(np.where(ok, y, np.nan)) if ok.any() else 0.0
        ax.plot(x[~ok], np.full((~ok).sum(), y0), "rx", label="no result (infeasible / failed)")
        for xi in x[~ok]:
            ax.axvspan(xi - 0.5 * _step(x), xi + 0.5 * _step(x), color="0.85", zorder=0)
    return _dress(ax, xlabel, ylabel, f"{ylabel.split(' [')[0]} against {xlabel}",
                  legend=bool((~ok).any()), fontsize="small")


def _step(x) -> float:
    d = np.diff(np.unique(x))
    return float(d.min()) if d.size else 1.0


def plot_sweep_map(ax, x, y, Z, ok, xlabel: str, ylabel: str, zlabel: str):
    """A swept output over two parameters (``Z[i, j]`` at ``x[i]``, ``y[j]``) as filled
    contours, the points without a result hatched grey; returns ``ax``."""
    X, Y = np.meshgrid(np.asarray(x, float), np.asarray(y, float), indexing="ij")
    Zm = np.ma.masked_where(~np.asarray(ok, bool), np.asarray(Z, float))
    if np.asarray(ok).sum() >= 4 and len(x) > 1 and len(y) > 1:
        cs = ax.contourf(X, Y, Zm, levels=12, cmap="viridis")
        ax.contour(X, Y, Zm, levels=cs.levels, colors="k", linewidths=0.3)
        ax.figure.colorbar(cs, ax=ax, label=zlabel)
    else:
        sc = ax.scatter(X[~Zm.mask] if Zm.mask.any() else X, Y[~Zm.mask] if Zm.mask.any()
                        else Y, c=Zm.compressed(), cmap="viridis")
        ax.figure.colorbar(sc, ax=ax, label=zlabel)
    bad = ~np.asarray(ok, bool)
    if bad.any():  # each point without a result: its grid cell hatched
        from matplotlib.patches import Rectangle

        dx, dy = _step(x), _step(y)
        for xi, yi in zip(X[bad], Y[bad], strict=True):
            ax.add_patch(Rectangle((xi - dx / 2, yi - dy / 2), dx, dy, facecolor="0.85",
                                   edgecolor="0.6", hatch="xx", lw=0))
        ax.plot(X[bad], Y[bad], "rx", ms=4, label="no result (infeasible / failed)")
        ax.set_xlim(np.min(x), np.max(x))
        ax.set_ylim(np.min(y), np.max(y))
    return _dress(ax, xlabel, ylabel, f"{zlabel.split(' [')[0]} over {xlabel} and {ylabel}",
                  legend=bool(bad.any()), fontsize="small")


def plot_sweep_scatter(ax, x, y, c, ok, xlabel: str, ylabel: str, clabel: str):
    """The points of a Latin hypercube coloured by an output, those without a result as red
    crosses; returns ``ax``."""
    x, y, c, ok = (np.asarray(v) for v in (x, y, c, ok))
    ok = ok.astype(bool)
    sc = ax.scatter(x[ok], y[ok], c=c[ok].astype(float), cmap="viridis", s=12)
    ax.figure.colorbar(sc, ax=ax, label=clabel)
    if (~ok).any():
        ax.plot(x[~ok], y[~ok], "rx", ms=4, label="no result (infeasible / failed)")
    return _dress(ax, xlabel, ylabel, clabel.split(" [")[0], legend=bool((~ok).any()),
                  fontsize="small")
def plot_design_pareto(ax, points):
    """Range [km] against mean horizontal speed [kn] of the range-optimal co-designs
    (``glider_ocp.design.study.ParetoPoint``), and of the starting vehicle's own cycles at
    the same target speeds where it flies them; returns ``ax``."""
    ok = [p for p in points if p.status == "ok"]
    ax.plot([p.speed_kn for p in ok], [p.range_km for p in ok], "o-", label="co-design")
    base = [p for p in points if np.isfinite(p.baseline_range_km)]
    if base:
        ax.plot([p.target_speed_kn for p in base], [p.baseline_range_km for p in base], "s--",
                label="starting vehicle, schedule optimised")
    bad = [p for p in points if p.status != "ok"]
    for k, p in enumerate(bad):  # every failed point marked at its target speed
        ax.axvline(p.target_speed_kn, color="tab:red", ls=":", lw=1,
                   label="failed point (target speed)" if k == 0 else None)
        ax.annotate(p.status, (p.target_speed_kn, 0.02), xycoords=("data", "axes fraction"),
                    rotation=90, color="tab:red", fontsize="x-small", ha="right")
    return _dress(ax, "mean horizontal speed [kn]", "range [km]",
                  "Speed against range: co-designed vehicles", legend=True, fontsize="small")


def plot_hindcast(ax, res, horizon: int = 1):
    """A hindcast on the local plane of the first fix (east, north [km]): the GPS fixes and
    the track between them, the surfacings predicted ``horizon`` dives ahead with their 95 %
    ellipses (2.45 x 1-sigma), and the two baselines' predictions; returns ``ax``."""
    import math

    from matplotlib.patches import Ellipse

    tr = res.tracks
    if not tr:
        return _dress(ax, "east [km]", "north [km]", "Hindcast: no dive")
    la0, lo0 = tr[0].lat0, tr[0].lon0
    coslat = math.cos(math.radians(la0))

    def xy(lat, lon):
        return (np.radians(np.asarray(lon) - lo0) * 6371.0 * coslat,
                np.radians(np.asarray(lat) - la0) * 6371.0)

    lat = [v for t in tr for v in (t.lat0, t.lat1)]
    lon = [v for t in tr for v in (t.lon0, t.lon1)]
    ax.plot(*xy(lat, lon), "k.-", lw=0.8, ms=5, label="GPS fixes (start, end of each dive)")
    rows = res.horizon(horizon)
    if rows:
        ax.plot(*xy([r["predicted_lat"] for r in rows], [r["predicted_lon"] for r in rows]),
                "o", color="tab:blue", mfc="none",
                label=f"predicted, {horizon} dive(s) ahead (persistence)")
        ax.plot(*xy([r["no_current_lat"] for r in rows], [r["no_current_lon"] for r in rows]),
                "x", color="tab:red", label="baseline: no current")
        ax.plot(*xy([r["previous_displacement_lat"] for r in rows],
                    [r["previous_displacement_lon"] for r in rows]), "+", color="tab:green",
                label="baseline: previous displacement")
    first = True
    for r in rows:
        x, y = xy(r["predicted_lat"], r["predicted_lon"])
        a, b = 2.45e-3 * r["ellipse_major_m"], 2.45e-3 * r["ellipse_minor_m"]
        ax.add_patch(Ellipse((float(x), float(y)), 2 * b, 2 * a,
                             angle=-r["ellipse_angle_deg"], fill=False, color="tab:blue",
                             lw=0.8, label="95 % ellipse" if first else None))
        first = False
        fx, fy = xy(r["fix_lat"], r["fix_lon"])
        ax.plot([float(x), float(fx)], [float(y), float(fy)], ":", color="tab:blue", lw=0.6)
    ax.set_aspect("equal", adjustable="datalim")
    s = res.summary(rows)
    med = "-" if s["median_error_m"] is None else f"{s['median_error_m'] / 1e3:.2f} km"
    cov = "-" if s["coverage_95"] is None else f"{s['coverage_95']:.0%}"
    return _dress(ax, "east of the first fix [km]", "north of the first fix [km]",
                  f"Hindcast {horizon} dive(s) ahead: {s['dives']} dives, median error {med}, "
                  f"95 % coverage {cov}", legend=True, fontsize="small")


def plot_pilot(ax, res):
    """A pilot call on a map (longitude, latitude [deg]): the dives' GPS fixes, the last
    fix, the waypoints left, and the forecast surfacings (the last dive's flight and current
    persisted) with their 95 % ellipses (2.45 x 1-sigma); returns ``ax``."""
    import math

    from matplotlib.patches import Ellipse

    s = res.state
    fx = [v for f in s["fixes"] for v in (f[1], f[3])]
    fy = [v for f in s["fixes"] for v in (f[0], f[2])]
    ax.plot(fx, fy, "k.-", lw=0.8, ms=4, label="GPS fixes of the dives read")
    lf = s["last_fix"]
    ax.plot([lf["lon"]], [lf["lat"]], "g^", ms=9, label="last fix")
    wp = s.get("waypoints", [])
    if wp:
        ax.plot([lf["lon"]] + [w[2] for w in wp], [lf["lat"]] + [w[1] for w in wp], "r--",
                lw=0.8)
        ax.plot([w[2] for w in wp], [w[1] for w in wp], "rs", label="waypoints left")
        for name, la, lo in wp:
            ax.annotate(name, (lo, la), textcoords="offset points", xytext=(4, 4),
                        fontsize="small")
    sf = res.surfacings
    ax.plot([f["lon"] for f in sf], [f["lat"] for f in sf], "o", color="tab:blue", mfc="none",
            label="forecast surfacings (last dive's flight and current)")
    for i, f in enumerate(sf):
        m_per_deg = 111_195.0
        coslat = math.cos(math.radians(f["lat"]))
        a, b = 2.45 * f["ellipse_major_m"], 2.45 * f["ellipse_minor_m"]
        ang = math.radians(f["ellipse_angle_deg"])
        w = 2 * math.hypot(a * math.sin(ang) / coslat, b * math.cos(ang)) / m_per_deg
        h = 2 * math.hypot(a * math.cos(ang), b * math.sin(ang) / coslat) / m_per_deg
        ax.add_patch(Ellipse((f["lon"], f["lat"]), w, h, fill=False, color="tab:blue",
                             lw=0.8, label="95 % ellipses" if i == 0 else None))
    ax.set_aspect(1.0 / max(math.cos(math.radians(lf["lat"])), 0.1))
    return _dress(ax, "longitude [deg]", "latitude [deg]",
                  f"Pilot: {len(sf)} surfacings forecast from the last fix", legend=True,
                  fontsize="small")
