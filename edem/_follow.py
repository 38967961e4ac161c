"""The followed pair: what the kernels' time loop does instead of the seed's test for a pair seen last step.

Each candidate pair of ellipses remembers what settled it in the previous step (:func:`_pair_step`), and
the seed's test (:mod:`edem._pencil`) runs only where that does not settle it again:

- a pair that was separated is rejected when an axis separates it by more than ``SEPARATION_TOL`` times
  the largest semi-axis: last step's axis first, then the axes of Newton's method on the gap along an
  axis (:func:`_separated`; from the centre line for a pair not seen before). Such a pair has no common
  point and neither centre inside the other, so the seed's test would find it separated;
- a pair that had two common points has them followed: Newton's method on ``f_i = f_j = 0`` in body
  i's frame from the points extrapolated from the last two steps, converged to round-off (two steps
  each in a settled bed), then certified the only two common points (:func:`_follow`: each ellipse's
  pole of the chord strictly inside the other, on opposite sides of the chord; where four points
  exist or the boundaries are nearly tangent the certificate fails). The seed's test would find the
  same two points, to round-off (``tests/core/test_follow.py``); the chord geometry from the two points is
  :func:`edem._geometry._chord`, the same function the seed's outcome goes through;
- the memory is forgotten at each neighbour-list build (:func:`edem._kernels.rebuild`).
"""

from __future__ import annotations

from ._geometry import _chord, _circles, _seeded
from ._jit import frame, hypot, inline, kernel
from ._pencil import MERGE_TOL
from ._primitives import ellipse_support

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


@inline
def _extreme(a, b, c, s, ux, uy):
    """(S(u), x, y, ρ): the support of an ellipse along u, its point there relative to the centre and the
    radius of curvature there."""
    px, py = frame(c, s, ux, uy)
    h = ellipse_support(a, b, px, py)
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
        norm = hypot(ux, uy)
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
def _follow(ai, bi, ai2, bi2, ox, oy, cr, sr, aj, bj, aj2, bj2, guess, scale):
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
    if not converged or (p2x - p1x) ** 2 + (p2y - p1y) ** 2 <= (MERGE_TOL * scale) ** 2:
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
def _pair_step(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj, persistent, kind, memo, inverse):
    """(found, nx, ny, px, py, depth, kind, memo, how) of two bodies as :func:`edem._geometry.pair_geometry`
    (``found`` False where it returns None), angles given by their cos and sin, started from what the pair
    left last step (``kind``, ``memo``, see :data:`NOTHING`; ``inverse`` holds 1/a_i², 1/b_i², 1/a_j²,
    1/b_j²): last step's separating axis is tried first (:func:`_separated`), last step's two common
    points are followed (:func:`_follow`); the seed's test runs where these do not settle the pair, after
    a separation test from the centre line unless the pair was ``persistent`` in contact. Returns what the
    pair leaves for the next step, and how it was settled (``how``: CIRCLES, AXIS, FOLLOWED or SEEDED)."""
    if ai == bi and aj == bj:
        found, nx, ny, px, py, depth = _circles(xi, yi, ai, xj, yj, aj)
        return found, nx, ny, px, py, depth, NOTHING, memo, CIRCLES
    dx, dy = xj - xi, yj - yi
    scale = max(max(ai, bi), max(aj, bj))
    if kind == POINTS:  # from the points (in i's frame) extrapolated from the last two steps
        ox, oy = frame(ci, si, dx, dy)  # j's centre and axes in i's frame
        cr, sr = cj * ci + sj * si, sj * ci - cj * si
        guess = (2.0 * memo[0] - memo[4], 2.0 * memo[1] - memo[5], 2.0 * memo[2] - memo[6],
                 2.0 * memo[3] - memo[7])
        followed, local = _follow(ai, bi, inverse[0], inverse[1], ox, oy, cr, sr, aj, bj, inverse[2],
                                  inverse[3], guess, scale)
        if followed:
            found, nx, ny, px, py, depth = _chord(xi, yi, ci, si, ai, bi, ox, oy, cr, sr, aj, bj, local,
                                                  scale)
            return found, nx, ny, px, py, depth, POINTS, (local[0], local[1], local[2], local[3], memo[0],
                                                          memo[1], memo[2], memo[3]), FOLLOWED
    elif kind == AXIS or not persistent:  # the distance is needed here only (not by a followed pair)
        dist = hypot(dx, dy)
        if dist > 0.0:
            ux, uy = (memo[0], memo[1]) if kind == AXIS else (dx / dist, dy / dist)
            separated, ux, uy = _separated(dx, dy, ux, uy, ci, si, ai, bi, cj, sj, aj, bj,
                                           SEPARATION_TOL * scale)
            if separated:
                return False, 0.0, 0.0, 0.0, 0.0, 0.0, AXIS, (ux, uy, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0), AXIS
    found, nx, ny, px, py, depth, chord, local = _seeded(xi, yi, ci, si, ai, bi, xj, yj, cj, sj, aj, bj)
    if not chord:
        return found, nx, ny, px, py, depth, NOTHING, memo, SEEDED
    return found, nx, ny, px, py, depth, POINTS, (local[0], local[1], local[2], local[3], local[0], local[1],
                                                  local[2], local[3]), SEEDED


follow = kernel(_follow.py_func)
pair_step = kernel(_pair_step.py_func)
