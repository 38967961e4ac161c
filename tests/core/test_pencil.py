"""The seed's pencil test: eqs. (5)-(10), the cubic solver, line-pair splitting and the contact verdict."""

import math

import numpy as np
import pytest

from edem._conic import ConicType, classify
from edem._pencil import (
    cubic_coefficients,
    ellipse_coefficients,
    pencil_member,
    real_roots_cubic,
    seed_contact,
)


def implicit(p, centre, theta, a, b):
    """``u²/a² + v²/b² − 1`` in body coordinates, and its first-order distance ``|F|/|∇F|``."""
    c, s = math.cos(theta), math.sin(theta)
    rx, ry = p[0] - centre[0], p[1] - centre[1]
    u, v = rx * c + ry * s, -rx * s + ry * c
    value = u * u / (a * a) + v * v / (b * b) - 1.0
    grad = 2.0 * math.hypot(u / (a * a), v / (b * b))
    return value, abs(value) / grad


def crossings(ci, ti, ai, bi, cj, tj, aj, bj, samples):
    """Sign changes of ellipse j's implicit function along ellipse i's boundary (independent count)."""
    t = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    c, s = math.cos(ti), math.sin(ti)
    x = ci[0] + ai * np.cos(t) * c - bi * np.sin(t) * s
    y = ci[1] + ai * np.cos(t) * s + bi * np.sin(t) * c
    cj_, sj = math.cos(tj), math.sin(tj)
    u = (x - cj[0]) * cj_ + (y - cj[1]) * sj
    v = -(x - cj[0]) * sj + (y - cj[1]) * cj_
    g = np.sign(u * u / (aj * aj) + v * v / (bj * bj) - 1.0)
    return int(np.count_nonzero(g != np.roll(g, 1)))


def same_points(p, q, tol):
    if len(p) != len(q):
        return False
    return all(np.min(np.linalg.norm(q - x, axis=1)) <= tol for x in p)


# ---------------------------------------------------------------- eqs. (5)-(10)

def test_ellipse_coefficients_describe_the_ellipse():
    rng = np.random.default_rng(1)
    for _ in range(100):
        a, b = rng.uniform(0.1, 3.0, 2)
        theta = rng.uniform(-math.pi, math.pi)
        A, B, C, D = ellipse_coefficients(a, b, theta)
        t = rng.uniform(0.0, 2.0 * math.pi, 16)
        # body frame point (a cos t, b sin t) turned by theta into the local frame
        x = a * np.cos(t) * math.cos(theta) - b * np.sin(t) * math.sin(theta)
        y = a * np.cos(t) * math.sin(theta) + b * np.sin(t) * math.cos(theta)
        assert np.allclose(A * x * x + 2 * B * x * y + C * y * y, D, rtol=1e-13, atol=0.0)
        # along the body x axis at distance a: x²/a² = 1
        xa, ya = a * math.cos(theta), a * math.sin(theta)
        assert A * xa * xa + 2 * B * xa * ya + C * ya * ya == pytest.approx(D, rel=1e-13)


def test_pencil_member_is_f_i_plus_lambda_f_j():
    rng = np.random.default_rng(2)
    ci = ellipse_coefficients(1.3, 0.4, 0.7)
    cj = ellipse_coefficients(0.5, 0.9, -1.1)
    d = 1.2
    for lam in (-2.5, -1.0, 0.0, 0.3, 4.0):
        member = pencil_member(ci, cj, d, lam)
        x, y = rng.uniform(-2, 2, 2)
        fi = ci[0] * x * x + 2 * ci[1] * x * y + ci[2] * y * y - ci[3]
        fj = cj[0] * (x - d) ** 2 + 2 * cj[1] * (x - d) * y + cj[2] * y * y - cj[3]
        assert member.value(x, y) == pytest.approx(fi + lam * fj, rel=1e-13, abs=1e-13)


