"""The speed estimates' masks on the bundled Slocum record: the dynamic estimate is not read
where the glider floats at the surface, and is unchanged where it flies."""

from __future__ import annotations

import numpy as np
import pytest

from glider_ocp import GliderModel, load_vehicle
from glider_ocp.calibration import load_comet_dvl, reconstruct_speed
from glider_ocp.calibration.speed import SURFACE_DEPTH


@pytest.fixture(scope="module")
def comet():
    model = GliderModel(load_vehicle("slocum_g2"))
    rec = load_comet_dvl()
    masked = reconstruct_speed(rec, model)
    raw = reconstruct_speed(rec, model, surface_depth=-np.inf)  # no surface mask
    return rec, masked, raw


def test_the_dynamic_estimate_is_masked_where_the_glider_floats(comet):
    rec, sp, raw = comet
    # floating, by the record alone: within half a metre of the surface, the engine pumped
    # to its light end (+231 cc) and the nose down: no glide can hold that
    light_end = 0.9 * np.nanmax(rec.buoyancy_change)
    floating = (rec.depth < 0.5) & (rec.buoyancy_change > light_end) & (rec.pitch < 0)
    assert floating.sum() > 1000
    assert np.isnan(sp.dynamic[floating]).all()
    # what it read there before: about 0.13 m/s of rising through still water
    assert np.nanmedian(raw.dynamic[floating]) == pytest.approx(0.13, abs=0.02)
    # consistent with the other two estimates: no steady glide, eq. (15) at its small-pitch 0
    assert np.isnan(sp.steady[floating]).all()
    assert (sp.eq15[floating] == 0).mean() > 0.95


def test_the_dynamic_estimate_is_unchanged_where_the_glider_flies(comet):
    rec, sp, raw = comet
    kept = np.isfinite(sp.dynamic)
    assert np.array_equal(sp.dynamic[kept], raw.dynamic[kept])  # the same integration
    # every sample the DVL measured (it measures in flight) and every one below the
    # surface band keeps its estimate
    flying = np.isfinite(rec.speed) | (rec.depth >= SURFACE_DEPTH)
    assert kept[flying & rec.valid].all()
    # the other estimates are not touched by the dynamic one's mask
    assert np.array_equal(sp.steady, raw.steady, equal_nan=True)
    assert np.array_equal(sp.eq15, raw.eq15, equal_nan=True)
    assert sp.ok and sp.to_dict()["rms_vs_measured_mps"]["dynamic"] == pytest.approx(
        raw.to_dict()["rms_vs_measured_mps"]["dynamic"], rel=1e-12)
