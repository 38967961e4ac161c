"""The seed's contact test for two ellipses: the pencil of conics and its line pairs.

In the seed's local frame (origin at the centroid O_i of element i, x axis through the centroid O_j at
distance d) the elements are eqs. (5) and (6), ``A x² + 2B x y + C y² = D`` with coefficients (7). The
pencil (8) ``f_i + λ f_j = 0`` passes through every common point; written as a general conic it has the
coefficients (9). A member is a pair of lines exactly when its determinant (2) vanishes, a cubic in λ,
eq. (10): ``D(λ) = t1 λ³ + t2 λ² + t3 λ + t4``. Every real root whose member is a pair of real lines
(Table 1: intersecting, parallel or coincident) carries all real common points of the two ellipses on
its two lines, so the test intersects those lines with ellipse i and keeps the points that lie on
ellipse j.

Robustness added to the seed's outline, with its tolerances (all relative to the largest semi-axis L of
the pair, the unit in which the test computes):

- the cubic's real roots come from the closed form, one root polished by Newton, deflation, the stable
  quadratic formula and guarded Newton polishing; a complex pair whose imaginary part is below
  ``DOUBLE_ROOT_TOL`` times the roots' magnitude is a double real root (a double root is only resolved
  to about √ε ≈ 1.5e-8 anyway), likewise near a triple root, so no root is lost near a multiple root;
- roots are tried best-conditioned first (largest gap to the other roots); the first member that is a
  real line pair and yields a common point gives the points; if none does, there is no common point;
- which lines a member has is Table 1's row D = 0, from :func:`edem._conic.line_pair_type` (the one
  implementation of Table 1's degenerate cells, with :data:`edem._conic.DEFAULT_TOL`); a member is split
  into its two lines with the adjugate (projective) method, which covers intersecting, parallel and
  coincident lines alike;
- a point is common when its first-order distance ``|F|/|∇F|`` to each ellipse is at most
  ``DISTANCE_TOL``; where a line misses ellipse i by a hair (negative discriminant) its point of closest
  approach is the candidate, so a tangency is found whichever way rounding tips;
- common points closer than ``MERGE_TOL`` are one point (a tangency gives a double point): two crossing
  points that close mean an overlap depth below about 3e-12 L even at the sharpest tips tested
  (curvature 10³/L);
- no common point (or one) and the centre of one ellipse inside the other means containment
  (overlapping); identical ellipses (coincident centres, equal coefficients), whose pencil has the
  vanishing member λ = −1 and a triple root, are containment directly.

With these tolerances the verdict agrees with an independent algebraic oracle on 100,000 random pairs
wherever moving one ellipse by 1e-9 L does not change the oracle's verdict
(``tests/core/test_seed_vs_oracle.py``); "touching" was seen only within about 1e-12 L (overlap) to 4e-11 L
(gap) of the tangent position along the centre line.

This is the one implementation of the test: the compiled functions below run in the kernels' time loop
(:mod:`edem._kernels`, through :mod:`edem._follow`) and in the per-pair readable loop (:mod:`edem._readable`,
through :func:`seed_contact` and :func:`edem._geometry.pair_geometry`) alike. Newton's polishing of a root
of the cubic also stops once ``|p(x)|`` is within the rounding noise of its evaluation,
``4·10⁻¹⁶ Σ |t_k x^k|``, where a further step cannot reliably lower it. The helpers take and return
scalars and tuples only (an array passed to a compiled function costs two atomic reference-count updates
per call, more than the arithmetic of a contact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._conic import DEFAULT_TOL, DOUBLE, NO_POINTS, POINT, Conic, _line_pair_type
from ._jit import hypot, inline, kernel

DISTANCE_TOL = 1e-11
"""A common point lies within this distance (in units of the largest semi-axis) of both ellipses."""
MERGE_TOL = 1e-7
"""Common points closer than this (in units of the largest semi-axis) are one point."""
DOUBLE_ROOT_TOL = 1e-7
"""A complex pair ``u ± iv`` of the cubic with ``|v| <= DOUBLE_ROOT_TOL * max(|u|, |r|)`` is a double root."""
TRIPLE_ROOT_TOL = 5e-5
"""A complex pair within this relative distance of the third (real) root makes a triple root (∛ε ≈ 6e-6)."""
RANK_TOL = 1e-12
"""A member whose coefficients are all below this relative size vanishes (the two equations proportional)."""
NEWTON_STEPS = 8
"""Newton steps at most to polish a root of the cubic."""


# ---------------------------------------------------------------------------------------------------------
# The cubic of eq. (10)

@inline
def _poly(t1, t2, t3, t4, x):
    return ((t1 * x + t2) * x + t3) * x + t4


@inline
def _polish(t1, t2, t3, t4, x, gap):
    """At most NEWTON_STEPS Newton steps from x, kept only while ``|p|`` decreases and the step stays below
    ``gap / 2``, and none once ``|p(x)|`` is rounding noise."""
    px = _poly(t1, t2, t3, t4, x)
    for _ in range(NEWTON_STEPS):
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
def _quadratic(q2, q1, q0, scale):
    """(count, x1, x2) of ``q2 x² + q1 x + q0``, ascending; a near-real complex pair (``v`` within
    DOUBLE_ROOT_TOL of ``max(|u|, scale)``) is a double root; any other complex pair ``u ± iv`` is (0, u,
    v)."""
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
    if v <= DOUBLE_ROOT_TOL * max(abs(u), scale):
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
def _cubic_roots(t1, t2, t3, t4):
    """(count, r0, r1, r2): the real roots of ``t1 x³ + t2 x² + t3 x + t4`` ascending (count 0 when every
    coefficient is zero); the method is :func:`real_roots_cubic`'s."""
    scale = max(abs(t1), abs(t2), abs(t3), abs(t4))
    if scale == 0.0:
        return 0, 0.0, 0.0, 0.0
    inv = 1.0 / scale
    t1, t2, t3, t4 = t1 * inv, t2 * inv, t3 * inv, t4 * inv
    if t1 != 0.0:
        inv = 1.0 / t1
        a, b, c = t2 * inv, t3 * inv, t4 * inv
        if math.isfinite(a) and math.isfinite(b) and math.isfinite(c):
            r = _polish(t1, t2, t3, t4, _largest_root_monic(a, b, c), math.inf)
            if r != 0.0 and abs(r * r * r) * abs(t1) >= abs(t4):
                inv = 1.0 / r
                q0 = -t4 * inv
                q1 = (q0 - t3) * inv
            else:
                q1 = t2 + r * t1
                q0 = t3 + r * q1
            count, x1, x2 = _quadratic(t1, q1, q0, abs(r))
            if count == 0:
                size = max(abs(x1), abs(r))
                if x2 <= TRIPLE_ROOT_TOL * size and abs(x1 - r) <= TRIPLE_ROOT_TOL * size:
                    mean = -t2 / (3.0 * t1)
                    return 3, mean, mean, mean
                return 1, r, 0.0, 0.0
            gap = abs(x2 - x1)
            x1 = _polish(t1, t2, t3, t4, x1, min(gap, abs(x1 - r)))
            x2 = _polish(t1, t2, t3, t4, x2, min(gap, abs(x2 - r)))
            lo, hi = min(x1, x2), max(x1, x2)
            if r <= lo:
                return 3, r, lo, hi
            if r <= hi:
                return 3, lo, r, hi
            return 3, lo, hi, r
    count, x1, x2 = _quadratic(t2, t3, t4, 0.0)
    return count, x1, x2, 0.0


