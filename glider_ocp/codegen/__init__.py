"""Generated C99 code for a vehicle: dynamics, integrator and simulator, steady glide, cycle OCP.

``glider-ocp export-c --out DIR`` turns the package's own CasADi Functions (never re-written
physics) into self-contained C99 that needs nothing beyond ``libm`` (the opt-in cycle OCP
also IPOPT):

========================  ===================================================================
target ``dynamics``       ``glider_dynamics_6dof``, ``glider_dynamics_3dof``: x_dot = f(x, u, p)
                          of :class:`~glider_ocp.dynamics.GliderDynamics`
target ``simulator``      ``glider_rk4_step`` (6-DOF RK4 over 0.1 s with the substeps
                          :func:`~glider_ocp.simulation.rk4_substeps` chooses),
                          ``glider_closed_loop_step`` (one 0.1 s step of the 3-DOF closed loop of
                          :func:`~glider_ocp.simulation.closed_loop_step`) and ``glider_simulate``
                          (that step over 1900 s, sampled every second)
target ``steady``         ``glider_steady_angle`` (glide angle and ballast -> pitch, moving-mass
                          position, speed, angle of attack) and ``glider_steady_speed`` (glide
                          angle and horizontal speed -> pitch, moving-mass position, ballast):
                          CasADi's ``fast_newton`` root-finder (code-generatable) on
                          :func:`~glider_ocp.statics.steady_residual`, started from the
                          quadratic-equivalent guess the package's own Newton solve uses
target ``ocp``            ``glider_cycle_ocp``: the speed-optimal cycle of
                          :func:`~glider_ocp.ocp.make_optimizer` (Legendre collocation, 100
                          intervals by default) by IPOPT; opt-in, see below
========================  ===================================================================

Every entry point takes the vehicle's parameter vector ``p`` (the names and SI units of
:attr:`GliderModel.params <glider_ocp.model.GliderModel>`), so one build serves parameter
changes; the vehicle's values are written to ``glider_params.h`` as
``glider_params_default[]`` with an index macro per parameter.

Calling convention (CasADi's): ``int NAME(const double** arg, double** res, long long* iw,
double* w, int mem)``; the sizes of ``arg``, ``res``, ``iw`` and ``w`` come from
``NAME_work`` (the generated ``README.md`` lists them, read from the same Functions), and
``NAME_incref / NAME_checkout / NAME_release / NAME_decref`` manage the memory of the
solvers. ``casadi_int`` is ``long long``.

``glider_simulate`` is the one entry point not written by CasADi: a plain C loop (appended to
``glider_simulator.c`` by :func:`~.emit.simulate_driver`) that calls the generated
``glider_closed_loop_step`` 19000 times and stores the state every 10 steps. It has the same
calling convention and memory API, its work sizes are the step's (read from the generated
``glider_closed_loop_step_work``) plus two state buffers, and the verification compares it
with the in-process CasADi ``mapaccum`` of the same step. It replaced a generated nested
``mapaccum``, which copied the parameters into 1900-column work arrays and called the step
through two levels of wrappers: the loop is about 15 % faster (4.6 ms against 5.5 ms best of
15 at ``-O2`` on the development machine) and gives the same numbers bit for bit.

Solvers of the cycle OCP (``--ocp-solver``) and the libraries they need:

* ``ipopt`` (the default, and the one that converges): the generated code calls IPOPT's C
  interface (``#include <coin-or/IpStdCInterface.h>``, ``-lipopt``). The casadi wheel ships
  both (``casadi/include/coin-or``, ``casadi/libipopt.so``, with MUMPS and OpenBLAS beside
  it), and the generated ``Makefile``/``CMakeLists.txt`` point at that folder by default
  (``make IPOPT_CFLAGS=... IPOPT_LIBS=...``, ``cmake -DSOLVER_INCLUDE_DIR=...
  -DSOLVER_LIBRARY_DIR=...``, and the same environment variables for ``--verify``, to use
  another IPOPT, e.g. Debian's ``coinor-libipopt-dev``: ``IPOPT_CFLAGS=-I/usr/include
  IPOPT_LIBS=-lipopt``). The options are those of the cold solve in Python
  (:data:`~glider_ocp.solvers.COLD` with the iteration limit of
  :data:`~glider_ocp.solvers.OCP_BASE`, the full limit as there is no monotone fall-back in
  C) and the derivatives are the optimizer's own stage-assembled functions, so C and Python
  take the same iterations (21 at the default 100 intervals, collocation degree 2; the
  verification finds the solutions equal bit for bit). The stages are loops over mapped
  functions, so the C hardly grows with the grid: 0.86 MB and 15 s to compile at 100
  intervals. IPOPT's own linear algebra (MUMPS), not the function evaluations, takes most of
  a solve, so the C solve is about as fast as the Python one (0.36 s against 0.42 s at 100
  intervals). The entry point returns 0 when IPOPT converged, 1 when it failed, 2 at the
  iteration limit. ``w0`` may be the last plan: re-planning from it is the on-vehicle use.
* ``sqpmethod`` (``qrqp`` QP solver; plain C, ``-lm``): generated and compiled but **not
  evaluated** by ``--verify``, because it does not converge on the cycle NLP. At 10 intervals
  from the steady-glide guess or even from the IPOPT optimum of a neighbouring problem
  (depth 250 -> 240 m): with the exact Hessian the QPs are indefinite and ``qrqp`` fails on
  them (its initial active set from the multipliers is rank-deficient by 177 and it drops one
  constraint per QR factorisation, 17 s for one SQP iteration); with
  ``convexify_strategy="regularize"`` the steps shrink to 2e-4 and 300 SQP iterations (23 s)
  end 3.5 % from the optimum; ``eigen-clip`` raises inside CasADi; ``ipqp`` as the QP solver
  fails at once (singular LDL, "Non_Regular_Sensitivities"), also with ``regularize``.
* ``fatrop``: CasADi can generate a fatrop call (``-lfatrop -lblasfeo``, both in the wheel,
  with ``casadi/include/fatrop``; checked on a small stage-wise OCP), but fatrop's structure
  detection rejects the cycle NLP: its phase durations are decision variables shared by all
  stages, its periodic boundary conditions couple the first and the last state, its
  control-smoothing term couples neighbouring controls and the variables are ordered by kind,
  not by stage. ``--ocp-solver fatrop`` says so (exit 2); it needs a stage-wise
  transcription in :mod:`glider_ocp.ocp`.

The package is a fixed pipeline, one module per stage:

=========================  ==================================================================
:mod:`.entrypoints`        the CasADi Functions to export and their ports
                           (:class:`VehicleExport`, :class:`EntryPoint`, :class:`Port`)
:mod:`.emit`               the generated tree, rendered from the template files in
                           ``codegen/templates/`` (every vehicle or path text escaped)
:mod:`.build`              compiler discovery and flags, the build, ctypes (:class:`CFunction`)
:mod:`.verify`             every entry point against CasADi, timings (:func:`verify_export`,
                           :class:`ExportResult`)
=========================  ==================================================================

:func:`export_c` runs it: entry points -> emit into a temporary folder inside ``out`` -> move
the files into place (the manifest last, so that an interrupted export is regenerated);
``--verify`` then builds and verifies the tree in ``out``. ``out`` is the one folder this
package writes into; the command layer chooses and prepares it.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from ..errors import InputError
from ..model import GliderModel
from .build import (
    CFunction,
    build,
    casadi_dir,
    find_compiler,
    ipopt_available,
    sanitizer_supported,
    solver_flags,
)
from .emit import (
    BENCH_CHUNK_S,
    BENCH_MIN_CHUNKS,
    BENCH_TOTAL_S,
    CFLAGS,
    EXAMPLE,
    LIBNAME,
    c_identifier,
    c_text,
    emit,
    model_hash,
    parse_work,
    simulate_driver,
)
from .entrypoints import (
    DEFAULT_OCP_INTERVALS,
    DEFAULT_OCP_SOLVER,
    DEFAULT_TARGETS,
    FATROP_UNSUPPORTED,
    OCP_NOT_EVALUATED,
    OCP_SOLVERS,
    SIM_DT,
    SIM_SAMPLE,
    SIM_T,
    TARGETS,
    EntryPoint,
    Port,
    VehicleExport,
    check_targets,
    ocp_ipopt_options,
)
from .verify import (
    TOL_PLAIN,
    TOL_SOLVER,
    ExportResult,
    casadi_call,
    rel_error,
    run_sanitized,
    run_valgrind,
    time_call,
    verify_export,
)

__all__ = [
    "BENCH_CHUNK_S", "BENCH_MIN_CHUNKS", "BENCH_TOTAL_S", "CFLAGS", "DEFAULT_OCP_INTERVALS",
    "DEFAULT_OCP_SOLVER", "DEFAULT_TARGETS", "EXAMPLE", "FATROP_UNSUPPORTED", "LIBNAME",
    "OCP_NOT_EVALUATED", "OCP_SOLVERS", "SIM_DT", "SIM_SAMPLE", "SIM_T", "TARGETS", "TOL_PLAIN",
    "TOL_SOLVER", "CFunction", "EntryPoint", "ExportResult", "Port", "VehicleExport", "build",
    "c_identifier", "c_text", "casadi_call", "casadi_dir", "check_targets", "export_c",
    "find_compiler", "ipopt_available", "model_hash", "ocp_ipopt_options", "parse_work",
    "rel_error", "run_sanitized", "run_valgrind", "sanitizer_supported", "simulate_driver",
    "solver_flags", "time_call", "verify_export",
]


def _unchanged(out: Path, mhash: str, eps: list[EntryPoint]) -> dict | None:
    """The manifest in ``out`` when it holds this model's code (same hash, every file
    there, every entry point documented), else None; fills the entry points' work sizes."""
    man_path = out / "manifest.json"
    if not man_path.is_file():
        return None
    try:
        old = json.loads(man_path.read_text())
    except (OSError, ValueError):
        return None
    if old.get("model_hash") != mhash or not all((out / f).is_file()
                                                 for f in old.get("files", [])):
        return None
    works = {f["name"]: f["work"] for f in old.get("functions", [])}
    if not all(ep.name in works for ep in eps):
        return None
    for ep in eps:
        ep.c_work = works[ep.name]
    return old


