"""Benchmark: calibration on the full Slocum DVL record, glider_ocp against gliderflight.

Both calibrate the drag coefficient and the buoyancy trim (glider_ocp: Cd0 and
volume_offset; gliderflight: Cd0 and m_g at fixed V_g, the same degree of freedom) on the
depth rate only, over the same used samples (glider_ocp's exclusion rules), from the vehicle
file's starting values, and are compared with the DVL speed. gliderflight is an optional
benchmark dependency (``pip install gliderflight``): without it that half is skipped.

What is timed is the fit call a user makes, after the record is loaded:

* glider_ocp: the whole ``calibrate(...)`` call -- exclusion rules, the fit, standard
  errors and the model over the whole record. **cold** includes building the CasADi
  kernel (the first fit of a vehicle/parameter set in a process; ``clear_solver_cache()``
  before each repeat); **warm** reuses it: a re-fit of the same record, and a second record
  (the first 60 % of the same one, a different sample count).
* gliderflight: ``SteadyStateCalibrate.calibrate("Cd0", "mg")`` only (its model set-up and the
  final ``solve()`` are not timed); it has no build step, its first and later calls are
  both shown.

Figures are medians over ``--repeat`` runs (default 5); the machine's load matters, so the
two packages are timed in the same process, interleaved.

Any record the package reads can stand in for the comet one (``--data FILE ...``: e.g. the
2019 Slocum dbd record in ``tests/data/real/slocum_comet_2019``, which has no DVL: the
comparison is then on the depth rate alone, over the same samples and the same TEOS-10
density).

Run: ``python scripts/bench_fit.py [--repeat N] [--data FILE ...]``
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from glider_ocp import GliderModel, load_vehicle
from glider_ocp.calibration import calibrate, clear_solver_cache, load_comet_dvl, usage_mask
from glider_ocp.calibration.formats import read_record

FIT = "Cd0,volume_offset"


def _head(rec, frac=0.6):
    """The first ``frac`` of a record as a record of its own."""
    m = int(len(rec) * frac)
    cut = {f.name: (getattr(rec, f.name)[:m] if isinstance(getattr(rec, f.name), np.ndarray)
                    else getattr(rec, f.name)) for f in dataclasses.fields(rec)}
    return dataclasses.replace(rec, **cut)


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _gliderflight(rec, model):
    import gliderflight

    used, _ = usage_mask(rec)
    v = model.values
    gm = gliderflight.SteadyStateCalibrate(rho0=float(np.mean(rec.density)))
    gm.define(Cd0=v["Cd0"], mg=v["mass"], Vg=v["mass"] / v["rho"], ah=v["ah"],
              Cd1_hull=v["Cd1_hull"], S=v["reference_area"], AR=v["aspect_ratio"],
              Omega=v["wing_sweep"], eOsborne=v["oswald_e"], epsilon=v["hull_compressibility"])
    gm.set_input_data(rec.time, rec.pressure / 1e5, rec.pitch, rec.buoyancy_change * 1e6,
                      rec.density, dhdt=-rec.depth_rate)
    gm.OR(~used)
    return gm, used


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--data", nargs="+", default=None, help="a record of any readable format")
    args = ap.parse_args()
    rec = read_record(args.data) if args.data else load_comet_dvl()
    rec2 = _head(rec)
    model = GliderModel(load_vehicle("slocum_g2"))
    try:
        import gliderflight  # noqa: F401
        have_gf = True
    except ImportError:
        have_gf = False

    cold, warm, warm2, gf_first, gf = [], [], [], [], []
    for i in range(args.repeat):
        clear_solver_cache()
        t, res = _timed(lambda: calibrate(rec, model, FIT, use_speed=False))
        cold.append(t)
        warm.append(_timed(lambda: calibrate(rec, model, FIT, use_speed=False))[0])
        warm2.append(_timed(lambda: calibrate(rec2, model, FIT, use_speed=False))[0])
        if have_gf:
            gm, used = _gliderflight(rec, model)
            t, r = _timed(lambda gm=gm: gm.calibrate("Cd0", "mg"))
            (gf_first if i == 0 else gf).append(t)
            gf.append(_timed(lambda gm=gm: gm.calibrate("Cd0", "mg"))[0])
    med = {k: 1e3 * float(np.median(v)) for k, v in
           (("cold", cold), ("warm", warm), ("warm2", warm2), ("gf", gf))}
    print(f"glider_ocp   cold (build included)    : {med['cold']:7.1f} ms  (median of "
          f"{args.repeat}; first ever call in this process {cold[0] * 1e3:.1f} ms)")
    print(f"glider_ocp   warm (re-fit, same record): {med['warm']:7.1f} ms")
    print(f"glider_ocp   warm (second record, {len(rec2)} rows, "
          f"{int(usage_mask(rec2)[0].sum())} used): {med['warm2']:7.1f} ms")
    spd = "none" if res.rms_speed is None else f"{res.rms_speed:.4f} m/s"
    print(f"             Cd0 = {res.values[0]:.4f}  volume_offset = {res.values[1] * 1e6:.1f} "
          f"cc  RMS w = {res.rms_w:.4f} m/s  RMS speed vs DVL = {spd}  "
          f"({int(res.used.sum())} samples, {res.iterations} LM iterations)")
    if not have_gf:
        print("gliderflight: not installed (pip install gliderflight); comparison skipped")
        return
    m = gm.solve()
    rms_w = float(np.sqrt(np.mean((m.w - (-rec.depth_rate))[used] ** 2)))
    ours_w = float(np.sqrt(np.nanmean((res.w_model - res.w_measured)[used] ** 2)))
    if rec.has_speed:
        ok = used & np.isfinite(rec.speed)
        rms_u = float(np.sqrt(np.mean((m.U - rec.speed)[ok] ** 2)))
        speed_line = f"RMS speed vs DVL = {rms_u:.4f} m/s"
        diff = f"RMS speed difference {res.rms_speed - rms_u:+.4f} m/s (target <= 0)"
    else:
        speed_line = "no speed sensor"
        diff = f"RMS w on the same samples {ours_w - rms_w:+.4f} m/s (target <= 0)"
    print(f"gliderflight calibrate                : {med['gf']:7.1f} ms  (first call "
          f"{gf_first[0] * 1e3:.1f} ms)  Cd0 = {r['Cd0']:.4f}  mg = {r['mg']:.3f} kg  "
          f"RMS w = {rms_w:.4f} m/s  {speed_line}")
    print(f"speed-up     cold {med['gf'] / med['cold']:.1f}x, warm {med['gf'] / med['warm']:.1f}x,"
          f" second record {med['gf'] / med['warm2']:.1f}x (target >= 10x); {diff}")


if __name__ == "__main__":
    main()
