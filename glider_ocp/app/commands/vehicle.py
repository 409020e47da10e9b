"""``glider-ocp vehicle``: the resolved vehicle and its derived quantities."""

from __future__ import annotations

import argparse

from ...model import vehicle_summary
from ..files import prepare_out, write_json
from .common import model_of

NAME = "vehicle"
HELP = "the resolved vehicle and its derived quantities"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """No options beyond the common ones."""


def run(args: argparse.Namespace) -> dict:
    """The summary; with ``--out``, also as ``vehicle.json``."""
    out = vehicle_summary(model_of(args))
    if prepare_out(args.out):
        write_json(args.out / "vehicle.json", out)
        out["files"] = [str(args.out / "vehicle.json")]
    return out
