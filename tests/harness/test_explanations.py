"""The explanations behind validation/tolerances.toml, each pinned by a measurement that would change if
the explanation were wrong. Every test prints what it measured before it asserts."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from edem import _guards as guards
from edem import run_engine
from edem._case import load_case
from edem._restitution import clipped_duration, clipped_restitution, damping_ratio
from edem_reference.impact_theory import wall_impact
from edem_validation import compare, derived, metrics
from edem_validation.checks.convergence import CLUMP_STIFFNESS

CASES = Path(__file__).resolve().parents[2] / "validation" / "cases"


def seed(name):
    return load_case(CASES / f"{name}.toml")


def first(case, spec, groups=("impact",)):
    return metrics.extract(case, run_engine(spec, case), groups, closed_form_only=spec == "analytic")


def rel(value, ref):
    return value / ref - 1.0


@pytest.mark.parametrize("name", ["drop_ar20_mu05", "launch_circle"])
def test_cundall_strack_spring_explains_the_friction_offsets(name):
    """With k_t/k_n = 1 the core's post-impact vx is tens of % below rigid Coulomb theory; a stiff tangential
    spring (k_t/k_n = 100) brings it within a few %: the offset is the spring's, not the geometry's."""
    case = derived.first_impact(seed(name))
    rigid = first(case, "analytic")
    soft = first(case, "edem")
    stiff = first(derived.with_kt_ratio(case, 100.0), "edem")
    for m in ("impact1_vx", "impact1_omega"):
        print(f"{name} {m}: rigid {rigid[m]:.4f}, k_t/k_n = 1: {soft[m]:.4f} "
              f"({rel(soft[m], rigid[m]):+.1%}), k_t/k_n = 100: {stiff[m]:.4f} "
              f"({rel(stiff[m], rigid[m]):+.1%})")
    assert rel(soft["impact1_vx"], rigid["impact1_vx"]) < -0.2
    assert abs(rel(stiff["impact1_vx"], rigid["impact1_vx"])) < 0.03
    assert abs(rel(stiff["impact1_omega"], rigid["impact1_omega"])) < 0.03


def test_oblique_collision_offset_is_finite_stiffness():
    """The core's oblique collision is 14% (vx) and 21% (body 1's spin) off rigid theory at k_n = 1e7, and the
    offset falls as k^-1/2: 100 times stiffer, ten times closer."""
    case = seed("collide_oblique")
    rigid = first(case, "analytic", ("collide",))
    errors = {}
    for k in (1e7, 1e9):
        got = first(replace(derived.with_stiffness(case, k), duration=0.01), "edem", ("collide",))
        errors[k] = {m: rel(got[m], rigid[m]) for m in ("body0_vx", "body1_omega")}
        print(f"k_n = {k:.0e}: " + ", ".join(f"{m} {e:+.2%}" for m, e in errors[k].items()))
    for m in ("body0_vx", "body1_omega"):
        assert abs(errors[1e7][m]) > 0.1
        assert abs(errors[1e9][m]) < 0.03
        assert 5 < errors[1e7][m] / errors[1e9][m] < 20   # sqrt(100) = 10


def test_circle_contact_lasts_the_clipped_time_plus_the_overlap_tail():
    """An impact lasts until the overlap is 0; the spring-dashpot's force returns to 0 earlier, after
    2 arccos(ζ)/ω_d; the rest is the tail c/k = 2ζ√(m/k), in which the circle leaves at its rebound speed."""
    case = derived.first_impact(seed("launch_circle"))
    m, k = case.bodies[0].mass, case.contact.stiffness
    zeta = damping_ratio(case.contact.restitution)
    force_time = clipped_duration(zeta, math.sqrt(k / m))
    tail = 2.0 * zeta * math.sqrt(m / k)
    got = first(case, "edem")["impact1_duration"]
    print(f"impact {got * 1e3:.4f} ms; force-clipped {force_time * 1e3:.4f} ms + tail {tail * 1e3:.4f} ms "
          f"= {(force_time + tail) * 1e3:.4f} ms")
    assert got == pytest.approx(force_time + tail, rel=0.02)
    assert got > 1.08 * force_time


def test_pymunk_face_contact_needs_n_squared_sweeps():
    """With the vertices at t_i = 2π(i + ½)/N an even N has an edge at each tip: two vertices touch at once,
    a nearly singular system for pymunk's sequential impulses. At 30 sweeps they are resolved unevenly (a
    spurious spin); the adapter's default N²/4 sweeps converge it; an odd N has a vertex there and no spin."""
    from edem_reference.pymunk_engine import run as pymunk_run

    case = seed("collide_headon")

    def spin(n, iterations=None):
        return pymunk_run(case, n, iterations=iterations).impacts[0]["post"]["omega"]

    spins = {"N = 64, 30 sweeps": spin(64, 30), "N = 64, default (1024)": spin(64),
             "N = 63, 30 sweeps": spin(63, 30), "N = 65, 30 sweeps": spin(65, 30)}
    print("head-on spin of body 0 (rad/s): " + ", ".join(f"{k}: {w:.3g}" for k, w in spins.items()))
    assert abs(spins["N = 64, 30 sweeps"]) > 2.0
    assert abs(spins["N = 64, default (1024)"]) < 0.01
    assert abs(spins["N = 63, 30 sweeps"]) < 1e-9 and abs(spins["N = 65, 30 sweeps"]) < 1e-9


