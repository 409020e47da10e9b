"""Named variables: states, controls and parameters with units, bounds and scales.

A :class:`VarSet` is an ordered collection of :class:`Var`. It creates CasADi symbols whose
elements are reached by attribute (``x.V``), packs and unpacks numeric vectors, and gives the
bound and scale vectors that transcriptions and solvers need. The same names label plot axes
and output columns, so a quantity is named once.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, replace
from types import SimpleNamespace

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Var:
    """One named scalar quantity.

    Parameters
    ----------
    name : str
        Identifier, also the output column stem.
    unit : str
        SI unit of the internal value (radians for angles).
    lower, upper : float
        Bounds in SI units (``-inf``/``inf`` when free).
    scale : float
        Nominal magnitude; optimisers work with ``value / scale``.
    description : str
        One line for docs and plot labels.
    """

    name: str
    unit: str = "-"
    lower: float = -np.inf
    upper: float = np.inf
    scale: float = 1.0
    description: str = ""

    @property
    def label(self) -> str:
        """Axis label, e.g. ``"V [m/s]"``."""
        return f"{self.name} [{self.unit}]"


class VarSet:
    """Ordered, named collection of scalar variables."""

    def __init__(self, variables: Iterable[Var]):
        self._vars: tuple[Var, ...] = tuple(variables)
        names = [v.name for v in self._vars]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate variable names in {names}")
        self._index = {n: i for i, n in enumerate(names)}

    def __len__(self) -> int:
        return len(self._vars)

    def __iter__(self) -> Iterator[Var]:
        return iter(self._vars)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def __getitem__(self, name: str) -> Var:
        return self._vars[self._index[name]]

    @property
    def names(self) -> list[str]:
        return [v.name for v in self._vars]

    def index(self, name: str) -> int:
        """Position of ``name`` in the packed vector."""
        return self._index[name]

    def with_bounds(self, **bounds: tuple[float, float]) -> VarSet:
        """A copy with some bounds replaced, ``name=(lower, upper)``."""
        out = []
        for v in self._vars:
            if v.name in bounds:
                lo, hi = bounds[v.name]
                v = replace(v, lower=lo, upper=hi)
            out.append(v)
        return VarSet(out)

    # -- symbols -------------------------------------------------------------------------
    def sym(self, prefix: str = "", kind: type = ca.SX) -> tuple[ca.SX, SimpleNamespace]:
        """A column symbol and a namespace whose attributes are its named elements."""
        vec = kind.sym(prefix or "v", len(self))
        return vec, self.split(vec)

    def split(self, vec) -> SimpleNamespace:
        """Namespace view of a column (symbolic or numeric) by variable name."""
        return SimpleNamespace(**{v.name: vec[i] for i, v in enumerate(self._vars)})

    def stack(self, values: Mapping[str, object] | SimpleNamespace):
        """Stack named entries (symbolic or numeric) into one column in this set's order."""
        d = vars(values) if isinstance(values, SimpleNamespace) else values
        missing = [n for n in self.names if n not in d]
        if missing:
            raise KeyError(f"missing entries {missing}")
        return ca.vertcat(*[d[n] for n in self.names])

    # -- numbers -------------------------------------------------------------------------
    def pack(self, values: Mapping[str, float]) -> np.ndarray:
        """Numeric vector from a name -> value mapping (all names required)."""
        return np.array([float(values[n]) for n in self.names])

    def unpack(self, vec) -> dict[str, float]:
        """Name -> value mapping from a numeric vector."""
        arr = np.asarray(vec, dtype=float).ravel()
        return {n: float(arr[i]) for i, n in enumerate(self.names)}

    @property
    def lower(self) -> np.ndarray:
        return np.array([v.lower for v in self._vars])

    @property
    def upper(self) -> np.ndarray:
        return np.array([v.upper for v in self._vars])

    @property
    def scale(self) -> np.ndarray:
        return np.array([v.scale for v in self._vars])
