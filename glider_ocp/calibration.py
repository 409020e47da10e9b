"""Speed reconstruction from flight records and calibration of the flight model.

Sign conventions (SI, radians): pitch theta nose up positive; glide-path angle xi positive
up; angle of attack alpha = theta - xi (positive on a dive, negative on a climb, so
|theta| = |xi| - |alpha| both ways); the depth rate w is positive **downwards**; the net
buoyancy force is positive **up**::

    F = g (rho (V_g (1 - eps P) + dV) - m),   V_g = m_ref / rho_ref + volume_offset

with rho the in-situ density, P the gauge pressure [Pa], eps the hull compressibility
(``hull_compressibility`` [1/Pa]), dV the pumped volume [m^3], m the mass (``mass`` [kg]) and
m_ref, rho_ref the vehicle file's mass and density (so fitting ``mass`` with
``volume_offset`` fixed is gliderflight's m_g fit at fixed V_g; the two are almost
collinear, see the correlation matrix).

Speed estimates
---------------
``eq15`` (the paper's eq. 15): U = -w / sin(theta), and U = 0 where |theta| < 10 deg.

``steady``: per sample, (V, alpha) solve the steady balance along and across the path with
the lift and drag laws of :class:`glider_ocp.hydro.HydroModel` (any family)::

    D(V, alpha) - F sin(theta - alpha) = 0
    L(V, alpha) + F cos(theta - alpha) = 0,          w = -V sin(theta - alpha)

(the same balance as :func:`glider_ocp.steady.steady_residual` with m0 = -F/g). All samples
are solved at once by a vectorised Newton iteration on CasADi functions (exact Jacobians).

``dynamic``: the earth-frame velocity (u forward, w_up) obeys M(theta) dv/dt = f with
M = m I + R diag(m_f1, m_f3) R^T (added masses ``added_mass_x``/``added_mass_z`` along and
normal to the body), f = -D e_V + L n_V + (0, F); integrated by RK4 over the measured pitch
and buoyancy (zero-order hold), alpha limited smoothly to +-``aoa_limit`` (stall).

Calibration
-----------
Nonlinear least squares by IPOPT with exact CasADi derivatives in the full space: unknowns
are the scaled fit parameters and every used sample's (V, alpha); the steady balance is an
equality constraint per sample, the objective
sum (w - w_meas)^2 + weight_speed * sum (V - U_meas)^2 (U_meas where measured and asked).
Standard errors: s^2 (J^T J)^-1 with J the reduced Jacobian of the residuals with respect
to the parameters (implicit-function theorem through each sample's 2x2 balance) and s^2 the
residual variance; correlations from the same matrix.

Exclusion rules (``used`` flag); a sample is used when all hold:

1. ``bad_row``: the row is good (:mod:`glider_ocp.flightdata`) and its depth rate finite;
2. ``surface``: depth >= ``min_depth`` (5 m) -- surface intervals and the near-surface
   turn;
3. ``low_pitch``: |theta| >= ``min_pitch`` (15 deg) -- eq. 15 and the steady model are
   ill-conditioned at small pitch;
4. ``inflection``: not within ``inflection_s`` (30 s) of the buoyancy engine moving
   (|d dV/dt| > 0.5 cc/s) -- pump/valve transients and the dive-climb turns;
5. ``stall``: pitch and buoyancy agree in sign (dive: theta < 0 and dV < 0) and
   |dV| >= 20 % of the record's largest |dV| -- otherwise there is no steady glide.
"""

from __future__ import annotations

import argparse
import csv
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np

from .errors import InfeasibleError, InputError
from .flightdata import FlightRecord, load_flight_record
from .hydro import HydroModel, family_from_quadratic, wing_lift_slope
from .model import GliderModel
from .units import cc_to_m3, deg_to_rad, m3_to_cc, rad_to_deg
from .variables import Var, VarSet
from .vehicle import FAMILIES, load_vehicle

#: Per-sample unknowns of the steady balance.
SAMPLE_VARS = VarSet([
    Var("V", "m/s", 0.0, 5.0, 0.3, "speed through the water"),
    Var("alpha", "rad", -0.5, 0.5, 0.05, "angle of attack"),
])
#: Public names of the fittable parameters, with unit and nominal scale.
FIT_VARS = VarSet([
    Var("K_D0", "kg/m", 0.0, np.inf, 1.0, "quadratic parasitic drag"),
    Var("K_D", "kg/m/rad^2", 0.0, np.inf, 10.0, "quadratic induced drag"),
    Var("K_L", "kg/m/rad", 0.0, np.inf, 100.0, "quadratic lift slope"),
    Var("Cd0", "-", 0.0, np.inf, 0.1, "Merckelbach parasitic drag coefficient"),
    Var("Cd1_hull", "1/rad^2", 0.0, np.inf, 10.0, "Merckelbach hull induced drag"),
    Var("ah", "1/rad", 0.0, np.inf, 3.0, "Merckelbach hull lift slope"),
    Var("a", "1/rad", 0.0, np.inf, 0.2, "Seaglider lift coefficient"),
    Var("b", "Pa^(1/4)", 0.0, np.inf, 0.01, "Seaglider drag coefficient"),
    Var("c", "1/rad^2", 0.0, np.inf, 0.03, "Seaglider induced drag"),
    Var("volume_offset", "m^3", -0.01, 0.01, 1e-4, "buoyancy trim offset of the volume"),
    Var("hull_compressibility", "1/Pa", 0.0, 1e-8, 5e-10, "hull compressibility eps"),
    Var("mass", "kg", 0.0, np.inf, 50.0, "mass in air"),
])
FAMILY_PARAMS = {"quadratic": ("K_D0", "K_D", "K_L"), "merckelbach": ("Cd0", "Cd1_hull", "ah"),
                 "seaglider": ("a", "b", "c")}
