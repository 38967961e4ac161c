"""Contact geometry: circles exactly, symmetry, continuity, walls."""

import math
from itertools import pairwise

import numpy as np
import pytest

from edem._geometry import pair_geometry, wall_geometry
from edem._pencil import seed_contact
from edem._shapes import CIRCLE, ELLIPSE, RECTANGLE, support


def random_circles(rng):
    ri, rj = rng.uniform(0.1, 2.0, 2)
    ci = rng.uniform(-5.0, 5.0, 2)
    phi = rng.uniform(-math.pi, math.pi)
    dist = rng.uniform(0.0, 1.0) * (ri + rj)
    return ci, ri, ci + dist * np.array([math.cos(phi), math.sin(phi)]), rj, dist


def test_two_circles_depth_is_exact_on_the_ellipse_path():
    rng = np.random.default_rng(11)
    worst, regimes = 0.0, set()
    for _ in range(500):
        ci, ri, cj, rj, dist = random_circles(rng)
        g = pair_geometry(ci, 0.3, ri, ri, cj, -1.0, rj, rj, exact_circles=False)
        regimes.add(len(seed_contact(ci, 0.3, ri, ri, cj, -1.0, rj, rj).points))
        worst = max(worst, abs(g.depth - (ri + rj - dist)) / (ri + rj))
    print("worst relative depth error, circles on the ellipse path:", worst, "point counts seen:", regimes)
    assert worst <= 1e-12
    assert {0, 2} <= regimes


def test_circle_shortcut_equals_ellipse_path():
    rng = np.random.default_rng(12)
    cases = [random_circles(rng)[:4] for _ in range(500)]
    cases += [((0.0, 0.0), 1.0, (0.0, 0.0), 0.5), ((1.0, 2.0), 1.0, (1.0, 2.0), 1.0),
              ((0.0, 0.0), 1.0, (2.0, 0.0), 1.0), ((0.0, 0.0), 1.0, (3.0, 0.0), 1.0),
              ((0.0, 0.0), 2.0, (1.0, 0.0), 1.0)]
    for ci, ri, cj, rj in cases:
        fast = pair_geometry(ci, 0.0, ri, ri, cj, 0.0, rj, rj)
        slow = pair_geometry(ci, 0.7, ri, ri, cj, 2.0, rj, rj, exact_circles=False)
        assert (fast is None) == (slow is None), (ci, ri, cj, rj)
        if fast is None:
            continue
        scale = ri + rj
        assert np.allclose(fast.normal, slow.normal, rtol=0.0, atol=1e-9)
        assert np.allclose(fast.point, slow.point, rtol=0.0, atol=1e-9 * scale)
        assert fast.depth == pytest.approx(slow.depth, rel=0.0, abs=1e-12 * scale)


def random_ellipses(rng, spread=1.0):
    ai, bi, aj, bj = rng.uniform(0.2, 2.0, 4)
    ti, tj = rng.uniform(-math.pi, math.pi, 2)
    ci = rng.uniform(-3.0, 3.0, 2)
    phi = rng.uniform(-math.pi, math.pi)
    dist = rng.uniform(0.0, spread) * (max(ai, bi) + max(aj, bj))
    return ci, ti, ai, bi, ci + dist * np.array([math.cos(phi), math.sin(phi)]), tj, aj, bj


def test_normal_points_from_i_to_j_and_swap_symmetry():
    rng = np.random.default_rng(13)
    counted = 0
    for _ in range(800):
        ci, ti, ai, bi, cj, tj, aj, bj = random_ellipses(rng)
        g = pair_geometry(ci, ti, ai, bi, cj, tj, aj, bj)
        h = pair_geometry(cj, tj, aj, bj, ci, ti, ai, bi)
        assert (g is None) == (h is None)
        if g is None:
            continue
        counted += 1
        scale = max(ai, bi, aj, bj)
        assert math.isclose(np.linalg.norm(g.normal), 1.0, rel_tol=1e-14)
        assert float(np.dot(g.normal, cj - ci)) >= 0.0
        assert g.depth >= 0.0
        assert np.allclose(h.normal, -g.normal, rtol=0.0, atol=1e-9)
        assert h.depth == pytest.approx(g.depth, rel=0.0, abs=1e-10 * scale)
        assert np.allclose(h.point, g.point, rtol=0.0, atol=1e-9 * scale)
    print("overlapping pairs checked:", counted)
    assert counted > 400


