"""Cycle optimisation: verified by CVODES, consistent with the steady glide, diagnosed."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from glider_ocp import GliderModel, SteadyGlide, load_vehicle
from glider_ocp.app.cli import main
from glider_ocp.errors import InputError
from glider_ocp.ocp import (
    Collocation,
    CycleOptimizer,
    CycleProblem,
    RefinementPolicy,
    Regularisation,
    make_optimizer,
    refinement_steps,
    solve_cycle,
)
from glider_ocp.units import kn_to_mps, mps_to_kn

N = 100


@pytest.fixture(scope="module")
def speed_cycle(kiost):
    opt = make_optimizer(kiost, "speed", intervals=N)
    return opt, opt.solve(None, opt.problem_values(depth=250.0))


@pytest.fixture
def legacy_regularisation(monkeypatch):
    """The cycles of the refinement tests as they were measured, without the energy,
    moving-mass-rate and pitch-rate terms of :class:`Regularisation` (which smooth some
    coarse schedules enough to pass the re-simulation check these tests need them to fail)."""
    import functools

    import glider_ocp.ocp.strategy as strategy

    monkeypatch.setattr(strategy, "CycleProblem", functools.partial(
        CycleProblem, regularisation=Regularisation.legacy()))


@pytest.fixture(scope="module")
def fast_vehicle():
    """KIOST with fast actuators: the cycle should be straight steady glides and quick turns."""
    v = load_vehicle("kiost_ug400").with_values(
        pump_flow_cc_per_s=200.0, valve_flow_cc_per_s=200.0, pump_max_power_w=5000.0,
        moving_mass_speed_m_per_s=0.05)
    return GliderModel(v)


def test_speed_cycle_is_verified(speed_cycle, kiost):
    _, r = speed_cycle
    assert r.status == "ok", r.message
    assert r.resim_final_error < 0.05          # CVODES under the same controls [m]
    assert r.max_constraint_violation < 1e-3
    d = r.to_dict()
    for k in ("status", "objective", "cycle_time_s", "horizontal_distance_m",
              "mean_horizontal_speed_kn", "energy_j", "energy_per_km_j",
              "max_constraint_violation", "resim_final_error", "iterations", "solve_time_s"):
        assert k in d
    # the turns cost speed: the mean is below the best steady glide within the limits
    best = SteadyGlide(kiost).max_speed(1.0)
    assert d["mean_horizontal_speed_kn"] < mps_to_kn(best.horizontal_speed)
    # actuator limits hold at every node of the schedule
    v = kiost.values
    assert np.all(np.abs(r.x("theta")) <= v["pitch_limit"] + 1e-6)
    assert np.all(r.x("rp1") <= v["moving_mass_travel_max"] + 1e-7)
    assert np.all(np.abs(r.U[0]) <= v["moving_mass_speed"] * (1 + 1e-6))
    assert np.all(r.U[1] <= v["pump_flow"] * (1 + 1e-6))
    assert np.all(np.diff(r.x("energy")) >= -1e-6)


def test_periodic_and_reaches_depth(speed_cycle):
    _, r = speed_cycle
    for name in ("theta", "u", "w", "rp1", "dV"):
        assert r.x(name)[-1] == pytest.approx(r.x(name)[0], abs=1e-6)
    assert np.max(r.x("z")) == pytest.approx(250.0, abs=1e-6)
    assert r.x("z")[0] == pytest.approx(3.0) and r.x("z")[-1] == pytest.approx(3.0)


def test_warm_restart_after_parameter_change(speed_cycle, kiost):
    opt, r = speed_cycle
    r2 = opt.solve(kiost.pvec(K_D0=5.4 * 1.01), opt.problem_values(depth=250.0), warm=True)
    assert r2.ok
    assert r2.iterations < r.iterations
    assert r2.mean_horizontal_speed < r.mean_horizontal_speed   # more drag, slower


def test_simulation_guess_reaches_the_same_optimum(speed_cycle, kiost):
    """A simulated sea-trial cycle as the initial guess: the same verified optimum."""
    opt, r = speed_cycle
    q = opt.problem_values(depth=250.0)
    X, U, T, _ = opt.simulation_guess(kiost.p0, q)
    z = X[opt.problem.states.index("z")]
    assert np.all(T > 100.0) and z.min() >= 3.0 and z.max() <= 250.0
    assert np.all(U[opt.problem.controls.index("q_pump")] >= 0)
    r2 = opt.solve(None, q, guess="simulation")
    assert r2.ok, r2.message
    assert r2.mean_horizontal_speed == pytest.approx(r.mean_horizontal_speed, rel=5e-3)
    with pytest.raises(InputError, match=r"^guess "):
        opt.solve(None, q, guess="random")


def test_straight_legs_follow_from_steady_glide(fast_vehicle):
    """Long legs and fast actuators: mid-dive is the steady optimum at full ballast."""
    opt = make_optimizer(fast_vehicle, "speed", intervals=N)
    r = opt.solve(None, opt.problem_values(depth=400.0))
    assert r.ok, r.message
    best = SteadyGlide(fast_vehicle).max_speed(1.0)
    c = r.columns()
    n1 = N // 2
    mid = int(np.argmin(np.abs(c["depth_m"][:n1] - 200.0)))
    assert c["horizontal_speed_mps"][mid] == pytest.approx(best.horizontal_speed, rel=2e-3)
    assert math.radians(c["pitch_deg"][mid]) == pytest.approx(best.x["theta"], abs=2e-3)
    # the convention: ballast positive heavy (the dive's), the bladder's volume positive light
    assert c["ballast_volume_l"][mid] == pytest.approx(1000 * best.x["m0"] / 1025.0, rel=1e-3)
    assert c["bladder_volume_l"][mid] == pytest.approx(-c["ballast_volume_l"][mid])
    # and the cycle's mean approaches the steady speed (turns are short)
    assert r.mean_horizontal_speed > 0.95 * best.horizontal_speed


def test_energy_cycle_holds_its_speed(speed_cycle, kiost):
    res, _ = solve_cycle(kiost, "energy", {"depth": 250.0, "target_speed": kn_to_mps(1.5)},
                         intervals=N)
    assert res.ok, res.message
    assert mps_to_kn(res.mean_horizontal_speed) == pytest.approx(1.5, rel=1e-5)
    _, fastest = speed_cycle
    assert res.energy / res.distance < fastest.energy / fastest.distance


def test_failed_check_is_solved_again_at_a_higher_degree(legacy_regularisation):
    """A cycle that fails the re-simulation check at the default degree is solved once more
    at FALLBACK_DEGREE from it. With degree 1 as the policy's default, the statically unstable
    Seaglider of the package's first SG542 file (its 84.5 L envelope and K_M -60 kg/rad; the
    file itself is stable since issue 25, and its degree-1 cycle passes; no least pitch, as
    that file had none: held at 11.3 deg its slow energy cycle passes at degree 1) at 1000 m
    and 100 intervals misses by about 11 m; the returned cycle is degree 3's, and it passes."""
    import glider_ocp.ocp as ocp

    sg542 = GliderModel(load_vehicle("seaglider_sg542").with_values(
        nose_length_m=0.45, tail_length_m=0.9, nose_exponent=2.0, tail_angle_deg=15.0,
        K_M_kg_per_rad=-60.0, flooded_volume_l=0.0, min_pitch_deg=0.0))
    coarse = make_optimizer(sg542, "speed", intervals=100, degree=1)
    failed = coarse.solve(q=coarse.problem_values(depth=1000.0))
    assert failed.status == "verification_failed" and failed.resim_final_error > 5.0
    first_degree_1 = RefinementPolicy(default_degree=1)
    res, opt = solve_cycle(sg542, "speed", {"depth": 1000.0}, intervals=100,
                           policy=first_degree_1)
    assert res.ok, res.message
    assert opt.method.degree == ocp.FALLBACK_DEGREE
    assert res.resim_final_error < 0.1 and res.iterations > failed.iterations
    # a degree the user chose is kept, and its failure reported
    res1, opt1 = solve_cycle(sg542, "speed", {"depth": 1000.0}, intervals=100, degree=1)
    assert res1.status == "verification_failed" and opt1.method.degree == 1
    # the cycles continued from the speed optimum too: the energy cycle at 0.55 kn fails at
    # degree 1 (a path constraint re-simulated 29 % beyond its limit) and passes at degree 3
    # (0.4 m of 10 m; at 0.8 kn degree 1 passes since the depth band's check is relative to
    # the band's span; at 0.6 kn degree 3 passes too, after 321 iterations against 66: the
    # claim is the fallback's, not the speed's)
    q = {"depth": 1000.0, "target_speed": kn_to_mps(0.55)}
    e1, _ = solve_cycle(sg542, "energy", q, intervals=100, degree=1)
    assert e1.status == "verification_failed"
    e, eopt = solve_cycle(sg542, "energy", q, intervals=100, policy=first_degree_1)
    assert e.ok and eopt.method.degree == ocp.FALLBACK_DEGREE, e.message
    assert mps_to_kn(e.mean_horizontal_speed) == pytest.approx(0.55, abs=1e-4)


