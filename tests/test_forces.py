"""Force-table fits of the hydrodynamic coefficients (glider_ocp.calibration.forces)."""

from __future__ import annotations

import numpy as np
import pytest

from glider_ocp import GliderModel, load_vehicle
from glider_ocp.calibration.forces import ForceTable, fit_coefficients
from glider_ocp.errors import InputError


def test_fit_recovers_coefficients_from_a_cfd_table(tmp_path):
    """Synthetic CFD table from known K's with 1 % noise; the fit recovers them."""
    rng = np.random.default_rng(1)
    V = np.repeat(np.linspace(0.2, 1.1, 10), 4)
    a = np.tile(np.deg2rad([0.0, 2.0, 5.0, 10.0]), 10)
    K_D0, K_D, K_L = 5.4, 130.0, 480.0
    D = (K_D0 + K_D * a**2) * V**2 * (1 + 0.01 * rng.standard_normal(V.size))
    L = K_L * a * V**2 * (1 + 0.01 * rng.standard_normal(V.size))
    path = tmp_path / "cfd.csv"
    rows = "\n".join(f"{v},{np.rad2deg(x)},{d},{lift}" for v, x, d, lift in zip(V, a, D, L,
                                                                                strict=True))
    path.write_text("speed_mps,aoa_deg,drag_n,lift_n\n" + rows + "\n")
    table = ForceTable.from_csv(str(path))
    m = GliderModel(load_vehicle("kiost_ug400"))
    fit = fit_coefficients(m.hydro, {**m.values, "K_D0": 3.0, "K_D": 50.0, "K_L": 300.0}, table,
                           ["K_D0", "K_D", "K_L"])
    assert fit["K_D0"] == pytest.approx(K_D0, rel=0.01)
    assert fit["K_D"] == pytest.approx(K_D, rel=0.05)
    assert fit["K_L"] == pytest.approx(K_L, rel=0.01)


def test_force_table_bad_file(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("speed_mps,lift_n\n1,2\n")
    with pytest.raises(InputError, match="column drag_n missing"):
        ForceTable.from_csv(str(p))
    p.write_text("speed_mps,drag_n\n1,abc\n")
    with pytest.raises(InputError, match="line 2: drag_n = 'abc'"):
        ForceTable.from_csv(str(p))
