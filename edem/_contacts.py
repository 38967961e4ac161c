"""The contact state carried from step to step: each contact's key, tangential spring ξ and depth, and the
impacts (:mod:`edem._output`: a contact from its first touch to its separation) found by comparing one step's
contacts with the last's.

Both of the core's paths keep their contacts in one :class:`ContactState` (the compiled time loop of
:mod:`edem._kernels` and the readable loop of :mod:`edem._readable`). A contact's key is
``i·(6 n_walls + n) + p`` with ``p = 6 w + feature`` for wall w (the feature:
:data:`edem._geometry.WALL_FEATURES`) and ``p = 6 n_walls + j`` for body j > i (:func:`wall_key`,
:func:`pair_key`). A step's list holds its contacts in key order (body i ascending; its walls, then its
partners j ascending), body i's from ``first[side, i]``; the list of the step before is kept on the other
side of the arrays (``meta[M_SIDE]`` names the current one). A contact's ξ carries over from the previous
list when its key is there (:func:`carried`, a merge within body i's part: keys ascend); a contact not
found there is new (its dashpot's first-step weight, :mod:`edem._forces`).

Impacts: a contact's impact code is its key with the feature dropped (a rectangle's corners on one wall
are one impact, :func:`impact_of`). After each step the impacts that started and ended are found by a
merge of the two lists (:func:`impact_changes`) and logged (:func:`log_changes`: a row per start or end
with both bodies' velocities, before the step for a start, after it for an end); the log is paired into
:class:`edem._output.Impacts` at the end (:meth:`ContactState.impacts`).

``meta`` holds the counters the compiled loop and Python share: the contact list's (``M_SIDE`` …
``M_STEP``) and the time loop's (``M_STATUS`` …, :mod:`edem._kernels`).
"""

from __future__ import annotations

import numpy as np

from ._forces import P_K, P_KT, PERSISTENT
from ._geometry import WALL_FEATURES
from ._jit import inline, kernel
from ._output import Impacts

# counters and flags (meta[...]): the contact list's, then the time loop's (edem._kernels)
M_SIDE, M_CONTACTS, M_PREVIOUS, M_REPORTED, M_STARTED, M_ENDED, M_STATUS, M_BUILDS, M_NEED_PAIRS, \
    M_NEED_WALLS, M_FOLLOWED, M_SEEDED, M_LOGGED, M_STEP = range(14)
META_SIZE = 14
# a row of the impact log: the step, the impact (i·(n_walls + n) + (w | n_walls + j)), STARTED or ENDED,
# then body i's and body j's (vx, vy, ω): before the step for a start, after it for an end
L_STEP, L_IMPACT, L_KIND, L_VI, L_VJ = 0, 1, 2, 3, 6
LOG_WIDTH = 9
STARTED, ENDED = 0, 1
LOG_ROWS = 1 << 16
"""Rows of the impact log between two drains (more when one step changes more impacts)."""


@inline
def wall_key(i, w, feature, stride):
    """The key of body i's contact with wall w by ``feature`` (``stride`` = 6 n_walls + n)."""
    return i * stride + WALL_FEATURES * w + feature


@inline
def pair_key(i, j, n_walls, stride):
    """The key of the contact of bodies i < j."""
    return i * stride + WALL_FEATURES * n_walls + j


@inline
def seek(ckey, side, old, end, key):
    """The first position from ``old`` (below ``end``) of the list on ``side`` whose key is not below ``key``
    (keys ascend: a merge)."""
    while old < end and ckey[side, old] < key:
        old += 1
    return old


@inline
def carried(ckey, cspring, side, old, end, key, fresh):
    """(position, ξx, ξy, age) of contact ``key``: its ξ in the previous list (``side``, searched from
    ``old`` below ``end``: body i's part) and PERSISTENT, or no spring and age ``fresh`` if it is not
    there."""
    old = seek(ckey, side, old, end, key)
    if old < end and ckey[side, old] == key:
        return old, cspring[side, old, 0], cspring[side, old, 1], PERSISTENT
    return old, 0.0, 0.0, fresh


@inline
def impact_of(key, n, n_walls):
    """The impact code of a contact key, feature dropped: ``i·(n_walls + n) + (w | n_walls + j)``."""
    stride = WALL_FEATURES * n_walls + n
    i, p = key // stride, key % stride
    return i * (n_walls + n) + (p // WALL_FEATURES if p < WALL_FEATURES * n_walls
                                else p - (WALL_FEATURES - 1) * n_walls)


