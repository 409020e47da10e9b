"""``glider-ocp fit``: calibrate the flight model on data."""

from __future__ import annotations

import argparse

NAME = "fit"
HELP = "calibrate the flight model on data"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ...calibration import add_fit_arguments

    add_fit_arguments(parser)


def run(args: argparse.Namespace) -> dict:
    from ...calibration import run_fit

    return run_fit(args)
