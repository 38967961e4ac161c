"""The closed forms (edem_reference.impact_theory) and the "analytic" engine, against computations written
here: a stiff penalty integration of a rigid ellipse on a floor, an impulse-stepped Coulomb impact, an ODE for
the spring–dashpot and boundary sampling of two ellipses. Every measurement is printed before its assert."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from edem import run_engine
from edem._case import Body, Case, ContactLaw, Wall, case_from_dict, load_case
from edem._errors import EngineRefusal
from edem._restitution import clipped_duration, clipped_restitution, damping_ratio, overlap_damping_ratio
from edem._shapes import Shape
from edem_reference import analytic
from edem_reference.impact_theory import ellipse_floor_drop, pair_impact, wall_impact
from tests.conftest import CASES

A, B, RHO = 0.014142135623730952, 0.0070710678118654745, 2650.0  # the seed ellipse: a/b = 2, area of r = 1 cm
M = RHO * math.pi * A * B
I = M * (A * A + B * B) / 4.0  # noqa: E741
V0 = math.sqrt(2 * 9.81 * 0.05)
KS = (1e7, 1e8, 1e9, 1e10)


def lowest_point(a, b, theta):
    """(d, h): the lowest point of the tilted ellipse is at centroid + (d, −h) (docs/theory.md)."""
    s, c = math.sin(theta), math.cos(theta)
    h = math.sqrt(a * a * s * s + b * b * c * c)
    return -(a * a - b * b) * s * c / h, h


def penalty_drop(theta, e, mu, k, kt_ratio=100.0, steps=4000, sizing="regime"):
    """A rigid ellipse touching a floor (y = 0) at speed V0, no gravity, integrated with symplectic Euler.

    Normal: linear spring–dashpot at the lowest point, force clipped at zero, ζ = damping_ratio(e) on the
    normal mass the impact sees, 1/m_n = 1/m + (d² − μ_eff|d|h)/I (frictionless: 1/m + d²/I; ``sizing``
    "frictionless" always uses the latter). Tangential: Cundall–Strack spring k_t = kt_ratio·k capped at μF_n.
    dt = (π/ω0)/steps. Returns (vx, vy, ω) once the body has left the floor.
    """
    d, h = lowest_point(A, B, theta)
    mu_eff = min(mu, abs(d) * h / (I / M + h * h))
    mobility = 1 / M + (d * d - (mu_eff if sizing == "regime" else 0.0) * abs(d) * h) / I
    omega0 = math.sqrt(k * mobility)
    c = 2 * damping_ratio(e) * math.sqrt(k / mobility)
    kt, dt = kt_ratio * k, math.pi / omega0 / steps
    y, th, vx, vy, w, xi = h, theta, 0.0, -V0, 0.0, 0.0
    for step in range(20 * steps):
        d, h = lowest_point(A, B, th)
        overlap = h - y
        if overlap <= 0.0 and step:
            break
        ux, uy = vx + w * h, vy + w * d  # contact point at (d, −h) from the centroid
        fn = max(k * overlap - c * uy, 0.0)
        xi += ux * dt
        ft = -kt * xi
        if abs(ft) > mu * fn:
            ft = math.copysign(mu * fn, ft)
            xi = -ft / kt
        vx, vy, w = vx + ft / M * dt, vy + fn / M * dt, w + (d * fn + h * ft) / I * dt
        y, th = y + vy * dt, th + w * dt
    else:
        raise AssertionError("the penalty contact did not end")
    return vx, vy, w


def rigid_drop(theta, e, mu):
    d, h = lowest_point(A, B, theta)
    return wall_impact(M, I, (d, -h), (0.0, 1.0), (0.0, -V0), 0.0, e, mu)


def drop_error(got, ref):
    """max(|Δvx|, |Δvy|, k|Δω|)/v0 with k = √(I/m) the radius of gyration."""
    return max(abs(got[0] - ref.vx), abs(got[1] - ref.vy), math.sqrt(I / M) * abs(got[2] - ref.omega)) / V0


def convergence_table(theta, e, mu, kt_ratio):
    ref = rigid_drop(theta, e, mu)
    print(f"\nrigid ({ref.regime}): vx {ref.vx:+.5f} vy {ref.vy:+.5f} omega {ref.omega:+.3f}; "
          f"penalty, k_t/k_n = {kt_ratio:g}:")
    errors = []
    for k in KS:
        got = penalty_drop(theta, e, mu, k, kt_ratio)
        errors.append(drop_error(got, ref))
        print(f"  k_n {k:.0e}: vx {got[0]:+.5f} vy {got[1]:+.5f} omega {got[2]:+.3f}  "
              f"error/v0 {errors[-1]:.2e}")
    return errors


def test_penalty_converges_to_rigid_frictionless():
    errors = convergence_table(math.radians(30), 0.8, 0.0, 100.0)
    assert all(e2 < e1 for e1, e2 in zip(errors, errors[1:], strict=False))
    assert errors[-1] < 1e-3


@pytest.mark.parametrize("mu", [0.2, 0.5])  # a/b = 2 at 30°: μ_crit = 0.433, so sliding and sticking
def test_penalty_converges_to_rigid_with_friction(mu):
    """At k_t/k_n = 100 the error stops falling near 1e-3·v0 (the tangential compliance); at 1e4 it keeps
    falling with k_n."""
    errors = convergence_table(math.radians(30), 0.8, mu, 100.0)
    assert errors[-1] < 0.01 and errors[-1] < errors[0]
    stiff = convergence_table(math.radians(30), 0.8, mu, 1e4)
    assert all(e2 < e1 for e1, e2 in zip(stiff, stiff[1:], strict=False))
    assert stiff[-1] < 5e-4


def test_penalty_departures_from_rigid():
    """The two ways a compliant contact differs (docs/theory.md): k_t/k_n = 1 gives vx about 40% low (μ =
    0.5), and a dashpot sized on the frictionless normal mass raises the rebound when friction sticks."""
    theta = math.radians(30)
    ref = rigid_drop(theta, 0.8, 0.5)
    soft = penalty_drop(theta, 0.8, 0.5, 1e9, kt_ratio=1.0)
    mass = penalty_drop(theta, 0.8, 0.5, 1e9, kt_ratio=1e4, sizing="frictionless")
    print(f"k_t/k_n = 1: vx/vx_rigid {soft[0] / ref.vx:.3f}, vy/vy_rigid {soft[1] / ref.vy:.3f}")
    print(f"frictionless-mass dashpot, sticking: vy/vy_rigid {mass[1] / ref.vy:.3f}")
    assert 0.55 < soft[0] / ref.vx < 0.65
    assert 1.03 < mass[1] / ref.vy < 1.07


@pytest.mark.parametrize("mu", [0.0, 0.5])
@pytest.mark.parametrize("deg", [0, 15, 30, 45, 60, 90])
def test_ellipse_drop_formulas_equal_wall_impact(deg, mu):
    theta = math.radians(deg)
    f = ellipse_floor_drop(A, B, theta, M, I, V0, 0.8, mu)
    got = rigid_drop(theta, 0.8, mu)
    poisson = wall_impact(M, I, (f["d"], -f["h"]), (0.0, 1.0), (0.0, -V0), 0.0, 0.8, mu, law="poisson")
    print(f"theta {deg} mu {mu}: formulas vx {f['vx']:+.15f} vy {f['vy']:+.15f} omega {f['omega']:+.12f}; "
          f"wall_impact vx {got.vx:+.15f} vy {got.vy:+.15f} omega {got.omega:+.12f} ({got.regime}); "
          f"mu_crit {f['mu_crit']:.4f}")
    scale = V0 / math.sqrt(I / M)
    assert got.vx == pytest.approx(f["vx"], abs=1e-13 * V0)
    assert got.vy == pytest.approx(f["vy"], abs=1e-13 * V0)
    assert got.omega == pytest.approx(f["omega"], abs=1e-13 * scale)
    assert (got.p_n, got.p_t) == pytest.approx((f["P_n"], f["P_t"]), rel=1e-13, abs=1e-15)
    assert got.law_independent and (poisson.vx, poisson.vy, poisson.omega) == pytest.approx(
        (got.vx, got.vy, got.omega), rel=1e-13, abs=1e-13)
    assert got.regime == ("frictionless" if mu == 0 else "stick" if mu >= f["mu_crit"] else "slide")
    if mu == 0:
        print(f"  vy/v0 {got.vy / V0:.15f}, (e − κ)/(1 + κ) {f['apparent_restitution']:.15f}")
        assert got.vy / V0 == pytest.approx(f["apparent_restitution"], rel=1e-12, abs=1e-14)
    if deg in (0, 90):
        assert abs(got.vx) < 1e-15 and abs(got.omega) < 1e-12 and got.vy / V0 == pytest.approx(0.8, rel=1e-14)


@pytest.mark.parametrize("mu", [0.0, 0.5])
def test_circle_rebounds_with_e(mu):
    r = 0.01
    m = RHO * math.pi * r * r
    for deg in (0, 37, 90):
        f = ellipse_floor_drop(r, r, math.radians(deg), m, m * r * r / 2, V0, 0.6, mu)
        got = wall_impact(m, m * r * r / 2, (0.0, -r), (0.0, 1.0), (0.0, -V0), 0.0, 0.6, mu)
        print(f"circle, tilt {deg}, mu {mu}: vx {got.vx} vy/v0 {got.vy / V0!r} omega {got.omega}; formulas "
              f"vx {f['vx']} vy/v0 {f['vy'] / V0!r} omega {f['omega']}")
        assert got.vx == f["vx"] == 0.0 and got.omega == f["omega"] == 0.0
        assert got.vy / V0 == pytest.approx(0.6, rel=1e-15) and f["vy"] / V0 == pytest.approx(0.6, rel=1e-15)


def impulse_stepping(m, inertia, r, v, w, e, mu, law, n_steps=20000):
    """The same impact marched in small normal-impulse steps dp: each step takes the tangential impulse
    that brings u_t closest to zero within |dp_t| ≤ μ dp; compression ends where u_n changes sign; the end is
    (1+e)p_c (Poisson) or restitution work e² times the compression work (Stronge). Floor: n = +y, t = +x."""
    rx, ry = r
    wnn, wtt, wnt = 1 / m + rx * rx / inertia, 1 / m + ry * ry / inertia, -rx * ry / inertia
    u_n, u_t = v[1] + w * rx, v[0] - w * ry
    dp = -u_n / wnn / n_steps
    p = pt = work = 0.0
    p_c = w_c = None
    while True:
        dpt = min(max(-(u_t + wnt * dp) / wtt, -mu * dp), mu * dp)
        un_new = u_n + wnn * dp + wnt * dpt
        work += 0.5 * (u_n + un_new) * dp
        p, pt, u_n, u_t = p + dp, pt + dpt, un_new, u_t + wnt * dp + wtt * dpt
        if p_c is None and u_n >= 0.0:
            p_c, w_c, work = p, work, 0.0
        if p_c is not None and (p >= (1 + e) * p_c if law == "poisson" else work >= -e * e * w_c):
            break
    return v[0] + pt / m, v[1] + p / m, w + (rx * p - ry * pt) / inertia


def random_impacts(count=60, seed=7):
    rng = np.random.default_rng(seed)
    for k in range(count):
        m, radius = rng.uniform(0.5, 2.0), rng.uniform(0.5, 1.5)
        inertia = m * radius * radius * rng.uniform(0.2, 0.6)
        r = (rng.uniform(-1, 1) * radius, -rng.uniform(0.2, 1) * radius)
        w = rng.uniform(-3, 3)
        vx = w * r[1] if k % 4 == 3 else rng.uniform(-2, 2)  # every fourth without initial slip
        v = (vx, -rng.uniform(0.5, 2) - abs(w * r[0]))  # u_n < 0
        yield m, inertia, r, v, w, rng.uniform(0.2, 1.0), rng.uniform(0.05, 1.0)


def test_wall_impact_with_slip_matches_impulse_stepping():
    regimes, worst, energy_gain = set(), 0.0, {"stronge": -np.inf, "poisson": -np.inf}
    for m, inertia, r, v, w, e, mu in random_impacts():
        energy0 = 0.5 * m * (v[0] ** 2 + v[1] ** 2) + 0.5 * inertia * w * w
        for law in ("stronge", "poisson"):
            got = wall_impact(m, inertia, r, (0.0, 1.0), v, w, e, mu, law=law)
            ref = impulse_stepping(m, inertia, r, v, w, e, mu, law)
            scale = abs(v[1]) + abs(v[0]) + abs(w) * math.hypot(*r)
            err = max(abs(got.vx - ref[0]), abs(got.vy - ref[1]), abs(got.omega - ref[2]) * math.hypot(*r))
            worst = max(worst, err / scale)
            energy = 0.5 * m * (got.vx ** 2 + got.vy ** 2) + 0.5 * inertia * got.omega ** 2
            energy_gain[law] = max(energy_gain[law], energy / energy0 - 1)
            regimes.add(got.regime)
            if got.law_independent and law == "stronge":
                other = wall_impact(m, inertia, r, (0.0, 1.0), v, w, e, mu, law="poisson")
                assert (other.vx, other.vy, other.omega) == pytest.approx((got.vx, got.vy, got.omega),
                                                                          rel=1e-12)
    print(f"regimes seen: {sorted(regimes)}; worst |closed form − stepping| / speed {worst:.2e}; "
          f"largest relative energy gain: {energy_gain}")
    assert {"stick", "slide", "slide, then stick", "slide, then reverse slide"} <= regimes
    assert worst < 2e-3
    assert energy_gain["stronge"] <= 1e-12


def test_wall_impact_is_frame_independent():
    """The same impact against a tilted wall (everything turned by 40°) gives the turned result."""
    m, inertia, r, v, w, e, mu = next(random_impacts(1, seed=3))
    c, s = math.cos(0.7), math.sin(0.7)

    def turn(x):
        return (c * x[0] - s * x[1], s * x[0] + c * x[1])

    flat = wall_impact(m, inertia, r, (0.0, 1.0), v, w, e, mu)
    tilted = wall_impact(m, inertia, turn(r), turn((0.0, 1.0)), turn(v), w, e, mu)
    print(f"flat {flat}\ntilted {tilted}")
    assert (tilted.vx, tilted.vy) == pytest.approx(turn((flat.vx, flat.vy)), abs=1e-13)
    assert tilted.omega == pytest.approx(flat.omega, rel=1e-13)
    assert (tilted.p_n, tilted.p_t) == pytest.approx((flat.p_n, flat.p_t), rel=1e-13)
    assert tilted.regime == flat.regime


def test_pair_impact_conserves_momentum_and_loses_the_stated_energy():
    rng = np.random.default_rng(11)
    for _ in range(30):
        m1, m2 = rng.uniform(0.2, 3.0, 2)
        i1, i2 = m1 * rng.uniform(0.1, 1.0), m2 * rng.uniform(0.1, 1.0)
        c1, c2, point = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        n = rng.normal(size=2)
        n /= np.linalg.norm(n)
        v1, v2, (w1, w2) = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        r1, r2 = point - c1, point - c2
        u = v2 + w2 * np.array([-r2[1], r2[0]]) - v1 - w1 * np.array([-r1[1], r1[0]])
        if u @ n > 0:
            n = -n
        e = rng.uniform(0.0, 1.0)
        res = pair_impact(m1, i1, m2, i2, r1, r2, n, v1, w1, v2, w2, e)

        def cross(a, b):
            return a[0] * b[1] - a[1] * b[0]

        p0, p1 = m1 * v1 + m2 * v2, m1 * np.array(res.v1) + m2 * np.array(res.v2)
        l0 = m1 * cross(c1, v1) + i1 * w1 + m2 * cross(c2, v2) + i2 * w2
        l1 = m1 * cross(c1, res.v1) + i1 * res.w1 + m2 * cross(c2, res.v2) + i2 * res.w2

        def energy(a, wa, b, wb, m1=m1, i1=i1, m2=m2, i2=i2):
            return 0.5 * (m1 * np.dot(a, a) + i1 * wa * wa + m2 * np.dot(b, b) + i2 * wb * wb)

        loss = energy(v1, w1, v2, w2) - energy(res.v1, res.w1, res.v2, res.w2)
        expected = (1 - e * e) * res.u_n ** 2 / (2 * res.mobility)
        print(f"e {e:.3f}: |Δp| {np.linalg.norm(p1 - p0):.1e} ΔL {l1 - l0:+.1e} loss {loss:.12f} "
              f"(1−e²)u_n²/2K {expected:.12f}")
        assert np.allclose(p1, p0, rtol=0, atol=1e-13) and abs(l1 - l0) < 1e-13
        assert loss == pytest.approx(expected, rel=1e-11, abs=1e-14)


def test_spring_dashpot_figures():
    for e in (0.3, 0.5, 0.8, 0.95):
        print(f"e {e}: clipped_restitution(damping_ratio(e)) = {clipped_restitution(damping_ratio(e))!r}")
        assert clipped_restitution(damping_ratio(e)) == pytest.approx(e, rel=1e-13)
    unclipped = [clipped_restitution(overlap_damping_ratio(e)) for e in (0.5, 0.8)]
    print(f"unclipped ζ with clipping: {unclipped}; e(ζ = 1) = {clipped_restitution(1.0)!r}")
    assert unclipped == pytest.approx([0.550, 0.808], abs=5e-4)
    assert clipped_restitution(1.0) == pytest.approx(math.exp(-2.0), rel=1e-14)


@pytest.mark.parametrize("zeta", [0.1, 0.5, 0.9, 1.5])
def test_clipped_duration_against_ode(zeta):
    k, m = 4.0e6, 0.3
    omega0, c = math.sqrt(k / m), 2 * zeta * math.sqrt(k * m)

    def force(t, y):
        return k * y[0] + c * y[1]

    force.terminal, force.direction = True, -1
    sol = solve_ivp(lambda t, y: [y[1], -force(t, y) / m], (0, 100 / omega0), [0.0, 1.0], method="DOP853",
                    events=force, rtol=1e-12, atol=1e-15)
    t_end, v_end = sol.t_events[0][0], sol.y_events[0][0][1]
    print(f"zeta {zeta}: duration ode {t_end:.12e} closed {clipped_duration(zeta, omega0):.12e}; "
          f"e ode {-v_end:.12f} closed {clipped_restitution(zeta):.12f}")
    assert t_end == pytest.approx(clipped_duration(zeta, omega0), rel=1e-9)
    assert -v_end == pytest.approx(clipped_restitution(zeta), rel=1e-9)


def inside(points, centre, angle, a, b):
    c, s = math.cos(angle), math.sin(angle)
    q = (points - centre) @ np.array([[c, -s], [s, c]])  # rows: (x, y) in the body frame
    return (q[:, 0] / a) ** 2 + (q[:, 1] / b) ** 2 < 1.0


def boundary(centre, angle, a, b, n=40000):
    s = np.linspace(0, 2 * math.pi, n, endpoint=False)
    x, y = a * np.cos(s), b * np.sin(s)
    c, si = math.cos(angle), math.sin(angle)
    return np.column_stack([centre[0] + c * x - si * y, centre[1] + si * x + c * y])


def overlapping(case, t):
    """Do the two ellipses of a gravity-free case overlap at time t? (boundary points inside the other)"""
    poses = [(np.add(b.position, np.multiply(b.velocity, t)), b.angle + b.spin * t, b.shape.a, b.shape.b)
             for b in case.bodies]
    return any(inside(boundary(*poses[k]), *poses[1 - k]).any() for k in (0, 1))


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_seed_cases(path):
    case = load_case(path)
    try:
        result = run_engine("analytic", case)
    except EngineRefusal as exc:
        print(f"{case.name}: refused: {exc}")
        assert str(exc).startswith("analytic: ")
        return
    first = result.parameters["first_impact"]
    t_hit = first["t"]
    print(f"{case.name}: {result.parameters['covers']} at t = {t_hit:.9f} s, "
          f"span {result.parameters['span']}, regime {first.get('regime')}, law {first['restitution_law']}")
    for imp in result.impacts:
        print(f"  body {imp['body']} – {imp['other']}: pre {imp['pre']} post {imp['post']} "
              f"t {imp['t_start']:.9f}–{imp['t_end']:.9f}")
    assert result.parameters["covers"] == "first impact" and result.impacts
    assert result.engine == "analytic" and result.case == case.name
    tr = result.trajectory
    t_last = result.parameters["span"][1]
    assert tr["t"][0] == 0.0 and tr["t"][-1] == pytest.approx(t_last, abs=1e-15)
    body = case.bodies[0]
    before = (tr["body"] == 0) & (tr["t"] < t_hit)
    t = tr["t"][before]
    y = body.position[1] + body.velocity[1] * t + 0.5 * case.gravity[1] * t * t
    assert np.allclose(tr["y"][before], y, rtol=0, atol=1e-15)
    final = result.final[0]
    last = (tr["body"] == 0) & (tr["t"] == tr["t"][-1])
    assert final["x"] == tr["x"][last][0] and final["omega"] == tr["omega"][last][0]
    post = result.impacts[0]["post"]
    if case.name.startswith("drop"):
        v0 = -result.impacts[0]["pre"]["vy"]
        f = ellipse_floor_drop(body.shape.a, body.shape.b, body.angle, body.mass, body.inertia, v0,
                               case.contact.restitution, case.contact.friction)
        print(f"  formulas: vx {f['vx']:.15f} vy {f['vy']:.15f} omega {f['omega']:.12f}")
        assert (post["vx"], post["vy"], post["omega"]) == pytest.approx((f["vx"], f["vy"], f["omega"]),
                                                                       rel=1e-12, abs=1e-14)
    if case.name.startswith("collide"):
        before_hit, after_hit = overlapping(case, t_hit - 1e-8), overlapping(case, t_hit + 1e-8)
        print(f"  boundary sampling: overlapping at t_hit − 1e-8 s: {before_hit}, "
              f"at t_hit + 1e-8 s: {after_hit}")
        assert not before_hit and after_hit
        masses = [b.mass for b in case.bodies]
        p = [sum(mk * result.impacts[k][s][c] for k, mk in enumerate(masses)) for s in ("pre", "post")
             for c in ("vx", "vy")]
        print(f"  momentum pre {p[:2]} post {p[2:]}")
        assert p[2:] == pytest.approx(p[:2], abs=1e-14)
    if case.name == "launch_circle":
        tc = clipped_duration(damping_ratio(0.6), math.sqrt(case.contact.stiffness / body.mass))
        r = body.shape.a
        print(f"  contact time {result.impacts[0]['t_end'] - t_hit:.6e} s (closed form {tc:.6e}); "
              f"rolling: vx + ω r = {post['vx'] + post['omega'] * r:.2e}, vx/vx0 {post['vx'] / 0.5:.15f}")
        assert result.impacts[0]["t_end"] - t_hit == pytest.approx(tc, rel=1e-12)
        assert post["vx"] + post["omega"] * r == pytest.approx(0.0, abs=1e-14)
        assert post["vx"] == pytest.approx(0.5 / 1.5, rel=1e-14)


def test_spinning_drop_uses_stronge_and_keeps_energy(make_case):
    case = make_case(angle=30.0, friction=0.5, spin=60.0, restitution=0.8)
    result = analytic.run(case)
    first = result.parameters["first_impact"]
    pre, post = result.impacts[0]["pre"], result.impacts[0]["post"]
    body = case.bodies[0]

    def energy(s):
        return 0.5 * body.mass * (s["vx"] ** 2 + s["vy"] ** 2) + 0.5 * body.inertia * s["omega"] ** 2

    print(f"initial slip {first['initial_slip']:.4f} m/s, regime {first['regime']}, "
          f"law {first['restitution_law']}; energy ratio {energy(post) / energy(pre):.6f}; "
          f"Poisson would give {first.get('poisson_post')}")
    assert abs(first["initial_slip"]) > 0.1 and energy(post) < energy(pre)


def make(bodies, walls=(), friction=0.0, gravity=(0.0, -9.81)):
    return Case(name="probe", description="", duration=0.2, contact=ContactLaw(1e7, 0.8, friction),
                bodies=tuple(bodies), walls=tuple(walls), gravity=gravity)


ELLIPSE = Shape("ellipse", A, B)
FLOOR = Wall(point=(0.0, 0.0), normal=(0.0, 1.0))


@pytest.mark.parametrize("label, case, words", [
    ("three bodies", make([Body(ELLIPSE, RHO, (0.1 * k, 0.05), 0.0) for k in range(3)], [FLOOR]), "3 bodies"),
    ("pair with friction", make([Body(ELLIPSE, RHO, (-0.02, 0.0), 0.0, (1.0, 0.0)),
                                 Body(ELLIPSE, RHO, (0.02, 0.0), 0.0, (-1.0, 0.0))], friction=0.3,
                                gravity=(0.0, 0.0)), "frictionless only"),
    ("rectangle and circle", make([Body(Shape("rectangle", A, B), RHO, (0.0, 0.05), 0.0),
                                   Body(Shape("circle", B, B), RHO, (0.1, 0.05), 0.0)], [FLOOR]),
     "rectangle"),
    ("flat rectangle", make([Body(Shape("rectangle", A, B), RHO, (0.0, 0.05), 0.0)], [FLOOR]), "two corners"),
    ("resting", make([Body(ELLIPSE, RHO, (0.0, B), 0.0)], [FLOOR]), "resting"),
    ("corner of two walls", make([Body(Shape("circle", B, B), RHO, (0.05, 0.05), 0.0, (-1.0, 0.0))],
                                 [FLOOR, Wall((0.0, 0.0), (1.0, 0.0))], gravity=(0.0, -2.0 / (0.05 - B))),
     "same time"),
])
def test_refusals_name_the_uncovered_part(label, case, words):
    with pytest.raises(EngineRefusal) as info:
        analytic.run(case)
    print(f"{label}: {info.value}")
    assert words in str(info.value)


def test_free_flight_has_no_impact():
    case = case_from_dict({"duration": 0.05, "contact": {"stiffness": 1e7, "restitution": 0.5},
                           "bodies": [{"shape": "circle", "a": 0.01, "density": RHO, "position": [0, 0],
                                       "velocity": [1.0, 2.0], "spin": 3.0}]})
    result = analytic.run(case)
    print(result.parameters["covers"], result.final)
    assert result.impacts == [] and result.parameters["covers"].startswith("free flight")
    assert result.final[0]["y"] == pytest.approx(2.0 * 0.05 - 0.5 * 9.81 * 0.05 ** 2, rel=1e-14)
    assert result.final[0]["angle"] == pytest.approx(0.15, rel=1e-14)