def test_failed_check_is_solved_again_on_a_finer_grid(kiost, legacy_regularisation):
    """KIOST's 300 m cycle on 10 intervals at degree 2 misses the CVODES re-simulation
    (about 1.5 m against its tolerance, 1 m or 1e-3 of the distance). With the grid left
    free it is solved again on GRID_REFINEMENT x 10 intervals, from the coarse cycle, and
    gives the cycle a cold solve on that grid finds; a grid the caller fixed is kept; when
    every attempt fails, the message names them."""
    from glider_ocp.app.cli import build_parser
    from glider_ocp.app.commands.optimize import run as optimize
    from glider_ocp.errors import InfeasibleError
    from glider_ocp.ocp import RefinementPolicy

    q = {"depth": 300.0}
    coarse, _ = solve_cycle(kiost, "speed", q, intervals=10, degree=2)
    assert coarse.status == "verification_failed" and coarse.resim_final_error > 1.0
    res, opt = solve_cycle(kiost, "speed", q, intervals=10, degree=2, refine_grid=True)
    assert res.ok, res.message
    assert opt.method.intervals == 20 and opt.method.degree == 2
    assert res.iterations > coarse.iterations and res.resim_final_error < 1.0
    cold = make_optimizer(kiost, "speed", intervals=20, degree=2)
    ref = cold.solve(q=cold.problem_values(depth=300.0))
    assert ref.ok
    assert res.mean_horizontal_speed == pytest.approx(ref.mean_horizontal_speed, rel=1e-6)
    bad, _ = solve_cycle(kiost, "speed", {"depth": 400.0}, intervals=20, degree=1,
                         refine_grid=True)
    assert bad.status == "verification_failed"
    assert "tried 20 intervals at degree 1, 40 intervals at degree 1" in bad.message
    # the command: without --intervals the grid is free, and the JSON names the one solved
    policy = RefinementPolicy(default_intervals=10)
    out = optimize(build_parser().parse_args(["optimize", "--depth", "300", "--degree", "2"]),
                   policy)
    assert out["intervals"] == 20 and out["status"] == "ok"
    with pytest.raises(InfeasibleError) as e:
        optimize(build_parser().parse_args(["optimize", "--depth", "300", "--degree", "2",
                                            "--intervals", "10"]), policy)
    out = e.value.result
    assert out["intervals"] == 10 and out["status"] == "verification_failed"


