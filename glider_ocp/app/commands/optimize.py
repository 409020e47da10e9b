"""``glider-ocp optimize``: optimal ballast and pitch schedules over cycles."""

from __future__ import annotations

import argparse

NAME = "optimize"
HELP = "optimal ballast and pitch schedules over cycles"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ...ocp import add_optimize_arguments

    add_optimize_arguments(parser)


def add_cycle_arguments(parser: argparse.ArgumentParser) -> None:
    """The cycle's options (all but ``--problem``), shared with ``sensitivity``."""
    from ...ocp import add_optimize_arguments

    add_optimize_arguments(parser, with_problem=False)


def run(args: argparse.Namespace) -> dict:
    from ...ocp import run_optimize

    return run_optimize(args)
