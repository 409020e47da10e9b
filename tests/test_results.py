"""Every result has the one shape: a status of the one vocabulary, to_dict() for JSON and,
for series, columns() for CSV."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from glider_ocp.calibration import FitResult, SpeedResult
from glider_ocp.codegen import ExportResult
from glider_ocp.ocp import CycleResult
from glider_ocp.results import STATUSES, jsonable
from glider_ocp.sensitivity import SensitivityResult
from glider_ocp.simulation import SimulationResult
from glider_ocp.steady import GlideResult

PKG = Path(__file__).resolve().parents[1] / "glider_ocp"
#: A status given to a result: an attribute, a keyword or a JSON key.
STATUS_LITERAL = re.compile(
    r"""(?:\.status\s*=|\bstatus=|["']status["']\s*:)\s*["']([a-z_]+)["']""")


def test_every_status_the_code_sets_is_in_the_vocabulary():
    found = {}
    for p in PKG.rglob("*.py"):
        for m in STATUS_LITERAL.finditer(p.read_text(encoding="utf-8")):
            found.setdefault(m.group(1), p.name)
    assert found, "the scan found no status at all: the pattern is broken"
    assert "ok" in found and "infeasible" in found
    unknown = {s: f for s, f in found.items() if s not in STATUSES}
    assert not unknown, f"statuses outside results.STATUSES: {unknown}"


@pytest.mark.parametrize("cls", [GlideResult, CycleResult, SimulationResult, FitResult,
                                 SpeedResult, SensitivityResult, ExportResult])
def test_every_result_has_to_dict(cls):
    assert callable(getattr(cls, "to_dict", None))


@pytest.mark.parametrize("cls", [CycleResult, SimulationResult, FitResult, SpeedResult])
def test_series_results_have_columns(cls):
    assert callable(getattr(cls, "columns", None))


def test_jsonable_is_strict_json():
    obj = {"a": np.float64("nan"), 1: (np.int64(2), np.array([1.0, np.inf])), "s": "x"}
    assert json.loads(json.dumps(jsonable(obj), allow_nan=False)) == {
        "a": None, "1": [2, [1.0, None]], "s": "x"}
