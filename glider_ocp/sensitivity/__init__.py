"""Exact parametric sensitivities of every optimum, and what parameter uncertainty does to them.

In the style of a generic NLP differentiator with a thin adapter per problem:

- :mod:`.kkt`: the KKT machinery (:class:`KKTSensitivity`, :class:`KKTPoint`, its
  factorisation, the one-sided derivatives' LCP, :class:`SensitivityRefusedError`), which
  sees only an NLP {x, p, f, g}, its bounds and a solution; its knobs in :class:`KKTSettings`.
- :mod:`.problems`: the adapters :class:`GlideProblem` (the steady glide,
  :class:`~glider_ocp.steady.SteadyGlide`) and :class:`CycleProblem` (the dive-climb cycle OCP
  with free phase durations, :class:`~glider_ocp.ocp.CycleOptimizer`).
- :mod:`.analysis`: the driver :func:`sensitivity`, parameters by their public names
  (:func:`resolve_parameters`), :class:`SensitivityResult` (elasticities, first-order
  uncertainty propagation), its checks by re-solving (:func:`finite_differences`,
  :func:`monte_carlo`), :func:`ranking` and :func:`trajectory_sensitivity` of a simulation.

The ``glider-ocp sensitivity`` command is :mod:`glider_ocp.app.commands.sensitivity`, the
report section :mod:`glider_ocp.app.report.sensitivity`, the tornado plot
:func:`glider_ocp.app.plots.plot_tornado`.

Units: ``jacobian[output][parameter]`` is d(output)/d(parameter), each in the unit its name
states (``glide_angle_deg`` in degrees, ``pitch_limit_deg`` per degree, ``mean_horizontal_
speed_kn`` in knots); names without a unit suffix (K_D0 [kg/m], K_L [kg/m/rad], ...) are SI.
Elasticities (d y / d p) (p / y) are dimensionless.
"""

from __future__ import annotations

from .analysis import (
    DEFAULT_PARAMS,
    Parameter,
    SensitivityResult,
    finite_differences,
    monte_carlo,
    parse_std,
    ranking,
    relative_error,
    resolve_parameters,
    sensitivity,
    trajectory_sensitivity,
    vehicle_parameter_names,
)
from .kkt import (
    DENSE_MAX,
    KINK_TOL,
    MAX_PREDICT,
    SOLVE_TOL,
    SOLVE_TOL_REFINE,
    KKTPoint,
    KKTSensitivity,
    KKTSettings,
    SensitivityRefused,
    SensitivityRefusedError,
)
from .problems import CycleProblem, GlideProblem

__all__ = ["DEFAULT_PARAMS", "DENSE_MAX", "KINK_TOL", "MAX_PREDICT", "SOLVE_TOL",
           "SOLVE_TOL_REFINE", "CycleProblem", "GlideProblem", "KKTPoint", "KKTSensitivity",
           "KKTSettings", "Parameter", "SensitivityRefused", "SensitivityRefusedError",
           "SensitivityResult", "finite_differences", "monte_carlo", "parse_std", "ranking",
           "relative_error", "resolve_parameters", "sensitivity", "trajectory_sensitivity",
           "vehicle_parameter_names"]
