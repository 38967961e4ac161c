"""Contact force laws as small pure functions of one contact's kinematics.

Normal: linear spring–dashpot F_n = max(0, k δ + c δ̇) (attraction clipped), with c = 2ζ√(k m) and ζ the
damping ratio whose force-clipped restitution is the target e (:func:`edem.restitution.damping_ratio`).
The mass m is the contact's effective normal mass including rotation (``damping_mass = "contact"``):
m_n = 1/(1/m_i + 1/m_j + (r_i×n)²/I_i + (r_j×n)²/I_j), so the contact point rebounds with exactly e; or the
translational reduced mass (``"translational"``), which at an off-centre contact over-damps the contact
(a/b = 2, tilt 30°: e = 0.8 → 0.746, docs/theory.md).

Tangential: Cundall–Strack spring, F_t = −k_t ξ with ξ the stored tangential displacement, kept in the
tangent plane as the contact turns, and capped at μ F_n (Coulomb); on slip ξ is reset to the cap.
"""

from __future__ import annotations

import math

import numpy as np


def cross(r, f) -> float:
    """z-component of the 2D cross product r × f."""
    return float(r[0] * f[1] - r[1] * f[0])


def effective_normal_mass(inv_mass_sum: float, arm_terms: float) -> float:
    """m_n = 1/(Σ 1/m + Σ (r×n)²/I): ``arm_terms`` is the second sum (zero for the translational mass)."""
    return 1.0 / (inv_mass_sum + arm_terms)


def dashpot(zeta: float, k: float, mass: float) -> float:
    """c = 2ζ√(k m) (N·s/m per metre)."""
    return 2.0 * zeta * math.sqrt(k * mass)


def normal_force(k: float, c: float, depth: float, approach_rate: float) -> float:
    """F_n = max(0, k δ + c δ̇): a spring–dashpot that never pulls."""
    return max(0.0, k * depth + c * approach_rate)


def tangential_force(
    xi: np.ndarray, normal: np.ndarray, slip_velocity: np.ndarray, dt: float, kt: float, mu: float, fn: float
) -> tuple[np.ndarray, np.ndarray]:
    """Advance the Cundall–Strack spring one step and return (force on body j, new ξ).

    ξ is first turned into the current tangent plane (its length kept), then grows by the tangential
    slip velocity × dt; the force −k_t ξ is capped at μ F_n and ξ reset to match the cap when it slides.
    """
    length = math.hypot(xi[0], xi[1])
    xi = xi - np.dot(xi, normal) * normal
    turned = math.hypot(xi[0], xi[1])
    if turned > 0.0:
        xi = xi * (length / turned)
    xi = xi + slip_velocity * dt
    force = -kt * xi
    size = math.hypot(force[0], force[1])
    cap = mu * fn
    if size > cap:
        force = force * (cap / size) if size > 0.0 else force
        xi = -force / kt
    return force, xi
