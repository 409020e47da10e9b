"""Co-design (glider_ocp.design): the symbolic estimates against the numeric ones, the map
at the start against the vehicle itself, the designed vehicle against the optimize path on
its own, and the design derivatives against finite differences of re-solves."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from glider_ocp.app.cli import main
from glider_ocp.design import (
    CoDesign,
    DesignMap,
    DesignSpace,
    MassModel,
    designed_vehicle,
    estimates,
)
from glider_ocp.design.study import assumption_sensitivity
from glider_ocp.geometry import MyringHull
from glider_ocp.hydro import estimate_added_mass, estimate_quadratic, lamb_factors
from glider_ocp.model import GliderModel
from glider_ocp.units import kn_to_mps
from glider_ocp.vehicle import builtin_vehicles, load_vehicle

#: A small co-design for the tests: three decisions, a coarse grid.
VARY = ("battery_energy_wh", "wing_area_m2", "pump_max_power_w")
N = 40


@pytest.mark.parametrize("name", builtin_vehicles())
def test_symbolic_estimates_differentiate_as_the_vehicle_files_do(name):
    """The geometry estimates are written once (hydro: floats or CasADi); their exact
    derivatives in the hull length, the diameter and the wing area, through a symbolic
    Myring hull, equal central finite differences of the estimates the vehicle files
    themselves get (estimate_added_mass, estimate_quadratic on edited files)."""
    import casadi as ca

    from glider_ocp.hydro import added_mass, lift_and_induced_drag

    v = load_vehicle(name)
    s = v.si
    x = ca.SX.sym("x", 3)  # length, diameter, wing area
    hull = MyringHull(x[0], x[1], s["nose_length"], s["tail_length"], s["nose_exponent"],
                      s["tail_angle"], s["nose_offset"], s["tail_offset"])
    am = added_mass(hull, s["rho"], s["wing_span"], x[2])
    kq = lift_and_induced_drag(s["rho"], x[1], s["wing_span"], x[2], s["wing_sweep"])
    keys = ("added_mass_x", "added_mass_z", "added_inertia_yy")
    f = ca.Function("f", [x], [ca.vertcat(*[am[k] for k in keys], kq["K_L"], kq["K_D"])])
    J = np.array(ca.Function("J", [x], [ca.jacobian(f(x), x)])(
        [s["length"], s["diameter"], s["wing_area"]]))
    files = ("length_m", "diameter_m", "wing_area_m2")
    for j, key in enumerate(files):
        h = 1e-4 * v.values[key]

        def est(sign, key=key, h=h):
            w = v.with_values(**{key: v.values[key] + sign * h})
            a, q = estimate_added_mass(w), estimate_quadratic(w)
            return np.array([a[k] for k in keys] + [q["K_L"], q["K_D"]])

        fd = (est(1) - est(-1)) / (2 * h)
        np.testing.assert_allclose(J[:, j], fd, rtol=2e-5, atol=1e-9, err_msg=key)
    # and lamb_factors keeps Lamb's table value of a 10:1 spheroid (k1 = 0.0207)
    assert lamb_factors(10.0, 1.0)[0] == pytest.approx(0.0207, abs=5e-5)


def test_parasitic_drag_estimate_is_near_the_papers_reading():
    """The friction and form-factor estimate of the KIOST hull and wings at 1 m/s, by hand:
    ITTC-57 C_F at Re = 1 x 2.2 / 1.19e-6 and at the 0.110 m mean chord, Hoerner's form
    factor at d/l = 0.127; 5.5 kg/m against the paper's CFD 5.4 kg/m."""
    v = load_vehicle("kiost_ug400")
    s = v.si
    kd0 = float(estimates.parasitic_drag(MyringHull.from_vehicle(v), s["rho"], 1.0,
                                         s["wing_area"], s["wing_span"]))
    cf_h = 0.075 / (math.log10(2.2 / 1.19e-6) - 2) ** 2
    ld = 0.28 / 2.2
    cf_w = 0.075 / (math.log10(0.16 / 1.45 / 1.19e-6) - 2) ** 2
    wet = float(MyringHull.from_vehicle(v).wetted_area())
    hand = 0.5 * 1025 * (cf_h * (1 + 1.5 * ld**1.5 + 7 * ld**3) * wet + cf_w * 1.24 * 0.32)
    assert kd0 == pytest.approx(hand, rel=1e-12)
    assert kd0 == pytest.approx(5.4, rel=0.05)


