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
- a member is split into its two lines with the adjugate (projective) method, which covers
  intersecting, parallel and coincident lines alike;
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
(``tests/test_seed_vs_oracle.py``); "touching" was seen only within about 1e-12 L (overlap) to 4e-11 L
(gap) of the tangent position along the centre line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .conic import Conic

DISTANCE_TOL = 1e-11
"""A common point lies within this distance (in units of the largest semi-axis) of both ellipses."""
MERGE_TOL = 1e-7
"""Common points closer than this (in units of the largest semi-axis) are one point."""
DOUBLE_ROOT_TOL = 1e-7
"""A complex pair ``u ± iv`` of the cubic with ``|v| <= DOUBLE_ROOT_TOL * max(|u|, |r|)`` is a double root."""
TRIPLE_ROOT_TOL = 5e-5
"""A complex pair within this relative distance of the third (real) root makes a triple root (∛ε ≈ 6e-6)."""
RANK_TOL = 1e-12
"""A member whose adjugate is below this relative size is a double line (rank 1)."""

_NEWTON_STEPS = 8


def ellipse_coefficients(a: float, b: float, theta: float) -> tuple[float, float, float, float]:
    """Coefficients ``(A, B, C, D)`` of eq. (7).

    ``a`` is the semi-axis along the body x axis, ``b`` along the body y axis, ``theta`` the angle from
    the local x axis to the body x axis. The ellipse is then ``A x² + 2B x y + C y² = D`` (eq. 5).
    """
    c, s = math.cos(theta), math.sin(theta)
    a2, b2 = a * a, b * b
    return (b2 * c * c + a2 * s * s, (b2 - a2) * c * s, b2 * s * s + a2 * c * c, a2 * b2)


def _member(ci, cj, d, lam):
    """The six coefficients ``(a, h, b, g, f, c)`` of eq. (9)."""
    ai, bi, ci_, di = ci
    aj, bj, cj_, dj = cj
    return (lam * aj + ai, lam * bj + bi, lam * cj_ + ci_, -lam * aj * d, -lam * bj * d,
            lam * aj * d * d - lam * dj - di)


def pencil_member(coefs_i, coefs_j, d: float, lam: float) -> Conic:
    """Member ``f_i + λ f_j`` of the pencil (8) as a general conic, eq. (9).

    ``coefs_i``, ``coefs_j`` are the ``(A, B, C, D)`` of eq. (7); ``d`` is the centroid distance.
    """
    return Conic(*_member(coefs_i, coefs_j, d, lam))


def cubic_coefficients(coefs_i, coefs_j, d: float) -> tuple[float, float, float, float]:
    """Coefficients ``(t1, t2, t3, t4)`` of eq. (10), ``det(member(λ)) = t1 λ³ + t2 λ² + t3 λ + t4``.

    With ``Δ = AC − B²`` (``= D`` for ellipse coefficients, but not assumed here):
    ``t1 = −D_j Δ_j``, ``t4 = −D_i Δ_i``,
    ``t2 = A_i (Δ_j d² − C_j D_j) + 2 B_i B_j D_j − C_i A_j D_j − Δ_j D_i``,
    ``t3 = D_i (2 B_i B_j − C_i A_j − A_i C_j) + Δ_i (A_j d² − D_j)``
    (the λ² and λ coefficients are ``tr(adj(M_j) M_i)`` and ``tr(adj(M_i) M_j)``).
    """
    ai, bi, ci, di = coefs_i
    aj, bj, cj, dj = coefs_j
    delta_i = ai * ci - bi * bi
    delta_j = aj * cj - bj * bj
    d2 = d * d
    t1 = -dj * delta_j
    t2 = ai * (delta_j * d2 - cj * dj) + 2.0 * bi * bj * dj - ci * aj * dj - delta_j * di
    t3 = di * (2.0 * bi * bj - ci * aj - ai * cj) + delta_i * (aj * d2 - dj)
    t4 = -di * delta_i
    return t1, t2, t3, t4


def _poly(t1, t2, t3, t4, x):
    return ((t1 * x + t2) * x + t3) * x + t4


