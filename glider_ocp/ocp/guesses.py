"""Initial guesses of a cold cycle solve: straight steady glides, or a simulated cycle of
the sea-trial controller, laid on the optimizer's grid."""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..simulation import simulate
from ..steady import SteadyGlide
from ..units import deg_to_rad, l_to_m3, rad_to_deg
from .grid import CycleGrid
from .problem import OCP_CONTROLS, PROBLEM_PARAMS, CycleProblem

#: Initial guesses of a cold solve.
GUESSES = ("steady", "simulation")


def steady_guess(problem: CycleProblem, grid: CycleGrid, p: np.ndarray, q: np.ndarray):
    """Initial guess: straight steady glides down and up (the steady-glide solver).

    The fastest steady dive (energy and sizing: the one of least ballast for the target
    speed) and the climb on the opposite ballast; the phases last as long as those glides
    take through the depth band. Returns (X, U, T, K): the node states and the controls
    (zero) in SI, the phase durations [s] and, in sizing, the capacity variables.
    """
    pr = problem
    sg = SteadyGlide(pr.model)
    qv = PROBLEM_PARAMS.unpack(q)
    if pr.objective in ("energy", "sizing"):
        dive = sg.min_ballast(qv["target_speed"], 1.0, p, diagnose=False)
        if not dive.ok:
            dive = sg.max_speed(1.0, p)
    else:
        dive = sg.max_speed(1.0, p)
    if not dive.ok:
        raise InputError("no steady glide is admissible for this vehicle: nothing to start "
                         f"the cycle from ({dive.message})")
    climb = sg.state(-dive.x["m0"], glide_angle=-dive.x["xi"], p=p)
    if not climb.ok:
        climb = sg.max_speed(-1.0, p)
    return glides_guess(problem, grid, p, q, dive, climb)


def yo_guess(problem: CycleProblem, grid: CycleGrid, p: np.ndarray, q: np.ndarray,
             ballast: float, glide_angle: float):
    """Initial guess: the steady yo at ``ballast`` [kg] > 0 (heavy down, as light up) and
    glide angle ``glide_angle`` [rad] > 0 both ways, e.g. the endurance study's best-range
    yo (None when either glide is not admissible). Returns (X, U, T, K) as
    :func:`steady_guess`."""
    sg = SteadyGlide(problem.model)
    dive = sg.state(ballast, glide_angle=-glide_angle, p=p)
    climb = sg.state(-ballast, glide_angle=glide_angle, p=p)
    if not (dive.ok and climb.ok):
        return None
    return glides_guess(problem, grid, p, q, dive, climb)


def glides_guess(problem: CycleProblem, grid: CycleGrid, p: np.ndarray, q: np.ndarray,
                 dive, climb):
    """(X, U, T, K) of :func:`steady_guess` from a steady dive and climb
    (:class:`~glider_ocp.steady.GlideResult`): the phases last as long as those glides take
    through the depth band."""
    pr = problem
    qv = PROBLEM_PARAMS.unpack(q)
    N, n1 = grid.intervals, grid.n1
    rho = pr.model.numeric(p).rho
    span = qv["depth"] - qv["top_depth"]
    T1, T2 = span / dive.vertical_speed, span / -climb.vertical_speed
    X = np.zeros((len(pr.states), N + 1))
    st = pr.states
    t = grid.times(np.array([T1, T2]))
    for k in range(N + 1):
        g = dive if k <= n1 else climb
        X[st.index("theta"), k] = g.x["theta"]
        X[st.index("u"), k] = g.x["V"] * math.cos(g.x["alpha"])
        X[st.index("w"), k] = g.x["V"] * math.sin(g.x["alpha"])
        X[st.index("rp1"), k] = g.x["rp1"]
        X[st.index("dV"), k] = -g.x["m0"] / rho
    X[st.index("z")] = np.where(t <= T1, qv["top_depth"] + span * t / T1,
                                qv["depth"] - span * (t - T1) / T2)
    X[st.index("x")] = np.where(t <= T1, dive.horizontal_speed * t,
                                dive.horizontal_speed * T1 + climb.horizontal_speed * (t - T1))
    U = np.zeros((len(pr.controls), N))
    K = None
    if pr.sizing:
        K = np.array([2 * abs(dive.x["m0"]) / rho, 0.0])
    return X, U, np.array([T1, T2]), K


def simulation_guess(problem: CycleProblem, grid: CycleGrid, p: np.ndarray, q: np.ndarray,
                     pitch_deg: float | None = None):
    """Initial guess: one cycle of the sea-trial controller, simulated (3-DOF).

    The closed-loop simulation (:func:`~glider_ocp.simulation.simulate`) dives to the
    bottom of the band at ``pitch_deg`` (default: the pitch of the fastest steady glide,
    within 10 deg and the pitch limit); its deepest point splits the dive from the climb,
    the time series is interpolated onto the OCP grid, the depth is clipped to the band,
    and the controls are the simulated moving-mass rate and pump/valve flows. Returns
    (X, U, T, K) as :func:`steady_guess`.
    """
    pr = problem
    model = pr.model
    qv = PROBLEM_PARAMS.unpack(q)
    pn = model.numeric(p)
    lim = rad_to_deg(pn.pitch_limit)
    if pitch_deg is None:
        best = SteadyGlide(model).max_speed(1.0, p)
        pitch_deg = abs(rad_to_deg(best.x["theta"])) if best.ok else 35.0
    pitch_deg = min(max(pitch_deg, 10.0), lim)
    sim = simulate(model, depth=qv["depth"], pitch_deg=pitch_deg, cycles=1, dt=0.1,
                   output_dt=1.0, p=p)
    if sim.status != "ok":
        raise InputError(f"the simulation for the initial guess failed: {sim.message}")
    c = sim.columns()
    t, z = c["time_s"], c["depth_m"]
    below = np.nonzero(z >= qv["top_depth"])[0]
    i0, i2 = int(below[0]), int(below[-1])
    i1 = i0 + int(np.argmax(z[i0:i2 + 1]))
    T = np.array([t[i1] - t[i0], t[i2] - t[i1]])
    N = grid.intervals
    tg = t[i0] + grid.times(T)
    st = pr.states
    X = np.zeros((len(st), N + 1))
    src = {"x": c["x_m"] - c["x_m"][i0], "z": np.clip(z, qv["top_depth"], qv["depth"]),
           "theta": deg_to_rad(c["pitch_deg"]), "u": c["u_mps"], "w": c["w_mps"],
           "q": deg_to_rad(c["pitch_rate_deg_per_s"]), "rp1": c["moving_mass_m"],
           "dV": l_to_m3(c["bladder_volume_l"]),  # the bladder's volume, positive light
           "energy": c["actuator_energy_j"] - c["actuator_energy_j"][i0]}
    for name, col in src.items():
        X[st.index(name)] = np.interp(tg, t, col)
    dt = np.diff(tg)
    U = np.zeros((len(pr.controls), N))
    U[OCP_CONTROLS.index("rp1_rate")] = np.diff(X[st.index("rp1")]) / dt
    ddv = np.diff(X[st.index("dV")]) / dt
    U[OCP_CONTROLS.index("q_pump")] = np.maximum(ddv, 0.0)
    U[OCP_CONTROLS.index("q_valve")] = np.maximum(-ddv, 0.0)
    K = None
    if pr.sizing:
        K = np.array([2 * float(np.max(np.abs(X[st.index("dV")]))), 0.0])
    return X, U, T, K