def test_a_failed_refinement_step_does_not_end_the_chain(kiost, monkeypatch,
                                                       legacy_regularisation):
    """When the fall-back degree's solve fails outright (forced here), the finer grid still
    starts from the last cycle that flew, and the attempts' iterations add up."""
    import glider_ocp.ocp as ocp

    real = ocp.CycleOptimizer.solve

    def solve(self, *args, **kwargs):
        if self.method.intervals == 10 and self.method.degree == ocp.FALLBACK_DEGREE:
            return ocp.CycleResult("solver_failed", self.problem.objective, message="forced",
                                   iterations=7)
        return real(self, *args, **kwargs)

    monkeypatch.setattr(ocp.CycleOptimizer, "solve", solve)
    coarse, _ = solve_cycle(kiost, "speed", {"depth": 300.0}, intervals=10)
    assert coarse.status == "verification_failed" and "forced" in coarse.message
    res, opt = solve_cycle(kiost, "speed", {"depth": 300.0}, intervals=10, refine_grid=True)
    assert res.ok, res.message
    assert opt.method.intervals == 20 and res.iterations > coarse.iterations


def test_time_budget_no_cycle_keeps_is_diagnosed(kiost, legacy_regularisation):
    """A range (or speed) request whose time budget no cycle keeps gives the fastest cycle
    without the budget as the schedule known to fly, with the budgets it needs; within a
    budget the fastest cycle keeps, the answer is that cycle."""
    q = {"depth": 250.0, "energy_budget": 1e4}
    ref, _ = solve_cycle(kiost, "speed", {"depth": 250.0}, intervals=20)
    assert ref.ok and ref.cycle_time > 400.0
    for objective in ("range", "speed"):
        res, _ = solve_cycle(kiost, objective, {**q, "time_budget": 400.0}, intervals=20)
        assert res.status == "infeasible"
        assert f"--time-budget-s {math.ceil(ref.cycle_time)}" in res.message, res.message
        assert f"takes {ref.cycle_time:.0f} s" in res.message
    kept, _ = solve_cycle(kiost, "speed", {"depth": 250.0, "time_budget": 2 * ref.cycle_time},
                          intervals=20)
    assert kept.ok and kept.cycle_time == pytest.approx(ref.cycle_time, rel=1e-9)
    # the fastest cycle breaks the budget (and, on 10 intervals at 300 m, the re-simulation
    # check too): the answer is the cycle within the budget, both solves counted
    free, _ = solve_cycle(kiost, "speed", {"depth": 300.0}, intervals=10, degree=2)
    assert free.status == "verification_failed" and free.cycle_time > 1189.0
    res, _ = solve_cycle(kiost, "speed", {"depth": 300.0, "time_budget": 1189.0},
                         intervals=10, degree=2)
    assert res.X.size and res.cycle_time <= 1189.0 * (1 + 1e-6)
    assert res.iterations > free.iterations


