"""The vehicle's energy model, written once: the simulator, the cycle OCP, the schedules,
the plans and the sensitivities all take their energy from these expressions.

Powers [W] (CasADi expressions of the vehicle parameters ``p``, a namespace of SI values,
numeric or symbolic)::

    pump    = rho g max(z, 0) Q_pump / eta          hydraulic power against the sea pressure
    motors  = P_mm |rp1_rate| / v_mm                the moving-mass motor at its rated power
                                                    for the time it runs at its rated speed

Energy of a run or a cycle by consumer [J] (:func:`energy_parts`)::

    actuators = int (pump + motors) dt              the energy state of the dynamics
    valve     = n_valve E_valve                     each valve operation (two per cycle)
    hotel     = P_hotel T                           computers and sensors, all the time
    surface   = n_surf (P_hotel + P_surface) t_s    each surfacing (GPS, telemetry)

``energy_j`` everywhere is their sum, the whole vehicle's; ``pump_energy_j`` the pump's part.
A steady yo (:func:`steady_yo`, the endurance study's) integrates the same powers over the
actuators' runs at their rated rates: the pump's swing at the bottom, the moving mass's travel.
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np

#: Smoothing of |rp1_rate| in the moving-mass motor's power [m/s].
EPS_RATE = 1e-4
#: The consumers of :func:`energy_parts`, in order.
PARTS = ("actuators", "valve", "hotel", "surface")
#: Valve operations per dive-climb cycle (one at each inflection).
VALVE_OPERATIONS_PER_CYCLE = 2


def pump_power(p: SimpleNamespace, depth, flow):
    """The pump's electrical power [W]: rho g max(z, 0) Q / eta, at depth z [m] for the flow
    Q >= 0 into the bladder [m^3/s] (it costs nothing at zero gauge pressure)."""
    return p.rho * p.g * ca.fmax(depth, 0.0) * flow / p.pump_efficiency


def motor_power(p: SimpleNamespace, rate):
    """The moving-mass motor's electrical power [W]: P_mm |v| / v_mm for its velocity v
    [m/s] (its rated power for the share of time it would run at its rated speed; |v|
    smoothed by :data:`EPS_RATE` so that the OCP has derivatives at rest)."""
    speed = ca.sqrt(rate ** 2 + EPS_RATE ** 2) - EPS_RATE
    return _motor_term(p, speed)


def _motor_term(p: SimpleNamespace, x):
    """P_mm x / v_mm: the moving-mass motor's power for a speed x [m/s], or its energy for a
    travel x [m]. (Evaluated in this order: the KIOST 2 kn co-design took 223 IPOPT
    iterations, not 81, with the same value computed as (P_mm / v_mm) x.)"""
    return p.moving_mass_power * x / p.moving_mass_speed


def pump_energy(p: SimpleNamespace, depth, volume):
    """The pump's electrical energy [J] to move ``volume`` [m^3] into the bladder at depth
    z [m]: :func:`pump_power` at the rated flow Q for the time V / Q it runs (the power is
    linear in the flow, so any flow gives rho g z V / eta)."""
    return pump_power(p, depth, p.pump_flow) * (volume / p.pump_flow)


def motor_energy(p: SimpleNamespace, travel):
    """The moving-mass motor's electrical energy [J] for ``travel`` [m] of the mass in all:
    the integral of :func:`motor_power` at its rated speed, P_mm |travel| / v_mm (exact: the
    smoothing of :data:`EPS_RATE` is the OCP's, for its derivatives at rest)."""
    return _motor_term(p, abs(travel))


def steady_yo(p: SimpleNamespace, depth: float, swing: float, travel: float,
              duration: float, surfacings: float) -> dict[str, float]:
    """A steady yo's energy by consumer [J], as :func:`breakdown` names them.

    The yo glides down at one ballast and up at the opposite one: the pump moves the
    ``swing`` [m^3] into the bladder at the bottom, ``depth`` [m] (:func:`pump_energy`; the
    valve lets it back at the surface for free), the moving mass travels ``travel`` [m] in
    all (:func:`motor_energy`), the valve operates :data:`VALVE_OPERATIONS_PER_CYCLE` times,
    the hotel load runs for the yo's ``duration`` [s] below the surface and ``surfacings``
    (1/n for n yos per surfacing) of a surfacing follow (:func:`energy_parts`)::

        pump    = rho g D dV / eta                 motors  = P_mm travel / v_mm + 2 E_valve
        hotel   = P_hotel T                        surface = s (P_hotel + P_surface) t_s

    Returns ``pump``, ``motors`` (the moving-mass motor and the valve), ``hotel``,
    ``surface`` and their sum ``energy_j`` (:func:`total` of the parts).
    """
    pump = float(pump_energy(p, depth, swing))
    motor = float(motor_energy(p, travel))
    parts = energy_parts(p, pump + motor, duration, VALVE_OPERATIONS_PER_CYCLE, surfacings)
    return {"pump": pump, "motors": motor + parts["valve"], "hotel": parts["hotel"],
            "surface": parts["surface"], "energy_j": float(total(parts))}


def energy_parts(p: SimpleNamespace, actuators, duration, valve_operations,
                 surfacings) -> dict:
    """The whole vehicle's energy by consumer [J] (the vehicle file's ``[energy]``).

    Parameters
    ----------
    p : namespace
        Vehicle parameters (SI): ``hotel_power``, ``valve_energy``, ``surface_power``,
        ``surface_time``.
    actuators : float or expression
        The actuators' energy [J] (pump and moving-mass motor, the energy state).
    duration : float or expression
        Time the hotel load runs below the surface [s].
    valve_operations : float
        Valve operations (:data:`VALVE_OPERATIONS_PER_CYCLE` per cycle).
    surfacings : float
        Surfacings (a share 1/n of one when n cycles share it).
    """
    return {"actuators": actuators,
            "valve": valve_operations * p.valve_energy,
            "hotel": p.hotel_power * duration,
            "surface": surfacings * (p.hotel_power + p.surface_power) * p.surface_time}


def total(parts: dict):
    """``energy_j``: the sum of :func:`energy_parts`."""
    return parts["actuators"] + parts["valve"] + parts["hotel"] + parts["surface"]


def cumulative(p: SimpleNamespace, t, actuators, pump, motors, valve_operations,
               surfacings) -> dict:
    """The whole vehicle's energy since the start, sample by sample [J] (numeric), by
    :func:`energy_parts`.

    Parameters
    ----------
    p : namespace
        Vehicle parameters (SI, numeric).
    t : array
        Times [s] from the start.
    actuators : array
        The actuators' energy state at ``t`` [J] (exact: the integrated dynamics).
    pump, motors : array
        The pump's and the moving-mass motor's power at ``t`` [W]: the actuators' energy
        is split between them in proportion to their trapezoid integrals (the split only;
        the sum stays the state).
    valve_operations, surfacings : array
        Valve operations and surfacings up to each sample.

    Returns
    -------
    dict
        Arrays: ``energy_j`` (the whole vehicle's, the sum), ``actuator_energy_j``,
        ``pump_energy_j``, ``motor_energy_j`` (moving-mass motor), ``valve_energy_j``,
        ``hotel_energy_j``, ``surface_energy_j``.
    """
    t = np.asarray(t, dtype=float)
    act = np.asarray(actuators, dtype=float)
    dt = np.diff(t)
    pump, motors = np.asarray(pump, dtype=float), np.asarray(motors, dtype=float)
    ep = np.concatenate([[0.0], np.cumsum(dt * (pump[:-1] + pump[1:]) / 2)])
    em = np.concatenate([[0.0], np.cumsum(dt * (motors[:-1] + motors[1:]) / 2)])
    tot = ep + em
    share = np.divide(ep, tot, out=np.zeros_like(ep), where=tot > 0)
    parts = energy_parts(p, act, t - t[0], np.asarray(valve_operations, dtype=float),
                         np.asarray(surfacings, dtype=float))
    return {"energy_j": np.asarray(total(parts), dtype=float),
            "actuator_energy_j": act, "pump_energy_j": act * share,
            "motor_energy_j": act * (1.0 - share),
            "valve_energy_j": np.asarray(parts["valve"], dtype=float),
            "hotel_energy_j": np.asarray(parts["hotel"], dtype=float),
            "surface_energy_j": np.asarray(parts["surface"], dtype=float)}


def breakdown(series: dict) -> dict[str, float]:
    """``energy_breakdown_j`` of a :func:`cumulative` series: the last sample's ``pump``,
    ``motors`` (the moving-mass motor and the valve), ``hotel`` and ``surface`` [J]; they
    sum to its ``energy_j``."""
    last = {k: float(np.asarray(v)[-1]) for k, v in series.items()}
    return {"pump": last["pump_energy_j"],
            "motors": last["motor_energy_j"] + last["valve_energy_j"],
            "hotel": last["hotel_energy_j"], "surface": last["surface_energy_j"]}
