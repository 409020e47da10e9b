"""Generated C99 code for a vehicle: dynamics, integrator and simulator, steady glide, cycle OCP.

``glider-ocp export-c --out DIR`` turns the package's own CasADi Functions (never re-written
physics) into self-contained C99 that needs nothing beyond ``libm`` (the opt-in cycle OCP
also IPOPT):

========================  ===================================================================
target ``dynamics``       ``glider_dynamics_6dof``, ``glider_dynamics_3dof``: x_dot = f(x, u, p)
                          of :class:`~glider_ocp.dynamics.GliderDynamics`
target ``simulator``      ``glider_rk4_step`` (6-DOF RK4 over 0.1 s with the substeps
                          :func:`~glider_ocp.simulation.rk4_substeps` chooses),
                          ``glider_closed_loop_step`` (one 0.1 s step of the 3-DOF closed loop of
                          :func:`~glider_ocp.simulation.closed_loop_step`) and ``glider_simulate``
                          (that step over 1900 s, sampled every second)
target ``steady``         ``glider_steady_angle`` (glide angle and ballast -> pitch, moving-mass
                          position, speed, angle of attack) and ``glider_steady_speed`` (glide
                          angle and horizontal speed -> pitch, moving-mass position, ballast):
                          CasADi's ``fast_newton`` root-finder (code-generatable) on
                          :func:`~glider_ocp.steady.steady_residual`, started from the
                          quadratic-equivalent guess the package's own Newton solve uses
target ``ocp``            ``glider_cycle_ocp``: the speed-optimal cycle of
                          :func:`~glider_ocp.ocp.make_optimizer` (Legendre collocation, 100
                          intervals by default) by IPOPT; opt-in, see below
========================  ===================================================================

Every entry point takes the vehicle's parameter vector ``p`` (the names and SI units of
:attr:`GliderModel.params <glider_ocp.model.GliderModel>`), so one build serves parameter
changes; the vehicle's values are written to ``glider_params.h`` as
``glider_params_default[]`` with an index macro per parameter.

Calling convention (CasADi's): ``int NAME(const double** arg, double** res, long long* iw,
double* w, int mem)``; the sizes of ``arg``, ``res``, ``iw`` and ``w`` come from
``NAME_work`` (the generated ``README.md`` lists them, read from the same Functions), and
``NAME_incref / NAME_checkout / NAME_release / NAME_decref`` manage the memory of the
solvers. ``casadi_int`` is ``long long``.

``glider_simulate`` is the one entry point not written by CasADi: a plain C loop (appended to
``glider_simulator.c`` by :func:`simulate_driver`) that calls the generated
``glider_closed_loop_step`` 19000 times and stores the state every 10 steps. It has the same
calling convention and memory API, its work sizes are the step's (read from the generated
``glider_closed_loop_step_work``) plus two state buffers, and the verification compares it
with the in-process CasADi ``mapaccum`` of the same step. It replaced a generated nested
``mapaccum``, which copied the parameters into 1900-column work arrays and called the step
through two levels of wrappers: the loop is about 15 % faster (4.6 ms against 5.5 ms best of
15 at ``-O2`` on the development machine) and gives the same numbers bit for bit.

Solvers of the cycle OCP (``--ocp-solver``) and the libraries they need:

* ``ipopt`` (the default, and the one that converges): the generated code calls IPOPT's C
  interface (``#include <coin-or/IpStdCInterface.h>``, ``-lipopt``). The casadi wheel ships
  both (``casadi/include/coin-or``, ``casadi/libipopt.so``, with MUMPS and OpenBLAS beside
  it), and the generated ``Makefile``/``CMakeLists.txt`` point at that folder by default
  (``make IPOPT_CFLAGS=... IPOPT_LIBS=...``, ``cmake -DSOLVER_INCLUDE_DIR=...
  -DSOLVER_LIBRARY_DIR=...``, and the same environment variables for ``--verify``, to use
  another IPOPT, e.g. Debian's ``coinor-libipopt-dev``: ``IPOPT_CFLAGS=-I/usr/include
  IPOPT_LIBS=-lipopt``). The options are those of the cold solve in Python
  (:data:`~glider_ocp.ocp.IPOPT_OPTIONS` with :data:`~glider_ocp.ocp.COLD_OPTIONS`, the full
  iteration limit as there is no monotone fall-back in C) and the derivatives are the
  optimizer's own stage-assembled functions, so C and Python take the same iterations (21 at
  the default 100 intervals, collocation degree 2; the verification finds the solutions
  equal bit for bit). The stages are loops over mapped functions, so the C hardly grows with
  the grid: 0.86 MB and 15 s to compile at 100 intervals. IPOPT's own linear algebra
  (MUMPS), not the function evaluations, takes most of a solve, so the C solve is about as
  fast as the Python one (0.36 s against 0.42 s at 100 intervals). The
  entry point returns 0 when IPOPT converged, 1 when it failed, 2 at the iteration limit.
  ``w0`` may be the last plan: re-planning from it is the on-vehicle use.
* ``sqpmethod`` (``qrqp`` QP solver; plain C, ``-lm``): generated and compiled but **not
  evaluated** by ``--verify``, because it does not converge on the cycle NLP. At 10 intervals
  from the steady-glide guess or even from the IPOPT optimum of a neighbouring problem
  (depth 250 -> 240 m): with the exact Hessian the QPs are indefinite and ``qrqp`` fails on
  them (its initial active set from the multipliers is rank-deficient by 177 and it drops one
  constraint per QR factorisation, 17 s for one SQP iteration); with
  ``convexify_strategy="regularize"`` the steps shrink to 2e-4 and 300 SQP iterations (23 s)
  end 3.5 % from the optimum; ``eigen-clip`` raises inside CasADi; ``ipqp`` as the QP solver
  fails at once (singular LDL, "Non_Regular_Sensitivities"), also with ``regularize``.
* ``fatrop``: CasADi can generate a fatrop call (``-lfatrop -lblasfeo``, both in the wheel,
  with ``casadi/include/fatrop``; checked on a small stage-wise OCP), but fatrop's structure
  detection rejects the cycle NLP: its phase durations are decision variables shared by all
  stages, its periodic boundary conditions couple the first and the last state, its
  control-smoothing term couples neighbouring controls and the variables are ordered by kind,
  not by stage. ``--ocp-solver fatrop`` says so (exit 2); it needs a stage-wise
  transcription in :mod:`glider_ocp.ocp`.

``--verify`` compiles the sources with the system C compiler (``$CC``, else ``cc``, ``gcc``,
``clang``) with ``-std=c99 -O2 -Wall -Wextra -Werror`` (``--cflags`` adds flags, e.g. ``-O3
-march=native``; the exported Makefile keeps the portable default), loads the library with
ctypes, compares every entry point with the in-process CasADi Function on random valid
inputs (relative error <= 1e-12 for plain functions, <= 1e-6 for solvers; the cycle OCP also
with :meth:`CycleOptimizer.solve <glider_ocp.ocp.CycleOptimizer.solve>`), builds and runs
the example program and times each entry point in C (``glider_example --bench N``: the fastest
of many chunks of about 0.5 ms of calls, so that a busy shared machine does not inflate the
figure; the in-process CasADi figures are timed alike).

Besides the appended ``glider_simulate`` loop, the generated code is changed in one way
only: a ``(void)name;`` line for each parameter of each generated function, because CasADi's
uniform calling convention (and IPOPT's callback signatures) leave some unused and
``-Wextra -Werror`` refuses them.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import hashlib
import json
import math
import os
import re
import shlex
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np

from .dynamics import GliderDynamics
from .errors import InfeasibleError, InputError
from .integrators import rk4_step
from .model import GliderModel
from .simulation import (
    CONTROLLER_PARAMS,
    CONTROLLER_STATES,
    ControllerConfig,
    _float_depth,
    closed_loop_step,
    controller_parameters,
    rk4_substeps,
)
from .steady import SteadyGlide, steady_residual
from .vehicle import load_vehicle

TARGETS = ("dynamics", "simulator", "steady", "ocp")
DEFAULT_TARGETS = ("dynamics", "simulator", "steady")
OCP_SOLVERS = ("ipopt", "sqpmethod", "fatrop")
DEFAULT_OCP_SOLVER = "ipopt"
#: Collocation intervals of the generated cycle OCP: the optimize command's default. The
#: stages are loops in the C (mapped functions), so the code hardly grows with the grid:
#: 0.86 MB and 15 s to compile at 100 intervals (degree 2), 21 IPOPT iterations.
DEFAULT_OCP_INTERVALS = 100
#: Compiler flags of the verification build (and the Makefile's default CFLAGS).
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror")
#: Tolerances of the verification: plain functions, solvers (relative, infinity norm).
TOL_PLAIN, TOL_SOLVER = 1e-12, 1e-6
#: Simulator settings: step [s], total time [s], sample interval [s].
SIM_DT, SIM_T, SIM_SAMPLE = 0.1, 1900.0, 1.0
#: Source files whose content enters the model hash (a change regenerates the code).
_HASHED_MODULES = ("model.py", "hydro.py", "dynamics.py", "actuators.py", "steady.py",
                   "simulation.py", "integrators.py", "ocp.py", "variables.py", "codegen.py")
LIBNAME = "libglider.so"
#: Why the verification compiles and loads the sqpmethod cycle OCP but does not evaluate it.
OCP_NOT_EVALUATED = (
    "compiled and loaded (work sizes checked) but not evaluated: sqpmethod+qrqp does not "
    "converge on the cycle NLP (indefinite QPs that qrqp fails on; regularised, 300 "
    "iterations end 3.5 % from the optimum); use --ocp-solver ipopt")
#: Why fatrop cannot take the cycle NLP (see the module doc).
FATROP_UNSUPPORTED = (
    "--ocp-solver fatrop: fatrop's structure detection rejects the cycle NLP (phase "
    "durations shared by all stages, periodic boundary conditions, control smoothing across "
    "stages, variables ordered by kind); use --ocp-solver ipopt")
#: Timing (``glider_example --bench N`` and the in-process figures): calls are timed in
#: chunks of about BENCH_CHUNK_S seconds (one call when a call is longer) for BENCH_TOTAL_S
#: seconds (at least BENCH_MIN_CHUNKS chunks, at most N calls); the figure is the fastest
#: chunk's time per call. Short chunks fit between the scheduler's time slices, so a
#: machine shared with other work does not inflate the figure.
BENCH_CHUNK_S, BENCH_TOTAL_S, BENCH_MIN_CHUNKS = 5e-4, 0.25, 3
EXAMPLE = "glider_example"


# -- entry points ----------------------------------------------------------------------------
@dataclass
class Port:
    """One input or output of an entry point: name, shape, units (per element) and meaning."""

    name: str
    shape: tuple[int, int]
    units: list[str]
    description: str
    elements: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, object]:
        d: dict[str, object] = {"name": self.name, "shape": list(self.shape),
                                "description": self.description}
        if len(set(self.units)) == 1:
            d["unit"] = self.units[0]
        else:
            d["units"] = self.units
        if self.elements:
            d["elements"] = self.elements
        return d


@dataclass
class EntryPoint:
    """A CasADi Function to generate with its documented interface.

    ``kind`` is ``"plain"`` (compared to 1e-12) or ``"solver"`` (1e-6); ``design`` holds the
    design-point inputs; ``sample`` draws random valid inputs (numpy Generator -> list).
    ``function`` is what the C computes: the generated code itself, or for a ``driver`` entry
    point the in-process reference it is compared with.
    """

    target: str
    function: ca.Function
    description: str
    inputs: list[Port]
    outputs: list[Port]
    kind: str
    design: list[np.ndarray]
    sample: object = None
    c_work: dict[str, int] | None = None
    #: Set for an entry point written as a C loop over a generated step (not by CasADi):
    #: ``{"step": name, "steps": n, "every": k}`` (see :func:`simulate_driver`).
    driver: dict | None = None
    #: The package's own solver of the same problem (the cycle OCP: its CycleOptimizer).
    reference: object = None

    def work(self) -> dict[str, int]:
        """Work-array sizes read from the generated ``NAME_work`` function (after export)."""
        if self.c_work is None:
            raise RuntimeError(f"{self.name}: work sizes are known once the C is generated")
        return dict(self.c_work)

    @property
    def name(self) -> str:
        return self.function.name()

    def as_dict(self) -> dict[str, object]:
        return {"name": self.name, "target": self.target, "description": self.description,
                "kind": self.kind, "inputs": [p.as_dict() for p in self.inputs],
                "outputs": [p.as_dict() for p in self.outputs], "work": self.work()}


def _port(name, varset_or_unit, description, n=None, cols=1) -> Port:
    if isinstance(varset_or_unit, str):
        n = 1 if n is None else n
        return Port(name, (n, cols), [varset_or_unit] * n, description)
    vs = varset_or_unit
    return Port(name, (len(vs), cols), [v.unit for v in vs], description, list(vs.names))


def _rename(f: ca.Function, name: str, in_names=None, out_names=None) -> ca.Function:
    """The same Function under another name (SX stays SX), dense inputs."""
    kind = ca.SX if f.is_a("SXFunction") else ca.MX
    xs = [kind.sym(f.name_in(i), f.sparsity_in(i).size1(), f.sparsity_in(i).size2())
          for i in range(f.n_in())]
    return ca.Function(name, xs, f.call(xs), in_names or f.name_in(), out_names or f.name_out())


class VehicleExport:
    """The entry points of one model, built on demand per target.

    Parameters
    ----------
    model : GliderModel
    ocp_intervals : int
        Intervals of the cycle OCP's collocation (even, >= 10).
    ocp_solver : {"ipopt", "sqpmethod", "fatrop"}
    """

    def __init__(self, model: GliderModel, ocp_intervals: int = DEFAULT_OCP_INTERVALS,
                 ocp_solver: str = DEFAULT_OCP_SOLVER):
        if ocp_solver not in OCP_SOLVERS:
            raise InputError(f"--ocp-solver {ocp_solver}: must be one of {', '.join(OCP_SOLVERS)}")
        if ocp_intervals < 10 or ocp_intervals % 2:
            raise InputError(f"--ocp-intervals {ocp_intervals}: must be an even number >= 10")
        self.model = model
        self.ocp_intervals = int(ocp_intervals)
        self.ocp_solver = ocp_solver
        self.np = len(model.params)
        self.d6 = GliderDynamics(model, "6dof")
        self.d3 = GliderDynamics(model, "3dof")
        self.info: dict[str, object] = {}

    @property
    def options(self) -> dict[str, object]:
        return {"sim_dt_s": SIM_DT, "sim_time_s": SIM_T, "sim_sample_s": SIM_SAMPLE,
                "rk4_dt_s": SIM_DT, "rk4_substeps": rk4_substeps("6dof", SIM_DT),
                "ocp_intervals": self.ocp_intervals, "ocp_solver": self.ocp_solver,
                "casadi_int": "long long int", "casadi_real": "double"}

    # -- design point ------------------------------------------------------------------------
    @cached_property
    def glide(self):
        """The design steady glide: least ballast for the design speed (else best angle)."""
        sg = SteadyGlide(self.model)
        g = sg.min_ballast(self.model.design_speed, diagnose=False)
        if not g.ok:
            g = sg.best_angle(0.25 * self.model.vehicle.ballast_capacity_kg)
        if not g.ok:
            raise InfeasibleError(f"no steady glide to take as the design point: {g.message}")
        return g

    def _p_sample(self, rng: np.random.Generator) -> np.ndarray:
        """Vehicle parameters perturbed by 0.5 % (still a valid vehicle)."""
        return self.model.p0 * (1 + 0.005 * rng.uniform(-1, 1, self.np))

    def _state_sample(self, dyn: GliderDynamics, rng) -> tuple[np.ndarray, np.ndarray]:
        x, u = dyn.from_steady(self.glide, depth=100.0)
        sc = dyn.states.scale
        x = x + 0.05 * sc * rng.uniform(-1, 1, x.size)
        u = u + 0.2 * dyn.controls.scale * rng.uniform(-1, 1, u.size)
        return x, u

    # -- targets -----------------------------------------------------------------------------
    def entry_points(self, targets) -> list[EntryPoint]:
        out: list[EntryPoint] = []
        for t in targets:
            out += getattr(self, f"_ep_{t}")()
        return out

    def _ep_dynamics(self) -> list[EntryPoint]:
        eps = []
        for dyn in (self.d6, self.d3):
            x0, u0 = dyn.from_steady(self.glide, depth=100.0)
            f = _rename(dyn.f, f"glider_dynamics_{dyn.dof}")

            def sample(rng, dyn=dyn):
                x, u = self._state_sample(dyn, rng)
                return [x, u, self._p_sample(rng)]

            eps.append(EntryPoint(
                "dynamics", f, f"{dyn.dof.upper()} right-hand side x_dot = f(x, u, p), SI",
                [_port("x", dyn.states, "state"), _port("u", dyn.controls, "actuator commands"),
                 _port("p", self.model.params, "vehicle parameters")],
                [Port("xdot", (len(dyn.states), 1), [f"{v.unit}/s" for v in dyn.states],
                      "state rates", list(dyn.states.names))],
                "plain", [x0, u0, self.model.p0], sample))
        return eps

    @cached_property
    def controller_design(self) -> tuple[np.ndarray, np.ndarray]:
        """(z0, c): the 3-DOF closed loop's start and controller vector of ``simulate``'s
        sea-trial scenario (250 m, 40 deg, one cycle, default gains)."""
        gm, pv = self.model, self.model.p0
        pn = gm.numeric(pv)
        ctrl = ControllerConfig()
        depth, theta_t = 250.0, math.radians(40.0)
        c, _, (_, dv_climb) = controller_parameters(gm, pv, depth, theta_t, ctrl, 1)
        x0 = self.d3.state_vector(z=_float_depth(pn, dv_climb), dV=dv_climb, rp1=0.0)
        return np.concatenate([x0, np.zeros(len(CONTROLLER_STATES))]), c

    def _ep_simulator(self) -> list[EntryPoint]:
        nsub = rk4_substeps("6dof", SIM_DT)
        step = _rename(rk4_step(self.d6.f, SIM_DT, nsub), "glider_rk4_step")
        x0, u0 = self.d6.from_steady(self.glide, depth=100.0)

        def sample_step(rng):
            x, u = self._state_sample(self.d6, rng)
            return [x, u, self._p_sample(rng)]

        cl = _rename(closed_loop_step(self.d3, SIM_DT), "glider_closed_loop_step")
        every = round(SIM_SAMPLE / SIM_DT)
        n_out = round(SIM_T / SIM_SAMPLE)
        nz = cl.size1_in(0)
        # the in-process reference of the C loop (simulate_driver): the same step, mapaccum
        zm, pm, cm = ca.MX.sym("z", nz), ca.MX.sym("p", self.np), ca.MX.sym("c", cl.size1_in(2))
        inner = cl.mapaccum("glider_sim_sample", every)
        Zi = inner(zm, ca.repmat(pm, 1, every), ca.repmat(cm, 1, every))
        sample_f = ca.Function("glider_sim_sample_last", [zm, pm, cm], [Zi[:, -1]])
        outer = sample_f.mapaccum("glider_sim_acc", n_out)
        sim = ca.Function("glider_simulate", [zm, pm, cm],
                          [outer(zm, ca.repmat(pm, 1, n_out), ca.repmat(cm, 1, n_out))],
                          ["z0", "p", "c"], ["Z"])
        z0, c0 = self.controller_design
        zvars = [*self.d3.states, *CONTROLLER_STATES]
        zunits = [v.unit for v in zvars]

        def sample_sim(rng):
            c = c0.copy()
            c[CONTROLLER_PARAMS.index("target_depth")] = rng.uniform(100.0, 250.0)
            return [z0, self.model.p0 * (1 + 1e-3 * rng.uniform(-1, 1, self.np)), c]

        zscale = np.concatenate([self.d3.states.scale, np.ones(len(CONTROLLER_STATES))])

        def sample_cl(rng):
            z = z0 + 0.05 * zscale * rng.uniform(-1, 1, nz)
            z[self.d3.states.index("z")] = rng.uniform(5.0, 250.0)
            z[len(self.d3.states)] = rng.choice([0.0, 1.0])  # phase: dive or climb
            c = c0.copy()
            c[CONTROLLER_PARAMS.index("target_depth")] = rng.uniform(100.0, 250.0)
            return [z, self._p_sample(rng), c]

        zport = Port("z", (nz, 1), zunits, "vehicle state then controller state",
                     [v.name for v in zvars])
        return [
            EntryPoint("simulator", step,
                       f"6-DOF RK4 step over {SIM_DT:g} s ({nsub} substeps), controls held",
                       [_port("x", self.d6.states, "state at t"),
                        _port("u", self.d6.controls, "actuator commands, held"),
                        _port("p", self.model.params, "vehicle parameters")],
                       [_port("xf", self.d6.states, f"state at t + {SIM_DT:g} s")],
                       "plain", [x0, u0, self.model.p0], sample_step),
            EntryPoint("simulator", cl,
                       f"one {SIM_DT:g} s step of the 3-DOF closed loop (on-board controller "
                       "commands from z, held over an RK4 step, then the controller update)",
                       [zport, _port("p", self.model.params, "vehicle parameters"),
                        _port("c", CONTROLLER_PARAMS, "controller gains and targets")],
                       [Port("zf", (nz, 1), zunits, f"z at t + {SIM_DT:g} s",
                             [v.name for v in zvars])],
                       "plain", [z0, self.model.p0, c0], sample_cl),
            EntryPoint("simulator", sim,
                       f"3-DOF closed loop (on-board controller) over {SIM_T:g} s at "
                       f"{SIM_DT:g} s, sampled every {SIM_SAMPLE:g} s (a C loop over "
                       "glider_closed_loop_step)",
                       [Port("z0", (nz, 1), zunits, "vehicle state then controller state",
                             [v.name for v in zvars]),
                        _port("p", self.model.params, "vehicle parameters"),
                        _port("c", CONTROLLER_PARAMS, "controller gains and targets")],
                       [Port("Z", (nz, n_out), zunits,
                             f"z at t = {SIM_SAMPLE:g}, {2 * SIM_SAMPLE:g}, ..., {SIM_T:g} s",
                             [v.name for v in zvars])],
                       "plain", [z0, self.model.p0, c0], sample_sim,
                       driver={"step": cl.name(), "steps": n_out * every, "every": every}),
        ]

    def _steady_function(self, mode: str) -> ca.Function:
        """fast_newton on the steady residual; mode ``"angle"`` (given xi, m0) or ``"speed"``
        (given xi and the horizontal speed u)."""
        model = self.model
        z = ca.SX.sym("z", 4)
        xi, given = ca.SX.sym("xi"), ca.SX.sym("given")
        ps = ca.SX.sym("p", self.np)
        p = model.params.split(ps)
        if mode == "angle":
            x = SimpleNamespace(V=z[0], alpha=z[1] * 0.05, xi=xi, theta=z[2], m0=given,
                                rp1=z[3] * 0.05)
        else:
            x = SimpleNamespace(V=given / ca.cos(xi), alpha=z[0] * 0.05, xi=xi, theta=z[1],
                                m0=z[2], rp1=z[3] * 0.05)
        pp = ca.vertcat(xi, given, ps)
        res = steady_residual(model, x, p)
        g = ca.Function(f"glider_steady_{mode}_residual", [z, pp], [res])
        rf = ca.rootfinder(f"glider_steady_{mode}_newton", "fast_newton", g,
                           {"abstol": 1e-13, "max_iter": 50})
        # the guess of SteadyGlide.guess, with the quadratic equivalents at p
        K = model.quadratic_function(model.design_speed, ps)
        kd0, kd, kl0, kl = K[0], K[1], K[2], K[3]
        t = ca.tan(xi)
        t = ca.if_else(ca.fabs(t) > 1e-3, t, ca.sign(xi + 1e-300) * 1e-3)
        alpha = ca.fmin(ca.fmax(-(kd0 + kl0 * t) / (kl * t), -0.3), 0.3)
        cd = kd0 + kd * alpha**2
        if mode == "angle":
            V = ca.sqrt(ca.fmax(ca.fabs(given) * p.g * ca.fabs(ca.sin(xi)), 1e-6) / cd)
            z0 = ca.vertcat(V, alpha / 0.05, xi + alpha, 0.0)
        else:
            V = given / ca.cos(xi)
            lift, drag = (kl0 + kl * alpha) * V**2, cd * V**2
            m0 = (lift * ca.cos(xi) - drag * ca.sin(xi)) / p.g
            z0 = ca.vertcat(alpha / 0.05, xi + alpha, m0, 0.0)
        guess = ca.Function("guess", [pp], [z0])
        ppm = ca.MX.sym("pp", pp.shape[0])
        sol = rf(guess(ppm), ppm)
        r = ca.norm_inf(g(sol, ppm))
        xim, gm, pm = ca.MX.sym("xi"), ca.MX.sym("m0" if mode == "angle" else "u"), \
            ca.MX.sym("p", self.np)
        inner = ca.Function("inner", [ppm], [sol, r])
        s, rr = inner(ca.vertcat(xim, gm, pm))
        if mode == "angle":
            outs = [s[2], s[3] * 0.05, s[0], s[1] * 0.05, rr]
            names = ["theta", "rp1", "V", "alpha", "residual"]
            ins = ["xi", "m0", "p"]
        else:
            outs = [s[1], s[3] * 0.05, s[2], s[0] * 0.05, rr]
            names = ["theta", "rp1", "m0", "alpha", "residual"]
            ins = ["xi", "u", "p"]
        return ca.Function(f"glider_steady_{mode}", [xim, gm, pm], outs, ins, names)

    def _ep_steady(self) -> list[EntryPoint]:
        g = self.glide
        cap = self.model.vehicle.ballast_limits[1]
        xi_d, m0_d, u_d = g.x["xi"], g.x["m0"], g.horizontal_speed
        sg = SteadyGlide(self.model)

        def sample_angle(rng):
            while True:
                xi = -math.radians(rng.uniform(20.0, 45.0))
                m0 = rng.uniform(0.3, 0.9) * cap
                if sg.state(m0, glide_angle=xi).x:
                    return [np.array([xi]), np.array([m0]), self.model.p0]

        def sample_speed(rng):
            return [np.array([xi_d * rng.uniform(0.8, 1.2)]),
                    np.array([u_d * rng.uniform(0.7, 1.0)]), self.model.p0]

        common = [_port("p", self.model.params, "vehicle parameters")]
        out_common = [_port("theta", "rad", "pitch, nose up positive"),
                      _port("rp1", "m", "moving-mass position, forward positive")]
        tail = [_port("alpha", "rad", "angle of attack"),
                _port("residual", "-", "infinity norm of the scaled residual; converged when "
                      "< 1e-8")]
        return [
            EntryPoint("steady", self._steady_function("angle"),
                       "steady glide for a commanded glide angle and ballast (Newton)",
                       [_port("xi", "rad", "glide-path angle, positive up (dive < 0)"),
                        _port("m0", "kg", "net buoyancy mass, positive heavy"), *common],
                       [*out_common, _port("V", "m/s", "speed through the water"), *tail],
                       "solver", [np.array([xi_d]), np.array([m0_d]), self.model.p0],
                       sample_angle),
            EntryPoint("steady", self._steady_function("speed"),
                       "steady glide for a commanded glide angle and horizontal speed: the "
                       "ballast it needs (Newton)",
                       [_port("xi", "rad", "glide-path angle, positive up (dive < 0)"),
                        _port("u", "m/s", "horizontal speed"), *common],
                       [*out_common, _port("m0", "kg", "net buoyancy mass, positive heavy"),
                        *tail],
                       "solver", [np.array([xi_d]), np.array([u_d]), self.model.p0],
                       sample_speed),
        ]

    @cached_property
    def cycle_optimizer(self):
        """The package's speed-optimal cycle problem on the export's collocation grid."""
        from .ocp import make_optimizer

        return make_optimizer(self.model, "speed", "3dof", "collocation", self.ocp_intervals)

    def _ocp_solver(self, opt) -> ca.Function:
        """The nlpsol of ``--ocp-solver`` on the cycle NLP (see the module doc)."""
        if self.ocp_solver == "ipopt":
            # the package's IPOPT settings and the optimizer's own stage-assembled derivative
            # functions, as in Python; error_on_fail makes the generated entry point return
            # IPOPT's status (0 solved, 1 failed, 2 max_iter)
            return opt.nlpsol("glider_cycle_nlp", {**ocp_ipopt_options(), "calc_lam_p": False,
                                                   "error_on_fail": True})
        nd = opt.nlp_dict  # the expanded SX NLP: those solvers derive their own derivatives
        if self.ocp_solver == "sqpmethod":
            opts = {"qpsol": "qrqp", "max_iter": 150, "print_header": False,
                    "print_iteration": False, "print_status": False, "print_time": False,
                    "error_on_fail": False, "tol_pr": 1e-8, "tol_du": 1e-8,
                    "qpsol_options": {"print_iter": False, "print_header": False,
                                      "error_on_fail": False}}
        else:
            opts = {"structure_detection": "auto", "print_time": False, "error_on_fail": False,
                    "fatrop.print_level": 0, "expand": True,
                    "equality": [bool(lo == hi) for lo, hi in zip(opt.lbg, opt.ubg,
                                                                   strict=True)]}
        if self.ocp_solver != "fatrop":
            return ca.nlpsol("glider_cycle_nlp", self.ocp_solver, nd, opts)
        try:
            with _quiet_stderr():  # fatrop warns once per constraint row it cannot place
                return ca.nlpsol("glider_cycle_nlp", self.ocp_solver, nd, opts)
        except RuntimeError as exc:
            raise InputError(FATROP_UNSUPPORTED) from exc

    def _ep_ocp(self) -> list[EntryPoint]:
        from .ocp import PROBLEM_PARAMS as OCP_PARAMS

        opt = self.cycle_optimizer
        solver = self._ocp_solver(opt)
        F = opt.nlp_function
        nw, npq, ng = F.size1_in(0), F.size1_in(1), F.size1_out(1)
        x0s, ps = ca.MX.sym("x0", nw), ca.MX.sym("p", npq)
        npar = len(self.model.params)
        # the box limits (pitch, travel, bladder, depth band ...) follow the parameters
        lbx, ubx = opt.bounds_function(ps[:npar], ps[npar:])
        sol = solver(x0=x0s, p=ps, lbx=lbx, ubx=ubx, lbg=ca.DM(opt.lbg),
                     ubg=ca.DM(opt.ubg))
        f = ca.Function("glider_cycle_ocp", [x0s, ps], [sol["x"], sol["f"]],
                        ["w0", "pq"], ["w", "f"])
        q = opt.problem_values()
        pq = np.concatenate([self.model.p0, q])
        w0 = opt.initial_guess(self.model.p0, q)
        self.info["ocp_nlp"] = {"variables": nw, "constraints": ng,
                                "transcription": f"collocation, {self.ocp_intervals} "
                                                 f"intervals, degree {opt.method.degree}",
                                "objective": "speed (maximise x(T)/T)"}
        units = [v.unit for v in self.model.params] + [v.unit for v in OCP_PARAMS]

        def sample(rng):
            """Another depth band and slightly other vehicle parameters, the steady guess."""
            p = self.model.p0 * (1 + 1e-3 * rng.uniform(-1, 1, self.np))
            qs = opt.problem_values(depth=float(rng.uniform(200.0, 250.0)))
            return [opt.initial_guess(p, qs), np.concatenate([p, qs])]

        flag = ("; returns 0 when IPOPT converged, 1 when it failed, 2 at its iteration limit"
                if self.ocp_solver == "ipopt" else "")
        return [EntryPoint(
            "ocp", f, f"fastest dive-climb cycle by {self.ocp_solver} (bounds built in){flag}",
            [Port("w0", (nw, 1), ["-"] * nw, "scaled initial guess (CycleOptimizer layout): "
                  "the steady-glide guess, or the last plan"),
             Port("pq", (npq, 1), units, "vehicle parameters then problem parameters "
                  "(depth, top_depth, target_speed, energy_budget, time_budget)",
                  [*self.model.params.names, *OCP_PARAMS.names])],
            [Port("w", (nw, 1), ["-"] * nw, "scaled optimal decision variables"),
             Port("f", (1, 1), ["m/s"], "objective: minus the mean horizontal speed plus "
                  "regularisation")],
            "solver", [w0, pq], sample, reference=opt)]


@contextlib.contextmanager
def _quiet_stderr():
    """Send the process's C-level stderr (CasADi's warnings) to /dev/null for a while."""
    import sys

    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def ocp_ipopt_options() -> dict:
    """IPOPT options of the generated cycle OCP: those of :class:`~glider_ocp.ocp.
    CycleOptimizer` (its cold solver), so that C and Python iterate alike; the C has no
    monotone fall-back, so it keeps the full iteration limit instead."""
    from . import ocp

    opts = {**ocp.IPOPT_OPTIONS, **ocp.COLD_OPTIONS,
            "ipopt.max_iter": ocp.IPOPT_OPTIONS["ipopt.max_iter"]}
    return {k: v for k, v in opts.items() if k != "error_on_fail"}


# -- C source generation ---------------------------------------------------------------------
_DEF = re.compile(r"^(?=[A-Za-z])(?:static |CASADI_SYMBOL_EXPORT )?[\w\* ]+?\b\w+"
                  r"\(([^()]*)\) \{$", re.M)


def _silence_unused(text: str) -> str:
    """Add ``(void)name;`` for each parameter of each generated function (see module doc)."""

    def add(m: re.Match) -> str:
        params = m.group(1).strip()
        if params in ("", "void"):
            return m.group(0)
        names = [re.sub(r"\[.*\]", "", a.strip().split()[-1].lstrip("*"))
                 for a in params.split(",")]
        return m.group(0) + "\n  " + " ".join(f"(void){n};" for n in names)

    return _DEF.sub(add, text)


_EXTERN_C_END = '#ifdef __cplusplus\n} /* extern "C" */\n#endif'
_WORK_ARGS = "casadi_int *sz_arg, casadi_int* sz_res, casadi_int *sz_iw, casadi_int *sz_w"
_CALL_ARGS = "const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem"


def simulate_driver(ep: EntryPoint, step_work: dict[str, int]) -> tuple[str, str]:
    """C source and header declarations of a ``driver`` entry point (``glider_simulate``).

    A loop over the generated step ``z+ = step(z, p, c)``: ``steps`` calls from ``z0``, the
    state stored every ``every`` steps as a column of ``res[0]``. CasADi's calling convention
    and memory API; ``arg``/``res`` beyond the three inputs and the output, ``iw`` and ``w``
    past two state buffers are the step's (``step_work``, read from the generated code).
    """
    n, d = ep.name, ep.driver
    nz = ep.inputs[0].shape[0]
    n_out = d["steps"] // d["every"]
    nin, nout = len(ep.inputs), len(ep.outputs)
    sz = {"sz_arg": nin + step_work["sz_arg"], "sz_res": nout + step_work["sz_res"],
          "sz_iw": step_work["sz_iw"], "sz_w": 2 * nz + step_work["sz_w"]}
    sp = [f"static const casadi_int {n}_sp{k}[3] = {{{port.shape[0]}, {port.shape[1]}, 1}};"
          for k, port in enumerate([*ep.inputs, *ep.outputs])]

    def cases(items):
        return "\n".join(f"    case {k}: return {v};" for k, v in enumerate(items))

    src = f"""
