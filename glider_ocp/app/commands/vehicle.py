"""``glider-ocp vehicle``: the resolved vehicle and its derived quantities."""

from __future__ import annotations

import argparse

from ...model import vehicle_summary
from .common import model_of

NAME = "vehicle"
HELP = "the resolved vehicle and its derived quantities"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """No options beyond the common ones."""


def run(args: argparse.Namespace) -> dict:
    return vehicle_summary(model_of(args))