@pytest.mark.parametrize("objective", ["sizing", "energy"])
def test_a_solve_that_does_not_converge_is_not_called_infeasible(objective):
    """A sizing or energy solve that fails without IPOPT finding the problem infeasible is
    reported as not converged, with what the steady glide says of the target (here it is
    reachable: 0.8 kn against Seaglider's 0.90 kn), never as "no capacity holds it"."""
    from glider_ocp.ocp import CycleResult, diagnose_cycle

    sg542 = GliderModel(load_vehicle("seaglider_sg542"))
    q = make_optimizer(sg542, "speed", intervals=10).problem_values(
        depth=1000.0, target_speed=kn_to_mps(0.8))
    failed = CycleResult("solver_failed", objective, message="Maximum_Iterations_Exceeded")
    msg = diagnose_cycle(CycleProblem(sg542, objective, "6dof"), failed, sg542.p0, q)
    assert "(Maximum_Iterations_Exceeded)" in msg and "--model 3dof" in msg
    assert "out of reach" not in msg and "no bladder capacity" not in msg
    if objective == "energy":
        assert "did not converge" in msg and "steady dives and climbs both reach it" in msg
    else:  # with the capacity free, as sizing has it: the steady dive's ballast
        dive = SteadyGlide(sg542).min_ballast(kn_to_mps(0.8), 1.0)
        assert dive.ok
        assert f"a steady dive holds it with {abs(dive.x['m0']):.3g} kg" in msg
    # a sizing that IPOPT finds infeasible for a speed a steady dive holds: not "no capacity"
    infeasible = CycleResult("infeasible", "sizing", message="Infeasible_Problem_Detected")
    msg = diagnose_cycle(CycleProblem(sg542, "sizing"), infeasible, sg542.p0, q)
    assert "no sizing cycle found" in msg and "--time-budget-s" in msg


