"""The Chung & Ooi impact suite (validation/checks/chung_ooi/): its closed forms pinned from Test 4's inputs
and textbook formulas, its ODE against them, the core against the references on representative points, and
checks that fail on a wrong reference or a missing engine. Every measurement is printed before it is
asserted."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from edem.cli import main as edem
from edem_validation.checks import chung_ooi as co
from edem_validation.checks.chung_ooi import cases, theory
from edem_validation.runner import Outcome, run_jobs

POINTS = {p.case.name: p for p in co.points()}


def _point(name):
    return POINTS[name]


def test_test4_sliding_limit_and_peak_spin():
    """With Chung & Ooi's Test 4 inputs the rigid disc slides throughout above 28.7° and its spin peaks at
    499 rad/s; rigid_impact agrees on both sides of the limit."""
    t4 = cases.TEST4
    limit = theory.sliding_limit_deg(t4["mu"], t4["e"])
    peak = theory.peak_spin(t4["R"], t4["V"], t4["mu"], t4["e"])
    by_hand = math.degrees(math.atan(3 * 0.092 * 1.98))  # tan θ = 3 μ (1 + e), W_tt/W_nn = 1 + mR²/I = 3
    print(f"limit {limit:.4f}° (by hand {by_hand:.4f}°), peak spin {peak:.3f} rad/s")
    assert round(limit, 1) == 28.7 and abs(limit - by_hand) < 1e-12
    assert round(peak) == 499
    spins = {}
    for deg in (limit - 0.5, limit, limit + 0.5, 20.0, 45.0):
        th = math.radians(deg)
        case = cases.wall_case("t", t4["material"], t4["R"], t4["V"] * math.sin(th), t4["V"] * math.cos(th),
                            t4["e"], t4["mu"], finish=False)
        rigid = theory.rigid_impact(case)
        spins[deg] = -rigid["post"][0][2]
        print(f"θ = {deg:.3f}°: rigid spin {spins[deg]:.3f} rad/s, sliding {rigid['sliding']}")
        assert rigid["sliding"] == (deg > limit + 1e-9)
    assert abs(spins[limit] - peak) < 1e-6 * peak
    assert max(spins.values()) == spins[limit]


def test_normal_closed_form_against_textbook_and_the_ode():
    """Elastic: duration π/ω0 and overlap v0/ω0; damped: the rebound is e (the force-clipped dashpot's
    definition of ζ); the ODE's frictionless contact has the closed form's duration."""
    m, k, v0 = 0.5, 1e7, 2.0
    w0 = math.sqrt(k / m)
    elastic = theory.normal_closed_form(m, k, 1.0, v0)
    print(f"elastic: duration {elastic['duration']:.9g} vs π/ω0 {math.pi / w0:.9g}, overlap "
          f"{elastic['max_overlap']:.9g} vs v0/ω0 {v0 / w0:.9g}")
    assert elastic["duration"] == pytest.approx(math.pi / w0, rel=1e-12)
    assert elastic["max_overlap"] == pytest.approx(v0 / w0, rel=1e-12)
    for e in (*cases.RESTITUTIONS, math.exp(-2.0)):  # and the critical ζ = 1
        closed = theory.normal_closed_form(m, k, e, v0)
        c = 2.0 * closed["zeta"] * math.sqrt(k * m)
        sol = solve_ivp(lambda t, y, c=c: [y[1], -(k * y[0] + c * y[1]) / m], (0.0, 4.0 / w0), [0.0, v0],
                        rtol=1e-12, atol=1e-16, dense_output=True)
        peak = sol.sol(np.linspace(0.0, 4.0 / w0, 100001))[0].max()
        print(f"e = {e:.4f}: rebound {closed['rebound']:.12f}, duration {closed['duration']:.6g} s, zeta "
              f"{closed['zeta']:.4f}, overlap {closed['max_overlap']:.10g} (integrated {peak:.10g})")
        assert closed["rebound"] == pytest.approx(e, abs=1e-9)
        assert closed["max_overlap"] == pytest.approx(peak, rel=1e-8)
    for name in ("co3_e0.1", "co3_e0.5", "co2_al_wall", "co8_normal"):
        point = _point(name)
        expected = theory.theory_of(point)
        ode, closed = expected.values["ODE"], expected.values["closed form"]
        print(f"{name}: ODE duration {ode['duration']:.10g}, closed form {closed['duration']:.10g}; ODE "
              f"rebound {ode['rebound']:.10f}")
        assert ode["duration"] == pytest.approx(closed["duration"], rel=1e-7)
        assert ode["rebound"] == pytest.approx(point.case.contact.restitution, abs=1e-8)


def test_ode_meets_rigid_theory_only_where_it_slides():
    """Above the limit the compliant contact slides throughout and meets rigid theory; below it the
    tangential spring's compliance moves the spin by tens of per cent (the finite-k_t regime)."""
    for name, sliding in (("co4_theta45", True), ("co4_theta60", True), ("co4_theta10", False)):
        expected = theory.theory_of(_point(name))
        ode, rigid = expected.values["ODE"], expected.values["rigid theory"]
        rel = ode["omega"] / rigid["omega"] - 1.0
        print(f"{name}: ω ODE {ode['omega']:.5f}, rigid {rigid['omega']:.5f} ({rel:+.2e}); Ψ2 ODE "
              f"{ode['psi2']:.5f}, rigid {rigid['psi2']:.5f}")
        assert expected.sliding == sliding
        assert (abs(rel) < 1e-4) if sliding else (abs(rel) > 0.2)