def test_pymunk_applies_newton_restitution_with_coulomb_capped_friction():
    """The launched rectangle's corner impact (initial slip that reverses): pymunk matches Newton's kinematic
    restitution with a Coulomb-capped friction impulse, not Stronge's energetic law of the analytic engine."""
    case = seed("launch_rectangle")
    analytic = run_engine("analytic", case)
    detail = analytic.parameters["first_impact"]
    body, e, mu, t = case.bodies[0], case.contact.restitution, case.contact.friction, detail["t"]
    v = np.array(body.velocity) + np.array(case.gravity) * t
    centre = np.array(body.position) + np.array(body.velocity) * t + 0.5 * np.array(case.gravity) * t * t
    rx, ry = np.array(detail["contact_point"]) - centre
    m, inertia = body.mass, body.inertia
    w_nt = -rx * ry / inertia
    mobility = np.array([[1 / m + ry * ry / inertia, w_nt], [w_nt, 1 / m + rx * rx / inertia]])
    p_t, p_n = np.linalg.solve(mobility, [-v[0], -(1.0 + e) * v[1]])   # stick: slip 0, normal velocity −e v
    if abs(p_t) > mu * p_n:   # slide: the friction impulse capped at μ p_n
        s = math.copysign(1.0, p_t)
        p_n = -(1.0 + e) * v[1] / (mobility[1, 0] * s * mu + mobility[1, 1])
        p_t = s * mu * p_n
    newton = {"impact1_vx": v[0] + p_t / m, "impact1_vy": v[1] + p_n / m,
              "impact1_omega": (rx * p_n - ry * p_t) / inertia}
    stronge = wall_impact(m, inertia, (rx, ry), (0.0, 1.0), v, 0.0, e, mu)
    got = first(case, "pymunk")
    for key, s_value in zip(newton, (stronge.vx, stronge.vy, stronge.omega), strict=True):
        print(f"{key}: pymunk {got[key]:.5f}, Newton + Coulomb {newton[key]:.5f}, Stronge {s_value:.5f}")
        assert got[key] == pytest.approx(newton[key], rel=2e-3)
    assert abs(rel(newton["impact1_vx"], stronge.vx)) > 0.2


