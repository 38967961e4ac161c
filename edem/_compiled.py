"""The core's compiled path: :class:`CompiledSystem` steps a case on the kernels of :mod:`edem._kernels`, and
:func:`run_compiled` runs it through the one driver (:func:`edem._driver.drive`), the same run as the readable
path's (:func:`edem._readable.run_readable`), on neighbour lists (engine ``edem``, :func:`edem.run`).

:class:`CompiledSystem` holds, besides what every path steps (:class:`edem._driver.Stepper`: the state, the
case's arrays, the forces and the contact state), the neighbour lists (:class:`edem._neighbors.VerletLists`).
The kernels run many steps per call and come back to Python only where the driver does something besides
stepping. Impacts are logged inside the kernels, the log drained to Python whenever it fills up
(:class:`edem._contacts.ContactState`).

Threads: :func:`edem._threads.thread_count` (``EDEM_THREADS``, else every core, at most numba's); a system
of at least PARALLEL_BODIES bodies then steps with :func:`edem._kernels.advance_parallel`, fewer with the
one-thread loop (a parallel loop's start costs more than a few bodies' work). Both give the same numbers
bit for bit.
"""

from __future__ import annotations

import numba
import numpy as np

from . import _kernels
from ._contacts import M_BUILDS, M_FOLLOWED, M_NEED_PAIRS, M_NEED_WALLS, M_SEEDED, M_STATUS
from ._driver import Stepper, drive
from ._forces import P_SKIN
from ._geometry import WALL_FEATURES
from ._neighbors import VerletLists
from ._output import RunResult
from ._state import State
from ._threads import thread_count

PARALLEL_BODIES = 256
"""Fewest bodies the parallel loop runs for."""


class CompiledSystem(Stepper):
    """A case's bodies, walls and contact law as the kernels' arrays, advanced in place on ``state``."""

    path, label = "kernels", "kernels"

    def __init__(self, case, state: State, dt: float, skin: float | None = None, threads: int = 1):
        super().__init__(case, state, dt)
        self.lists = VerletLists(self.radius, (self.wall_point, self.wall_normal, self.wall_axis), skin)
        self.par[P_SKIN] = self.lists.skin
        self.threads = threads if state.n >= PARALLEL_BODIES else 1
        self._advance = _kernels.advance_parallel if self.threads > 1 else _kernels.advance
        self.scratch = np.zeros((state.n, 2))
        self._reserve()

    def _reserve(self) -> None:
        """Room in the contact state for as many contacts as the neighbour arrays can yield."""
        self.contact_state.reserve(len(self.lists.pair_j) + WALL_FEATURES * len(self.lists.wall_idx))

    def arrays(self) -> tuple:
        """The kernels' (state, shape, walls, par, force, torque, lists, contacts) (:mod:`edem._kernels`)."""
        li = self.lists
        return (self.state_arrays(), self.shape_arrays(), self.wall_arrays(), self.par, self.force,
                self.torque,
                (li.built_at, li.pair_start, li.pair_j, li.pair_kind, li.pair_memo, li.wall_start,
                 li.wall_idx, li.rev_start, li.rev_pair, li.pair_slot),
                self.contact_state.arrays())

    def contact_forces(self, fresh: int) -> None:
        """The forces at the current positions on the neighbour lists, rebuilt first if some body moved
        too far."""
        meta = self.contact_state.meta
        if self.lists.update(self.state.pos):
            self._reserve()
            meta[M_BUILDS] += 1
        _kernels.contact_forces(*self.arrays(), self.body, self.pred, fresh, meta)

    def advance(self, steps: int, record: bool = False) -> int:
        """Run ``steps`` steps; with ``record`` log every change of impacts. Return the number of
        steps done."""
        contacts, done = self.contact_state, 0
        meta = contacts.meta
        while done < steps:
            if self.threads > 1:
                numba.set_num_threads(self.threads)
            work = (contacts.events, contacts.vel_prev, self.scratch, self.body, self.pred, self.history,
                    contacts.log)
            done += self._advance(steps - done, record, *self.arrays(), work, meta)
            status = meta[M_STATUS]
            if status == _kernels.GROW:
                self.lists.grow(int(meta[M_NEED_PAIRS]), int(meta[M_NEED_WALLS]))
                self._reserve()
            elif status == _kernels.FULL:  # empty the log (grown if short), then log the step that missed
                contacts.log_step(self.state.vel, self.state.omega)
            elif status == _kernels.SUNK:  # a body's centre in a sink: the caller's (edem._sinks)
                break
        return done

    def stopped_in_sink(self) -> bool:
        return self.contact_state.meta[M_STATUS] == _kernels.SUNK

    def contacts(self) -> tuple[int, int]:
        """(body–body contacts, body–wall contacts) of the current step."""
        return self.contact_state.counts()

    @property
    def builds(self) -> int:
        return int(self.contact_state.meta[M_BUILDS])

    @property
    def settled(self) -> tuple[int, int]:
        """(followed, seeded): pairs of ellipses within reach settled so far by following last step's two
        common points, and by the seed's test."""
        meta = self.contact_state.meta
        return int(meta[M_FOLLOWED]), int(meta[M_SEEDED])

    def counters(self) -> dict:
        return {"skin": self.lists.skin, "neighbour_builds": self.builds, "pairs_followed": self.settled[0],
                "seed_tests": self.settled[1]}


def run_compiled(case, dt: float | None = None, threads: int | None = None) -> RunResult:
    """Run ``case`` in the core on the compiled kernels; the same outputs as
    :func:`edem._readable.run_readable` (``threads``: see :func:`thread_count`)."""
    count = thread_count(threads)
    return drive(case, lambda case, state, dt: CompiledSystem(case, state, dt, threads=count), dt)