# ---------------------------------------------------------------------------------------------------------
# The seed's test: line pairs of the pencil and their common points

@inline
def _lines(a, h, b, g, f, c):
    """(count, p1, q1, r1, p2, q2, r2): the real lines ``p x + q y + r = 0`` of a degenerate member.

    Which lines it has is Table 1's row D = 0 (:func:`edem._conic.line_pair_type`, the one implementation of
    that row). They are found by the adjugate (projective) method: for ``M = l mᵀ + m lᵀ``, ``adj M = −p pᵀ``
    with ``p = l × m`` the lines' common point (at infinity for parallel lines), so the adjugate's diagonal
    ``(bc − f², ac − g², ab − h²)`` is ≤ 0, and ``M + [p]×`` is the rank-one ``2 l mᵀ`` (or ``2 m lᵀ``): its
    largest entry's row and column are the two lines. ``p`` is the column of the most negative diagonal
    entry over its square root. A double line is the row of the largest diagonal coefficient."""
    kind = _line_pair_type(a, h, b, g, f, c, DEFAULT_TOL, _size((a, h, b, g, f, c)))
    if kind == DOUBLE:
        da, db, dc = abs(a), abs(b), abs(c)
        if da >= db and da >= dc:
            return 1, a, h, g, 0.0, 0.0, 0.0
        if db >= dc:
            return 1, h, b, f, 0.0, 0.0, 0.0
        return 1, g, f, c, 0.0, 0.0, 0.0
    if kind == POINT or kind == NO_POINTS:
        return 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    b11, b22, b33 = b * c - f * f, a * c - g * g, a * b - h * h
    b12, b13, b23 = f * g - h * c, h * f - b * g, g * h - a * f
    k, bkk = 0, b11
    if b22 < bkk:
        k, bkk = 1, b22
    if b33 < bkk:
        k, bkk = 2, b33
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
def _on_ellipse(a, b, c, d, x0, x, y):
    """First-order distance ``|F|/|∇F|`` of (x, y) to the ellipse centred at (x0, 0) at most DISTANCE_TOL."""
    u = x - x0
    gx, gy = a * u + b * y, b * u + c * y
    value = u * gx + y * gy - d
    grad2 = 4.0 * (gx * gx + gy * gy)
    return grad2 > 0.0 and value * value <= DISTANCE_TOL * DISTANCE_TOL * grad2