COMMON_PARAMS = ("volume_offset", "hull_compressibility", "mass")
#: Default fit: the parasitic drag and the buoyancy trim, the pair the depth rate identifies
#: (the lift slope needs a measured speed: add it with --fit).
DEFAULT_FIT = {"quadratic": ("K_D0", "volume_offset"),
               "merckelbach": ("Cd0", "volume_offset"),
               "seaglider": ("b", "volume_offset")}
EXCLUSION_RULES = ("bad_row", "surface", "low_pitch", "inflection", "stall")
METHODS = ("eq15", "steady", "dynamic")
#: eq. (15) small-pitch rule [rad].
EQ15_MIN_PITCH = deg_to_rad(10.0)


# -- model set-up ------------------------------------------------------------------------------
def model_parameters(model: GliderModel, family: str | None = None) -> tuple[str, dict[str, float]]:
    """The family and the SI parameter values used by the flight model.

    When ``family`` differs from the vehicle's, its coefficients are converted from the
    vehicle's quadratic equivalents at the design speed
    (:func:`glider_ocp.hydro.family_from_quadratic`); missing geometric constants come from
    the wing (S = wing area, AR = span^2/S, e = 0.8) and the hull (l_ref = length).
    """
    vals = dict(model.values)
    vals.setdefault("volume_offset", 0.0)
    fam = family or model.vehicle.family
    if fam not in FAMILIES:
        raise InputError(f"--family {fam}: must be one of {', '.join(FAMILIES)}")
    if fam != model.vehicle.family:
        K = model.quadratic_coefficients()
        area = vals.get("reference_area", vals["wing_area"] or 0.1)
        fixed = {"reference_area": area,
                 "aspect_ratio": vals.get("aspect_ratio", (vals["wing_span"] ** 2 / area)
                                          if vals["wing_area"] > 0 else 7.0),
                 "wing_sweep": vals["wing_sweep"], "oswald_e": vals.get("oswald_e", 0.8),
                 "length_ref": vals.get("length_ref", vals["length"])}
        vals.update({k: v for k, v in fixed.items() if k not in vals})
        conv = family_from_quadratic(fam, K, model.design_speed, vals["rho"], fixed)
        vals.update({k: float(v) for k, v in conv.items()})
        vals.setdefault("K_L0", 0.0)
    return fam, vals


def parse_fit_names(text: str | Sequence[str] | None, family: str) -> list[str]:
    """Fit parameter names (comma text or list), checked against the family.

    Raises
    ------
    InputError
        Unknown name or one the family does not use.
    """
    if text is None or text == "":
        return list(DEFAULT_FIT[family])
    names = [s.strip() for s in text.split(",")] if isinstance(text, str) else list(text)
    names = [n for n in names if n]
    allowed = list(FAMILY_PARAMS[family]) + list(COMMON_PARAMS)
    for n in names:
        if n not in allowed:
            raise InputError(f"--fit {n}: not a fittable parameter of the {family} family; "
                             f"allowed: {', '.join(allowed)} (volume_offset in m^3, "
                             "hull_compressibility in 1/Pa, mass in kg)")
    if len(set(names)) != len(names):
        raise InputError(f"--fit {','.join(names)}: a name is repeated")
    if not names:
        raise InputError("--fit: give at least one parameter")
    return names


