"""Speed through the water reconstructed from a flight record: three estimates.

Sign conventions as in :mod:`glider_ocp.calibration` (pitch theta nose up, the depth rate w
positive down, the net buoyancy F positive up).

Speed estimates
---------------
``eq15`` (the paper's eq. 15): U = -w / sin(theta), and U = 0 where |theta| < 10 deg.

``steady``: per sample, (V, alpha) of the steady balance of the flight model
(:meth:`glider_ocp.calibration.fit.FlightModel.solve_steady`, any family).

``dynamic``: the earth-frame velocity (u forward, w_up) obeys M(theta) dv/dt = f with
M = m I + R diag(m_f1, m_f3) R^T (added masses ``added_mass_x``/``added_mass_z`` along and
normal to the body), f = -D e_V + L n_V + (0, F); integrated by RK4
(:func:`glider_ocp.integrators.rk4_step`, accumulated over the record) over the measured
pitch and buoyancy (zero-order hold), alpha limited smoothly to +-``aoa_limit`` (stall).

Masks: a bad row is NaN in every estimate; ``eq15`` is 0 below 10 deg of pitch; ``steady``
is NaN where the steady balance has no glide (the buoyancy pushes against the pitch, or no
convergence). ``dynamic`` is NaN where the glider is at the surface and not flying: shallower
than :data:`SURFACE_DEPTH` with no steady glide. There the surface holds the floating glider
(light, nose down, the depth rate zero), which the integration knows nothing of: it read
0.13 m/s of rising at the surface of the comet record. The integration itself runs on
through those samples, so that the flying samples keep their values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import SimpleNamespace

import casadi as ca
import numpy as np

from ..errors import InputError
from ..integrators import rk4_step, run, simulator
from ..model import GliderModel
from ..units import deg_to_rad, rad_to_deg
from .fit import FlightModel, check_engine_units, temperature_change
from .records import FlightRecord

#: The speed estimates, in the order of the module notes.
METHODS = ("eq15", "steady", "dynamic")
#: eq. (15) small-pitch rule [rad].
EQ15_MIN_PITCH = deg_to_rad(10.0)
#: The dynamic estimate is masked shallower than this [m] where no steady glide exists (the
#: comet record floats at 0-1 m between dives and flies from about 1 m).
SURFACE_DEPTH = 1.0


def eq15_speed(w, theta, min_pitch: float = EQ15_MIN_PITCH) -> np.ndarray:
    """Speed from the depth rate, the paper's eq. (15): U = -w / sin(theta) [m/s].

    w [m/s] positive down, theta [rad] nose up; U = 0 where |theta| < ``min_pitch`` (10 deg).
    """
    w, theta = np.asarray(w, float), np.asarray(theta, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        U = -w / np.sin(theta)
    return np.where(np.abs(theta) < min_pitch, 0.0, U)


def _nanmean(a) -> float | None:
    a = np.asarray(a, float)
    return float(np.nanmean(a)) if np.isfinite(a).any() else None


@dataclass
class SpeedResult:
    """Speed estimates [m/s] per sample; ``measured`` when the record has one."""

    time: np.ndarray
    eq15: np.ndarray
    steady: np.ndarray
    dynamic: np.ndarray
    aoa_steady: np.ndarray
    measured: np.ndarray | None
    method: str = "steady"

    @property
    def message(self) -> str:
        """Why the chosen estimate cannot be relied on ("" when it can)."""
        est = {"eq15": self.eq15, "steady": self.steady, "dynamic": self.dynamic}[self.method]
        good = np.isfinite(est) & (est > 0)
        if not good.any():
            return (f"no sample has a {self.method} speed estimate (is the glider pitched "
                    "beyond 10 deg anywhere, and the record the vehicle's?)")
        top = float(np.nanmax(est))
        if top > MAX_PLAUSIBLE_SPEED:
            return (f"the {self.method} estimate reaches {top:.3g} m/s, beyond any glider's "
                    f"{MAX_PLAUSIBLE_SPEED:g} m/s: it diverged (check the vehicle and the "
                    "record's units)")
        return ""

    @property
    def status(self) -> str:
        """``"ok"``, or ``"undetermined"`` (see :attr:`message`)."""
        return "undetermined" if self.message else "ok"

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def to_dict(self) -> dict[str, object]:
        """Summary: RMS differences between the estimates and against the measured speed."""
        est = {"eq15": self.eq15, "steady": self.steady, "dynamic": self.dynamic}

        def rms(a, b):
            ok = np.isfinite(a) & np.isfinite(b)
            return float(np.sqrt(np.mean((a[ok] - b[ok]) ** 2))) if ok.any() else None

        out: dict[str, object] = {"status": self.status, "method": self.method,
                                  "n_samples": int(self.time.size),
                                  "mean_speed_mps": _nanmean(est[self.method])}
        out["rms_difference_mps"] = {f"{a}-{b}": rms(est[a], est[b])
                                     for a, b in (("steady", "eq15"), ("dynamic", "steady"),
                                                  ("dynamic", "eq15"))}
        if self.measured is not None:
            out["rms_vs_measured_mps"] = {k: rms(v, self.measured) for k, v in est.items()}
        return out

    def columns(self) -> dict[str, np.ndarray]:
        """The CSV columns (speed.csv): time_s, each estimate, their differences and the
        measured speed [m/s], the steady angle of attack [deg]."""
        cols = {"time_s": self.time, "speed_eq15_mps": self.eq15,
                "speed_steady_mps": self.steady, "speed_dynamic_mps": self.dynamic,
                "aoa_steady_deg": np.array([rad_to_deg(a) for a in self.aoa_steady]),
                "steady_minus_eq15_mps": self.steady - self.eq15,
                "dynamic_minus_steady_mps": self.dynamic - self.steady}
        if self.measured is not None:
            cols["speed_measured_mps"] = self.measured
        return cols


#: A speed estimate beyond this [m/s] is not a glider's (they fly below 1.5 m/s).
MAX_PLAUSIBLE_SPEED = 5.0


def dynamic_speed(fm: FlightModel, time_s, theta, F, rho, v0=(0.0, 0.0), substeps: int = 2
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Earth-frame velocity (u, w_up) [m/s] at the samples, by RK4 over the record.

    ``time_s`` [s], ``theta`` [rad], the net buoyancy ``F`` [N] and ``rho`` [kg/m^3] per
    sample, held from each sample to the next (steps of at most 10 s); ``v0`` the velocity
    at the first sample; ``substeps`` RK4 steps per sample interval (module notes). The
    step h of each interval is a control, entering as a time scale (RK4 over unit time of
    h f is RK4 over h of f), so that one :func:`~glider_ocp.integrators.rk4_step` serves
    every interval; the parameters are m, m_f1, m_f3 [kg] and the stall angle [rad].
    """
    p = fm.namespace()
    x, u, c = ca.SX.sym("v", 2), ca.SX.sym("u", 4), ca.SX.sym("c", 4)
    th, Fs, rh, h = u[0], u[1], u[2], u[3]
    m, mf1, mf3, alim = c[0], c[1], c[2], c[3]
    consts = [float(fm.values["mass"]), float(fm.values["added_mass_x"]),
              float(fm.values["added_mass_z"]),
              float(fm.values.get("aoa_limit", deg_to_rad(12.0)))]

    def rhs(x):
        u, wu = x[0], x[1]
        V = ca.sqrt(u**2 + wu**2 + 1e-8)
        xi = ca.atan2(wu, u)
        alpha = alim * ca.tanh((th - xi) / alim)
        pp = SimpleNamespace(**vars(p))
        pp.rho = rh
        L, D = fm.hydro.lift_drag(pp, V, alpha)
        ev = ca.vertcat(ca.cos(xi), ca.sin(xi))
        nv = ca.vertcat(-ca.sin(xi), ca.cos(xi))
        f = -D * ev + L * nv + ca.vertcat(0, Fs)
        bx = ca.vertcat(ca.cos(th), ca.sin(th))
        bz = ca.vertcat(ca.sin(th), -ca.cos(th))
        M = m * ca.SX.eye(2) + mf1 * (bx @ bx.T) + mf3 * (bz @ bz.T)
        return ca.solve(M, f)

    scaled = ca.Function("dyn_rhs", [x, u, c], [h * rhs(x)])
    step = rk4_step(scaled, 1.0, substeps)
    n = time_s.size
    dts = np.diff(time_s, append=time_s[-1])
    dts = np.clip(dts, 0.0, 10.0)
    traj = run(simulator(step, n), np.asarray(v0, float), np.vstack([theta, F, rho, dts]),
               np.array(consts))
    return traj[0, :-1], traj[1, :-1]


