"""Hydrodynamic coefficients fitted to a force table (towing tank or CFD).

A :class:`ForceTable` holds measured or computed drag and lift over speed and angle of
attack; :func:`fit_coefficients` fits any family's named coefficients of
:class:`glider_ocp.hydro.HydroModel` to it by least squares (IPOPT).
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import SimpleNamespace

import casadi as ca
import numpy as np

from ..errors import InputError
from ..hydro import HydroModel
from ..solvers import QUIET


@dataclass(frozen=True)
class ForceTable:
    """Measured or computed (CFD) forces: speed [m/s], alpha [rad], drag [N], lift [N]."""

    speed: np.ndarray
    alpha: np.ndarray
    drag: np.ndarray
    lift: np.ndarray | None = None

    @classmethod
    def from_csv(cls, path: str) -> ForceTable:
        """Read ``speed_mps, drag_n`` and optionally ``aoa_deg`` and ``lift_n`` columns.

        Raises
        ------
        InputError
            An unreadable file, no rows, a missing column or a value that is no number.
        """
        try:
            with open(path, newline="", encoding="utf-8") as fh:
                rows = list(csv.DictReader(fh))
        except OSError as exc:
            raise InputError(f"{path}: cannot read: {exc}") from None
        if not rows:
            raise InputError(f"{path}: no data rows")
        cols = rows[0].keys()
        for need in ("speed_mps", "drag_n"):
            if need not in cols:
                raise InputError(f"{path}: column {need} missing; have {', '.join(cols)}")

        def col(name, default=None):
            out = []
            for i, r in enumerate(rows, start=2):
                raw = r.get(name, default)
                try:
                    out.append(float(raw))
                except (TypeError, ValueError):
                    raise InputError(
                        f"{path}: line {i}: {name} = {raw!r}: must be a number") from None
            return np.array(out)

        alpha = np.deg2rad(col("aoa_deg", 0.0)) if "aoa_deg" in cols else np.zeros(len(rows))
        lift = col("lift_n") if "lift_n" in cols else None
        return cls(col("speed_mps"), alpha, col("drag_n"), lift)


def fit_coefficients(model: HydroModel, params: Mapping[str, float], table: ForceTable,
                     names: Sequence[str]) -> dict[str, float]:
    """Least-squares fit of the named SI coefficients to a force table, by IPOPT.

    Minimises sum((D - D_meas)^2 + (L - L_meas)^2) / sum(D_meas^2 + L_meas^2), the lift
    term only where the table has lift. Other parameters stay at ``params``. IPOPT runs
    with :data:`glider_ocp.solvers.QUIET` from the magnitudes of the ``params`` values (1
    where a value is 0), the unknowns scaled by them.

    Raises
    ------
    InputError
        A name that is not a parameter, or IPOPT not converging.
    """
    unknown = [n for n in names if n not in params]
    if unknown:
        raise InputError(f"fit: {', '.join(unknown)}: not a parameter of this family; have "
                         f"{', '.join(sorted(params))}")
    z = ca.SX.sym("z", len(names))
    scale = np.array([abs(params[n]) or 1.0 for n in names])
    p = SimpleNamespace(**{k: float(v) for k, v in params.items()})
    for i, n in enumerate(names):
        setattr(p, n, z[i] * scale[i])
    L, D = model.lift_drag(p, ca.DM(table.speed), ca.DM(table.alpha))
    res = D - table.drag
    norm = float(np.sum(table.drag**2))
    if table.lift is not None:
        res = ca.vertcat(res, L - table.lift)
        norm += float(np.sum(table.lift**2))
    solver = ca.nlpsol("fit", "ipopt", {"x": z, "f": ca.sumsqr(res) / norm}, QUIET.options())
    sol = solver(x0=np.ones(len(names)))
    if not solver.stats()["success"]:
        raise InputError(f"fit of {', '.join(names)} did not converge: "
                         f"{solver.stats()['return_status']}")
    zopt = np.array(sol["x"]).ravel() * scale
    return dict(zip(names, map(float, zopt), strict=True))