def test_two_point_depth_is_sum_of_cap_heights():
    ci, ti, ai, bi = np.array([0.0, 0.0]), 0.3, 2.0, 1.0
    cj, tj, aj, bj = np.array([2.2, 1.0]), 1.0, 1.0, 0.5
    p1, p2 = seed_contact(ci, ti, ai, bi, cj, tj, aj, bj).points
    g = pair_geometry(ci, ti, ai, bi, cj, tj, aj, bj)
    assert abs(float(np.dot(g.normal, p2 - p1))) < 1e-12
    assert np.allclose(g.point, 0.5 * (p1 + p2))
    h_i = support(ELLIPSE, ai, bi, ti, g.normal) - float(np.dot(p1 - ci, g.normal))
    h_j = support(ELLIPSE, aj, bj, tj, -g.normal) + float(np.dot(p1 - cj, g.normal))
    assert h_i > 0.0 and h_j > 0.0
    assert g.depth == pytest.approx(h_i + h_j, rel=1e-12)


def test_touching_geometry():
    g = pair_geometry((0.0, 0.0), 0.0, 1.0, 1.0, (2.0, 0.0), 0.0, 1.0, 1.0, exact_circles=False)
    assert g.depth == 0.0 and np.allclose(g.normal, [1.0, 0.0]) and np.allclose(g.point, [1.0, 0.0])
    g = pair_geometry((0.0, 0.0), 0.0, 2.0, 1.0, (0.0, 1.7), math.pi / 2, 0.7, 0.3)
    assert g.depth == 0.0
    assert np.allclose(g.normal, [0.0, 1.0], atol=1e-7) and np.allclose(g.point, [0.0, 1.0], atol=1e-9)


def sweep(ci, ti, ai, bi, tj, aj, bj, direction, ts):
    out = []
    for t in ts:
        cj = ci + t * np.asarray(direction)
        g = pair_geometry(ci, ti, ai, bi, cj, tj, aj, bj)
        sc = seed_contact(ci, ti, ai, bi, cj, tj, aj, bj)
        regime = "contained" if sc.contained else len(sc.points)
        out.append((t, regime, g))
    return out


@pytest.mark.parametrize("aj,bj,expected", [(0.5, 1.5, {2, 4}), (0.5, 0.4, {2, "contained"})])
def test_depth_continuous_through_containment_and_concentric(aj, bj, expected):
    # Axis-aligned pair moved along the x axis: the chord normal is the centre line in every regime, so
    # the depth is continuous everywhere, through 2 -> 4 points or 2 points -> containment, and through
    # the concentric configuration t = 0.
    ts = np.linspace(-3.5, 3.5, 1401)
    assert 0.0 in ts
    rows = sweep(np.array([0.0, 0.0]), 0.0, 2.0, 1.0, 0.0, aj, bj, (1.0, 0.0), ts)
    depth = np.array([np.nan if g is None else g.depth for _, _, g in rows])
    overlapping = ~np.isnan(depth)
    regimes = {r for (_, r, g) in rows if g is not None}
    print("regimes seen:", regimes)
    assert expected <= regimes
    assert np.all(depth[overlapping] >= 0.0)
    assert np.all(np.isfinite([x for _, _, g in rows if g is not None for x in (*g.normal, *g.point)]))
    step = ts[1] - ts[0]
    jumps = np.abs(np.diff(depth))[overlapping[1:] & overlapping[:-1]]
    print("largest depth change per step:", jumps.max(), "step:", step)
    assert np.all(jumps <= step * (1.0 + 1e-9))
    first = np.flatnonzero(overlapping)[0]
    assert depth[first] <= step  # the depth grows from zero where contact starts


