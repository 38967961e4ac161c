"""Shape and space primitives, each defined once: a shape's support function and support point, a wall's
unit normal and direction, a point's distance to a wall, and the sink rule. Compiled (inlined into the
kernels, :mod:`edem._geometry`, :mod:`edem._follow`) and, where arrays need them, vectorised over arrays
(numba ufuncs of the same functions) for the loader, the sinks and the harness.

A shape lies in its body frame (:mod:`edem._shapes`): half-sizes ``a`` along the body's x axis and ``b`` along
its y axis, turned by the body's angle, given by its cosine and sine (c, s). Its support function
h(u) = max x·u over the shape, for a shape centred at the origin, is √((a u')² + (b v')²) for an ellipse
or a circle and a|u'| + b|v'| for a rectangle, (u', v') the direction in the body's frame; the support
point is where that maximum is reached.

A wall is an infinite line (a point and the unit normal of its free side) or a segment (its start, unit
direction and length, :attr:`edem._case.Wall.axis`; both faces act). A sink takes a body whose centre lies
in its region [x0, x1] × [y0, y1], edges included (:mod:`edem._sinks`).
"""

from __future__ import annotations

import math

import numba
from numba import prange

from ._jit import frame, inline, parallel_twin
from ._shapes import RECTANGLE


@inline
def ellipse_support(a, b, u, v):
    """h of an ellipse (or a circle) along the direction (u, v) given in its own frame."""
    return math.sqrt((a * u) ** 2 + (b * v) ** 2)


@inline
def support(code, a, b, c, s, ux, uy):
    """h(u) of a shape turned by (c, s), for the global direction (ux, uy)."""
    u, v = frame(c, s, ux, uy)
    if code == RECTANGLE:
        return a * abs(u) + b * abs(v)
    return ellipse_support(a, b, u, v)


supports = numba.vectorize(["float64(int64, float64, float64, float64, float64, float64, float64)"],
                           cache=True)(support.py_func)
""":func:`support` over arrays (numpy broadcasting)."""


@inline
def ellipse_point(a, b, c, s, ux, uy):
    """(h, x, y): the support of an ellipse (or a circle) turned by (c, s) along (ux, uy), and its support
    point there relative to its centre, R diag(a², b²) Rᵀu / h(u)."""
    u, v = frame(c, s, ux, uy)
    h = ellipse_support(a, b, u, v)
    ka, kb = a * a * u / h, b * b * v / h
    return h, ka * c + kb * -s, ka * s + kb * c


@inline
def rectangle_corner(a, b, c, s, k):
    """Corner k (0–3, counter-clockwise from (+a, +b)) of a rectangle turned by (c, s), relative to its
    centre."""
    sx, sy = (1.0, -1.0, -1.0, 1.0)[k], (1.0, 1.0, -1.0, -1.0)[k]
    return sx * a * c + sy * b * -s, sx * a * s + sy * b * c


@inline
def support_point(code, a, b, c, s, ux, uy):
    """(x, y): the point of a shape turned by (c, s) farthest along (ux, uy), relative to its centre; for a
    rectangle the corner that way (on a tie the corner with the positive sign; rectangle contacts take each
    corner instead, :func:`edem._geometry._wall_contact`)."""
    if code == RECTANGLE:
        u, v = frame(c, s, ux, uy)
        sa, sb = math.copysign(a, u), math.copysign(b, v)
        return sa * c + sb * -s, sa * s + sb * c
    _, x, y = ellipse_point(a, b, c, s, ux, uy)
    return x, y


def direction(x: float, y: float) -> tuple[float, float, float]:
    """(x/L, y/L, L), L = |(x, y)|: a unit vector and the length it was made from."""
    length = math.hypot(x, y)
    return x / length, y / length, length


def unit(x: float, y: float) -> tuple[float, float]:
    """(x, y) divided by its length: a wall's unit normal (:func:`direction` without the length)."""
    return direction(x, y)[:2]


@inline
def segment_distance(rx, ry, ux, uy, length):
    """Distance to a segment of unit direction (ux, uy) and ``length`` of the point (rx, ry) relative to its
    start."""
    t = min(max(rx * ux + ry * uy, 0.0), length)
    return math.hypot(rx - t * ux, ry - t * uy)


@inline
def wall_distance(x, y, wx, wy, nx, ny, ux, uy, length):
    """The point (x, y)'s signed distance to an infinite wall through (wx, wy) of unit normal (nx, ny)
    (negative behind it; ``length`` 0), or its distance to a segment from (wx, wy) along (ux, uy)."""
    rx, ry = x - wx, y - wy
    if length > 0.0:
        return segment_distance(rx, ry, ux, uy, length)
    return rx * nx + ry * ny


wall_distances = numba.vectorize(["float64(float64, float64, float64, float64, float64, float64, float64, "
                                  "float64, float64)"], cache=True)(wall_distance.py_func)
""":func:`wall_distance` over arrays (numpy broadcasting)."""


@inline
def in_region(x, y, x0, y0, x1, y1):
    """The sink rule: whether the point (x, y) lies in the region [x0, x1] × [y0, y1] (edges included)."""
    return x0 <= x <= x1 and y0 <= y <= y1


in_regions = numba.vectorize(["boolean(float64, float64, float64, float64, float64, float64)"],
                             cache=True)(in_region.py_func)
""":func:`in_region` over arrays."""


@inline
def count_in_regions(pos, radius, regions):
    """How many (body, region) pairs have a body still in the run (radius ≥ 0) with its centre in the
    region (rows of ``regions``: x0, y0, x1, y1)."""
    count = 0
    for i in prange(pos.shape[0]):
        if radius[i] < 0.0:
            continue
        for k in range(regions.shape[0]):
            if in_region(pos[i, 0], pos[i, 1], regions[k, 0], regions[k, 1], regions[k, 2], regions[k, 3]):
                count += 1
    return count


count_in_regions_parallel = parallel_twin(count_in_regions.py_func, "count_in_regions_parallel")
""":func:`count_in_regions` for the parallel time loop (:func:`edem._kernels.advance_parallel`)."""