class FlightModel:
    """Vectorised steady and dynamic flight of one vehicle over a flight record.

    Parameters
    ----------
    model : GliderModel
        The vehicle.
    family : str, optional
        Hydrodynamic family (default the vehicle's).
    values : mapping, optional
        SI parameter values overriding the vehicle's (e.g. a fit's result).
    """

    def __init__(self, model: GliderModel, family: str | None = None,
                 values: Mapping[str, float] | None = None):
        self.model = model
        self.family, self.values = model_parameters(model, family)
        if values:
            self.values.update({k: float(v) for k, v in values.items()})
        self.hydro = HydroModel(self.family)
        self.m_ref = float(model.values["mass"])
        self.rho_ref = float(model.values["rho"])

    # -- physics ---------------------------------------------------------------------------
    def namespace(self, overrides: Mapping[str, object] | None = None) -> SimpleNamespace:
        """Parameter namespace (floats, with symbolic overrides)."""
        p = SimpleNamespace(**self.values)
        for k, v in (overrides or {}).items():
            setattr(p, k, v)
        return p

    def net_buoyancy(self, p: SimpleNamespace, rho, P, dV):
        """F = g (rho (V_g (1 - eps P) + dV) - m) [N], positive up."""
        Vg = self.m_ref / self.rho_ref + p.volume_offset
        return p.g * (rho * (Vg * (1 - p.hull_compressibility * P) + dV) - p.mass)

    def balance(self, p: SimpleNamespace, V, alpha, theta, rho, P, dV):
        """Steady residuals (r1, r2) [N] scaled by 1/g, depth rate w [m/s] and F [N]."""
        p = SimpleNamespace(**vars(p))
        p.rho = rho
        F = self.net_buoyancy(p, rho, P, dV)
        L, D = self.hydro.lift_drag(p, V, alpha)
        xi = theta - alpha
        r1 = (D - F * ca.sin(xi)) / p.g
        r2 = (L + F * ca.cos(xi)) / p.g
        return r1, r2, -V * ca.sin(xi), F

    def vector_function(self, names: Sequence[str], n: int) -> ca.Function:
        """CasADi function over n samples at once (elementwise MX vector physics).

        Inputs V, alpha, theta, rho, P, dV (n each) and the named parameters; outputs
        r1, r2, the per-sample derivatives dr1/dV, dr1/dalpha, dr2/dV, dr2/dalpha, w,
        dw/dV, dw/dalpha (n each, exact forward derivatives of elementwise expressions,
        i.e. the diagonals of the Jacobians) and d(r1, r2, w)/dp (n x k each).
        """
        key = (tuple(names), n)
        cache = self.__dict__.setdefault("_vf_cache", {})
        if key in cache:
            return cache[key]
        V, a, th, rho, P, dV = (ca.MX.sym(s_, n) for s_ in ("V", "alpha", "theta", "rho",
                                                          "P", "dV"))
        ps = ca.MX.sym("p", len(names))
        p = self.namespace({k: ps[i] for i, k in enumerate(names)})
        r1, r2, w, F = self.balance(p, V, a, th, rho, P, dV)
        one = ca.DM.ones(n)
        outs = [r1, r2]
        for e in (r1, r2):
            outs += [ca.jtimes(e, V, one), ca.jtimes(e, a, one)]
        outs += [w, ca.jtimes(w, V, one), ca.jtimes(w, a, one), F]
        for e in (r1, r2, w):
            outs.append(ca.jacobian(e, ps) if names else ca.MX(n, 0))
        f = ca.Function("flight_vec", [V, a, th, rho, P, dV, ps], outs)
        cache[key] = f
        return f

    # -- steady solve ----------------------------------------------------------------------
    def initial_guess(self, theta, F, rho):
        """(V, alpha) from the quadratic equivalents with the small-angle lift/drag ratio."""
        p = self.namespace()
        Vd = max(self.model.design_speed, 0.1)
        a0 = ca.SX.sym("a")
        pp = SimpleNamespace(**vars(p))
        L, D = self.hydro.lift_drag(pp, Vd, a0)
        fK = ca.Function("K", [a0], [L / Vd**2, D / Vd**2, ca.jacobian(L, a0) / Vd**2])
        _kl0, kd0, kl = (float(v) for v in fK(0.0))
        K = {"K_L": max(kl, 1e-6), "K_D0": max(kd0, 1e-6)}
        t = np.tan(theta)
        t = np.where(np.abs(t) < 0.05, np.copysign(0.05, t), t)
        alpha = np.clip(-K["K_D0"] / (K["K_L"] * t), -0.2, 0.2)
        xi = theta - alpha
        V = np.sqrt(np.maximum(np.abs(F * np.sin(xi)), 1e-6) / K["K_D0"])
        return np.clip(V, 0.02, 3.0), alpha

    def solve_steady(self, theta, rho, P, dV, names: Sequence[str] = (), pvals=(),
                     z0=None, iters: int = 30):
        """Steady (V, alpha, w, F) per sample by a vectorised damped Newton iteration.

        Samples with no steady glide (F and theta of opposite sign, or no convergence) are NaN.
        """
        names = list(names)
        n = theta.size
        f = self.vector_function(names, n)
        self.newton_iterations = 0
        pv = np.asarray(pvals, float).ravel()
        p_num = self.namespace(dict(zip(names, pv, strict=True)))
        F = np.asarray(self.net_buoyancy(p_num, rho, P, dV), float).ravel()
        if z0 is None:
            V, a = self.initial_guess(theta, F, rho)
        else:
            V, a = np.array(z0[0], float), np.array(z0[1], float)
        feasible = np.sign(F) == np.sign(theta)
        n_conv, stalled = -1, 0
        for _ in range(iters):
            out = [np.array(o).ravel() for o in f(V, a, theta, rho, P, dV, pv)[:6]]
            r1, r2, j11, j12, j21, j22 = out
            det = j11 * j22 - j12 * j21
            det = np.where(np.abs(det) < 1e-300, 1e-300, det)
            dVs = -(j22 * r1 - j12 * r2) / det
            das = -(-j21 * r1 + j11 * r2) / det
            step = np.minimum(1.0, 0.1 / np.maximum(np.abs(das), 1e-12))
            step = np.minimum(step, np.maximum(0.5 * V, 0.01) / np.maximum(np.abs(dVs), 1e-12))
            V = np.clip(V + step * dVs, 1e-4, 5.0)
            a = np.clip(a + step * das, -0.5, 0.5)
            self.newton_iterations += 1
            conv = np.maximum(np.abs(r1), np.abs(r2)) < 1e-11
            if not feasible.any() or conv[feasible].all():
                break
            # the samples that have no steady glide never converge: stop when the set of
            # converged samples has not grown for three iterations
            c = int(conv.sum())
            stalled = stalled + 1 if c == n_conv else 0
            n_conv = c
            if stalled >= 3:
                break
        out = f(V, a, theta, rho, P, dV, pv)
        r = np.maximum(np.abs(np.array(out[0]).ravel()), np.abs(np.array(out[1]).ravel()))
        w = np.array(out[6]).ravel()
        ok = (r < 1e-8) & feasible & (V > 1e-3)
        nan = np.full(n, np.nan)
        return (np.where(ok, V, nan), np.where(ok, a, nan), np.where(ok, w, nan), F)

    # -- dynamic ---------------------------------------------------------------------------
    def dynamic_speed(self, time_s, theta, F, rho, v0=(0.0, 0.0), substeps: int = 2):
        """Earth-frame velocity (u, w_up) [m/s] by RK4 over the record (see module notes)."""
        p = self.namespace()
        s = ca.SX.sym("s", 2)
        th, Fs, rh, h = ca.SX.sym("th"), ca.SX.sym("F"), ca.SX.sym("rho"), ca.SX.sym("h")
        alim = float(self.values.get("aoa_limit", deg_to_rad(12.0)))
        m = float(self.values["mass"])
        mf1, mf3 = float(self.values["added_mass_x"]), float(self.values["added_mass_z"])

        def rhs(x):
            u, wu = x[0], x[1]
            V = ca.sqrt(u**2 + wu**2 + 1e-8)
            xi = ca.atan2(wu, u)
            alpha = alim * ca.tanh((th - xi) / alim)
            pp = SimpleNamespace(**vars(p))
            pp.rho = rh
            L, D = self.hydro.lift_drag(pp, V, alpha)
            ev = ca.vertcat(ca.cos(xi), ca.sin(xi))
            nv = ca.vertcat(-ca.sin(xi), ca.cos(xi))
            f = -D * ev + L * nv + ca.vertcat(0, Fs)
            bx = ca.vertcat(ca.cos(th), ca.sin(th))
            bz = ca.vertcat(ca.sin(th), -ca.cos(th))
            M = m * ca.SX.eye(2) + mf1 * (bx @ bx.T) + mf3 * (bz @ bz.T)
            return ca.solve(M, f)

        x = s
        dt = h / substeps
        for _ in range(substeps):
            k1 = rhs(x)
            k2 = rhs(x + dt / 2 * k1)
            k3 = rhs(x + dt / 2 * k2)
            k4 = rhs(x + dt * k3)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        step = ca.Function("step", [s, ca.vertcat(th, Fs, rh, h)], [x])
        n = time_s.size
        dts = np.diff(time_s, append=time_s[-1])
        dts = np.clip(dts, 0.0, 10.0)
        acc = step.mapaccum("dyn", n)
        traj = np.array(acc(np.asarray(v0, float), np.vstack([theta, F, rho, dts])))
        u = np.concatenate([[v0[0]], traj[0, :-1]])
        wu = np.concatenate([[v0[1]], traj[1, :-1]])
        return u, wu