CORE_POINTS = ("co1_glass_pair", "co3_e0.3", "co4_theta10", "co4_theta45", "co6_psi3", "co7_psi2",
               "co8_oblique")


@pytest.fixture(scope="module")
def core_outcomes():
    points = [_point(n) for n in CORE_POINTS]
    outcomes = run_jobs(co.jobs(points, ["edem"]), 1)
    return points, {o.job.key: o for o in outcomes}


def test_core_meets_the_references(core_outcomes):
    """The core against the closed form, the ODE and (sliding, Test 4) rigid theory on representative points
    of Tests 1, 3, 4 (both regimes), 6, 7 and 8: every check passes, and each is a real comparison."""
    points, outcomes = core_outcomes
    suite = co.evaluate(points, outcomes, ["edem"])
    for r in suite.rows:
        print(f"{r.case} {r.metric} [{r.engine}]: {r.value!r} vs {r.expected!r} ({r.source}), tolerance "
              f"{r.tolerance.describe() if r.tolerance else '-'}: {r.status}")
    assert suite.rows and all(r.status == "pass" for r in suite.rows)
    assert all(r.tolerance is not None and r.tolerance.atol + r.tolerance.rtol > 0 for r in suite.rows)
    metrics = {(r.case, r.metric) for r in suite.rows}
    assert {("co1_glass_pair", "duration"), ("co1_glass_pair", "max_overlap"), ("co4_theta10", "psi2"),
            ("co4_theta45", "omega (rigid)"), ("co7_psi2", "body0_omega")} <= metrics


def test_a_wrong_reference_fails(core_outcomes, monkeypatch):
    """The same runs against an ODE whose spin is 1 % off, and a closed form whose duration is 1 % long:
    those checks fail (the tolerances are tighter than either error)."""
    points, outcomes = core_outcomes
    real_ode, real_closed = theory.contact_ode, theory.normal_closed_form

    def ode(case, rtol=1e-11):
        out = real_ode(case, rtol)
        out["post"] = [(vx, vy, w * 1.01) for vx, vy, w in out["post"]]
        return out

    def closed(*args):
        return real_closed(*args) | {"duration": real_closed(*args)["duration"] * 1.01}

    monkeypatch.setattr(theory, "contact_ode", ode)
    monkeypatch.setattr(theory, "normal_closed_form", closed)
    suite = co.evaluate(points, outcomes, ["edem"])
    status = {(r.case, r.metric): r for r in suite.rows}
    for key in (("co4_theta10", "omega"), ("co7_psi2", "body0_omega"), ("co1_glass_pair", "duration"),
                ("co3_e0.3", "duration")):
        r = status[key]
        print(f"{key}: {r.value!r} vs wrong {r.expected!r}, tolerance {r.tolerance.describe()}: {r.status}")
        assert r.status == "fail"


def test_a_missing_engine_is_reported_missing_never_passed(core_outcomes):
    """YADE absent: every one of its checks is a "missing" row, none a pass."""
    points, outcomes = core_outcomes
    missing = {}
    for key, o in outcomes.items():
        job = replace(o.job, spec="yade-circle")
        missing[(key[0], "yade-circle")] = Outcome(job, "missing", None, "yade: not installed")
    suite = co.evaluate(points, outcomes | missing, ["edem", "yade-circle"])
    yade = [r for r in suite.rows if r.engine == "yade-circle"]
    print(sorted({r.status for r in yade}), len(yade))
    assert yade and all(r.status == "missing" for r in yade)


def test_validate_runs_the_quick_suite(tmp_path, capsys):
    """``edem validate --quick`` on the suite's cases alone: its rows in results.csv, its section in the
    report, exit 0."""
    status = edem(["validate", "--quick", "--cases", "co[0-9]*", "--engines", "edem,pymunk,analytic",
                   "--workers", "1", "--out", str(tmp_path / "r")])
    out, err = capsys.readouterr()
    print(out, err)
    assert status == 0, err
    csv = (tmp_path / "r" / "results.csv").read_text()
    text = (tmp_path / "r" / "index.md").read_text()
    assert "co4_theta10,psi2,1,edem," in csv and "co1_glass_pair,duration,s,pymunk" in csv
    assert "np.float" not in csv  # plain numbers, as every other row
    assert "## Chung & Ooi impact suite" in text and "28.66°" in text and "498.7 rad/s" in text


def test_the_figures_of_the_full_suite_carry_every_engines_points():
    """The plots' data for the full suite (more than two points of Tests 3, 4 and 5), from made-up
    measurements: each figure gets, per engine, one array per plotted metric as long as its abscissa. A lost
    return once made the Test 3 figure ``None`` and the full validate end in an error after every run."""
    points = co.points()
    engines = ["edem", "pymunk:64"]
    measured = {(p.case.name, e): {"rebound": 0.5, "duration": 1e-4, "psi2": 1.0, "omega": 2.0, "vx": 0.1,
                                   "vy": 0.2, "e_t": 0.3, "spin_norm": 0.4}
                for p in points for e in engines}
    figures = co._figures(co.Suite(list(points), [], measured, engines))
    for name, (_curve, got) in figures.items():
        print(name, {e: {k: len(v) for k, v in d.items()} for e, d in got.items()})
        assert sorted(got) == sorted(engines)
        for data in got.values():
            lengths = {len(np.asarray(v)) for v in data.values()}
            assert len(lengths) == 1 and lengths.pop() > 2
    assert set(figures) == {"oblique", "test4", "restitution"}
