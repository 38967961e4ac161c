"""Contact geometry (normal, point, depth) from the seed test's common points.

The seed stops at "the elements touch or overlap"; this module decides the rest. Conventions: the normal
``n`` is a unit vector from body i to body j, the depth is ≥ 0 (metres), the point is global. ``S_n(u)`` is
the support function of body n about its centre (:func:`edem._primitives.support`).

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

This is the one implementation of the contact geometry: the compiled functions below are what the kernels'
time loop (:mod:`edem._kernels`, through :mod:`edem._follow`) and the readable loop (:mod:`edem._readable`,
through :func:`pair_geometry` and :func:`wall_geometry`) both evaluate. They take body angles as their
cosine and sine, and compute the chord geometry in body i's frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._jit import frame, hypot, inline, kernel
from ._pencil import seed_points
from ._primitives import direction, ellipse_point, ellipse_support, rectangle_corner, unit
from ._shapes import CIRCLE, ELLIPSE, RECTANGLE

ALIGN_TOL = 1e-12
"""Relative size (of the largest semi-axis) under which a projection on the centre line counts as zero."""


@inline
def _overlap(nx, ny, xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj):
    nu_i, nv_i = frame(ci, si, nx, ny)
    nu_j, nv_j = frame(cj, sj, -nx, -ny)
    s_i, s_j = ellipse_support(ai, bi, nu_i, nv_i), ellipse_support(aj, bj, nu_j, nv_j)
    return s_i + s_j - ((xj - xi) * nx + (yj - yi) * ny), s_i


@inline
def _centre_line(xi, yi, xj, yj, scale):
    dx, dy = xj - xi, yj - yi
    dist = hypot(dx, dy)
    if dist <= ALIGN_TOL * scale:
        return 1.0, 0.0
    return dx / dist, dy / dist


@inline
def _circles(xi, yi, ri, xj, yj, rj):
    """(found, nx, ny, px, py, depth) of two circles: the same regimes and formulas as the ellipse path."""
    scale = max(ri, rj)
    dist = hypot(xj - xi, yj - yi)
    if dist > ri + rj:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    nx, ny = _centre_line(xi, yi, xj, yj, scale)
    depth = max(ri + rj - ((xj - xi) * nx + (yj - yi) * ny), 0.0)
    if dist == ri + rj:
        return True, nx, ny, xi + ri * nx, yi + ri * ny, 0.0
    if dist > abs(ri - rj):
        s = dist * dist + ri * ri - rj * rj
        return True, nx, ny, xi + nx * s / (2.0 * dist), yi + ny * s / (2.0 * dist), depth
    return True, nx, ny, xi + nx * (ri - 0.5 * depth), yi + ny * (ri - 0.5 * depth), depth


@inline
def _from_points(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj, npts, contained, pts):
    """(found, nx, ny, px, py, depth) of two ellipses from the seed's result other than two common points
    (separated, touching, three or four points, containment)."""
    scale = max(max(ai, bi), max(aj, bj))
    if npts == 0 and not contained:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    if npts == 1 and not contained:  # touching: the outward normal of ellipse i there
        rx, ry = pts[0] - xi, pts[1] - yi
        u, v = (rx * ci + ry * si) / (ai * ai), (-rx * si + ry * ci) / (bi * bi)
        gx, gy = u * ci - v * si, u * si + v * ci
        g = hypot(gx, gy)
        return True, gx / g, gy / g, pts[0], pts[1], 0.0
    nx, ny = _centre_line(xi, yi, xj, yj, scale)
    depth, s_i = _overlap(nx, ny, xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj)
    depth = max(depth, 0.0)
    return True, nx, ny, xi + nx * (s_i - 0.5 * depth), yi + ny * (s_i - 0.5 * depth), depth


@inline
def _chord(xi, yi, ci, si, ai, bi, ox, oy, cr, sr, aj, bj, local, scale):
    """(found, nx, ny, px, py, depth) of two ellipses from their two common points, as
    :func:`edem._geometry.pair_geometry`: the chord's normal towards j, the chord's midpoint, the depth
    along the normal. Computed in ellipse i's frame (``local``: the points there; ellipse j centred at
    (ox, oy) there, with axes (cr, sr), (−sr, cr)); normal and point returned global."""
    tx, ty = local[2] - local[0], local[3] - local[1]
    length = hypot(tx, ty)
    nx, ny = -ty / length, tx / length
    along = ox * nx + oy * ny
    if abs(along) <= ALIGN_TOL * scale:  # centres on the chord's line: towards i's smaller cap
        offset = local[0] * nx + local[1] * ny
        support = ellipse_support(ai, bi, nx, ny)  # S(n) = S(−n)
        if support - offset > support + offset:
            nx, ny, along = -nx, -ny, -along
    elif along < 0.0:
        nx, ny, along = -nx, -ny, -along
    ux, uy = frame(cr, sr, nx, ny)  # the normal in j's frame
    depth = ellipse_support(ai, bi, nx, ny) + ellipse_support(aj, bj, ux, uy) - along
    gx, gy = frame(ci, -si, nx, ny)
    mx, my = frame(ci, -si, 0.5 * (local[0] + local[2]), 0.5 * (local[1] + local[3]))
    return True, gx, gy, xi + mx, yi + my, max(depth, 0.0)



@inline
def _wall_contact(code, a, b, x, y, c, s, wx, wy, nx, ny, feature):
    """(depth, px, py) of one feature of a body on a wall
    (``(nx, ny)`` unit; the feature is the corner of a rectangle, else 0); a contact where depth > 0."""
    if code == RECTANGLE:
        cx, cy = rectangle_corner(a, b, c, s, feature)
    else:
        _, cx, cy = ellipse_point(a, b, c, s, -nx, -ny)
    px, py = x + cx, y + cy
    return -((px - wx) * nx + (py - wy) * ny), px, py


@inline
def _seeded(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj):
    """(found, nx, ny, px, py, depth, chord, local) of two ellipses from the seed's test: ``chord`` when the
    geometry came from two common points, ``local`` those points in body i's frame (else zeros). The seed's
    test is called, not inlined: it runs on a few per cent of the pairs only (the rest are followed), and
    inlining its body into every caller multiplied the kernels' first compile time (measured under the same
    load: 145 s of CPU inlined, 43 s called, 62 s before the rework; the test alone compiles in 8 s)."""
    npts, contained, pts, _, _ = seed_points(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj, False)
    if npts != 2 or contained:
        found, nx, ny, px, py, depth = _from_points(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj, npts,
                                                    contained, pts)
        return found, nx, ny, px, py, depth, False, (0.0, 0.0, 0.0, 0.0)
    p1x, p1y = frame(ci, si, pts[0] - xi, pts[1] - yi)
    p2x, p2y = frame(ci, si, pts[2] - xi, pts[3] - yi)
    local = (p1x, p1y, p2x, p2y)
    ox, oy = frame(ci, si, xj - xi, yj - yi)  # j's centre and axes in i's frame
    cr, sr = cj * ci + sj * si, sj * ci - cj * si
    found, nx, ny, px, py, depth = _chord(xi, yi, ci, si, ai, bi, ox, oy, cr, sr, aj, bj, local,
                                          max(max(ai, bi), max(aj, bj)))
    return found, nx, ny, px, py, depth, True, local


@kernel
def pair_contact(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj, exact_circles):
    """(found, nx, ny, px, py, depth) of two bodies from the seed's test (two circles in closed form with
    ``exact_circles``); angles given by their cos and sin."""
    if exact_circles and ai == bi and aj == bj:
        return _circles(xi, yi, ai, xj, yj, aj)
    return _seeded(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj)[:6]


WALL_FEATURES = 6
"""Contacts a body may have with one wall, each a ``feature``: a rectangle's corners 0–3 on the wall's face
(a circle or an ellipse: its deepest point, 0), and a segment's end points 4 and 5 inside the body."""
START, END = 4, 5