def _polish(t1, t2, t3, t4, x, gap):
    """Newton steps on the cubic, kept only while ``|p|`` decreases and the step stays below ``gap / 2``."""
    px = _poly(t1, t2, t3, t4, x)
    for _ in range(_NEWTON_STEPS):
        dp = (3.0 * t1 * x + 2.0 * t2) * x + t3
        if px == 0.0 or dp == 0.0:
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


def _quadratic_roots(q2, q1, q0):
    """Roots of ``q2 x² + q1 x + q0`` (``q2 != 0``): ``(True, x1, x2)`` real ascending, or ``(False, u, v)``
    for the complex pair ``u ± iv``, ``v > 0``."""
    disc = q1 * q1 - 4.0 * q2 * q0
    if disc >= 0.0:
        q = -0.5 * (q1 + math.copysign(math.sqrt(disc), q1))
        if q == 0.0:
            return True, 0.0, 0.0
        x1, x2 = q / q2, q0 / q
        return (True, x1, x2) if x1 <= x2 else (True, x2, x1)
    return False, -q1 / (2.0 * q2), math.sqrt(-disc) / (2.0 * abs(q2))


def _largest_real_root_monic(a, b, c):
    """A real root of largest magnitude of ``x³ + a x² + b x + c`` (closed form, variable rescaled)."""
    s = max(abs(a), math.sqrt(abs(b)), math.cbrt(abs(c)))
    if s == 0.0:
        return 0.0
    a, b, c = a / s, b / s / s, c / s / s / s
    q = (a * a - 3.0 * b) / 9.0
    r = (2.0 * a * a * a - 9.0 * a * b + 27.0 * c) / 54.0
    q3 = q * q * q
    if r * r < q3:
        phi = math.acos(max(-1.0, min(1.0, r / math.sqrt(q3))))
        m = -2.0 * math.sqrt(q)
        x = 0.0
        for k in range(3):
            xk = m * math.cos((phi + 2.0 * math.pi * k) / 3.0) - a / 3.0
            if abs(xk) > abs(x):
                x = xk
    else:
        big = -math.copysign(math.cbrt(abs(r) + math.sqrt(r * r - q3)), r)
        x = big + (q / big if big != 0.0 else 0.0) - a / 3.0
    return s * x


def real_roots_cubic(t1: float, t2: float, t3: float, t4: float) -> tuple[float, ...]:
    """Real roots of ``t1 x³ + t2 x² + t3 x + t4``, ascending, a double root listed twice.

    One real root from the closed form (trigonometric or Cardano, on a rescaled variable) is polished by
    Newton's method, divided out (backward deflation if it is the larger root, forward otherwise), and
    the quotient solved with the stable quadratic formula; those roots are polished too, with steps
    capped at half the gap to the nearest other root. A complex pair ``u ± iv`` with ``|v|`` at most
    ``DOUBLE_ROOT_TOL`` times the roots' magnitude is returned as the double root ``u``; one within
    ``TRIPLE_ROOT_TOL`` of the real root ``r`` (a triple root is resolved to ∛ε only) as the triple root
    at the mean ``−t2/(3 t1)``. When ``t1`` is
    zero, or so small against the others that ``t2/t1`` overflows, the equation is the quadratic (or
    linear) one.

    Raises
    ------
    ValueError
        If all coefficients are zero.
    """
    scale = max(abs(t1), abs(t2), abs(t3), abs(t4))
    if scale == 0.0:
        raise ValueError("all coefficients are zero")
    t1, t2, t3, t4 = t1 / scale, t2 / scale, t3 / scale, t4 / scale
    if t1 != 0.0:
        a, b, c = t2 / t1, t3 / t1, t4 / t1
        if math.isfinite(a) and math.isfinite(b) and math.isfinite(c):
            r = _polish(t1, t2, t3, t4, _largest_real_root_monic(a, b, c), math.inf)
            if r != 0.0 and abs(r) ** 3 * abs(t1) >= abs(t4):
                q0 = -t4 / r
                q1 = (q0 - t3) / r
            else:
                q1 = t2 + r * t1
                q0 = t3 + r * q1
            real, x1, x2 = _quadratic_roots(t1, q1, q0)
            if not real:
                size = max(abs(x1), abs(r))
                if x2 <= DOUBLE_ROOT_TOL * size:
                    return tuple(sorted((r, x1, x1)))
                if x2 <= TRIPLE_ROOT_TOL * size and abs(x1 - r) <= TRIPLE_ROOT_TOL * size:
                    mean = -t2 / (3.0 * t1)
                    return (mean, mean, mean)
                return (r,)
            gap = x2 - x1
            x1 = _polish(t1, t2, t3, t4, x1, min(gap, abs(x1 - r)))
            x2 = _polish(t1, t2, t3, t4, x2, min(gap, abs(x2 - r)))
            return tuple(sorted((r, x1, x2)))
    if t2 == 0.0:
        return () if t3 == 0.0 else (-t4 / t3,)
    real, x1, x2 = _quadratic_roots(t2, t3, t4)
    if real:
        return (x1, x2)
    return (x1, x1) if x2 <= DOUBLE_ROOT_TOL * abs(x1) else ()


