"""The independent check of an optimal cycle: its controls re-simulated by CVODES.

The optimum is re-simulated under the same piecewise-constant controls; a schedule whose
re-simulation misses the optimum or breaks a limit is not a success
(``"verification_failed"``).
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

from ..actuators import ballast_range
from ..errors import check_interrupt
from ..integrators import cvodes_integrator
from .problem import PROBLEM_PARAMS, CycleProblem
from .result import CycleResult

#: Largest path-constraint violation on the re-simulated nodes (a fraction of its limit).
MAX_VIOLATION = 1e-2


class CycleVerifier:
    """CVODES re-simulation of a cycle's controls on ``intervals`` intervals.

    Parameters
    ----------
    problem : CycleProblem
    intervals : int
        Intervals of the cycles it checks.
    """

    def __init__(self, problem: CycleProblem, intervals: int):
        self.problem = problem
        self.intervals = int(intervals)

    @cached_property
    def simulator(self) -> ca.Function:
        """CVODES over the intervals, the controls held per interval, [p; dt] per interval."""
        integ = cvodes_integrator(self.problem.f_tau, 1.0, name="cycle_cvodes")
        return integ.mapaccum("cycle_resim", self.intervals)

    @cached_property
    def path_function(self) -> ca.Function:
        """Every normalised path constraint (:meth:`CycleProblem.path`) of one node, numeric:
        (x, u, p, [capacity, pump cap], q) -> h >= 0."""
        pr = self.problem
        xs, x = pr.states.sym("x")
        us, u = pr.controls.sym("u")
        ps, p = pr.params.sym("p")
        qs, prob = PROBLEM_PARAMS.sym("q")
        cap = ca.SX.sym("cap", 2)
        lohi = (-0.5 * cap[0], 0.5 * cap[0]) if pr.sizing else ballast_range(p)
        return ca.Function("path_n", [xs, us, ps, cap, qs],
                           [ca.vertcat(*pr.path(x, u, p, lohi, cap[1], prob))])

    def __call__(self, res: CycleResult, p: np.ndarray, q: np.ndarray) -> None:
        """Re-simulate the controls with CVODES; record the errors; fail if they are large.

        ``resim_final_error``: largest |x| or |z| error at the end of the cycle [m].
        ``max_constraint_violation``: largest violation of a path constraint on the
        re-simulated nodes, as a fraction of its limit; above :data:`MAX_VIOLATION` the
        schedule fails.
        """
        N = self.intervals
        pr = self.problem
        dt = np.diff(res.t)
        Pext = np.vstack([np.repeat(p[:, None], N, axis=1), dt[None, :]])
        Xr = np.array(self.simulator(x0=res.X[:, 0], u=res.U, p=Pext)["xf"])
        check_interrupt()  # Ctrl-C inside CVODES: stop the run
        Xr = np.hstack([res.X[:, :1], Xr])
        st = pr.states
        err = max(abs(Xr[st.index("x"), -1] - res.X[st.index("x"), -1]),
                  abs(Xr[st.index("z"), -1] - res.X[st.index("z"), -1]))
        cap = np.array([res.capacity, res.pump_flow if pr.sizing
                        else pr.model.numeric(p).pump_flow])
        Ul = np.hstack([res.U, res.U[:, -1:]])
        viol = 0.0
        for k in range(N + 1):
            h = np.array(self.path_function(Xr[:, k], Ul[:, k], p, cap, q)).ravel()
            viol = max(viol, float(np.max(-h)))
        res.resim_final_error = float(err)
        res.max_constraint_violation = max(viol, 0.0)
        tol = max(1.0, 1e-3 * abs(res.distance))
        if err > tol or viol > MAX_VIOLATION:
            res.status = "verification_failed"
            res.message = (f"re-simulation with CVODES misses the optimum: final position error "
                           f"{err:.3g} m (tolerance {tol:.3g} m), largest constraint violation "
                           f"{viol:.3g}: refine --intervals or raise --degree")
