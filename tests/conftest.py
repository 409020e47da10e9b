"""Shared fixtures: the built-in vehicles and their models, built once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from glider_ocp import GliderModel, SteadyGlide, load_vehicle

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def kiost():
    return GliderModel(load_vehicle("kiost_ug400"))


@pytest.fixture(scope="session")
def kiost_glide(kiost):
    return SteadyGlide(kiost)


@pytest.fixture(scope="session")
def graver():
    return GliderModel(load_vehicle(DATA / "slocum_graver.toml"))


@pytest.fixture(scope="session")
def kiost_text() -> str:
    return load_vehicle("kiost_ug400").text
