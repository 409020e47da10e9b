"""The glider model: a vehicle's parameters as named CasADi symbols and its force model.

:class:`GliderModel` resolves what a vehicle file leaves to estimation (added masses), and
exposes every SI parameter as a :class:`~glider_ocp.variables.VarSet`, so that every solver
built on it takes parameter values at solve time and every name can be a sensitivity
parameter.
"""

from __future__ import annotations

from functools import cached_property
from types import SimpleNamespace

import numpy as np

from .hydro import HydroModel, estimate_added_mass, quadratic_equivalent
from .variables import Var, VarSet
from .vehicle import FIELDS, Vehicle


class GliderModel:
    """A vehicle with resolved parameters and its hydrodynamic family.

    Attributes
    ----------
    vehicle : Vehicle
    hydro : HydroModel
    params : VarSet
        Every SI parameter (names of :attr:`Vehicle.si`, units SI).
    p0 : numpy.ndarray
        Their values, in the order of ``params``.
    sources : dict
        ``"file"`` or ``"derived"`` for each parameter.
    """

    def __init__(self, vehicle: Vehicle):
        self.vehicle = vehicle
        self.hydro = HydroModel(vehicle.family)
        values = dict(vehicle.si)
        self.sources = {k: "file" for k in values}
        est = estimate_added_mass(vehicle)
        for k, v in est.items():
            if values[k] < 0:
                values[k] = v
                self.sources[k] = "derived (Lamb's factors and wing strip theory)"
        units = {f.si_name: f.si_unit for f in FIELDS.values()}
        self.params = VarSet(Var(k, units.get(k, "-"), scale=abs(v) if v else 1.0)
                             for k, v in values.items())
        self.p0 = self.params.pack(values)

    @property
    def values(self) -> dict[str, float]:
        """Parameter name -> SI value."""
        return self.params.unpack(self.p0)

    def numeric(self, p: np.ndarray | None = None) -> SimpleNamespace:
        """Parameter namespace with numbers (``p`` defaults to :attr:`p0`)."""
        return SimpleNamespace(**self.params.unpack(self.p0 if p is None else p))

    def pvec(self, **changes: float) -> np.ndarray:
        """Parameter vector with some SI values changed by name."""
        vals = self.values
        for k, v in changes.items():
            if k not in vals:
                raise KeyError(k)
            vals[k] = float(v)
        return self.params.pack(vals)

    @cached_property
    def design_speed(self) -> float:
        """Design speed through the water [m/s] used for quadratic equivalents."""
        return self.vehicle.si["design_speed"]

    def quadratic_coefficients(self, V: float | None = None) -> dict[str, float]:
        """Equivalent K coefficients [SI] at speed V (default: the design speed)."""
        V = self.design_speed if V is None else V
        K = quadratic_equivalent(self.hydro, self.numeric(), V)
        return {k: float(v) for k, v in K.items()}