@inline
def _nearest_on_ellipse(a, b, y0, y1):
    """The point of the ellipse x²/a² + y²/b² = 1 nearest to (y0, y1), a point inside it (the ellipse's
    frame): x_k = a_k² y_k/(t + a_k²) at the root t ∈ (−min(a, b)², 0] of
    Σ (a_k y_k/(t + a_k²))² = 1, found by bisection (Eberly, "Distance from a point to an ellipse")."""
    s0, s1 = (1.0 if y0 >= 0.0 else -1.0), (1.0 if y1 >= 0.0 else -1.0)
    z0, z1 = abs(y0), abs(y1)
    if a == b:  # a circle: along the radius (the x axis from the centre itself)
        r = hypot(z0, z1)
        return (s0 * a, 0.0) if r == 0.0 else (s0 * a * z0 / r, s1 * a * z1 / r)
    swap = a < b  # the first axis the larger
    if swap:
        a, b, z0, z1 = b, a, z1, z0
    if z1 == 0.0 and z0 < (a * a - b * b) / a:  # on the major axis, inside its evolute: off the axis
        x0 = a * a * z0 / (a * a - b * b)
        x1 = b * math.sqrt(max(0.0, 1.0 - (x0 / a) ** 2))
    else:
        lo, hi = -b * b, 0.0
        for _ in range(200):
            t = 0.5 * (lo + hi)
            if t <= lo or t >= hi:
                break
            if (a * z0 / (t + a * a)) ** 2 + (b * z1 / (t + b * b)) ** 2 > 1.0:
                lo = t
            else:
                hi = t
        t = 0.5 * (lo + hi)
        x0, x1 = a * a * z0 / (t + a * a), b * b * z1 / (t + b * b)
    if swap:
        x0, x1 = x1, x0
    return s0 * x0, s1 * x1


