"""The force-clipped spring–dashpot: the damping ratio gives back the target restitution."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from edem._restitution import (
    clipped_duration,
    clipped_restitution,
    damping_ratio,
    overlap_damping_ratio,
    overlap_restitution,
)


@pytest.mark.parametrize("e", [0.05, 0.1, 0.135, 0.3, 0.5, 0.8, 0.95, 0.999])
def test_damping_ratio_inverts_clipped_restitution(e):
    zeta = damping_ratio(e)
    print(f"e = {e}: zeta = {zeta:.12f}, e(zeta) = {clipped_restitution(zeta):.15f}")
    assert clipped_restitution(zeta) == pytest.approx(e, rel=1e-12)


def test_notes_figures():
    """docs/theory.md: the unclipped ζ used with clipping gives 0.550 and 0.808; e(ζ=1) = e⁻²."""
    got = [clipped_restitution(overlap_damping_ratio(e)) for e in (0.5, 0.8)]
    print("clipped e with the unclipped zeta:", got)
    assert got == pytest.approx([0.550, 0.808], abs=1e-3)
    assert clipped_restitution(1.0) == pytest.approx(math.exp(-2.0), rel=1e-12)
    assert clipped_restitution(1.0 - 1e-7) == pytest.approx(math.exp(-2.0), rel=1e-5)
    assert clipped_restitution(1.0 + 1e-7) == pytest.approx(math.exp(-2.0), rel=1e-5)
    assert overlap_restitution(overlap_damping_ratio(0.5)) == pytest.approx(0.5, rel=1e-12)


@pytest.mark.parametrize("zeta", [0.1, 0.5, 0.9, 1.5, 3.0])
def test_closed_forms_against_ode(zeta):
    """Integrate m x'' = −(k x + c x') until the force k x + c x' returns to zero."""
    k, m, v0 = 1e6, 0.5, 1.0
    w0 = math.sqrt(k / m)
    c = 2 * zeta * math.sqrt(k * m)

    def rhs(t, y):
        return [y[1], -(k * y[0] + c * y[1]) / m]

    def force_zero(t, y):
        return k * y[0] + c * y[1] if t > 1e-9 / w0 else 1.0

    force_zero.terminal, force_zero.direction = True, -1
    sol = solve_ivp(
        rhs, (0, 50 / w0), [0.0, v0], events=force_zero, rtol=1e-11, atol=1e-14, max_step=0.01 / w0
    )
    t_end, v_end = sol.t_events[0][0], sol.y_events[0][0][1]
    print(
        f"zeta {zeta}: e ode {-v_end / v0:.9f} closed {clipped_restitution(zeta):.9f}; "
        f"t ode {t_end:.9e} closed {clipped_duration(zeta, w0):.9e}"
    )
    assert -v_end / v0 == pytest.approx(clipped_restitution(zeta), rel=1e-6)
    assert t_end == pytest.approx(clipped_duration(zeta, w0), rel=1e-6)


def test_rejects_bad_restitution():
    for e in (0.0, -0.1, 1.2, np.nan):
        with pytest.raises(ValueError):
            damping_ratio(e)