def reconstruct_speed(rec: FlightRecord, model: GliderModel, family: str | None = None,
                      method: str = "steady", values: Mapping[str, float] | None = None,
                      surface_depth: float = SURFACE_DEPTH) -> SpeedResult:
    """All three speed estimates over a record (bad rows NaN; the masks of the module
    notes, ``surface_depth`` [m] that of the dynamic estimate).

    The steady and dynamic estimates use the vehicle's coefficients (or ``values``).
    """
    if method not in METHODS:
        raise InputError(f"method {method}: must be one of {', '.join(METHODS)}", field="method")
    n = len(rec)
    v = rec.valid
    w = rec.depth_rate
    U15 = np.where(v, eq15_speed(w, rec.pitch), np.nan)
    meas = rec.speed if rec.has_speed else None
    if not rec.has_engine:  # no buoyancy engine volume: the pitch-only estimate alone
        if method != "eq15":
            raise InputError(f"method {method}: {rec.source} has no buoyancy-engine volume, "
                             "so only eq15 can be reconstructed; give --method eq15",
                             field="method")
        nan = np.full(n, np.nan)
        return SpeedResult(rec.time, U15, nan, nan.copy(), nan.copy(), meas, method)
    if method != "eq15":  # the steady and dynamic estimates read the buoyancy change
        check_engine_units(rec, model)
    fm = FlightModel(model, family, values)
    Vs, As = np.full(n, np.nan), np.full(n, np.nan)
    Vv, Av, _, F = fm.solve_steady(rec.pitch[v], rec.density[v], rec.pressure[v],
                                   rec.buoyancy_change[v],
                                   dT=temperature_change(rec, fm)[v])
    Vs[v], As[v] = Vv, Av
    t = rec.time[v]
    i0 = np.flatnonzero(np.isfinite(Vv))
    v0 = (0.0, 0.0)
    if i0.size and i0[0] == 0:
        xi = rec.pitch[v][0] - Av[0]
        v0 = (Vv[0] * math.cos(xi), Vv[0] * math.sin(xi))
    u, wu = dynamic_speed(fm, t, rec.pitch[v], F, rec.density[v], v0)
    Vd = np.full(n, np.nan)
    Vd[v] = np.hypot(u, wu)
    # at the surface and not flying: the surface holds the glider, the integration does not
    # know it (module notes)
    Vd[(rec.depth < surface_depth) & ~np.isfinite(Vs)] = np.nan
    return SpeedResult(rec.time, U15, Vs, Vd, As, meas, method)