def test_cubic_coefficients_match_numpy_determinant():
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(200):
        ci = ellipse_coefficients(*rng.uniform(0.1, 2.0, 2), rng.uniform(-math.pi, math.pi))
        cj = ellipse_coefficients(*rng.uniform(0.1, 2.0, 2), rng.uniform(-math.pi, math.pi))
        d = rng.uniform(0.0, 4.0)
        t = cubic_coefficients(ci, cj, d)
        for lam in (-7.0, -1.0, -0.2, 0.5, 2.0, 9.0):
            det = np.linalg.det(pencil_member(ci, cj, d, lam).matrix())
            poly = ((t[0] * lam + t[1]) * lam + t[2]) * lam + t[3]
            size = abs(t[0] * lam ** 3) + abs(t[1] * lam ** 2) + abs(t[2] * lam) + abs(t[3])
            worst = max(worst, abs(det - poly) / size)
    print("worst relative difference between eq. (10) and numpy det:", worst)
    assert worst < 1e-12


def test_cubic_coefficients_generic_in_abcd():
    # The closed forms must not rely on AC − B² = D (true only for eq. (7) coefficients).
    ci, cj, d = (1.0, 0.2, 2.0, 0.7), (0.5, -0.3, 1.5, 2.2), 0.8
    t = cubic_coefficients(ci, cj, d)
    for lam in (-1.5, 0.4, 3.0):
        det = np.linalg.det(pencil_member(ci, cj, d, lam).matrix())
        assert ((t[0] * lam + t[1]) * lam + t[2]) * lam + t[3] == pytest.approx(det, rel=1e-12)


# ---------------------------------------------------------------- cubic solver

def numpy_real_roots(coefs, imag_tol):
    z = np.roots(coefs)
    scale = max(np.max(np.abs(z)), 1e-300)
    return np.sort(z[np.abs(z.imag) <= imag_tol * scale].real)


def from_roots(roots, lead=1.0):
    return tuple(lead * np.real(np.poly(roots)))


CUBIC_CASES = [
    ("three simple", [1.0, -2.0, 3.5], 3),
    ("one real", [2.0, 1.0 + 1.0j, 1.0 - 1.0j], 1),
    ("double", [1.5, 1.5, -0.5], 3),
    ("double at zero", [0.0, 0.0, 2.0], 3),
    ("triple", [0.7, 0.7, 0.7], 3),
    ("near double 1e-12", [1.0, 1.0 + 1e-12, -3.0], 3),
    ("near double 1e-9", [1.0, 1.0 + 1e-9, -3.0], 3),
    ("near double 1e-6", [1.0, 1.0 + 1e-6, -3.0], 3),
    ("near-real pair 1e-12", [-3.0, 1.0 + 1e-12j, 1.0 - 1e-12j], 3),
    ("near-real pair 1e-10", [-3.0, 1.0 + 1e-10j, 1.0 - 1e-10j], 3),
    ("complex pair 1e-5", [-3.0, 1.0 + 1e-5j, 1.0 - 1e-5j], 1),
    ("spread magnitudes", [1e-6, 1.0, 1e6], 3),
    ("double small, simple large", [1e-4, 1e-4, 1e4], 3),
    ("double large, simple small", [-1e4, -1e4, 1e-3], 3),
    ("negative pair", [-5.0, -5.0 + 1e-13, 2.0], 3),
]


@pytest.mark.parametrize("name,roots,count", CUBIC_CASES, ids=[c[0] for c in CUBIC_CASES])
@pytest.mark.parametrize("lead", [1.0, -3e-30, 7e25])
def test_real_roots_cubic_constructed(name, roots, count, lead):
    coefs = from_roots(roots, lead)
    got = np.array(real_roots_cubic(*coefs))
    exact = np.sort(np.array([r.real for r in np.atleast_1d(roots) if abs(np.imag(r)) <= 1e-7 * abs(r)]))
    reference = numpy_real_roots(coefs, 1e-6)
    print(name, lead, "solver:", got, "numpy:", reference)
    assert len(got) == count
    assert np.all(np.diff(got) >= 0.0)
    scale = max(abs(r) for r in np.atleast_1d(roots))
    # a double root is only determined to about sqrt(eps) of the roots' magnitude, a triple one to ∛ε
    tol = 2e-5 if name == "triple" else 3e-8
    assert np.allclose(got, exact, rtol=0.0, atol=tol * scale)
    if len(reference) == count:
        assert np.allclose(got, reference, rtol=0.0, atol=10 * tol * scale)


