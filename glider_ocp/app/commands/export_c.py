"""``glider-ocp export-c``: generate C code for the vehicle.

The options of the export (``--vehicle``, ``--out`` and ``--json`` are the CLI's), the
folder through :func:`~glider_ocp.app.files.prepare_out`, then the pipeline of
:func:`glider_ocp.codegen.export_c` and, with ``--verify``, :func:`~glider_ocp.codegen.
verify_export`.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from ...codegen import (
    DEFAULT_OCP_INTERVALS,
    DEFAULT_OCP_SOLVER,
    DEFAULT_TARGETS,
    OCP_SOLVERS,
    TARGETS,
    check_targets,
    export_c,
    find_compiler,
    verify_export,
)
from ...errors import InfeasibleError, InputError
from ..files import copy_files, prepare_out, scratch_folder, stage_tree
from .common import model_of

NAME = "export-c"
HELP = "generate C code for the vehicle"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``export-c`` (``--vehicle``, ``--out`` and ``--json`` are the CLI's)."""
    parser.add_argument("--targets", default=",".join(DEFAULT_TARGETS),
                        help=f"comma-separated subset of {','.join(TARGETS)} "
                             f"(default {','.join(DEFAULT_TARGETS)}; ocp is opt-in)")
    parser.add_argument("--verify", action="store_true",
                        help="compile, compare every entry point with CasADi, run the example")
    parser.add_argument("--ocp-solver", default=DEFAULT_OCP_SOLVER, choices=OCP_SOLVERS,
                        help="solver of the cycle OCP (default ipopt: -lipopt, from the casadi "
                             "wheel; sqpmethod+qrqp: libm only, does not converge, not "
                             "evaluated by --verify; fatrop: rejects the cycle NLP)")
    parser.add_argument("--ocp-intervals", type=int, default=DEFAULT_OCP_INTERVALS,
                        help="collocation intervals of the cycle OCP (default "
                             f"{DEFAULT_OCP_INTERVALS}, as optimize's)")
    parser.add_argument("--cflags", default="",
                        help="extra compiler flags of the --verify build, e.g. '-O3 "
                             "-march=native' (the exported Makefile keeps its portable default)")
    parser.add_argument("--force", action="store_true",
                        help="regenerate even if the model is unchanged")


def run(args: argparse.Namespace) -> dict:
    """Run ``export-c``: returns the JSON object (``status``, ``files`` with sizes, ...)."""
    out = getattr(args, "out", None)
    if out is None:
        raise InputError("export-c: --out DIR is required (the folder of the generated code)")
    targets = check_targets(getattr(args, "targets", ",".join(DEFAULT_TARGETS)))
    try:  # every input is checked before anything is written
        cflags = shlex.split(getattr(args, "cflags", "") or "")
    except ValueError as exc:
        raise InputError(f"--cflags {args.cflags!r}: {exc}") from None
    verify = getattr(args, "verify", False)
    if verify:
        find_compiler()
    out = Path(out)
    # the tree is generated and built in a scratch folder and lands in --out with the run's
    # other files only when the run succeeds (a failed --verify leaves --out as it was)
    with scratch_folder(out) as work:
        res = export_c(model_of(args), out, targets,
                       ocp_intervals=getattr(args, "ocp_intervals", DEFAULT_OCP_INTERVALS),
                       ocp_solver=getattr(args, "ocp_solver", DEFAULT_OCP_SOLVER),
                       force=getattr(args, "force", False), prepare=prepare_out, work=work)
        if verify and not res.regenerated:  # build the unchanged tree in the scratch folder
            copy_files(out, work, res.manifest["files"])
            res.out = work
        if verify:
            res.verification = verify_export(res, cflags=cflags)
            res.verification.pop("example_output", None)
        d = res.to_dict()
        d["out"] = str(out)
        if d["status"] != "ok":
            raise InfeasibleError(d.get("message", "verification failed"), d)
        if res.out == work:
            stage_tree(work, out)
    return d