# -- exclusion rules ---------------------------------------------------------------------------
@dataclass
class UsageRules:
    """Thresholds of the exclusion rules (see the module notes)."""

    min_depth: float = 5.0
    min_pitch: float = deg_to_rad(15.0)
    inflection_s: float = 30.0
    pump_rate: float = cc_to_m3(0.5)
    min_buoyancy_fraction: float = 0.2


def usage_mask(rec: FlightRecord, rules: UsageRules | None = None
               ) -> tuple[np.ndarray, dict[str, int]]:
    """Samples to use and the count excluded by each rule (first rule that applies)."""
    rules = rules or UsageRules()
    w = rec.depth_rate
    n = len(rec)
    tests = {}
    tests["bad_row"] = ~rec.valid | ~np.isfinite(w)
    tests["surface"] = ~(rec.depth >= rules.min_depth)
    tests["low_pitch"] = ~(np.abs(rec.pitch) >= rules.min_pitch)
    idx = np.flatnonzero(rec.valid)
    moving = np.zeros(n, bool)
    if idx.size > 2:
        rate = np.abs(np.gradient(rec.buoyancy_change[idx], rec.time[idx]))
        tm = rec.time[idx][rate > rules.pump_rate]
        if tm.size:
            # distance in time from each sample to the nearest moving-engine sample
            pos = np.searchsorted(tm, rec.time)
            left = np.abs(rec.time - tm[np.clip(pos - 1, 0, tm.size - 1)])
            right = np.abs(tm[np.clip(pos, 0, tm.size - 1)] - rec.time)
            moving = np.minimum(left, right) <= rules.inflection_s
    tests["inflection"] = moving
    dvmax = np.nanmax(np.abs(rec.buoyancy_change[rec.valid])) if rec.n_valid else 0.0
    tests["stall"] = ~((np.sign(rec.pitch) == np.sign(rec.buoyancy_change))
                       & (np.abs(rec.buoyancy_change) >= rules.min_buoyancy_fraction * dvmax))
    used = np.ones(n, bool)
    counts = {}
    for k in EXCLUSION_RULES:
        hit = used & tests[k]
        counts[k] = int(hit.sum())
        used &= ~hit
    return used, counts


