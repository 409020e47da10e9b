"""The problems whose optima :func:`~glider_ocp.sensitivity.analysis.sensitivity`
differentiates: one thin adapter per problem over the generic KKT machinery.

An adapter states its NLP (a :class:`~glider_ocp.sensitivity.kkt.KKTSensitivity` on the
problem's own solver), its bounds, its nominal parameters p = [vehicle SI parameters;
problem parameters], its named problem and bound parameters, its outputs with their
derivatives, and how to solve it again (a nominal solve, a warm re-solve at perturbed
parameters). :class:`GlideProblem` adapts :class:`~glider_ocp.steady.SteadyGlide`,
:class:`CycleProblem` the cycle OCP of :class:`~glider_ocp.ocp.CycleOptimizer`; both use
only their public attributes.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..errors import InputError
from ..model import GliderModel
from ..solvers import TIGHT
from ..units import KNOT
from .kkt import KKTSensitivity, KKTSettings

if TYPE_CHECKING:
    from .analysis import Parameter

__all__ = ["CYCLE_KKT", "CycleProblem", "GlideProblem"]

#: The KKT settings of a cycle: always the sparse factorisation. Its KKT matrix is banded;
#: the dense path (numpy pinv, an SVD, below DENSE_MAX rows) took 1-2 s a solve at the 480
#: rows of 20 shooting intervals on a loaded machine (about 25 s for the sensitivities,
#: against 0.3 s sparse), and small collocation grids took it too.
CYCLE_KKT = KKTSettings(dense_max=0)


class GlideProblem:
    """The steady-glide NLP of :class:`~glider_ocp.steady.SteadyGlide` for one mode.

    ``mode`` ``"min_ballast"`` (the least ballast holding ``target_speed`` [m/s]) or
    ``"best_angle"`` (the fastest glide for ``ballast_kg``; its ballast is fixed by the
    bounds of m0, so ``ballast_kg`` is a bound parameter).
    """

    name = "glide"
    output_names = ("ballast_kg", "ballast_volume_l", "glide_angle_deg", "pitch_deg", "aoa_deg",
                    "speed_mps", "horizontal_speed_mps", "horizontal_speed_kn",
                    "vertical_speed_mps", "moving_mass_offset_m", "objective")
    output_units = ("kg", "L", "deg", "deg", "deg", "m/s", "m/s", "kn", "m/s", "m", "-")

    def __init__(self, model: GliderModel, mode: str = "min_ballast",
                 target_speed: float | None = None, ballast_kg: float | None = None,
                 direction: float = 1.0):
        from ..steady import PROBLEM_PARAMS, STEADY_VARS, SteadyGlide

        self.model, self.mode, self.direction = model, mode, float(direction)
        #: The answer of the problem: the least ballast for a speed, or the best speed for
        #: a ballast (whose ballast is given and so has no sensitivity).
        self.headline = "ballast_kg" if mode == "min_ballast" else "horizontal_speed_mps"
        self.sg = SteadyGlide(model)
        self.vars, self.qvars = STEADY_VARS, PROBLEM_PARAMS
        self.scale = STEADY_VARS.scale
        lo, hi = self.sg.bounds(self.direction)
        if mode == "min_ballast":
            ts = model.design_speed if target_speed is None else float(target_speed)
            if not ts > 0:
                raise InputError.of("target_speed_kn", f"{ts / KNOT:g}", "must be > 0")
            prob = {"w_speed": 0.0, "w_ballast": 1.0, "direction": self.direction,
                    "u_target": ts}
        elif mode == "best_angle":
            if ballast_kg is None or ballast_kg == 0:
                raise InputError.of("ballast_kg", 0, "a neutral glider does not glide; give "
                                    "m0 != 0")
            self.direction = 1.0 if ballast_kg > 0 else -1.0
            lo, hi = self.sg.bounds(self.direction)
            i = STEADY_VARS.index("m0")
            lo[i] = hi[i] = float(ballast_kg)
            prob = {"w_speed": 1.0, "w_ballast": 0.0, "direction": self.direction,
                    "u_target": 0.0}
        else:
            raise InputError(f"mode {mode}: must be min_ballast or best_angle")
        self.prob = prob
        self.lbx, self.ubx = lo / self.scale, hi / self.scale
        self.q = PROBLEM_PARAMS.pack(prob)
        n_lim = len(self.sg.limit_names)
        self.lbg = np.zeros(4 + n_lim)
        self.ubg = np.concatenate([np.zeros(4), np.full(n_lim, np.inf)])
        zs = ca.SX.sym("z", len(STEADY_VARS))
        ps = ca.SX.sym("p", len(model.params) + len(PROBLEM_PARAMS))
        nlp_f = self.sg.nlp  # built once
        self.kkt = KKTSensitivity(None, self.lbg, self.ubg, solver=nlp_f)
        x = STEADY_VARS.split(zs * self.scale)
        p = model.params.split(ps[: len(model.params)])
        uh = x.V * ca.cos(x.xi)
        qn = PROBLEM_PARAMS.split(ps[len(model.params):])
        obj = (-qn.w_speed * uh + qn.w_ballast * qn.direction * x.m0 / (p.mass * 0.01))
        deg = 180 / math.pi
        y = ca.vertcat(x.m0, 1e3 * x.m0 / p.rho, deg * x.xi, deg * x.theta, deg * x.alpha, x.V,
                       uh, uh / KNOT, -x.V * ca.sin(x.xi), x.rp1, obj)
        self._out = ca.Function("glide_outputs", [zs, ps],
                                [y, ca.jacobian(y, zs), ca.jacobian(y, ps)])

    @property
    def p_nominal(self) -> np.ndarray:
        return np.concatenate([self.model.p0, self.q])

    def problem_names(self) -> dict:
        from ..steady import PROBLEM_PARAMS

        out = {"__size__": (len(PROBLEM_PARAMS),)}
        if self.mode == "min_ballast":
            i = PROBLEM_PARAMS.index("u_target")
            ts = self.prob["u_target"]
            out.update({"target_speed_mps": (i, ts, 1.0, "m/s"),
                        "target_speed_kn": (i, ts / KNOT, KNOT, "kn"),
                        "u_target": (i, ts, 1.0, "m/s")})
        return out

    def bound_names(self) -> dict:
        if self.mode == "best_angle":
            i = self.vars.index("m0")
            return {"ballast_kg": ("m0", self.lbx[i] * self.scale[i], 1.0 / self.scale[i], "kg")}
        return {}

    def bound_direction(self, params: list[Parameter], x=None) -> np.ndarray | None:
        if not any(q.bound for q in params):
            return None
        B = np.zeros((len(self.scale), len(params)))
        for j, q in enumerate(params):
            if q.bound:
                B[self.vars.index(q.bound[0]), j] = q.bound[1]
        return B

    def solve(self, pfull: np.ndarray, x0: np.ndarray | None = None, lam=None,
              shift: np.ndarray | None = None) -> dict:
        """One IPOPT solve (scaled x); ``shift`` moves the bounds (scaled)."""
        lbx, ubx = self.lbx.copy(), self.ubx.copy()
        if shift is not None:
            lbx, ubx = lbx + shift, ubx + shift
        if x0 is None:
            x0 = self._x0(pfull)
        args = {"x0": np.clip(x0, lbx, ubx), "p": pfull, "lbx": lbx, "ubx": ubx,
                "lbg": self.lbg, "ubg": self.ubg}
        sol = self.sg.nlp(**args)
        st = self.sg.nlp.stats()
        ok = bool(st["success"])
        proven = st["return_status"] == "Infeasible_Problem_Detected"
        return {"ok": ok, "return_status": st["return_status"],
                "status": "ok" if ok else ("infeasible" if proven else "solver_failed"),
                "x": np.array(sol["x"]).ravel(), "lam_g": np.array(sol["lam_g"]).ravel(),
                "lam_x": np.array(sol["lam_x"]).ravel(), "f": float(sol["f"]),
                "lbx": lbx, "ubx": ubx}

    def resolve(self, pfull: np.ndarray, shift: np.ndarray | None = None,
                warm_from: dict | None = None) -> dict:
        """A re-solve at perturbed parameters (finite differences, Monte Carlo), started
        from the point of ``warm_from`` (a nominal :meth:`solve`) when given; ``shift`` moves
        the bounds (scaled)."""
        return self.solve(pfull, x0=None if warm_from is None else warm_from["x"], shift=shift)

    def _x0(self, pfull) -> np.ndarray:
        p = pfull[: len(self.model.params)]
        d = self.direction
        m0g = (self.lbx[self.vars.index("m0")] * self.scale[self.vars.index("m0")]
               if self.mode == "best_angle" else 0.25 * d * self.model.vehicle.ballast_capacity_kg)
        z = self.sg.guess(m0g, -d * math.radians(35), p)
        return np.array([z[0], z[1], -d * math.radians(35), z[2], m0g, 0.0]) / self.scale

    def outputs(self, x: np.ndarray, pfull: np.ndarray):
        y, jx, jp = self._out(x, pfull)
        return np.array(y).ravel(), np.array(jx), np.array(jp)

    def x_si_scale(self) -> np.ndarray:
        return self.scale

    def failure_message(self, pfull) -> str:
        p = pfull[: len(self.model.params)]
        if self.mode == "min_ballast":
            return self.sg.diagnose_target(self.prob["u_target"], self.direction, p)
        return f"no admissible steady glide with {self.lbx[4]:g} kg"


class CycleProblem:
    """The dive-climb cycle OCP of :class:`~glider_ocp.ocp.CycleOptimizer`.

    The NLP's variables include the two phase durations (free final time); outputs are
    functions of the nodes and durations: cycle_time_s = T1 + T2, horizontal_distance_m =
    x(T), mean_horizontal_speed_kn = x(T) / T / kn, energy_j = E(T), dive_time_s,
    climb_time_s, and the objective value.
    """

    name = "cycle"
    headline = "mean_horizontal_speed_kn"
    output_names = ("cycle_time_s", "dive_time_s", "climb_time_s", "horizontal_distance_m",
                    "mean_horizontal_speed_kn", "energy_j", "objective")
    output_units = ("s", "s", "s", "m", "kn", "J", "-")

    def __init__(self, model: GliderModel, optimizer=None, q: np.ndarray | None = None,
                 objective: str = "speed", intervals: int = 200, method: str = "collocation",
                 dof: str = "3dof", degree: int | None = None):
        from ..ocp import PROBLEM_PARAMS, make_optimizer

        self.model = model
        self.opt = optimizer or make_optimizer(model, objective, dof, method, intervals,
                                               degree=degree)
        self.q = self.opt.problem_values() if q is None else np.asarray(q, float)
        self.qvars = PROBLEM_PARAMS
        self.lbx, self.ubx = self.opt.bounds(model.p0, self.q)
        self.lbg, self.ubg = self.opt.lbg, self.opt.ubg
        npar = len(model.params)
        Pb = ca.SX.sym("P", npar + len(PROBLEM_PARAMS))
        lo, hi = self.opt.bounds_function(Pb[:npar], Pb[npar:])
        self._bounds_jac = ca.Function("bounds_jac", [Pb],
                                       [ca.jacobian(lo, Pb), ca.jacobian(hi, Pb)])
        t0 = time.perf_counter()
        # the KKT matrix of a cycle is sparse and banded whatever its size: always the sparse
        # LDL' (CYCLE_KKT)
        self.kkt = KKTSensitivity(self.opt.nlp_dict, self.lbg, self.ubg, solver=self.opt.nlp,
                                  settings=CYCLE_KKT)
        self.kkt.prepare()  # the mixed derivatives, once per problem
        L = self.opt.layout
        N, nx, nu, nz = L["N"], L["nx"], L["nu"], L["nz"]
        st = self.opt.problem.states
        self.iT = nx * (N + 1) + nu * N + nz * N
        n = self.opt.layout.size
        w = ca.SX.sym("w", n)
        P = ca.SX.sym("P", len(model.params) + len(PROBLEM_PARAMS))
        sx = st.scale
        dist = w[N * nx + st.index("x")] * sx[st.index("x")]
        # the energy of optimize's result, by the one definition (CycleProblem.cycle_energy)
        T1, T2 = 1000 * w[self.iT], 1000 * w[self.iT + 1]
        energy = self.opt.problem.cycle_energy(w[N * nx:(N + 1) * nx] * sx, T1 + T2,
                                               P[:npar], P[npar:])
        y = ca.vertcat(T1 + T2, T1, T2, dist, dist / (T1 + T2) / KNOT, energy)
        self._out = ca.Function("cycle_outputs", [w, P],
                                [y, ca.jacobian(y, w), ca.jacobian(y, P)])
        self.build_time = time.perf_counter() - t0
        self._scale = np.ones(n)
        self._tight: ca.Function | None = None

    @property
    def p_nominal(self) -> np.ndarray:
        return np.concatenate([self.model.p0, self.q])

    def problem_names(self) -> dict:
        qn = self.qvars
        v = qn.unpack(self.q)
        out = {"__size__": (len(qn),)}
        for name, unit in (("depth", "m"), ("top_depth", "m"), ("target_speed", "mps"),
                           ("energy_budget", "j"), ("time_budget", "s")):
            out[f"{name}_{unit}"] = (qn.index(name), v[name], 1.0, unit)
        out["target_speed_kn"] = (qn.index("target_speed"), v["target_speed"] / KNOT, KNOT, "kn")
        return out

    def bound_names(self) -> dict:
        return {}

    def bound_direction(self, params: list[Parameter], x: np.ndarray) -> np.ndarray | None:
        """d(bound)/d(theta) of each variable on the side it sits nearer to (n x k).

        The box limits of the cycle (pitch, moving-mass travel and speed, bladder, pump and
        valve flow, depth band) are the variables' bounds and move with their parameters.
        """
        D = ca.DM(np.column_stack([q.direction for q in params]))
        dl, du = (np.array(ca.mtimes(M, D)) for M in self._bounds_jac(self.p_nominal))
        if not (dl.any() or du.any()):
            return None
        upper = np.abs(x - self.ubx) < np.abs(x - self.lbx)
        return np.where(upper[:, None], du, dl)

    def solve(self, pfull: np.ndarray, warm: bool = False, shift=None) -> dict:
        npar = len(self.model.params)
        res = self.opt.solve(pfull[:npar], pfull[npar:], warm=warm, verify=False)
        if not res.ok:
            return {"ok": False, "return_status": res.message, "status": res.status}
        lbx, ubx = self.opt.bounds(pfull[:npar], pfull[npar:])
        return {"ok": True, "status": "ok", "x": res.w_opt, "lam_g": res.dual["lam_g"],
                "lam_x": res.dual["lam_x"], "f": res.objective_value, "lbx": lbx,
                "ubx": ubx, "result": res}

    def resolve(self, pfull: np.ndarray, shift: np.ndarray | None = None,
                warm_from: dict | None = None) -> dict:
        """A re-solve at perturbed parameters (finite differences, Monte Carlo), warm-started
        from ``warm_from`` (a nominal :meth:`solve`: its primal point and multipliers become
        the optimizer's ``last_solution``) when given. ``shift`` is unused (no cycle
        parameter acts through bounds)."""
        if warm_from is not None:
            self.opt.last_solution = {k: warm_from[k] for k in ("x", "lam_x", "lam_g")}
        return self.solve(pfull, warm=warm_from is not None)

    def tight_solve(self, pfull: np.ndarray, sol: dict) -> dict:
        """Warm-started IPOPT re-solve at tol 1e-12 from ``sol`` (for the KKT polish), with
        :data:`~glider_ocp.solvers.TIGHT`'s options."""
        if self._tight is None:
            # CycleOptimizer.nlpsol reuses the nominal solver's derivative functions
            self._tight = self.opt.nlpsol("cycle_tight", TIGHT.options())
        npar = len(self.model.params)
        lbx, ubx = self.opt.bounds(pfull[:npar], pfull[npar:])
        out = self._tight(x0=sol["x"], lam_x0=sol["lam_x"], lam_g0=sol["lam_g"], p=pfull,
                          lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg)
        ok = bool(self._tight.stats()["success"])
        return {"ok": ok, "return_status": self._tight.stats()["return_status"],
                "status": "ok" if ok else "solver_failed",
                "x": np.array(out["x"]).ravel(), "lam_g": np.array(out["lam_g"]).ravel(),
                "lam_x": np.array(out["lam_x"]).ravel(), "lbx": lbx, "ubx": ubx}

    def outputs(self, x, pfull):
        y, jx, jp = self._out(x, pfull)
        f, _, gf, gp = (np.array(v).ravel()
                        for v in self.kkt.nlp_grad(x, pfull, 1.0, np.zeros(self.kkt.ng)))
        return (np.concatenate([np.array(y).ravel(), f]), np.vstack([np.array(jx), gf[None]]),
                np.vstack([np.array(jp), gp[None]]))

    def x_si_scale(self) -> np.ndarray:
        """SI value per scaled NLP variable."""
        L = self.opt.layout
        pr = self.opt.problem
        N, nz = L["N"], L["nz"]
        parts = [np.tile(pr.states.scale, N + 1), np.tile(pr.controls.scale, N),
                 np.ones(nz * N), np.full(2, 1000.0)]
        if L["sizing"]:
            parts.append(np.array([1e-3, 1e-5]))
        return np.concatenate(parts)

    def failure_message(self, pfull) -> str:
        return "the cycle optimisation failed"

