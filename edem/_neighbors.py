"""Neighbour search linear in N: a cell list with a Verlet skin, walls included.

Candidates are built from the bounding circles inflated by the skin ``s``: a pair (i < j) is a candidate
when ``|c_i − c_j| <= r_i + r_j + s`` and wall w is a candidate of body i when the centre's signed distance
to the wall line (a segment: its distance to the segment) is at most ``r_i + s``. A body that left the run
(through a sink: radius < 0) is in no list. While no body has moved more than ``s/2`` since the build, every
pair whose bounding circles overlap (and every wall a body can touch) is among the candidates, so the
lists are rebuilt only when some body has moved farther (rotation never matters: a bounding circle is
centred on the centroid).

The build bins the centres in square cells of side ``2 r_max + s`` (enlarged when the bodies are spread so
thinly that the grid would hold more than ``4N + 16`` cells, which keeps memory linear) and scans the 3 × 3
cells around each body. Candidates are stored per body i in compressed rows (``pair_start[i]`` to
``pair_start[i + 1]`` in ``pair_j``, j > i ascending; likewise ``wall_start``/``wall_idx``, walls ascending),
the order in which the readable path (:mod:`edem._readable`) visits them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._primitives import wall_distance

SKIN_FRACTION = 0.25
"""Default skin as a fraction of the median bounding radius."""
_MARGIN = 1.0 + 1e-12
"""Relative slack on the candidate cut-off, so that rounding never drops a pair on the boundary."""


@njit(cache=True)
def moved_too_far(pos, built_at, skin) -> bool:
    """True when some body is more than ``skin/2`` from where it was at the last build."""
    limit = 0.25 * skin * skin
    for i in range(pos.shape[0]):
        dx, dy = pos[i, 0] - built_at[i, 0], pos[i, 1] - built_at[i, 1]
        if dx * dx + dy * dy > limit:
            return True
    return False


@njit(cache=True)
def _cells(pos, radius, cell, n_cells_max):
    """Bin the centres of the bodies in the run (radius ≥ 0; a body that left, radius < 0, in no cell):
    (cell side, nx, order of bodies by cell, start of each cell in that order)."""
    n = pos.shape[0]
    x0 = y0 = np.inf
    x1 = y1 = -np.inf
    for i in range(n):
        if radius[i] >= 0.0:
            x0, y0 = min(x0, pos[i, 0]), min(y0, pos[i, 1])
            x1, y1 = max(x1, pos[i, 0]), max(y1, pos[i, 1])
    if x0 > x1:  # none left in the run
        x0 = y0 = x1 = y1 = 0.0
    width, height = x1 - x0, y1 - y0
    nx, ny = int(width / cell) + 1, int(height / cell) + 1
    if nx * ny > n_cells_max:
        cell *= math.sqrt(nx * ny / n_cells_max)
        nx, ny = int(width / cell) + 1, int(height / cell) + 1
    index = np.empty(n, dtype=np.int64)
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    for i in range(n):
        if radius[i] < 0.0:
            index[i] = -1
            continue
        cx = min(int((pos[i, 0] - x0) / cell), nx - 1)
        cy = min(int((pos[i, 1] - y0) / cell), ny - 1)
        index[i] = cx + nx * cy
        start[index[i] + 1] += 1
    for k in range(nx * ny):
        start[k + 1] += start[k]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        if index[i] < 0:
            continue
        order[fill[index[i]]] = i
        fill[index[i]] += 1
    return nx, ny, index, order, start


@njit(cache=True)
def build_pairs(pos, radius, skin, pair_start, pair_j) -> int:
    """Fill the candidate pairs; return their number, or minus it when ``pair_j`` is too short (nothing
    beyond its length is written, ``pair_start`` is then incomplete)."""
    n = pos.shape[0]
    pair_start[0] = 0
    if n < 2:
        pair_start[1:] = 0
        return 0
    cell = 2.0 * radius.max() + skin
    nx, ny, index, order, start = _cells(pos, radius, cell, 4 * n + 16)
    cap = pair_j.shape[0]
    count = 0
    for i in range(n):
        first = count
        if index[i] < 0:
            pair_start[i + 1] = count
            continue
        cx, cy = index[i] % nx, index[i] // nx
        for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
            for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                k = gx + nx * gy
                for m in range(start[k], start[k + 1]):
                    j = order[m]
                    if j <= i:
                        continue
                    dx, dy = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1]
                    reach = (radius[i] + radius[j] + skin) * _MARGIN
                    if dx * dx + dy * dy <= reach * reach:
                        if count < cap:
                            pair_j[count] = j
                        count += 1
        if count <= cap:  # insertion sort of this body's partners (a handful)
            for p in range(first + 1, count):
                j = pair_j[p]
                q = p - 1
                while q >= first and pair_j[q] > j:
                    pair_j[q + 1] = pair_j[q]
                    q -= 1
                pair_j[q + 1] = j
        pair_start[i + 1] = count
    return count if count <= cap else -count


@njit(cache=True)
def build_reverse(pair_start, pair_j, rev_start, rev_pair) -> None:
    """Each body j's candidate pairs (i, j) with i < j, i ascending: pair indices into
    ``rev_pair[rev_start[j]:rev_start[j + 1]]`` (``pair_start`` complete, ``rev_pair`` as long as
    ``pair_j``)."""
    n = pair_start.shape[0] - 1
    rev_start[:] = 0
    for p in range(pair_start[n]):
        rev_start[pair_j[p] + 1] += 1
    for j in range(n):
        rev_start[j + 1] += rev_start[j]
    fill = rev_start[:n].copy()
    for i in range(n):
        for p in range(pair_start[i], pair_start[i + 1]):
            j = pair_j[p]
            rev_pair[fill[j]] = p
            fill[j] += 1


@njit(cache=True)
def build_walls(pos, radius, skin, wall_point, wall_normal, wall_axis, wall_start, wall_idx) -> int:
    """Fill each body's candidate walls (``wall_normal`` unit; ``wall_axis`` a segment's unit direction
    and length, 0 for an infinite wall: its distance to the segment counts, on either face); return their
    number, or minus it when ``wall_idx`` is too short."""
    cap = wall_idx.shape[0]
    count = 0
    wall_start[0] = 0
    for i in range(pos.shape[0]):
        for w in range(wall_point.shape[0] if radius[i] >= 0.0 else 0):
            dist = wall_distance(pos[i, 0], pos[i, 1], wall_point[w, 0], wall_point[w, 1], wall_normal[w, 0],
                                 wall_normal[w, 1], wall_axis[w, 0], wall_axis[w, 1], wall_axis[w, 2])
            if dist <= (radius[i] + skin) * _MARGIN:
                if count < cap:
                    wall_idx[count] = w
                count += 1
        wall_start[i + 1] = count
    return count if count <= cap else -count


class VerletLists:
    """Candidate pairs and walls of a set of bodies, with their arrays and the positions of the last build
    (:attr:`built_at`: what :meth:`update` measures each body's move from).

    ``radius`` are the bounding radii (< 0: a body that left the run, in no list); ``walls`` a triple
    (points (w, 2), unit normals (w, 2), axes (w, 3): a segment's unit direction and length, 0 for an
    infinite wall).
    """

    def __init__(self, radius: np.ndarray, walls: tuple[np.ndarray, np.ndarray, np.ndarray],
                 skin: float | None = None):
        self.radius = np.ascontiguousarray(radius, dtype=float)  # (the caller's array, if it is one)
        self.wall_point, self.wall_normal = (np.ascontiguousarray(w, dtype=float).reshape(-1, 2)
                                             for w in walls[:2])
        self.wall_axis = np.ascontiguousarray(walls[2], dtype=float).reshape(-1, 3)
        n = len(self.radius)
        self.skin = float(SKIN_FRACTION * np.median(np.abs(self.radius))) if skin is None else float(skin)
        self.built_at = np.full((n, 2), np.inf)
        self.pair_start = np.zeros(n + 1, dtype=np.int64)
        self.wall_start = np.zeros(n + 1, dtype=np.int64)
        self.rev_start = np.zeros(n + 1, dtype=np.int64)
        self.pair_j = np.zeros(4 * n + 16, dtype=np.int64)
        self._pair_memory(len(self.pair_j))
        self.wall_idx = np.zeros(n + 16, dtype=np.int64)

    def build(self, pos: np.ndarray) -> None:
        """Rebuild both lists at ``pos``, growing the arrays as needed."""
        while (got := build_pairs(pos, self.radius, self.skin, self.pair_start, self.pair_j)) < 0:
            self.grow(-got, 0)
        build_reverse(self.pair_start, self.pair_j, self.rev_start, self.rev_pair)
        while (got := build_walls(pos, self.radius, self.skin, self.wall_point, self.wall_normal,
                                  self.wall_axis, self.wall_start, self.wall_idx)) < 0:
            self.grow(0, -got)
        self.built_at[:] = pos
        self.pair_kind[:] = 0

    def _pair_memory(self, size: int) -> None:
        """What each candidate pair leaves for the next step (:func:`edem._kernels._pair_step`): a kind and
        eight numbers, forgotten at each build; its contact's slot in a step (−1: none, :mod:`edem._kernels`)
        and the reverse list's pair indices (:func:`build_reverse`)."""
        self.pair_kind = np.zeros(size, dtype=np.int64)
        self.pair_memo = np.zeros((size, 8))
        self.pair_slot = np.full(size, -1, dtype=np.int64)
        self.rev_pair = np.zeros(size, dtype=np.int64)

    def grow(self, pairs: int, walls: int) -> None:
        """Make room for at least ``pairs`` candidate pairs and ``walls`` candidate walls (and half again)."""
        if pairs > len(self.pair_j):
            self.pair_j = np.zeros(pairs + pairs // 2, dtype=np.int64)
            self._pair_memory(len(self.pair_j))
        if walls > len(self.wall_idx):
            self.wall_idx = np.zeros(walls + walls // 2, dtype=np.int64)

    def update(self, pos: np.ndarray) -> bool:
        """Rebuild if some body moved more than skin/2 since the last build; True if it did."""
        if moved_too_far(pos, self.built_at, self.skin):
            self.build(pos)
            return True
        return False

    def pairs(self) -> np.ndarray:
        """(m, 2) candidate pairs (i < j), sorted."""
        counts = np.diff(self.pair_start)
        i = np.repeat(np.arange(len(counts)), counts)
        return np.column_stack([i, self.pair_j[:self.pair_start[-1]]])

    def walls(self) -> np.ndarray:
        """(m, 2) candidate (body, wall), sorted."""
        counts = np.diff(self.wall_start)
        i = np.repeat(np.arange(len(counts)), counts)
        return np.column_stack([i, self.wall_idx[:self.wall_start[-1]]])


def circle_pairs(pos: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(m, 2) pairs (i < j, sorted) whose circles (centres ``pos``, radii ``radius``) overlap or touch.

    A cell grid per size, numpy-vectorised: the bodies are grouped by the binary exponent of their radius
    (radii within a factor 2 of each other; radii <= 0 below all others) and each group is binned in square
    cells of side 2·(its largest radius), enlarged so that neither axis has more than 2³⁰ cells, sorted by a
    hash of the cell. A group's bodies are paired with those of the same cell and of four neighbours (a
    half-stencil); every body of the smaller groups is paired with those of the group in its own cell and
    the eight around it (its radius is below the group's, so r_i + r_j is at most the cell). O(N log N)
    whatever the mix of sizes: each group costs O(N), and there are at most log₂(largest/smallest radius)
    + 1 of them. (One grid sized by the largest body made one 1 m circle among 40,000 of 1 mm quadratic.)"""
    n = len(radius)
    if n < 2:
        return np.empty((0, 2), dtype=np.int64)
    lo, span = pos.min(axis=0), float(np.ptp(pos, axis=0).max())
    exponent = np.frexp(radius)[1]
    exponent[~(radius > 0)] = exponent.min() - 1
    smaller = np.zeros(n, dtype=bool)  # the bodies of the groups done so far
    out = []
    for e in np.unique(exponent).tolist():
        group = np.flatnonzero(exponent == e)
        cell = max(2.0 * float(radius[group].max()), span / 2**30, 1e-300)
        cx, cy = np.minimum((pos - lo) / cell, 2**30).astype(np.int64).T
        stride = int(cy.max()) + 3  # rows 0 and max + 2 stay empty: a neighbour never wraps to another column
        key = cx * stride + cy + 1
        order = group[np.argsort(key[group], kind="stable")]
        sorted_key = key[order]
        cells, first, count = np.unique(sorted_key, return_index=True, return_counts=True)
        rank = np.arange(len(order)) - np.repeat(first, count)  # each sorted body's place within its cell
        # the same cell: the bodies after this one
        out.append(_meeting(pos, radius, order, order, np.arange(len(order)) + 1,
                            np.repeat(count, count) - rank - 1))
        for offset in (1, stride - 1, stride, stride + 1):
            base, many = _in_cell(cells, first, count, sorted_key + offset)
            out.append(_meeting(pos, radius, order, order, base, many))
        below = np.flatnonzero(smaller)
        for offset in (0, 1, -1, stride - 1, stride, stride + 1, -stride - 1, -stride, -stride + 1):
            base, many = _in_cell(cells, first, count, key[below] + offset)
            out.append(_meeting(pos, radius, order, below, base, many))
        smaller[group] = True
    pairs = np.concatenate(out)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def _in_cell(cells, first, count, keys):
    """For each of ``keys``: where its cell's bodies start among the sorted ones, and how many (0 if the
    cell is empty)."""
    where = np.minimum(np.searchsorted(cells, keys), len(cells) - 1)
    found = cells[where] == keys
    return np.where(found, first[where], 0), np.where(found, count[where], 0)


def _meeting(pos, radius, order, src, base, many) -> np.ndarray:
    """The pairs (i < j within each) of each body ``src[k]`` with ``order[base[k]:base[k] + many[k]]``
    whose circles overlap or touch."""
    total = int(many.sum())
    src = np.repeat(src, many)
    partner = order[np.arange(total) - np.repeat(np.cumsum(many) - many, many) + np.repeat(base, many)]
    reach = radius[src] + radius[partner]
    near = ((pos[partner, 0] - pos[src, 0]) ** 2 + (pos[partner, 1] - pos[src, 1]) ** 2
            <= reach * reach * (1 + 1e-12))
    i, j = src[near], partner[near]
    return np.column_stack([np.minimum(i, j), np.maximum(i, j)])
