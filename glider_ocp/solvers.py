"""IPOPT settings as named presets, in one place.

Every nonlinear program of the package (steady glide, Myring fit, force-table fit, the cycle
OCP and its cold, fall-back, warm and tight solves, the KKT polish) takes its options from an
:class:`IpoptSettings` preset here instead of an option dict of its own. A preset is a frozen
dataclass: ``replace(COLD, max_iter=200)`` gives a variant, ``settings.options()`` the
``ca.nlpsol`` option dict, and ``extra`` passes any other IPOPT or CasADi option through.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from types import MappingProxyType

from .errors import check_interrupt

__all__ = [
    "COLD",
    "FALLBACK",
    "FIT",
    "OCP_BASE",
    "QUIET",
    "SHOOTING_COLD",
    "STEADY",
    "TIGHT",
    "WARM",
    "IpoptSettings",
    "Solve",
    "preset",
    "shared_nlpsol",
    "solve_with_fallback",
]


@dataclass(frozen=True)
class IpoptSettings:
    """The IPOPT options of one kind of solve.

    Fields left ``None`` keep IPOPT's own default.
    """

    #: Convergence tolerance (IPOPT ``tol``).
    tol: float | None = None
    #: "Acceptable" tolerance and the iterations it must hold for (``acceptable_tol``/``_iter``).
    acceptable_tol: float | None = None
    acceptable_iter: int | None = None
    #: Iteration cap (``max_iter``).
    max_iter: int | None = None
    #: Wall-time cap [s] (``max_wall_time``).
    max_wall_time: float | None = None
    #: Barrier update: ``"adaptive"`` or ``"monotone"`` (``mu_strategy``).
    mu_strategy: str | None = None
    #: Globalisation of the adaptive update (``adaptive_mu_globalization``).
    adaptive_mu_globalization: str | None = None
    #: Initial barrier parameter (``mu_init``).
    mu_init: float | None = None
    #: Sparse linear solver (``linear_solver``).
    linear_solver: str | None = None
    #: MUMPS scaling (0 none, 1 diagonal, 77 automatic; ``mumps_scaling``).
    mumps_scaling: int | None = None
    #: Warm start from the given primal and dual point, with these bound pushes.
    warm_start: bool = False
    warm_start_push: float = 1e-9
    #: Evaluate the original bounds at the solution (``honor_original_bounds``).
    honor_original_bounds: bool | None = None
    #: CasADi: raise when IPOPT fails (``error_on_fail``) and show evaluation warnings.
    error_on_fail: bool = False
    show_eval_warnings: bool | None = None
    #: Any further option, passed through as written (``"ipopt.xxx"`` or a CasADi option).
    extra: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))

    def options(self, **overrides) -> dict:
        """The ``ca.nlpsol`` option dict; ``overrides`` are raw option names and values."""
        o: dict = {"print_time": False, "error_on_fail": self.error_on_fail,
                   "ipopt.print_level": 0, "ipopt.sb": "yes"}
        if self.show_eval_warnings is not None:
            o["show_eval_warnings"] = self.show_eval_warnings
        for name in ("tol", "acceptable_tol", "acceptable_iter", "max_iter", "max_wall_time",
                     "mu_strategy", "adaptive_mu_globalization", "mu_init", "linear_solver",
                     "mumps_scaling"):
            v = getattr(self, name)
            if v is not None:
                o[f"ipopt.{name}"] = v
        if self.honor_original_bounds is not None:
            o["ipopt.honor_original_bounds"] = "yes" if self.honor_original_bounds else "no"
        if self.warm_start:
            o["ipopt.warm_start_init_point"] = "yes"
            for k in ("bound_push", "mult_bound_push", "slack_bound_push"):
                o[f"ipopt.warm_start_{k}"] = self.warm_start_push
        o.update(self.extra)
        o.update(overrides)
        return o

    def with_extra(self, **extra) -> IpoptSettings:
        """A copy with more pass-through options (``{"ipopt.xxx": v}`` style names)."""
        return replace(self, extra=MappingProxyType({**self.extra, **extra}))


#: Small, well-posed fits (Myring shape, force tables, KKT polish): IPOPT's defaults, silent.
QUIET = IpoptSettings()
#: Least-squares fits: as QUIET, tighter.
FIT = IpoptSettings(tol=1e-12)
#: The steady-glide NLP (4 unknowns): tight, adaptive barrier, 200 iterations.
STEADY = IpoptSettings(tol=1e-10, acceptable_tol=1e-8, max_iter=200, mu_strategy="adaptive",
                       show_eval_warnings=False)

#: The cycle OCP's common settings. MUMPS unscaled (``mumps_scaling`` 0): with its default
#: scaling the 6-DOF cycle at 200 intervals does not converge in minutes.
OCP_BASE = IpoptSettings(tol=1e-7, acceptable_tol=1e-5, acceptable_iter=8, max_iter=600,
                     linear_solver="mumps", mumps_scaling=0, honor_original_bounds=True,
                     show_eval_warnings=False)
#: A cold cycle solve: the adaptive barrier update without its monotone safeguard takes
#: 21-41 iterations on the default cycles (3-DOF and 6-DOF, 100-200 intervals), against
#: 50-150 for the monotone update, whose count swings with rounding. Unscaled MUMPS makes
#: each factorisation slow when the iterates diverge: a cold solve that has not converged
#: within 80 iterations or 30 s is repeated with :data:`FALLBACK`.
COLD = replace(OCP_BASE, mu_strategy="adaptive", adaptive_mu_globalization="never-monotone-mode",
               max_iter=80, max_wall_time=30.0)
#: The cold solve's fall-back: the monotone update and MUMPS's diagonal scaling (1). With
#: MUMPS's default (77) a factorisation of the 6-DOF cycle at 200 intervals does not finish
#: in minutes (the 6-DOF sizing for 1.65 kn at 400 m hung there; with 1 it solves in 79
#: iterations, 11 s); on the 24 3-DOF cycles of the built-in vehicles both give the same
#: answers. The wall-time cap stops a fall-back that goes nowhere.
FALLBACK = replace(OCP_BASE, mu_strategy="monotone", mumps_scaling=1, max_wall_time=120.0)
#: A cold solve of the cycle by implicit multiple shooting (its fall-back: :data:`COLD`): the
#: monotone update from mu 0.01. The adaptive update wanders there (Seaglider's cycle to
#: 250 m at 100 intervals: no convergence in 80 iterations, intervals stretched to 200 s,
#: the condensed Hessian regularised by up to 1e6), the monotone one converges in 29-41
#: iterations on the KIOST and Seaglider cycles at 100 and 200 intervals
#: (scripts/bench_shooting.py).
SHOOTING_COLD = replace(FALLBACK, mu_init=1e-2)
#: A warm re-solve from the last optimum (sensitivity checks, Monte Carlo): a small initial
#: barrier, MUMPS's diagonal scaling (with 77 a 6-DOF warm re-solve at 200 intervals took
#: 755 s for one iteration), a 30 s cap.
WARM = replace(OCP_BASE, warm_start=True, mu_init=1e-6, mu_strategy="adaptive", mumps_scaling=1,
               max_wall_time=30.0)
#: A tight re-solve (finite-difference checks of sensitivities): tol 1e-12 from a warm start.
TIGHT = replace(OCP_BASE, tol=1e-12, acceptable_tol=1e-10, max_iter=500, warm_start=True,
                mu_init=1e-8)

_PRESETS = {"quiet": QUIET, "fit": FIT, "steady": STEADY, "cold": COLD, "fallback": FALLBACK,
            "warm": WARM, "tight": TIGHT, "shooting_cold": SHOOTING_COLD}


#: CasADi's names of an nlpsol's derivative functions, by the option that passes them in.
DERIVATIVE_FUNCTIONS = (("grad_f", "nlp_grad_f"), ("jac_g", "nlp_jac_g"),
                        ("hess_lag", "nlp_hess_l"))


def shared_nlpsol(name: str, nlp, options: dict, derivatives: dict, plugin: str = "ipopt"):
    """``casadi.nlpsol(name, plugin, nlp, options)`` with the derivative functions
    ``derivatives`` (``grad_f``, ``jac_g``, ``hess_lag``); when that dict is empty, this
    solver's own are generated and put into it, for the next solver of the same NLP (a warm,
    capped, tight or code-generation one then builds in milliseconds and takes the same
    numbers)."""
    import casadi as ca

    solver = ca.nlpsol(name, plugin, nlp, {**options, **derivatives})
    if not derivatives:
        derivatives.update({key: solver.get_function(fname)
                            for key, fname in DERIVATIVE_FUNCTIONS})
    return solver


def preset(name: str) -> IpoptSettings:
    """The preset called ``name`` (quiet, fit, steady, cold, fallback, warm, tight,
    shooting_cold)."""
    try:
        return _PRESETS[name]
    except KeyError:
        raise ValueError(f"IPOPT preset {name!r}: one of {', '.join(_PRESETS)}") from None


@dataclass
class Solve:
    """One solve, possibly in two attempts (see :func:`solve_with_fallback`)."""

    #: The solver's outputs (``x``, ``f``, ``g``, ``lam_x``, ``lam_g``, ...) of the last attempt.
    sol: dict
    #: ``solver.stats()`` of the last attempt (``success``, ``return_status``, ...).
    stats: dict
    #: IPOPT iterations of all attempts together.
    iterations: int
    #: Wall time [s] of all attempts together.
    wall_time: float
    #: Whether the fall-back solver ran.
    fell_back: bool = False

    @property
    def success(self) -> bool:
        return bool(self.stats["success"])


def solve_with_fallback(solver, fallback=None, **args) -> Solve:
    """Solve with ``solver``; when that does not succeed, solve again with ``fallback`` (if
    given) from the same start ``args``. Iterations and wall time add up over both attempts.

    Parameters
    ----------
    solver, fallback : casadi.Function
        ``nlpsol`` instances on the same NLP (the fall-back typically :data:`FALLBACK`'s).
    **args
        The solver's inputs (``x0``, ``p``, ``lbx``, ``ubx``, ``lbg``, ``ubg``, ...).
    """
    t0 = time.perf_counter()
    sol = solver(**args)
    check_interrupt()  # CasADi's IPOPT turns Ctrl-C into a failed solve: stop, not fall back
    stats = solver.stats()
    iterations = int(stats.get("iter_count", 0))
    fell_back = False
    if not stats["success"] and fallback is not None:
        sol = fallback(**args)
        check_interrupt()
        stats = fallback.stats()
        iterations += int(stats.get("iter_count", 0))
        fell_back = True
    return Solve(sol, stats, iterations, time.perf_counter() - t0, fell_back)
