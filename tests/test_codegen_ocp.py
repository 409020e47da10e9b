"""The cycle OCP in C: IPOPT-linked code that solves what CycleOptimizer.solve solves.

One export of the ``ocp`` target (20 collocation intervals, IPOPT from the casadi wheel) is
built and verified per module: about 0.5 MB of C, some 10 s to compile on two cores. The
solvers that do not take the cycle NLP are checked to say so without a compile.
"""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

from glider_ocp.codegen import (
    EXAMPLE,
    FATROP_UNSUPPORTED,
    LIBNAME,
    TOL_SOLVER,
    CFunction,
    export_c,
    ipopt_available,
    rel_error,
    verify_export,
)
from glider_ocp.errors import InputError

HAVE_CC = any(shutil.which(c) for c in ("cc", "gcc", "clang"))
pytestmark = pytest.mark.skipif(not (HAVE_CC and ipopt_available()),
                                reason="no C compiler or no IPOPT header/library")


@pytest.fixture(scope="module")
def ocp_export(tmp_path_factory, kiost):
    out = tmp_path_factory.mktemp("codegen_ocp") / "kiost"
    res = export_c(kiost, out, ["ocp"], ocp_intervals=20)
    res.verification = verify_export(res, n_samples=1, bench_reps=3)
    return res


def test_ocp_verified_against_python_ipopt(ocp_export):
    v = ocp_export.verification
    assert v["status"] == "ok", v.get("message")
    assert v["errors"]["glider_cycle_ocp"] <= TOL_SOLVER
    assert v["not_evaluated"] == {}
    o = v["ocp_vs_python"]
    assert o["python_status"] == "ok"
    assert o["rel_error_vs_solve"] <= TOL_SOLVER
    assert 0.5 < o["mean_horizontal_speed_mps"] < 1.5
    assert o["c_solve_s"] > 0
    man = json.loads((ocp_export.out / "manifest.json").read_text())
    assert man["ocp"]["solver"] == "ipopt" and man["ocp"]["evaluated_by_verify"] is True
    assert "ipopt" in man["libraries"]["ocp"]
    mk = (ocp_export.out / "Makefile").read_text()
    assert "IPOPT_CFLAGS ?=" in mk and "-lipopt" in mk
    d = ocp_export.to_dict()  # what export-c --verify --json prints
    assert d["status"] == "ok" and d["ocp"]["solver"] == "ipopt" and "ocp_vs_python" in d
    json.dumps(d)


def test_ocp_replans_from_its_last_plan(ocp_export, kiost):
    """The on-vehicle use: a new depth band solved from the last plan, as in Python."""
    import ctypes

    ep = ocp_export.entry_points[0]
    lib = ctypes.CDLL(str((ocp_export.out / LIBNAME).resolve()))
    cf = CFunction(lib, ep)
    w0, pq = ep.design
    w_last, _ = cf(w0, pq)
    opt = ep.reference
    npar = len(kiost.p0)
    q = opt.problem_values(depth=230.0)
    pq2 = np.concatenate([pq[:npar], q])
    w_new, f_new = cf(w_last.ravel(), pq2)
    ref = opt.solve(pq2[:npar], q, verify=False)
    assert ref.ok
    assert rel_error(f_new, [ref.objective_value]) <= 1e-5
    assert float(f_new.ravel()[0]) > -0.95  # minus the mean horizontal speed [m/s]
    assert not np.allclose(w_new, w_last)


def test_ocp_example_runs(ocp_export):
    r = subprocess.run([str(ocp_export.out / EXAMPLE), "--ocp"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "glider_cycle_ocp: flag 0" in r.stdout and "nan" not in r.stdout.lower()
    r = subprocess.run([str(ocp_export.out / EXAMPLE)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0 and "glider_cycle_ocp" not in r.stdout  # only with --ocp


def test_fatrop_says_why(tmp_path, kiost):
    with pytest.raises(InputError, match="fatrop") as exc:
        export_c(kiost, tmp_path / "fatrop", ["ocp"], ocp_solver="fatrop", ocp_intervals=20)
    assert str(exc.value) == FATROP_UNSUPPORTED
    assert not (tmp_path / "fatrop").exists()


def test_sqpmethod_is_generated_but_not_evaluated(tmp_path, kiost):
    res = export_c(kiost, tmp_path / "sqp", ["ocp"], ocp_solver="sqpmethod", ocp_intervals=20)
    man = res.manifest
    assert man["ocp"]["solver"] == "sqpmethod" and man["ocp"]["evaluated_by_verify"] is False
    assert "converge" in man["ocp"]["note"]
    assert man["libraries"]["ocp"] == ["m"]
    assert "ipopt" not in (res.out / "Makefile").read_text()
