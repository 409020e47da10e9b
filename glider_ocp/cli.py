"""Command-line interface: ``glider-ocp COMMAND [--vehicle NAME|PATH] [--json] [--out DIR]``.

Exit status 0 on success, 2 on bad input (one line on stderr naming the field, the value and
what is allowed), 3 when the request is infeasible or a solver fails (the diagnosis on
stderr and in the JSON ``status`` and ``message``). ``--json`` prints exactly one JSON object.
Files are written into ``--out`` only after the inputs have been checked, each one through a
temporary name, so a failed run leaves nothing half-written.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

from .errors import GliderError, InfeasibleError, InputError
from .units import deg_to_rad, kn_to_mps
from .vehicle import DEFAULT_VEHICLE


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit status 2."""

    def error(self, message: str):  # pragma: no cover - exercised through the CLI tests
        raise InputError(message)


def _finite(name: str, positive: bool = False) -> Callable[[str], float]:
    def conv(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} {text!r}: must be a number") from None
        if not math.isfinite(x) or (positive and x <= 0):
            raise argparse.ArgumentTypeError(
                f"{name} {text}: must be a finite number{' > 0' if positive else ''}")
        return x
    return conv


def _common(p: argparse.ArgumentParser, out_default: str | None = None) -> None:
    p.add_argument("--vehicle", default=DEFAULT_VEHICLE,
                   help=f"built-in vehicle name or .toml path (default {DEFAULT_VEHICLE})")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--out", type=Path, default=None if out_default is None else Path(out_default),
                   help="output folder" + (f" (default {out_default})" if out_default else ""))


def _model(args):
    from .model import GliderModel
    from .vehicle import load_vehicle

    return GliderModel(load_vehicle(args.vehicle))


# -- output helpers -------------------------------------------------------------------------
def prepare_out(out: Path | None) -> Path | None:
    """Create the output folder (only once inputs are known good)."""
    if out is None:
        return None
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    return out


def atomic_write(path: Path, writer: Callable[[Path], None]) -> None:
    """Call ``writer(tmp)`` then rename the temporary file over ``path``."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        writer(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_csv(path: Path, columns: dict[str, Sequence[float]]) -> None:
    """CSV with one header row of named columns (units in the names)."""
    import numpy as np

    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])

    def w(tmp: Path) -> None:
        np.savetxt(tmp, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    atomic_write(path, w)


def save_figure(fig, path: Path) -> None:
    from .plots import save

    atomic_write(path, lambda tmp: save(fig, tmp))


def jsonable(obj):
    """Replace NaN and infinities by None (strict JSON), numpy scalars by floats."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, str):
        return jsonable(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj: dict, indent: int | None = None) -> str:
    """Strict JSON text of a result object."""
    return json.dumps(jsonable(obj), indent=indent, allow_nan=False)


def write_json(path: Path, obj: dict) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(dumps(obj, indent=2)))


# -- commands -------------------------------------------------------------------------------
def cmd_vehicle(args) -> dict:
    from .model import vehicle_summary

    return vehicle_summary(_model(args))


def cmd_hull(args) -> dict:
    from .geometry import MyringHull, hull_summary
    from .plots import new_axes, plot_hull

    model = _model(args)
    hull = MyringHull.from_vehicle(model.vehicle)
    out = {"status": "ok", **hull_summary(hull, model.values["rho"])}
    if prepare_out(args.out):
        fig, ax = new_axes(size=(8, 2.5))
        plot_hull(ax, hull, f"{model.vehicle.name}: Myring hull")
        save_figure(fig, args.out / "hull.png")
        out["files"] = [str(args.out / "hull.png")]
    return out


def cmd_glide(args) -> dict:
    from .steady import SteadyGlide

    if args.target_speed_kn is not None and args.ballast_kg is not None:
        raise InputError("glide: give either --ballast-kg or --target-speed-kn, not both")
    if args.target_speed_kn is None and args.ballast_kg is None:
        raise InputError("glide: give --ballast-kg M (with --glide-angle-deg or --pitch-deg for "
                         "a given state) or --target-speed-kn S")
    if args.target_speed_kn is not None and (args.glide_angle_deg is not None
                                             or args.pitch_deg is not None):
        raise InputError("glide: --glide-angle-deg and --pitch-deg go with --ballast-kg")
    if args.glide_angle_deg is not None and args.pitch_deg is not None:
        raise InputError("glide: give at most one of --glide-angle-deg and --pitch-deg")
    if args.pitch_deg is not None and not -90 < args.pitch_deg < 90:
        raise InputError(f"--pitch-deg {args.pitch_deg:g}: must be in (-90, 90)")
    model = _model(args)
    sg = SteadyGlide(model)
    if args.target_speed_kn is not None:
        if args.target_speed_kn <= 0:
            raise InputError(f"--target-speed-kn {args.target_speed_kn:g}: must be > 0")
        d = 1.0 if args.direction == "dive" else -1.0
        res = sg.min_ballast(kn_to_mps(args.target_speed_kn), d)
    elif args.glide_angle_deg is not None or args.pitch_deg is not None:
        res = sg.state(args.ballast_kg,
                       glide_angle=None if args.glide_angle_deg is None
                       else deg_to_rad(args.glide_angle_deg),
                       pitch=None if args.pitch_deg is None else deg_to_rad(args.pitch_deg))
    else:
        res = sg.best_angle(args.ballast_kg)
    out = res.to_dict()
    if not res.ok:
        raise InfeasibleError(res.message, out)
    return out


