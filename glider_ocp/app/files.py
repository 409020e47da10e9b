"""The one writer of user files: output folders, atomic writes, CSV, JSON and figures.

Every file reaches its place through a temporary name in the same folder and one
``os.replace``, so a failed write leaves the earlier file as it was.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..results import jsonable

__all__ = ["atomic_write", "dumps", "format_float", "jsonable", "prepare_out", "save_figure",
           "write_csv", "write_json", "write_text"]


def prepare_out(out: Path | None, option: str = "--out") -> Path | None:
    """Create the output folder (only once inputs are known good)."""
    if out is None:
        return None
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{option} {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{option} {out}: cannot create the folder ({exc.strerror})") from None
    return out


def atomic_write(path: Path, writer: Callable[[Path], None]) -> None:
    """Call ``writer(tmp)`` on a temporary file beside ``path``, then rename it over ``path``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(fd)
    try:
        writer(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: Path, text: str) -> None:
    """A UTF-8 text file, written atomically."""
    atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def format_float(x: float) -> str:
    """The shortest text that reads back as the same float64 (integral values without
    ``.0``; ``nan``, ``inf``, ``-inf`` as numpy writes them)."""
    if not math.isfinite(x):
        return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if x.is_integer() and abs(x) < 1e15:
        return str(int(x))
    return repr(x)


def write_csv(path: Path, columns: Mapping[str, Sequence[float]]) -> None:
    """CSV with one header row of named columns (units in the names), every value at full
    float64 precision (it reads back bit for bit: a unix time keeps its microseconds)."""
    names = list(columns)
    cols = [np.asarray(columns[n], dtype=float).ravel() for n in names]
    n = {len(c) for c in cols}
    if len(n) > 1:
        raise ValueError(f"write_csv {path}: columns of unequal length {sorted(n)}")
    rows = zip(*(c.tolist() for c in cols), strict=True)
    text = "\n".join([",".join(names), *(",".join(map(format_float, r)) for r in rows)]) + "\n"
    write_text(path, text)


def save_figure(fig, path: Path, dpi: int = 110) -> None:
    """A matplotlib figure as PNG (laid out tight), written atomically, then closed."""
    import matplotlib.pyplot as plt

    try:
        fig.tight_layout()
        atomic_write(Path(path), lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))
    finally:
        plt.close(fig)


def dumps(obj: dict, indent: int | None = None) -> str:
    """Strict JSON text of a result object."""
    return json.dumps(jsonable(obj), indent=indent, allow_nan=False)


def write_json(path: Path, obj: dict) -> None:
    """A result object as strict, indented JSON."""
    write_text(path, dumps(obj, indent=2))
