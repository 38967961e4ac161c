"""An independent two-ellipse contact oracle: the algebraic condition of Wang, Wang & Kim (2001).

Write ellipse ``n`` as the 3×3 symmetric matrix ``M_n`` with ``Xᵀ M_n X < 0`` inside (``X = (x, y, 1)``):
``M = [[Q, −Q c], [−cᵀQ, cᵀQ c − 1]]``, ``Q = R diag(a⁻², b⁻²) Rᵀ``. The characteristic polynomial
``f(μ) = det(μ M_i + M_j)`` always has a negative root; the ellipses are separated iff the other two roots
are real, positive and distinct, and touch externally iff they form a positive double root; otherwise they
overlap. (For unit circles at distance d the two roots are real for d ≥ 2, double at d = 2, and an internal
tangency gives a negative double root, so it counts as overlapping.) The roots are the eigenvalues of
``−M_i⁻¹ M_j``, computed by numpy (LAPACK), batched over pairs. Nothing here uses ``edem``.
"""

from __future__ import annotations

import numpy as np

SEPARATED, TOUCHING, OVERLAPPING = 0, 1, 2
NAMES = {SEPARATED: "separated", TOUCHING: "touching", OVERLAPPING: "overlapping"}
TOUCH_TOL = 1e-6
"""Relative distance between the two largest roots below which the oracle calls a double root (touching)."""


def ellipse_matrices(centres, angles, a, b) -> np.ndarray:
    """Stack ``(N, 3, 3)`` of ellipse matrices, negative inside."""
    centres = np.atleast_2d(np.asarray(centres, float))
    angles, a, b = (np.atleast_1d(np.asarray(v, float)) for v in (angles, a, b))
    c, s = np.cos(angles), np.sin(angles)
    ia2, ib2 = 1.0 / (a * a), 1.0 / (b * b)
    q11 = c * c * ia2 + s * s * ib2
    q12 = c * s * (ia2 - ib2)
    q22 = s * s * ia2 + c * c * ib2
    x, y = centres[:, 0], centres[:, 1]
    m = np.empty((len(q11), 3, 3))
    m[:, 0, 0], m[:, 0, 1], m[:, 1, 1] = q11, q12, q22
    m[:, 1, 0] = q12
    m[:, 0, 2] = m[:, 2, 0] = -(q11 * x + q12 * y)
    m[:, 1, 2] = m[:, 2, 1] = -(q12 * x + q22 * y)
    m[:, 2, 2] = q11 * x * x + 2.0 * q12 * x * y + q22 * y * y - 1.0
    return m


def oracle_status(mi: np.ndarray, mj: np.ndarray) -> np.ndarray:
    """Status code per pair (SEPARATED, TOUCHING, OVERLAPPING) from the roots of ``det(μ M_i + M_j)``."""
    mu = np.linalg.eigvals(-np.linalg.solve(mi, mj))
    mu = np.take_along_axis(mu, np.argsort(mu.real, axis=1), axis=1)
    m2, m3 = mu[:, 1], mu[:, 2]
    positive = (m2.real > 0.0) & (m3.real > 0.0)
    double = np.abs(m3 - m2) <= TOUCH_TOL * np.abs(m3)
    real = (m2.imag == 0.0) & (m3.imag == 0.0)
    status = np.full(len(mu), OVERLAPPING)
    status[positive & real] = SEPARATED
    status[positive & double] = TOUCHING
    return status


def pair_status(ci, ti, ai, bi, cj, tj, aj, bj) -> np.ndarray:
    """Oracle status for arrays of pairs (centres ``(N, 2)``, the rest ``(N,)``)."""
    return oracle_status(ellipse_matrices(ci, ti, ai, bi), ellipse_matrices(cj, tj, aj, bj))


def tangent_distance(ci, ti, ai, bi, direction, tj, aj, bj, iterations: int = 60) -> np.ndarray:
    """Distance t along unit ``direction`` at which ellipse j centred at ``ci + t·direction`` touches i.

    Bisection on the oracle between t = 0 (overlapping) and the sum of the bounding radii (separated):
    the set of overlapping translations is convex and contains 0, so the verdict is monotone in t.
    """
    lo = np.zeros(len(ti))
    hi = np.maximum(ai, bi) + np.maximum(aj, bj) + 1e-9
    mi = ellipse_matrices(ci, ti, ai, bi)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        over = oracle_status(mi, ellipse_matrices(ci + mid[:, None] * direction, tj, aj, bj)) == OVERLAPPING
        lo = np.where(over, mid, lo)
        hi = np.where(over, hi, mid)
    return 0.5 * (lo + hi)
