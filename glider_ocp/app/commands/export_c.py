"""``glider-ocp export-c``: generate C code for the vehicle."""

from __future__ import annotations

import argparse

NAME = "export-c"
HELP = "generate C code for the vehicle"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ...codegen import add_export_arguments

    add_export_arguments(parser)


def run(args: argparse.Namespace) -> dict:
    from ...codegen import run_export

    return run_export(args)
