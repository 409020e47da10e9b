"""The Monte-Carlo re-solves of ``sensitivity --monte-carlo`` on the sweep engine.

:func:`~glider_ocp.sensitivity.monte_carlo` draws the samples and reduces the outputs; this
module solves them: :func:`sample_solver` returns the ``solve_samples`` callable it takes,
which cuts the samples into chunks and runs them with :func:`~.engine.run_chunks` (in this
process on the problem already built, or on workers that rebuild the problem once from its
:class:`Recipe`). Every sample is re-solved from the nominal optimum, wherever it runs, so
the numbers do not depend on the executor.
"""

from __future__ import annotations

import math
import pickle
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..vehicle import parse_vehicle
from .engine import EngineSettings, run_chunks
from .space import Chunk

__all__ = ["Recipe", "recipe_of", "sample_solver"]

#: Samples per chunk at most (a cycle re-solve is about 0.2 s: a chunk of 25 is 5 s).
MC_CHUNK = {"glide": 2000, "cycle": 25}


@dataclass(frozen=True)
class Recipe:
    """How a worker rebuilds a sensitivity problem (picklable): the vehicle file and the
    problem's settings (:func:`recipe_of`), with the nominal optimum to start from."""

    kind: str
    vehicle_text: str
    vehicle_source: str
    settings: tuple
    density: object = field(default=None, compare=False)
    warm: dict | None = field(default=None, compare=False, hash=False)
    #: the sensitivity parameters the samples move (their directions in p)
    params: tuple = field(default=(), compare=False, hash=False)

    def key(self) -> tuple:
        return ("monte_carlo", self.kind, self.vehicle_text, self.settings)

    def build(self):
        from ..model import GliderModel

        model = GliderModel(parse_vehicle(self.vehicle_text, self.vehicle_source),
                            density=self.density)
        s = dict(self.settings)
        if self.kind == "glide":
            from ..sensitivity import GlideProblem

            prob = GlideProblem(model, s["mode"], target_speed=s["target_speed"],
                                ballast_kg=s["ballast_kg"], direction=s["direction"])
        else:
            from ..ocp import make_optimizer
            from ..sensitivity import CycleProblem

            opt = make_optimizer(model, s["objective"], s["dof"], s["method"], s["intervals"],
                                 degree=s["degree"], speed_hold=s["speed_hold"])
            prob = CycleProblem(model, opt, np.asarray(s["q"], float))
        return _SampleSolver(prob, self.warm, list(self.params))


def recipe_of(problem, warm_from: dict | None, params) -> Recipe | None:
    """The :class:`Recipe` of a :class:`~glider_ocp.sensitivity.GlideProblem` or
    :class:`~glider_ocp.sensitivity.CycleProblem` (None when it cannot travel: a vehicle
    without its file text, an ocean that does not pickle, RK4 shooting). A cycle's method
    and degree are its optimizer's: collocation or implicit shooting, each with its degree."""
    from ..ocp import Collocation

    model = problem.model
    veh = model.vehicle
    if not veh.text:
        return None
    try:
        pickle.dumps(model.density)
    except Exception:
        return None
    warm = None if warm_from is None else {k: np.asarray(warm_from[k]) for k in
                                           ("x", "lam_x", "lam_g") if k in warm_from}
    if problem.name == "glide":
        i = problem.vars.index("m0")
        ballast = (float(problem.lbx[i] * problem.scale[i]) if problem.mode == "best_angle"
                   else None)
        settings = (("mode", problem.mode), ("target_speed", float(problem.prob["u_target"])
                                             if problem.mode == "min_ballast" else None),
                    ("ballast_kg", ballast), ("direction", float(problem.direction)))
    else:
        opt = problem.opt
        if isinstance(opt.method, Collocation):
            method = "collocation"
        elif getattr(opt.method, "rk", None) is not None and opt.method.substeps == 1:
            method = "shooting"  # implicit shooting: its step has a degree, as collocation
        else:
            # RK4 shooting: make_optimizer sizes its substeps from a depth hint the recipe
            # does not know; the samples are solved here, on the problem built
            return None
        settings = (("objective", opt.problem.objective), ("dof", opt.problem.dof),
                    ("method", method), ("intervals", int(opt.method.intervals)),
                    ("degree", int(opt.method.degree)),
                    ("speed_hold", opt.problem.speed_hold),
                    ("q", tuple(float(v) for v in problem.q)))
    return Recipe(problem.name, veh.text, veh.source or veh.name, settings, model.density, warm,
                  tuple(params))


class _SampleSolver:
    """Re-solves samples of one problem from its nominal optimum (a chunk's values are the
    samples' steps along the parameters, :func:`~glider_ocp.sensitivity.analysis.
    sample_point`)."""

    def __init__(self, problem, warm: dict | None, params: list):
        self.problem, self.warm, self.params = problem, warm, params
        self.pfull = problem.p_nominal

    def solve_chunk(self, chunk) -> list[tuple[int, dict]]:
        from ..errors import check_interrupt
        from ..sensitivity.analysis import sample_point

        pr = self.problem
        rows = []
        for k, delta in zip(chunk.indices, chunk.values, strict=True):
            check_interrupt()
            p, shift = sample_point(pr, self.params, np.asarray(delta, float), self.pfull)
            s = pr.resolve(p, shift, self.warm)
            if s["ok"]:
                rows.append((int(k), {"status": "ok", "y": pr.outputs(s["x"], p)[0].tolist()}))
            else:
                rows.append((int(k), {"status": s.get("status", "failed")}))
        return rows


def sample_solver(problem, params, warm_from: dict | None, settings: EngineSettings,
                  progress: Callable[[int], None] | None = None,
                  chunk: int | None = None) -> Callable:
    """The ``solve_samples(deltas) -> [outputs or None]`` of
    :func:`~glider_ocp.sensitivity.monte_carlo` on the engine (``settings``): in this process
    on ``problem`` itself (one worker, or a problem that cannot travel), else on workers that
    rebuild it once each. ``params``: the sensitivity parameters the samples move;
    ``progress(k)``: k more samples solved."""
    recipe = None if settings.kind == "serial" else recipe_of(problem, warm_from, params)
    if recipe is None:
        settings = EngineSettings(1)

    def solve_samples(deltas: np.ndarray) -> list:
        n = len(deltas)
        size = chunk or max(1, min(MC_CHUNK.get(problem.name, 25),
                                   math.ceil(n / (4 * settings.workers))))
        # a chunk's values: its rows of the (n, k) steps (a slice pickles only itself)
        chunks = (Chunk(c, range(a, min(a + size, n)), deltas[a:a + size])
                  for c, a in enumerate(range(0, n, size)))
        out: list = [None] * n

        def got(res) -> None:
            for k, row in res.rows:
                out[k] = row.get("y") if row.get("status") == "ok" else None
            if progress:
                progress(len(res.rows))

        if recipe is None:  # the problem built here: this process solves every chunk
            local = _SampleSolver(problem, warm_from, list(params))
            run_chunks(None, chunks, settings, got, task=lambda _, c: _local_result(local, c))
        else:
            run_chunks(recipe, chunks, settings, got)
        return out

    return solve_samples


def _local_result(solver: _SampleSolver, chunk):
    import time

    from .engine import ChunkResult

    t0 = time.perf_counter()
    rows = solver.solve_chunk(chunk)
    return ChunkResult(chunk.id, rows, time.perf_counter() - t0, "")