/* {n}: written by glider_ocp.codegen, not by CasADi: {d['steps']} calls of the generated
 * {d['step']} from z0, z stored every {d['every']} calls (columns of Z). Same calling
 * convention and memory API as the generated functions; work sizes: the step's plus two
 * state buffers. */
{chr(10).join(sp)}

CASADI_SYMBOL_EXPORT int {n}(const casadi_real** arg, casadi_real** res, casadi_int* iw,
    casadi_real* w, int mem) {{
  const casadi_real **sarg = arg + {nin};
  casadi_real **sres = res + {nout};
  casadi_real *za = w, *zb = w + {nz}, *zt, *sw = w + {2 * nz};
  casadi_int k, j, i;
  (void)mem;
  if (!res[0]) return 0;
  for (i = 0; i < {nz}; ++i) za[i] = arg[0] ? arg[0][i] : 0;
  for (k = 0; k < {n_out}; ++k) {{
    for (j = 0; j < {d['every']}; ++j) {{
      sarg[0] = za; sarg[1] = arg[1]; sarg[2] = arg[2];
      sres[0] = zb;
      if ({d['step']}(sarg, sres, iw, sw, 0)) return 1;
      zt = za; za = zb; zb = zt;
    }}
    for (i = 0; i < {nz}; ++i) res[0][{nz} * k + i] = za[i];
  }}
  return 0;
}}

