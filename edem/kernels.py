"""Compiled (numba) kernels of the core: contact detection, contact geometry, forces and the time loop.

These are the reference path's algorithms (:mod:`edem.pencil`, :mod:`edem.geometry`, :mod:`edem.forces`,
:mod:`edem.simulate`) ported operation by operation, so that both agree to round-off; what differs:

- the seed's local frame is entered with ``cos(θ − α) = cos θ cos α + sin θ sin α`` from each body's
  cos θ, sin θ (computed once per step) and ``cos α, sin α = (c_j − c_i)/d``, instead of ``atan2`` and two
  more cosines and sines per pair;
- each candidate pair remembers what settled it in the previous step (:func:`_pair_step`), and the
  seed's test runs only where that does not settle it again:

  - a pair that was separated is rejected when an axis separates it by more than ``SEPARATION_TOL`` times
    the largest semi-axis: last step's axis first, then the axes of Newton's method on the gap along an
    axis (:func:`_separated`; from the centre line for a pair not seen before). Such a pair has no common
    point and neither centre inside the other, so the seed's test would find it separated;
  - a pair that had two common points has them followed: Newton's method on ``f_i = f_j = 0`` in body
    i's frame from the points extrapolated from the last two steps, converged to round-off (two steps
    each in a settled bed), then certified the only two common points (:func:`_follow`: each ellipse's
    pole of the chord strictly inside the other, on opposite sides of the chord; where four points
    exist or the boundaries are nearly tangent the certificate fails). The seed's test would find the
    same two points, to round-off (tests/test_follow.py); the chord geometry from two points
    (:func:`_chord`) is the reference's, computed in body i's frame;
  - the memory is forgotten at each neighbour-list build;
- Newton's polishing of a root of the cubic also stops once ``|p(x)|`` is within the rounding noise of its
  evaluation, ``4·10⁻¹⁶ Σ |t_k x^k|`` (where a further step cannot reliably lower it: the same root to
  round-off, without the step and the evaluation that would find so);
- the pencil's tolerances are passed in (``tol``, from :func:`tolerances`), so that the cached machine
  code always uses the values of :mod:`edem.pencil` and :mod:`edem.geometry`;
- lengths are ``√(x² + y²)`` rather than libm's ``hypot``, and distance tests compare squares.

The helpers take and return scalars and tuples only: an array passed to a compiled function costs two
atomic reference-count updates per call, more than the arithmetic of a contact; arrays are read and
written in the loops of :func:`contact_forces` and :func:`advance` alone.

The contact list of a step is built in the reference path's order (body i ascending; its walls, then its
partners j > i ascending), so every force is summed in the same order. A contact's key is
``i·(4 n_walls + n) + p`` with ``p = 4 w + feature`` for wall w (the feature is the corner of a rectangle,
0 otherwise) and ``p = 4 n_walls + j`` for body j: keys ascend along the list, and the tangential spring ξ
of a persistent contact is found in the previous step's list by a merge. A step is the reference path's
kick–drift–kick velocity Verlet; the neighbour lists (:mod:`edem.neighbors`) are rebuilt at the start of a
step when the positions the step will reach are more than skin/2 from the last build.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import geometry, pencil
from .neighbors import build_pairs, build_walls
from .shapes import RECTANGLE

SEPARATION_TOL = 1e-9
"""A separating axis rejects a pair only when the gap exceeds this fraction of the largest semi-axis."""
SEPARATION_STEPS = 6
"""Axes the separation test tries at most."""
REFINE_STEPS = 8
"""Newton steps at most to follow a common point of two boundaries from the previous step."""
REFINE_TOL = 1e-9
"""A followed common point has converged when Newton's step is below this fraction of the largest
semi-axis (the next step would be of its square's order: below round-off)."""
NEXT_TOL = 1e-16
"""… or when the next step it predicts (quadratic convergence) is below this fraction: round-off."""
CROSSING_TOL = 1e-3
"""Boundaries that cross at a smaller sine are left to the seed's test (Newton is ill-conditioned there)."""
POLE_TOL = 1e-6
"""A chord closer to an ellipse's centre than this fraction of its largest semi-axis has no usable pole."""
INSIDE_TOL = 1e-12
"""A pole is strictly inside the other ellipse when f = (u/a)² + (v/b)² − 1 there is below −this."""
NOTHING, AXIS, POINTS = 0, 1, 2
"""What a pair of ellipses leaves for the next step (pair_kind): nothing, a separating axis (memo[0:2]), or
its two common points in body i's frame (memo[0:4], with those of the step before in memo[4:8])."""
CIRCLES, FOLLOWED, SEEDED = 3, 4, 5
"""How a pair was settled (besides AXIS: rejected on last step's or a new separating axis): two circles,
two common points followed from the previous step, the seed's test (counted in meta[M_FOLLOWED],
meta[M_SEEDED])."""

kernel = njit(cache=True, error_model="numpy")
"""Decorator of the kernels: compiled once and cached; IEEE division (inf and NaN, no exceptions)."""
inline = njit(cache=True, error_model="numpy", inline="always")
"""Decorator of the small helpers, inlined into their callers (a call with many array arguments costs)."""

# tolerances (tol[...]): the reference modules' values
T_DISTANCE, T_MERGE, T_DOUBLE_ROOT, T_RANK, T_ALIGN, T_NEWTON, T_TRIPLE_ROOT = range(7)
# parameters (par[...])
P_K, P_KT, P_ZETA, P_MU, P_DT, P_GX, P_GY, P_CONTACT_MASS, P_SKIN = range(9)
# counters and flags (meta[...])
M_SIDE, M_CONTACTS, M_PREVIOUS, M_REPORTED, M_STARTED, M_ENDED, M_STATUS, M_BUILDS, M_NEED_PAIRS, \
    M_NEED_WALLS, M_FOLLOWED, M_SEEDED = range(12)
META_SIZE = 12
# status after advance()
DONE, EVENT, GROW = 0, 1, 2


def tolerances() -> tuple[float, ...]:
    """The tolerances of the seed's test and the contact geometry, as the kernels take them."""
    return (pencil.DISTANCE_TOL, pencil.MERGE_TOL, pencil.DOUBLE_ROOT_TOL, pencil.RANK_TOL,
            geometry._ALIGN_TOL, float(pencil._NEWTON_STEPS), pencil.TRIPLE_ROOT_TOL)


@inline
def _hypot(x, y):
    """√(x² + y²) (libm's hypot guards against overflow at 8× the cost; lengths here are near 1)."""
    return math.sqrt(x * x + y * y)


# ---------------------------------------------------------------------------------------------------------
# The cubic of eq. (10) (edem.pencil.real_roots_cubic)

@inline
def _poly(t1, t2, t3, t4, x):
    return ((t1 * x + t2) * x + t3) * x + t4


@inline
def _polish(t1, t2, t3, t4, x, gap, steps):
    """Newton steps from x as :func:`edem.pencil._polish`, and none once ``|p(x)|`` is rounding noise."""
    px = _poly(t1, t2, t3, t4, x)
    for _ in range(steps):
        dp = (3.0 * t1 * x + 2.0 * t2) * x + t3
        if abs(px) <= 4e-16 * _poly(abs(t1), abs(t2), abs(t3), abs(t4), abs(x)) or dp == 0.0:
            break
        dx = px / dp
        if abs(dx) > 0.5 * gap:
            break
        xn = x - dx
        pn = _poly(t1, t2, t3, t4, xn)
        if abs(pn) >= abs(px):
            break
        x, px = xn, pn
    return x


@inline
def _quadratic(q2, q1, q0, ref, double_tol):
    """(count, x1, x2) of ``q2 x² + q1 x + q0``, ascending; a near-real complex pair is a double root; any
    other complex pair ``u ± iv`` is (0, u, v)."""
    if q2 == 0.0:
        if q1 == 0.0:
            return 0, 0.0, 0.0
        return 1, -q0 / q1, 0.0
    disc = q1 * q1 - 4.0 * q2 * q0
    if disc >= 0.0:
        q = -0.5 * (q1 + math.copysign(math.sqrt(disc), q1))
        if q == 0.0:
            return 2, 0.0, 0.0
        x1, x2 = q / q2, q0 / q
        if x1 <= x2:
            return 2, x1, x2
        return 2, x2, x1
    inv = 1.0 / (2.0 * q2)
    u = -q1 * inv
    v = math.sqrt(-disc) * abs(inv)
    if v <= double_tol * max(abs(u), ref):
        return 2, u, u
    return 0, u, v


@inline
def _largest_root_monic(a, b, c):
    s = max(abs(a), math.sqrt(abs(b)))
    if abs(c) > s * s * s:  # max(|a|, √|b|, ∛|c|) with a cube root only where it wins
        s = np.cbrt(abs(c))
    if s == 0.0:
        return 0.0
    inv = 1.0 / s
    a, b, c = a * inv, b * inv * inv, c * inv * inv * inv
    q = (a * a - 3.0 * b) * (1.0 / 9.0)
    r = (2.0 * a * a * a - 9.0 * a * b + 27.0 * c) * (1.0 / 54.0)
    q3 = q * q * q
    if r * r < q3:
        phi = math.acos(max(-1.0, min(1.0, r / math.sqrt(q3))))
        m = -2.0 * math.sqrt(q)
        x = 0.0
        for k in range(3):
            xk = m * math.cos((phi + 2.0 * math.pi * k) * (1.0 / 3.0)) - a * (1.0 / 3.0)
            if abs(xk) > abs(x):
                x = xk
    else:
        big = -math.copysign(np.cbrt(abs(r) + math.sqrt(r * r - q3)), r)
        x = big + (q / big if big != 0.0 else 0.0) - a * (1.0 / 3.0)
    return s * x


@inline
def _cubic_roots(t1, t2, t3, t4, tol):
    """(count, r0, r1, r2): the real roots of ``t1 x³ + t2 x² + t3 x + t4`` ascending, as
    :func:`edem.pencil.real_roots_cubic` (count 0 when every coefficient is zero)."""
    scale = max(abs(t1), abs(t2), abs(t3), abs(t4))
    if scale == 0.0:
        return 0, 0.0, 0.0, 0.0
    inv = 1.0 / scale
    t1, t2, t3, t4 = t1 * inv, t2 * inv, t3 * inv, t4 * inv
    steps = int(tol[T_NEWTON])
    if t1 != 0.0:
        inv = 1.0 / t1
        a, b, c = t2 * inv, t3 * inv, t4 * inv
        if math.isfinite(a) and math.isfinite(b) and math.isfinite(c):
            r = _polish(t1, t2, t3, t4, _largest_root_monic(a, b, c), math.inf, steps)
            if r != 0.0 and abs(r * r * r) * abs(t1) >= abs(t4):
                inv = 1.0 / r
                q0 = -t4 * inv
                q1 = (q0 - t3) * inv
            else:
                q1 = t2 + r * t1
                q0 = t3 + r * q1
            count, x1, x2 = _quadratic(t1, q1, q0, abs(r), tol[T_DOUBLE_ROOT])
            if count == 0:
                size = max(abs(x1), abs(r))
                if x2 <= tol[T_TRIPLE_ROOT] * size and abs(x1 - r) <= tol[T_TRIPLE_ROOT] * size:
                    mean = -t2 / (3.0 * t1)
                    return 3, mean, mean, mean
                return 1, r, 0.0, 0.0
            gap = abs(x2 - x1)
            x1 = _polish(t1, t2, t3, t4, x1, min(gap, abs(x1 - r)), steps)
            x2 = _polish(t1, t2, t3, t4, x2, min(gap, abs(x2 - r)), steps)
            lo, hi = min(x1, x2), max(x1, x2)
            if r <= lo:
                return 3, r, lo, hi
            if r <= hi:
                return 3, lo, r, hi
            return 3, lo, hi, r
    count, x1, x2 = _quadratic(t2, t3, t4, 0.0, tol[T_DOUBLE_ROOT])
    return count, x1, x2, 0.0


# ---------------------------------------------------------------------------------------------------------
# The seed's test (edem.pencil.seed_contact): line pairs of the pencil and their common points

@inline
def _lines(a, h, b, g, f, c, rank_tol):
    """(count, p1, q1, r1, p2, q2, r2): the real lines of a degenerate member (pencil._lines_of_member)."""
    b11, b22, b33 = b * c - f * f, a * c - g * g, a * b - h * h
    b12, b13, b23 = f * g - h * c, h * f - b * g, g * h - a * f
    size = max(abs(a), abs(h), abs(b), abs(g), abs(f), abs(c))
    k = 0
    bkk = b11
    if abs(b22) > abs(b11):
        k, bkk = 1, b22
    if abs(b33) > abs(bkk):
        k, bkk = 2, b33
    if abs(bkk) <= rank_tol * size * size:  # a double line: the row of the largest diagonal entry
        da, db, dc = abs(a), abs(b), abs(c)
        if da >= db and da >= dc:
            return 1, a, h, g, 0.0, 0.0, 0.0
        if db >= dc:
            return 1, h, b, f, 0.0, 0.0, 0.0
        return 1, g, f, c, 0.0, 0.0, 0.0
    if bkk > 0.0:
        return 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    inv_beta = 1.0 / math.sqrt(-bkk)
    if k == 0:
        p1, p2, p3 = b11, b12, b13
    elif k == 1:
        p1, p2, p3 = b12, b22, b23
    else:
        p1, p2, p3 = b13, b23, b33
    p1, p2, p3 = p1 * inv_beta, p2 * inv_beta, p3 * inv_beta
    m = (a, h - p3, g + p2, h + p3, b, f - p1, g - p2, f + p1, c)  # M + [p]x, rank one, row-major
    best, arg = -1.0, 0
    for e in range(9):
        if abs(m[e]) > best:
            best, arg = abs(m[e]), e
    row, col = arg // 3, arg % 3
    return 2, m[3 * row], m[3 * row + 1], m[3 * row + 2], m[col], m[3 + col], m[6 + col]


@inline
def _on_ellipse(a, b, c, d, x0, x, y, tol):
    """First-order distance ``|F|/|∇F|`` of (x, y) to the ellipse centred at (x0, 0) at most ``tol``."""
    u = x - x0
    gx, gy = a * u + b * y, b * u + c * y
    value = u * gx + y * gy - d
    grad2 = 4.0 * (gx * gx + gy * gy)
    return grad2 > 0.0 and value * value <= tol * tol * grad2


@inline
def _points_on_line(p, q, r, ci, radius_i, cj, d, dist_tol):
    """(count, x1, y1, x2, y2): the line's intersections with ellipse i that lie on ellipse j."""
    norm = _hypot(p, q)
    if norm == 0.0 or abs(r) > norm * radius_i * (1.0 + 1e-6):
        return 0, 0.0, 0.0, 0.0, 0.0
    inv = 1.0 / norm
    ux, uy = -q * inv, p * inv
    x0, y0 = -r * p * (inv * inv), -r * q * (inv * inv)
    a, b, c, dd = ci
    alpha = a * ux * ux + 2.0 * b * ux * uy + c * uy * uy
    beta = a * ux * x0 + b * (ux * y0 + uy * x0) + c * uy * y0
    gamma = a * x0 * x0 + 2.0 * b * x0 * y0 + c * y0 * y0 - dd
    disc = beta * beta - alpha * gamma
    tries, t_a, t_b = 1, 0.0, 0.0
    if disc >= 0.0:
        qq = -(beta + math.copysign(math.sqrt(disc), beta))
        if qq != 0.0:
            tries, t_a, t_b = 2, qq / alpha, gamma / qq
    else:
        t_a = -beta / alpha
    count, x1, y1, x2, y2 = 0, 0.0, 0.0, 0.0, 0.0
    for k in range(tries):
        t = t_a if k == 0 else t_b
        x, y = x0 + t * ux, y0 + t * uy
        if _on_ellipse(a, b, c, dd, 0.0, x, y, dist_tol) and _on_ellipse(cj[0], cj[1], cj[2], cj[3], d, x, y,
                                                                          dist_tol):
            if count == 0:
                x1, y1 = x, y
            else:
                x2, y2 = x, y
            count += 1
    return count, x1, y1, x2, y2


@inline
def _put(pts, k, x, y):
    """``pts`` (x0, y0, …, x3, y3) with point k replaced by (x, y)."""
    return (x if k == 0 else pts[0], y if k == 0 else pts[1], x if k == 1 else pts[2],
            y if k == 1 else pts[3], x if k == 2 else pts[4], y if k == 2 else pts[5],
            x if k == 3 else pts[6], y if k == 3 else pts[7])


@inline
def _merge(npts, pts, x, y, tol):
    """Add (x, y) to the ``npts`` points: into the mean with the first within ``tol``, else at the end."""
    for k in range(npts):
        ex, ey = x - pts[2 * k], y - pts[2 * k + 1]
        if ex * ex + ey * ey <= tol * tol:
            return npts, _put(pts, k, 0.5 * (x + pts[2 * k]), 0.5 * (y + pts[2 * k + 1]))
    return npts + 1, _put(pts, npts, x, y)


@inline
def _coefficients(c0, s0, a0, b0, ca, sa, scale):
    """(A, B, C, D) of eq. (7) for semi-axes a0/scale, b0/scale at the angle whose cos and sin are
    ``c0 ca + s0 sa`` and ``s0 ca − c0 sa`` (the body's angle less α)."""
    c, s = c0 * ca + s0 * sa, s0 * ca - c0 * sa
    a2, b2 = (a0 / scale) * (a0 / scale), (b0 / scale) * (b0 / scale)
    return b2 * c * c + a2 * s * s, (b2 - a2) * c * s, b2 * s * s + a2 * c * c, a2 * b2


@inline
def _first(g1, l1, g2, l2):
    """Whether (gap, root) pair 1 comes before pair 2 in ``sorted(zip(gaps, roots), reverse=True)``."""
    return g1 > g2 or (g1 == g2 and l1 > l2)


@inline
def _seed_points(xi, yi, cos_i, sin_i, ai, bi, xj, yj, cos_j, sin_j, aj, bj, tol):
    """(count, contained, points): the seed's test (:func:`edem.pencil.seed_contact`), body angles given by
    their cos and sin; ``points`` are (x0, y0, …, x3, y3) global, the first ``count`` meaningful.
    Separated is ``count == 0`` and not contained."""
    pts = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    dx, dy = xj - xi, yj - yi
    dist = _hypot(dx, dy)
    if dist > max(ai, bi) + max(aj, bj):
        return 0, False, pts
    scale = max(max(ai, bi), max(aj, bj))
    ca, sa = (dx / dist, dy / dist) if dist > 0.0 else (1.0, 0.0)
    d = dist / scale
    ci = _coefficients(cos_i, sin_i, ai, bi, ca, sa, scale)
    cj = _coefficients(cos_j, sin_j, aj, bj, ca, sa, scale)
    ai_, bi_, ci_, di = ci
    aj_, bj_, cj_, dj = cj
    radius_i = max(ai, bi) / scale
    delta_i = ai_ * ci_ - bi_ * bi_
    delta_j = aj_ * cj_ - bj_ * bj_
    d2 = d * d
    t1 = -dj * delta_j
    t2 = ai_ * (delta_j * d2 - cj_ * dj) + 2.0 * bi_ * bj_ * dj - ci_ * aj_ * dj - delta_j * di
    t3 = di * (2.0 * bi_ * bj_ - ci_ * aj_ - ai_ * cj_) + delta_i * (aj_ * d2 - dj)
    t4 = -di * delta_i
    count, l0, l1, l2 = _cubic_roots(t1, t2, t3, t4, tol)
    size_i = max(abs(ai_), abs(bi_), abs(ci_), abs(di))
    size_j = max(abs(aj_), abs(bj_), abs(cj_), abs(dj - aj_ * d * d), abs(aj_) * d)
    # roots by decreasing gap to the others, ties by decreasing root (three compare-and-swaps)
    g0 = g1 = g2 = math.inf
    if count >= 2:
        g0, g1 = abs(l0 - l1), abs(l1 - l0)
    if count == 3:
        g0, g1, g2 = min(g0, abs(l0 - l2)), min(g1, abs(l1 - l2)), min(abs(l2 - l0), abs(l2 - l1))
        if _first(g2, l2, g1, l1):
            g1, l1, g2, l2 = g2, l2, g1, l1
    if count >= 2 and _first(g1, l1, g0, l0):
        g0, l0, g1, l1 = g1, l1, g0, l0
    if count == 3 and _first(g2, l2, g1, l1):
        g1, l1, g2, l2 = g2, l2, g1, l1
    identical = d == 0.0 and max(abs(ai_ - aj_), abs(bi_ - bj_), abs(ci_ - cj_), abs(di - dj)) <= 1e-14
    npts = 0
    for k in range(0 if identical else count):
        lam = l0 if k == 0 else l1 if k == 1 else l2
        ma, mh, mb = lam * aj_ + ai_, lam * bj_ + bi_, lam * cj_ + ci_
        mg, mf = -lam * aj_ * d, -lam * bj_ * d
        mc = lam * aj_ * d * d - lam * dj - di
        big = max(abs(ma), abs(mh), abs(mb), abs(mg), abs(mf), abs(mc))
        if big <= tol[T_RANK] * (size_i + abs(lam) * size_j):
            continue
        lines = _lines(ma, mh, mb, mg, mf, mc, tol[T_RANK])
        found = 0
        for line in range(lines[0]):
            p, q, r = (lines[1], lines[2], lines[3]) if line == 0 else (lines[4], lines[5], lines[6])
            on, x1, y1, x2, y2 = _points_on_line(p, q, r, ci, radius_i, cj, d, tol[T_DISTANCE])
            if on >= 1:
                npts, pts = _merge(npts, pts, x1, y1, tol[T_MERGE])
            if on == 2:
                npts, pts = _merge(npts, pts, x2, y2, tol[T_MERGE])
            found += on
        if found:
            break
    contained = False
    if npts <= 1:
        contained = (ai_ * d * d < di) or (aj_ * d * d < dj)
    for m in range(npts):
        x, y = pts[2 * m], pts[2 * m + 1]
        pts = _put(pts, m, xi + scale * (x * ca - y * sa), yi + scale * (x * sa + y * ca))
    return npts, contained, pts


# ---------------------------------------------------------------------------------------------------------
# Contact geometry (edem.geometry.pair_geometry, wall_geometry)

@inline
def _support(a, b, c, s, ux, uy):
    """S(u) of an ellipse with axes (c, s), (−s, c) (edem.shapes.support)."""
    px, py = ux * c + uy * s, ux * -s + uy * c
    return math.sqrt((a * px) ** 2 + (b * py) ** 2)


@inline
def _overlap(nx, ny, xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj):
    s_i = _support(ai, bi, ci, si, nx, ny)
    s_j = _support(aj, bj, cj, sj, -nx, -ny)
    return s_i + s_j - ((xj - xi) * nx + (yj - yi) * ny), s_i


@inline
def _centre_line(xi, yi, xj, yj, scale, align_tol):
    dx, dy = xj - xi, yj - yi
    dist = _hypot(dx, dy)
    if dist <= align_tol * scale:
        return 1.0, 0.0
    return dx / dist, dy / dist


@inline
def _circles(xi, yi, ri, xj, yj, rj, align_tol):
    scale = max(ri, rj)
    dist = _hypot(xj - xi, yj - yi)
    if dist > ri + rj:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    nx, ny = _centre_line(xi, yi, xj, yj, scale, align_tol)
    depth = max(ri + rj - ((xj - xi) * nx + (yj - yi) * ny), 0.0)
    if dist == ri + rj:
        return True, nx, ny, xi + ri * nx, yi + ri * ny, 0.0
    if dist > abs(ri - rj):
        s = dist * dist + ri * ri - rj * rj
        return True, nx, ny, xi + nx * s / (2.0 * dist), yi + ny * s / (2.0 * dist), depth
    return True, nx, ny, xi + nx * (ri - 0.5 * depth), yi + ny * (ri - 0.5 * depth), depth


@inline
def _extreme(a, b, c, s, ux, uy):
    """(S(u), x, y, ρ): the support of an ellipse along u, its point there relative to the centre and the
    radius of curvature there."""
    px, py = ux * c + uy * s, ux * -s + uy * c
    h = math.sqrt((a * px) ** 2 + (b * py) ** 2)
    inv = 1.0 / h
    ka, kb = a * a * px * inv, b * b * py * inv
    return h, ka * c - kb * s, ka * s + kb * c, (a * b) ** 2 * (inv * inv * inv)


@inline
def _separated(dx, dy, ux, uy, ci, si, ai, bi, cj, sj, aj, bj, gap):
    """(separated, ux, uy): True when an axis separates the ellipses by more than ``gap``: Newton's method
    on the gap ``g(u) = (c_j − c_i)·u − S_i(u) − S_j(−u)`` over the axis angle, from the unit axis
    (ux, uy), for at most ``SEPARATION_STEPS`` axes; False once its quadratic model predicts no positive
    gap. The axis returned is the last one tried (a separated pair's axis, to start from next step)."""
    for _ in range(SEPARATION_STEPS):
        hi, xi, yi, rho_i = _extreme(ai, bi, ci, si, ux, uy)
        hj, xj, yj, rho_j = _extreme(aj, bj, cj, sj, -ux, -uy)
        g = dx * ux + dy * uy - hi - hj
        if g > gap:
            return True, ux, uy
        slope = (dy + yj - yi) * ux - (dx + xj - xi) * uy  # g′: the extreme points' offset across u
        bend = rho_i + rho_j + g  # −g″
        if not bend > 0.0 or g + 0.5 * slope * slope / bend < 0.0:
            return False, ux, uy
        t = slope / bend
        ux, uy = ux - t * uy, uy + t * ux
        norm = _hypot(ux, uy)
        ux, uy = ux / norm, uy / norm
    return False, ux, uy


@inline
def _conic(x, y, c, s, inv_a2, inv_b2, px, py):
    """(f, gx, gy): ``f = (u/a)² + (v/b)² − 1`` of the ellipse at (x, y) with axes (c, s), (−s, c) at the
    point (px, py), (u, v) its local coordinates, and half its gradient (global); ``inv_a2`` = 1/a²,
    ``inv_b2`` = 1/b²."""
    rx, ry = px - x, py - y
    u, v = rx * c + ry * s, -rx * s + ry * c
    gu, gv = u * inv_a2, v * inv_b2
    return gu * u + gv * v - 1.0, gu * c - gv * s, gu * s + gv * c


@inline
def _pole(x, y, c, s, a, b, p1x, p1y, p2x, p2y):
    """(found, tx, ty): the pole of the line through P1, P2 with respect to the ellipse, where its tangents
    at P1 and P2 meet; not found when the line passes through the centre (parallel tangents)."""
    u1, v1 = (p1x - x) * c + (p1y - y) * s, -(p1x - x) * s + (p1y - y) * c
    u2, v2 = (p2x - x) * c + (p2y - y) * s, -(p2x - x) * s + (p2y - y) * c
    mu, mv = v1 - v2, u2 - u1  # the line: mu·u + mv·v = m
    m = mu * u1 + mv * v1
    if not m * m > POLE_TOL ** 2 * (mu * mu + mv * mv) * max(a * a, b * b):
        return False, 0.0, 0.0
    inv = 1.0 / m
    tu, tv = a * a * mu * inv, b * b * mv * inv
    return True, x + tu * c - tv * s, y + tu * s + tv * c


@inline
def _frame(ci, si, x, y):
    """(u, v): the vector (x, y) in the frame of axes (ci, si), (−si, ci)."""
    return x * ci + y * si, -x * si + y * ci


@inline
def _newton(ai2, bi2, ox, oy, cr, sr, aj2, bj2, px, py):
    """(sx, sy, sine²): Newton's step on ``f_i = f_j = 0`` at (px, py) in ellipse i's frame (ellipse j
    centred at (ox, oy) there, with axes (cr, sr), (−sr, cr); ``ai2`` … the inverse squared semi-axes),
    and the squared sine of the angle at which the two level curves cross there."""
    gix, giy = px * ai2, py * bi2
    fi = gix * px + giy * py - 1.0
    fj, gjx, gjy = _conic(ox, oy, cr, sr, aj2, bj2, px, py)
    det = gix * gjy - giy * gjx
    half = 0.5 / det
    return ((fj * giy - fi * gjy) * half, (fi * gjx - fj * gix) * half,
            det * det / ((gix * gix + giy * giy) * (gjx * gjx + gjy * gjy)))


@inline
def _point_step(ai2, bi2, ox, oy, cr, sr, aj2, bj2, px, py, done, last, first, small, next_small):
    """(ok, px, py, done, last): a Newton step (:func:`_newton`) of a point not ``done`` yet, ``last`` the
    square of its previous step (0 before the first); done once the step is below √``small``, or once the
    next step it predicts, ``|s_k|³/|s_{k−1}|²`` (quadratic convergence), is below √``next_small``. Not ok
    where the ``first`` step finds the boundaries crossing at a sine below ``CROSSING_TOL`` (near tangency,
    where Newton is ill-conditioned and slow)."""
    if done:
        return True, px, py, True, last
    sx, sy, sine2 = _newton(ai2, bi2, ox, oy, cr, sr, aj2, bj2, px, py)
    if first and not sine2 > CROSSING_TOL ** 2:
        return False, px, py, False, last
    step = sx * sx + sy * sy
    return True, px + sx, py + sy, step <= small or step * step * step <= next_small * last * last, step


@inline
def _refine(ai2, bi2, ox, oy, cr, sr, aj2, bj2, guess, scale):
    """(converged, points): Newton's method on two common points from ``guess`` (x1, y1, x2, y2), both at
    once (their arithmetic interleaves), each until it converges (:func:`_point_step`, to ``REFINE_TOL``
    and ``NEXT_TOL`` of ``scale``); fails after ``REFINE_STEPS`` steps or a step that is not ok."""
    small, next_small = (REFINE_TOL * scale) ** 2, (NEXT_TOL * scale) ** 2
    p1x, p1y, p2x, p2y = guess[0], guess[1], guess[2], guess[3]
    last1 = last2 = 0.0
    done1 = done2 = False
    for k in range(REFINE_STEPS):
        ok1, p1x, p1y, done1, last1 = _point_step(ai2, bi2, ox, oy, cr, sr, aj2, bj2, p1x, p1y, done1, last1,
                                                  k == 0, small, next_small)
        ok2, p2x, p2y, done2, last2 = _point_step(ai2, bi2, ox, oy, cr, sr, aj2, bj2, p2x, p2y, done2, last2,
                                                  k == 0, small, next_small)
        if not (ok1 and ok2):
            return False, (p1x, p1y, p2x, p2y)
        if done1 and done2:
            break
    return done1 and done2, (p1x, p1y, p2x, p2y)


@inline
def _follow(ai, bi, ai2, bi2, ox, oy, cr, sr, aj, bj, aj2, bj2, guess, scale, merge_tol):
    """(found, points): the two common points of the boundaries, in ellipse i's frame (ellipse j centred
    at (ox, oy) there, axes (cr, sr), (−sr, cr); ``ai2`` … the inverse squared semi-axes), followed by
    :func:`_refine` from ``guess`` (x1, y1, x2, y2); found only when they are certainly the only two:
    distinct, each ellipse's pole of their chord strictly inside the other ellipse, the two poles on
    opposite sides of the chord. (Each ellipse's arc on its pole's side lies in the triangle of the chord
    and the pole, so inside the other ellipse but at P1, P2; the other two arcs lie on opposite sides of
    the chord; the chord's line meets each boundary at P1 and P2 alone: no other common point.) Not found,
    the seed's test decides."""
    converged, out = _refine(ai2, bi2, ox, oy, cr, sr, aj2, bj2, guess, scale)
    p1x, p1y, p2x, p2y = out
    if not converged or (p2x - p1x) ** 2 + (p2y - p1y) ** 2 <= (merge_tol * scale) ** 2:
        return False, out
    has_i, tix, tiy = _pole(0.0, 0.0, 1.0, 0.0, ai, bi, p1x, p1y, p2x, p2y)
    has_j, tjx, tjy = _pole(ox, oy, cr, sr, aj, bj, p1x, p1y, p2x, p2y)
    if not (has_i and has_j):
        return False, out
    inside_j, _, _ = _conic(ox, oy, cr, sr, aj2, bj2, tix, tiy)
    inside_i = tjx * tjx * ai2 + tjy * tjy * bi2 - 1.0
    mx, my = p1y - p2y, p2x - p1x
    side_i, side_j = (tix - p1x) * mx + (tiy - p1y) * my, (tjx - p1x) * mx + (tjy - p1y) * my
    return inside_j < -INSIDE_TOL and inside_i < -INSIDE_TOL and side_i * side_j < 0.0, out


@inline
def _from_points(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj, tol, npts, contained, pts):
    """(found, nx, ny, px, py, depth) of two ellipses from the seed's result other than two common points
    (separated, touching, three or four points, containment), as :func:`edem.geometry.pair_geometry`."""
    scale = max(max(ai, bi), max(aj, bj))
    if npts == 0 and not contained:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    if npts == 1 and not contained:  # touching: the outward normal of ellipse i there
        rx, ry = pts[0] - xi, pts[1] - yi
        u, v = (rx * ci + ry * si) / (ai * ai), (-rx * si + ry * ci) / (bi * bi)
        gx, gy = u * ci - v * si, u * si + v * ci
        g = _hypot(gx, gy)
        return True, gx / g, gy / g, pts[0], pts[1], 0.0
    nx, ny = _centre_line(xi, yi, xj, yj, scale, tol[T_ALIGN])
    depth, s_i = _overlap(nx, ny, xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj)
    depth = max(depth, 0.0)
    return True, nx, ny, xi + nx * (s_i - 0.5 * depth), yi + ny * (s_i - 0.5 * depth), depth


@inline
def _chord(xi, yi, ci, si, ai, bi, ox, oy, cr, sr, aj, bj, local, align_tol, scale):
    """(found, nx, ny, px, py, depth) of two ellipses from their two common points, as
    :func:`edem.geometry.pair_geometry`: the chord's normal towards j, the chord's midpoint, the depth
    along the normal. Computed in ellipse i's frame (``local``: the points there; ellipse j centred at
    (ox, oy) there, with axes (cr, sr), (−sr, cr)); normal and point returned global."""
    tx, ty = local[2] - local[0], local[3] - local[1]
    length = _hypot(tx, ty)
    nx, ny = -ty / length, tx / length
    along = ox * nx + oy * ny
    if abs(along) <= align_tol * scale:  # centres on the chord's line: towards i's smaller cap
        offset = local[0] * nx + local[1] * ny
        support = math.sqrt((ai * nx) ** 2 + (bi * ny) ** 2)  # S(n) = S(−n)
        if support - offset > support + offset:
            nx, ny, along = -nx, -ny, -along
    elif along < 0.0:
        nx, ny, along = -nx, -ny, -along
    ux, uy = _frame(cr, sr, nx, ny)  # the normal in j's frame
    depth = math.sqrt((ai * nx) ** 2 + (bi * ny) ** 2) + math.sqrt((aj * ux) ** 2 + (bj * uy) ** 2) - along
    gx, gy = _frame(ci, -si, nx, ny)
    mx, my = _frame(ci, -si, 0.5 * (local[0] + local[2]), 0.5 * (local[1] + local[3]))
    return True, gx, gy, xi + mx, yi + my, max(depth, 0.0)


@inline
def _pair_step(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj, tol, persistent, kind, memo, inverse):
    """(found, nx, ny, px, py, depth, kind, memo, how) of two bodies as :func:`edem.geometry.pair_geometry`
    (``found`` False where it returns None), angles given by their cos and sin, started from what the pair
    left last step (``kind``, ``memo``, see :data:`NOTHING`; ``inverse`` holds 1/a_i², 1/b_i², 1/a_j²,
    1/b_j²): last step's separating axis is tried first (:func:`_separated`), last step's two common
    points are followed (:func:`_follow`); the seed's test runs where these do not settle the pair, after
    a separation test from the centre line unless the pair was ``persistent`` in contact. Returns what the
    pair leaves for the next step, and how it was settled (``how``: CIRCLES, AXIS, FOLLOWED or SEEDED)."""
    if ai == bi and aj == bj:
        found, nx, ny, px, py, depth = _circles(xi, yi, ai, xj, yj, aj, tol[T_ALIGN])
        return found, nx, ny, px, py, depth, NOTHING, memo, CIRCLES
    dx, dy = xj - xi, yj - yi
    scale = max(max(ai, bi), max(aj, bj))
    ox, oy = _frame(ci, si, dx, dy)  # j's centre and axes in i's frame
    cr, sr = cj * ci + sj * si, sj * ci - cj * si
    if kind == POINTS:  # from the points (in i's frame) extrapolated from the last two steps
        guess = (2.0 * memo[0] - memo[4], 2.0 * memo[1] - memo[5], 2.0 * memo[2] - memo[6],
                 2.0 * memo[3] - memo[7])
        followed, local = _follow(ai, bi, inverse[0], inverse[1], ox, oy, cr, sr, aj, bj, inverse[2],
                                  inverse[3], guess, scale, tol[T_MERGE])
        if followed:
            found, nx, ny, px, py, depth = _chord(xi, yi, ci, si, ai, bi, ox, oy, cr, sr, aj, bj, local,
                                                  tol[T_ALIGN], scale)
            return found, nx, ny, px, py, depth, POINTS, (local[0], local[1], local[2], local[3], memo[0],
                                                          memo[1], memo[2], memo[3]), FOLLOWED
    elif kind == AXIS or not persistent:  # the distance is needed here only (not by a followed pair)
        dist = _hypot(dx, dy)
        if dist > 0.0:
            ux, uy = (memo[0], memo[1]) if kind == AXIS else (dx / dist, dy / dist)
            separated, ux, uy = _separated(dx, dy, ux, uy, ci, si, ai, bi, cj, sj, aj, bj,
                                           SEPARATION_TOL * scale)
            if separated:
                return False, 0.0, 0.0, 0.0, 0.0, 0.0, AXIS, (ux, uy, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), AXIS
    npts, contained, pts = _seed_points(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj, tol)
    if npts != 2 or contained:
        found, nx, ny, px, py, depth = _from_points(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj, tol, npts,
                                                    contained, pts)
        return found, nx, ny, px, py, depth, NOTHING, memo, SEEDED
    p1x, p1y = _frame(ci, si, pts[0] - xi, pts[1] - yi)
    p2x, p2y = _frame(ci, si, pts[2] - xi, pts[3] - yi)
    local = (p1x, p1y, p2x, p2y)
    found, nx, ny, px, py, depth = _chord(xi, yi, ci, si, ai, bi, ox, oy, cr, sr, aj, bj, local, tol[T_ALIGN],
                                          scale)
    return found, nx, ny, px, py, depth, POINTS, (p1x, p1y, p2x, p2y, p1x, p1y, p2x, p2y), SEEDED


@inline
def _pair_contact(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj, tol):
    """(found, nx, ny, px, py, depth) of two ellipses as :func:`edem.geometry.pair_geometry` (``found``
    False where it returns None), angles given by their cos and sin: :func:`_pair_step` with nothing left
    by a previous step."""
    return _pair_step(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj, tol, False, NOTHING,
                      (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                      (1.0 / (ai * ai), 1.0 / (bi * bi), 1.0 / (aj * aj), 1.0 / (bj * bj)))[:6]


@inline
def _wall_contact(code, a, b, x, y, c, s, wx, wy, nx, ny, feature):
    """(depth, px, py) of one feature of a body on a wall as :func:`edem.geometry.wall_geometry`
    (``(nx, ny)`` unit; the feature is the corner of a rectangle, else 0); a contact where depth > 0."""
    if code == RECTANGLE:
        sx, sy = (1.0, -1.0, -1.0, 1.0)[feature], (1.0, 1.0, -1.0, -1.0)[feature]
        px, py = x + (sx * a * c + sy * b * -s), y + (sx * a * s + sy * b * c)
    else:
        ux, uy = -nx * c + -ny * s, -nx * -s + -ny * c
        h = math.sqrt((a * ux) ** 2 + (b * uy) ** 2)
        ka, kb = a * a * ux / h, b * b * uy / h
        px, py = x + (ka * c + kb * -s), y + (ka * s + kb * c)
    return -((px - wx) * nx + (py - wy) * ny), px, py


# the same functions callable from Python (for tests)
cubic_roots = kernel(_cubic_roots.py_func)
seed_points = kernel(_seed_points.py_func)
pair_contact = kernel(_pair_contact.py_func)
follow = kernel(_follow.py_func)
wall_contact = kernel(_wall_contact.py_func)


# ---------------------------------------------------------------------------------------------------------
# Forces (edem.forces, edem.simulate.ContactForces._apply) and the time loop

@inline
def _contact_force(nx, ny, px, py, depth, xi0, xi1, mu, par, wall, xi, yi, vxi, vyi, wi, inv_mi, inv_ii,
                   xj, yj, vxj, vyj, wj, inv_mj, inv_ij):
    """(fx, fy, ri × f, rj × f, ξx, ξy): the force on body j along +n (on i along −n) of one contact,
    with the new ξ; ``wall`` when j is a wall (its state unused)."""
    k, kt, zeta, dt = par[P_K], par[P_KT], par[P_ZETA], par[P_DT]
    rix, riy = px - xi, py - yi
    vix, viy = vxi + wi * -riy, vyi + wi * rix
    inv_mass = inv_mi
    arms = (rix * ny - riy * nx) ** 2 * inv_ii
    rjx = rjy = vjx = vjy = 0.0
    if not wall:
        rjx, rjy = px - xj, py - yj
        vjx, vjy = vxj + wj * -rjy, vyj + wj * rjx
        inv_mass += inv_mj
        arms += (rjx * ny - rjy * nx) ** 2 * inv_ij
    vrx, vry = vjx - vix, vjy - viy
    vn = vrx * nx + vry * ny
    m_eff = 1.0 / (inv_mass + (arms if par[P_CONTACT_MASS] != 0.0 else 0.0))
    fn = max(0.0, k * depth + 2.0 * zeta * math.sqrt(k * m_eff) * -vn)
    slip_x, slip_y = vrx - vn * nx, vry - vn * ny
    length = _hypot(xi0, xi1)
    along = xi0 * nx + xi1 * ny
    xi0, xi1 = xi0 - along * nx, xi1 - along * ny
    turned = _hypot(xi0, xi1)
    if turned > 0.0:
        xi0, xi1 = xi0 * (length / turned), xi1 * (length / turned)
    xi0, xi1 = xi0 + slip_x * dt, xi1 + slip_y * dt
    ftx, fty = -kt * xi0, -kt * xi1
    size = _hypot(ftx, fty)
    cap = mu * fn
    if size > cap:
        if size > 0.0:
            ftx, fty = ftx * (cap / size), fty * (cap / size)
        xi0, xi1 = -ftx / kt, -fty / kt
    fx, fy = fn * nx + ftx, fn * ny + fty
    return fx, fy, rix * fy - riy * fx, rjx * fy - rjy * fx, xi0, xi1


@kernel
def contact_forces(pos, angle, vel, omega, code, a, b, mass, inertia, radius, wall_point, wall_normal,
                   wall_mu, par, tol, force, torque, pair_start, pair_j, pair_kind, pair_memo, wall_start,
                   wall_idx, ckey, cxi, cdepth, body, meta):
    """Forces and torques at the current positions with the current velocities (gravity included); the
    new contact list goes to the other side of ``ckey``/``cxi``/``cdepth``, which ``meta`` then names.
    ``body`` (n, 6) receives each body's cos θ, sin θ, 1/m, 1/I, 1/a², 1/b²; ``pair_kind``, ``pair_memo``
    what each candidate pair leaves for the next step (:func:`_pair_step`)."""
    n, n_walls = pos.shape[0], wall_point.shape[0]
    stride = 4 * n_walls + n
    old_side, n_old = meta[M_SIDE], meta[M_CONTACTS]
    new_side = 1 - old_side
    for i in range(n):
        force[i, 0], force[i, 1] = mass[i] * par[P_GX], mass[i] * par[P_GY]
        torque[i] = 0.0
        body[i, 0], body[i, 1] = math.cos(angle[i]), math.sin(angle[i])
        body[i, 2], body[i, 3] = 1.0 / mass[i], 1.0 / inertia[i]
        body[i, 4], body[i, 5] = 1.0 / (a[i] * a[i]), 1.0 / (b[i] * b[i])
    nc = old = followed = seeded = 0
    for i in range(n):
        xi, yi, ci, si = pos[i, 0], pos[i, 1], body[i, 0], body[i, 1]
        features = 4 if code[i] == RECTANGLE else 1
        n_wall = (wall_start[i + 1] - wall_start[i]) * features
        for q in range(n_wall + pair_start[i + 1] - pair_start[i]):
            if q < n_wall:  # this body's walls first, then its partners j > i: the reference path's order
                w, feature = wall_idx[wall_start[i] + q // features], q % features
                nx, ny = wall_normal[w, 0], wall_normal[w, 1]
                depth, px, py = _wall_contact(code[i], a[i], b[i], xi, yi, ci, si, wall_point[w, 0],
                                              wall_point[w, 1], nx, ny, feature)
                if not depth > 0.0:  # as wall_geometry: a contact where depth > 0 (not NaN)
                    continue
                j, key, mu, nx, ny = i, i * stride + 4 * w + feature, wall_mu[w], -nx, -ny
            else:
                pair = pair_start[i] + q - n_wall
                j = pair_j[pair]
                dx, dy = pos[j, 0] - xi, pos[j, 1] - yi
                reach = radius[i] + radius[j]
                if dx * dx + dy * dy > reach * reach:
                    pair_kind[pair] = NOTHING
                    continue
                key, mu = i * stride + 4 * n_walls + j, par[P_MU]
                while old < n_old and ckey[old_side, old] < key:
                    old += 1
                memo = (pair_memo[pair, 0], pair_memo[pair, 1], pair_memo[pair, 2], pair_memo[pair, 3],
                        pair_memo[pair, 4], pair_memo[pair, 5], pair_memo[pair, 6], pair_memo[pair, 7])
                found, nx, ny, px, py, depth, kind, memo, how = _pair_step(
                    xi, yi, ci, si, a[i], b[i], pos[j, 0], pos[j, 1], body[j, 0], body[j, 1], a[j], b[j], tol,
                    old < n_old and ckey[old_side, old] == key, pair_kind[pair], memo,
                    (body[i, 4], body[i, 5], body[j, 4], body[j, 5]))
                pair_kind[pair] = kind
                followed += how == FOLLOWED
                seeded += how == SEEDED
                for m in range(8):
                    pair_memo[pair, m] = memo[m]
                if not found or depth <= 0.0:
                    continue
            while old < n_old and ckey[old_side, old] < key:  # this contact's ξ in the previous list
                old += 1
            xi0 = xi1 = 0.0
            if old < n_old and ckey[old_side, old] == key:
                xi0, xi1 = cxi[old_side, old, 0], cxi[old_side, old, 1]
            fx, fy, ti, tj, xi0, xi1 = _contact_force(
                nx, ny, px, py, depth, xi0, xi1, mu, par, j == i, xi, yi, vel[i, 0], vel[i, 1], omega[i],
                body[i, 2], body[i, 3], pos[j, 0], pos[j, 1], vel[j, 0], vel[j, 1], omega[j], body[j, 2],
                body[j, 3])
            force[i, 0] -= fx
            force[i, 1] -= fy
            torque[i] -= ti
            if j != i:
                force[j, 0] += fx
                force[j, 1] += fy
                torque[j] += tj
            ckey[new_side, nc] = key
            cxi[new_side, nc, 0], cxi[new_side, nc, 1] = xi0, xi1
            cdepth[new_side, nc] = depth
            nc += 1
    meta[M_SIDE], meta[M_PREVIOUS], meta[M_CONTACTS] = new_side, n_old, nc
    meta[M_FOLLOWED] += followed
    meta[M_SEEDED] += seeded


@inline
def _episode(key, n, n_walls):
    """The episode of a contact key, feature dropped: ``i·(n_walls + n) + (w | n_walls + j)``."""
    stride = 4 * n_walls + n
    i, p = key // stride, key % stride
    return i * (n_walls + n) + (p // 4 if p < 4 * n_walls else p - 3 * n_walls)


@kernel
def episode_changes(ckey, n, n_walls, events, meta) -> bool:
    """Episodes started and ended between the previous list (empty until one was reported) and the
    current one, into ``events[0, :started]`` and ``events[1, :ended]``; True if any."""
    new, n_new = meta[M_SIDE], meta[M_CONTACTS]
    old, n_old = 1 - new, (meta[M_PREVIOUS] if meta[M_REPORTED] else 0)
    count = [0, 0]
    for row, side, length in ((0, new, n_new), (1, old, n_old)):  # each list's distinct episodes
        for m in range(length):
            e = _episode(ckey[side, m], n, n_walls)
            if count[row] == 0 or events[row, count[row] - 1] != e:
                events[row, count[row]] = e
                count[row] += 1
    started = ended = p_new = p_old = 0  # merge, writing behind the read positions
    while p_new < count[0] or p_old < count[1]:
        e_new = events[0, p_new] if p_new < count[0] else -1
        e_old = events[1, p_old] if p_old < count[1] else -1
        if e_old < 0 or (0 <= e_new < e_old):
            events[0, started] = e_new
            started, p_new = started + 1, p_new + 1
        elif e_new < 0 or e_old < e_new:
            events[1, ended] = e_old
            ended, p_old = ended + 1, p_old + 1
        else:
            p_new, p_old = p_new + 1, p_old + 1
    meta[M_STARTED], meta[M_ENDED], meta[M_REPORTED] = started, ended, 1
    return started + ended > 0


@kernel
def elastic_energy(ckey, cxi, cdepth, par, meta) -> float:
    """Energy in the normal and tangential springs of the current contacts (J per metre)."""
    side, total = meta[M_SIDE], 0.0
    for m in range(meta[M_CONTACTS]):
        total += (0.5 * par[P_K] * cdepth[side, m] ** 2
                  + 0.5 * par[P_KT] * (cxi[side, m, 0] ** 2 + cxi[side, m, 1] ** 2))
    return total


@kernel
def rebuild(pos, radius, wall_point, wall_normal, par, ref, pair_start, pair_j, pair_kind, wall_start,
            wall_idx, capacity, meta) -> bool:
    """Rebuild the neighbour lists at ``pos`` (what the pairs left is forgotten); False (and the sizes
    needed in ``meta``) if an array or the contact ``capacity`` is too short."""
    skin = par[P_SKIN]
    n_pairs = build_pairs(pos, radius, skin, pair_start, pair_j)
    n_walls = build_walls(pos, radius, skin, wall_point, wall_normal, wall_start, wall_idx)
    if n_pairs < 0 or n_walls < 0 or abs(n_pairs) + 4 * abs(n_walls) > capacity:
        meta[M_NEED_PAIRS], meta[M_NEED_WALLS] = abs(n_pairs), abs(n_walls)
        return False
    ref[:, :] = pos
    pair_kind[:] = NOTHING
    meta[M_BUILDS] += 1
    return True


@kernel
def advance(steps, record, pos, angle, vel, omega, code, a, b, mass, inertia, radius, wall_point,
            wall_normal, wall_mu, par, tol, force, torque, ref, pair_start, pair_j, pair_kind, pair_memo,
            wall_start, wall_idx, ckey, cxi, cdepth, events, vel_prev, scratch, body, meta) -> int:
    """Run up to ``steps`` velocity-Verlet steps (``force``, ``torque`` hold the last step's); return how
    many were done. Stops early (status ``EVENT``) after a step whose episodes changed when ``record``
    (the velocities before that step then in ``vel_prev``), or before a step (status ``GROW``) when the
    neighbour arrays must grow."""
    n = pos.shape[0]
    dt = par[P_DT]
    half = 0.5 * dt
    limit = 0.25 * par[P_SKIN] ** 2
    for step in range(steps):
        far, finite = False, True
        for i in range(n):  # where the drift will take each body (same arithmetic as below)
            scratch[i, 0] = pos[i, 0] + dt * (vel[i, 0] + half * force[i, 0] / mass[i])
            scratch[i, 1] = pos[i, 1] + dt * (vel[i, 1] + half * force[i, 1] / mass[i])
            dx, dy = scratch[i, 0] - ref[i, 0], scratch[i, 1] - ref[i, 1]
            far = far or dx * dx + dy * dy > limit
            finite = finite and math.isfinite(scratch[i, 0]) and math.isfinite(scratch[i, 1])
        # a run that blew up keeps its lists (binning NaN would index outside the grid); the caller's
        # checks stop it as the reference path's do
        if far and finite and not rebuild(scratch, radius, wall_point, wall_normal, par, ref, pair_start,
                                          pair_j, pair_kind, wall_start, wall_idx, ckey.shape[1], meta):
            meta[M_STATUS] = GROW
            return step
        for i in range(n):
            if record:
                vel_prev[i, 0], vel_prev[i, 1], vel_prev[i, 2] = vel[i, 0], vel[i, 1], omega[i]
            vel[i, 0] += half * force[i, 0] / mass[i]
            vel[i, 1] += half * force[i, 1] / mass[i]
            omega[i] += half * torque[i] / inertia[i]
            pos[i, 0] += dt * vel[i, 0]
            pos[i, 1] += dt * vel[i, 1]
            angle[i] += dt * omega[i]
        contact_forces(pos, angle, vel, omega, code, a, b, mass, inertia, radius, wall_point, wall_normal,
                       wall_mu, par, tol, force, torque, pair_start, pair_j, pair_kind, pair_memo, wall_start,
                       wall_idx, ckey, cxi, cdepth, body, meta)
        for i in range(n):
            vel[i, 0] += half * force[i, 0] / mass[i]
            vel[i, 1] += half * force[i, 1] / mass[i]
            omega[i] += half * torque[i] / inertia[i]
        if record and episode_changes(ckey, n, wall_point.shape[0], events, meta):
            meta[M_STATUS] = EVENT
            return step + 1
    meta[M_STATUS] = DONE
    return steps
