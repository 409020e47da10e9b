"""``glider-ocp vehicle``: the resolved vehicle and its derived quantities."""

from __future__ import annotations

import argparse

from ...model import vehicle_summary
from ...statics import stability_margins
from ...steady import SteadyGlide
from ..files import prepare_out, write_csv, write_json
from ..report.glider import vehicle_inputs
from .common import model_of

NAME = "vehicle"
HELP = "the resolved vehicle and its derived quantities"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """No options beyond the common ones."""


def run(args: argparse.Namespace) -> dict:
    """The summary with each file value's unit and source and the static stability margins;
    with ``--out``, also as ``vehicle.json`` and the inputs table ``vehicle_inputs.csv``."""
    model = model_of(args)
    out = vehicle_summary(model)
    rows = vehicle_inputs(model)
    out["value_units"] = {r["key"]: r["unit"] for r in rows}
    out["value_sources"] = {r["key"]: r["source"] for r in rows}
    out["stability"] = stability_margins(model, SteadyGlide(model))
    if prepare_out(args.out):
        write_json(args.out / "vehicle.json", out)
        write_csv(args.out / "vehicle_inputs.csv",
                  {k: [r[k] for r in rows] for k in ("section", "key", "value", "unit",
                                                     "si_value", "si_unit", "source",
                                                     "meaning")})
        out["files"] = [str(args.out / f) for f in ("vehicle.json", "vehicle_inputs.csv")]
    return out
