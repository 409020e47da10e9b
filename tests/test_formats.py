"""Readers of real glider files (OG1, Seaglider basestation, Slocum dbd), TEOS-10 density and
the unit checks, against the files' own independent numbers (tests/data/real/README.md)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from glider_ocp import seawater
from glider_ocp.calibration.formats import read_record, sniff
from glider_ocp.errors import InputError

xr = pytest.importorskip("xarray")
pytest.importorskip("netCDF4")

REAL = Path(__file__).parent / "data" / "real"
SG = REAL / "seaglider_sg005"
SG_FILES = sorted(SG.glob("p*.nc"))
OG1 = REAL / "og1" / "og1_seaglider_demo.nc"
DBD = REAL / "slocum_comet_2019" / "comet-2019-218-00-034.dbd"


@pytest.fixture(scope="module")
def sg_record():
    return read_record(str(SG / "p*.nc"))


def _file_var(name):
    out = []
    for f in SG_FILES:
        with xr.open_dataset(f, decode_times=False) as ds:
            out.append(np.asarray(ds[name].values, float))
    return np.concatenate(out)


def test_basestation_dives_make_one_record_with_a_dive_number_per_sample(sg_record):
    rec = sg_record
    assert sorted(np.unique(rec.dive)) == [1, 2, 3, 4, 5]  # each file's dive_number
    assert np.all(np.diff(rec.time[rec.valid]) > 0)
    # depth from the CTD pressure against the basestation's own depth (its latitude's g and
    # a density profile): within 1 % at 800 m
    depth = _file_var("depth")
    ok = rec.valid & np.isfinite(depth) & (depth > 100)
    assert np.max(np.abs(rec.depth[ok] / depth[ok] - 1.0)) < 0.01
    assert 800 < np.max(rec.depth) < 870


def test_basestation_units_are_read_from_the_file_and_its_traps_corrected(sg_record):
    rec = sg_record
    # speed in cm/s in the file: the record holds m/s, exactly the file's values / 100
    sp = _file_var("speed") / 100.0
    both = np.isfinite(rec.speed) & np.isfinite(sp)
    assert both.sum() > 1000
    assert np.allclose(rec.speed[both], sp[both], rtol=0, atol=1e-12)
    assert rec.speed_source.startswith("Seaglider basestation")
    # sg_cal_volmax is labelled m^3 but holds 51459 cc; sg_cal_mass in kg
    assert rec.constants["volmax_m3"] == pytest.approx(0.051459)
    assert rec.constants["mass_kg"] == pytest.approx(52.277)
    assert any("sg_cal_volmax" in n for n in rec.notes)
    # pitch in degrees in the file, radians in the record
    pitch = _file_var("eng_pitchAng")
    assert np.allclose(rec.pitch, np.radians(pitch), equal_nan=True)


def test_teos10_density_reproduces_the_basestation_potential_density(sg_record):
    """The basestation's ``density`` is a potential density (its comment says so, ref 0 dbar):
    our TEOS-10 pipeline at p_ref = 0 reproduces it to 0.02 kg/m^3 (EOS-80 vs TEOS-10), and
    the in-situ density the record uses is heavier by the compression (about 4 kg/m^3 at
    800 dbar), which is why the reader does not take the file's density as in-situ."""
    rec = sg_record
    pot_file = _file_var("density")
    pot = seawater.insitu_density(rec.temperature, rec.salinity, rec.pressure,
                                  reference_pressure_pa=0.0)
    ok = rec.valid & np.isfinite(pot_file) & np.isfinite(pot)
    assert ok.sum() > 1000
    assert np.max(np.abs(pot[ok] - pot_file[ok])) < 0.02
    deep = ok & (rec.depth > 700)
    assert 3.0 < np.median(rec.density[deep] - pot_file[deep]) < 4.5
    assert rec.density_source.startswith("TEOS-10")


def test_og1_without_vbd_is_named_and_refused(tmp_path):
    with pytest.raises(InputError, match=r"og1_seaglider_demo.nc has no VBD_CC: it cannot be "
                                         r"calibrated; speed reconstruction by eq. \(15\) only"):
        read_record(OG1)


