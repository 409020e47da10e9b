"""``glider-ocp glide``: the steady glide (best angle, a given state, the least ballast)."""

from __future__ import annotations

import argparse

from ...errors import InfeasibleError, InputError
from ...steady import SteadyGlide
from ...units import deg_to_rad, kn_to_mps
from ..files import prepare_out, write_json
from .common import finite, model_of

NAME = "glide"
HELP = "steady glide: best angle, a given state, or the least ballast for a speed"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ballast-kg", type=finite("--ballast-kg"),
                        help="net buoyancy mass [kg], positive heavy (dive), negative "
                             "light (climb)")
    parser.add_argument("--glide-angle-deg", type=finite("--glide-angle-deg"),
                        help="glide-path angle [deg], negative down")
    parser.add_argument("--pitch-deg", type=finite("--pitch-deg"), help="pitch [deg], nose up +")
    parser.add_argument("--target-speed-kn", type=finite("--target-speed-kn"),
                        help="horizontal speed to hold [kn]; gives the least ballast")
    parser.add_argument("--direction", choices=("dive", "climb"), default="dive",
                        help="with --target-speed-kn (default dive)")


def run(args: argparse.Namespace) -> dict:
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
    model = model_of(args)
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
    if res.ok:  # CONVENTION.md: the bladder's oil volume relative to neutral, positive light
        out["bladder_volume_l"] = -out["ballast_volume_l"]
    if not res.ok:
        raise InfeasibleError(res.message, out)
    if prepare_out(args.out):  # the steady state as JSON
        write_json(args.out / "glide.json", out)
        out["files"] = [str(args.out / "glide.json")]
    return out