def test_pressure_hull_wall_by_hand():
    """Buckling of a long unstiffened aluminium cylinder governs at 400 m: t/d =
    (1.5 rho g 400 (1 - 0.33^2) / (2 68.9 GPa))^(1/3) = 0.0339; hoop yield would need 0.011."""
    p = 1.5 * 1025 * 9.80665 * 400
    assert MassModel().wall_thickness_ratio(1025, 400) == pytest.approx(
        (p * (1 - 0.33**2) / (2 * 68.9e9)) ** (1 / 3), rel=1e-12)
    assert p / (2 * 276e6) < 0.012


def test_the_map_at_the_start_is_the_starting_vehicle():
    """Every parameter the design map writes equals the vehicle's own at the start, and the
    parts add up to the vehicle's mass with no trim lead."""
    m = GliderModel(load_vehicle("kiost_ug400"))
    dm = DesignMap(m)
    np.testing.assert_allclose(dm.p(dm.d0), m.p0, rtol=1e-12, atol=1e-14)
    fig = dm.figure_values(dm.d0)
    parts = sum(fig[k] for k in ("shell_mass_kg", "ends_mass_kg", "wings_mass_kg",
                                 "battery_mass_kg", "engine_mass_kg", "moving_mass_kg",
                                 "payload_kg"))
    assert parts == pytest.approx(108.0, rel=1e-12)
    assert fig["trim_lead_kg"] == pytest.approx(0.0, abs=1e-9)
    # by hand: the 0.9 m mid-body of 0.28 m with two flat caps, wall t = 0.0339 d
    t = MassModel().wall_thickness_ratio(1025.0, 400.0) * 0.28
    shell = 2700 * (math.pi * 0.28 * t * 0.9 + 2 * math.pi * 0.28**2 / 4 * t)
    assert fig["shell_mass_kg"] == pytest.approx(shell, rel=1e-12)
    assert fig["battery_mass_kg"] == pytest.approx(1500 / 190, rel=1e-12)
    assert fig["engine_mass_kg"] == pytest.approx(3 + 1.5 * 4 + 0.1 * 20, rel=1e-12)


@pytest.fixture(scope="module")
def small():
    """A three-decision range co-design of the KIOST glider at 1.5 kn, 250 m, 40 intervals,
    without a least pitch (``min_pitch_deg`` 0: the file's 15 deg binds this slow cycle's
    legs node by node, and the +-h re-solves of the gradient test then land on neighbouring
    active sets, their central difference off by 10-20 %)."""
    m = GliderModel(load_vehicle("kiost_ug400").with_values(min_pitch_deg=0.0))
    cd = CoDesign(m, "range", DesignSpace(vary=VARY), intervals=N)
    q = cd.problem_values(250.0, 3.0, kn_to_mps(1.5))
    res = cd.solve(q, check=False)
    assert res.ok, res.message
    return cd, q, res