CASADI_SYMBOL_EXPORT int {n}_alloc_mem(void) {{ return 0; }}
CASADI_SYMBOL_EXPORT int {n}_init_mem(int mem) {{ (void)mem; return 0; }}
CASADI_SYMBOL_EXPORT void {n}_free_mem(int mem) {{ (void)mem; }}
CASADI_SYMBOL_EXPORT int {n}_checkout(void) {{ return 0; }}
CASADI_SYMBOL_EXPORT void {n}_release(int mem) {{ (void)mem; }}
CASADI_SYMBOL_EXPORT void {n}_incref(void) {{ }}
CASADI_SYMBOL_EXPORT void {n}_decref(void) {{ }}
CASADI_SYMBOL_EXPORT casadi_int {n}_n_in(void) {{ return {nin}; }}
CASADI_SYMBOL_EXPORT casadi_int {n}_n_out(void) {{ return {nout}; }}
CASADI_SYMBOL_EXPORT casadi_real {n}_default_in(casadi_int i) {{ (void)i; return 0; }}

CASADI_SYMBOL_EXPORT const char* {n}_name_in(casadi_int i) {{
  switch (i) {{
{cases(f'"{port.name}"' for port in ep.inputs)}
    default: return 0;
  }}
}}

CASADI_SYMBOL_EXPORT const char* {n}_name_out(casadi_int i) {{
  switch (i) {{
{cases(f'"{port.name}"' for port in ep.outputs)}
    default: return 0;
  }}
}}