def test_speed_result_of_another_problem_is_not_reused(kiost):
    """solve_cycle(speed_result=...) takes the given speed cycle only for the same vehicle
    parameters, depth band, grid and model; otherwise it solves its own."""
    q = {"depth": 150.0, "target_speed": kn_to_mps(1.5)}
    other, _ = solve_cycle(kiost, "speed", {"depth": 250.0}, intervals=40)
    res, _ = solve_cycle(kiost, "energy", q, intervals=40, speed_result=other)
    ref, _ = solve_cycle(kiost, "energy", q, intervals=40)
    assert res.ok and ref.ok
    assert res.energy == pytest.approx(ref.energy, rel=1e-6)


def test_energy_cycle_faster_than_the_dive_alone():
    """Seaglider's neutral point is off the bladder's middle: its climb glides faster than
    its dive, and a cycle may average more than the best steady dive (1.0 kn > 0.90 kn)."""
    sg542 = GliderModel(load_vehicle("seaglider_sg542"))
    dive, climb = (SteadyGlide(sg542).max_speed(d) for d in (1.0, -1.0))
    assert dive.horizontal_speed < kn_to_mps(1.0) < climb.horizontal_speed
    res, _ = solve_cycle(sg542, "energy", {"depth": 250.0, "target_speed": kn_to_mps(1.0)},
                         intervals=N)
    assert res.ok, res.message
    assert mps_to_kn(res.mean_horizontal_speed) == pytest.approx(1.0, abs=1e-4)


def test_unreachable_mean_speed_is_diagnosed(kiost):
    res, _ = solve_cycle(kiost, "energy", {"depth": 250.0, "target_speed": kn_to_mps(2.0)},
                         intervals=N)
    assert res.status == "infeasible"
    assert "out of reach" in res.message
    assert "fastest cycle reaches a mean of 1.7" in res.message
    assert "cycle_time_s" not in res.to_dict()


def test_bad_requests(kiost):
    opt = make_optimizer(kiost, "speed", intervals=20)
    with pytest.raises(InputError, match=r"^depth 500: must be between"):
        opt.problem_values(depth=500.0)
    with pytest.raises(InputError, match=r"^intervals 21"):
        make_optimizer(kiost, "speed", intervals=21)


def test_cli_optimize_exit_codes(capsys, tmp_path):
    code = main(["optimize", "--intervals", "21", "--json"])
    assert code == 2
    capsys.readouterr()
    code = main(["optimize", "--depth", "-5", "--json"])
    assert code == 2
    capsys.readouterr()
    code = main(["optimize", "--objective", "energy", "--target-speed-kn", "2.5",
                 "--intervals", "40", "--json"])
    out, err = capsys.readouterr()
    assert code == 3
    assert json.loads(out)["status"] == "infeasible"
    assert "Traceback" not in err


def test_shooting_and_collocation_agree(fast_vehicle):
    """RK4 multiple shooting and Legendre collocation reach the same optimum (0.5 %).

    The cycle NLP has several local optima (slow and fast turns); collocation is started
    from the shooting optimum so that both discretisations are compared in one basin.
    """
    s = make_optimizer(fast_vehicle, "speed", method="shooting", intervals=60, depth_hint=100.0)
    q = s.problem_values(depth=100.0)
    rs = s.solve(None, q)
    assert rs.ok, rs.message
    c = make_optimizer(fast_vehicle, "speed", method="collocation", intervals=60)
    rc = c.solve(None, q, start=rs)
    assert rc.ok, rc.message
    assert rc.objective_value == pytest.approx(rs.objective_value, rel=5e-3)
    assert rc.cycle_time == pytest.approx(rs.cycle_time, rel=5e-3)