def _lines_of_member(a, h, b, g, f, c):
    """The real lines ``(p, q, r)`` of a degenerate member, or ``()`` when its lines are imaginary.

    Adjugate method: for ``M = l mᵀ + m lᵀ``, ``adj M = −p pᵀ`` with ``p = l × m`` the lines' common point
    (at infinity for parallel lines), and ``M + [p]×`` is the rank-one ``2 l mᵀ`` (or ``2 m lᵀ``): its
    largest entry's row and column are the two lines. Positive diagonal of the adjugate means imaginary
    lines (``D0 > 0`` or ``g² − ac``, ``f² − bc`` negative: Table 1); a vanishing adjugate a double line.
    """
    b11, b22, b33 = b * c - f * f, a * c - g * g, a * b - h * h
    b12, b13, b23 = f * g - h * c, h * f - b * g, g * h - a * f
    size = max(abs(a), abs(h), abs(b), abs(g), abs(f), abs(c))
    k = 0
    if abs(b22) > abs(b11):
        k = 1
    if abs(b33) > abs((b11, b22)[k]):
        k = 2
    bkk = (b11, b22, b33)[k]
    if abs(bkk) <= RANK_TOL * size * size:
        if abs(a) >= abs(b) and abs(a) >= abs(c):
            return ((a, h, g),)
        return ((h, b, f),) if abs(b) >= abs(c) else ((g, f, c),)
    if bkk > 0.0:
        return ()
    beta = math.sqrt(-bkk)
    p1, p2, p3 = ((b11, b12, b13), (b12, b22, b23), (b13, b23, b33))[k]
    p1, p2, p3 = p1 / beta, p2 / beta, p3 / beta
    rows = ((a, h - p3, g + p2), (h + p3, b, f - p1), (g - p2, f + p1, c))
    best, m, n = -1.0, 0, 0
    for i in range(3):
        for j in range(3):
            if abs(rows[i][j]) > best:
                best, m, n = abs(rows[i][j]), i, j
    return (rows[m], (rows[0][n], rows[1][n], rows[2][n]))


def _distance(coefs, x0, x, y):
    """First-order distance ``|F|/|∇F|`` of ``(x, y)`` to ellipse (5)/(6) centred at ``(x0, 0)``."""
    a, b, c, d = coefs
    u = x - x0
    gx, gy = a * u + b * y, b * u + c * y
    value = u * gx + y * gy - d
    grad = 2.0 * math.hypot(gx, gy)
    return abs(value) / grad if grad > 0.0 else math.inf


def _points_on_line(line, coefs_i, radius_i, coefs_j, d):
    """Common points of the ellipses on ``line``: its intersections with ellipse i that lie on ellipse j."""
    p, q, r = line
    norm = math.hypot(p, q)
    if norm == 0.0 or abs(r) > norm * radius_i * (1.0 + 1e-6):
        return []
    ux, uy = -q / norm, p / norm
    x0, y0 = -r * p / (norm * norm), -r * q / (norm * norm)
    a, b, c, dd = coefs_i
    alpha = a * ux * ux + 2.0 * b * ux * uy + c * uy * uy
    beta = a * ux * x0 + b * (ux * y0 + uy * x0) + c * uy * y0
    gamma = a * x0 * x0 + 2.0 * b * x0 * y0 + c * y0 * y0 - dd
    disc = beta * beta - alpha * gamma
    if disc >= 0.0:
        qq = -(beta + math.copysign(math.sqrt(disc), beta))
        ts = (qq / alpha, gamma / qq) if qq != 0.0 else (0.0,)
    else:
        ts = (-beta / alpha,)
    found = []
    for t in ts:
        x, y = x0 + t * ux, y0 + t * uy
        if (_distance(coefs_i, 0.0, x, y) <= DISTANCE_TOL
                and _distance(coefs_j, d, x, y) <= DISTANCE_TOL):
            found.append((x, y))
    return found