@kernel
def impact_changes(ckey, n, n_walls, events, meta) -> bool:
    """Impacts started and ended between the previous list (empty until one was reported) and the
    current one, into ``events[0, :started]`` and ``events[1, :ended]``; True if any."""
    new, n_new = meta[M_SIDE], meta[M_CONTACTS]
    old, n_old = 1 - new, (meta[M_PREVIOUS] if meta[M_REPORTED] else 0)
    count = [0, 0]
    for row, side, length in ((0, new, n_new), (1, old, n_old)):  # each list's distinct impacts
        for m in range(length):
            e = impact_of(ckey[side, m], n, n_walls)
            if count[row] == 0 or events[row, count[row] - 1] != e:
                events[row, count[row]] = e
                count[row] += 1
    started = ended = p_new = p_old = 0  # merge, writing behind the read positions
    while p_new < count[0] or p_old < count[1]:
        e_new = events[0, p_new] if p_new < count[0] else -1
        e_old = events[1, p_old] if p_old < count[1] else -1
        if e_old < 0 or (0 <= e_new < e_old):
            events[0, started] = e_new
            started, p_new = started + 1, p_new + 1
        elif e_new < 0 or e_old < e_new:
            events[1, ended] = e_old
            ended, p_old = ended + 1, p_old + 1
        else:
            p_new, p_old = p_new + 1, p_old + 1
    meta[M_STARTED], meta[M_ENDED], meta[M_REPORTED] = started, ended, 1
    return started + ended > 0


@kernel
def log_changes(n, n_walls, events, vel_prev, vel, omega, now, log, meta) -> None:
    """Append the impacts :func:`impact_changes` found after step ``now`` to ``log`` (rows from
    ``meta[M_LOGGED]``; the caller made room for them): a start with both bodies' velocities before the step
    (``vel_prev``), an end with those after it."""
    row, span = meta[M_LOGGED], n_walls + n
    for kind, count in ((STARTED, meta[M_STARTED]), (ENDED, meta[M_ENDED])):
        for m in range(count):
            e = events[kind, m]
            i, p = e // span, e % span
            j = i if p < n_walls else p - n_walls
            log[row, L_STEP], log[row, L_IMPACT], log[row, L_KIND] = now, e, kind
            for col, k in ((L_VI, i), (L_VJ, j)):
                if kind == STARTED:
                    log[row, col], log[row, col + 1], log[row, col + 2] = vel_prev[k, 0], vel_prev[k, 1], \
                        vel_prev[k, 2]
                else:
                    log[row, col], log[row, col + 1], log[row, col + 2] = vel[k, 0], vel[k, 1], omega[k]
            row += 1
    meta[M_LOGGED] = row


@kernel
def elastic_energy(ckey, cspring, cdepth, par, meta) -> float:
    """Energy in the normal and tangential springs of the current contacts (J per metre)."""
    side, total = meta[M_SIDE], 0.0
    for m in range(meta[M_CONTACTS]):
        total += (0.5 * par[P_K] * cdepth[side, m] ** 2
                  + 0.5 * par[P_KT] * (cspring[side, m, 0] ** 2 + cspring[side, m, 1] ** 2))
    return total