# -- speed reconstruction -----------------------------------------------------------------------
def eq15_speed(w, theta, min_pitch: float = EQ15_MIN_PITCH) -> np.ndarray:
    """Speed from the depth rate, the paper's eq. (15): U = -w / sin(theta) [m/s].

    w [m/s] positive down, theta [rad] nose up; U = 0 where |theta| < ``min_pitch`` (10 deg).
    """
    w, theta = np.asarray(w, float), np.asarray(theta, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        U = -w / np.sin(theta)
    return np.where(np.abs(theta) < min_pitch, 0.0, U)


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

    def to_dict(self) -> dict[str, object]:
        """Summary: RMS differences between the estimates and against the measured speed."""
        est = {"eq15": self.eq15, "steady": self.steady, "dynamic": self.dynamic}

        def rms(a, b):
            ok = np.isfinite(a) & np.isfinite(b)
            return float(np.sqrt(np.mean((a[ok] - b[ok]) ** 2))) if ok.any() else None

        out: dict[str, object] = {"status": "ok", "method": self.method,
                                  "n_samples": int(self.time.size),
                                  "mean_speed_mps": _nanmean(est[self.method])}
        out["rms_difference_mps"] = {f"{a}-{b}": rms(est[a], est[b])
                                     for a, b in (("steady", "eq15"), ("dynamic", "steady"),
                                                  ("dynamic", "eq15"))}
        if self.measured is not None:
            out["rms_vs_measured_mps"] = {k: rms(v, self.measured) for k, v in est.items()}
        return out

    def to_csv(self, path: str | Path) -> None:
        """time_s, each estimate, their differences and the measured speed [m/s]."""
        cols = {"time_s": self.time, "speed_eq15_mps": self.eq15,
                "speed_steady_mps": self.steady, "speed_dynamic_mps": self.dynamic,
                "aoa_steady_deg": np.array([rad_to_deg(a) for a in self.aoa_steady]),
                "steady_minus_eq15_mps": self.steady - self.eq15,
                "dynamic_minus_steady_mps": self.dynamic - self.steady}
        if self.measured is not None:
            cols["speed_measured_mps"] = self.measured
        _write_csv(path, cols)


def reconstruct_speed(rec: FlightRecord, model: GliderModel, family: str | None = None,
                      method: str = "steady", values: Mapping[str, float] | None = None
                      ) -> SpeedResult:
    """All three speed estimates over a record (bad rows NaN).

    The steady and dynamic estimates use the vehicle's coefficients (or ``values``).
    """
    if method not in METHODS:
        raise InputError(f"--method {method}: must be one of {', '.join(METHODS)}")
    fm = FlightModel(model, family, values)
    n = len(rec)
    v = rec.valid
    w = rec.depth_rate
    U15 = np.where(v, eq15_speed(w, rec.pitch), np.nan)
    Vs, As = np.full(n, np.nan), np.full(n, np.nan)
    Vv, Av, _, F = fm.solve_steady(rec.pitch[v], rec.density[v], rec.pressure[v],
                                   rec.buoyancy_change[v])
    Vs[v], As[v] = Vv, Av
    t = rec.time[v]
    i0 = np.flatnonzero(np.isfinite(Vv))
    v0 = (0.0, 0.0)
    if i0.size and i0[0] == 0:
        xi = rec.pitch[v][0] - Av[0]
        v0 = (Vv[0] * math.cos(xi), Vv[0] * math.sin(xi))
    u, wu = fm.dynamic_speed(t, rec.pitch[v], F, rec.density[v], v0)
    Vd = np.full(n, np.nan)
    Vd[v] = np.hypot(u, wu)
    meas = rec.speed if rec.has_speed else None
    return SpeedResult(rec.time, U15, Vs, Vd, As, meas, method)


# -- calibration --------------------------------------------------------------------------------
@dataclass
class FitResult:
    """Result of :func:`calibrate`.

    Attributes
    ----------
    status : str
        ``"ok"`` (IPOPT converged) or the solver's return status.
    names : list of str
        Fitted parameters (public SI names).
    values, std_errors : numpy.ndarray
        Their estimates and standard errors (SI units).
    correlation : numpy.ndarray
        Correlation matrix of the estimates (order of ``names``).
    rms_w, rms_speed : float
        RMS of model minus measured depth rate [m/s] over the used samples, and of model
        minus measured speed [m/s] over the used samples that have one (None without).
    per_direction : dict
        ``"dive"``/``"climb"`` -> the same figures on each direction.
    """

    status: str
    family: str
    names: list[str]
    values: np.ndarray
    std_errors: np.ndarray
    correlation: np.ndarray
    rms_w: float
    rms_speed: float | None
    per_direction: dict[str, dict[str, object]]
    time: np.ndarray
    w_measured: np.ndarray
    w_model: np.ndarray
    speed_model: np.ndarray
    aoa: np.ndarray
    used: np.ndarray
    speed_measured: np.ndarray | None = None
    excluded: dict[str, int] = field(default_factory=dict)
    iterations: int = 0
    solve_time_s: float = 0.0
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def parameters(self) -> dict[str, dict[str, float]]:
        """name -> {"value", "std_error"} (SI)."""
        return {n: {"value": float(v), "std_error": float(s)}
                for n, v, s in zip(self.names, self.values, self.std_errors, strict=True)}

    def to_dict(self) -> dict[str, object]:
        """The CLI's JSON: status, n_samples_used, parameters, rms_w_mps, rms_speed_mps
        (when a measured speed is present), dive and climb."""
        out: dict[str, object] = {"status": self.status,
                                  "n_samples_used": int(self.used.sum()),
                                  "parameters": self.parameters, "rms_w_mps": self.rms_w}
        if self.rms_speed is not None:
            out["rms_speed_mps"] = self.rms_speed
        out["dive"] = self.per_direction["dive"]
        out["climb"] = self.per_direction["climb"]
        return out

    def to_csv(self, path: str | Path) -> None:
        """time_s, w_measured_mps, w_model_mps (positive down), speed_model_mps, aoa_deg, used."""
        cols = {"time_s": self.time, "w_measured_mps": self.w_measured,
                "w_model_mps": self.w_model, "speed_model_mps": self.speed_model,
                "aoa_deg": self.aoa * 180.0 / math.pi, "used": self.used.astype(int)}
        if self.speed_measured is not None:
            cols["speed_measured_mps"] = self.speed_measured
        _write_csv(path, cols)


def _nanmean(a) -> float | None:
    a = np.asarray(a, float)
    return float(np.nanmean(a)) if np.isfinite(a).any() else None


def _write_csv(path, cols: Mapping[str, np.ndarray]) -> None:
    names = list(cols)
    arrs = [np.asarray(cols[k]) for k in names]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        wr = csv.writer(fh)
        wr.writerow(names)
        for row in zip(*arrs, strict=True):
            wr.writerow(["" if (isinstance(x, float | np.floating) and not np.isfinite(x))
                         else (f"{x:.6g}" if isinstance(x, float | np.floating) else int(x))
                         for x in row])


def _rms(a) -> float | None:
    a = np.asarray(a, float)
    a = a[np.isfinite(a)]
    return float(np.sqrt(np.mean(a**2))) if a.size else None


def calibrate(rec: FlightRecord, model: GliderModel, fit: Sequence[str] | str | None = None,
              family: str | None = None, use_speed: bool = True, weight_speed: float = 1.0,
              rules: UsageRules | None = None, tol: float = 1e-10,
              max_iter: int = 200) -> FitResult:
    """Fit flight-model parameters to a record by nonlinear least squares (IPOPT).

    Parameters
    ----------
    rec : FlightRecord
    model : GliderModel
        Gives the starting values and (default) the family.
    fit : names, optional
        Public names (:data:`FIT_VARS`); default :data:`DEFAULT_FIT` of the family.
    use_speed : bool
        Also fit the measured speed where the record has one (weight ``weight_speed``).
    rules : UsageRules, optional
        Exclusion thresholds.

    Raises
    ------
    InputError
        Too few usable samples or a bad parameter name.
    InfeasibleError
        IPOPT failure (the message carries its status).
    """
    fmod = FlightModel(model, family)
    names = parse_fit_names(fit, fmod.family)
    used, excluded = usage_mask(rec, rules)
    w_all = rec.depth_rate
    idx = np.flatnonzero(used)
    if idx.size < max(10, 3 * len(names)):
        raise InputError(f"--data {rec.source}: only {idx.size} samples pass the exclusion rules "
                         f"({', '.join(f'{k} {v}' for k, v in excluded.items())}); need at "
                         f"least {max(10, 3 * len(names))}")
    th, rho, P, dV = (a[idx] for a in (rec.pitch, rec.density, rec.pressure,
                                       rec.buoyancy_change))
    wm = w_all[idx]
    n = idx.size
    scale = np.array([FIT_VARS[k].scale if fmod.values[k] == 0 else abs(fmod.values[k])
                      for k in names])
    p0 = np.array([fmod.values[k] for k in names])
    lo = np.array([FIT_VARS[k].lower for k in names])
    hi = np.array([FIT_VARS[k].upper for k in names])
    if "volume_offset" in names:
        vg = fmod.m_ref / fmod.rho_ref
        j = names.index("volume_offset")
        scale[j] = max(scale[j], 1e-3 * vg)
        lo[j], hi[j] = -0.1 * vg, 0.1 * vg

    t0 = time.perf_counter()
    V0, a0, _, F0 = fmod.solve_steady(th, rho, P, dV, names, p0)
    good = np.isfinite(V0)
    if good.sum() < max(10, 3 * len(names)):
        raise InputError(f"--data {rec.source}: no steady glide at the starting coefficients "
                         f"for {n - good.sum()} of {n} used samples; check the vehicle")
    # samples with no steady solution at the start are excluded (stall rule)
    if not good.all():
        excluded["stall"] += int((~good).sum())
        used[idx[~good]] = False
        idx, th, rho, P, dV, wm, V0, a0 = (a[good] for a in (idx, th, rho, P, dV, wm, V0, a0))
        n = idx.size
    um = None
    if use_speed and rec.has_speed:
        um = rec.speed[idx]
    has_u = um is not None and np.isfinite(um).any()

    # full-space NLP in vector form (MX): elementwise physics over all samples
    pz = ca.MX.sym("pz", len(names))
    Vs = ca.MX.sym("V", n)
    As = ca.MX.sym("alpha_s", n)
    a_sc = SAMPLE_VARS["alpha"].scale
    pars = pz * scale
    p = fmod.namespace({k: pars[i] for i, k in enumerate(names)})
    r1, r2, w, _ = fmod.balance(p, Vs, As * a_sc, ca.DM(th), ca.DM(rho), ca.DM(P), ca.DM(dV))
    fsc = max(float(np.mean(np.abs(F0))) / float(fmod.values["g"]), 1e-6)
    sig = 0.01
    obj = ca.sumsqr(w - wm) / (n * sig**2)
    if has_u:
        ku = np.flatnonzero(np.isfinite(um))
        obj += weight_speed * ca.sumsqr(Vs[ku.tolist()] - um[ku]) / (n * sig**2)
    x = ca.vertcat(pz, Vs, As)
    g = ca.vertcat(r1, r2) / fsc
    opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
            "ipopt.tol": tol, "ipopt.max_iter": max_iter,
            "ipopt.mu_strategy": "adaptive"}
    solver = ca.nlpsol("calibrate", "ipopt", {"x": x, "f": obj, "g": g}, opts)
    lbx = np.concatenate([lo / scale, np.full(n, 1e-4), np.full(n, -0.5 / a_sc)])
    ubx = np.concatenate([hi / scale, np.full(n, 5.0), np.full(n, 0.5 / a_sc)])
    x0 = np.concatenate([p0 / scale, V0, a0 / a_sc])
    sol = solver(x0=np.clip(x0, lbx, ubx), lbx=lbx, ubx=ubx, lbg=0, ubg=0)
    st = solver.stats()
    elapsed = time.perf_counter() - t0
    if not st["success"]:
        raise InfeasibleError(f"calibration of {', '.join(names)} failed: IPOPT "
                              f"{st['return_status']} after {st.get('iter_count', 0)} "
                              "iterations")
    xs = np.array(sol["x"]).ravel()
    pv = xs[: len(names)] * scale
    Vf = xs[len(names): len(names) + n]
    af = xs[len(names) + n:] * a_sc

    # standard errors from the reduced Jacobian (implicit-function theorem per sample)
    f = fmod.vector_function(names, n)
    out = [np.array(o) for o in f(Vf, af, th, rho, P, dV, pv)]
    j11, j12, j21, j22 = (out[i].ravel() for i in (2, 3, 4, 5))
    dwV, dwa = out[7].ravel(), out[8].ravel()
    k = len(names)
    c1, c2, cw = out[10], out[11], out[12]
    det = j11 * j22 - j12 * j21
    # dz/dp = -B^-1 C per sample, B = [[dr1/dV, dr1/da], [dr2/dV, dr2/da]], C = dr/dp
    dVp = -(j22[:, None] * c1 - j12[:, None] * c2) / det[:, None]
    dap = -(-j21[:, None] * c1 + j11[:, None] * c2) / det[:, None]
    Jw = cw + dwV[:, None] * dVp + dwa[:, None] * dap
    w_fit = out[6].ravel()
    res = [w_fit - wm]
    Jr = [Jw]
    if has_u:
        res.append(np.sqrt(weight_speed) * (Vf[ku] - um[ku]))
        Jr.append(np.sqrt(weight_speed) * dVp[ku])
    res_v = np.concatenate(res)
    Jm = np.vstack(Jr)
    dof = max(res_v.size - k, 1)
    s2 = float(res_v @ res_v) / dof
    try:
        cov = s2 * np.linalg.inv(Jm.T @ Jm)
        se = np.sqrt(np.abs(np.diag(cov)))
        corr = cov / np.outer(se, se)
    except np.linalg.LinAlgError:
        se = np.full(k, np.inf)
        corr = np.full((k, k), np.nan)

    # model over the whole record with the fitted values
    values = dict(zip(names, map(float, pv), strict=True))
    full = FlightModel(model, fmod.family, values)
    N = len(rec)
    v = rec.valid
    Vall, Aall, Wall = np.full(N, np.nan), np.full(N, np.nan), np.full(N, np.nan)
    Vv, Av, Wv, _ = full.solve_steady(rec.pitch[v], rec.density[v], rec.pressure[v],
                                      rec.buoyancy_change[v])
    Vall[v], Aall[v], Wall[v] = Vv, Av, Wv
    Vall[idx], Aall[idx], Wall[idx] = Vf, af, w_fit
    speed_meas = rec.speed if rec.has_speed else None

    def figures(sel):
        d: dict[str, object] = {"n_samples_used": int(sel.sum()),
                                "rms_w_mps": _rms((Wall - w_all)[sel])}
        if speed_meas is not None:
            d["rms_speed_mps"] = _rms((Vall - speed_meas)[sel])
        return d

    per = {"dive": figures(used & (rec.pitch < 0)), "climb": figures(used & (rec.pitch > 0))}
    tot = figures(used)
    return FitResult("ok", fmod.family, names, pv, se, corr, tot["rms_w_mps"],
                     tot.get("rms_speed_mps"), per, rec.time, w_all, Wall, Vall, Aall, used,
                     speed_meas, excluded, int(st.get("iter_count", 0)), elapsed,
                     st["return_status"])