@inline
def _points_on_line(p, q, r, conic_i, radius_i, conic_j, d):
    """(count, x1, y1, x2, y2): the line's intersections with ellipse i that lie on ellipse j."""
    norm = hypot(p, q)
    if norm == 0.0 or abs(r) > norm * radius_i * (1.0 + 1e-6):
        return 0, 0.0, 0.0, 0.0, 0.0
    inv = 1.0 / norm
    ux, uy = -q * inv, p * inv
    x0, y0 = -r * p * (inv * inv), -r * q * (inv * inv)
    a, b, c, dd = conic_i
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
        if _on_ellipse(a, b, c, dd, 0.0, x, y) and _on_ellipse(conic_j[0], conic_j[1], conic_j[2], conic_j[3],
                                                             d, x, y):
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
def _merge(npts, pts, x, y):
    """Add (x, y) to the ``npts`` points: into the mean with the first within MERGE_TOL, else at the end."""
    for k in range(npts):
        ex, ey = x - pts[2 * k], y - pts[2 * k + 1]
        if ex * ex + ey * ey <= MERGE_TOL * MERGE_TOL:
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
def _member(conic_i, conic_j, d, lam):
    """The six coefficients ``(a, h, b, g, f, c)`` of eq. (9): the member ``f_i + λ f_j`` of the pencil (8),
    ``conic_i``, ``conic_j`` the ``(A, B, C, D)`` of eq. (7), ``d`` the centroid distance."""
    a_i, b_i, c_i, d_i = conic_i
    a_j, b_j, c_j, d_j = conic_j
    return (lam * a_j + a_i, lam * b_j + b_i, lam * c_j + c_i, -lam * a_j * d, -lam * b_j * d,
            lam * a_j * d * d - lam * d_j - d_i)


@inline
def _cubic_coefficients(conic_i, conic_j, d):
    """Coefficients ``(t1, t2, t3, t4)`` of eq. (10), ``det(member(λ)) = t1 λ³ + t2 λ² + t3 λ + t4``.

    With ``Δ = AC − B²`` (``= D`` for ellipse coefficients, but not assumed here):
    ``t1 = −D_j Δ_j``, ``t4 = −D_i Δ_i``,
    ``t2 = A_i (Δ_j d² − C_j D_j) + 2 B_i B_j D_j − C_i A_j D_j − Δ_j D_i``,
    ``t3 = D_i (2 B_i B_j − C_i A_j − A_i C_j) + Δ_i (A_j d² − D_j)``
    (the λ² and λ coefficients are ``tr(adj(M_j) M_i)`` and ``tr(adj(M_i) M_j)``)."""
    a_i, b_i, c_i, d_i = conic_i
    a_j, b_j, c_j, d_j = conic_j
    delta_i = a_i * c_i - b_i * b_i
    delta_j = a_j * c_j - b_j * b_j
    d2 = d * d
    return (-d_j * delta_j,
            a_i * (delta_j * d2 - c_j * d_j) + 2.0 * b_i * b_j * d_j - c_i * a_j * d_j - delta_j * d_i,
            d_i * (2.0 * b_i * b_j - c_i * a_j - a_i * c_j) + delta_i * (a_j * d2 - d_j), -d_i * delta_i)


@inline
def _size(member):
    """The largest coefficient of a member, in absolute value."""
    return max(max(abs(member[0]), abs(member[1]), abs(member[2])),
               max(abs(member[3]), abs(member[4]), abs(member[5])))


