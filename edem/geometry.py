"""Contact geometry (normal, point, depth) from the seed test's common points.

The seed stops at "the elements touch or overlap"; this module decides the rest. Conventions: the normal
``n`` is a unit vector from body i to body j, the depth is ≥ 0 (metres), the point is global. ``S_n(u)`` is
the support function of body n about its centre (:func:`edem.shapes.support`).

Two common points p1, p2 (the usual, shallow overlap)
    ``n`` is perpendicular to the chord p1p2, oriented so that ``n·(c_j − c_i) > 0``. The depth is the sum
    of the heights of the two caps cut off by the chord, ``h_i = S_i(n) − (p1 − c_i)·n`` (body i beyond the
    chord, on j's side) and ``h_j = S_j(−n) + (p1 − c_j)·n``; p1 cancels from the sum, which is computed as
    ``S_i(n) + S_j(−n) − (c_j − c_i)·n``, the overlap of the projections of the two bodies on n. The point
    is the chord midpoint. For two circles n is the centre line and the depth exactly ``r_i + r_j − d``.
    When ``|n·(c_j − c_i)| <= 1e-12 L`` (chord parallel to the centre line, or coincident centres; L the
    largest semi-axis) the sign of n is not given by the centres: n then points into the smaller of the
    two caps of body i (``h_i(n) <= h_i(−n)``), which for a shallow overlap is the cap inside body j.
One common point (touching)
    Depth 0, ``n`` the outward normal of ellipse i there (its gradient), point the common point.
Three or four common points, or containment (no crossing, one body inside the other)
    A fallback for deep overlaps: ``n = (c_j − c_i)/|c_j − c_i|`` (the global x axis if the centres
    coincide within 1e-12 L), depth ``S_i(n) + S_j(−n) − (c_j − c_i)·n`` (again the overlap of the
    projections on n), point ``c_i + n (S_i(n) − depth/2)``, the middle of that overlap on the centre
    line. It is never NaN, and continuous in the configuration within its regime except at coincident
    centres themselves: there the centre line has no direction, the global x axis is a convention, and the
    depth differs from its limits unless the approach is along x (no choice could be continuous there).
    An internal tangency (one common point, one body inside the other) belongs here.

The depth is the projection overlap along n in every regime, so it is continuous wherever n is, but n
itself jumps where the regime changes (2 ↔ 3/4 points, 2 points ↔ containment): the chord normal does not
in general coincide with the centre line there. That is acceptable because such configurations mean an
overlap comparable with the bodies' size, far outside normal DEM operation (overlap ≪ size), where the
force law is not meaningful anyway; the fallback only has to push the bodies apart without NaN.
Rounding can make a projection overlap come out a hair below zero; depths are clamped at 0.

Walls (:func:`wall_geometry`)
    The wall plays body j: ``n = −wall_normal``. A circle or an ellipse has one contact, at its deepest
    point (the support point in direction n), with depth ``−(x − wall_point)·wall_normal``; a rectangle
    one per penetrating corner (``feature`` = corner index). Only depths > 0 make contacts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .pencil import seed_contact
from .shapes import CIRCLE, ELLIPSE, RECTANGLE, rectangle_corners, support, support_point

_ALIGN_TOL = 1e-12
"""Relative size (of the largest semi-axis) under which a projection on the centre line counts as zero."""


@dataclass(frozen=True, eq=False)
class ContactGeometry:
    """Contact normal (unit, from body i to body j), contact point (global) and depth (≥ 0, metres).

    ``feature`` tells apart several contacts of one pair: the corner index (0-3, in
    :func:`edem.shapes.rectangle_corners` order) of a rectangle on a wall, 0 otherwise.
    """

    normal: np.ndarray
    point: np.ndarray
    depth: float
    feature: int = 0


def _centre_line(ci, cj, scale):
    """Unit vector from ``ci`` to ``cj``; the global x axis if they coincide within 1e-12 ``scale``."""
    dx, dy = cj[0] - ci[0], cj[1] - ci[1]
    dist = math.hypot(dx, dy)
    if dist <= _ALIGN_TOL * scale:
        return np.array([1.0, 0.0])
    return np.array([dx / dist, dy / dist])


def _overlap(n, ci, theta_i, ai, bi, cj, theta_j, aj, bj):
    """Overlap ``S_i(n) + S_j(−n) − (c_j − c_i)·n`` of the projections on ``n`` and ``S_i(n)``."""
    si = support(ELLIPSE, ai, bi, theta_i, n)
    sj = support(ELLIPSE, aj, bj, theta_j, -n)
    return si + sj - float(np.dot(cj - ci, n)), si


def _fallback(ci, theta_i, ai, bi, cj, theta_j, aj, bj, scale):
    n = _centre_line(ci, cj, scale)
    depth, si = _overlap(n, ci, theta_i, ai, bi, cj, theta_j, aj, bj)
    depth = max(depth, 0.0)
    return ContactGeometry(n, ci + n * (si - 0.5 * depth), depth)


def _chord(p1, p2, ci, theta_i, ai, bi, cj, theta_j, aj, bj, scale):
    t = p2 - p1
    n = np.array([-t[1], t[0]]) / math.hypot(t[0], t[1])
    along = float(np.dot(cj - ci, n))
    if abs(along) <= _ALIGN_TOL * scale:
        offset = float(np.dot(p1 - ci, n))
        cap = support(ELLIPSE, ai, bi, theta_i, n) - offset
        cap_opposite = support(ELLIPSE, ai, bi, theta_i, -n) + offset
        if cap > cap_opposite:
            n = -n
    elif along < 0.0:
        n = -n
    depth, _ = _overlap(n, ci, theta_i, ai, bi, cj, theta_j, aj, bj)
    return ContactGeometry(n, 0.5 * (p1 + p2), max(depth, 0.0))


def _tangent(p, ci, theta_i, ai, bi):
    c, s = math.cos(theta_i), math.sin(theta_i)
    rx, ry = p[0] - ci[0], p[1] - ci[1]
    u, v = (rx * c + ry * s) / (ai * ai), (-rx * s + ry * c) / (bi * bi)
    gx, gy = u * c - v * s, u * s + v * c
    g = math.hypot(gx, gy)
    return ContactGeometry(np.array([gx / g, gy / g]), p.copy(), 0.0)


def _circles(ci, ri, cj, rj):
    """Exact geometry of two circles, with the same regimes and formulas as the ellipse path."""
    scale = max(ri, rj)
    dist = math.hypot(cj[0] - ci[0], cj[1] - ci[1])
    if dist > ri + rj:
        return None
    n = _centre_line(ci, cj, scale)
    depth = max(ri + rj - float(np.dot(cj - ci, n)), 0.0)
    if dist == ri + rj:
        return ContactGeometry(n, ci + ri * n, 0.0)
    if dist > abs(ri - rj):
        return ContactGeometry(n, ci + n * (dist * dist + ri * ri - rj * rj) / (2.0 * dist), depth)
    return ContactGeometry(n, ci + n * (ri - 0.5 * depth), depth)


def pair_geometry(ci, theta_i: float, ai: float, bi: float, cj, theta_j: float, aj: float, bj: float,
                  exact_circles: bool = True) -> ContactGeometry | None:
    """Contact geometry of ellipses i and j (arguments as :func:`edem.pencil.seed_contact`).

    Returns None when they are separated. With ``exact_circles`` two circles (``a == b`` for both) take a
    closed-form path that gives the same result as the ellipse path.
    """
    ci = np.asarray(ci, dtype=float)
    cj = np.asarray(cj, dtype=float)
    if exact_circles and ai == bi and aj == bj:
        return _circles(ci, ai, cj, aj)
    contact = seed_contact(ci, theta_i, ai, bi, cj, theta_j, aj, bj)
    if contact.status == "separated":
        return None
    scale = max(ai, bi, aj, bj)
    points = contact.points
    if contact.contained or len(points) >= 3:
        return _fallback(ci, theta_i, ai, bi, cj, theta_j, aj, bj, scale)
    if len(points) == 1:
        return _tangent(points[0], ci, theta_i, ai, bi)
    return _chord(points[0], points[1], ci, theta_i, ai, bi, cj, theta_j, aj, bj, scale)


def wall_geometry(shape_code: int, a: float, b: float, centre, angle: float, wall_point,
                  wall_normal) -> list[ContactGeometry]:
    """Contacts of a body with a straight wall (half-plane ``(x − wall_point)·wall_normal < 0`` is solid).

    ``wall_normal`` points from the wall into the free side (it is normalised here). Each contact has
    normal ``−wall_normal`` (from the body into the wall, the wall playing body j) and depth
    ``−(x − wall_point)·wall_normal > 0`` at its point x: for a circle or an ellipse the one deepest point
    (the support point in direction ``−wall_normal``), for a rectangle every penetrating corner. Nothing is
    returned at depth ≤ 0.
    """
    nw = np.asarray(wall_normal, dtype=float)
    nw = nw / math.hypot(nw[0], nw[1])
    centre = np.asarray(centre, dtype=float)
    wall_point = np.asarray(wall_point, dtype=float)
    if shape_code == RECTANGLE:
        candidates = centre + rectangle_corners(a, b, angle)
    elif shape_code in (CIRCLE, ELLIPSE):
        candidates = [centre + support_point(shape_code, a, b, angle, -nw)]
    else:
        raise ValueError(f"unknown shape code {shape_code}")
    contacts = []
    for feature, x in enumerate(candidates):
        depth = -float(np.dot(x - wall_point, nw))
        if depth > 0.0:
            contacts.append(ContactGeometry(-nw, np.array(x, dtype=float), depth, feature))
    return contacts