def _og1_file(path: Path, speed_units="m s-1", speed_scale=1.0, pres_units="dbar",
              density=None, density_units="kg m-3"):
    """A small OG1.0 file (from the real one's first dive) with VBD_CC and chosen labels."""
    with xr.open_dataset(OG1, decode_times=False) as src:
        ds = src[["TIME", "PRES", "PITCH", "TEMP", "PSAL", "GLIDE_SPEED", "LATITUDE",
                  "LONGITUDE", "divenum"]].load()
    ds.attrs["Conventions"] = "CF-1.10,OG-1.0"
    n = ds.sizes["N_MEASUREMENTS"]
    ds["VBD_CC"] = ("N_MEASUREMENTS", np.where(np.gradient(ds.PRES.values) > 0, -200.0, 200.0),
                    {"units": "cm^3"})
    ds["GLIDE_SPEED"] = ds.GLIDE_SPEED * speed_scale
    ds["GLIDE_SPEED"].attrs["units"] = speed_units
    ds["PRES"].attrs["units"] = pres_units
    if density is not None:
        ds["DENSITY"] = ("N_MEASUREMENTS", np.full(n, density), {"units": density_units})
        ds = ds.drop_vars(["TEMP", "PSAL"])
    ds.to_netcdf(path)
    return path


def test_og1_speed_in_cm_s_labelled_m_s_is_corrected_with_a_note(tmp_path):
    good = read_record(_og1_file(tmp_path / "a.nc"))
    bad = read_record(_og1_file(tmp_path / "b.nc", speed_units="m s-1", speed_scale=100.0))
    both = np.isfinite(good.speed)
    assert both.sum() > 100
    assert np.allclose(bad.speed[both], good.speed[both])
    assert any("GLIDE_SPEED" in n and "cm/s" in n for n in bad.notes)
    assert not any("GLIDE_SPEED" in n for n in good.notes)
    # the file's TIME is in nanoseconds since a date: the record is in unix seconds
    assert good.time[0] == pytest.approx(1280410264.0, abs=3600 * 24)
    assert good.format == "og1" and good.dive.min() >= 1


def test_density_labels_that_contradict_the_values(tmp_path):
    r = read_record(_og1_file(tmp_path / "d.nc", density=1.0265, density_units="kg m-3"))
    assert np.allclose(r.density, 1026.5)
    assert any("DENSITY" in n for n in r.notes)
    with pytest.raises(InputError, match="DENSITY"):
        read_record(_og1_file(tmp_path / "e.nc", density=55.0, density_units="kg m-3"))
    with pytest.raises(InputError, match=r"PRES has units 'furlongs'"):
        read_record(_og1_file(tmp_path / "f.nc", pres_units="furlongs"))


def test_format_is_chosen_by_content_not_name(tmp_path):
    disguised = tmp_path / "record.csv"
    shutil.copy(SG_FILES[0], disguised)
    assert sniff(disguised) == "netcdf"
    assert read_record(disguised).format == "seaglider_basestation"
    csv = tmp_path / "record.nc"
    csv.write_text("time_s,depth_m,pitch_deg,buoyancy_change_cc,density_kgm3\n"
                   + "".join(f"{i},{min(i, 40 - i) * 0.2:.3f},{-20 if i < 20 else 20},"
                             f"{-100 if i < 20 else 100},1025\n" for i in range(40)))
    assert sniff(csv) == "csv"
    assert read_record(csv).format == "csv"


def test_slocum_dbd_with_its_science_file_and_cache():
    pytest.importorskip("dbdreader")
    rec = read_record(DBD)
    assert rec.format == "slocum_dbd"
    # m_pressure in bar, m_pitch in rad (dbdreader's units): the depth reaches the glider's
    # own m_depth (36.8 m) and the pitch stays within +-41 deg
    assert 35.5 < np.max(rec.depth) < 38.0
    assert 30 < np.degrees(np.max(np.abs(rec.pitch))) < 45
    # TEOS-10 from the science CTD (15.8-18.1 deg C, Baltic-like salinity)
    assert 1015 < np.min(rec.density) <= np.max(rec.density) < 1030
    assert rec.density_source.startswith("TEOS-10")
    assert np.unique(rec.dive).size > 5  # yos numbered from the surfacings
    with pytest.raises(InputError, match="cac"):
        read_record(DBD, cac="/nonexistent/cac")


def test_fit_on_basestation_dives_against_the_basestation_flight_model(tmp_path):
    """The issue's figure: on the 5 basestation dives (to 829 dbar) with TEOS-10 density,
    the fit's speed is within 0.03 m/s RMS of the basestation's own flight model, dives and
    climbs each."""
    from glider_ocp.app.cli import main

    assert main(["--vehicle", "seaglider_sg542", "--json", "fit", "--data",
                 *map(str, SG_FILES)]) == 0
    # the same through the Python API, to read the numbers
    from glider_ocp.calibration import calibrate
    from glider_ocp.model import GliderModel
    from glider_ocp.vehicle import load_vehicle

    res = calibrate(read_record(SG_FILES), GliderModel(load_vehicle("seaglider_sg542")))
    d = json.loads(json.dumps(res.to_dict(), default=float))
    assert d["status"] == "ok"
    for side in ("dive", "climb"):
        assert d[side]["rms_speed_mps"] < 0.03
    assert math.isfinite(d["rms_speed_mps"])