CASADI_SYMBOL_EXPORT const casadi_int* {n}_sparsity_in(casadi_int i) {{
  switch (i) {{
{cases(f'{n}_sp{k}' for k in range(nin))}
    default: return 0;
  }}
}}

CASADI_SYMBOL_EXPORT const casadi_int* {n}_sparsity_out(casadi_int i) {{
  switch (i) {{
{cases(f'{n}_sp{nin + k}' for k in range(nout))}
    default: return 0;
  }}
}}

CASADI_SYMBOL_EXPORT int {n}_work({_WORK_ARGS}) {{
  if (sz_arg) *sz_arg = {sz['sz_arg']};
  if (sz_res) *sz_res = {sz['sz_res']};
  if (sz_iw) *sz_iw = {sz['sz_iw']};
  if (sz_w) *sz_w = {sz['sz_w']};
  return 0;
}}

CASADI_SYMBOL_EXPORT int {n}_work_bytes({_WORK_ARGS}) {{
  if (sz_arg) *sz_arg = {sz['sz_arg']}*sizeof(const casadi_real*);
  if (sz_res) *sz_res = {sz['sz_res']}*sizeof(casadi_real*);
  if (sz_iw) *sz_iw = {sz['sz_iw']}*sizeof(casadi_int);
  if (sz_w) *sz_w = {sz['sz_w']}*sizeof(casadi_real);
  return 0;
}}

"""
    hdr = f"""int {n}({_CALL_ARGS});