@inline
def _inside_point(code, a, b, x, y, c, s, ex, ey):
    """(depth, qx, qy, nx, ny) of the point (ex, ey) against a body: its distance to the body's boundary,
    the nearest boundary point q and the body's outward normal there, if the point is inside (else depth
    ≤ 0)."""
    lx, ly = (ex - x) * c + (ey - y) * s, -(ex - x) * s + (ey - y) * c
    if code == RECTANGLE:
        dx, dy = a - abs(lx), b - abs(ly)
        if dx <= 0.0 or dy <= 0.0:
            return 0.0, 0.0, 0.0, 0.0, 0.0
        if dx < dy:
            qx, qy, ux, uy, depth = (a if lx >= 0.0 else -a), ly, (1.0 if lx >= 0.0 else -1.0), 0.0, dx
        else:
            qx, qy, ux, uy, depth = lx, (b if ly >= 0.0 else -b), 0.0, (1.0 if ly >= 0.0 else -1.0), dy
    else:
        if (lx / a) ** 2 + (ly / b) ** 2 >= 1.0:
            return 0.0, 0.0, 0.0, 0.0, 0.0
        qx, qy = _nearest_on_ellipse(a, b, lx, ly)
        gx, gy = qx / (a * a), qy / (b * b)  # the gradient: the outward normal
        g = hypot(gx, gy)
        ux, uy, depth = gx / g, gy / g, hypot(qx - lx, qy - ly)
    return depth, x + qx * c - qy * s, y + qx * s + qy * c, ux * c - uy * s, ux * s + uy * c


@inline
def _wall_feature(code, a, b, x, y, c, s, wx, wy, nx, ny, ux, uy, length, feature):
    """(depth, px, py, nx, ny) of one feature of a body on a wall: an infinite wall (``length`` 0: the
    half-plane (x − w)·n < 0 solid, n its unit normal) or a segment from (wx, wy) along the unit (ux, uy)
    over ``length``, both of whose faces act (n its left normal) and whose ends are rounded. The returned
    normal points from the body into the wall, the point is the body's (its deepest point in the wall, or a
    segment end's nearest boundary point); a contact where depth > 0.

    On a segment the face facing the body's centre acts where the feature (the body's deepest point beyond
    the segment's line, or a rectangle's corner) projects within the segment; an end point inside the body
    acts through its nearest boundary point (depth the distance to it): for a circle or an ellipse only the
    end beyond which its deepest point projects, so that face and end never act together, and the contact
    is continuous where it passes from one to the other."""
    if length == 0.0:
        if feature >= START:
            return 0.0, 0.0, 0.0, 0.0, 0.0
        depth, px, py = _wall_contact(code, a, b, x, y, c, s, wx, wy, nx, ny, feature)
        return depth, px, py, -nx, -ny
    if (x - wx) * nx + (y - wy) * ny < 0.0:  # the face towards the centre
        nx, ny = -nx, -ny
    if feature < START:
        depth, px, py = _wall_contact(code, a, b, x, y, c, s, wx, wy, nx, ny, feature)
        along = (px - wx) * ux + (py - wy) * uy
        if along < 0.0 or along > length:
            return 0.0, 0.0, 0.0, 0.0, 0.0
        return depth, px, py, -nx, -ny
    ex, ey = (wx, wy) if feature == START else (wx + length * ux, wy + length * uy)
    if code != RECTANGLE:  # only the end beyond which the deepest point projects
        _, px, py = _wall_contact(code, a, b, x, y, c, s, wx, wy, nx, ny, 0)
        along = (px - wx) * ux + (py - wy) * uy
        if (along >= 0.0) if feature == START else (along <= length):
            return 0.0, 0.0, 0.0, 0.0, 0.0
    depth, qx, qy, mx, my = _inside_point(code, a, b, x, y, c, s, ex, ey)
    return depth, qx, qy, mx, my


