"""Report section of the simulated sea trial."""

from __future__ import annotations

from ..plots import new_axes
from .context import ReportContext


def section_dynamics(ctx: ReportContext) -> str:
    """The simulated sea trial (on-board controller, 250 m, +-40 deg) beside the paper's."""
    from ...simulation import simulate
    from ..plots import plot_depth, plot_pitch, plot_speed

    m = ctx.model
    depth = min(250.0, 0.9 * m.values["depth_rating"])
    res = simulate(m, depth=depth, pitch_deg=min(40.0, m.vehicle.values["pitch_limit_deg"]))
    s = res.summary()
    ctx.results["dynamics"] = s
    fig, axes = new_axes(3, 1, size=(8, 2.4))
    plot_depth(axes[0], res)
    plot_pitch(axes[1], res)
    plot_speed(axes[2], res)
    img = ctx.figure("sea_trial_simulated.png", fig)
    w_mean = 2 * 255.0 / 1900.0
    rows = [
        ("cycle time [s]", "about 1900", f"{s['cycle_time_s']:.0f}"),
        ("deepest point [m]", "about 260", f"{s['max_depth_m']:.0f}"),
        ("peak speed [kn]", "2.11 (eq. 15)", f"{s['peak_speed_kn']:.2f} true, "
                                             f"{s['eq15_peak_speed_kn']:.2f} by eq. (15)"),
        ("mean speed dive / climb [kn]", "about 1.8 / 1.5",
         f"{s['mean_speed_kn_dive']:.2f} / {s['mean_speed_kn_climb']:.2f}"),
        ("pump energy [J]", "not given", f"{s['energy_j']:.0f}"),
        ("eq. (15) bias [%]", "not given", f"{s['eq15_bias_pct']:+.1f}"),
    ]
    if not ctx.paper:  # the paper's sea trial is the KIOST glider's, not this vehicle's
        table = "\n".join(f"| {a} | {o} |" for a, _, o in rows)
        return ("## Dynamics: a dive-climb cycle simulated\n\n"
                f"The on-board controller (pump to dive, inflect at {depth:.0f} m, pump back, "
                f"hold the pitch with the moving mass) flies the 3-DOF model of "
                f"{m.vehicle.name} with its actuator limits.\n\n![cycle]({img})\n\n"
                f"| quantity | simulated |\n|---|---|\n{table}\n")
    table = "\n".join(f"| {a} | {p} | {o} |" for a, p, o in rows)
    return ("## Dynamics: the sea trial simulated\n\n"
            f"The on-board controller (pump to dive, inflect at {depth:.0f} m, pump back, hold "
            "+-40 deg with the moving mass) flies the 3-DOF model with the vehicle's actuator "
            f"limits.\n\n![sea trial]({img})\n\n| quantity | paper | simulated |\n|---|---|---|"
            f"\n{table}\n\nConsistency (REFERENCES sec. 1): 2 x 255 m in 1900 s is a mean "
            f"abs(w) of {w_mean:.2f} m/s, i.e. 0.8-1.0 kn through the water at 30-40 deg; the "
            "simulated engine needs about "
            f"{m.values['ballast_capacity'] / m.values['pump_flow']:.0f} s to swing the bladder "
            "at the surface flow, and its flow falls with depth, so the climb's pitch lags as "
            "in the paper. 2.11 kn is a peak of the depth-rate estimator, not a cycle mean.\n")


