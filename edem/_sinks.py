"""Sinks: a body whose centre enters a sink's region leaves the run, or is put back at rest elsewhere.

The compiled time loop stops after a step that took a body's centre into a sink's region
(:data:`edem._kernels.SUNK`); :meth:`Sinks.apply` then records the exit (t, body, mass: ``outflow.csv``) and
either takes the body out of the run (its bounding radius made negative: it is in no neighbour list, keeps no
contact and does not move; the trajectory shows it at rest where it left) or, with the sink's
``reinsert_region``, puts it back at rest (its orientation kept) at a random place of that region where its
bounding circle overlaps no body's and no wall's, so that a silo's head stays constant. A body for which no
free place is found in :data:`SINK_TRIES` draws waits out of the run and is tried again at every later stop.

Energy: an exit takes the body's kinetic energy out of the run and a reinsertion adds potential energy;
their sum (:attr:`Sinks.injected`) is the source the energy watch subtracts (:mod:`edem._guards`).
The draws come from a generator seeded with :data:`SINK_SEED`: a run is reproducible.
"""

from __future__ import annotations

import numpy as np

from ._observables import kinetic_energy, potential_energy
from ._primitives import in_regions

SINK_TRIES = 200
"""Random places tried for a reinserted body at each stop (the adapters' sinks draw as many)."""
SINK_SEED = 20261215
"""The seed of the reinsertion's draws, the core's and the adapters' (pymunk's, YADE's ``random.Random``)."""


def clear_of_walls(case, centres: np.ndarray, radius: float) -> np.ndarray:
    """Mask of the ``centres`` whose circle of ``radius`` is clear of every wall of ``case`` (an infinite
    wall: on its free side; a segment: at least ``radius`` from it)."""
    free = np.ones(len(centres), dtype=bool)
    for wall in case.walls:
        free &= wall.distance(centres) >= radius
    return free


class Sinks:
    """A run's sinks: what left through them (:attr:`rows`) and the bodies waiting for a free place."""

    def __init__(self, case, system):
        self.case, self.system = case, system
        self.rng = np.random.default_rng(SINK_SEED)
        self.rows: list[tuple[float, int, float]] = []
        self.waiting: list[tuple[int, int]] = []  # (body, sink)
        self.injected = 0.0

    def apply(self, t: float) -> None:
        """Take every body whose centre is in a sink's region out of the run (recording its exit), put
        the reinserted ones back where there is room, and retry the waiting ones."""
        system, state = self.system, self.system.state
        active = system.radius >= 0.0
        for k, sink in enumerate(self.case.sinks):
            inside = in_regions(state.pos[:, 0], state.pos[:, 1], *sink.region)  # the sink rule
            for i in np.flatnonzero(active & inside).tolist():
                self.rows.append((t, i, float(state.mass[i])))
                self._take_out(i)
                active[i] = False
                if sink.reinsert_region is not None:
                    self.waiting.append((i, k))
        self.waiting = [(i, k) for i, k in self.waiting if not self._reinsert(i, k)]

    def _energy(self, i: int) -> float:
        state = self.system.state
        return kinetic_energy(state, i) + potential_energy(state, self.case.gravity, i)

    def _rest(self, i: int) -> None:
        """Body i at rest, no force but gravity (if in the run), the neighbour lists rebuilt next step."""
        system, s = self.system, self.system.state
        before = self._energy(i)
        s.vel[i], s.omega[i] = 0.0, 0.0
        weight = s.mass[i] * np.asarray(self.case.gravity) if system.radius[i] >= 0.0 else 0.0
        system.force[i], system.torque[i] = weight, 0.0
        system.history[i, :2], system.history[i, 2] = weight, 0.0
        system.lists.built_at[i] = np.inf
        self.injected += self._energy(i) - before

    def _take_out(self, i: int) -> None:
        self.system.radius[i] = -abs(self.system.radius[i])
        self._rest(i)

    def _reinsert(self, i: int, k: int) -> bool:
        """Put body i at rest at a free place of sink k's reinsert region; False if none was found."""
        system, s = self.system, self.system.state
        x0, y0, x1, y1 = self.case.sinks[k].reinsert_region
        r = abs(system.radius[i])
        tries = self.rng.uniform((x0, y0), (x1, y1), size=(SINK_TRIES, 2))
        tries = tries[clear_of_walls(self.case, tries, r)]
        reach = r + np.abs(system.radius).max()
        near = np.flatnonzero((system.radius >= 0.0) & (s.pos[:, 0] > x0 - reach) & (s.pos[:, 0] < x1 + reach)
                              & (s.pos[:, 1] > y0 - reach) & (s.pos[:, 1] < y1 + reach))
        gap = np.hypot(s.pos[near, 0][None] - tries[:, :1], s.pos[near, 1][None] - tries[:, 1:]) \
            - system.radius[near][None]
        free = np.flatnonzero(np.all(gap > r, axis=1))
        if not len(free):
            return False
        system.radius[i] = r
        before = self._energy(i)
        s.pos[i] = tries[free[0]]
        self.injected += self._energy(i) - before
        self._rest(i)
        return True

    def outflow(self) -> np.ndarray:
        """(m, 3) rows (t, body, mass) of every exit, in time order."""
        return np.array(self.rows, dtype=float).reshape(-1, 3)