wall_contact = kernel(_wall_feature.py_func)


@dataclass(frozen=True, eq=False)
class ContactGeometry:
    """Contact normal (unit, from body i to body j), contact point (global) and depth (≥ 0, metres).

    ``feature`` tells apart several contacts of one pair: the corner index (0-3, in
    :func:`edem._shapes.rectangle_corners` order) of a rectangle on a wall, 0 otherwise.
    """

    normal: np.ndarray
    point: np.ndarray
    depth: float
    feature: int = 0


def pair_geometry(centre_i, theta_i: float, ai: float, bi: float, centre_j, theta_j: float, aj: float,
                  bj: float, exact_circles: bool = True) -> ContactGeometry | None:
    """Contact geometry of ellipses i and j: their centres ``(x, y)``, angles (radians, counter-clockwise)
    and semi-axes along their own x and y axes (as :func:`edem._pencil.seed_contact`).

    Returns None when they are separated. With ``exact_circles`` two circles (``a == b`` for both) take a
    closed-form path that gives the same result as the ellipse path.
    """
    found, nx, ny, px, py, depth = pair_contact(
        float(centre_i[0]), float(centre_i[1]), math.cos(theta_i), math.sin(theta_i), float(ai), float(bi),
        float(centre_j[0]), float(centre_j[1]), math.cos(theta_j), math.sin(theta_j), float(aj), float(bj),
        exact_circles)
    return ContactGeometry(np.array([nx, ny]), np.array([px, py]), depth) if found else None


def wall_features(shape_code: int, segment: bool) -> tuple[int, ...]:
    """The features (:data:`WALL_FEATURES`) a body of ``shape_code`` may touch a wall with: a rectangle's
    corners (and a segment's ends), a circle's or an ellipse's deepest point (and a segment's ends)."""
    corners = (0, 1, 2, 3) if shape_code == RECTANGLE else (0,)
    return corners + (START, END) if segment else corners


def wall_geometry(shape_code: int, a: float, b: float, centre, angle: float, wall_point,
                  wall_normal, end=None) -> list[ContactGeometry]:
    """Contacts of a body with a straight wall: the half-plane ``(x − wall_point)·wall_normal < 0`` is
    solid, or with ``end`` the segment from ``wall_point`` to ``end`` (both faces, rounded ends).

    ``wall_normal`` points from the wall into the free side (it is normalised here; a segment's is
    recomputed from its ends). Each contact has its normal from the body into the wall (the wall playing
    body j) and its depth > 0: on a face ``−(x − wall_point)·n`` at the point x, for a circle or an ellipse
    the one deepest point (the support point in direction −n), for a rectangle every penetrating corner,
    on a segment only where that point projects within it; a segment's end point inside the body acts
    along the body's normal at its nearest boundary point (:func:`_wall_feature`). Nothing is returned at
    depth ≤ 0.
    """
    if shape_code not in (CIRCLE, ELLIPSE, RECTANGLE):
        raise ValueError(f"unknown shape code {shape_code}")
    wx, wy = float(wall_point[0]), float(wall_point[1])
    if end is None:
        (nx, ny), ux, uy, length = unit(wall_normal[0], wall_normal[1]), 0.0, 0.0, 0.0
    else:
        ux, uy, length = direction(end[0] - wx, end[1] - wy)
        nx, ny = -uy, ux
    c, s = math.cos(angle), math.sin(angle)
    contacts = []
    for feature in wall_features(shape_code, end is not None):
        depth, px, py, mx, my = wall_contact(shape_code, a, b, float(centre[0]), float(centre[1]), c, s,
                                             wx, wy, nx, ny, ux, uy, length, feature)
        if depth > 0.0:
            contacts.append(ContactGeometry(np.array([mx, my]), np.array([px, py]), depth, feature))
    return contacts