class ContactState:
    """The contacts of ``n`` bodies among themselves and with ``n_walls`` walls, carried between steps: the
    lists (``key``, ``spring`` (each contact's ξ), ``depth``: (2, capacity) arrays, a side per step), body i's
    part of each list from ``first[side, i]``, and the impact log. A path writes a step's list into the side
    that ``meta[M_SIDE]`` does not name, then names it (the compiled loop,
    :func:`edem._kernels.contact_forces`; the readable loop, :meth:`commit`). ``slot_key``, ``slots`` and
    ``count`` are the compiled loop's per-body scratch (each body's contacts with their forces, before the
    list is compacted)."""

    def __init__(self, n: int, n_walls: int, capacity: int = 0):
        self.n, self.n_walls = n, n_walls
        self.stride = WALL_FEATURES * n_walls + n
        self.meta = np.zeros(META_SIZE, dtype=np.int64)
        self.first, self.count = np.zeros((2, n + 1), dtype=np.int64), np.zeros(n, dtype=np.int64)
        self.key, self.spring = np.zeros((2, 0), dtype=np.int64), np.zeros((2, 0, 2))
        self.depth = np.zeros((2, 0))
        self.slot_key, self.slots = np.zeros(0, dtype=np.int64), np.zeros((0, 7))
        self.events = np.zeros((2, 0), dtype=np.int64)
        self.vel_prev = np.zeros((n, 3))
        self.log = np.zeros((LOG_ROWS, LOG_WIDTH))
        self.logged: list[np.ndarray] = []
        self.reserve(capacity)

    def reserve(self, capacity: int) -> None:
        """Room for ``capacity`` contacts a list, the lists' contents kept."""
        old = self.key.shape[1]
        if capacity <= old:
            return
        key, spring, depth = np.zeros((2, capacity), dtype=np.int64), np.zeros((2, capacity, 2)), \
            np.zeros((2, capacity))
        key[:, :old], spring[:, :old], depth[:, :old] = self.key, self.spring, self.depth
        self.key, self.spring, self.depth = key, spring, depth
        self.slot_key, self.slots = np.zeros(capacity, dtype=np.int64), np.zeros((capacity, 7))
        self.events = np.zeros((2, capacity), dtype=np.int64)

    def arrays(self) -> tuple:
        """The compiled loop's ``contacts`` tuple: (key, spring, depth, slot_key, slots, first, count)."""
        return self.key, self.spring, self.depth, self.slot_key, self.slots, self.first, self.count

    def previous(self, i: int) -> tuple[int, int, int]:
        """(side, start, end) of body i's part of the previous list."""
        side = int(self.meta[M_SIDE])
        return side, int(self.first[side, i]), int(self.first[side, i + 1])

    def commit(self, keys: list[int], springs: list[tuple[float, float]], depths: list[float],
               first: list[int]) -> None:
        """Make ``keys`` (ascending, with their ξ and depths; body i's from ``first[i]``, ``first[n]`` the
        count) the current list, the current one the previous."""
        self.reserve(len(keys))
        new = 1 - int(self.meta[M_SIDE])
        count = len(keys)
        self.key[new, :count] = keys
        self.spring[new, :count] = np.reshape(springs, (-1, 2))
        self.depth[new, :count] = depths
        self.first[new] = first
        self.meta[M_SIDE], self.meta[M_PREVIOUS], self.meta[M_CONTACTS] = new, self.meta[M_CONTACTS], count

    def record(self, vel: np.ndarray, omega: np.ndarray) -> None:
        """Log the impacts that started and ended in step ``meta[M_STEP]`` (the velocities before it in
        :attr:`vel_prev`, kept by :func:`edem._integrator.kick_drift`; after it ``vel``, ``omega``), the log
        drained and grown as needed."""
        if not impact_changes(self.key, self.n, self.n_walls, self.events, self.meta):
            return
        self.log_step(vel, omega)

    def log_step(self, vel: np.ndarray, omega: np.ndarray) -> None:
        """Log the changes :func:`impact_changes` left in ``events`` (the compiled loop stops with them when
        its log is full)."""
        need = int(self.meta[M_STARTED] + self.meta[M_ENDED])
        if self.meta[M_LOGGED] + need > len(self.log):
            self.drain()
            if need > len(self.log):
                self.log = np.zeros((need, LOG_WIDTH))
        log_changes(self.n, self.n_walls, self.events, self.vel_prev, vel, omega, self.meta[M_STEP], self.log,
                    self.meta)

    def drain(self) -> None:
        """Move the log's rows out of it (into :attr:`logged`), emptying it."""
        count = self.meta[M_LOGGED]
        if count:
            self.logged.append(self.log[:count].copy())
            self.meta[M_LOGGED] = 0

    def impacts(self, dt: float) -> Impacts:
        """The logged impacts as :class:`edem._output.Impacts`: a wall impact as (body, "wall:K"),
        a two-body one as (i, "body:j") and (j, "body:i"), each starting at the step (t = step·dt) whose
        start the log holds with the body's velocities before it, ending at its end's step with those after
        it (in arrays: no Python object per impact until one is read)."""
        self.drain()
        log = np.concatenate(self.logged) if self.logged else np.zeros((0, LOG_WIDTH))
        self.logged = [log]
        n_walls = self.n_walls
        i, p = np.divmod(log[:, L_IMPACT].astype(np.int64), n_walls + self.n)
        pair = p >= n_walls
        body = np.concatenate([i, p[pair] - n_walls])  # each row for body i, a pair's also for body j
        other = np.concatenate([p, n_walls + i[pair]])  # codes: wall K is K, body K is n_walls + K
        step = np.concatenate([log[:, L_STEP], log[pair, L_STEP]]).astype(np.int64)
        kind = np.concatenate([log[:, L_KIND], log[pair, L_KIND]])
        v = np.concatenate([log[:, L_VI:L_VI + 3], log[pair, L_VJ:L_VJ + 3]])
        order = np.lexsort((kind, step, other, body))  # each (body, other): start, end, start, ... in time
        body, other, step, kind, v = body[order], other[order], step[order], kind[order], v[order]
        starts = np.flatnonzero(kind == STARTED)
        after = np.minimum(starts + 1, len(kind) - 1)
        closed = (starts + 1 < len(kind)) & (kind[after] == ENDED) & (body[after] == body[starts]) & \
            (other[after] == other[starts])
        t_end = np.where(closed, step[after] * dt, np.nan)
        post = np.where(closed[:, None], v[after], np.nan)
        names = [f"wall:{k}" for k in range(n_walls)] + [f"body:{k}" for k in range(self.n)]
        return Impacts(body[starts], other[starts], names, step[starts] * dt, t_end, v[starts], post)

    def elastic_energy(self, par: np.ndarray) -> float:
        """Energy in the springs of the current contacts (J per metre)."""
        return elastic_energy(self.key, self.spring, self.depth, par, self.meta)

    def depths(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The current contacts as (body, other body or −1 for a wall, depth) arrays."""
        side, count = self.meta[M_SIDE], self.meta[M_CONTACTS]
        walls = WALL_FEATURES * self.n_walls
        body, p = np.divmod(self.key[side, :count], walls + self.n)
        return body, np.where(p < walls, -1, p - walls), self.depth[side, :count]

    def counts(self) -> tuple[int, int]:
        """(body–body contacts, body–wall contacts) of the current step."""
        side, count = self.meta[M_SIDE], self.meta[M_CONTACTS]
        p = self.key[side, :count] % (WALL_FEATURES * self.n_walls + self.n)
        walls = int(np.count_nonzero(p < WALL_FEATURES * self.n_walls))
        return int(count) - walls, walls