def test_range_cycle_goes_farther_on_its_budget(speed_cycle, kiost):
    """With 10 kJ and an hour per cycle, the range cycle beats the fastest one's distance
    twice over on the actuators alone (no hotel load, no surfacing); with the whole vehicle's
    consumers on the same budget it goes less far, and its parts add up to the budget."""
    q = {"depth": 250.0, "energy_budget": 1e4, "time_budget": 3600.0}
    pump_only = kiost.pvec(hotel_power=0.0, surface_time=0.0, valve_energy=0.0)
    res, _ = solve_cycle(kiost, "range", q, intervals=N, p=pump_only)
    assert res.ok, res.message
    assert res.energy == pytest.approx(1e4, rel=1e-5)       # the budget binds
    assert res.cycle_time <= 3600.0 * (1 + 1e-6)
    _, fastest = speed_cycle
    assert res.distance > 2 * fastest.distance
    whole, _ = solve_cycle(kiost, "range", q, intervals=N)
    assert whole.ok, whole.message
    v = kiost.values
    assert whole.energy_parts["surface"] == pytest.approx(
        (v["hotel_power"] + v["surface_power"]) * v["surface_time"])
    assert whole.energy_parts["hotel"] == pytest.approx(v["hotel_power"] * whole.cycle_time)
    assert sum(whole.energy_parts.values()) == pytest.approx(1e4, rel=1e-5)
    assert whole.distance < res.distance


def test_sizing_matches_the_steady_requirement(kiost):
    """The least bladder for 1.5 kn on the straight legs, verified by CVODES, is close to
    twice the steady glide's ballast for that speed (the legs are nearly steady)."""
    res, _ = solve_cycle(kiost, "sizing", {"depth": 250.0, "target_speed": kn_to_mps(1.5)},
                         intervals=N)
    assert res.ok, res.message
    steady = SteadyGlide(kiost).min_ballast(kn_to_mps(1.5))
    need = 2 * steady.x["m0"] / kiost.values["rho"]
    assert res.capacity == pytest.approx(need, rel=0.1)
    d = res.to_dict()
    assert d["pump_flow_ccs"] <= kiost.values["pump_flow"] * 1e6 * (1 + 1e-6)
    assert d["bladder_capacity_l"] == pytest.approx(1000 * res.capacity)


def test_ipopt_presets_are_the_former_option_dicts(kiost):
    """The cold, fall-back and warm solvers take the solvers presets, with the values of the
    option dicts they replace (the dict form of ipopt_options still laid over each)."""
    from glider_ocp import solvers
    from glider_ocp.ocp import COLD_OPTIONS, IPOPT_OPTIONS

    base = {"print_time": False, "error_on_fail": False, "show_eval_warnings": False,
            "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-7,
            "ipopt.acceptable_tol": 1e-5, "ipopt.acceptable_iter": 8,
            "ipopt.max_iter": 600, "ipopt.linear_solver": "mumps",
            "ipopt.mumps_scaling": 0, "ipopt.honor_original_bounds": "yes"}
    cold = {"ipopt.mu_strategy": "adaptive",
            "ipopt.adaptive_mu_globalization": "never-monotone-mode",
            "ipopt.max_iter": 80, "ipopt.max_wall_time": 30.0}
    fallback = {"ipopt.mu_strategy": "monotone", "ipopt.mumps_scaling": 1,
                "ipopt.max_wall_time": 120.0}
    warm = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6,
            "ipopt.mu_strategy": "adaptive",
            "ipopt.warm_start_bound_push": 1e-9, "ipopt.warm_start_mult_bound_push": 1e-9,
            "ipopt.warm_start_slack_bound_push": 1e-9,
            "ipopt.linear_solver": "mumps", "ipopt.mumps_scaling": 1,
            "ipopt.max_wall_time": 30.0}
    assert solvers.OCP_BASE.options() == base == IPOPT_OPTIONS
    assert solvers.COLD.options() == {**base, **cold} == {**IPOPT_OPTIONS, **COLD_OPTIONS}
    assert solvers.FALLBACK.options() == {**base, **fallback}
    assert solvers.WARM.options() == {**base, **warm}
    opt = CycleOptimizer(CycleProblem(kiost), Collocation(10),
                         ipopt_options={"ipopt.max_iter": 5})
    so = opt.solver_options
    assert so["cold"] == {**base, **cold, "ipopt.max_iter": 5}
    assert so["fallback"] == {**base, **fallback, "ipopt.max_iter": 5}
    assert so["warm"] == {**base, **warm, "ipopt.max_iter": 5}
    fixed = CycleOptimizer(CycleProblem(kiost), Collocation(10),
                           ipopt_options={"ipopt.mu_strategy": "monotone"})
    assert fixed.solver_options["fallback"] is None
    preset = CycleOptimizer(CycleProblem(kiost), Collocation(10), ipopt_options=solvers.FALLBACK)
    assert preset.solver_options["cold"] == {**base, **fallback}
    assert preset.solver_options["fallback"] is None


