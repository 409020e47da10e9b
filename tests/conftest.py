"""Shared fixtures: the built-in vehicles and their models, built once per session; and how
the suite splits over pytest-xdist's workers (pyproject's ``-n auto --dist loadgroup``)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from glider_ocp import GliderModel, SteadyGlide, load_vehicle

DATA = Path(__file__).parent / "data"

# -- parallel runs --------------------------------------------------------------------------
#: Session fixtures too costly to build once per worker (the KIOST report: a minute of
#: solves): every test that uses one runs in the one worker that builds it.
SHARED_FIXTURES = ("kiost_report",)
#: The most workers ``-n auto`` starts: each holds CasADi, the models and the suite's imports
#: (about 0.6 GB), and beyond a few the longest group (the report's) bounds the run anyway.
#: ``PYTEST_XDIST_AUTO_NUM_WORKERS`` or ``-n N`` choose otherwise; ``-n 0`` runs in one process.
MAX_AUTO_WORKERS = 4


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config):
    """``-n auto``: the CPUs this process may run on (logical ones: a 2-vCPU CI machine may
    count one physical core), at most :data:`MAX_AUTO_WORKERS`."""
    if os.environ.get("PYTEST_XDIST_AUTO_NUM_WORKERS"):
        return None  # xdist reads it
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(MAX_AUTO_WORKERS, cpus or 1))


def _group(item) -> str:
    shared = [f for f in SHARED_FIXTURES if f in item.fixturenames]
    return shared[0] if shared else item.nodeid.split("::")[0]


def pytest_collection_modifyitems(config, items):
    """Each test runs in one worker with the rest of its module (its module-scoped fixtures
    are built once), or with the other users of a :data:`SHARED_FIXTURES` fixture; those
    groups are handed out first (``--no-loadscope-reorder`` keeps this order: the longest
    group does not start last). A test's own ``xdist_group`` mark is kept."""
    for item in items:
        if not item.get_closest_marker("xdist_group"):
            item.add_marker(pytest.mark.xdist_group(_group(item)))
    if os.environ.get("PYTEST_XDIST_WORKER"):  # one process runs them in collection order
        items.sort(key=lambda item: _group(item) not in SHARED_FIXTURES)


@pytest.fixture(scope="session")
def kiost_report(tmp_path_factory):
    """The full report of the KIOST vehicle (``glider-ocp report``), run once per session
    (test_report reads its markdown and results, test_html its page)."""
    from glider_ocp.app.cli import main

    out = tmp_path_factory.mktemp("report")
    assert main(["report", "--out", str(out), "--json"]) == 0
    return out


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


@pytest.fixture(scope="session")
def veh():
    """The KIOST vehicle (the simulation tests' name for it)."""
    return load_vehicle("kiost_ug400")


@pytest.fixture(scope="session")
def run3(veh):
    """The default sea-trial simulation: 250 m, +-40 deg, 3-DOF (shared by the simulation
    tests, run once)."""
    from glider_ocp.simulation import simulate

    return simulate(veh, depth=250, pitch_deg=40, model="3dof")
