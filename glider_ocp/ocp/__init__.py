"""Trajectory optimisation: pump and moving-mass schedules over dive-climb cycles.

Three separate parts, as in rockit:

* the **problem** (:class:`CycleProblem`, :mod:`.problem`): the dynamics of
  :class:`~glider_ocp.dynamics.GliderDynamics` with the actuators written as rates
  (moving-mass velocity, pump flow, valve flow) so that their limits are bounds of the node
  variables or smooth path constraints, the objective, the path and boundary constraints,
  and the problem parameters (:data:`PROBLEM_PARAMS`);
* the **transcription** (:class:`MultipleShooting` with one implicit collocation step an
  interval, its stage equations solved by Newton's method inside the step, or RK4;
  :class:`Collocation` with Legendre points; :mod:`.transcription`) on a
  :class:`CycleGrid` (:mod:`.grid`), which turns the problem into an NLP with a ``map``
  over the stages;
* the **solver** (:class:`CycleOptimizer`, :mod:`.optimizer`): IPOPT on that NLP, built
  once, its options from the presets of :mod:`glider_ocp.solvers`; vehicle and problem
  parameters are passed at solve time, and a solve can warm-start from the last.

A cycle is two phases of free duration: the dive from the top of the depth band to its
bottom, and the climb back. Every state but the horizontal position and the energy is
periodic, so the schedule can be flown cycle after cycle. The top of the band defaults to
3 m, below the surface layer of the dynamics (the hull fully submerged); the surface
interval itself is not part of the cycle.

The optimum is re-simulated with CVODES under the same piecewise-constant controls
(:mod:`.verify`); a schedule whose re-simulation misses the optimum or breaks a limit is not
a success. The initial guesses are in :mod:`.guesses`, the policy of what to solve in which
order (speed first, the others from it, finer transcriptions on a failed check, the
diagnosis of a failed request) in :mod:`.strategy`.
"""

from __future__ import annotations

from ..solvers import COLD, FALLBACK, OCP_BASE
from .grid import MAX_INTERVALS, MIN_INTERVALS, CycleGrid, phase_grid, time_grid
from .guesses import GUESSES
from .optimizer import CycleOptimizer
from .problem import (
    BOX_SCALE,
    COURSE_OBJECTIVES,
    NO_TIME_BUDGET,
    OBJECTIVES,
    OCP_ACTUATOR_STATES,
    OCP_CONTROLS,
    PATH_LIMITS,
    PROBLEM_PARAMS,
    RANGE_TIME_BUDGET,
    SPEED_HOLDS,
    CycleProblem,
    Regularisation,
    default_time_budget,
    leg_depths,
)
from .result import CycleResult
from .strategy import (
    DEFAULT_INTERVALS,
    FALLBACK_DEGREE,
    FASTEST_MARGIN,
    GRID_REFINEMENT,
    LEAST_ENERGY_INTERVALS,
    SIZING_TIME_FACTOR,
    RefinementPolicy,
    best_steady_glides,
    check_energy_budget,
    course_refusal,
    course_requirement,
    diagnose_cycle,
    least_cycle_energy,
    make_optimizer,
    refinement_steps,
    shooting_substeps,
    solve_cycle,
)
from .transcription import (
    COLLOCATION_DEGREE,
    MAX_DEGREE,
    RK4_MAX_STEP,
    SHOOTING_SCHEMES,
    Collocation,
    MultipleShooting,
    NlpLayout,
    check_degree,
)
from .verify import CycleVerifier

#: IPOPT settings shared by the cold and the warm solver, as an option dict
#: (:data:`glider_ocp.solvers.OCP_BASE`; kept for callers of the dict form).
IPOPT_OPTIONS = OCP_BASE.options()
#: IPOPT settings of a cold solve, as an option dict (:data:`glider_ocp.solvers.COLD`).
COLD_OPTIONS = COLD.options()
#: IPOPT settings of the cold solve's fall-back (:data:`glider_ocp.solvers.FALLBACK`).
FALLBACK_OPTIONS = FALLBACK.options()

__all__ = [
    "BOX_SCALE",
    "COLD_OPTIONS",
    "COLLOCATION_DEGREE",
    "COURSE_OBJECTIVES",
    "DEFAULT_INTERVALS",
    "FALLBACK_DEGREE",
    "FALLBACK_OPTIONS",
    "FASTEST_MARGIN",
    "GRID_REFINEMENT",
    "GUESSES",
    "IPOPT_OPTIONS",
    "LEAST_ENERGY_INTERVALS",
    "MAX_DEGREE",
    "MAX_INTERVALS",
    "MIN_INTERVALS",
    "NO_TIME_BUDGET",
    "OBJECTIVES",
    "OCP_ACTUATOR_STATES",
    "OCP_CONTROLS",
    "PATH_LIMITS",
    "PROBLEM_PARAMS",
    "RANGE_TIME_BUDGET",
    "RK4_MAX_STEP",
    "SHOOTING_SCHEMES",
    "SIZING_TIME_FACTOR",
    "SPEED_HOLDS",
    "Collocation",
    "CycleGrid",
    "CycleOptimizer",
    "CycleProblem",
    "CycleResult",
    "CycleVerifier",
    "MultipleShooting",
    "NlpLayout",
    "RefinementPolicy",
    "Regularisation",
    "best_steady_glides",
    "check_degree",
    "check_energy_budget",
    "course_refusal",
    "course_requirement",
    "default_time_budget",
    "diagnose_cycle",
    "least_cycle_energy",
    "leg_depths",
    "make_optimizer",
    "phase_grid",
    "refinement_steps",
    "shooting_substeps",
    "solve_cycle",
    "time_grid",
]