int {n}_alloc_mem(void);
int {n}_init_mem(int mem);
void {n}_free_mem(int mem);
int {n}_checkout(void);
void {n}_release(int mem);
void {n}_incref(void);
void {n}_decref(void);
casadi_int {n}_n_in(void);
casadi_int {n}_n_out(void);
casadi_real {n}_default_in(casadi_int i);
const char* {n}_name_in(casadi_int i);
const char* {n}_name_out(casadi_int i);
const casadi_int* {n}_sparsity_in(casadi_int i);
const casadi_int* {n}_sparsity_out(casadi_int i);
int {n}_work({_WORK_ARGS});
int {n}_work_bytes({_WORK_ARGS});
#define {n}_SZ_ARG {sz['sz_arg']}
#define {n}_SZ_RES {sz['sz_res']}
#define {n}_SZ_IW {sz['sz_iw']}
#define {n}_SZ_W {sz['sz_w']}
"""
    return src, hdr


def _append_before_extern_end(text: str, block: str) -> str:
    """Insert ``block`` before the closing ``extern "C"`` guard of a generated file."""
    i = text.rfind(_EXTERN_C_END)
    if i < 0:
        raise InfeasibleError("generated file without its closing extern \"C\" guard")
    return text[:i] + block + text[i:]


def parse_work(c_text: str, name: str) -> dict[str, int]:
    """The sizes a generated ``NAME_work`` function returns, read from its C source."""
    m = re.search(rf"int {re.escape(name)}_work\([^)]*\) \{{(.*?)\n\}}", c_text, re.S)
    if m is None:
        raise InfeasibleError(f"{name}_work not found in the generated code")
    sizes = dict(re.findall(r"if \((sz_\w+)\) \*\1 = (\d+);", m.group(1)))
    keys = ("sz_arg", "sz_res", "sz_iw", "sz_w")
    if set(sizes) != set(keys):
        raise InfeasibleError(f"{name}_work: unexpected generated form ({sorted(sizes)})")
    return {k: int(sizes[k]) for k in keys}


def _c_ident(name: str) -> str:
    return re.sub(r"\W", "_", name).upper()


def _c_array(values) -> str:
    return ", ".join(repr(float(v)) for v in np.ravel(values, order="F"))


def _params_header(model: GliderModel, ctrl: np.ndarray | None) -> str:
    lines = ["/* Vehicle parameters of the generated glider code (SI).",
             f" * Vehicle: {model.vehicle.name} ({model.vehicle.source}). Generated by glider_ocp."
             " */", "#ifndef GLIDER_PARAMS_H", "#define GLIDER_PARAMS_H", "",
             f"#define GLIDER_N_PARAMS {len(model.params)}"]
    for i, v in enumerate(model.params):
        lines.append(f"#define GLIDER_P_{_c_ident(v.name)} {i} /* [{v.unit}] */")
    lines += ["", "/* the vehicle file's values, in the order above */",
              "static const double glider_params_default[GLIDER_N_PARAMS] = {"]
    for v, val in zip(model.params, model.p0, strict=True):
        lines.append(f"  {float(val)!r}, /* {v.name} [{v.unit}] */")
    lines.append("};")
    if ctrl is not None:
        lines += ["", f"#define GLIDER_N_CONTROLLER {len(CONTROLLER_PARAMS)}"]
        for i, v in enumerate(CONTROLLER_PARAMS):
            lines.append(f"#define GLIDER_C_{_c_ident(v.name)} {i} /* [{v.unit}] */")
        lines += ["/* sea-trial scenario: 250 m, 40 deg, one cycle, default gains */",
                  "static const double glider_controller_default[GLIDER_N_CONTROLLER] = {"]
        for v, val in zip(CONTROLLER_PARAMS, ctrl, strict=True):
            lines.append(f"  {float(val)!r}, /* {v.name} [{v.unit}] */")
        lines.append("};")
    lines += ["", "#endif /* GLIDER_PARAMS_H */", ""]
    return "\n".join(lines)


def _doc_comment(ep: EntryPoint) -> str:
    w = ep.work()
    lines = [f"/* {ep.name}: {ep.description}.",
             f" *   int {ep.name}(const casadi_real** arg, casadi_real** res, casadi_int* iw,"
             " casadi_real* w, int mem);"]
    for k, port in enumerate(ep.inputs):
        lines.append(f" *   arg[{k}] {port.name} [{port.shape[0]}x{port.shape[1]}] "
                     f"({_units_text(port)}): {port.description}")
    for k, port in enumerate(ep.outputs):
        lines.append(f" *   res[{k}] {port.name} [{port.shape[0]}x{port.shape[1]}] "
                     f"({_units_text(port)}): {port.description}")
    lines.append(f" *   work ({ep.name}_work): sz_arg={w['sz_arg']} sz_res={w['sz_res']} "
                 f"sz_iw={w['sz_iw']} sz_w={w['sz_w']}; column-major, dense. */")
    return "\n".join(lines)


def _units_text(port: Port) -> str:
    if len(set(port.units)) == 1:
        return port.units[0]
    return "SI per element: " + ", ".join(
        f"{n} {u}" for n, u in zip(port.elements or [""] * len(port.units), port.units,
                                   strict=True))


def _umbrella_header(eps: list[EntryPoint], targets) -> str:
    lines = ["/* glider.h: every generated entry point of this export. Generated by glider_ocp.",
             " * Arrays are column-major and dense; units SI (rad, m, s, kg, m^3). */",
             "#ifndef GLIDER_H", "#define GLIDER_H", '#include "glider_params.h"']
    for t in targets:
        lines.append(f'#include "glider_{t}.h"')
    lines.append("")
    for ep in eps:
        lines += [_doc_comment(ep), ""]
    lines += ["#endif /* GLIDER_H */", ""]
    return "\n".join(lines)


def _example_source(eps: list[EntryPoint]) -> str:
    L = ["/* glider_example.c: calls each entry point at the vehicle's design point and prints",
         " * the results; `glider_example --bench N` times each (JSON on stdout, seconds per",
         f" * call): the fastest of chunks of about {BENCH_CHUNK_S * 1e3:g} ms of calls (one "
         "call if longer)",
         f" * over {BENCH_TOTAL_S:g} s, at most N calls (--cpu: the thread's mean CPU time "
         "per call). The cycle OCP runs only with --ocp. */",
         "#define _POSIX_C_SOURCE 199309L", "#include <stdio.h>", "#include <stdlib.h>",
         "#include <string.h>", "#include <time.h>", '#include "glider.h"', "",
         f"#define GLIDER_BENCH_CHUNK_S {BENCH_CHUNK_S!r}",
         f"#define GLIDER_BENCH_TOTAL_S {BENCH_TOTAL_S!r}",
         f"#define GLIDER_BENCH_MIN_CHUNKS {BENCH_MIN_CHUNKS}", "",
         "typedef int (*glider_fn)(const casadi_real**, casadi_real**, casadi_int*, "
         "casadi_real*, int);", "",
         "/* --cpu: the thread's CPU time instead of wall time (leaves out the time other",
         " * processes hold the core) */",
         "static clockid_t bench_clock = CLOCK_MONOTONIC;", "",
         "static double now(void) {", "  struct timespec ts;",
         "  clock_gettime(bench_clock, &ts);",
         "  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;", "}", "",
         "/* seconds per call: the fastest chunk (wall clock), or the mean over all chunks",
         " * (--cpu: a minimum of CPU-time readings would pick their under-counts); a warm-up",
         " * call sizes the chunks */",
         "static double best_time(glider_fn f, const casadi_real **arg, casadi_real **res,",
         "                        casadi_int *iw, casadi_real *w, int mem, long reps,"
         " int *flag) {",
         "  double best = -1.0, total = 0.0, start, t0, t;",
         "  long n, k, calls = 0, chunks = 0;",
         "  t0 = now();", "  *flag |= f(arg, res, iw, w, mem);", "  t = now() - t0;",
         "  n = t > GLIDER_BENCH_CHUNK_S ? 1 : (t > 0.0 ? (long)(GLIDER_BENCH_CHUNK_S / t) "
         ": 1000);",
         "  if (n > reps) n = reps;", "  if (n < 1) n = 1;", "  start = now();", "  do {",
         "    t0 = now();", "    for (k = 0; k < n; ++k) *flag |= f(arg, res, iw, w, mem);",
         "    t = now() - t0;", "    total += t;",
         "    if (best < 0 || t / (double)n < best) best = t / (double)n;",
         "    calls += n;", "    ++chunks;",
         "  } while (calls < reps && (now() - start < GLIDER_BENCH_TOTAL_S"
         " || chunks < GLIDER_BENCH_MIN_CHUNKS));",
         "  return bench_clock == CLOCK_MONOTONIC ? best : total / (double)calls;", "}", "",
         "static void print_values(const char *name, const casadi_real *v, long n) {",
         "  long i, shown = n < 6 ? n : 6;", '  printf("  %s =", name);',
         '  for (i = 0; i < shown; ++i) printf(" %.9g", v[i]);',
         '  if (n > shown) printf(" ... (%ld values, last %.9g)", n, v[n - 1]);',
         '  printf("\\n");', "}", ""]
    for ep in eps:
        n = ep.name
        for k, (port, val) in enumerate(zip(ep.inputs, ep.design, strict=True)):
            arr = np.ravel(np.asarray(val, float), order="F")
            if port.name == "p" and arr.size == len(ep.inputs[k].units) and n != "glider_cycle_ocp":
                L.append(f"static const double *{n}_in{k} = glider_params_default;")
            else:
                L.append(f"static const double {n}_in{k}[{arr.size}] = {{{_c_array(arr)}}};")
        L += [f"static int run_{n}(long reps, int mode) {{",
              "  casadi_int sz_arg, sz_res, sz_iw, sz_w;", "  int flag = 0, mem;",
              "  double t = 0.0;",
              f"  {n}_work(&sz_arg, &sz_res, &sz_iw, &sz_w);",
              "  const casadi_real **arg = calloc((size_t)sz_arg, sizeof(*arg));",
              "  casadi_real **res = calloc((size_t)sz_res, sizeof(*res));",
              "  casadi_int *iw = calloc((size_t)(sz_iw > 0 ? sz_iw : 1), sizeof(*iw));",
              "  casadi_real *w = calloc((size_t)(sz_w > 0 ? sz_w : 1), sizeof(*w));"]
        for k, port in enumerate(ep.outputs):
            L.append(f"  casadi_real *out{k} = calloc({port.shape[0] * port.shape[1]}, "
                     "sizeof(casadi_real));")
        L.append("  if (!arg || !res || !iw || !w) return 1;")
        for k in range(len(ep.inputs)):
            L.append(f"  arg[{k}] = {n}_in{k};")
        for k in range(len(ep.outputs)):
            L.append(f"  res[{k}] = out{k};")
        L += [f"  {n}_incref();", f"  mem = {n}_checkout();", "  if (mode == 0) {",
              f"    flag = {n}(arg, res, iw, w, mem);",
              f'    printf("{n}: flag %d\\n", flag);']
        for k, port in enumerate(ep.outputs):
            L.append(f'    print_values("{port.name}", out{k}, {port.shape[0] * port.shape[1]});')
        L += ["  } else {",
              f"    t = best_time({n}, arg, res, iw, w, mem, reps, &flag);",
              f'    printf("%s\\"{n}\\": %.6g", mode == 2 ? ", " : "", t);',
              "  }", f"  {n}_release(mem);", f"  {n}_decref();"]
        for k in range(len(ep.outputs)):
            L.append(f"  free(out{k});")
        L += ["  free(arg); free(res); free(iw); free(w);", "  return flag;", "}", ""]
    L += ["int main(int argc, char **argv) {", "  int flag = 0, want_ocp = 0, a;",
          "  for (a = 1; a < argc; ++a) {",
          "    if (strcmp(argv[a], \"--ocp\") == 0) want_ocp = 1;",
          "    if (strcmp(argv[a], \"--cpu\") == 0) bench_clock = CLOCK_THREAD_CPUTIME_ID;",
          "  }",
          "  (void)want_ocp;",
          "  if (argc > 2 && strcmp(argv[1], \"--bench\") == 0) {",
          "    long reps = atol(argv[2]);", "    if (reps < 1) reps = 1;", '    printf("{");']
    for i, ep in enumerate(eps):
        guard = "if (want_ocp) " if ep.target == "ocp" else ""
        L.append(f"    {guard}flag |= run_{ep.name}(reps, {1 if i == 0 else 2});")
    L += ['    printf("}\\n");', "    return flag;", "  }"]
    for ep in eps:
        guard = "if (want_ocp) " if ep.target == "ocp" else ""
        L.append(f"  {guard}flag |= run_{ep.name}(1, 0);")
    L += ["  return flag;", "}", ""]
    return "\n".join(L)


def casadi_dir() -> Path:
    """The casadi package folder: IPOPT, fatrop and blasfeo libraries and their headers."""
    return Path(ca.__file__).resolve().parent


def solver_flags(targets, ocp_solver: str) -> dict[str, object]:
    """Compiler and linker flags of the OCP solver's library (none but libm without it).

    ``{"cflags": [...], "libs": [...], "include_dir": str | None, "library_dir": str | None,
    "libraries": [names]}``. IPOPT defaults to the copy in the casadi wheel; the environment
    variables ``IPOPT_CFLAGS`` and ``IPOPT_LIBS`` replace the flags (as they do in the
    generated Makefile).
    """
    none = {"cflags": [], "libs": [], "include_dir": None, "library_dir": None,
            "libraries": []}
    if "ocp" not in targets or ocp_solver == "sqpmethod":
        return none
    d = casadi_dir()
    names = ["ipopt"] if ocp_solver == "ipopt" else ["fatrop", "blasfeo"]
    cflags = [f"-I{d / 'include'}"]
    libs = [f"-L{d}", f"-Wl,-rpath,{d}", *(f"-l{n}" for n in names)]
    if ocp_solver == "ipopt":
        if os.environ.get("IPOPT_CFLAGS") is not None:
            cflags = shlex.split(os.environ["IPOPT_CFLAGS"])
        if os.environ.get("IPOPT_LIBS") is not None:
            libs = shlex.split(os.environ["IPOPT_LIBS"])
    return {"cflags": cflags, "libs": libs, "include_dir": str(d / "include"),
            "library_dir": str(d), "libraries": names}


def ipopt_available() -> bool:
    """Whether IPOPT's C header and library are where :func:`solver_flags` looks."""
    d = casadi_dir()
    return ((d / "include" / "coin-or" / "IpStdCInterface.h").is_file()
            and any(d.glob("libipopt.so*")))