def _mkdir(out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    return out


def export_c(model: GliderModel, out: Path, targets=DEFAULT_TARGETS, *,
             ocp_intervals: int = DEFAULT_OCP_INTERVALS, ocp_solver: str = DEFAULT_OCP_SOLVER,
             force: bool = False, vehicle_text: str | None = None,
             prepare: Callable[[Path], Path | None] | None = None,
             work: Path | None = None) -> ExportResult:
    """Generate the C code of ``targets`` for ``model`` into folder ``out``.

    The pipeline: the entry points (:class:`VehicleExport`), unless ``out`` already holds
    them; the tree emitted into a temporary folder inside ``out`` (:func:`~.emit.emit`);
    the files moved into place, ``manifest.json`` last.

    Parameters
    ----------
    model : GliderModel
    out : pathlib.Path
        Folder of the generated code (created).
    targets : sequence of str or str
        Subset of :data:`TARGETS` (comma-separated string accepted).
    ocp_intervals : int
        Collocation intervals of the cycle OCP.
    ocp_solver : {"ipopt", "sqpmethod", "fatrop"}
        Only ``ipopt`` converges on the cycle NLP (see the module doc).
    force : bool
        Regenerate even when the manifest's model hash is unchanged.
    vehicle_text : str, optional
        The vehicle file's text whose sha256 the manifest records (default the model's).
    prepare : callable, optional
        Creates ``out`` once the entry points are built, before anything is written (the
        command passes :func:`glider_ocp.app.files.prepare_out`); default ``mkdir -p``.
    work : pathlib.Path, optional
        Write the tree there instead of into ``out`` (an empty folder; the command moves
        it into ``out`` once the run has succeeded). ``out`` is still the folder whose
        manifest says whether the code is unchanged and whose files are checked.

    Raises
    ------
    InputError
        ``out`` holds files export-c did not write (no manifest of ours, or a file the export
        would replace that its manifest does not list): they are never overwritten.

    Returns
    -------
    ExportResult
        ``regenerated`` is False when ``out`` already held this model's code.
    """
    targets = check_targets(targets)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"out {out}: exists and is not a folder", field="out")
    exp = VehicleExport(model, ocp_intervals, ocp_solver)
    mhash = model_hash(model, targets, {k: v for k, v in exp.options.items()
                                        if "ocp" in targets or not k.startswith("ocp")})
    eps = exp.entry_points(targets)
    if not force:
        old = _unchanged(out, mhash, eps)
        if old is not None:
            return ExportResult(out, False, old, eps)
    owned = owned_files(out)
    (prepare or _mkdir)(out)
    dest = out if work is None else Path(work)
    dest.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=dest, prefix=".glider-codegen-"))
    try:
        manifest = emit(exp, eps, targets, tmp, mhash, solver_flags(targets, ocp_solver),
                        solver_flags(["ocp"], ocp_solver),
                        model.vehicle.text if vehicle_text is None else vehicle_text)
        foreign = ([] if owned else
                   sorted(f for f in [*manifest["files"], LIBNAME, EXAMPLE] if (out / f).exists()))
        if foreign:
            raise InputError(f"out {out}: holds {', '.join(foreign)}, which export-c did not "
                             "write (no manifest.json of its own there); give a new folder, or "
                             "one an earlier export-c wrote", field="out")
        (dest / "manifest.json").unlink(missing_ok=True)  # an interrupted move regenerates
        for f in manifest["files"]:  # manifest.json is the last
            os.replace(tmp / f, dest / f)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return ExportResult(dest, True, manifest, eps)


def owned_files(out: Path) -> set[str]:
    """The files in ``out`` an earlier export wrote: those its ``manifest.json`` lists, the
    manifest and the build products (empty without a readable manifest of ours). A folder
    with a manifest of ours is export-c's: what it writes there replaces its own files (an
    earlier export of other targets included); without one, an existing file of a name it
    writes is the user's and is never replaced."""
    try:
        old = json.loads((Path(out) / "manifest.json").read_text())
    except (OSError, ValueError):
        return set()
    if not isinstance(old, dict) or "model_hash" not in old:
        return set()
    files = old.get("files", [])
    return {*(f for f in files if isinstance(f, str)), "manifest.json", LIBNAME, EXAMPLE}
