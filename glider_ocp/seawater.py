"""Seawater: in-situ density from TEOS-10 (``gsw``), in SI at the interface.

TEOS-10 (IOC, SCOR and IAPSO 2010) through the Gibbs SeaWater toolbox ``gsw``:

* practical salinity from conductivity: SP = gsw.SP_from_C(C [mS/cm], t, p [dbar]);
* absolute salinity: SA = gsw.SA_from_SP(SP, p, lon, lat) with the position (the salinity
  anomaly atlas); without a position, the reference salinity SR = gsw.SR_from_SP(SP), which
  TEOS-10 recommends when the position is unknown (the anomaly it leaves out is below
  0.03 g/kg in the open ocean, 0.02 kg/m^3 in density);
* conservative temperature CT = gsw.CT_from_t(SA, t, p), in-situ density
  rho = gsw.rho(SA, CT, p).

Inputs here are in the units the functions name (temperature in deg C, practical salinity,
pressure in Pa, conductivity in S/m); the dbar and mS/cm of gsw stay inside this module.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .units import pa_to_dbar

#: What :func:`insitu_density` uses for the absolute salinity without a position.
NO_POSITION = "reference salinity (gsw.SR_from_SP): the file gives no position"


def _gsw():
    import gsw  # a core dependency; imported here so that the model layers load without it

    return gsw


def practical_salinity(conductivity_spm, temperature_c, pressure_pa) -> np.ndarray:
    """Practical salinity SP [-] from conductivity [S/m], temperature [deg C] and gauge
    pressure [Pa] (gsw.SP_from_C, which takes mS/cm and dbar)."""
    gsw = _gsw()
    c = 10.0 * np.asarray(conductivity_spm, dtype=float)
    return np.asarray(gsw.SP_from_C(c, temperature_c, pa_to_dbar(np.asarray(pressure_pa))),
                      dtype=float)


def insitu_density(temperature_c, salinity_psu, pressure_pa, longitude_deg=None,
                   latitude_deg=None, reference_pressure_pa: float | None = None) -> np.ndarray:
    """In-situ density rho [kg/m^3] by TEOS-10.

    Parameters
    ----------
    temperature_c : array
        In-situ temperature [deg C] (ITS-90).
    salinity_psu : array
        Practical salinity [-].
    pressure_pa : array
        Gauge (sea) pressure [Pa].
    longitude_deg, latitude_deg : array or float, optional
        Position [deg]; without it the reference salinity stands for SA (:data:`NO_POSITION`).
    reference_pressure_pa : float, optional
        Give it for the potential density referenced to that gauge pressure [Pa]
        (rho(SA, CT, p_ref); 0 for the surface) instead of the in-situ density.
    """
    gsw = _gsw()
    p = pa_to_dbar(np.asarray(pressure_pa, dtype=float))
    sp = np.asarray(salinity_psu, dtype=float)
    t = np.asarray(temperature_c, dtype=float)
    if longitude_deg is None or latitude_deg is None:
        sa = gsw.SR_from_SP(sp)
    else:
        sa = gsw.SA_from_SP(sp, p, longitude_deg, latitude_deg)
    ct = gsw.CT_from_t(sa, t, p)
    p_eval = p if reference_pressure_pa is None else pa_to_dbar(reference_pressure_pa)
    return np.asarray(gsw.rho(sa, ct, p_eval), dtype=float)


#: Most depth levels a density profile keeps (a CTD cast binned to 1 m over 11 km is 11000).
MAX_LEVELS = 20000


class DensityProfile:
    """In-situ density against depth, rho(z) [kg/m^3], for the model.

    Linear between the levels, held constant above the first and below the last; as a
    CasADi expression of a symbolic or numeric depth (:meth:`__call__`), so that the steady
    glide at a depth, both dynamics, the simulation and the cycle OCP (and generated C) see
    the same profile.

    Parameters
    ----------
    depth_m, density_kgm3 : array
        Levels [m] (any order, repeated depths averaged) and their densities [kg/m^3].
    source : str
        Where it comes from, for the JSON.
    """

    def __init__(self, depth_m, density_kgm3, source: str = ""):
        z = np.asarray(depth_m, dtype=float).ravel()
        r = np.asarray(density_kgm3, dtype=float).ravel()
        ok = np.isfinite(z) & np.isfinite(r)
        z, r = z[ok], r[ok]
        if z.size < 2 or np.ptp(z) <= 0:
            raise ValueError("a density profile needs at least two distinct depths")
        if np.any((r < 900.0) | (r > 1100.0)):
            raise ValueError(f"density {r[(r < 900) | (r > 1100)][0]:g} kg/m^3 outside "
                             "[900, 1100]")
        zs, inv = np.unique(z, return_inverse=True)
        rs = np.bincount(inv, weights=r) / np.bincount(inv)
        if zs.size > MAX_LEVELS:
            raise ValueError(f"{zs.size} depth levels; at most {MAX_LEVELS}")
        self.depth, self.density, self.source = zs, rs, source
        self._f = ca.interpolant("rho_of_z", "linear", [zs.tolist()], rs.tolist())

    @property
    def key(self) -> tuple:
        """Identity of the profile's data (for caches of functions built on it)."""
        return ("profile", hash(self.depth.tobytes()), hash(self.density.tobytes()))

    def __call__(self, depth):
        """rho(z) [kg/m^3] at depth z [m] (CasADi expression, or a float for a number)."""
        z = ca.fmin(ca.fmax(depth, float(self.depth[0])), float(self.depth[-1]))
        out = self._f(z)
        return float(out) if isinstance(depth, int | float) else out

    def summary(self) -> dict[str, object]:
        """The profile for the JSON: source, depth range [m], density range [kg/m^3]."""
        return {"source": self.source, "levels": int(self.depth.size),
                "depth_range_m": [float(self.depth[0]), float(self.depth[-1])],
                "density_range_kgm3": [float(self.density.min()), float(self.density.max())]}