@inline
def _seed_points(xi, yi, cos_i, sin_i, ai, bi, xj, yj, cos_j, sin_j, aj, bj, faithful):
    """(count, contained, points, roots, lam): the seed's test, body angles given by their cos and sin.

    ``points`` are (x0, y0, …, x3, y3) global, the first ``count`` meaningful; separated is ``count == 0``
    and not contained. ``roots`` is (n, λ0, λ1, λ2): the n real roots of eq. (10), ascending (n = 0 after the
    bounding-circle exit, which ``faithful`` skips); ``lam`` the root whose line pair gave the points (NaN
    if none did). In the seed's local frame (origin c_i, x axis towards c_j; the global x axis when the
    centres coincide), lengths in units of the largest semi-axis: the coefficients (7) of both ellipses,
    the cubic (10), its real roots best-conditioned first (largest gap to the others), and for each the
    member (9): unless it vanishes (the two equations proportional), its lines (:func:`_lines`) and their
    common points with both ellipses (:func:`_points_on_line`); the first root that yields a point gives
    them. No point (or one) and a centre inside the other ellipse is containment."""
    pts = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    dx, dy = xj - xi, yj - yi
    dist = hypot(dx, dy)
    if not faithful and dist > max(ai, bi) + max(aj, bj):
        return 0, False, pts, (0, 0.0, 0.0, 0.0), math.nan
    scale = max(max(ai, bi), max(aj, bj))
    ca, sa = (dx / dist, dy / dist) if dist > 0.0 else (1.0, 0.0)
    d = dist / scale
    conic_i = _coefficients(cos_i, sin_i, ai, bi, ca, sa, scale)
    conic_j = _coefficients(cos_j, sin_j, aj, bj, ca, sa, scale)
    radius_i = max(ai, bi) / scale
    t1, t2, t3, t4 = _cubic_coefficients(conic_i, conic_j, d)
    count, l0, l1, l2 = _cubic_roots(t1, t2, t3, t4)
    roots = (count, l0, l1, l2)
    zero = (0.0, 0.0, 0.0, 0.0)
    size_i, size_j = _size(_member(conic_i, zero, d, 0.0)), _size(_member(zero, conic_j, d, 1.0))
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
    identical = d == 0.0 and max(max(abs(conic_i[0] - conic_j[0]), abs(conic_i[1] - conic_j[1])),
                                 max(abs(conic_i[2] - conic_j[2]), abs(conic_i[3] - conic_j[3]))) <= 1e-14
    npts, used = 0, math.nan
    for k in range(0 if identical else count):
        lam = l0 if k == 0 else l1 if k == 1 else l2
        ma, mh, mb, mg, mf, mc = _member(conic_i, conic_j, d, lam)
        if _size((ma, mh, mb, mg, mf, mc)) <= RANK_TOL * (size_i + abs(lam) * size_j):
            continue  # the member vanishes: the two equations are proportional
        lines = _lines(ma, mh, mb, mg, mf, mc)
        found = 0
        for line in range(lines[0]):
            p, q, r = (lines[1], lines[2], lines[3]) if line == 0 else (lines[4], lines[5], lines[6])
            on, x1, y1, x2, y2 = _points_on_line(p, q, r, conic_i, radius_i, conic_j, d)
            if on >= 1:
                npts, pts = _merge(npts, pts, x1, y1)
            if on == 2:
                npts, pts = _merge(npts, pts, x2, y2)
            found += on
        if found:
            used = lam
            break
    contained = False
    if npts <= 1:
        contained = (conic_i[0] * d * d < conic_i[3]) or (conic_j[0] * d * d < conic_j[3])
    for m in range(npts):
        x, y = pts[2 * m], pts[2 * m + 1]
        pts = _put(pts, m, xi + scale * (x * ca - y * sa), yi + scale * (x * sa + y * ca))
    return npts, contained, pts, roots, used


cubic_roots = kernel(_cubic_roots.py_func)
seed_points = kernel(_seed_points.py_func)
cubic_coefficients = kernel(_cubic_coefficients.py_func)
_coefficients_py = kernel(_coefficients.py_func)
_member_py = kernel(_member.py_func)


