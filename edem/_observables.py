"""Observables computed from the state alone: energies, momenta (they never reach into the integrator)."""

from __future__ import annotations

import numpy as np


def kinetic_energy(state, bodies=slice(None)) -> float:
    """Translational plus rotational kinetic energy (J per metre of thickness) of all the bodies, or of
    ``bodies`` (an index or indices)."""
    mass, inertia, omega = (np.atleast_1d(v[bodies]) for v in (state.mass, state.inertia, state.omega))
    vel = np.reshape(state.vel[bodies], (-1, 2))
    return float(0.5 * np.sum(mass * np.sum(vel**2, axis=1)) + 0.5 * np.sum(inertia * omega**2))


def potential_energy(state, gravity, bodies=slice(None)) -> float:
    """Gravitational potential energy −Σ m g·x (J per metre), zero at the origin, of all the bodies or of
    ``bodies``."""
    mass, pos = np.atleast_1d(state.mass[bodies]), np.reshape(state.pos[bodies], (-1, 2))
    return float(-np.sum(mass * (pos @ np.asarray(gravity, dtype=float))))


def linear_momentum(state) -> np.ndarray:
    return np.sum(state.mass[:, None] * state.vel, axis=0)


def angular_momentum(state) -> float:
    """About the origin: Σ (x × m v) + I ω."""
    p = state.mass[:, None] * state.vel
    return float(
        np.sum(state.pos[:, 0] * p[:, 1] - state.pos[:, 1] * p[:, 0]) + np.sum(state.inertia * state.omega)
    )
