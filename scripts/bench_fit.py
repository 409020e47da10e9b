"""Benchmark: calibration on the full Slocum DVL record, glider_ocp against gliderflight.

Both calibrate the drag coefficient and the buoyancy trim (glider_ocp: Cd0 and
volume_offset; gliderflight: Cd0 and m_g at fixed V_g, the same degree of freedom) on the
depth rate only, over the same used samples (glider_ocp's exclusion rules), from the vehicle
file's starting values, and are compared with the DVL speed. gliderflight is an optional
benchmark dependency (``pip install gliderflight``): without it that half is skipped.

Run: ``python scripts/bench_fit.py``
"""

from __future__ import annotations

import time

import numpy as np

from glider_ocp import GliderModel, load_vehicle
from glider_ocp.calibration import calibrate, usage_mask
from glider_ocp.flightdata import load_comet_dvl


def main() -> None:
    rec = load_comet_dvl()
    model = GliderModel(load_vehicle("slocum_g2"))
    calibrate(rec, model, "Cd0,volume_offset", use_speed=False)  # warm-up (imports, plugins)
    t0 = time.perf_counter()
    res = calibrate(rec, model, "Cd0,volume_offset", use_speed=False)
    t_ours = time.perf_counter() - t0
    print(f"glider_ocp  : {t_ours * 1e3:8.1f} ms  Cd0 = {res.values[0]:.4f}  "
          f"volume_offset = {res.values[1] * 1e6:.1f} cc  RMS w = {res.rms_w:.4f} m/s  "
          f"RMS speed vs DVL = {res.rms_speed:.4f} m/s  ({int(res.used.sum())} samples)")
    try:
        import gliderflight
    except ImportError:
        print("gliderflight: not installed (pip install gliderflight); comparison skipped")
        return
    used, _ = usage_mask(rec)
    v = model.values
    gm = gliderflight.SteadyStateCalibrate(rho0=float(np.mean(rec.density)))
    gm.define(Cd0=v["Cd0"], mg=v["mass"], Vg=v["mass"] / v["rho"], ah=v["ah"],
              Cd1_hull=v["Cd1_hull"], S=v["reference_area"], AR=v["aspect_ratio"],
              Omega=v["wing_sweep"], eOsborne=v["oswald_e"], epsilon=v["hull_compressibility"])
    gm.set_input_data(rec.time, rec.pressure / 1e5, rec.pitch, rec.buoyancy_change * 1e6,
                      rec.density, dhdt=-rec.depth_rate)
    gm.OR(~used)
    t0 = time.perf_counter()
    r = gm.calibrate("Cd0", "mg")
    t_gf = time.perf_counter() - t0
    m = gm.solve()
    ok = used & np.isfinite(rec.speed)
    rms_u = float(np.sqrt(np.mean((m.U - rec.speed)[ok] ** 2)))
    rms_w = float(np.sqrt(np.mean((m.w - (-rec.depth_rate))[used] ** 2)))
    print(f"gliderflight: {t_gf * 1e3:8.1f} ms  Cd0 = {r['Cd0']:.4f}  mg = {r['mg']:.3f} kg"
          f"  RMS w = {rms_w:.4f} m/s  RMS speed vs DVL = {rms_u:.4f} m/s")
    print(f"speed-up    : {t_gf / t_ours:.2f}x  (target >= 10x); RMS speed difference "
          f"{res.rms_speed - rms_u:+.4f} m/s (target <= 0)")


if __name__ == "__main__":
    main()