def ellipse_coefficients(a: float, b: float, theta: float) -> tuple[float, float, float, float]:
    """Coefficients ``(A, B, C, D)`` of eq. (7): ``A = b² cos²θ + a² sin²θ``, ``B = (b² − a²) cos θ sin θ``,
    ``C = b² sin²θ + a² cos²θ``, ``D = a² b²``.

    ``a`` is the semi-axis along the body x axis, ``b`` along the body y axis, ``theta`` the angle from
    the local x axis to the body x axis. The ellipse is then ``A x² + 2B x y + C y² = D`` (eq. 5).
    """
    return _coefficients_py(math.cos(theta), math.sin(theta), a, b, 1.0, 0.0, 1.0)


def pencil_member(coefs_i, coefs_j, d: float, lam: float) -> Conic:
    """Member ``f_i + λ f_j`` of the pencil (8) as a general conic, eq. (9).

    ``coefs_i``, ``coefs_j`` are the ``(A, B, C, D)`` of eq. (7); ``d`` is the centroid distance.
    """
    return Conic(*_member_py(tuple(map(float, coefs_i)), tuple(map(float, coefs_j)), float(d), float(lam)))


def real_roots_cubic(t1: float, t2: float, t3: float, t4: float) -> tuple[float, ...]:
    """Real roots of ``t1 x³ + t2 x² + t3 x + t4``, ascending, a double root listed twice.

    One real root from the closed form (trigonometric or Cardano, on a rescaled variable) is polished by
    Newton's method, divided out (backward deflation if it is the larger root, forward otherwise), and
    the quotient solved with the stable quadratic formula; those roots are polished too, with steps
    capped at half the gap to the nearest other root. A complex pair ``u ± iv`` with ``|v|`` at most
    ``DOUBLE_ROOT_TOL`` times the roots' magnitude is returned as the double root ``u``; one within
    ``TRIPLE_ROOT_TOL`` of the real root ``r`` (a triple root is resolved to ∛ε only) as the triple root
    at the mean ``−t2/(3 t1)``. When ``t1`` is zero, or so small against the others that ``t2/t1``
    overflows, the equation is the quadratic (or linear) one. (:func:`cubic_roots`, compiled.)

    Raises
    ------
    ValueError
        If all coefficients are zero.
    """
    if t1 == t2 == t3 == t4 == 0.0:
        raise ValueError("all coefficients are zero")
    count, *roots = cubic_roots(float(t1), float(t2), float(t3), float(t4))
    return tuple(roots[:count])


@dataclass(frozen=True, eq=False)
class SeedContact:
    """Outcome of :func:`seed_contact`.

    Attributes
    ----------
    status : str
        ``"separated"``, ``"touching"`` (one common point, no containment) or ``"overlapping"``.
    points : numpy.ndarray
        ``(k, 2)`` common boundary points in the global frame, ``k`` in 0..4.
    contained : bool
        One ellipse lies inside the other and the boundaries do not cross (no common point, or a single
        internal tangency point); ``status`` is then ``"overlapping"``.
    roots : tuple of float
        Real roots λ of eq. (10), ascending, a double root twice (empty after the bounding-circle exit).
    lam : float or None
        The root whose line pair gave ``points`` (None if no member gave a point).
    """

    status: str
    points: np.ndarray
    contained: bool
    roots: tuple
    lam: float | None


def seed_contact(centre_i, theta_i: float, ai: float, bi: float, centre_j, theta_j: float, aj: float,
                 bj: float, faithful: bool = False) -> SeedContact:
    """The seed's contact test for ellipses ``i`` and ``j`` (:func:`_seed_points`, compiled).

    Parameters
    ----------
    centre_i, centre_j : array_like
        Global centres ``(x, y)``.
    theta_i, theta_j : float
        Body angles (radians, counter-clockwise from the global x axis to the body x axis).
    ai, bi, aj, bj : float
        Semi-axes along the body x and y axes (a circle has ``a == b``).
    faithful : bool
        If False, pairs whose bounding circles are disjoint are reported separated without the pencil.
    """
    npts, contained, pts, roots, lam = seed_points(
        float(centre_i[0]), float(centre_i[1]), math.cos(theta_i), math.sin(theta_i), float(ai), float(bi),
        float(centre_j[0]), float(centre_j[1]), math.cos(theta_j), math.sin(theta_j), float(aj), float(bj),
        faithful)
    if contained or npts >= 2:
        status = "overlapping"
    else:
        status = "touching" if npts else "separated"
    return SeedContact(status, np.array(pts[:2 * npts]).reshape(-1, 2), bool(contained),
                       tuple(roots[1:1 + roots[0]]), None if math.isnan(lam) else float(lam))