def _makefile(targets, flags: dict) -> str:
    srcs = " ".join(f"glider_{t}.c" for t in targets)
    var = "IPOPT" if "ipopt" in flags["libraries"] else "SOLVER"
    solver = ""
    if flags["libraries"]:
        solver = (f"# the cycle OCP's solver library (default: the copy in the casadi wheel)\n"
                  f"{var}_CFLAGS ?= {' '.join(flags['cflags'])}\n"
                  f"{var}_LIBS ?= {' '.join(flags['libs'])}\n")
    extra_c = f" $({var}_CFLAGS)" if solver else ""
    ldlibs = f"$({var}_LIBS) -lm" if solver else "-lm"
    return f"""# Generated by glider_ocp: `make` builds {LIBNAME} and {EXAMPLE}; honours CC, CFLAGS.
CC ?= cc
CFLAGS ?= {' '.join(CFLAGS)}
{solver}LDLIBS ?= {ldlibs}
SRC = {srcs}
HDR = glider.h glider_params.h $(SRC:.c=.h)

all: {LIBNAME} {EXAMPLE}

{LIBNAME}: $(SRC) $(HDR)
\t$(CC) $(CFLAGS){extra_c} -fPIC -shared -o $@ $(SRC) $(LDLIBS)

{EXAMPLE}: {EXAMPLE}.c $(SRC) $(HDR)
\t$(CC) $(CFLAGS){extra_c} -o $@ {EXAMPLE}.c $(SRC) $(LDLIBS)

clean:
\trm -f {LIBNAME} {EXAMPLE}

.PHONY: all clean
"""


def _cmakelists(targets, flags: dict) -> str:
    srcs = " ".join(f"glider_{t}.c" for t in targets)
    head = """# Generated by glider_ocp.
cmake_minimum_required(VERSION 3.10)
project(glider C)
set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
"""
    link, inc = "m", ""
    if flags["libraries"]:
        head += (f'set(SOLVER_INCLUDE_DIR "{flags["include_dir"]}" CACHE PATH '
                 '"headers of the cycle OCP solver (default: the casadi wheel)")\n'
                 f'set(SOLVER_LIBRARY_DIR "{flags["library_dir"]}" CACHE PATH '
                 '"libraries of the cycle OCP solver")\n')
        for n in flags["libraries"]:
            head += f"find_library({n.upper()}_LIB NAMES {n} HINTS ${{SOLVER_LIBRARY_DIR}})\n"
        link = " ".join([*(f"${{{n.upper()}_LIB}}" for n in flags["libraries"]), "m"])
        inc = ("target_include_directories(glider PRIVATE ${SOLVER_INCLUDE_DIR})\n"
               f"target_include_directories({EXAMPLE} PRIVATE ${{SOLVER_INCLUDE_DIR}})\n")
    return head + f"""add_library(glider SHARED {srcs})
target_link_libraries(glider {link})
add_executable({EXAMPLE} {EXAMPLE}.c {srcs})
target_link_libraries({EXAMPLE} {link})
{inc}"""


def _readme(model: GliderModel, eps: list[EntryPoint], exp: VehicleExport) -> str:
    L = [f"# Generated C code for {model.vehicle.name}", "",
         "C99, `libm` only, except the `ocp` target with IPOPT: it includes "
         "`<coin-or/IpStdCInterface.h>` and links `-lipopt` (the Makefile's `IPOPT_CFLAGS`/"
         "`IPOPT_LIBS`, CMake's `SOLVER_INCLUDE_DIR`/`SOLVER_LIBRARY_DIR`; default: the copy "
         "in the casadi wheel). Build: `make` (honours `CC`, `CFLAGS`; e.g. "
         "`make CFLAGS='-std=c99 -O3 -march=native'` for this machine only) or CMake; "
         f"`./{EXAMPLE}` prints every entry point at the design point (`--ocp` adds the "
         f"cycle OCP), `./{EXAMPLE} --bench 1000` times them (`--cpu`: CPU time).", "",
         "Calling convention: `int NAME(const double** arg, double** res, long long* iw, "
         "double* w, int mem)`, returns 0 on success; allocate the work arrays with the sizes "
         "from `NAME_work` and bracket calls with `NAME_incref/NAME_checkout` and "
         "`NAME_release/NAME_decref`. The vehicle's parameters are `glider_params_default` in "
         "`glider_params.h` (index macros `GLIDER_P_*`).", "",
         "| entry point | inputs | outputs | sz_arg, sz_res, sz_iw, sz_w |", "|---|---|---|---|"]
    for ep in eps:
        ins = "; ".join(f"`{p.name}` {p.shape[0]}x{p.shape[1]} [{_short_units(p)}]"
                        for p in ep.inputs)
        outs = "; ".join(f"`{p.name}` {p.shape[0]}x{p.shape[1]} [{_short_units(p)}]"
                         for p in ep.outputs)
        w = ep.work()
        L.append(f"| `{ep.name}`: {ep.description} | {ins} | {outs} | "
                 f"{w['sz_arg']}, {w['sz_res']}, {w['sz_iw']}, {w['sz_w']} |")
    L += ["", "Element names and units of every vector: `manifest.json` and `glider.h`.", ""]
    if "ocp_nlp" in exp.info:
        L += [f"Cycle OCP: {json.dumps(exp.info['ocp_nlp'])}.", ""]
    return "\n".join(L)


def _short_units(port: Port) -> str:
    return port.units[0] if len(set(port.units)) == 1 else "SI, per element"


def _source_hash(targets) -> str:
    h = hashlib.sha256()
    here = Path(__file__).parent
    for name in _HASHED_MODULES:
        if name == "ocp.py" and "ocp" not in targets:
            continue
        f = here / name
        if f.is_file():
            h.update(f.read_bytes())
    return h.hexdigest()


def model_hash(model: GliderModel, targets, options: dict) -> str:
    """sha256 of everything the generated code depends on: CasADi version, vehicle text and
    resolved parameters, targets, options and the package's model sources."""
    doc = {"casadi": ca.__version__, "vehicle": model.vehicle.text,
           "p0": [repr(float(v)) for v in model.p0], "params": model.params.names,
           "targets": list(targets), "options": options, "sources": _source_hash(targets)}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


# -- compiler, ctypes ------------------------------------------------------------------------
def find_compiler() -> str:
    """The C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the path."""
    cands = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for c in cands:
        path = shutil.which(c.split()[0]) if c else None
        if path:
            return c
    raise InputError("no C compiler found: set CC or install gcc/clang (needed by --verify)")


def build(cc: str, out: Path, targets, jobs: int = 2, flags=(), suffix: str = "",
          library: bool = True, solver: str | None = None) -> float:
    """Compile the sources to objects in parallel, link the library and the example.

    ``flags`` are added to :data:`CFLAGS` (and to the link); ``solver`` (the cycle OCP's,
    when ``ocp`` is a target) adds its headers and libraries (:func:`solver_flags`). The
    example is written as ``glider_example{suffix}``. Returns the wall time [s]; raises
    InfeasibleError with the first compiler error line.
    """
    srcs = [f"glider_{t}.c" for t in targets] + [f"{EXAMPLE}.c"]
    sf = solver_flags(targets, solver or DEFAULT_OCP_SOLVER)
    flags = list(flags)
    t0 = time.perf_counter()
    # the largest first: with two jobs the OCP (megabytes) compiles beside all the others
    pending = sorted(srcs, key=lambda s: -(out / s).stat().st_size)
    running: list[tuple[str, subprocess.Popen]] = []
    failed = None
    while pending or running:
        while pending and len(running) < max(1, jobs):
            s = pending.pop(0)
            cmd = [*cc.split(), *CFLAGS, *flags, *sf["cflags"], "-fPIC", "-c", "-o",
                   s[:-2] + suffix + ".o", s]
            running.append((s, subprocess.Popen(cmd, cwd=out, stdout=subprocess.PIPE,
                                                stderr=subprocess.PIPE, text=True)))
        s, proc = running.pop(0)
        _, err = proc.communicate()
        if proc.returncode and failed is None:
            lines = [ln for ln in err.splitlines() if "error" in ln] or err.splitlines()
            failed = lines[0].strip() if lines else f"{s}: compiler exit {proc.returncode}"
    if failed:
        raise InfeasibleError(f"C compilation failed: {failed}")
    objs = [s[:-2] + suffix + ".o" for s in srcs]
    libs = [*sf["libs"], "-lm"]
    links = [[*cc.split(), *flags, "-o", EXAMPLE + suffix, objs[-1], *objs[:-1], *libs]]
    if library:
        links.insert(0, [*cc.split(), *flags, "-shared", "-o", LIBNAME, *objs[:-1], *libs])
    for cmd in links:
        r = subprocess.run(cmd, cwd=out, capture_output=True, text=True)
        if r.returncode:
            raise InfeasibleError(f"C link failed: {(r.stderr or 'linker error').splitlines()[0]}")
    for o in objs:
        (out / o).unlink(missing_ok=True)
    return time.perf_counter() - t0


class CFunction:
    """A generated entry point loaded with ctypes; called like the CasADi Function."""

    def __init__(self, lib: ctypes.CDLL, ep: EntryPoint):
        self.ep, self.lib = ep, lib
        n = ep.name
        LL = ctypes.c_longlong
        self._f = getattr(lib, n)
        self._f.restype = ctypes.c_int
        self._f.argtypes = [ctypes.POINTER(ctypes.POINTER(ctypes.c_double)),
                            ctypes.POINTER(ctypes.POINTER(ctypes.c_double)),
                            ctypes.POINTER(LL), ctypes.POINTER(ctypes.c_double), ctypes.c_int]
        sz = [LL() for _ in range(4)]
        getattr(lib, n + "_work")(*[ctypes.byref(s) for s in sz])
        self.work = dict(zip(("sz_arg", "sz_res", "sz_iw", "sz_w"),
                             (int(s.value) for s in sz), strict=True))
        self._arg = (ctypes.POINTER(ctypes.c_double) * max(self.work["sz_arg"], 1))()
        self._res = (ctypes.POINTER(ctypes.c_double) * max(self.work["sz_res"], 1))()
        self._iw = (LL * max(self.work["sz_iw"], 1))()
        self._w = (ctypes.c_double * max(self.work["sz_w"], 1))()
        self._outs = [np.zeros(p.shape[0] * p.shape[1]) for p in ep.outputs]
        for k, o in enumerate(self._outs):
            self._res[k] = o.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        getattr(lib, n + "_incref")()
        getattr(lib, n + "_checkout").restype = ctypes.c_int
        self._mem = getattr(lib, n + "_checkout")()

    def __call__(self, *inputs) -> list[np.ndarray]:
        keep = [np.ascontiguousarray(np.ravel(np.asarray(v, float), order="F")) for v in inputs]
        for k, a in enumerate(keep):
            self._arg[k] = a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        flag = self._f(self._arg, self._res, self._iw, self._w, self._mem)
        if flag:
            raise InfeasibleError(f"{self.ep.name} returned {flag}")
        return [o.reshape(p.shape, order="F").copy()
                for o, p in zip(self._outs, self.ep.outputs, strict=True)]