def test_the_designed_vehicle_reproduces_the_codesign_through_optimize(small, tmp_path, capsys):
    """The designed vehicle written as a file, run through ``glider-ocp optimize`` on its
    own, gives the co-design's cycle and objective within 1 %; it beats the start."""
    cd, _q, res = small
    from glider_ocp.design import vehicle_text

    path = tmp_path / "designed.toml"
    path.write_text(vehicle_text(cd, res, "designed"))
    assert main(["optimize", "--vehicle", str(path), "--objective", "energy",
                 "--target-speed-kn", "1.5", "--depth", "250", "--intervals", str(N),
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "ok"
    veh = designed_vehicle(cd, res)
    rng = (veh.si["battery_energy"] * veh.si["battery_usable_fraction"]
           / out["energy_per_km_j"])
    assert rng == pytest.approx(res.objective_value, rel=0.01)
    assert out["energy_j"] == pytest.approx(res.cycle.energy, rel=0.01)
    assert out["cycle_time_s"] == pytest.approx(res.cycle.cycle_time, rel=0.01)
    assert res.objective_value > res.baseline_objective_value
    # and through `endurance`: its optimal cycle at the design's speed gives the same range
    assert main(["endurance", "--vehicle", str(path), "--depth", "250", "--cycle-speeds-kn",
                 "1.5", "--json"]) == 0
    cyc = json.loads(capsys.readouterr().out)["optimal_cycles"]
    assert cyc["status"] == "ok"
    assert cyc["range_km"] == pytest.approx(res.objective_value, rel=0.01)


def test_design_gradient_against_finite_differences_of_resolves(small):
    """The exact gradient of the optimal cycle's objective in two decisions at a fixed
    design (the multipliers of the decisions held fixed) against central differences of
    cycle re-solves at the design moved by +-h. The design: the start with 10 % less battery
    (0.8 kg of trim lead, so that the design's own limits hold on both sides)."""
    cd, q, res = small
    d0 = cd.map.d0 * np.array([0.9, 1.0, 1.0])
    f0, grad = cd.reduced_gradient(q, d0, res.sol)
    h = 1e-3
    for i in (0, 1):  # battery energy, wing area
        e = np.zeros_like(d0)
        e[i] = h
        fp, _ = cd.reduced_gradient(q, d0 + e, res.sol)
        fm, _ = cd.reduced_gradient(q, d0 - e, res.sol)
        fd = (fp - fm) / (2 * h)
        assert grad[i] == pytest.approx(fd, rel=2e-3, abs=1e-6 * abs(f0)), cd.map.names[i]
    assert grad[0] < 0  # more battery: more range (f ~ 1/range)


def test_assumption_sensitivity_against_resolves(small):
    """d(range)/d(payload mass) from the KKT machinery against re-solved co-designs at the
    payload +-0.2 kg."""
    cd, q, res = small
    s = assumption_sensitivity(cd, res)
    assert s.status == "ok", s.message
    th = cd.map.theta0.copy()
    vals = []
    for sign in (1, -1):
        t = th.copy()
        t[0] += sign * 0.2
        sol = cd.solve_nlp(q, res.sol["x"], t, {"lam_x": res.sol["lam_x"],
                                                "lam_g": res.sol["lam_g"]})
        assert sol["ok"]
        vals.append(cd.objective_from_f(sol["f"]))
    fd = (vals[0] - vals[1]) / 0.4
    assert s.objective["payload_mass"] == pytest.approx(fd, rel=1e-2)
    assert s.objective["payload_mass"] < 0  # a heavier payload leaves less for batteries


@pytest.mark.parametrize("argv", [["--vary", "bogus"], ["--bounds", "length_m=3"],
                                  ["--bounds", "length_m=2:1"], ["--pareto", "1"],
                                  ["--intervals", "7"], ["--objective", "range",
                                                         "--vary", ""]])
def test_bad_design_requests_exit_2_with_one_line(argv, capsys):
    assert main(["design", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err


def test_design_command_writes_the_vehicle_the_table_and_the_front(tmp_path, capsys):
    """``glider-ocp design --pareto 3 --out``: the JSON's public keys, the designed vehicle
    file (it loads as any vehicle, its values the JSON's), the comparison table (every
    decision, the objective, mass and displacement) and the front, in order of speed."""
    import csv

    out = tmp_path / "d"
    assert main(["design", "--objective", "range", "--target-speed-kn", "1.5",
                 "--vary", "battery_energy_wh,wing_area_m2", "--bounds",
                 "wing_area_m2=0.1:0.2", "--intervals", "20", "--pareto", "3",
                 "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("status", "objective", "objective_value", "baseline_objective_value",
                "design", "vehicle_file", "pareto"):
        assert key in d, key
    assert d["status"] == "ok" and d["objective"] == "range"
    assert set(d["design"]) == {"battery_energy_wh", "wing_area_m2"}
    for v in d["design"].values():
        assert {"value", "unit", "at_bound"} <= set(v)
    assert d["design"]["wing_area_m2"]["lower"] == 0.1
    veh = load_vehicle(d["vehicle_file"])
    for k, v in d["design"].items():
        assert veh.values[k] == pytest.approx(v["value"], rel=1e-12)
    assert "designed" in (out / "kiost_ug400_designed.toml").read_text()
    rows = {r["quantity"]: r for r in csv.DictReader((out / "comparison.csv").open())}
    for k in ("objective_range", "battery_energy_wh", "wing_area_m2", "mass_kg",
              "displaced_volume_m3"):
        assert k in rows, k
    assert float(rows["objective_range"]["designed"]) == pytest.approx(d["objective_value"])
    assert len(d["pareto"]) == 3
    ok = [p for p in d["pareto"] if p["status"] == "ok"]
    assert len(ok) >= 2
    speeds = [p["speed_kn"] for p in ok]
    ranges = [p["range_km"] for p in ok]
    assert speeds == sorted(speeds) and ranges == sorted(ranges, reverse=True)
    assert (out / "pareto.csv").exists() and (out / "pareto.png").exists()


@pytest.mark.parametrize("objective, better", [("energy_per_km", -1), ("speed", 1)])
def test_other_objectives_reproduce_through_the_optimize_path(objective, better):
    """energy_per_km and speed co-designs (two decisions, 20 intervals): the designed vehicle
    solved on its own reproduces the objective within 1 % (status ok), and it is no worse
    than the starting vehicle's own optimum."""
    m = GliderModel(load_vehicle("kiost_ug400"))
    cd = CoDesign(m, objective, DesignSpace(vary=("wing_area_m2", "pump_max_power_w")),
                  intervals=20)
    res = cd.solve(cd.problem_values(250.0, 3.0, kn_to_mps(1.5)))
    assert res.ok, res.message
    assert res.check_objective_value == pytest.approx(res.objective_value, rel=0.01)
    assert better * (res.objective_value - res.baseline_objective_value) >= \
        -1e-6 * abs(res.baseline_objective_value)


def test_a_target_beyond_every_design_is_refused_before_any_cycle(monkeypatch):
    """Issue 26/28: a mean speed beyond what any design within the bounds glides steadily is
    refused at once (no cycle solved, no co-design NLP built), naming the bound and what
    would work. The bound is an upper bound: the starting vehicle (within the bounds) glides
    no faster, and its fastest cycle averages less."""
    from glider_ocp.design import codesign
    from glider_ocp.steady import SteadyGlide

    m = GliderModel(load_vehicle("kiost_ug400"))
    cd = CoDesign(m, "range", DesignSpace(vary=VARY), intervals=N)

    def no_cycle(*a, **k):
        raise AssertionError("a cycle was solved")

    monkeypatch.setattr(codesign, "solve_cycle", no_cycle)
    res = cd.solve(cd.problem_values(250.0, 3.0, kn_to_mps(20.0)))
    assert res.status == "infeasible" and "try a target below" in res.message
    assert not cd.__dict__.get("_built"), "the co-design NLP was built"
    bound, at = cd.speed_bound()
    assert set(at) == set(VARY)
    assert bound >= SteadyGlide(m).max_speed(1.0).horizontal_speed * (1 - 1e-6)
    from glider_ocp.units import mps_to_kn

    assert f"{mps_to_kn(bound):.2f} kn" in res.message


def test_the_front_plot_marks_every_failed_point():
    """A Pareto point that failed is drawn (a marked line at its target speed, named in the
    legend), not left out of pareto.png."""
    from glider_ocp.app.plots import new_axes, plot_design_pareto
    from glider_ocp.design.study import ParetoPoint

    pts = [ParetoPoint(1.2, "ok", 1.2, 900.0, 800.0), ParetoPoint(1.6, "solver_failed"),
           ParetoPoint(2.0, "ok", 2.0, 500.0, 400.0), ParetoPoint(2.4, "incomplete")]
    _, ax = new_axes(size=(4, 3))
    ax = plot_design_pareto(ax, pts)
    xs = sorted(round(float(line.get_xdata()[0]), 6) for line in ax.get_lines()
                if line.get_linestyle() == ":")
    assert xs == [1.6, 2.4]
    assert "failed point (target speed)" in [t.get_text() for t in ax.get_legend().get_texts()]
    assert {"solver_failed", "incomplete"} <= {t.get_text() for t in ax.texts}


@pytest.fixture(scope="module")
def reach():
    """The fastest design found (issue 28 target 3) of a three-decision range co-design of
    the KIOST glider at 250 m on 20 intervals, and the co-design itself."""
    m = GliderModel(load_vehicle("kiost_ug400"))
    cd = CoDesign(m, "range", DesignSpace(vary=VARY), intervals=20)
    q = cd.problem_values(250.0, 3.0, kn_to_mps(1.5))
    r = cd.reach(q)
    assert r.ok, r.message
    return m, cd, q, r


def test_the_reach_is_a_design_and_the_refusal_above_what_the_optimiser_finds(reach):
    """The reach's figure is a design's own fastest cycle on the request's grid (the speed
    co-design solved there directly, an independent solve, is not slower), its refusal
    threshold is at or above that optimum, below the steady-glide bound, and above what the
    starting vehicle (within the bounds) flies."""
    m, cd, q, r = reach
    direct = CoDesign(m, "speed", intervals=cd.intervals, design_map=cd.map).solve(
        q, check=False)
    assert direct.ok, direct.message
    v = direct.cycle.mean_horizontal_speed
    assert r.speed <= v * (1 + 1e-4)
    assert r.limit >= v
    assert r.limit < r.steady_bound
    assert r.speed > cd.fastest(q).mean_horizontal_speed
    assert r.margin >= cd.reach_settings.min_margin
    assert set(r.design) == set(VARY)


def test_beyond_the_reach_is_refused_at_once_and_just_under_it_is_solved(reach):
    """A target above the reach's threshold is refused before the co-design NLP is built,
    naming the figure (and that it is the best found, not a bound); a target 2 % under the
    fastest design found is solved, and its cycle holds the target."""
    from glider_ocp.ocp import PROBLEM_PARAMS
    from glider_ocp.units import mps_to_kn

    m, _, q, r = reach
    cd = CoDesign(m, "range", DesignSpace(vary=VARY), intervals=20)
    it = PROBLEM_PARAMS.index("target_speed")
    beyond = q.copy()
    beyond[it] = r.limit * 1.01
    res = cd.solve(beyond)
    assert res.status == "infeasible"
    assert "best found, not a bound" in res.message
    assert f"try a target below {mps_to_kn(r.speed):.2f} kn" in res.message
    assert not cd.__dict__.get("_built"), "the co-design NLP was built"
    assert res.to_dict()["reach"]["mean_speed_kn"] == pytest.approx(mps_to_kn(r.speed))
    under = q.copy()
    under[it] = 0.98 * r.speed
    res = cd.solve(under, check=False)
    assert res.ok, res.message
    assert res.cycle.mean_horizontal_speed >= under[it] * (1 - 1e-6)


def test_the_front_ends_within_the_reach_monotone_and_no_worse_than_the_start(reach):
    """Issue 28 target 5: a front about a target the starting vehicle cannot hold ends
    within the fastest design found, passes through the requested design (reused, not
    solved again), every point solved and re-simulated, speed up and range down along it,
    and each point at least the starting vehicle's own range at its speed (the start is a
    feasible design: an optimum cannot be worse)."""
    from glider_ocp.design.study import front_speeds, pareto_front
    from glider_ocp.ocp import PROBLEM_PARAMS
    from glider_ocp.units import mps_to_kn

    _, cd, q, r = reach
    it = PROBLEM_PARAMS.index("target_speed")
    q0 = q.copy()
    q0[it] = 0.9 * r.speed
    res = cd.solve(q0, check=False)
    assert res.ok, res.message
    speeds, rr = front_speeds(cd, q0, 3)
    assert rr is r
    assert speeds[-1] == pytest.approx(cd.reach_settings.front_fraction * mps_to_kn(r.speed))
    assert mps_to_kn(q0[it]) in list(speeds)
    pts = pareto_front(cd, q0, speeds, start=res)
    assert [p.status for p in pts] == ["ok"] * 3
    assert [p.iterations for p in pts if p.target_speed_kn == mps_to_kn(q0[it])] == [0]
    sp = [p.speed_kn for p in pts]
    rg = [p.range_km for p in pts]
    assert sp == sorted(sp) and rg == sorted(rg, reverse=True)
    for p in pts:
        assert p.speed_kn >= p.target_speed_kn * (1 - 1e-6)
        if math.isfinite(p.baseline_range_km):
            assert p.range_km >= p.baseline_range_km * (1 - 1e-6)


def test_pareto_speeds_keep_their_ends_and_pass_through_the_target():
    from glider_ocp.design.study import pareto_speeds

    assert list(pareto_speeds(2.0, 4)) == pytest.approx([1.2, 1.6, 2.0, 2.4], rel=1e-12)
    s = pareto_speeds(2.0, 3)
    assert list(s) == [pytest.approx(1.2), 2.0, pytest.approx(2.4)]
    s = pareto_speeds(2.0, 4, top_kn=2.3)
    assert s[0] == pytest.approx(1.2) and s[-1] == pytest.approx(2.3) and 2.0 in list(s)
    assert list(s) == sorted(s)
