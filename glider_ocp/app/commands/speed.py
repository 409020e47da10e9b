"""``glider-ocp speed``: reconstruct speed through water from data."""

from __future__ import annotations

import argparse

NAME = "speed"
HELP = "reconstruct speed through water from data"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ...calibration import add_speed_arguments

    add_speed_arguments(parser)


def run(args: argparse.Namespace) -> dict:
    from ...calibration import run_speed

    return run_speed(args)