def rel_error(a, b) -> float:
    """max |a - b| / max(|b|_inf, 1e-300) (NaN in the same places counts as equal)."""
    a, b = np.ravel(np.asarray(a, float)), np.ravel(np.asarray(b, float))
    same_nan = np.isnan(a) & np.isnan(b)
    a, b = a[~same_nan], b[~same_nan]
    if a.size == 0:
        return 0.0
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


def _casadi_call(f: ca.Function, inputs) -> list[np.ndarray]:
    out = f.call([ca.DM(np.asarray(v, float).reshape(f.size_in(k), order="F"))
                  for k, v in enumerate(inputs)])
    return [np.array(o.full()) for o in out]


def _time(fn, inputs, budget: float = BENCH_TOTAL_S, max_reps: int = 100000) -> float:
    """Seconds per call of ``fn(*inputs)`` timed as ``glider_example --bench`` times the C:
    the fastest chunk of about :data:`BENCH_CHUNK_S` of calls within ``budget`` seconds (at
    least :data:`BENCH_MIN_CHUNKS` chunks, at most ``max_reps`` calls), after a warm-up."""
    t0 = time.perf_counter()
    fn(*inputs)
    first = time.perf_counter() - t0
    n = max(1, min(max_reps, int(BENCH_CHUNK_S / first) if first > 0 else 1000))
    best, calls, chunks, start = math.inf, 0, 0, time.perf_counter()
    while calls < max_reps and (time.perf_counter() - start < budget
                                or chunks < BENCH_MIN_CHUNKS):
        t0 = time.perf_counter()
        for _ in range(n):
            fn(*inputs)
        best = min(best, (time.perf_counter() - t0) / n)
        calls += n
        chunks += 1
    return best


# -- export ----------------------------------------------------------------------------------
@dataclass
class ExportResult:
    """What an export wrote and, with verification, what it proved."""

    out: Path
    regenerated: bool
    manifest: dict
    entry_points: list[EntryPoint] = field(default_factory=list)
    verification: dict | None = None

    def to_dict(self) -> dict[str, object]:
        files = {f: (self.out / f).stat().st_size for f in self.manifest["files"]
                 if (self.out / f).is_file()}
        for extra in (LIBNAME, EXAMPLE):
            if (self.out / extra).is_file():
                files[extra] = (self.out / extra).stat().st_size
        d: dict[str, object] = {"status": "ok", "out": str(self.out),
                                "regenerated": self.regenerated,
                                "targets": self.manifest["targets"],
                                "entry_points": [e["name"] for e in self.manifest["functions"]],
                                "files": files, "model_hash": self.manifest["model_hash"]}
        if "ocp" in self.manifest:
            d["ocp"] = self.manifest["ocp"]
        if self.verification is not None:
            d.update(self.verification)
            if self.verification.get("status") != "ok":
                d["status"] = self.verification["status"]
        return d


def _check_targets(targets) -> list[str]:
    if isinstance(targets, str):
        targets = [t.strip() for t in targets.split(",") if t.strip()]
    bad = [t for t in targets if t not in TARGETS]
    if bad or not targets:
        raise InputError(f"--targets {','.join(targets)}: each must be one of "
                         f"{', '.join(TARGETS)}")
    return [t for t in TARGETS if t in targets]


def export_c(model: GliderModel, out: Path, targets=DEFAULT_TARGETS, *,
             ocp_intervals: int = DEFAULT_OCP_INTERVALS, ocp_solver: str = DEFAULT_OCP_SOLVER,
             force: bool = False, vehicle_text: str | None = None) -> ExportResult:
    """Generate the C code of ``targets`` for ``model`` into folder ``out``.

    Parameters
    ----------
    model : GliderModel
    out : pathlib.Path
        Folder of the generated code (created).
    targets : sequence of str or str
        Subset of :data:`TARGETS` (comma-separated string accepted).
    ocp_intervals : int
        Collocation intervals of the cycle OCP.
    ocp_solver : {"ipopt", "sqpmethod", "fatrop"}
        Only ``ipopt`` converges on the cycle NLP (see the module doc).
    force : bool
        Regenerate even when the manifest's model hash is unchanged.

    Returns
    -------
    ExportResult
        ``regenerated`` is False when ``out`` already held this model's code.
    """
    targets = _check_targets(targets)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    exp = VehicleExport(model, ocp_intervals, ocp_solver)
    mhash = model_hash(model, targets, {k: v for k, v in exp.options.items()
                                        if "ocp" in targets or not k.startswith("ocp")})
    man_path = out / "manifest.json"
    eps = exp.entry_points(targets)
    if not force and man_path.is_file():
        try:
            old = json.loads(man_path.read_text())
        except (OSError, ValueError):
            old = {}
        if old.get("model_hash") == mhash and all((out / f).is_file()
                                                  for f in old.get("files", [])):
            works = {f["name"]: f["work"] for f in old.get("functions", [])}
            if all(ep.name in works for ep in eps):
                for ep in eps:
                    ep.c_work = works[ep.name]
                return ExportResult(out, False, old, eps)
    out.mkdir(parents=True, exist_ok=True)
    files: list[str] = []
    opts = {"with_header": True, "casadi_real": "double", "casadi_int": "long long int",
            "main": False, "verbose": False}
    for t in targets:
        name = f"glider_{t}"
        cg = ca.CodeGenerator(f"{name}.c", opts)
        for ep in eps:
            if ep.target == t and ep.driver is None:
                cg.add(ep.function)
        cg.generate(str(out) + os.sep)
        src, hdr = out / f"{name}.c", out / f"{name}.h"
        text = _silence_unused(src.read_text())
        for ep in eps:
            if ep.target == t and ep.driver is not None:
                step_work = parse_work(text, ep.driver["step"])
                c_src, c_hdr = simulate_driver(ep, step_work)
                text = _append_before_extern_end(text, c_src)
                hdr.write_text(_append_before_extern_end(hdr.read_text(), c_hdr))
        src.write_text(text)
        for ep in eps:
            if ep.target == t:
                ep.c_work = parse_work(text, ep.name)
        files += [f"{name}.c", f"{name}.h"]
    ctrl = exp.controller_design[1] if "simulator" in targets else None
    flags = solver_flags(targets, ocp_solver)
    text_files = {
        "glider_params.h": _params_header(model, ctrl),
        "glider.h": _umbrella_header(eps, targets),
        f"{EXAMPLE}.c": _example_source(eps),
        "Makefile": _makefile(targets, flags),
        "CMakeLists.txt": _cmakelists(targets, flags),
        "README.md": _readme(model, eps, exp),
    }
    for fname, text in text_files.items():
        (out / fname).write_text(text)
        files.append(fname)
    vtext = model.vehicle.text if vehicle_text is None else vehicle_text
    manifest = {
        "generator": "glider_ocp.codegen", "casadi_version": ca.__version__,
        "vehicle": model.vehicle.name, "vehicle_source": model.vehicle.source,
        "vehicle_sha256": hashlib.sha256(vtext.encode()).hexdigest(),
        "model_hash": mhash, "options": exp.options, "targets": targets,
        "cflags": list(CFLAGS),
        "libraries": {"dynamics": ["m"], "simulator": ["m"], "steady": ["m"],
                      "ocp": [*solver_flags(["ocp"], ocp_solver)["libraries"], "m"]},
        "parameters": [{"name": v.name, "unit": v.unit, "default": float(val)}
                       for v, val in zip(model.params, model.p0, strict=True)],
        "functions": [ep.as_dict() for ep in eps],
        "files": [*files, "manifest.json"],
    }
    if "ocp" in targets:
        evaluated = ocp_solver == "ipopt"
        manifest["ocp"] = {
            "solver": ocp_solver, **exp.info.get("ocp_nlp", {}),
            "evaluated_by_verify": evaluated,
            "note": ("--verify compares it with the in-process IPOPT solve and "
                     "CycleOptimizer.solve (<= 1e-6)") if evaluated else OCP_NOT_EVALUATED,
            "libraries": flags["libraries"] + ["m"], "cflags": flags["cflags"],
            "libs": flags["libs"]}
    man_path.write_text(json.dumps(manifest, indent=2))
    return ExportResult(out, True, manifest, eps)