def test_translational_dashpot_mass_explains_yades_restitution():
    """A dashpot sized with the translational mass (YADE's) gives the contact e' = 0.746 at a/b = 2, tilt 30°
    (docs/theory.md); the core with damping_mass = "translational" and YADE (9 spheres at k_n = 1e9, where one
    sphere touches) both follow the analytic impact at e', not at e."""
    case = derived.first_impact(seed("drop_ar20_mu00"))
    analytic = run_engine("analytic", case)
    e_prime = derived.translational_dashpot_restitution(case, analytic)
    at_e = first(case, "analytic")
    at_e_prime = first(derived.with_restitution(case, e_prime), "analytic")
    core = first(replace(case, contact=replace(case.contact, damping_mass="translational")), "edem")
    print(f"e' = {e_prime:.4f}; omega: theory at e {at_e['impact1_omega']:.3f}, at e' "
          f"{at_e_prime['impact1_omega']:.3f}, core (translational) {core['impact1_omega']:.3f}")
    assert e_prime == pytest.approx(0.746, abs=1e-3)
    assert core["impact1_omega"] == pytest.approx(at_e_prime["impact1_omega"], rel=0.01)
    assert abs(rel(core["impact1_omega"], at_e["impact1_omega"])) > 0.02
    stiff = derived.first_impact(derived.with_stiffness(seed("drop_ar20_mu00"), CLUMP_STIFFNESS))
    yade = first(stiff, "yade-clump:9")
    print(f"YADE clump 9 at k_n = 1e9: omega {yade['impact1_omega']:.3f}")
    assert yade["impact1_omega"] == pytest.approx(at_e_prime["impact1_omega"], rel=0.01)


@pytest.mark.slow
def test_clump_spheres_touch_together_when_the_overlap_spans_them():
    """At k_n = 1e7 the 0.4 mm overlap reaches the neighbours of the lowest sphere once they are close (large
    n): their springs add, the contact gets shorter and the spin drifts from theory; at 1e9 (0.04 mm) n = 9,
    17 and 33 all touch with one sphere and agree with the analytic impact at e'."""
    drop = seed("drop_ar20_mu00")
    soft = derived.first_impact(drop)
    stiff = derived.first_impact(derived.with_stiffness(drop, CLUMP_STIFFNESS))
    e_prime = derived.translational_dashpot_restitution(soft, run_engine("analytic", soft))
    theory = first(derived.with_restitution(soft, e_prime), "analytic")["impact1_omega"]
    got = {(k, n): first(c, f"yade-clump:{n}") for k, c in ((1e7, soft), (1e9, stiff)) for n in (9, 33)}
    got[(1e9, 17)] = first(stiff, "yade-clump:17")
    for (k, n), m in sorted(got.items()):
        print(f"k_n = {k:.0e}, n = {n}: omega {m['impact1_omega']:.3f} (theory at e' {theory:.3f}), "
              f"contact {m['impact1_duration'] * 1e3:.4f} ms")
    assert got[(1e7, 33)]["impact1_duration"] < 0.75 * got[(1e7, 9)]["impact1_duration"]
    assert abs(rel(got[(1e7, 33)]["impact1_omega"], theory)) > 0.05
    for n in (9, 17, 33):
        assert got[(1e9, n)]["impact1_omega"] == pytest.approx(theory, rel=0.01)


def at_wall_point(case, wall_point: str):
    return replace(case, contact=replace(case.contact, wall_point=wall_point))


MID_OVERLAP_ROWS = {
    "drop_ar15_mu05": "impact1_omega",
    "drop_ar20_mu05": "impact1_omega",
    "launch_circle": "rotation",
}
"""Rows of tolerances.toml that fail without the core's ``wall_point`` offset as their bias (yade-levelset
takes its wall contacts at mid-overlap); launch_circle's ω⁺ has its own test (YADE's phase error)."""


def stick_dashpot_restitution(case) -> float:
    """The contact restitution of ``case``'s first impact (body 0 dropped on the floor) with the dashpot sized
    with the frictionless mass m_n = 1/W_nn, as YADE's is, when the contact sees the stick/slip mass
    1/(W_nn − μ_eff|W_nt|) (rigid theory's mobility, reference/impact_theory.py): ζ' = ζ·√(m_n/m)."""
    from edem_reference.impact_theory import ellipse_floor_drop

    body, law = case.bodies[0], case.contact
    rigid = ellipse_floor_drop(body.shape.a, body.shape.b, body.angle, body.mass, body.inertia, 1.0,
                               law.restitution, law.friction)
    mobility = rigid["M_nn"] - rigid["mu_eff"] * abs(rigid["M_tn"])
    return clipped_restitution(damping_ratio(law.restitution) * math.sqrt(mobility / rigid["M_nn"]))


