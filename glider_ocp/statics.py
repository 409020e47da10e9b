"""Statics, written once: the force balance, the steady-glide residual, the net-buoyancy law
and the steady initial guess.

Every layer above takes these expressions from here: the steady glide (:mod:`.steady`), the
dynamics' mass properties (:mod:`.dynamics`), the flight-data calibration and the generated
C of the steady solver. All are CasADi expressions of SX/MX symbols or of numbers.
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np

from .model import GliderModel
from .vehicle import BUOYANCY_LAWS

__all__ = ["BUOYANCY_LAWS", "GUESS_ALPHA_MAX", "displaced_volume", "force_balance",
           "hull_volume", "hydrostatic_pressure", "net_buoyancy", "steady_guess",
           "steady_residual"]

#: The steady guess keeps |alpha| within this [rad].
GUESS_ALPHA_MAX = 0.3
#: ... and |tan xi| above this (a glide near the horizontal has no finite guess).
GUESS_TAN_MIN = 1e-3


def force_balance(L, D, xi, m0, g):
    """Steady force balance [kg]: x and z residuals of lift L, drag D [N] on a path at xi.

    x: (-D cos xi - L sin xi) / g = 0 and z: (D sin xi - L cos xi + m0 g) / g = 0, with m0
    the net buoyancy mass (positive heavy). The one statement of it: the steady glide and the
    flight-data calibration both use it.
    """
    return ((-D * ca.cos(xi) - L * ca.sin(xi)) / g,
            (D * ca.sin(xi) - L * ca.cos(xi) + m0 * g) / g)


def steady_residual(model: GliderModel, x: SimpleNamespace, p: SimpleNamespace):
    """The four steady-glide equations (kinematics, x and z force, pitch moment)."""
    L, D, M_h = model.hydro.forces(p, x.V, x.alpha, 0.0)
    g = p.g
    v1, v3 = x.V * ca.cos(x.alpha), x.V * ca.sin(x.alpha)
    m_fixed = p.mass - p.moving_mass
    munk = (p.added_mass_z - p.added_mass_x) * v1 * v3
    ct, st = ca.cos(x.theta), ca.sin(x.theta)
    moment = (M_h + munk - p.moving_mass * g * (x.rp1 * ct + p.moving_mass_z * st)
              - m_fixed * g * (p.fixed_cg_x * ct + p.fixed_cg_z * st) - x.m0 * g * p.bladder_x * ct)
    rx, rz = force_balance(L, D, x.xi, x.m0, g)
    return ca.vertcat(x.theta - x.xi - x.alpha, rx, rz, moment / (p.moving_mass * g * 0.01))


# -- buoyancy ---------------------------------------------------------------------------------
def hydrostatic_pressure(rho, g, depth):
    """Gauge pressure P = rho g max(depth, 0) [Pa] of a column of density rho [kg/m^3]."""
    return rho * g * ca.fmax(depth, 0.0)


def displaced_volume(volume0, dV, pressure, compressibility, thermal_expansion=0.0,
                     temperature_change=0.0, law: str = "linear"):
    """Displaced volume V [m^3]: the one buoyancy law of the package.

    ``linear`` (gliderflight, Merckelbach et al. 2019, with thermal expansion)::

        V = V0 (1 - eps P + a dT) + dV

    ``exponential`` (the Seaglider basestation's, hydrodynamics.py / MakeDiveProfiles)::

        V = (V0 + dV) exp(-eps P + a dT)

    V0 the hull's volume at the surface and the reference temperature [m^3], dV the engine's
    bladder volume [m^3] (positive light), P gauge pressure [Pa], eps hull compressibility
    [1/Pa] (the basestation's abs_compress [1/dbar] / 1e4), a thermal expansion [1/K]
    (therm_expan), dT = T - T0 [K]. The two agree to first order in eps P and a dT; the
    dynamics (P hydrostatic, V0 = m / rho: trimmed neutral at dV = 0) and the calibration
    use this one function.
    """
    strain = -compressibility * pressure + thermal_expansion * temperature_change
    if law == "exponential":
        return (volume0 + dV) * ca.exp(strain) if _symbolic(volume0, dV, strain) \
            else (volume0 + dV) * np.exp(strain)
    if law != "linear":
        raise ValueError(f"buoyancy law {law!r}: must be one of {', '.join(BUOYANCY_LAWS)}")
    return volume0 * (1 + strain) + dV


def _symbolic(*xs) -> bool:
    return any(isinstance(x, ca.SX | ca.MX | ca.DM) for x in xs)


def hull_volume(volume0, compressibility, pressure):
    """Hull volume V0 (1 - eps P) [m^3] at gauge pressure P [Pa]: :func:`displaced_volume`
    of the linear law without the engine and at the reference temperature."""
    return displaced_volume(volume0, 0.0, pressure, compressibility)


def net_buoyancy(rho, volume, mass, g):
    """Net buoyancy F = g (rho V - m) [N], positive up (light); m0 = -F / g is the net
    buoyancy mass [kg], positive heavy."""
    return g * (rho * volume - mass)


# -- the steady initial guess -----------------------------------------------------------------
#: The operations the guess is written in, for CasADi expressions and for numbers: one
#: formula, evaluated symbolically (codegen, the steady glide's Function) or numerically.
_CASADI = SimpleNamespace(tan=ca.tan, sin=ca.sin, sqrt=ca.sqrt, abs=ca.fabs, where=ca.if_else,
                          min=ca.fmin, max=ca.fmax)
_NUMPY = SimpleNamespace(tan=np.tan, sin=np.sin, sqrt=np.sqrt, abs=np.abs, where=np.where,
                         min=np.minimum, max=np.maximum)
def steady_guess(K, angle, m0, g, given: str = "xi", alpha_max: float = GUESS_ALPHA_MAX,
                 tan_min: float = GUESS_TAN_MIN):
    """Initial guess of a steady glide at a path angle or a pitch [rad] with net buoyancy
    mass m0 [kg] (or net buoyancy m0 = F [N] with g = 1: only |m0| g enters).

    From the equivalent quadratic coefficients ``K`` (mapping with K_D0 and K_L, and K_L0,
    K_D when known, SI): alpha from tan(angle) = -D/L with lift and drag linear and constant
    in alpha, alpha = -(K_D0 + K_L0 t) / (K_L t), t = tan(angle) (at least ``tan_min`` in
    magnitude), clipped to +-``alpha_max`` (0 when K_L = 0); the path angle is ``angle``
    (``given="xi"``) or ``angle - alpha`` (``given="theta"``: the angle is the pitch); V from
    the drag balance |m0| g |sin xi| = (K_D0 + K_D alpha^2) V^2.

    Returns (V [m/s], alpha [rad], theta = xi + alpha [rad]): CasADi expressions of
    symbols, or numpy values of numbers (element by element for arrays: the calibration's
    per-sample guess, where CasADi's element-wise DM arithmetic cost 7 ms per record).
    """
    if given not in ("xi", "theta"):
        raise ValueError(f"given {given!r}: 'xi' or 'theta'")
    op = _CASADI if any(isinstance(v, ca.SX | ca.MX | ca.DM)
                        for v in (angle, m0, g, *K.values())) else _NUMPY
    kd0, kl = K["K_D0"], K["K_L"]
    kl0, kdi = K.get("K_L0", 0.0), K.get("K_D", 0.0)
    t = op.tan(angle)
    t = op.where(op.abs(t) > tan_min, t, op.where(angle >= 0, 1.0, -1.0) * tan_min)
    alpha = op.where(kl > 0, -(kd0 + kl0 * t) / (kl * t + (kl <= 0)), 0.0)
    alpha = op.min(op.max(alpha, -alpha_max), alpha_max)
    xi = angle if given == "xi" else angle - alpha
    kd = kd0 + kdi * alpha**2
    V = op.sqrt(op.max(op.abs(m0) * g * op.abs(op.sin(xi)), 1e-6) / op.max(kd, 1e-12))
    return V, alpha, xi + alpha
