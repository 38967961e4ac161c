"""Rigid 2D shapes of unit thickness: circle, ellipse, rectangle.

Every shape lives in its body frame: semi-axis (or half-length) ``a`` along the body's x axis and ``b``
along its y axis; a circle has ``a == b == r``. Mass is ``density * area * 1 m`` (discs of unit thickness),
so masses are in kg and moments of inertia in kg·m² per metre of thickness.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CIRCLE, ELLIPSE, RECTANGLE = 0, 1, 2
SHAPE_CODES = {"circle": CIRCLE, "ellipse": ELLIPSE, "rectangle": RECTANGLE}
SHAPE_NAMES = {code: name for name, code in SHAPE_CODES.items()}


@dataclass(frozen=True)
class Shape:
    """A shape by its kind and its two half-sizes (metres)."""

    kind: str
    a: float
    b: float

    @property
    def code(self) -> int:
        return SHAPE_CODES[self.kind]

    @property
    def area(self) -> float:
        return area(self.code, self.a, self.b)

    def mass(self, density: float) -> float:
        return density * self.area

    def inertia(self, density: float) -> float:
        return inertia(self.code, self.a, self.b, self.mass(density))

    @property
    def bounding_radius(self) -> float:
        return bounding_radius(self.code, self.a, self.b)

    def support(self, angle: float, direction) -> float:
        """Largest projection ``max x·u`` of the body (centred at the origin, turned by ``angle``)."""
        return support(self.code, self.a, self.b, angle, direction)


def area(code: int, a: float, b: float) -> float:
    if code == RECTANGLE:
        return 4.0 * a * b
    return math.pi * a * b


def inertia(code: int, a: float, b: float, mass: float) -> float:
    """Polar moment of inertia about the centroid: m(a²+b²)/4 (ellipse, circle), m(a²+b²)/3 (rectangle)."""
    if code == RECTANGLE:
        return mass * (a * a + b * b) / 3.0
    return mass * (a * a + b * b) / 4.0


def bounding_radius(code: int, a: float, b: float) -> float:
    if code == RECTANGLE:
        return math.hypot(a, b)
    return max(a, b)


def support(code: int, a: float, b: float, angle: float, direction) -> float:
    """Support function h(u) = max over the shape of x·u, for a shape centred at the origin
    (:func:`edem._primitives.support`)."""
    from ._primitives import support

    return support(code, a, b, math.cos(angle), math.sin(angle), float(direction[0]), float(direction[1]))


def support_point(code: int, a: float, b: float, angle: float, direction) -> np.ndarray:
    """The point of the shape (centred at the origin) farthest along ``direction``
    (:func:`edem._primitives.support_point`): for an ellipse ``R diag(a², b²) Rᵀu / h(u)``, for a rectangle
    the corner in that direction (on a tie the corner with the positive sign)."""
    from ._primitives import support_point

    return np.array(support_point(code, a, b, math.cos(angle), math.sin(angle), float(direction[0]),
                                  float(direction[1])))


def rectangle_corners(a: float, b: float, angle: float) -> np.ndarray:
    """The four corners (4, 2) of a rectangle centred at the origin, counter-clockwise from (+a, +b)
    (:func:`edem._primitives.rectangle_corner`)."""
    from ._primitives import rectangle_corner

    c, s = math.cos(angle), math.sin(angle)
    return np.array([rectangle_corner(a, b, c, s, k) for k in range(4)])