def test_general_sweep_never_nan_and_continuous_within_regimes():
    ci = np.array([0.3, -0.2])
    direction = np.array([math.cos(0.4), math.sin(0.4)])
    ts = np.linspace(-4.0, 4.0, 2001)
    ts[np.argmin(np.abs(ts))] = 0.0
    rows = sweep(ci, 0.3, 2.0, 1.0, 1.1, 0.6, 0.3, direction, ts)
    step = ts[1] - ts[0]
    worst_within, regime_changes = 0.0, []
    for (t0, r0, g0), (t1, r1, g1) in pairwise(rows):
        for g in (g0, g1):
            if g is not None:
                assert np.all(np.isfinite(g.normal)) and np.all(np.isfinite(g.point)) and g.depth >= 0.0
        if g0 is None or g1 is None:
            continue
        change = abs(g1.depth - g0.depth)
        if t0 == 0.0 or t1 == 0.0:
            continue  # coincident centres: the normal is the global x axis by convention, not the limit
        if r0 == r1:
            worst_within = max(worst_within, change / step)
        else:
            regime_changes.append((round(t0, 4), r0, r1, change))
    print("worst depth slope within a regime:", worst_within, "regime changes:", regime_changes)
    # translation by s moves the projections apart by at most s, and the normal turns smoothly
    assert worst_within <= 1.5
    assert {r for _, r, g in rows if g is not None} >= {2, "contained"}


def test_ellipse_on_a_wall():
    a, b = 2.0, 1.0
    floor = 0.1
    for theta in np.linspace(-math.pi, math.pi, 37):
        h = math.sqrt(a * a * math.sin(theta) ** 2 + b * b * math.cos(theta) ** 2)
        d = -(a * a - b * b) * math.sin(theta) * math.cos(theta) / h
        centre = np.array([0.3, floor + h - 0.01])
        contacts = wall_geometry(ELLIPSE, a, b, centre, theta, (5.0, floor), (0.0, 1.0))
        assert len(contacts) == 1
        c = contacts[0]
        assert c.depth == pytest.approx(-(centre[1] - floor - h), abs=1e-14)
        assert np.allclose(c.point, centre + np.array([d, -h]), atol=1e-14)
        assert np.allclose(c.normal, [0.0, -1.0]) and c.feature == 0
        assert wall_geometry(ELLIPSE, a, b, centre + [0.0, 0.02], theta, (5.0, floor), (0.0, 1.0)) == []


def test_circle_on_a_tilted_wall():
    n = np.array([math.cos(2.0), math.sin(2.0)])
    centre = np.array([1.0, 1.0]) + 0.45 * n
    contacts = wall_geometry(CIRCLE, 0.5, 0.5, centre, 1.234, (1.0, 1.0), 3.0 * n)
    assert len(contacts) == 1
    assert contacts[0].depth == pytest.approx(0.05, rel=1e-12)
    assert np.allclose(contacts[0].normal, -n) and np.allclose(contacts[0].point, centre - 0.5 * n)


def test_rectangle_corners_on_a_wall():
    flat = wall_geometry(RECTANGLE, 1.0, 0.5, (0.0, 0.49), 0.0, (0.0, 0.0), (0.0, 1.0))
    assert len(flat) == 2
    assert sorted(tuple(np.round(c.point, 12)) for c in flat) == [(-1.0, -0.01), (1.0, -0.01)]
    assert all(c.depth == pytest.approx(0.01) and np.allclose(c.normal, [0.0, -1.0]) for c in flat)
    assert sorted(c.feature for c in flat) == [2, 3]  # corners (−a, −b), (+a, −b) of rectangle_corners
    angle = 0.2
    lowest = 1.0 * math.sin(angle) + 0.5 * math.cos(angle)
    tilted = wall_geometry(RECTANGLE, 1.0, 0.5, (0.0, lowest - 0.03), angle, (0.0, 0.0), (0.0, 1.0))
    assert len(tilted) == 1
    assert tilted[0].depth == pytest.approx(0.03, rel=1e-12)
    assert np.allclose(tilted[0].point, [-1.0 * math.cos(angle) + 0.5 * math.sin(angle), -0.03])
    assert wall_geometry(RECTANGLE, 1.0, 0.5, (0.0, 0.6), 0.0, (0.0, 0.0), (0.0, 1.0)) == []


def test_unknown_shape_rejected():
    with pytest.raises(ValueError):
        wall_geometry(7, 1.0, 1.0, (0.0, 0.0), 0.0, (0.0, 0.0), (0.0, 1.0))