def test_real_roots_cubic_simple_roots_accurate():
    rng = np.random.default_rng(4)
    worst = 0.0
    for _ in range(2000):
        roots = np.sort(rng.uniform(-10.0, 10.0, 3) * 10.0 ** rng.integers(-3, 4, 3))
        gaps = np.diff(roots)
        if np.min(gaps) < 1e-3 * np.max(np.abs(roots)):
            continue
        got = real_roots_cubic(*from_roots(roots, rng.uniform(0.1, 10.0)))
        assert len(got) == 3
        worst = max(worst, float(np.max(np.abs(np.array(got) - roots) / np.max(np.abs(roots)))))
    print("worst relative error on well-separated roots:", worst)
    assert worst < 1e-12


def test_real_roots_cubic_random_vs_numpy():
    rng = np.random.default_rng(5)
    for _ in range(3000):
        coefs = rng.normal(size=4) * 10.0 ** rng.uniform(-3, 3, 4)
        got = np.array(real_roots_cubic(*coefs))
        z = np.roots(coefs)
        scale = np.max(np.abs(z))
        real = np.sort(z[np.abs(z.imag) <= 1e-9 * scale].real)
        complex_ = z[np.abs(z.imag) > 1e-5 * scale]
        if len(real) + len(complex_) < 3:
            continue  # near-double: ambiguous by construction, covered by the constructed cases
        assert len(got) == len(real), (coefs, got, z)
        assert np.allclose(got, real, rtol=0.0, atol=1e-9 * scale), (coefs, got, z)


def test_real_roots_degenerate_leading_coefficient():
    assert real_roots_cubic(0.0, 1.0, -3.0, 2.0) == pytest.approx((1.0, 2.0), rel=1e-15)
    assert real_roots_cubic(0.0, 0.0, 2.0, -1.0) == (0.5,)
    assert real_roots_cubic(0.0, 1.0, 0.0, 1.0) == ()
    got = real_roots_cubic(1e-14, 1.0, -3.0, 2.0)  # big root near -1e14, then 1 and 2
    assert len(got) == 3
    assert got[0] == pytest.approx(-1e14, rel=1e-10)
    assert got[1:] == pytest.approx((1.0, 2.0), rel=1e-12)
    assert real_roots_cubic(1e-320, 1.0, -3.0, 2.0) == pytest.approx((1.0, 2.0), rel=1e-15)
    with pytest.raises(ValueError):
        real_roots_cubic(0.0, 0.0, 0.0, 0.0)


# ---------------------------------------------------------------- hand cases

def test_unit_circles_at_distance_one():
    r = seed_contact((0.0, 0.0), 0.0, 1.0, 1.0, (1.0, 0.0), 0.0, 1.0, 1.0, faithful=True)
    assert r.status == "overlapping" and not r.contained
    expected = np.array([[0.5, math.sqrt(3) / 2], [0.5, -math.sqrt(3) / 2]])
    assert same_points(r.points, expected, 1e-14)
    assert classify(pencil_member(ellipse_coefficients(1, 1, 0), ellipse_coefficients(1, 1, 0), 1.0,
                                  r.lam)) in (ConicType.PARALLEL_LINES, ConicType.INTERSECTING_LINES)


