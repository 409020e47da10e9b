"""An older commit checked out into a temporary git worktree, for the benchmarks that
measure this tree against it in one run (``bench_ocp_baseline``, ``bench_endurance``).

Usage::

    with old_tree("56e0899", keep=False) as old:
        ...  # run workers with PYTHONPATH=old and PYTHONPATH=ROOT, alternately
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@contextmanager
def old_tree(commit: str, keep: bool = False, prefix: str = "glider-ocp-old-") -> Iterator[Path]:
    """The commit ``commit`` of this repository in a temporary worktree (removed on exit
    unless ``keep``)."""
    tmp = Path(tempfile.mkdtemp(prefix=prefix))
    old = tmp / "tree"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(old), commit],
                   check=True, capture_output=True)
    try:
        yield old
    finally:
        if not keep:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)],
                           capture_output=True)
            shutil.rmtree(tmp, ignore_errors=True)
