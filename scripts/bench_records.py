"""Benchmark: reading real glider files and calibrating on them.

* the five Seaglider SG005 basestation dives (``tests/data/real/seaglider_sg005``, to
  829 dbar): reading them into one record (netCDF, unit checks, TEOS-10 density), the
  vehicle of their constants, one fit on all five and one fit per dive (the issue's target:
  reading and calibrating five dives per dive in at most 2 s), with each fit's RMS against
  the basestation's own flight-model speed (target <= 0.03 m/s);
* the 2019 Slocum dbd + ebd record: reading it through dbdreader (when installed).

Figures are medians over ``--repeat`` runs; the first run (CasADi kernels built) is shown
apart.

Run: ``python scripts/bench_records.py [--repeat N]``
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from glider_ocp import GliderModel
from glider_ocp.calibration import calibrate, clear_solver_cache
from glider_ocp.calibration.formats import read_record
from glider_ocp.calibration.vehicles import vehicle_from_record

REAL = Path(__file__).resolve().parents[1] / "tests" / "data" / "real"


def per_dive(rec, model):
    """One fit per dive (the record's samples of that dive only)."""
    out = {}
    for d in np.unique(rec.dive[rec.valid]):
        sub = dataclasses.replace(rec, valid=rec.valid & (rec.dive == d))
        out[int(d)] = calibrate(sub, model)
    return out


def once():
    t0 = time.perf_counter()
    rec = read_record(str(REAL / "seaglider_sg005" / "p*.nc"))
    t_read = time.perf_counter() - t0
    model = GliderModel(vehicle_from_record(rec)[1])
    t1 = time.perf_counter()
    whole = calibrate(rec, model)
    t_fit = time.perf_counter() - t1
    t2 = time.perf_counter()
    dives = per_dive(rec, model)
    t_dives = time.perf_counter() - t2
    return t_read, t_fit, t_dives, time.perf_counter() - t0, whole, dives


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    clear_solver_cache()
    first = once()
    runs = [once() for _ in range(args.repeat)]
    med = [float(np.median([r[i] for r in runs])) for i in range(4)]
    whole, dives = runs[-1][4], runs[-1][5]
    print(f"SG005, 5 basestation dives: read {med[0] * 1e3:.0f} ms, fit on all "
          f"{med[1] * 1e3:.0f} ms, a fit per dive {med[2] * 1e3:.0f} ms; total "
          f"{med[3]:.2f} s (target <= 2 s; first run with the kernels built {first[3]:.2f} s)")
    print(f"  all dives: {whole.status}, b = {whole.values[0]:.5f}, RMS speed against the "
          f"basestation's {whole.rms_speed:.4f} m/s (dives "
          f"{whole.per_direction['dive']['rms_speed_mps']:.4f}, climbs "
          f"{whole.per_direction['climb']['rms_speed_mps']:.4f}; target <= 0.03)")
    # the basestation's own flight model against the measured depth rate, on the same samples
    import xarray as xr

    files = sorted((REAL / "seaglider_sg005").glob("p*.nc"))
    vs = np.concatenate([xr.open_dataset(f, decode_times=False)["vert_speed"].values
                         for f in files]) / -100.0  # cm/s up -> m/s down
    pitch = read_record(files).pitch
    u = whole.used & np.isfinite(vs)
    for name, s in (("all", u), ("dives", u & (pitch < 0)), ("climbs", u & (pitch > 0))):
        ours = float(np.sqrt(np.mean((whole.w_model - whole.w_measured)[s] ** 2)))
        base = float(np.sqrt(np.mean((vs - whole.w_measured)[s] ** 2)))
        print(f"  RMS depth rate against the measured, {name}: this fit {ours:.4f} m/s, the "
              f"basestation's own model {base:.4f} m/s")
    for d, r in dives.items():
        print(f"  dive {d}: {r.status:12s} b = {r.values[0]:.5f} +- {r.std_errors[0]:.5f}, "
              f"volume offset {r.values[1] * 1e6:+7.1f} cc, RMS speed {r.rms_speed:.4f} m/s")
    try:
        import dbdreader  # noqa: F401
    except ImportError:
        print("Slocum dbd: dbdreader not installed (pip install '.[data]'); skipped")
        return
    dbd = REAL / "slocum_comet_2019" / "comet-2019-218-00-034.dbd"
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        rec = read_record(dbd)
        times.append(time.perf_counter() - t0)
    print(f"Slocum dbd + ebd ({len(rec)} samples, {np.unique(rec.dive).size} yos): read "
          f"{np.median(times) * 1e3:.0f} ms")


if __name__ == "__main__":
    main()