def test_unit_circles_touching_and_separated():
    r = seed_contact((0.0, 0.0), 0.0, 1.0, 1.0, (2.0, 0.0), 0.0, 1.0, 1.0, faithful=True)
    assert r.status == "touching" and not r.contained
    assert same_points(r.points, np.array([[1.0, 0.0]]), 1e-12)
    r = seed_contact((0.0, 0.0), 0.0, 1.0, 1.0, (3.0, 0.0), 0.0, 1.0, 1.0, faithful=True)
    assert r.status == "separated" and len(r.points) == 0 and len(r.roots) == 3
    r = seed_contact((0.0, 0.0), 0.0, 1.0, 1.0, (3.0, 0.0), 0.0, 1.0, 1.0)
    assert r.status == "separated" and r.roots == ()  # bounding-circle exit


def test_four_points_concentric_and_shifted():
    # x²/4 + y² = 1 and x² + y²/4 = 1 meet at (±2/√5, ±2/√5)
    q = 2.0 / math.sqrt(5.0)
    expected = np.array([[q, q], [-q, q], [-q, -q], [q, -q]])
    r = seed_contact((0.0, 0.0), 0.0, 2.0, 1.0, (0.0, 0.0), math.pi / 2, 2.0, 1.0, faithful=True)
    assert r.status == "overlapping" and len(r.points) == 4
    assert same_points(r.points, expected, 1e-13)
    shift = np.array([3.0, -1.5])
    r = seed_contact(shift, 0.0, 2.0, 1.0, shift, math.pi / 2, 2.0, 1.0, faithful=True)
    assert same_points(r.points, expected + shift, 1e-13)
    r = seed_contact((0.0, 0.0), 0.0, 2.0, 1.0, (0.2, 0.1), math.pi / 2, 2.0, 1.0, faithful=True)
    assert r.status == "overlapping" and len(r.points) == 4
    for p in r.points:
        assert implicit(p, (0.0, 0.0), 0.0, 2.0, 1.0)[1] < 1e-12
        assert implicit(p, (0.2, 0.1), math.pi / 2, 2.0, 1.0)[1] < 1e-12


def test_containment():
    r = seed_contact((0.0, 0.0), 0.4, 3.0, 1.5, (0.5, 0.2), 0.0, 0.5, 0.5, faithful=True)
    assert r.status == "overlapping" and r.contained and len(r.points) == 0
    r = seed_contact((0.5, 0.2), 0.0, 0.5, 0.5, (0.0, 0.0), 0.4, 3.0, 1.5, faithful=True)
    assert r.status == "overlapping" and r.contained and len(r.points) == 0
    for ti, tj in ((0.0, 0.0), (0.3, 0.3 + math.pi)):  # identical ellipses
        r = seed_contact((1.0, 1.0), ti, 2.0, 1.0, (1.0, 1.0), tj, 2.0, 1.0, faithful=True)
        assert r.status == "overlapping" and r.contained and len(r.points) == 0
    r = seed_contact((0.0, 0.0), 0.0, 2.0, 2.0, (0.0, 0.0), 0.0, 1.0, 1.0, faithful=True)
    assert r.status == "overlapping" and r.contained
    # internal tangency: a single common point, still containment
    r = seed_contact((0.0, 0.0), 0.0, 2.0, 2.0, (1.0, 0.0), 0.0, 1.0, 1.0, faithful=True)
    assert r.status == "overlapping" and r.contained and len(r.points) == 1


def test_touching_ellipses_along_axes():
    r = seed_contact((0.0, 0.0), 0.0, 2.0, 1.0, (2.5, 0.0), 0.0, 0.5, 0.2, faithful=True)
    assert r.status == "touching" and same_points(r.points, np.array([[2.0, 0.0]]), 1e-9)
    r = seed_contact((0.0, 0.0), 0.0, 2.0, 1.0, (0.0, 1.7), math.pi / 2, 0.7, 0.3, faithful=True)
    assert r.status == "touching" and same_points(r.points, np.array([[0.0, 1.0]]), 1e-9)


# ---------------------------------------------------------------- invariance and random checks

