"""``glider-ocp sensitivity``: exact sensitivities of optima."""

from __future__ import annotations

import argparse

NAME = "sensitivity"
HELP = "exact sensitivities of optima"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ...sensitivity import add_sensitivity_arguments

    add_sensitivity_arguments(parser)


def run(args: argparse.Namespace) -> dict:
    from ...sensitivity import run_sensitivity

    return run_sensitivity(args)