def row_check(row, value, ref, bias):
    return compare.within(value, ref, row.rtol, row.atol, bias=bias)


@pytest.mark.parametrize("name", sorted(MID_OVERLAP_ROWS))
def test_mid_overlap_wall_point_explains_yade_levelset(name):
    """yade-levelset takes a wall contact's force and slip at mid-overlap (ScGeom), the core at the deepest
    point. The core run with ``wall_point = "mid-overlap"`` is that model: its offset from the default core
    is the row's bias in tolerances.toml (to 10 %), yade-levelset is nearer to it than to the default core,
    and the row's check passes with the bias and fails without it."""
    case, metric = seed(name), MID_OVERLAP_ROWS[name]
    groups = metrics.groups_for(case)
    deep, mid, yls = (metrics.extract(c, run_engine(spec, c), groups)[metric] for c, spec in
                      ((case, "edem"), (at_wall_point(case, "mid-overlap"), "edem"), (case, "yade-levelset")))
    core_is_value = not metric.startswith("impact1")  # those rows check the core against yade-levelset
    row = compare.load_tolerances().lookup(name, metric, "edem" if core_is_value else "yade-levelset:40")
    assert row.reference == ("yade-levelset" if core_is_value else "edem")
    predicted = deep / mid - 1.0 if core_is_value else mid / deep - 1.0
    value, ref = (deep, yls) if core_is_value else (yls, deep)
    print(f"{name} {metric}: core deepest {deep:.5g}, mid-overlap {mid:.5g}, yade-levelset:40 {yls:.5g}; "
          f"bias predicted {predicted:+.4f}, in tolerances.toml {row.bias:+.4f}")
    assert row.bias == pytest.approx(predicted, rel=0.1)
    assert abs(yls - mid) < abs(yls - deep)
    assert row_check(row, value, ref, row.bias) and not row_check(row, value, ref, 0.0)


@pytest.mark.slow
def test_yade_levelset_phase_error_and_mid_overlap_in_the_launch_circle_spin():
    """launch_circle's ω⁺ (slip 0.5 m/s at touch-down). YADE grows a new contact's shear spring by the
    slip × the whole step, whatever part of the step the contact existed: an O(dt) error that depends on
    where in a step the contact starts (the core grows it by slip × τ, τ = δ/δ̇). Four phases at the run's
    dt: yade-levelset spreads by > 0.3 rad/s, the core by < 0.01; at dt/8 yade-levelset meets the
    mid-overlap core within the resolution error of n = 40 (0.18 rad/s); the row's atol is that resolution
    error plus the largest phase error, and its bias the mid-overlap offset."""
    case = derived.first_impact(seed("launch_circle"))
    dt = guards.run_dt(seed("launch_circle"))
    body = case.bodies[0]

    def phased(frac, step):
        lift = frac * abs(body.velocity[1]) * dt
        moved = replace(body, position=(body.position[0], body.position[1] + lift))
        return replace(case, dt=step, bodies=(moved,))

    yls = [first(phased(f, dt), "yade-levelset")["impact1_omega"] for f in (0.0, 0.25, 0.5, 0.75)]
    core = [first(phased(f, dt), "edem")["impact1_omega"] for f in (0.0, 0.25, 0.5, 0.75)]
    fine = first(phased(0.0, dt / 8), "yade-levelset")["impact1_omega"]
    mid = first(at_wall_point(phased(0.0, dt), "mid-overlap"), "edem")["impact1_omega"]
    row = compare.load_tolerances().lookup("launch_circle", "impact1_omega", "yade-levelset:40")
    resolution, phase = 0.18, max(abs(w - mid) for w in yls)
    print(f"ω⁺ over 4 phases at dt = {dt:.3e} s: yade-levelset:40 {[round(w, 3) for w in yls]}, core "
          f"{[round(w, 4) for w in core]}; yade-levelset at dt/8 {fine:.3f}; mid-overlap core {mid:.3f}, "
          f"offset {mid / core[0] - 1:+.4f} (bias {row.bias:+.4f}); largest phase error {phase:.3f}, atol "
          f"{row.atol}")
    assert max(yls) - min(yls) > 0.3 and max(core) - min(core) < 0.01
    assert abs(fine - mid) < resolution
    assert row.bias == pytest.approx(mid / core[0] - 1.0, rel=0.1)
    assert row.atol == pytest.approx(resolution + phase, abs=0.05)


