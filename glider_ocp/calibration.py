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

(written through :func:`glider_ocp.steady.force_balance` with m0 = -F/g). All samples
are solved at once by a vectorised Newton iteration on CasADi functions (exact Jacobians).

``dynamic``: the earth-frame velocity (u forward, w_up) obeys M(theta) dv/dt = f with
M = m I + R diag(m_f1, m_f3) R^T (added masses ``added_mass_x``/``added_mass_z`` along and
normal to the body), f = -D e_V + L n_V + (0, F); integrated by RK4 over the measured pitch
and buoyancy (zero-order hold), alpha limited smoothly to +-``aoa_limit`` (stall).

Calibration
-----------
Nonlinear least squares over the fit parameters only (reduced problem, a handful of
unknowns): residuals w(p) - w_meas and sqrt(weight_speed) (V(p) - U_meas) (U_meas where
measured and asked), with (V, alpha) of every used sample solved from its steady balance at
each trial p (vectorised damped Newton, warm-started with the first-order predictor
dz/dp dp), minimised by Levenberg-Marquardt. The Jacobian is exact: CasADi derivatives of
the balance through the implicit-function theorem on each sample's 2x2 system,
dz/dp = -(dr/dz)^-1 dr/dp. The per-sample kernel (an SX function with its derivatives) is
vectorised once into an MX function of vector operations (:class:`SteadyKernel`) and cached
by family, fitted names and constant values, so a re-fit or a second record reuses it.
Standard errors: s^2 (J^T J)^-1 with J that Jacobian at the optimum and s^2 the residual
variance; correlations from the same matrix.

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
from .flightdata import COMET_DVL, FlightRecord, load_comet_dvl, load_flight_record
from .hydro import HydroModel, family_from_quadratic, wing_lift_slope
from .model import GliderModel
from .steady import force_balance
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


#: Built steady kernels, by family, fitted names and the constant values.
_KERNELS: dict[tuple, SteadyKernel] = {}
#: Samples per kernel evaluation (longer arrays are chunked, shorter ones padded).
KERNEL_WIDTH = 1024
#: Most kernels kept (least recently used ones are dropped).
MAX_KERNELS = 32


#: Quadratic equivalents for the initial guess, by family, design speed and values.
_GUESS_K: dict[tuple, dict[str, float]] = {}


def clear_solver_cache() -> None:
    """Forget every built steady kernel (the next fit builds its own: a cold start)."""
    _KERNELS.clear()
    _GUESS_K.clear()


def _vectorise(f: ca.Function, width: int, mapped: Sequence[bool]) -> ca.Function:
    """The scalar SX function ``f`` applied elementwise to ``width`` samples, as an MX
    function of vector operations (inputs ``j`` with ``mapped[j]`` become nnz x width).

    Replays ``f``'s instructions with MX operands, so that every operation runs once over
    all samples (CasADi's MX virtual machine) instead of once per sample (``Function.map``).
    """
    if any(f.nnz_out(j) != f.numel_out(j) for j in range(f.n_out())):
        raise ValueError(f"{f.name()}: outputs must be dense")
    ins = [ca.MX.sym(f"in{j}", f.nnz_in(j), width if mapped[j] else 1)
           for j in range(f.n_in())]
    rows: list[list] = [[None] * f.nnz_out(j) for j in range(f.n_out())]
    reg: dict[int, ca.MX] = {}
    for i in range(f.n_instructions()):
        op, arg, res = f.instruction_id(i), f.instruction_input(i), f.instruction_output(i)
        if op == ca.OP_INPUT:
            reg[res[0]] = ins[arg[0]][arg[1], :]
        elif op == ca.OP_OUTPUT:
            rows[res[0]][res[1]] = reg[arg[0]]
        elif op == ca.OP_CONST:
            reg[res[0]] = ca.MX(f.instruction_constant(i))
        elif len(arg) == 1:
            reg[res[0]] = ca.MX.unary(op, reg[arg[0]])
        else:
            reg[res[0]] = ca.MX.binary(op, reg[arg[0]], reg[arg[1]])
    outs = [ca.vertcat(*[x if x.shape[1] == width else ca.repmat(x, 1, width) for x in r])
            for r in rows]
    return ca.Function(f.name() + "_vec", ins, outs)