def random_pair(rng, spread=1.0):
    ai, bi, aj, bj = rng.uniform(0.2, 2.0, 4)
    ti, tj = rng.uniform(-math.pi, math.pi, 2)
    ci = rng.uniform(-3.0, 3.0, 2)
    phi = rng.uniform(-math.pi, math.pi)
    dist = rng.uniform(0.0, spread) * (max(ai, bi) + max(aj, bj))
    cj = ci + dist * np.array([math.cos(phi), math.sin(phi)])
    return ci, ti, ai, bi, cj, tj, aj, bj


def test_points_lie_on_both_ellipses_and_count_matches_crossings():
    rng = np.random.default_rng(6)
    checked = 0
    for _ in range(400):
        ci, ti, ai, bi, cj, tj, aj, bj = random_pair(rng)
        n1 = crossings(ci, ti, ai, bi, cj, tj, aj, bj, 4096)
        if n1 != crossings(ci, ti, ai, bi, cj, tj, aj, bj, 16384):
            continue
        checked += 1
        r = seed_contact(ci, ti, ai, bi, cj, tj, aj, bj, faithful=True)
        scale = max(ai, bi, aj, bj)
        assert len(r.points) == n1, (ci, ti, ai, bi, cj, tj, aj, bj, r)
        for p in r.points:
            assert implicit(p, ci, ti, ai, bi)[1] <= 1e-10 * scale
            assert implicit(p, cj, tj, aj, bj)[1] <= 1e-10 * scale
        if n1 >= 2:
            assert r.status == "overlapping"
    print("configurations checked against the crossing count:", checked)
    assert checked > 350


def test_invariant_under_swap_rotation_translation_scaling():
    rng = np.random.default_rng(8)
    for _ in range(300):
        ci, ti, ai, bi, cj, tj, aj, bj = random_pair(rng, spread=1.1)
        ref = seed_contact(ci, ti, ai, bi, cj, tj, aj, bj, faithful=True)
        swapped = seed_contact(cj, tj, aj, bj, ci, ti, ai, bi, faithful=True)
        scale = max(ai, bi, aj, bj)
        assert swapped.status == ref.status and swapped.contained == ref.contained
        assert same_points(swapped.points, ref.points, 1e-9 * scale)
        phi = rng.uniform(-math.pi, math.pi)
        rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
        shift = rng.uniform(-10.0, 10.0, 2)
        zoom = rng.choice([1.0, 1e-4, 1e3])
        moved = seed_contact(zoom * rot @ ci + shift, ti + phi, zoom * ai, zoom * bi,
                             zoom * rot @ cj + shift, tj + phi, zoom * aj, zoom * bj, faithful=True)
        assert moved.status == ref.status and moved.contained == ref.contained
        expected = zoom * ref.points @ rot.T + shift
        assert same_points(moved.points, expected, 1e-9 * zoom * scale + 1e-12)


def test_chosen_member_is_a_real_line_pair():
    rng = np.random.default_rng(9)
    kinds = {ConicType.INTERSECTING_LINES, ConicType.PARALLEL_LINES, ConicType.DOUBLE_LINE}
    for _ in range(300):
        ci, ti, ai, bi, cj, tj, aj, bj = random_pair(rng)
        r = seed_contact(ci, ti, ai, bi, cj, tj, aj, bj, faithful=True)
        if r.lam is None:
            continue
        dx, dy = cj - ci
        d = math.hypot(dx, dy)
        alpha = math.atan2(dy, dx) if d > 0 else 0.0
        s = max(ai, bi, aj, bj)
        member = pencil_member(ellipse_coefficients(ai / s, bi / s, ti - alpha),
                               ellipse_coefficients(aj / s, bj / s, tj - alpha), d / s, r.lam)
        assert classify(member, tol=1e-8) in kinds


def test_bounding_circle_exit_agrees_with_faithful_path():
    rng = np.random.default_rng(10)
    for _ in range(500):
        pair = random_pair(rng, spread=1.5)
        fast, faithful = seed_contact(*pair), seed_contact(*pair, faithful=True)
        assert fast.status == faithful.status
