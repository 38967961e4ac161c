"""Following two common points from the previous step (edem._follow._follow) instead of the seed's test.

Whenever the follow accepts, the seed's test at the same configuration finds exactly two common points
(not containment) and the same two, to round-off; where the boundaries meet in four points the follow
refuses (its certificate of "only two" fails) and the seed's test decides. Each test prints its figures
before it asserts.
"""

import math

import numpy as np

from edem import _follow as follow
from edem import _geometry as geometry
from edem import _pencil as pencil
from tests.core.test_kernels import random_body, random_pairs


def _local(centre, angle, point):
    """``point`` (global) in the frame of a body at ``centre`` turned by ``angle``."""
    c, s = math.cos(angle), math.sin(angle)
    dx, dy = point[0] - centre[0], point[1] - centre[1]
    return dx * c + dy * s, -dx * s + dy * c


def _seed(ci, ti, ai, bi, cj, tj, aj, bj):
    return pencil.seed_points(ci[0], ci[1], math.cos(ti), math.sin(ti), ai, bi, cj[0], cj[1], math.cos(tj),
                              math.sin(tj), aj, bj, False)[:3]


def _follow(ci, ti, ai, bi, cj, tj, aj, bj, guess):
    """follow.follow for bodies given by centre and angle; guess and result in i's frame."""
    ox, oy = _local(ci, ti, cj)
    scale = max(ai, bi, aj, bj)
    return follow.follow(ai, bi, 1.0 / ai ** 2, 1.0 / bi ** 2, ox, oy, math.cos(tj - ti), math.sin(tj - ti),
                         aj, bj, 1.0 / aj ** 2, 1.0 / bj ** 2, guess, scale)


def _support_point(a, b, t, ux, uy):
    """The point of an ellipse (centred at 0, turned by t) farthest along the unit vector u."""
    c, s = math.cos(t), math.sin(t)
    px, py = ux * c + uy * s, -ux * s + uy * c
    h = math.hypot(a * px, b * py)
    ka, kb = a * a * px / h, b * b * py / h
    return np.array([ka * c - kb * s, ka * s + kb * c])


def shallow_pairs(n, seed):
    """Pairs of ellipses overlapping as in DEM: touching with a random common normal u, then body j moved
    along −u by 1e-4 to 2e-2 of the smallest semi-axis."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        ai, bi = random_body(rng, circle_share=0.0)
        aj, bj = random_body(rng, circle_share=0.0)
        ti, tj, direction = rng.uniform(0.0, 2.0 * math.pi, 3)
        ux, uy = math.cos(direction), math.sin(direction)
        overlap = 10.0 ** rng.uniform(-4.0, math.log10(2e-2)) * min(ai, bi, aj, bj)
        ci = rng.uniform(-1.0, 1.0, 2)
        cj = ci + _support_point(ai, bi, ti, ux, uy) - _support_point(aj, bj, tj, -ux, -uy)
        yield ci, ti, ai, bi, cj - overlap * np.array([ux, uy]), tj, aj, bj


def _gap(got, ref, scale):
    """Distance (over scale) between two unordered point pairs."""
    got, ref = np.reshape(got, (2, 2)), np.reshape(ref, (2, 2))
    straight = np.abs(got - ref).max()
    swapped = np.abs(got[::-1] - ref).max()
    return min(straight, swapped) / scale


def _moved(rng, pairs, step):
    """Each two-point pair of ``pairs`` with body j then moved and turned by ``step(scale, depth)``:
    (pair, moved centre, moved angle, the seed's old points in i's frame, depth)."""
    for ci, ti, ai, bi, cj, tj, aj, bj in pairs:
        npts, contained, pts = _seed(ci, ti, ai, bi, cj, tj, aj, bj)
        if npts != 2 or contained:
            continue
        scale = max(ai, bi, aj, bj)
        depth = geometry.pair_contact(ci[0], ci[1], math.cos(ti), math.sin(ti), ai, bi, cj[0], cj[1],
                                      math.cos(tj), math.sin(tj), aj, bj, True)[5]
        move = step(scale, depth)
        yield ((ci, ti, ai, bi, cj, tj, aj, bj), cj + move * rng.normal(size=2),
               tj + move / scale * rng.normal(), _local(ci, ti, pts[0:2]) + _local(ci, ti, pts[2:4]))


def _check(moved):
    """(followed, tried, worst deviation from the seed's points over the largest semi-axis)."""
    followed = tried = 0
    worst = 0.0
    for (ci, ti, ai, bi, _, _, aj, bj), cj, tj, guess in moved:
        tried += 1
        found, out = _follow(ci, ti, ai, bi, cj, tj, aj, bj, guess)
        if not found:
            continue
        followed += 1
        npts, contained, pts = _seed(ci, ti, ai, bi, cj, tj, aj, bj)
        assert (npts, contained) == (2, False), (ci, ti, ai, bi, cj, tj, aj, bj)
        ref = _local(ci, ti, pts[0:2]) + _local(ci, ti, pts[2:4])
        worst = max(worst, _gap(out, ref, max(ai, bi, aj, bj)))
    return followed, tried, worst


def test_followed_points_are_the_seeds_points():
    """Two-point pairs, body j then moved: followed from the old points, every accepted result is the
    seed's two points at the new place, to round-off. On DEM overlaps (1e-4 to 2e-2 of the smallest
    semi-axis) moved by a time step's share of the depth (1e-3 to 0.1 of it) the follow engages; on deep
    overlaps (any depth, moves of 1e-5 to 1e-2 of the largest semi-axis) it may leave the pair to the
    seed's test, but never accepts wrong points."""
    rng = np.random.default_rng(7)
    shallow = _check(_moved(rng, shallow_pairs(2000, seed=12),
                            lambda scale, depth: depth * 10.0 ** rng.uniform(-3.0, -1.0)))
    deep = _check(_moved(rng, random_pairs(3000, seed=11),
                         lambda scale, depth: scale * 10.0 ** rng.uniform(-5.0, -2.0)))
    for name, (followed, tried, worst) in (("DEM overlaps", shallow), ("deep overlaps", deep)):
        print(f"{name}: {followed} of {tried} two-point pairs followed; worst point against the seed's "
              f"{worst:.2e} of the largest semi-axis")
    assert max(shallow[2], deep[2]) < 1e-10
    assert shallow[1] > 1000 and shallow[0] >= 0.99 * shallow[1]  # the fast path of persistent contacts
    assert deep[0] > 0.2 * deep[1]


def test_four_common_points_are_refused():
    """Two ellipses crossed (four common points): from any two of the four, the follow refuses."""
    cases = 0
    for ratio in (1.5, 2.0, 3.0):
        for offset in (0.0, 0.05, 0.2):
            for turn in (math.pi / 2, math.pi / 3):
                ci, ti, ai, bi = (0.0, 0.0), 0.1, 0.02 * ratio, 0.02
                cj, tj = (offset * 0.02, 0.3 * offset * 0.02), 0.1 + turn
                npts, contained, pts = _seed(ci, ti, ai, bi, cj, tj, ai, bi)
                assert npts == 4, (ratio, offset, turn, npts)
                local = [_local(ci, ti, pts[2 * k:2 * k + 2]) for k in range(4)]
                for p in range(4):
                    for q in range(p + 1, 4):
                        found, out = _follow(ci, ti, ai, bi, cj, tj, ai, bi, local[p] + local[q])
                        assert not found, (ratio, offset, turn, p, q, out)
                        cases += 1
    print(f"{cases} starts from two of four common points: all refused")