class SteadyKernel:
    """One damped Newton step on many samples' steady balances, with exact derivatives.

    Per sample (an SX function, differentiated by CasADi): inputs z = (V, alpha),
    d = (theta, rho, P, dV) and the fitted parameters p (k); outputs

    ``V_next, alpha_next, max|r|, w, F, dV/dp (k), dalpha/dp (k), dw/dp (k)``

    evaluated at z (``*_next`` is the damped Newton update). dz/dp = -B^-1 C with
    B = dr/dz, C = dr/dp (implicit-function theorem on the 2 x 2 balance) and
    dw/dp = w_p + w_z dz/dp. The function is vectorised over :data:`KERNEL_WIDTH` samples
    (:func:`_vectorise`) and evaluated through CasADi's zero-copy buffers on numpy arrays;
    longer arrays are chunked, shorter ones padded. Built once per family, fitted names and
    constant values (:meth:`FlightModel.kernel`); data and p are inputs. Not thread-safe
    (one set of buffers per kernel).
    """

    def __init__(self, fm: FlightModel, names: Sequence[str], width: int = KERNEL_WIDTH):
        self.names, self.width, self.k = tuple(names), int(width), len(names)
        k = self.k
        z, d, ps = ca.SX.sym("z", 2), ca.SX.sym("d", 4), ca.SX.sym("p", k)
        V, a = z[0], z[1]
        p = fm.namespace({nm: ps[i] for i, nm in enumerate(self.names)})
        r1, r2, w, F = fm.balance(p, V, a, d[0], d[1], d[2], d[3])
        E = ca.vertcat(r1, r2, w)
        Jz, Cp = ca.jacobian(E, z), ca.jacobian(E, ps)
        j11, j12, j21, j22, jwV, jwa = Jz[0, 0], Jz[0, 1], Jz[1, 0], Jz[1, 1], Jz[2, 0], Jz[2, 1]
        det = j11 * j22 - j12 * j21
        det = ca.if_else(ca.fabs(det) < 1e-300, 1e-300, det)
        dVs = -(j22 * r1 - j12 * r2) / det
        das = -(-j21 * r1 + j11 * r2) / det
        step = ca.fmin(1.0, 0.1 / ca.fmax(ca.fabs(das), 1e-12))
        step = ca.fmin(step, ca.fmax(0.5 * V, 0.01) / ca.fmax(ca.fabs(dVs), 1e-12))
        Vn = ca.fmin(ca.fmax(V + step * dVs, 1e-4), 5.0)
        an = ca.fmin(ca.fmax(a + step * das, -0.5), 0.5)
        dVp = -(j22 * Cp[0, :] - j12 * Cp[1, :]) / det
        dap = -(-j21 * Cp[0, :] + j11 * Cp[1, :]) / det
        dwp = Cp[2, :] + jwV * dVp + jwa * dap
        out = ca.densify(ca.vertcat(Vn, an, ca.fmax(ca.fabs(r1), ca.fabs(r2)), w, F, dVp.T,
                                    dap.T, dwp.T))
        self.rows = 5 + 3 * k
        self.scalar = ca.Function("steady_kernel", [z, d, ps], [out])
        self.function = _vectorise(self.scalar, self.width, (True, True, False))
        self._buf, self._eval = self.function.buffer()
        self._z = np.empty((self.width, 2))
        self._d = np.empty((self.width, 4))
        self._r = np.empty((self.width, self.rows))
        self._p = np.empty(self.k)
        for j, arr in enumerate((self._z, self._d, self._p)):
            self._buf.set_arg(j, memoryview(arr))
        self._buf.set_res(0, memoryview(self._r))

    def __call__(self, Z: np.ndarray, D: np.ndarray, p: np.ndarray,
                 idx: np.ndarray | None = None) -> np.ndarray:
        """Outputs (n x rows) at Z (n x 2) for data D (n x 4) and parameters p (k); with
        ``idx``, at the rows ``idx`` only (len(idx) x rows)."""
        n, W = (Z.shape[0] if idx is None else idx.size), self.width
        out = np.empty((n, self.rows))
        self._p[:] = np.asarray(p, float).reshape(self.k)
        for s in range(0, n, W):
            m = min(W, n - s)
            rows = slice(s, s + m) if idx is None else idx[s:s + m]
            self._z[:m], self._d[:m] = Z[rows], D[rows]
            if m < W:  # pad with copies of the first sample
                self._z[m:], self._d[m:] = self._z[0], self._d[0]
            self._eval()
            out[s:s + m] = self._r[:m]
        return out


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
        r1, r2 = force_balance(L, D, xi, -F / p.g, p.g)  # the steady glide's own balance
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
        Vd = max(self.model.design_speed, 0.1)
        key = (self.family, Vd, tuple(sorted(self.values.items())))
        K = _GUESS_K.get(key)
        if K is None:
            a0 = ca.SX.sym("a")
            L, D = self.hydro.lift_drag(self.namespace(), Vd, a0)
            fK = ca.Function("K", [a0], [L / Vd**2, D / Vd**2, ca.jacobian(L, a0) / Vd**2])
            _kl0, kd0, kl = (float(v) for v in fK(0.0))
            K = _GUESS_K[key] = {"K_L": max(kl, 1e-6), "K_D0": max(kd0, 1e-6)}
        t = np.tan(theta)
        t = np.where(np.abs(t) < 0.05, np.copysign(0.05, t), t)
        alpha = np.clip(-K["K_D0"] / (K["K_L"] * t), -0.2, 0.2)
        xi = theta - alpha
        V = np.sqrt(np.maximum(np.abs(F * np.sin(xi)), 1e-6) / K["K_D0"])
        return np.clip(V, 0.02, 3.0), alpha

    def kernel(self, names: Sequence[str]) -> SteadyKernel:
        """The vectorised steady-balance kernel with the fitted ``names`` as inputs and the
        other values as constants (built once, cached: see :class:`SteadyKernel`)."""
        names = tuple(names)
        key = (self.family, names, self.m_ref, self.rho_ref,
               tuple(sorted((k, v) for k, v in self.values.items() if k not in names)))
        kern = _KERNELS.pop(key, None)
        if kern is None:
            kern = SteadyKernel(self, names)
            while len(_KERNELS) >= MAX_KERNELS:  # forget the least recently used
                _KERNELS.pop(next(iter(_KERNELS)))
        _KERNELS[key] = kern
        return kern

    def steady_newton(self, names: Sequence[str], pvals, theta, rho, P, dV, z0=None,
                      iters: int = 30, mask=None, data: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised damped Newton on every sample's steady balance at parameters ``pvals``.

        ``z0`` is (V, alpha) or an n x 2 array (default: :meth:`initial_guess`); ``data``
        optionally the n x 4 array (theta, rho, P, dV) already stacked. Returns the
        evaluation points Z (n x 2: V, alpha), the kernel outputs at Z (rows of
        :class:`SteadyKernel`) and the converged flags (max |r| < 1e-11). Only the samples in
        ``mask`` (default: those whose buoyancy and pitch agree in sign) are waited for; once
        fewer than half are left, only those are iterated.
        """
        names = list(names)
        n = theta.size
        kern = self.kernel(names)
        pv = np.asarray(pvals, float).ravel()
        D = np.column_stack([theta, rho, P, dV]) if data is None else data
        if z0 is None:
            p_num = self.namespace(dict(zip(names, pv, strict=True)))
            F = np.asarray(self.net_buoyancy(p_num, rho, P, dV), float).ravel()
            V, a = self.initial_guess(theta, F, rho)
            Z = np.column_stack([V, a])
            if mask is None:
                mask = np.sign(F) == np.sign(theta)
        elif isinstance(z0, np.ndarray) and z0.ndim == 2:
            Z = np.array(z0, float)
        else:
            Z = np.column_stack([np.asarray(z0[0], float), np.asarray(z0[1], float)])
        if mask is None:
            mask = np.ones(n, bool)
        self.newton_iterations = 0
        R = kern(Z, D, pv)
        conv = R[:, 2] < 1e-11
        n_conv, stalled = -1, 0
        for _ in range(iters):
            todo = mask & ~conv
            n_todo = int(np.count_nonzero(todo))
            if not n_todo:
                break
            # samples that have no steady glide never converge: stop when the set of
            # converged samples has not grown for three iterations
            c = int(np.count_nonzero(conv))
            stalled = stalled + 1 if c == n_conv and c > 0 else 0
            n_conv = c
            if stalled >= 3:
                break
            self.newton_iterations += 1
            if 2 * n_todo > n:  # most samples still move: step them all
                Z = R[:, :2].copy()
                R = kern(Z, D, pv)
                conv = R[:, 2] < 1e-11
            else:
                act = np.flatnonzero(todo)
                Z[act] = R[act, :2]
                Ra = kern(Z, D, pv, act)
                R[act] = Ra
                conv[act] = Ra[:, 2] < 1e-11
        return Z, R, conv

    def solve_steady(self, theta, rho, P, dV, names: Sequence[str] = (), pvals=(),
                     z0=None, iters: int = 30):
        """Steady (V, alpha, w, F) per sample by a vectorised damped Newton iteration.

        Samples with no steady glide (F and theta of opposite sign, or no convergence) are NaN.
        """
        theta = np.asarray(theta, float).ravel()
        n = theta.size
        Z, R, _conv = self.steady_newton(names, pvals, theta, np.asarray(rho, float).ravel(),
                                         np.asarray(P, float).ravel(),
                                         np.asarray(dV, float).ravel(), z0, iters)
        V, a, r, w, F = Z[:, 0], Z[:, 1], R[:, 2], R[:, 3], R[:, 4]
        ok = (r < 1e-8) & (np.sign(F) == np.sign(theta)) & (V > 1e-3)
        nan = np.full(n, np.nan)
        return (np.where(ok, V, nan), np.where(ok, a, nan), np.where(ok, w, nan), F.copy())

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
        ``"ok"`` (the least-squares iteration converged).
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


def _free_set(x, g, lo, hi) -> np.ndarray:
    """Parameters not held at a bound by the gradient g of the cost (projected steps)."""
    tight = 1e-12 * np.maximum(np.abs(x), 1.0)
    held = ((x <= lo + tight) & (g > 0)) | ((x >= hi - tight) & (g < 0))
    return ~held


def calibrate(rec: FlightRecord, model: GliderModel, fit: Sequence[str] | str | None = None,
              family: str | None = None, use_speed: bool = True, weight_speed: float = 1.0,
              rules: UsageRules | None = None, tol: float = 1e-10,
              max_iter: int = 200) -> FitResult:
    """Fit flight-model parameters to a record by nonlinear least squares
    (Levenberg-Marquardt on the reduced problem, exact CasADi derivatives; module notes).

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
        No convergence (the message carries the reason and the iteration count).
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
    D = np.column_stack([th, rho, P, dV])
    Z, R, conv = fmod.steady_newton(names, p0, th, rho, P, dV, data=D)
    good = conv & (np.sign(R[:, 4]) == np.sign(th)) & (Z[:, 0] > 1e-3)
    if good.sum() < max(10, 3 * len(names)):
        raise InputError(f"--data {rec.source}: no steady glide at the starting coefficients "
                         f"for {n - good.sum()} of {n} used samples; check the vehicle")
    # samples with no steady solution at the start are excluded (stall rule)
    if not good.all():
        excluded["stall"] += int((~good).sum())
        used[idx[~good]] = False
        idx, th, rho, P, dV, wm, D, Z = (a[good] for a in (idx, th, rho, P, dV, wm, D, Z))
        n = idx.size
        Z, R, conv = fmod.steady_newton(names, p0, th, rho, P, dV, Z, data=D)
    um = None
    if use_speed and rec.has_speed:
        um = rec.speed[idx]
    has_u = um is not None and np.isfinite(um).any()
    ku = np.flatnonzero(np.isfinite(um)) if has_u else np.zeros(0, int)
    sw = math.sqrt(weight_speed)
    k = len(names)
    lo_x, hi_x = lo / scale, hi / scale

    def residuals(Zx, Rx):
        """Residual vector and its Jacobian in the scaled parameters at states Zx."""
        dVp, dwp = Rx[:, 5:5 + k], Rx[:, 5 + 2 * k:5 + 3 * k]
        res, jac = [Rx[:, 3] - wm], [dwp]
        if has_u:
            res.append(sw * (Zx[ku, 0] - um[ku]))
            jac.append(sw * dVp[ku])
        return np.concatenate(res), np.vstack(jac) * scale

    def solve_at(x, Zs):
        """Steady states at scaled parameters x from Zs (None: failure)."""
        Zx, Rx, cx = fmod.steady_newton(names, x * scale, th, rho, P, dV, Zs, iters=20,
                                        mask=np.ones(n, bool), data=D)
        if not cx.all():
            return None
        return Zx, Rx

    # reduced nonlinear least squares over the parameters only: Levenberg-Marquardt with
    # the exact Jacobian through every sample's steady balance (implicit-function theorem)
    x = p0 / scale
    Zcur = Z
    r, J = residuals(Z, R)
    cost = 0.5 * float(r @ r)
    lam, nu = 1e-3, 2.0
    status, it = "", 0
    for it in range(1, max_iter + 1):  # noqa: B007 (it is reported)
        A = J.T @ J
        g = J.T @ r
        free = _free_set(x, g, lo_x, hi_x)
        dA = np.maximum(np.diag(A), 1e-30)
        d = np.zeros(k)
        try:
            d[free] = np.linalg.solve((A + lam * np.diag(dA))[np.ix_(free, free)], -g[free])
        except np.linalg.LinAlgError:
            status = "singular normal equations"
            break
        xn = np.clip(x + d, lo_x, hi_x)
        d = xn - x
        if not np.any(d):
            status = "converged (at a bound)"
            break
        # first-order predictor of the states (exact dz/dp) as the Newton start
        dz = np.column_stack([R[:, 5:5 + k] @ (d * scale), R[:, 5 + k:5 + 2 * k] @ (d * scale)])
        Zs = Zcur + dz
        Zs[:, 0] = np.clip(Zs[:, 0], 1e-4, 5.0)
        Zs[:, 1] = np.clip(Zs[:, 1], -0.5, 0.5)
        sol = solve_at(xn, Zs)
        if sol is None:
            lam *= nu
            nu *= 2.0
            continue
        Zprev = Zcur
        Zcur = sol[0]
        rn, Jn = residuals(*sol)
        cost_n = 0.5 * float(rn @ rn)
        pred = -(g @ d + 0.5 * d @ A @ d)
        if cost_n <= cost:
            rho_lm = (cost - cost_n) / pred if pred > 0 else 1.0
            x, R, r, J, cost = xn, sol[1], rn, Jn, cost_n
            # converged when the full Gauss-Newton step from here would gain (to first
            # order) less than tol of the cost, or when the step has become negligible
            gn = J.T @ r
            fr = _free_set(x, gn, lo_x, hi_x)
            try:
                dec = 0.5 * float(gn[fr] @ np.linalg.solve((J.T @ J)[np.ix_(fr, fr)], gn[fr]))
            except np.linalg.LinAlgError:
                dec = math.inf
            small = dec <= tol * max(cost, 1e-300) or \
                np.max(np.abs(d) / (np.abs(x) + 1e-8)) < 1e-10
            lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho_lm - 1.0) ** 3)
            nu = 2.0
            if small:
                status = "converged"
                break
        else:
            Zcur = Zprev
            if np.max(np.abs(d) / (np.abs(x) + 1e-8)) < 1e-12:  # no decrease left to find
                status = "converged (no further decrease)"
                break
            lam *= nu
            nu *= 2.0
    if not status.startswith("converged"):
        raise InfeasibleError(f"calibration of {', '.join(names)} failed: Levenberg-Marquardt "
                              f"{status or 'did not converge'} after {it} iterations")
    pv = x * scale
    Vf, af, w_fit = Zcur[:, 0], Zcur[:, 1], R[:, 3]

    # standard errors from the reduced Jacobian (SI parameters)
    res_v = r
    Jm = J / scale
    dof = max(res_v.size - k, 1)
    s2 = float(res_v @ res_v) / dof
    try:
        cov = s2 * np.linalg.inv(Jm.T @ Jm)
        se = np.sqrt(np.abs(np.diag(cov)))
        corr = cov / np.outer(se, se)
    except np.linalg.LinAlgError:
        se = np.full(k, np.inf)
        corr = np.full((k, k), np.nan)

    # model over the whole record with the fitted values (same kernel, fitted p as input)
    N = len(rec)
    v = rec.valid
    Vall, Aall, Wall = np.full(N, np.nan), np.full(N, np.nan), np.full(N, np.nan)
    rest = np.flatnonzero(v & ~used)
    if rest.size:
        ths = rec.pitch[rest]
        Zr, Rr, _ = fmod.steady_newton(names, pv, ths, rec.density[rest], rec.pressure[rest],
                                        rec.buoyancy_change[rest])
        ok = (Rr[:, 2] < 1e-8) & (np.sign(Rr[:, 4]) == np.sign(ths)) & (Zr[:, 0] > 1e-3)
        Vall[rest] = np.where(ok, Zr[:, 0], np.nan)
        Aall[rest] = np.where(ok, Zr[:, 1], np.nan)
        Wall[rest] = np.where(ok, Rr[:, 3], np.nan)
    Vall[idx], Aall[idx], Wall[idx] = Vf, af, w_fit
    speed_meas = rec.speed if rec.has_speed else None
    elapsed = time.perf_counter() - t0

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
                     speed_meas, excluded, it, elapsed,
                     f"{status} (Levenberg-Marquardt, {it} iterations)")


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


