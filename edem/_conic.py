"""Conic algebra of the seed paper: the general conic and its classification (Table 1).

A conic is the zero set of the general second-degree equation, the seed's eq. (1) (and (9) for members
of the pencil)::

    a x² + 2h x y + b y² + 2g x + 2f y + c = 0,

with symmetric matrix ``[[a, h, g], [h, b, f], [g, f, c]]``. Table 1 of the seed classifies it from three
invariants: ``D`` the 3×3 determinant (eq. 2), ``D0 = ab − h²`` (eq. 3) and ``σ = a + b`` (eq. 4), and, for
``D = D0 = 0``, from the signs of ``g² − ac`` and ``f² − bc``:

==========  =====================================  ==========  ==================================
            D0 > 0                                 D0 = 0      D0 < 0
==========  =====================================  ==========  ==================================
D ≠ 0       ellipse: real if σD < 0, else          parabola    hyperbola
            imaginary
D = 0       point ellipse (two imaginary lines     see below   two real intersecting lines
            meeting in one real point)
==========  =====================================  ==========  ==================================

For ``D = D0 = 0``: parallel real lines if ``g² − ac`` or ``f² − bc`` is positive, a double line if both are
zero, no real points (two imaginary parallel lines) if they are negative (the two never have opposite signs:
they are minus two diagonal cofactors of a rank ≤ 2 matrix whose adjugate is a multiple of ``v vᵀ``).

Every quantity Table 1 tests (``D0``, ``σD``, ``g² − ac``, ``f² − bc``) is a product of an even number of
coefficients, so the classification is unchanged when the equation is multiplied by any non-zero constant.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from ._jit import inline, kernel

DEFAULT_TOL = 1e-10
"""Relative tolerance under which ``D``, ``D0``, ``g² − ac``, ``f² − bc`` count as zero (the seed's test uses
it too, through :func:`line_pair_type`)."""
INTERSECTING, POINT, PARALLEL, DOUBLE, NO_POINTS = range(5)
"""Codes of the cells of Table 1's row D = 0, as :func:`line_pair_type` returns them."""


@dataclass(frozen=True)
class Conic:
    """The conic ``a x² + 2h x y + b y² + 2g x + 2f y + c = 0`` (seed eq. 1 / 9)."""

    a: float
    h: float
    b: float
    g: float
    f: float
    c: float

    def matrix(self) -> np.ndarray:
        """Symmetric 3×3 matrix ``[[a, h, g], [h, b, f], [g, f, c]]``."""
        return np.array([[self.a, self.h, self.g], [self.h, self.b, self.f], [self.g, self.f, self.c]])

    @property
    def D(self) -> float:
        """Determinant of :meth:`matrix` (seed eq. 2)."""
        a, h, b, g, f, c = self.a, self.h, self.b, self.g, self.f, self.c
        return a * (b * c - f * f) - h * (h * c - f * g) + g * (h * f - b * g)

    @property
    def D0(self) -> float:
        """``ab − h²`` (seed eq. 3)."""
        return self.a * self.b - self.h * self.h

    @property
    def sigma(self) -> float:
        """``a + b`` (seed eq. 4)."""
        return self.a + self.b

    def value(self, x, y):
        """Left-hand side of the equation at ``(x, y)`` (scalars or arrays)."""
        return (self.a * x * x + 2.0 * self.h * x * y + self.b * y * y
                + 2.0 * self.g * x + 2.0 * self.f * y + self.c)


class ConicType(enum.Enum):
    """The cells of the seed's Table 1."""

    REAL_ELLIPSE = "real ellipse"
    IMAGINARY_ELLIPSE = "imaginary ellipse"
    PARABOLA = "parabola"
    HYPERBOLA = "hyperbola"
    INTERSECTING_LINES = "two real intersecting lines"
    POINT_ELLIPSE = "point ellipse (two imaginary lines meeting in a real point)"
    PARALLEL_LINES = "two real parallel lines"
    DOUBLE_LINE = "double line (two coincident lines)"
    NO_REAL_POINTS = "no real points (two imaginary parallel lines)"


