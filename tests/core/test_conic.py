"""Conic algebra: invariants (seed eqs. 2-4) and Table 1 classification."""

import math

import numpy as np
import pytest

from edem._conic import Conic, ConicType, classify

# One hand-made conic per cell of Table 1: (a, h, b, g, f, c) of a x² + 2hxy + b y² + 2gx + 2fy + c.
HAND_MADE = {
    ConicType.REAL_ELLIPSE: (1.0, 0.0, 1.0, 0.0, 0.0, -1.0),  # x² + y² − 1
    ConicType.IMAGINARY_ELLIPSE: (1.0, 0.0, 1.0, 0.0, 0.0, 1.0),  # x² + y² + 1
    ConicType.PARABOLA: (-1.0, 0.0, 0.0, 0.0, 0.5, 0.0),  # y − x²
    ConicType.HYPERBOLA: (1.0, 0.0, -1.0, 0.0, 0.0, -1.0),  # x² − y² − 1
    ConicType.INTERSECTING_LINES: (1.0, 0.0, -1.0, 0.0, 0.0, 0.0),  # x² − y²
    ConicType.POINT_ELLIPSE: (1.0, 0.0, 1.0, 0.0, 0.0, 0.0),  # x² + y²
    ConicType.PARALLEL_LINES: (1.0, 0.0, 0.0, 0.0, 0.0, -1.0),  # x² − 1
    ConicType.DOUBLE_LINE: (1.0, 0.0, 0.0, 0.0, 0.0, 0.0),  # x²
    ConicType.NO_REAL_POINTS: (1.0, 0.0, 0.0, 0.0, 0.0, 1.0),  # x² + 1
}


def transformed(conic: Conic, angle: float, shift, zoom: float, factor: float) -> Conic:
    """The conic moved by a similarity (rotate by ``angle``, scale by ``zoom``, translate by ``shift``),
    its equation multiplied by ``factor``."""
    c, s = math.cos(angle), math.sin(angle)
    # x_old = R^T (x_new - shift) / zoom, as a homogeneous map x_old = T x_new.
    rt = np.array([[c, s], [-s, c]]) / zoom
    t = np.eye(3)
    t[:2, :2] = rt
    t[:2, 2] = -rt @ np.asarray(shift, float)
    m = factor * (t.T @ conic.matrix() @ t)
    return Conic(m[0, 0], m[0, 1], m[1, 1], m[0, 2], m[1, 2], m[2, 2])


def test_invariants_match_definitions():
    conic = Conic(2.0, 0.3, 1.5, -0.7, 0.4, -3.0)
    m = conic.matrix()
    assert np.array_equal(m, m.T)
    assert conic.D == pytest.approx(np.linalg.det(m), rel=1e-14)
    assert conic.D0 == pytest.approx(2.0 * 1.5 - 0.09, rel=1e-15)
    assert conic.sigma == 3.5
    x, y = 0.3, -1.2
    xh = np.array([x, y, 1.0])
    assert conic.value(x, y) == pytest.approx(xh @ m @ xh, rel=1e-14)
    xs, ys = np.array([0.0, 1.0]), np.array([2.0, -1.0])
    assert np.allclose(conic.value(xs, ys), [conic.value(0.0, 2.0), conic.value(1.0, -1.0)])


def test_enum_covers_every_cell_of_table_1():
    assert set(HAND_MADE) == set(ConicType)
    assert len(ConicType) == 9


@pytest.mark.parametrize("kind", list(HAND_MADE), ids=lambda k: k.name)
def test_hand_made_conic_classified(kind):
    assert classify(Conic(*HAND_MADE[kind])) is kind


@pytest.mark.parametrize("kind", list(HAND_MADE), ids=lambda k: k.name)
def test_classification_invariant_under_similarity_and_scaling(kind):
    # Every quantity Table 1 tests is of even degree in the coefficients, so a negative factor keeps
    # the class as well (σD, D0, g² − ac, f² − bc all keep their sign).
    base = Conic(*HAND_MADE[kind])
    rng = np.random.default_rng(7)
    for _ in range(50):
        angle = rng.uniform(-math.pi, math.pi)
        shift = rng.uniform(-10.0, 10.0, 2)
        zoom = math.exp(rng.uniform(math.log(1e-3), math.log(1e3)))
        factor = rng.choice([-1.0, 1.0]) * math.exp(rng.uniform(math.log(1e-6), math.log(1e6)))
        moved = transformed(base, angle, shift, zoom, factor)
        assert classify(moved) is kind, (angle, shift, zoom, factor, moved)


def test_real_and_imaginary_ellipse_distinguished_by_sigma_d():
    for r2 in (1e-6, 1.0, 1e6):
        assert classify(Conic(1.0, 0.0, 4.0, 0.0, 0.0, -r2)) is ConicType.REAL_ELLIPSE
        assert classify(Conic(-1.0, 0.0, -4.0, 0.0, 0.0, r2)) is ConicType.REAL_ELLIPSE
        assert classify(Conic(1.0, 0.0, 4.0, 0.0, 0.0, r2)) is ConicType.IMAGINARY_ELLIPSE


def test_tolerance_is_relative():
    # A small but genuine conic keeps its class (the test is scale-aware) ...
    assert classify(Conic(1e-8, 0.0, 1e-8, 0.0, 0.0, -1e-8)) is ConicType.REAL_ELLIPSE
    assert classify(Conic(1.0, 0.0, -1.0, 0.0, 0.0, 1e-13)) is ConicType.HYPERBOLA
    # ... while a determinant that is only rounding of a moved line pair counts as zero.
    moved = transformed(Conic(*HAND_MADE[ConicType.INTERSECTING_LINES]), 0.3, (1e3, -2e3), 1.0, 1.0)
    print("D of the moved line pair:", moved.D)
    assert moved.D != 0.0
    assert classify(moved, tol=0.0) is not ConicType.INTERSECTING_LINES
    assert classify(moved) is ConicType.INTERSECTING_LINES


def test_zero_equation_rejected():
    with pytest.raises(ValueError):
        classify(Conic(0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
