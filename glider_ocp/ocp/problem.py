"""The cycle problem: states, controls, parameters, dynamics, path and box constraints, the
boundary conditions and the objectives, independent of any discretisation.

The dynamics are those of :class:`~glider_ocp.dynamics.GliderDynamics` with the actuators
written as rates (moving-mass velocity, pump flow, valve flow), so that their limits are
bounds of the node variables or smooth path constraints. A cycle is two phases of free
duration: the dive from the top of the depth band to its bottom, and the climb back. Every
state but the horizontal position and the energy is periodic (:meth:`CycleProblem.boundary`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from types import SimpleNamespace

import casadi as ca
import numpy as np

from ..dynamics import GliderDynamics
from ..errors import InputError
from ..model import GliderModel
from ..units import mps_to_kn
from ..variables import Var, VarSet

OBJECTIVES = ("speed", "energy", "range", "sizing")
#: Default cycle-time budget of the range objective [s].
RANGE_TIME_BUDGET = 3600.0
#: The time budget of the other objectives unless given [s]: practically none.
NO_TIME_BUDGET = 1e5


def default_time_budget(objective: str) -> float | None:
    """The cycle-time budget [s] of ``objective`` when the caller gives none: range needs a
    finite one (distance per cycle grows without bound in time, ever shallower glides), the
    others practically none; sizing (None) sets its own from the fastest cycle."""
    return {"range": RANGE_TIME_BUDGET, "sizing": None}.get(objective, NO_TIME_BUDGET)

#: Actuator states of the OCP (the rudder is held at zero: the cycle is flown straight).
OCP_ACTUATOR_STATES = VarSet([
    Var("rp1", "m", scale=0.05, description="moving-mass position, forward positive"),
    Var("dV", "m^3", scale=1e-3, description="bladder volume relative to neutral, + lighter"),
    Var("energy", "J", 0.0, np.inf, 1e4, "pump energy used"),
])
#: Controls of the OCP: rates, so that every actuator limit is a smooth constraint.
OCP_CONTROLS = VarSet([
    Var("rp1_rate", "m/s", scale=2e-3, description="moving-mass velocity"),
    Var("q_pump", "m^3/s", 0.0, np.inf, 1e-5, "pump flow into the bladder"),
    Var("q_valve", "m^3/s", 0.0, np.inf, 1e-5, "valve flow out of the bladder"),
])
#: Parameters of the problem (beside the vehicle's), passed at solve time.
PROBLEM_PARAMS = VarSet([
    Var("depth", "m", description="bottom of the depth band"),
    Var("top_depth", "m", description="top of the depth band"),
    Var("target_speed", "m/s", description="required mean (energy) or straight-leg (sizing) "
                                           "horizontal speed"),
    Var("energy_budget", "J", description="energy per cycle (range)"),
    Var("time_budget", "s", description="longest cycle time"),
])
#: Path constraints g(x, u) >= 0, each normalised, with the limit each one expresses.
PATH_LIMITS = ("pitch_limit", "pitch_limit", "aoa_limit", "aoa_limit", "moving_mass_travel",
               "moving_mass_travel", "ballast_capacity", "ballast_capacity",
               "moving_mass_speed", "moving_mass_speed", "pump_flow", "pump_power",
               "valve_flow", "depth_band", "depth_band")


#: Normalising scale of each box limit in :meth:`CycleProblem.path` (a parameter's name or m).
BOX_SCALE = {"theta": "pitch_limit", "rp1": "travel", "dV": "ballast_capacity",
             "z": 100.0, "rp1_rate": "moving_mass_speed", "q_pump": "pump_cap",
             "q_valve": "valve_flow"}


@dataclass(frozen=True)
class CycleProblem:
    """A dive-climb cycle problem.

    Parameters
    ----------
    model : GliderModel
    objective : {"speed", "energy", "range", "sizing"}
        ``speed``: maximise x(T)/T. ``energy``: minimise E(T)/x(T) with x(T)/T >= target.
        ``range``: maximise x(T) with E(T) <= energy budget and T <= time budget (the
        distance grows without bound in time, so the CLI defaults the budget to 1 h).
        ``sizing``: minimise the bladder capacity C, with the vehicle's pump (the flow the
        schedule uses at most is reported as the pump flow it needs), with the horizontal
        speed >= target on average over the straight parts (the middle half of the depth
        band).
    dof : {"3dof", "6dof"}
    """

    model: GliderModel
    objective: str = "speed"
    dof: str = "3dof"

    def __post_init__(self):
        if self.objective not in OBJECTIVES:
            raise InputError(f"objective {self.objective}: must be one of "
                             f"{', '.join(OBJECTIVES[:3])} (or --problem sizing)",
                             field="objective")

    @cached_property
    def dynamics(self) -> GliderDynamics:
        return GliderDynamics(self.model, self.dof)

    @cached_property
    def states(self) -> VarSet:
        return VarSet([*self.dynamics.rigid, *OCP_ACTUATOR_STATES])

    @property
    def controls(self) -> VarSet:
        return OCP_CONTROLS

    @property
    def params(self) -> VarSet:
        return self.model.params

    @property
    def sizing(self) -> bool:
        """Is the bladder capacity a decision variable (the sizing objective)?"""
        return self.objective == "sizing"

    # -- problem parameters ----------------------------------------------------------------
    def values(self, depth: float = 250.0, top_depth: float = 3.0,
               target_speed: float | None = None, energy_budget: float = 2e4,
               time_budget: float = NO_TIME_BUDGET) -> np.ndarray:
        """The problem-parameter vector of :data:`PROBLEM_PARAMS` (SI).

        Parameters
        ----------
        depth, top_depth : float
            Bottom and top of the depth band [m].
        target_speed : float, optional
            Required mean (energy) or straight-leg (sizing) horizontal speed [m/s]
            (default: the vehicle's design speed).
        energy_budget : float
            Pump energy per cycle of the range objective [J].
        time_budget : float
            Longest cycle time [s].
        """
        model = self.model
        if target_speed is None:
            target_speed = model.design_speed
        rating = model.values["depth_rating"]
        if not 1.5 <= top_depth <= rating - 10.0:
            raise InputError(f"top_depth {top_depth:g}: must be between 1.5 m (below the surface "
                             f"layer) and {rating - 10:g} m (10 m above the vehicle's rating "
                             f"{rating:g} m)", field="top_depth")
        if not top_depth + 10.0 <= depth <= rating:
            raise InputError(f"depth {depth:g}: must be between {top_depth + 10:g} m and the "
                             f"vehicle's rating {rating:g} m", field="depth")
        if not target_speed > 0:
            raise InputError(f"target_speed_kn {mps_to_kn(target_speed):g}: must be > 0",
                             field="target_speed_kn")
        if not energy_budget > 0:
            raise InputError(f"energy_budget_j {energy_budget:g}: must be > 0",
                             field="energy_budget_j")
        return PROBLEM_PARAMS.pack({"depth": depth, "top_depth": top_depth,
                                    "target_speed": target_speed,
                                    "energy_budget": energy_budget,
                                    "time_budget": time_budget})

    # -- symbolic pieces -------------------------------------------------------------------
    def rhs(self, x: SimpleNamespace, u: SimpleNamespace, p: SimpleNamespace):
        """State rates of the OCP model (dict by state name), SI.

        Rigid body from :meth:`GliderDynamics.rigid_rhs`; rp1' = rp1_rate,
        dV' = q_pump - q_valve, E' = rho g z q_pump / eta (the pump's electrical power).
        """
        a = SimpleNamespace(rp1=x.rp1, dV=x.dV, rudder=0.0)
        rates, _ = self.dynamics.rigid_rhs(x, a, p)
        rates["rp1"] = u.rp1_rate
        rates["dV"] = u.q_pump - u.q_valve
        rates["energy"] = p.rho * p.g * ca.fmax(x.z, 0.0) * u.q_pump / p.pump_efficiency
        return rates

    @cached_property
    def f(self) -> ca.Function:
        """f(x, u, p) -> x_dot, SI."""
        xs, x = self.states.sym("x")
        us, u = self.controls.sym("u")
        ps, p = self.params.sym("p")
        return ca.Function("f_cycle", [xs, us, ps], [self.states.stack(self.rhs(x, u, p))],
                           ["x", "u", "p"], ["xdot"])

    @cached_property
    def f_tau(self) -> ca.Function:
        """Time-scaled rates dt * f(x, u, p) on tau in [0, 1], p_ext = [p; dt]."""
        xs = ca.SX.sym("x", len(self.states))
        us = ca.SX.sym("u", len(self.controls))
        pe = ca.SX.sym("pe", len(self.params) + 1)
        return ca.Function("f_tau", [xs, us, pe], [pe[-1] * self.f(xs, us, pe[:-1])],
                           ["x", "u", "p"], ["xdot"])

    def capacity(self, P, k0=None):
        """[bladder capacity C, pump-flow cap] of the path rows: the vehicle's, or in sizing
        the free capacity 1e-3 k0 (k0 its scaled variable) with the vehicle's pump, whose
        flow the schedule uses at most is reported as the pump flow it needs.

        ``P`` the vehicle's parameter column (symbolic), C [m^3], the cap [m^3/s].
        """
        pn = self.params
        c = P[pn.index("ballast_capacity")] if k0 is None else 1e-3 * k0
        return ca.vertcat(c, P[pn.index("pump_flow")])

    # -- constraints -----------------------------------------------------------------------
    def box(self, p, capacity, pump_cap, prob) -> dict[str, tuple]:
        """Limits that bound one state or control each: name -> (lower, upper), SI.

        Pitch |theta| <= pitch limit, the moving-mass travel, the bladder volume between the
        ``capacity`` limits, the depth band, the moving-mass speed, the pump flow up to
        ``pump_cap`` and the valve flow. The NLP imposes them as bounds of its variables at
        the nodes (no constraint rows; in sizing the bladder volume stays a row, its capacity
        being a variable); :meth:`path` states them all as normalised constraints.
        """
        lo_v, hi_v = capacity
        return {"theta": (-p.pitch_limit, p.pitch_limit),
                "rp1": (p.moving_mass_travel_min, p.moving_mass_travel_max),
                "dV": (lo_v, hi_v),
                "z": (prob.top_depth, prob.depth),
                "rp1_rate": (-p.moving_mass_speed, p.moving_mass_speed),
                "q_pump": (0.0, pump_cap),
                "q_valve": (0.0, p.valve_flow)}

    def nonlinear_path(self, x, u, p):
        """Path constraints that couple variables (all >= 0): the angle of attack within
        +-aoa_limit (|w| <= tan(aoa) u) and the pump's power rho g z Q <= P_max."""
        ta = ca.tan(p.aoa_limit)
        dp = p.rho * p.g * ca.fmax(x.z, 0.0)
        return [(ta * x.u - x.w) / (ta * 0.5), (ta * x.u + x.w) / (ta * 0.5),
                1 - dp * u.q_pump / p.pump_max_power]

    def path(self, x, u, p, capacity, pump_cap, prob):
        """Every path constraint (all >= 0), normalised, in the order of :data:`PATH_LIMITS`.

        The box limits of :meth:`box` as (upper - v) / s and (v - lower) / s beside
        :meth:`nonlinear_path`; the verification checks the re-simulation against these.
        """
        box = self.box(p, capacity, pump_cap, prob)
        val = {**vars(x), **vars(u)}
        scale = {"travel": p.moving_mass_travel_max - p.moving_mass_travel_min,
                 "pump_cap": pump_cap}

        def both(name):
            s = BOX_SCALE[name]
            if isinstance(s, str):
                s = scale[s] if s in scale else getattr(p, s)
            lo, hi = box[name]
            return [(hi - val[name]) / s, (val[name] - lo) / s]

        aoa_lo, aoa_hi, power = self.nonlinear_path(x, u, p)
        th, travel, vol, speed = (both(n) for n in ("theta", "rp1", "dV", "rp1_rate"))
        return [*th, aoa_lo, aoa_hi, *travel, *vol, *speed,
                both("q_pump")[0], power, both("q_valve")[0], *both("z")[::-1]]

    def path_rows(self) -> list[int]:
        """Indices into :data:`PATH_LIMITS` of the path constraints an NLP states as rows.

        The box limits are bounds of the node variables; the rows left are the coupled
        limits, and in sizing the bladder volume, whose capacity is a variable.
        """
        return [i for i, n in enumerate(PATH_LIMITS) if n in ("aoa_limit", "pump_power")
                or (self.sizing and n == "ballast_capacity")]

    def boundary(self, X, Q, n1: int) -> list:
        """Boundary conditions (each = 0, scaled) on the node states ``X`` (SI, one column
        a node, N + 1 columns) for the problem parameters ``Q`` (:data:`PROBLEM_PARAMS`).

        The dive starts at the top of the depth band, reaches its bottom at node ``n1`` and
        the climb ends at the top again; the position and the energy start at zero; every
        state but position and energy is periodic. Not the heading: with the rudder at zero
        and the sway, roll and yaw rates periodic, psi(T) = psi(0) follows, and stating it
        again makes the equality Jacobian rank deficient (IPOPT then fails); in 6-DOF the
        lateral position and the heading start at zero.
        """
        st, qn, sx = self.states, PROBLEM_PARAMS, self.states.scale
        N = X.shape[1] - 1
        top, bottom = Q[qn.index("top_depth")], Q[qn.index("depth")]
        bnd = [(X[st.index("z"), 0] - top) / 100, (X[st.index("z"), n1] - bottom) / 100,
               (X[st.index("z"), N] - top) / 100, X[st.index("x"), 0] / 100,
               X[st.index("energy"), 0] / 1e4]
        periodic = [n for n in st.names if n not in ("x", "z", "energy", "y", "psi")]
        if self.dof == "6dof":
            bnd += [X[st.index("y"), 0] / 100, X[st.index("psi"), 0]]
        for n in periodic:
            i = st.index(n)
            bnd.append((X[i, N] - X[i, 0]) / sx[i])
        return bnd

    # -- objectives ------------------------------------------------------------------------
    def cost(self, X, Us, T, K=None):
        """The objective to minimise, of the node states ``X`` (SI), the scaled controls
        ``Us``, the phase durations ``T`` = (T1, T2) [s] and, in sizing, the scaled
        capacity variables ``K`` = (k0, k1).

        ``speed``: -x(T)/T; ``energy``: E(T)/x(T) [J/m]; ``range``: -x(T)/1000; ``sizing``:
        k0 + 1e-2 k1^2 + 1e-2 T/1000 (k1 is fixed at zero by its bounds; the small time term
        picks the quickest of the cycles that need the least capacity). A light
        regularisation is added: smooth controls, no simultaneous pump and valve.
        """
        st = self.states
        N = X.shape[1] - 1
        dist = X[st.index("x"), N]
        energy = X[st.index("energy"), N]
        Ttot = T[0] + T[1]
        if self.objective == "speed":
            J = -dist / Ttot
        elif self.objective == "energy":
            J = energy / dist  # J/m
        elif self.objective == "range":
            J = -dist / 1000.0
        else:  # sizing
            J = K[0] + 1e-2 * K[1] ** 2 + 1e-2 * Ttot / 1000.0
        dU = Us[:, 1:] - Us[:, :-1]
        return J + 1e-6 * ca.sumsqr(dU) + 1e-6 * ca.sum2(Us[OCP_CONTROLS.index("q_valve"), :]
                                                         * Us[OCP_CONTROLS.index("q_pump"), :])

    def constraints(self, X, T, dt, Q) -> tuple[list, list[float], list[float]]:
        """The objective's own constraints and the time budget: (rows, lower, upper).

        ``X`` the node states (SI), ``T`` = (T1, T2) [s], ``dt`` the interval lengths [s]
        (a row), ``Q`` the problem parameters. ``energy``: x(T)/T >= target; ``range``:
        E(T) <= energy budget; ``sizing``: the mean horizontal speed over the straight legs
        (the middle half of the depth band, weighted smoothly by 5 m sigmoids so that the
        turns may take what depth they need at both ends) at least the target. Every
        objective: T <= time budget.
        """
        st, qn = self.states, PROBLEM_PARAMS
        N = X.shape[1] - 1
        dist = X[st.index("x"), N]
        energy = X[st.index("energy"), N]
        Ttot = T[0] + T[1]
        rows, lo, hi = [], [], []
        tgt = Q[qn.index("target_speed")]
        if self.objective == "energy":
            rows.append(dist / Ttot - tgt)
            lo.append(0.0)
            hi.append(np.inf)
        elif self.objective == "range":
            rows.append((Q[qn.index("energy_budget")] - energy) / 1e4)
            lo.append(0.0)
            hi.append(np.inf)
        elif self.objective == "sizing":
            top, bottom = Q[qn.index("top_depth")], Q[qn.index("depth")]
            z = X[st.index("z"), :]
            za = top + 0.25 * (bottom - top)
            zb = top + 0.75 * (bottom - top)
            inside = 1 / (1 + ca.exp(-(z - za) / 5.0)) / (1 + ca.exp(-(zb - z) / 5.0))
            th, uu, ww = (X[st.index(n), :N] for n in ("theta", "u", "w"))
            uh = uu * ca.cos(th) + ww * ca.sin(th)
            wgt = inside[:N] * dt
            # the mean horizontal speed over the straight legs (one well-posed constraint;
            # a node-wise bound is degenerate at the optimum) at least the target, stated as
            # sum (u_h - target) w >= 0 (per 1000 s): a sum of node terms, so that its Hessian
            # stays sparse (the quotient sum(u_h w) / sum(w) couples every node with every
            # other: a dense block of ~800^2 that cost 25 s to build and slowed MUMPS 5x)
            rows.append(ca.sum2((uh - tgt) * wgt) / (tgt * 1000.0))
            lo.append(0.0)
            hi.append(np.inf)
        rows.append((Q[qn.index("time_budget")] - Ttot) / 1000.0)
        lo.append(0.0)
        hi.append(np.inf)
        return rows, lo, hi