# -- report section -----------------------------------------------------------------------------
#: gliderflight's published RMS of its steady calibration against the comet DVL [m/s].
PUBLISHED_DVL_RMS = 0.031
#: eq. (15) against the Seaglider model on real dives, median % (REFERENCES sec. 1).
SEAGLIDER_EQ15_BIAS = {"dive": 8.0, "climb": -16.0}


def _median_pct(a, ref, sel) -> tuple[float | None, int]:
    """Median of 100 (a - ref) / ref over the finite samples of ``sel``, and their count."""
    s = sel & np.isfinite(a) & np.isfinite(ref) & (np.abs(ref) > 1e-6)
    if not s.any():
        return None, 0
    return float(np.median(100.0 * (a[s] - ref[s]) / ref[s])), int(s.sum())


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{x:+.1f} %"


def report_section(ctx) -> str:
    """``## Validation on real gliders``: the Slocum G2 calibrated on the vendored comet DVL
    record from the depth rate only, its speed against the DVL, and eq. (15) judged on the
    same record. Numbers go to ``ctx.results["validation"]``, the figure to
    ``validation_speed.png``; returns the markdown."""
    from .app.plots import new_axes

    model = GliderModel(load_vehicle("slocum_g2"))
    rec = load_comet_dvl()
    fit = "Cd0,volume_offset"
    res = calibrate(rec, model, fit, use_speed=False)
    used = res.used
    dive, climb = used & (rec.pitch < 0), used & (rec.pitch > 0)
    dvl = rec.speed
    U15 = np.where(rec.valid, eq15_speed(rec.depth_rate, rec.pitch), np.nan)
    Vm = res.speed_model
    # eq. (15) applied to the model's own depth rate: the angle-of-attack part alone
    U15_model = np.where(np.abs(rec.pitch) >= EQ15_MIN_PITCH, Vm * np.sin(rec.pitch - res.aoa)
                         / np.sin(rec.pitch), np.nan)
    eq15: dict[str, object] = {}
    for name, sel in (("dive", dive), ("climb", climb)):
        b_dvl, n_dvl = _median_pct(U15, dvl, sel)
        b_mod, n_mod = _median_pct(U15, Vm, sel)
        b_aoa, _ = _median_pct(U15_model, Vm, sel)
        m_dvl, _ = _median_pct(Vm, dvl, sel)
        eq15[name] = {"bias_vs_dvl_median_pct": b_dvl, "n_dvl": n_dvl,
                      "bias_vs_model_median_pct": b_mod, "n_model": n_mod,
                      "angle_of_attack_part_median_pct": b_aoa,
                      "model_bias_vs_dvl_median_pct": m_dvl}
    ok15 = used & np.isfinite(dvl) & np.isfinite(U15)
    eq15["rms_vs_dvl_mps"] = _rms((U15 - dvl)[ok15])
    eq15["seaglider_reference_median_pct"] = dict(SEAGLIDER_EQ15_BIAS)
    d = res.to_dict()
    val = {"vehicle": "slocum_g2", "record": COMET_DVL, "fit": res.names,
           "use_speed": False, "n_samples_used": d["n_samples_used"],
           "parameters": d["parameters"], "rms_w_mps": res.rms_w,
           "rms_speed_mps": res.rms_speed, "published_rms_speed_mps": PUBLISHED_DVL_RMS,
           "meets_published": bool(res.rms_speed is not None
                                   and res.rms_speed <= PUBLISHED_DVL_RMS),
           "dive": res.per_direction["dive"], "climb": res.per_direction["climb"],
           "eq15": eq15, "fit_time_s": res.solve_time_s}
    ctx.results["validation"] = val

    fig, (ax1, ax2) = new_axes(1, 2, size=(6.4, 4.0))
    t = (rec.time - rec.time[0]) / 3600.0
    ax1.plot(t, dvl, ".", ms=1, color="k", label="DVL")
    ax1.plot(t, np.where(used, U15, np.nan), ".", ms=1, color="C0", alpha=0.5,
             label="eq. (15)")
    ax1.plot(t, Vm, "-", lw=0.6, color="C1", label="calibrated steady model")
    ax1.set_xlabel("time [h]")
    ax1.set_ylabel("speed through the water [m/s]")
    ax1.set_ylim(0, 0.8)
    ax1.legend(loc="upper right", fontsize="small", markerscale=5)
    s = used & np.isfinite(dvl)
    ax2.plot(dvl[s], U15[s], ".", ms=1, color="C0", alpha=0.5, label="eq. (15)")
    ax2.plot(dvl[s], Vm[s], ".", ms=1, color="C1", label="model")
    ax2.plot([0, 0.8], [0, 0.8], "k-", lw=0.5)
    ax2.set_xlim(0, 0.8)
    ax2.set_ylim(0, 0.8)
    ax2.set_xlabel("DVL speed [m/s]")
    ax2.set_ylabel("estimated speed [m/s]")
    ax2.legend(loc="upper left", fontsize="small", markerscale=5)
    img = ctx.figure("validation_speed.png", fig)

    p = d["parameters"]
    ex = ", ".join(f"{k} {v}" for k, v in res.excluded.items())
    dv, cl = eq15["dive"], eq15["climb"]
    verdict = "within" if val["meets_published"] else "outside"
    return (
        "## Validation on real gliders\n\n"
        f"Slocum G2 (`slocum_g2`, family `{res.family}`) calibrated on the Slocum \"comet\" "
        "Baltic 2016 record (13 140 samples at 1 Hz, 0-42 m; from the gliderflight 1.2.1 "
        "source distribution, MIT licence, copyright 2018 Lucas Merckelbach) from the depth "
        f"rate only: {d['n_samples_used']} samples pass the exclusion rules ({ex}). Fitted "
        f"Cd0 = {p['Cd0']['value']:.4f} +- {p['Cd0']['std_error']:.4f} and volume offset "
        f"{p['volume_offset']['value'] * 1e6:.1f} +- "
        f"{p['volume_offset']['std_error'] * 1e6:.1f} cc (correlation "
        f"{res.correlation[0, 1]:+.2f}); depth-rate RMS {res.rms_w:.4f} m/s.\n\n"
        "| speed against the DVL (dives; no DVL on climbs) | RMS [m/s] |\n|---|---|\n"
        f"| calibrated steady model (this package) | {res.rms_speed:.4f} |\n"
        f"| gliderflight steady model, published | {PUBLISHED_DVL_RMS:.3f} |\n"
        f"| eq. (15) | {eq15['rms_vs_dvl_mps']:.4f} |\n\n"
        f"The model's speed is {verdict} the published figure; its median bias against the "
        f"DVL is {_pct(dv['model_bias_vs_dvl_median_pct'])}.\n\n"
        f"![validation speed]({img})\n\n"
        "Eq. (15), U = -w / sin(theta), judged on the same record and samples (median of "
        "(U15 - U) / U):\n\n"
        "| against | dives | climbs |\n|---|---|---|\n"
        f"| DVL | {_pct(dv['bias_vs_dvl_median_pct'])} | "
        f"{_pct(cl['bias_vs_dvl_median_pct'])} (no DVL) |\n"
        f"| calibrated model | {_pct(dv['bias_vs_model_median_pct'])} | "
        f"{_pct(cl['bias_vs_model_median_pct'])} |\n"
        f"| angle of attack alone (eq. 15 on the model's own w) | "
        f"{_pct(dv['angle_of_attack_part_median_pct'])} | "
        f"{_pct(cl['angle_of_attack_part_median_pct'])} |\n"
        f"| Seaglider model on real dives (REFERENCES sec. 1) | "
        f"{SEAGLIDER_EQ15_BIAS['dive']:+.0f} % | {SEAGLIDER_EQ15_BIAS['climb']:+.0f} % |\n\n"
        "Ignoring the angle of attack makes eq. (15) read high both ways, since "
        "|xi| = |theta| + |alpha| on dives and on climbs; a low reading on climbs, as in "
        "the Seaglider figure, has to come from the measured depth rate departing from the "
        "steady model's (vertical water motion, unsteady flight, buoyancy errors), not from "
        "alpha. On this Slocum record eq. (15) over-reads on both legs, by about what the "
        "angle of attack alone explains.\n")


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


__all__ = [
    "DEFAULT_FIT",
    "FIT_VARS",
    "METHODS",
    "FitResult",
    "FlightModel",
    "SpeedResult",
    "UsageRules",
    "add_fit_arguments",
    "add_speed_arguments",
    "calibrate",
    "clear_solver_cache",
    "eq15_speed",
    "m3_to_cc",
    "parse_fit_names",
    "reconstruct_speed",
    "report_section",
    "run_fit",
    "run_speed",
    "usage_mask",
    "wing_lift_slope",
]