def cmd_polar(args) -> dict:
    from .report import polar_files

    if args.out is None:
        raise InputError("polar: --out DIR is required (it writes CSV and PNG)")
    if args.points < 10:
        raise InputError(f"--points {args.points}: must be >= 10")
    model = _model(args)
    prepare_out(args.out)
    return polar_files(model, args.out, n=args.points)


def cmd_report(args) -> dict:
    from .report import write_report

    model = _model(args)
    prepare_out(args.out)
    return write_report(model, args.out)


def _extra_commands() -> list[tuple[str, str, Callable, Callable]]:
    """Commands provided by later modules (simulation, calibration), when present."""
    found = []
    for mod, items in (("simulation", [("simulate", "simulate dive-climb cycles",
                                         "add_simulate_arguments", "run_simulate")]),
                       ("ocp", [("optimize", "optimal ballast and pitch schedules over cycles",
                                 "add_optimize_arguments", "run_optimize")]),
                       ("codegen", [("export-c", "generate C code for the vehicle",
                                     "add_export_arguments", "run_export")]),
                       ("sensitivity", [("sensitivity", "exact sensitivities of optima",
                                         "add_sensitivity_arguments", "run_sensitivity")]),
                       ("calibration", [("fit", "calibrate the flight model on data",
                                         "add_fit_arguments", "run_fit"),
                                        ("speed", "reconstruct speed through water from data",
                                         "add_speed_arguments", "run_speed")])):
        try:
            m = __import__(f"glider_ocp.{mod}", fromlist=["_"])
        except ImportError:
            continue
        for name, helptext, add, run in items:
            if hasattr(m, add) and hasattr(m, run):
                found.append((name, helptext, getattr(m, add), getattr(m, run)))
    return found


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command."""
    parser = _Parser(prog="glider-ocp", description=__doc__.split("\n")[0])
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("vehicle", help="the resolved vehicle and its derived quantities")
    _common(p)
    p.set_defaults(func=cmd_vehicle)

    p = sub.add_parser("hull", help="Myring hull figures (and a profile plot with --out)")
    _common(p)
    p.set_defaults(func=cmd_hull)

    p = sub.add_parser("glide", help="steady glide: best angle, a given state, or the "
                                     "least ballast for a speed")
    _common(p)
    p.add_argument("--ballast-kg", type=_finite("--ballast-kg"),
                   help="net buoyancy mass [kg], positive heavy (dive), negative light (climb)")
    p.add_argument("--glide-angle-deg", type=_finite("--glide-angle-deg"),
                   help="glide-path angle [deg], negative down")
    p.add_argument("--pitch-deg", type=_finite("--pitch-deg"), help="pitch [deg], nose up +")
    p.add_argument("--target-speed-kn", type=_finite("--target-speed-kn"),
                   help="horizontal speed to hold [kn]; gives the least ballast")
    p.add_argument("--direction", choices=("dive", "climb"), default="dive",
                   help="with --target-speed-kn (default dive)")
    p.set_defaults(func=cmd_glide)

    p = sub.add_parser("polar", help="glide polars as CSV and PNG (paper Figs. 5-8)")
    _common(p)
    p.add_argument("--points", type=int, default=200, help="points per curve (default 200)")
    p.set_defaults(func=cmd_polar)

    p = sub.add_parser("report", help="the full analysis: markdown, figures, results.json")
    _common(p, out_default="glider-report")
    p.set_defaults(func=cmd_report)

    for name, helptext, add, run in _extra_commands():
        p = sub.add_parser(name, help=helptext)
        _common(p)
        add(p)
        p.set_defaults(func=run)
    return parser


def _version() -> str:
    from . import __version__

    return __version__


def _human(obj: dict, indent: str = "") -> str:
    lines = []
    for k, v in obj.items():
        if k in ("values",):
            continue
        if isinstance(v, dict):
            lines.append(f"{indent}{k}:")
            lines.append(_human(v, indent + "  "))
        elif isinstance(v, float):
            lines.append(f"{indent}{k}: {v:.6g}")
        elif isinstance(v, list) and v and all(isinstance(x, float) for x in v):
            lines.append(f"{indent}{k}: [{', '.join(f'{x:.6g}' for x in v)}]")
        else:
            lines.append(f"{indent}{k}: {v}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``glider-ocp`` console script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    want_json = "--json" in argv
    try:
        args = build_parser().parse_args(argv)
        out = args.func(args)
    except InfeasibleError as exc:
        payload = exc.result if isinstance(exc.result, dict) else {}
        payload = {**payload, "status": payload.get("status", "infeasible"),
                   "message": str(exc)}
        if payload["status"] == "ok":
            payload["status"] = "infeasible"
        print(f"glider-ocp: {exc}", file=sys.stderr)
        if want_json:
            print(dumps(payload))
        return exc.exit_code
    except GliderError as exc:
        print(f"glider-ocp: {exc}", file=sys.stderr)
        if want_json:
            print(dumps({"status": "bad_input", "message": str(exc)}))
        return exc.exit_code
    except KeyboardInterrupt:  # pragma: no cover
        return 130
    try:
        print(dumps(out) if want_json else _human(out))
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. piped into head: not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
