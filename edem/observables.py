"""Observables computed from the state alone: energies, momenta (they never reach into the integrator)."""

from __future__ import annotations

import numpy as np


def kinetic_energy(state) -> float:
    """Translational plus rotational kinetic energy (J per metre of thickness)."""
    return float(
        0.5 * np.sum(state.mass * np.sum(state.vel**2, axis=1)) + 0.5 * np.sum(state.inertia * state.omega**2)
    )


def potential_energy(state, gravity) -> float:
    """Gravitational potential energy −Σ m g·x (J per metre), zero at the origin."""
    return float(-np.sum(state.mass * (state.pos @ np.asarray(gravity, dtype=float))))


def linear_momentum(state) -> np.ndarray:
    return np.sum(state.mass[:, None] * state.vel, axis=0)


def angular_momentum(state) -> float:
    """About the origin: Σ (x × m v) + I ω."""
    p = state.mass[:, None] * state.vel
    return float(
        np.sum(state.pos[:, 0] * p[:, 1] - state.pos[:, 1] * p[:, 0]) + np.sum(state.inertia * state.omega)
    )
