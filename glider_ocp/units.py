"""Unit conversions, used only at the edges (files, CLI, plots).

Everything inside the package is SI with angles in radians. Knots, degrees, litres, cubic
centimetres, bar and decibar appear only where values enter or leave, and they pass through
the functions of this module.
"""

from __future__ import annotations

import math

#: Standard gravity [m/s^2].
G0 = 9.80665
#: One international knot [m/s] (1852 m per hour).
KNOT = 1852.0 / 3600.0
#: One litre [m^3].
LITRE = 1.0e-3
#: One cubic centimetre [m^3].
CC = 1.0e-6
#: One bar [Pa].
BAR = 1.0e5
#: One decibar [Pa].
DBAR = 1.0e4
#: One inch [m].
INCH = 0.0254


def kn_to_mps(v_kn: float) -> float:
    """Speed in knots to m/s."""
    return v_kn * KNOT


def mps_to_kn(v_mps: float) -> float:
    """Speed in m/s to knots."""
    return v_mps / KNOT


def deg_to_rad(a_deg: float) -> float:
    """Angle in degrees to radians."""
    return a_deg * math.pi / 180.0


def rad_to_deg(a_rad: float) -> float:
    """Angle in radians to degrees."""
    return a_rad * 180.0 / math.pi


def l_to_m3(v_l: float) -> float:
    """Volume in litres to m^3."""
    return v_l * LITRE


def m3_to_l(v_m3: float) -> float:
    """Volume in m^3 to litres."""
    return v_m3 / LITRE


def cc_to_m3(v_cc: float) -> float:
    """Volume in cubic centimetres to m^3."""
    return v_cc * CC


def m3_to_cc(v_m3: float) -> float:
    """Volume in m^3 to cubic centimetres."""
    return v_m3 / CC


def bar_to_pa(p_bar: float) -> float:
    """Pressure in bar to Pa."""
    return p_bar * BAR


def dbar_to_pa(p_dbar: float) -> float:
    """Pressure in decibar to Pa."""
    return p_dbar * DBAR


#: Suffix of a key name -> factor that turns the value into SI (angles into radians).
#: Used by the vehicle loader, so that a key's unit is read from its name, once.
SUFFIX_TO_SI: dict[str, float] = {
    "_deg": math.pi / 180.0,
    "_deg_per_s": math.pi / 180.0,
    "_per_deg": 180.0 / math.pi,
    "_per_deg2": (180.0 / math.pi) ** 2,
    "_l": LITRE,
    "_cc": CC,
    "_cc_per_s": CC,
    "_kn": KNOT,
    "_mm": 1.0e-3,
    "_bar": BAR,
    "_dbar": DBAR,
}


def to_si(key: str, value: float) -> float:
    """Convert ``value`` of a key whose name ends in a unit suffix to SI (radians for angles)."""
    for suffix in sorted(SUFFIX_TO_SI, key=len, reverse=True):
        if key.endswith(suffix):
            return value * SUFFIX_TO_SI[suffix]
    return value