# -- plots --------------------------------------------------------------------------------------
def plot_depth_rate(ax, res: FitResult):
    """Measured and model depth rate [m/s] against time; returns ``ax``."""
    t = res.time - res.time[0]
    ax.plot(t, res.w_measured, ".", ms=1, color="0.6", label="measured (all)")
    u = res.used
    ax.plot(t[u], res.w_measured[u], ".", ms=1, color="k", label="measured (used)")
    ax.plot(t, res.w_model, "-", lw=0.6, color="C1", label="model")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("depth rate w [m/s], down +")
    ax.legend(loc="best", fontsize="small")
    return ax


def plot_speed(ax, res: FitResult):
    """Model through-water speed [m/s] and the measured one when present; returns ``ax``."""
    t = res.time - res.time[0]
    ax.plot(t, res.speed_model, "-", lw=0.6, color="C1", label="model")
    if res.speed_measured is not None:
        ax.plot(t, res.speed_measured, ".", ms=1, color="k", label="measured")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("speed [m/s]")
    ax.legend(loc="best", fontsize="small")
    return ax


def plot_speed_scatter(ax, res: FitResult):
    """Model against measured speed on used samples; returns ``ax``."""
    if res.speed_measured is not None:
        u = res.used & np.isfinite(res.speed_measured)
        ax.plot(res.speed_measured[u], res.speed_model[u], ".", ms=2)
        lim = [0, max(0.1, float(np.nanmax(res.speed_measured[u]) if u.any() else 1.0))]
        ax.plot(lim, lim, "k-", lw=0.5)
        ax.set_xlabel("measured speed [m/s]")
        ax.set_ylabel("model speed [m/s]")
    else:
        u = res.used
        ax.plot(res.w_measured[u], res.w_model[u], ".", ms=2)
        ax.set_xlabel("measured w [m/s]")
        ax.set_ylabel("model w [m/s]")
    return ax