@inline
def _sign(value, magnitude, tol):
    """Sign of ``value``, or 0 when ``|value| <= tol * magnitude``."""
    if abs(value) <= tol * magnitude:
        return 0
    return 1 if value > 0.0 else -1


@inline
def _line_pair_type(a, h, b, g, f, c, tol, size):
    """Table 1's row D = 0 (the degenerate conics, the pencil's members at the roots of eq. 10): one of
    INTERSECTING (``D0 < 0``), POINT (``D0 > 0``: two imaginary lines meeting in a real point) and, for
    ``D0 = 0``, PARALLEL (``g² − ac`` or ``f² − bc`` positive), DOUBLE (both zero) or NO_POINTS (negative).

    The three quantities are minus the adjugate's diagonal (``D0 = ab − h²``, ``g² − ac``, ``f² − bc``), each
    zero when at most ``tol`` times the sum of the absolute values of its two terms plus ``size²``
    (:func:`classify` passes 0; the seed's test the member's largest coefficient, since a coefficient that
    cancels to rounding noise in ``f_i + λ f_j``, e.g. ``a ≈ 10⁻¹⁵`` of a parallel pair, makes its own
    terms no measure of zero)."""
    floor = size * size
    d0 = _sign(a * b - h * h, abs(a * b) + h * h + floor, tol)
    if d0 < 0:
        return INTERSECTING
    if d0 > 0:
        return POINT
    s1 = _sign(g * g - a * c, g * g + abs(a * c) + floor, tol)
    s2 = _sign(f * f - b * c, f * f + abs(b * c) + floor, tol)
    if s1 > 0 or s2 > 0:
        return PARALLEL
    if s1 == 0 and s2 == 0:
        return DOUBLE
    return NO_POINTS


line_pair_type = kernel(_line_pair_type.py_func)
_LINE_PAIR_TYPES = (ConicType.INTERSECTING_LINES, ConicType.POINT_ELLIPSE, ConicType.PARALLEL_LINES,
                    ConicType.DOUBLE_LINE, ConicType.NO_REAL_POINTS)


def classify(conic: Conic, tol: float = DEFAULT_TOL) -> ConicType:
    """Type of ``conic`` by the seed's Table 1.

    A quantity counts as zero when it is at most ``tol`` times the sum of the absolute values of the terms
    it is computed from: the six products of the Leibniz expansion for ``D``, ``|ab| + h²`` for ``D0``,
    ``g² + |ac|`` for ``g² − ac`` (likewise ``f² − bc``). That is the size of the rounding error of the
    computation, so the test is invariant under scaling of the equation and of the coordinates, and a
    conic that is degenerate in exact arithmetic (e.g. a rotated and translated line pair) is recognised
    as such. ``tol`` must exceed a few units of machine epsilon.

    Raises
    ------
    ValueError
        If all six coefficients are zero.
    """
    a, h, b, g, f, c = conic.a, conic.h, conic.b, conic.g, conic.f, conic.c
    if a == h == b == g == f == c == 0.0:
        raise ValueError("the zero equation is not a conic")
    d_terms = (abs(a * b * c) + 2.0 * abs(h * f * g) + abs(a * f * f) + abs(b * g * g) + abs(c * h * h))
    d_sign = _sign(conic.D, d_terms, tol)
    if d_sign == 0:
        return _LINE_PAIR_TYPES[line_pair_type(a, h, b, g, f, c, tol, 0.0)]
    d0_sign = _sign(conic.D0, abs(a * b) + h * h, tol)
    if d0_sign > 0:
        return ConicType.REAL_ELLIPSE if conic.sigma * d_sign < 0 else ConicType.IMAGINARY_ELLIPSE
    if d0_sign == 0:
        return ConicType.PARABOLA
    return ConicType.HYPERBOLA