def test_frictionless_dashpot_mass_explains_the_high_stick_rebound():
    """A new user's drop: a/b 1.5 ellipse dropped at 45°, e 0.5, μ 0.5 (above μ_crit: it sticks), k_t/k_n
    100.
    The core's dashpot is sized with the frictionless mass m_n while the sticking contact sees the smaller
    mobility W_nn − W_nt²/W_tt: its effective ζ' = ζ·√(M_stick/M_nn) is lower and the contact rebounds at
    e' > e. Rigid stick theory at e' matches the core within 0.5 % of v0 (measured 0.37 %), where at e it is
    1.9 % of v0 off."""
    from edem_reference.impact_theory import ellipse_floor_drop
    from tests.conftest import one_body_case

    case = one_body_case(a=0.015, b=0.01, angle=45.0, restitution=0.5, friction=0.5, kt_ratio=100.0)
    impact = run_engine("edem", case).impacts[0]
    body, v0 = case.bodies[0], -impact["pre"]["vy"]
    e_eff = stick_dashpot_restitution(case)
    rigid = {e: ellipse_floor_drop(body.shape.a, body.shape.b, body.angle, body.mass, body.inertia, v0, e,
                                   0.5) for e in (0.5, e_eff)}
    assert rigid[0.5]["mu_crit"] < 0.5
    off = {e: abs(impact["post"]["vy"] - r["vy"]) / v0 for e, r in rigid.items()}
    print(f"vy+: core {impact['post']['vy']:.5f}, rigid stick at e = 0.5 {rigid[0.5]['vy']:.5f} "
          f"({off[0.5]:.3%} of v0), at e' = {e_eff:.4f} {rigid[e_eff]['vy']:.5f} ({off[e_eff]:.3%} of v0)")
    assert off[e_eff] < 0.005 and off[0.5] > 4 * off[e_eff]


def test_sticking_mobility_spans_the_frictionless_and_the_rigid_stick_masses():
    """The sticking contact's dashpot mobility (edem._forces._sticking_mobility) on a mobility W with W_nn =
    3, W_tt = 5, W_nt = 2 (per kg): W_nn as k_t → 0, the Schur complement W_nn − W_nt²/W_tt = 2.2 as k_t → ∞,
    falling monotonically in between, and W_nn at every k_t when nothing couples (W_nt = 0, a circle)."""
    from edem._forces import _sticking_mobility

    k = 1e7
    values = [_sticking_mobility(3.0, 5.0, 2.0, k, k * r) for r in (1e-9, 0.1, 1.0, 10.0, 1e9)]
    print("mobility at k_t/k_n = 1e-9, 0.1, 1, 10, 1e9:", [f"{v:.6f}" for v in values])
    assert values[0] == pytest.approx(3.0, rel=1e-6) and values[-1] == pytest.approx(2.2, rel=1e-6)
    assert all(2.2 < v < 3.0 for v in values[1:-1]) and values == sorted(values, reverse=True)
    assert all(_sticking_mobility(3.0, 5.0, 0.0, k, k * r) == pytest.approx(3.0, rel=1e-12)
               for r in (1e-3, 0.5, 1.0, 100.0))