def write_fit_outputs(res: FitResult, out: Path) -> list[Path]:
    """CSV and PNG plots of a fit into ``out`` (created)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    files = [out / "fit.csv"]
    res.to_csv(files[0])
    for name, fn in (("fit_depth_rate.png", plot_depth_rate), ("fit_speed.png", plot_speed),
                     ("fit_scatter.png", plot_speed_scatter)):
        fig, ax = plt.subplots(figsize=(8, 4))
        fn(ax, res)
        fig.tight_layout()
        fig.savefig(out / name, dpi=100)
        plt.close(fig)
        files.append(out / name)
    return files


def plot_speed_estimates(ax, sp: SpeedResult):
    """The three speed estimates (and the measured one) against time; returns ``ax``."""
    t = sp.time - sp.time[0]
    for k, c in (("eq15", "C0"), ("steady", "C1"), ("dynamic", "C2")):
        ax.plot(t, getattr(sp, k), "-", lw=0.6, color=c, label=k)
    if sp.measured is not None:
        ax.plot(t, sp.measured, ".", ms=1, color="k", label="measured")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("speed [m/s]")
    ax.set_ylim(0, 1.0)
    ax.legend(loc="best", fontsize="small")
    return ax


# -- CLI hooks ----------------------------------------------------------------------------------
def _add_data_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", required=True, help="flight-record CSV")
    parser.add_argument("--columns", default=None,
                        help="NAME=COLUMN,... mapping headers onto time_s, depth_m, "
                             "pressure_dbar, pressure_bar, pitch_deg, buoyancy_change_cc, "
                             "density_kgm3, speed_mps")
    parser.add_argument("--density", type=float, default=None,
                        help="constant density [kg/m^3] when the file has none")
    parser.add_argument("--family", choices=FAMILIES, default=None,
                        help="hydrodynamic family (default: the vehicle's)")


def add_fit_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``glider-ocp fit`` (without --vehicle, --out, --json)."""
    _add_data_arguments(parser)
    parser.add_argument("--fit", default=None,
                        help="comma-separated parameters: K_D0,K_D,K_L | Cd0,Cd1_hull,ah | "
                             "a,b,c, and volume_offset [m^3], hull_compressibility [1/Pa], "
                             "mass [kg] (default: parasitic drag and volume_offset)")
    parser.add_argument("--depth-rate-only", action="store_true",
                        help="fit the depth rate only, even when a measured speed is present")