def _merge(points):
    """Points closer than MERGE_TOL replaced by their mean."""
    merged = []
    for x, y in points:
        for k, (mx, my) in enumerate(merged):
            if math.hypot(x - mx, y - my) <= MERGE_TOL:
                merged[k] = (0.5 * (x + mx), 0.5 * (y + my))
                break
        else:
            merged.append((x, y))
    return merged


def _common_points(coefs_i, coefs_j, d, radius_i, roots):
    """Points of the first real line pair that yields any (best-conditioned root first), and its λ."""
    gaps = [min((abs(lam - mu) for m, mu in enumerate(roots) if m != k), default=math.inf)
            for k, lam in enumerate(roots)]
    size_i = max(map(abs, _member(coefs_i, (0.0, 0.0, 0.0, 0.0), d, 0.0)))
    size_j = max(map(abs, _member((0.0, 0.0, 0.0, 0.0), coefs_j, d, 1.0)))
    for _, lam in sorted(zip(gaps, roots, strict=True), reverse=True):
        member = _member(coefs_i, coefs_j, d, lam)
        if max(map(abs, member)) <= RANK_TOL * (size_i + abs(lam) * size_j):
            continue  # the member vanishes: the two equations are proportional
        found = []
        for line in _lines_of_member(*member):
            found.extend(_points_on_line(line, coefs_i, radius_i, coefs_j, d))
        if found:
            return _merge(found), lam
    return [], None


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


def seed_contact(ci, theta_i: float, ai: float, bi: float, cj, theta_j: float, aj: float, bj: float,
                 faithful: bool = False) -> SeedContact:
    """The seed's contact test for ellipses ``i`` and ``j``.

    Parameters
    ----------
    ci, cj : array_like
        Global centres ``(x, y)``.
    theta_i, theta_j : float
        Body angles (radians, counter-clockwise from the global x axis to the body x axis).
    ai, bi, aj, bj : float
        Semi-axes along the body x and y axes (a circle has ``a == b``).
    faithful : bool
        If False, pairs whose bounding circles are disjoint are reported separated without the pencil.

    Notes
    -----
    Works in the seed's local frame (origin ``ci``, x axis towards ``cj``; the global x axis when the
    centres coincide), with lengths divided by the largest semi-axis. The tolerances are in the module
    docstring.
    """
    xi, yi = float(ci[0]), float(ci[1])
    dx, dy = float(cj[0]) - xi, float(cj[1]) - yi
    dist = math.hypot(dx, dy)
    if not faithful and dist > max(ai, bi) + max(aj, bj):
        return SeedContact("separated", np.empty((0, 2)), False, (), None)
    scale = max(ai, bi, aj, bj)
    alpha = math.atan2(dy, dx) if dist > 0.0 else 0.0
    d = dist / scale
    coefs_i = ellipse_coefficients(ai / scale, bi / scale, theta_i - alpha)
    coefs_j = ellipse_coefficients(aj / scale, bj / scale, theta_j - alpha)
    radius_i = max(ai, bi) / scale
    roots = real_roots_cubic(*cubic_coefficients(coefs_i, coefs_j, d))
    identical = d == 0.0 and max(abs(u - v) for u, v in zip(coefs_i, coefs_j, strict=True)) <= 1e-14
    points, used = ([], None) if identical else _common_points(coefs_i, coefs_j, d, radius_i, roots)
    contained = False
    if len(points) <= 1:
        contained = (coefs_i[0] * d * d < coefs_i[3]) or (coefs_j[0] * d * d < coefs_j[3])
    if contained or len(points) >= 2:
        status = "overlapping"
    else:
        status = "touching" if points else "separated"
    ca, sa = math.cos(alpha), math.sin(alpha)
    glob = np.array([[xi + scale * (x * ca - y * sa), yi + scale * (x * sa + y * ca)] for x, y in points])
    return SeedContact(status, glob.reshape(-1, 2), contained, roots, used)