@pytest.mark.parametrize("angle,friction", [(30.0, 0.5), (45.0, 0.5), (60.0, 0.5), (45.0, 0.1)])
def test_stick_slip_dashpot_mass_meets_rigid_theory(angle, friction):
    """``damping_mass = "stick-slip"`` (edem/_forces.py): the dashpot sized with the sticking contact's mass
    1/(W_nn − W_nt²/(W_tt + W_nn k_n/k_t)), or the sliding one 1/(W_nn + μσW_nt). At k_t/k_n = 100 the
    tangential spring is nearly rigid and the a/b = 1.5 drop (e 0.5) meets rigid stick-and-slip theory
    within 1 % of v0 in vy⁺ and vx⁺ (measured 0.05–0.79 %), where the frictionless mass sticks 1.3–1.9 % high
    (sticking poses, μ 0.5 above μ_crit ≈ 0.26); the sliding pose (μ 0.1) stays within 1 % with either."""
    from edem_reference.impact_theory import ellipse_floor_drop
    from tests.conftest import one_body_case

    case = one_body_case(a=0.015, b=0.01, angle=angle, restitution=0.5, friction=friction, kt_ratio=100.0)
    body = case.bodies[0]
    got = {}
    for mass in ("contact", "stick-slip"):
        law = replace(case.contact, damping_mass=mass)
        got[mass] = run_engine("edem", replace(case, contact=law)).impacts[0]
    v0 = -got["contact"]["pre"]["vy"]
    rigid = ellipse_floor_drop(body.shape.a, body.shape.b, body.angle, body.mass, body.inertia, v0, 0.5,
                               friction)
    off = {m: {k: (i["post"][k] - rigid[k]) / v0 for k in ("vx", "vy")} for m, i in got.items()}
    sticks = rigid["mu_crit"] < friction
    state = "sticks" if sticks else "slides"
    print(f"tilt {angle}, mu {friction} ({state}, mu_crit {rigid['mu_crit']:.3f}): "
          f"rigid vx+ {rigid['vx']:.4f} vy+ {rigid['vy']:.4f}; "
          + "; ".join(f"{m}: vx+ {i['post']['vx']:.4f} ({off[m]['vx']:+.2%} of v0) vy+ {i['post']['vy']:.4f} "
                      f"({off[m]['vy']:+.2%})" for m, i in got.items()))
    assert max(abs(x) for x in off["stick-slip"].values()) < 0.01
    if sticks:
        assert off["contact"]["vy"] > 0.012


@pytest.mark.parametrize("angle", [30.0, 45.0])
def test_stick_slip_dashpot_mass_damps_more_with_a_compliant_tangential_spring(angle):
    """Why ``"stick-slip"`` is not the default (docs/physics.md, "Force law"): at the seed's k_t/k_n = 1 the
    sticking contact's mass is heavier than the frictionless one, so the a/b = 1.5 drop (e 0.5, μ 0.5)
    rebounds lower: vy⁺ 4.2–4.9 % of v0 below rigid stick theory against 2.2–2.9 % with the default
    (measured), a difference of about 2 % of v0 that no rigid reference can settle at this compliance."""
    from edem_reference.impact_theory import ellipse_floor_drop
    from tests.conftest import one_body_case

    case = one_body_case(a=0.015, b=0.01, angle=angle, restitution=0.5, friction=0.5, kt_ratio=1.0)
    body = case.bodies[0]
    post = {}
    for mass in ("contact", "stick-slip"):
        law = replace(case.contact, damping_mass=mass)
        impact = run_engine("edem", replace(case, contact=law)).impacts[0]
        post[mass], v0 = impact["post"]["vy"], -impact["pre"]["vy"]
    rigid = ellipse_floor_drop(body.shape.a, body.shape.b, body.angle, body.mass, body.inertia, v0, 0.5, 0.5)
    print(f"tilt {angle}: vy+ rigid {rigid['vy']:.4f}, " + ", ".join(
        f"{m} {v:.4f} ({(v - rigid['vy']) / v0:+.2%} of v0)" for m, v in post.items()))
    assert post["contact"] - post["stick-slip"] > 0.015 * v0
    assert -0.035 < (post["contact"] - rigid["vy"]) / v0 < 0.0
    assert (post["stick-slip"] - rigid["vy"]) / v0 < -0.04