def verify_export(res: ExportResult, n_samples: int = 3, seed: int = 0,
                  bench_reps: int = 200, sanitize: bool = False, cflags=()) -> dict:
    """Compile, load with ctypes, compare with CasADi, run and time the example.

    Parameters
    ----------
    res : ExportResult
    n_samples : int
        Random valid inputs per entry point (plus the design point; one for the cycle OCP).
    bench_reps : int
        At most this many calls per entry point in the C timing (``glider_example --bench``,
        the fastest chunk: see :data:`BENCH_CHUNK_S`).
    sanitize : bool
        Also build and run the example with ``-fsanitize=address,undefined``.
    cflags : sequence of str
        Compiler flags added to :data:`CFLAGS` (e.g. ``-O3 -march=native``).

    Returns
    -------
    dict
        ``status``, ``compile_time_s``, ``max_rel_error``, ``errors`` (per entry point),
        ``timings`` (per entry point: ``c_s`` from the example, ``ctypes_s``, ``casadi_s``,
        each the fastest chunk of calls), ``example_output``; with the IPOPT cycle OCP also
        ``ocp_vs_python`` (the comparison with :meth:`CycleOptimizer.solve`).
    """
    out = res.out
    cc = find_compiler()
    targets = res.manifest["targets"]
    solver = res.manifest.get("ocp", {}).get("solver")
    ocp_evaluated = "ocp" in targets and solver == "ipopt"
    t_build = build(cc, out, targets, flags=cflags, solver=solver)
    lib = ctypes.CDLL(str((out / LIBNAME).resolve()))
    rng = np.random.default_rng(seed)
    errors: dict[str, float] = {}
    skipped: dict[str, str] = {}
    timings: dict[str, dict[str, float]] = {}
    ocp: dict[str, object] = {}
    worst_ratio = 0.0
    for ep in res.entry_points:
        cf = CFunction(lib, ep)
        if cf.work != ep.work():
            raise InfeasibleError(f"{ep.name}: work sizes of the loaded library {cf.work} "
                                  f"differ from the documented {ep.work()}")
        if ep.target == "ocp" and not ocp_evaluated:
            skipped[ep.name] = OCP_NOT_EVALUATED
            continue
        n = n_samples if ep.target != "ocp" else min(n_samples, 1)
        cases = [ep.design] + ([ep.sample(rng) for _ in range(n)] if ep.sample else [])
        err = 0.0
        for inputs in cases:
            err = max(err, _compare(cf, ep.function, inputs))
        if ep.target == "ocp":
            ocp = _compare_ocp_solve(cf, ep)
            err = max(err, ocp["rel_error_vs_solve"])
        errors[ep.name] = err
        tol = TOL_PLAIN if ep.kind == "plain" else TOL_SOLVER
        worst_ratio = max(worst_ratio, err / tol)
        budget = 0.05 if ep.target != "ocp" else 0.0
        timings[ep.name] = {"ctypes_s": _time(cf, ep.design, budget, 2000),
                            "casadi_s": _time(lambda *a, f=ep.function: f(*a), ep.design,
                                              budget, 2000)}
    exe = str((out / EXAMPLE).resolve())
    extra = ["--ocp"] if ocp_evaluated else []
    run = subprocess.run([exe, *extra], capture_output=True, text=True, cwd=out, timeout=600)
    if run.returncode != 0:
        raise InfeasibleError(f"{EXAMPLE} failed (exit {run.returncode}): "
                              f"{(run.stderr or run.stdout).strip()[:200]}")
    bench = subprocess.run([exe, "--bench", str(bench_reps), *extra], capture_output=True,
                           text=True, cwd=out, timeout=600)
    try:
        c_times = json.loads(bench.stdout)
    except ValueError:
        c_times = {}
    for name, t in c_times.items():
        timings.setdefault(name, {})["c_s"] = float(t)
    if ocp:
        ocp["c_solve_s"] = timings.get("glider_cycle_ocp", {}).get("c_s")
    status = "ok" if worst_ratio <= 1.0 else "verification_failed"
    result = {"status": status, "compiler": cc, "cflags": [*CFLAGS, *cflags],
              "compile_time_s": t_build,
              "max_rel_error": max(errors.values()) if errors else 0.0,
              "errors": errors, "timings": timings, "not_evaluated": skipped,
              "example": EXAMPLE, "example_output": run.stdout}
    if ocp:
        result["ocp_vs_python"] = ocp
    if sanitize:
        result["sanitizers"] = run_sanitized(res, cc)
    if status != "ok":
        bad = [n for n, e in errors.items()
               if e > (TOL_PLAIN if next(x for x in res.entry_points if x.name == n).kind
                       == "plain" else TOL_SOLVER)]
        result["message"] = f"C and CasADi differ beyond tolerance in {', '.join(bad)}"
    return result


def _compare(cf: CFunction, f: ca.Function, inputs) -> float:
    """Relative error of the C against the in-process Function; a solver that fails in both
    agrees (0), in one only disagrees (inf)."""
    try:
        ref = _casadi_call(f, inputs)
    except RuntimeError:
        ref = None
    try:
        got = cf(*inputs)
    except InfeasibleError:
        got = None
    if ref is None or got is None:
        return 0.0 if ref is None and got is None else math.inf
    return max(rel_error(a, b) for a, b in zip(got, ref, strict=True))


def _compare_ocp_solve(cf: CFunction, ep: EntryPoint) -> dict[str, object]:
    """The C cycle OCP at the design point against the package's own Python solve."""
    opt = ep.reference
    w0, pq = ep.design
    npar = pq.size - len(opt.problem_values())
    r = opt.solve(pq[:npar], pq[npar:], verify=False)
    w, f = cf(w0, pq)
    if not r.ok:
        return {"rel_error_vs_solve": math.inf, "python_status": r.status}
    return {"rel_error_vs_solve": max(rel_error(w, r.w_opt),
                                      rel_error(f, [r.objective_value])),
            "python_status": r.status, "python_iterations": r.iterations,
            "python_solve_s": r.solve_time,
            "mean_horizontal_speed_mps": r.mean_horizontal_speed}


def sanitizer_supported(cc: str) -> bool:
    """Whether ``cc`` links and runs a program with -fsanitize=address,undefined."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        src = Path(d) / "t.c"
        src.write_text("int main(void) { return 0; }\n")
        r = subprocess.run([*cc.split(), "-fsanitize=address,undefined", "-o",
                            str(Path(d) / "t"), str(src)], capture_output=True)
        if r.returncode:
            return False
        return subprocess.run([str(Path(d) / "t")], capture_output=True).returncode == 0


def run_sanitized(res: ExportResult, cc: str) -> dict:
    """Build the example with -fsanitize=address,undefined and run it."""
    if not sanitizer_supported(cc):
        return {"status": "unsupported"}
    out = res.out
    exe = out / f"{EXAMPLE}_asan"
    build(cc, out, res.manifest["targets"], flags=("-O1", "-g", "-fsanitize=address,undefined",
                                                   "-fno-omit-frame-pointer",
                                                   "-fno-sanitize-recover=all"),
          suffix="_asan", library=False, solver=res.manifest.get("ocp", {}).get("solver"))
    r = subprocess.run([str(exe.resolve())], capture_output=True, text=True, cwd=out,
                       timeout=600)
    return {"status": "ok" if r.returncode == 0 else "failed", "returncode": r.returncode,
            "stderr": r.stderr[-2000:]}


def run_valgrind(res: ExportResult) -> dict:
    """Run the example under valgrind (memcheck); ``status`` "unavailable" without it."""
    vg = shutil.which("valgrind")
    if vg is None:
        return {"status": "unavailable"}
    r = subprocess.run([vg, "--error-exitcode=99", "--leak-check=full", "-q",
                        str((res.out / EXAMPLE).resolve())], capture_output=True, text=True,
                       cwd=res.out, timeout=900)
    return {"status": "ok" if r.returncode == 0 else "failed", "returncode": r.returncode,
            "stderr": r.stderr[-2000:]}


# -- CLI and report --------------------------------------------------------------------------
def add_export_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``export-c`` (``--vehicle``, ``--out`` and ``--json`` are the CLI's)."""
    parser.add_argument("--targets", default=",".join(DEFAULT_TARGETS),
                        help=f"comma-separated subset of {','.join(TARGETS)} "
                             f"(default {','.join(DEFAULT_TARGETS)}; ocp is opt-in)")
    parser.add_argument("--verify", action="store_true",
                        help="compile, compare every entry point with CasADi, run the example")
    parser.add_argument("--ocp-solver", default=DEFAULT_OCP_SOLVER, choices=OCP_SOLVERS,
                        help="solver of the cycle OCP (default ipopt: -lipopt, from the casadi "
                             "wheel; sqpmethod+qrqp: libm only, does not converge, not "
                             "evaluated by --verify; fatrop: rejects the cycle NLP)")
    parser.add_argument("--ocp-intervals", type=int, default=DEFAULT_OCP_INTERVALS,
                        help="collocation intervals of the cycle OCP (default "
                             f"{DEFAULT_OCP_INTERVALS}, as optimize's)")
    parser.add_argument("--cflags", default="",
                        help="extra compiler flags of the --verify build, e.g. '-O3 "
                             "-march=native' (the exported Makefile keeps its portable default)")
    parser.add_argument("--force", action="store_true",
                        help="regenerate even if the model is unchanged")


def run_export(args: argparse.Namespace) -> dict:
    """Run ``export-c``: returns the JSON object (``status``, ``files`` with sizes, ...)."""
    out = getattr(args, "out", None)
    if out is None:
        raise InputError("export-c: --out DIR is required (the folder of the generated code)")
    targets = _check_targets(getattr(args, "targets", ",".join(DEFAULT_TARGETS)))
    if getattr(args, "verify", False):
        find_compiler()  # fail before writing anything
    model = GliderModel(load_vehicle(args.vehicle))
    res = export_c(model, Path(out), targets,
                   ocp_intervals=getattr(args, "ocp_intervals", DEFAULT_OCP_INTERVALS),
                   ocp_solver=getattr(args, "ocp_solver", DEFAULT_OCP_SOLVER),
                   force=getattr(args, "force", False))
    if getattr(args, "verify", False):
        res.verification = verify_export(res, cflags=shlex.split(getattr(args, "cflags", "")
                                                                 or ""))
        res.verification.pop("example_output", None)
    d = res.to_dict()
    if d["status"] != "ok":
        raise InfeasibleError(d.get("message", "verification failed"), d)
    return d


def report_section(ctx) -> str:
    """The report's code-export section: export and verify the cheap targets, time them.

    ``ctx`` has ``model``, ``out`` (report folder), ``results`` (dict, filled with
    ``codegen``) and ``figure``. Exports dynamics, simulator and steady into
    ``out/codegen``; without a C compiler the section says so.
    """
    out = Path(ctx.out) / "codegen"
    try:
        res = export_c(ctx.model, out, DEFAULT_TARGETS)
        ver = verify_export(res, n_samples=2, bench_reps=20)
    except (InputError, InfeasibleError) as exc:
        ctx.results["codegen"] = {"status": "failed", "message": str(exc)}
        return f"## Generated C code\n\nNot built: {exc}\n"
    files = res.to_dict()["files"]
    ctx.results["codegen"] = {"status": ver["status"], "files": files,
                              "compile_time_s": ver["compile_time_s"],
                              "max_rel_error": ver["max_rel_error"],
                              "timings": ver["timings"]}
    L = ["## Generated C code", "",
         f"`glider-ocp export-c --out {out.name}` wrote {len(files)} files "
         f"({sum(files.values()) / 1024:.0f} KiB); the library compiles in "
         f"{ver['compile_time_s']:.2f} s ({ver['compiler']} {' '.join(CFLAGS)}). Every entry "
         f"point agrees with its CasADi Function to {ver['max_rel_error']:.1e} (relative, "
         "design point and random valid inputs).", "",
         "| entry point | C [us] | CasADi from Python [us] | speed-up | max rel. error |",
         "|---|---|---|---|---|"]
    for ep in res.entry_points:
        t = ver["timings"].get(ep.name, {})
        c, py = t.get("c_s", math.nan), t.get("casadi_s", math.nan)
        L.append(f"| `{ep.name}` | {1e6 * c:.3g} | {1e6 * py:.3g} | {py / c:.0f}x | "
                 f"{ver['errors'][ep.name]:.1e} |")
    L += ["", "| file | bytes |", "|---|---|"]
    L += [f"| `{f}` | {s} |" for f, s in files.items()]
    L.append("")
    return "\n".join(L)
