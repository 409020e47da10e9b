"""Integrators as CasADi Functions: RK4 and Radau collocation steps, mapaccum simulators and
CVODES as the accurate reference.

Every step is a Function ``F(x, u, p) -> x_next`` over a fixed step ``dt`` with the control
held (zero-order hold), so that it can be mapped, accumulated and code-generated.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile

import casadi as ca
import numpy as np

from .errors import InputError, check_interrupt


def _check_dt(dt: float) -> None:
    if not (np.isfinite(dt) and dt > 0):
        raise InputError.of("dt", repr(dt), "must be a number > 0 (s)")


def rk4_step(f: ca.Function, dt: float, substeps: int = 1) -> ca.Function:
    """Classical fourth-order Runge-Kutta step of x_dot = f(x, u, p) over dt [s].

    k1 = f(x), k2 = f(x + h/2 k1), k3 = f(x + h/2 k2), k4 = f(x + h k3),
    x+ = x + h/6 (k1 + 2 k2 + 2 k3 + k4), h = dt / substeps.
    """
    _check_dt(dt)
    if int(substeps) < 1:
        raise InputError(f"substeps {substeps!r}: must be an integer >= 1")
    x = ca.SX.sym("x", f.size1_in(0))
    u = ca.SX.sym("u", f.size1_in(1))
    p = ca.SX.sym("p", f.size1_in(2))
    h = dt / int(substeps)
    xk = x
    for _ in range(int(substeps)):
        k1 = f(xk, u, p)
        k2 = f(xk + h / 2 * k1, u, p)
        k3 = f(xk + h / 2 * k2, u, p)
        k4 = f(xk + h * k3, u, p)
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("rk4", [x, u, p], [xk], ["x", "u", "p"], ["xf"])


def lagrange_basis(tau) -> tuple[np.ndarray, np.ndarray]:
    """The Lagrange basis l_j on the points ``tau`` (tau_0 = 0, then the collocation points).

    Returns ``C`` with C[j, k] = l_j'(tau_k) (the derivative at the points) and ``D`` with
    D[j] = l_j(1) (the continuity coefficients at the interval's end).
    """
    tau = [float(t) for t in tau]
    n = len(tau)
    C = np.zeros((n, n))
    D = np.zeros(n)
    for j in range(n):
        basis = np.poly1d([1.0])
        for r in range(n):
            if r != j:
                basis *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        D[j] = basis(1.0)
        der = np.polyder(basis)
        for k in range(n):
            C[j, k] = der(tau[k])
    return C, D


def collocation_step(f: ca.Function, dt: float, degree: int = 3) -> ca.Function:
    """Implicit Radau IIA collocation step (order 2 degree - 1) solved by Newton's method.

    With collocation points tau_j (Radau, ``ca.collocation_points(d, 'radau')``) and the
    Lagrange basis l_j on [0, tau_1..tau_d], the stage states X_j satisfy
    sum_k l_k'(tau_j) X_k = dt f(X_j, u, p), X_0 = x, and x+ = X_d (tau_d = 1).
    """
    _check_dt(dt)
    tau = [0.0, *ca.collocation_points(degree, "radau")]
    n = len(tau)
    C, _ = lagrange_basis(tau)
    nx = f.size1_in(0)
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", f.size1_in(1))
    p = ca.SX.sym("p", f.size1_in(2))
    Z = ca.SX.sym("Z", nx * degree)
    stages = [x] + [Z[i * nx:(i + 1) * nx] for i in range(degree)]
    res = []
    for k in range(1, n):
        xp = sum(C[j, k] * stages[j] for j in range(n))
        res.append(xp - dt * f(stages[k], u, p))
    g = ca.Function("colloc_res", [Z, ca.vertcat(x, u, p)], [ca.vertcat(*res)])
    rf = ca.rootfinder("colloc_newton", "newton", g, {"abstol": 1e-13, "max_iter": 30,
                                                      "error_on_fail": False})
    xm = ca.MX.sym("x", nx)
    um = ca.MX.sym("u", f.size1_in(1))
    pm = ca.MX.sym("p", f.size1_in(2))
    z0 = ca.repmat(xm, degree, 1)
    zs = rf(z0, ca.vertcat(xm, um, pm))
    return ca.Function("radau", [xm, um, pm], [zs[(degree - 1) * nx:]], ["x", "u", "p"],
                       ["xf"])


def simulator(step: ca.Function, n: int, jit: bool = False) -> ca.Function:
    """n steps accumulated: ``sim(x0, U, p) -> X``, U of n columns, p one column, X = x_1..x_n.

    Built with ``step.mapaccum`` (one loop, code-generatable); the parameter column is
    repeated inside the Function. With ``jit=True`` and a C compiler on the path the step is
    compiled first (:func:`compiled`).
    """
    if int(n) < 1:
        raise InputError(f"steps {n!r}: must be an integer >= 1")
    n = int(n)
    base = compiled(step) if jit else step
    acc = base.mapaccum("sim_acc", n)
    x0 = ca.MX.sym("x0", step.size1_in(0))
    U = ca.MX.sym("U", step.size1_in(1), n)
    p = ca.MX.sym("p", step.size1_in(2))
    return ca.Function("sim", [x0, U, p], [acc(x0, U, ca.repmat(p, 1, n))],
                       ["x0", "U", "p"], ["X"])


def c_compiler() -> str | None:
    """The C compiler just-in-time compilation uses (``gcc`` or ``cc``), or None."""
    return shutil.which("gcc") or shutil.which("cc")


def compiled(fun: ca.Function) -> ca.Function:
    """``fun`` expanded to SX, generated as C, compiled and loaded (``fun`` itself without a
    compiler or when compiling fails).

    The compiler runs as a child process in a private temporary folder (nothing lands in
    the working directory or is left behind); unlike CasADi's ``system()``-based shell
    compiler, which ignores SIGINT while the compiler runs, a Ctrl-C reaches the caller.
    """
    cc = c_compiler()
    if cc is None:
        return fun
    name = f"{fun.name()}_jit"
    xs = [ca.SX.sym(fun.name_in(i), fun.sparsity_in(i)) for i in range(fun.n_in())]
    expanded = ca.Function(name, xs, fun.call(xs), fun.name_in(), fun.name_out())
    with tempfile.TemporaryDirectory(prefix="glider_ocp_jit_") as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        cg.add(expanded)
        cg.generate(os.path.join(tmp, ""))
        lib = os.path.join(tmp, f"{name}.so")
        try:
            subprocess.run([cc, "-O2", "-fPIC", "-shared", os.path.join(tmp, f"{name}.c"),
                            "-o", lib, "-lm"], check=True, capture_output=True, timeout=300)
        except (OSError, subprocess.SubprocessError):
            check_interrupt()  # a Ctrl-C that killed the compiler stops the run
            return fun
        check_interrupt()
        return ca.external(name, lib)  # loaded now: the file may go with the folder


def cvodes_integrator(f: ca.Function, dt: float, rtol: float = 1e-10, atol: float = 1e-10,
                      name: str = "cvodes") -> ca.Function:
    """CVODES (BDF, Newton) over one interval of ``dt`` of ``xdot = f(x, u, p)``, the control
    held: a ``casadi.integrator`` with inputs x0, u, p and output xf."""
    _check_dt(dt)
    x = ca.MX.sym("x", f.size1_in(0))
    u = ca.MX.sym("u", f.size1_in(1))
    p = ca.MX.sym("p", f.size1_in(2))
    return ca.integrator(name, "cvodes", {"x": x, "u": u, "p": p, "ode": f(x, u, p)}, 0.0, dt,
                         {"reltol": rtol, "abstol": atol, "max_num_steps": 100000})


def cvodes_reference(f: ca.Function, dt: float, n: int, rtol: float = 1e-10,
                     atol: float = 1e-10) -> ca.Function:
    """CVODES (BDF, Newton) over n intervals of dt [s] with the control held per interval.

    ``ref(x0, U, p) -> X`` with the same shapes as :func:`simulator`; each interval is one
    ``casadi.integrator`` call, restarted at the control's jump.
    """
    _check_dt(dt)
    integ = cvodes_integrator(f, dt, rtol, atol, "cvodes_ref")
    xm = ca.MX.sym("x0", f.size1_in(0))
    um = ca.MX.sym("u", f.size1_in(1))
    pm = ca.MX.sym("p", f.size1_in(2))
    one = ca.Function("cvodes_step", [xm, um, pm], [integ(x0=xm, u=um, p=pm)["xf"]],
                      ["x", "u", "p"], ["xf"])
    return simulator(one, n)


def run(sim: ca.Function, x0: np.ndarray, U: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Evaluate a simulator (U may be one column, held): X with x0 prepended (nx, n+1)."""
    n = sim.size2_in(1)
    U = np.asarray(U, dtype=float)
    if U.ndim == 1 or U.shape[1] == 1:
        U = np.repeat(U.reshape(-1, 1), n, axis=1)
    X = np.array(sim(x0, U, np.asarray(p, dtype=float)))
    return np.hstack([np.asarray(x0, dtype=float)[:, None], X])