def add_speed_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``glider-ocp speed`` (without --vehicle, --out, --json)."""
    _add_data_arguments(parser)
    parser.add_argument("--method", choices=METHODS, default="steady",
                        help="the estimate summarised first (all three are computed)")


def _load(args):
    model = GliderModel(load_vehicle(getattr(args, "vehicle", None) or "slocum_g2"))
    rec = load_flight_record(args.data, args.columns, args.density)
    return model, rec


def run_fit(args: argparse.Namespace) -> dict:
    """``glider-ocp fit``: the FitResult's dict; CSV and PNGs into ``args.out`` if given."""
    model, rec = _load(args)
    res = calibrate(rec, model, args.fit, getattr(args, "family", None),
                    use_speed=not getattr(args, "depth_rate_only", False))
    if getattr(args, "out", None) is not None:
        write_fit_outputs(res, Path(args.out))
    return res.to_dict()


def run_speed(args: argparse.Namespace) -> dict:
    """``glider-ocp speed``: summary dict; CSV and a PNG into ``args.out`` if given."""
    model, rec = _load(args)
    sp = reconstruct_speed(rec, model, getattr(args, "family", None), args.method)
    if getattr(args, "out", None) is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        sp.to_csv(out / "speed.csv")
        fig, ax = plt.subplots(figsize=(8, 4))
        plot_speed_estimates(ax, sp)
        fig.tight_layout()
        fig.savefig(out / "speed.png", dpi=100)
        plt.close(fig)
    return sp.to_dict()


__all__ = ["DEFAULT_FIT", "FIT_VARS", "METHODS", "FitResult", "FlightModel", "SpeedResult",
           "UsageRules", "add_fit_arguments", "add_speed_arguments", "calibrate", "eq15_speed",
           "m3_to_cc", "parse_fit_names", "reconstruct_speed", "run_fit", "run_speed",
           "usage_mask", "wing_lift_slope"]