def test_refinement_policy():
    """refinement_steps is the default policy's steps; a policy's fields replace the
    module defaults."""
    assert refinement_steps("collocation", 100, None, False) == [(100, 3)]
    assert refinement_steps("collocation", 100, None, True) == [(100, 3), (200, 3)]
    assert refinement_steps("collocation", 100, 2, True) == [(200, 2)]
    # implicit shooting's step is the collocation stage of its degree (DEGREE_METHODS)
    assert refinement_steps("shooting", 100, None, True) == [(100, 3), (200, 3)]
    assert refinement_steps("shooting", 100, None, False) == [(100, 3)]
    assert refinement_steps("shooting", 100, 2, True) == [(200, 2)]
    policy = RefinementPolicy(fallback_degree=4, grid_refinement=3, refine_grid=True)
    assert policy.steps("collocation", 20, None) == [(20, 4), (60, 4)]


def test_solve_with_fallback_counts_both_attempts():
    """A cold attempt that does not succeed is repeated by the fall-back from the same start;
    iterations add up; a success needs no fall-back."""
    import casadi as ca

    from glider_ocp.solvers import QUIET, solve_with_fallback

    x = ca.SX.sym("x", 2)
    nlp = {"x": x, "f": (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2}
    short = ca.nlpsol("short", "ipopt", nlp, QUIET.options(**{"ipopt.max_iter": 2}))
    full = ca.nlpsol("full", "ipopt", nlp, QUIET.options())
    run = solve_with_fallback(short, full, x0=[-1.2, 1.0])
    assert run.success and run.fell_back
    assert run.iterations == 2 + full.stats()["iter_count"] and run.wall_time > 0
    np.testing.assert_allclose(np.array(run.sol["x"]).ravel(), [1.0, 1.0], atol=1e-6)
    alone = solve_with_fallback(full, short, x0=[-1.2, 1.0])
    assert alone.success and not alone.fell_back
    failed = solve_with_fallback(short, None, x0=[-1.2, 1.0])
    assert not failed.success and failed.iterations == 2


def test_energy_with_its_defaults_flies_and_says_what_it_asked(kiost):
    """--objective energy without a target speed holds 90 % of the fastest cycle's mean (the
    design speed, 2 kn, is beyond any cycle's mean: it failed with its own defaults), and the
    JSON's request names the target used."""
    from glider_ocp.ocp.strategy import ENERGY_SPEED_FRACTION

    fast, _ = solve_cycle(kiost, "speed", {"depth": 150.0}, intervals=40)
    res, _ = solve_cycle(kiost, "energy", {"depth": 150.0}, intervals=40)
    assert fast.ok and res.ok, res.message
    want = ENERGY_SPEED_FRACTION * fast.mean_horizontal_speed
    assert res.mean_horizontal_speed == pytest.approx(want, rel=1e-4)
    assert res.to_dict()["request"]["target_speed_kn"] == pytest.approx(mps_to_kn(want))
    assert res.energy < fast.energy  # slower, cheaper
