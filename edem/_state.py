"""The system's state as arrays (jax-md style): one row per body, so per-pair work can run batched."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class State:
    """Positions ``pos`` (n, 2) m, angles ``angle`` (n,) rad, velocities ``vel`` (n, 2) m/s, spins ``omega``
    (n,) rad/s; per-body constants: shape ``code`` (n,) (edem._shapes codes), half-sizes ``a``, ``b`` (n,) m,
    ``mass`` (n,) kg and ``inertia`` (n,) kg·m² per metre of thickness."""

    pos: np.ndarray
    angle: np.ndarray
    vel: np.ndarray
    omega: np.ndarray
    code: np.ndarray
    a: np.ndarray
    b: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray

    @classmethod
    def from_case(cls, case) -> State:
        bodies = case.bodies
        return cls(
            pos=np.array([b.position for b in bodies], dtype=float),
            angle=np.array([b.angle for b in bodies], dtype=float),
            vel=np.array([b.velocity for b in bodies], dtype=float),
            omega=np.array([b.spin for b in bodies], dtype=float),
            code=np.array([b.shape.code for b in bodies], dtype=np.int64),
            a=np.array([b.shape.a for b in bodies], dtype=float),
            b=np.array([b.shape.b for b in bodies], dtype=float),
            mass=np.array([b.mass for b in bodies], dtype=float),
            inertia=np.array([b.inertia for b in bodies], dtype=float),
        )

    @classmethod
    def from_final(cls, case, final: list[dict]) -> State:
        """The case's bodies in the state of a run's ``final`` list (``RunResult.final``)."""
        state = cls.from_case(case)
        state.pos[:] = [[f["x"], f["y"]] for f in final]
        state.angle[:] = [f["angle"] for f in final]
        state.vel[:] = [[f["vx"], f["vy"]] for f in final]
        state.omega[:] = [f["omega"] for f in final]
        return state

    @property
    def n(self) -> int:
        return len(self.mass)

    def table(self) -> np.ndarray:
        """(n, 6): x, y, angle, vx, vy, omega."""
        return np.column_stack([self.pos, self.angle, self.vel, self.omega])

    def velocities(self) -> np.ndarray:
        """(n, 3): vx, vy, omega."""
        return np.column_stack([self.vel, self.omega])
