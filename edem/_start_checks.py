"""The checks of a case's start state, after it is read (:func:`check_start`): no rectangle meets another
body, no two walls coincide, no body starts inside a wall or overlapping another (beyond
:data:`OVERLAP_TOLERANCE`), every reinsert region has room and meets no sink, a given dt is below the
stability limit. Vectorised pre-checks (a support-function depth against each wall, separating axes
between the pairs whose bounding circles meet) pick the few pairs the exact geometry then decides."""

from __future__ import annotations

import numpy as np

from ._case import OVERLAP_TOLERANCE
from ._errors import CaseError
from ._geometry import pair_geometry, wall_geometry
from ._neighbors import circle_pairs
from ._primitives import supports
from ._sinks import clear_of_walls


def check_start(case) -> None:
    """Raise :class:`CaseError` naming the field of the first problem of ``case``'s start (see above)."""
    _check_pairs(case)
    _check_sinks(case)
    _check_dt(case)


def _check_sinks(case) -> None:
    """A reinsert region must leave room for the largest body (clear of every wall at some point of a
    50 × 50 grid over it) and must not meet any sink's region (its own, or another's: two sinks reinserting
    into each other's region would pass a body to and fro at every step)."""
    largest = max(b.shape.bounding_radius for b in case.bodies)
    for k, sink in enumerate(case.sinks):
        if sink.reinsert_region is None:
            continue
        x0, y0, x1, y1 = sink.reinsert_region
        for j, other in enumerate(case.sinks):
            sx0, sy0, sx1, sy1 = other.region
            if x0 <= sx1 and sx0 <= x1 and y0 <= sy1 and sy0 <= y1:
                whose = "the sink's region" if j == k else f"the region of sinks[{j}]"
                raise CaseError(case.path, f"sinks[{k}].reinsert_region",
                                f"{list(sink.reinsert_region)} meets {whose} {list(other.region)}: a "
                                "reinserted body would leave again")
        grid = np.stack(np.meshgrid(np.linspace(x0, x1, 50), np.linspace(y0, y1, 50)), -1).reshape(-1, 2)
        if not clear_of_walls(case, grid, largest).any():
            raise CaseError(case.path, f"sinks[{k}].reinsert_region",
                            f"{list(sink.reinsert_region)} has no place for the largest body (bounding "
                            f"radius {largest:.3g} m) clear of the walls: enlarge it or move it")


def _check_pairs(case) -> None:
    rects = [k for k, b in enumerate(case.bodies) if b.shape.kind == "rectangle"]
    if rects and len(case.bodies) > 1:
        k = rects[0]
        other = next(j for j in range(len(case.bodies)) if j != k)
        raise CaseError(
            case.path,
            f"bodies[{k}] and bodies[{other}]",
            f"a rectangle may only meet walls: contact between body {k} (rectangle) and body {other} "
            f"({case.bodies[other].shape.kind}) is not supported; put the rectangle in a case of its own",
        )
    pos = np.array([b.position for b in case.bodies], dtype=float).reshape(-1, 2)
    angle = np.array([b.angle for b in case.bodies], dtype=float)
    code = np.array([b.shape.code for b in case.bodies])
    a = np.array([b.shape.a for b in case.bodies], dtype=float)
    b = np.array([b.shape.b for b in case.bodies], dtype=float)
    half = np.minimum(a, b)
    reach = np.array([b.shape.bounding_radius for b in case.bodies], dtype=float)
    _check_walls(case, OVERLAP_TOLERANCE * float(half.min()), (pos - reach[:, None]).min(axis=0),
                 (pos + reach[:, None]).max(axis=0))
    for k, w in _wall_suspects(case.walls, pos, angle, code, a, b, reach, OVERLAP_TOLERANCE * half):
        body, wall = case.bodies[k], case.walls[w]
        tol = OVERLAP_TOLERANCE * half[k]
        hits = wall_geometry(body.shape.code, body.shape.a, body.shape.b, body.position, body.angle,
                             wall.point, wall.normal, wall.end)
        depth = max((g.depth for g in hits), default=0.0)
        if depth > tol:
            raise CaseError(
                case.path,
                f"bodies[{k}].position",
                f"body {k} starts {depth:.3g} m inside wall {w} (tolerance {tol:.3g} m)",
            )
    pairs = circle_pairs(pos, reach)
    for i, j in pairs[_not_separated(pairs, pos, angle, code, a, b)].tolist():
        bi, bj = case.bodies[i], case.bodies[j]
        tol = OVERLAP_TOLERANCE * min(half[i], half[j])
        geo = pair_geometry(
            bi.position, bi.angle, bi.shape.a, bi.shape.b, bj.position, bj.angle, bj.shape.a, bj.shape.b
        )
        if geo is not None and geo.depth > tol:
            raise CaseError(
                case.path,
                f"bodies[{i}] and bodies[{j}]",
                f"overlap by {geo.depth:.3g} m at the start (tolerance {tol:.3g} m)",
            )


def _check_walls(case, tol: float, lo: np.ndarray, hi: np.ndarray) -> None:
    """Two walls that coincide within ``tol`` are refused, naming both: each would act on a body touching
    them, doubling the stiffness there, while dt is that of one wall. Two infinite walls coincide where
    their signed distances differ by at most ``tol`` at every corner of the box ``lo``–``hi`` that holds the
    bodies (the same line and side there); a segment coincides with an infinite wall whose line its two ends
    lie on, and with a segment on whose line its ends lie along more than ``tol`` of it (either way round).
    Segments meeting end to end, or crossing, do not coincide."""
    walls = case.walls
    if len(walls) < 2:
        return
    point = np.array([w.point for w in walls])
    end = np.array([w.end if w.is_segment else w.point for w in walls])
    normal = np.array([w.normal for w in walls])
    axis = np.array([w.axis for w in walls])  # unit direction and length; 0 for an infinite wall
    segment = np.array([w.is_segment for w in walls])
    corners = np.array([lo, [lo[0], hi[1]], [hi[0], lo[1]], hi])
    for j in range(1, len(walls)):
        i = np.arange(j)  # the walls before j
        j_on_i = _ends_off(point, end, normal, i, j) <= tol
        i_on_j = _ends_off(point, end, normal, j, i) <= tol
        apart = np.abs(corners @ (normal[i] - normal[j]).T - np.sum(point[i] * normal[i], axis=1)
                       + point[j] @ normal[j]).max(axis=0)  # two infinite walls' largest difference
        same = np.where(segment[i] & segment[j],
                        (j_on_i & (_along(point, end, axis, i, j) > tol))
                        | (i_on_j & (_along(point, end, axis, j, i) > tol)),
                        np.where(segment[j], j_on_i, np.where(segment[i], i_on_j, apart <= tol)))
        if same.any():
            k = int(np.flatnonzero(same)[0])
            how = ("segments along one line" if segment[k] and segment[j] else
                   "a segment on the infinite wall's line" if segment[k] or segment[j] else
                   "the same line and side where the bodies are")
            raise CaseError(case.path, f"walls[{j}]",
                            f"coincides with walls[{k}] ({how}, within {tol:.3g} m, {OVERLAP_TOLERANCE:g} of "
                            "the smallest half-size): both would act on a body touching them, doubling the "
                            "wall's stiffness while dt is that of one wall; remove one")


def _ends_off(point, end, normal, line, other):
    """The larger distance of the two ends of walls ``other`` from the lines of walls ``line`` (indices or
    an index: numpy broadcasts)."""
    return np.maximum(np.abs(np.sum((point[other] - point[line]) * normal[line], axis=-1)),
                      np.abs(np.sum((end[other] - point[line]) * normal[line], axis=-1)))


def _along(point, end, axis, line, other):
    """How far segments ``other``, projected on segments ``line``, run along them (negative: a gap)."""
    t0 = np.sum((point[other] - point[line]) * axis[line, :2], axis=-1)
    t1 = np.sum((end[other] - point[line]) * axis[line, :2], axis=-1)
    return np.minimum(np.maximum(t0, t1), axis[line, 2]) - np.maximum(np.minimum(t0, t1), 0.0)


def _support(ux, uy, angle, code, a, b):
    """Support function h(u) of each body (centred at the origin) in the directions (ux, uy)
    (:func:`edem._primitives.support` over arrays)."""
    return supports(code, a, b, np.cos(angle), np.sin(angle), ux, uy)


_SLACK = 1e-9
"""Relative slack of the vectorised pre-checks, so that rounding never hides a case the exact check flags."""


def _wall_suspects(walls, pos, angle, code, a, b, reach, tol):
    """(body, wall) pairs, body by body, whose support-function depth h(−n) − (c − p)·n exceeds ``tol``
    (less a slack), or, on a segment, whose bounding circle (radius ``reach``) reaches it: the exact check
    looks at these only."""
    hits = []
    for w, wall in enumerate(walls):
        if wall.is_segment:
            near = wall.distance(pos) < reach * (1.0 + _SLACK)
            hits += [(k, w) for k in np.flatnonzero(near).tolist()]
            continue
        nx, ny = wall.normal
        depth = (_support(-nx, -ny, angle, code, a, b)
                 - ((pos[:, 0] - wall.point[0]) * nx + (pos[:, 1] - wall.point[1]) * ny))
        hits += [(k, w) for k in np.flatnonzero(depth > tol - _SLACK * (np.abs(depth) + tol)).tolist()]
    return sorted(hits)


def _not_separated(pairs, pos, angle, code, a, b):
    """Mask of the pairs not shown apart by a separating axis among the centre line and both bodies' axes
    (two circles: their distance): only these can overlap."""
    i, j = pairs[:, 0], pairs[:, 1]
    dx, dy = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1]
    d = np.hypot(dx, dy)
    safe = np.where(d > 0, d, 1.0)
    axes = [(np.where(d > 0, dx / safe, 1.0), np.where(d > 0, dy / safe, 0.0))]
    for k in (i, j):
        c, s = np.cos(angle[k]), np.sin(angle[k])
        axes += [(c, s), (-s, c)]
    apart = np.zeros(len(pairs), dtype=bool)
    for ux, uy in axes:
        gap = (np.abs(dx * ux + dy * uy) - _support(ux, uy, angle[i], code[i], a[i], b[i])
               - _support(ux, uy, angle[j], code[j], a[j], b[j]))
        apart |= gap > _SLACK * d
    return ~apart


def _check_dt(case) -> None:
    if case.dt is not None and case.dt > case.duration:
        raise CaseError(case.path, "dt", f"{case.dt:.3g} s is longer than the duration {case.duration:.3g} "
                        f"s: the run would be one step, to t = {case.dt:.3g} s; use a dt of at most the "
                        "duration, or omit it (the default is at most duration/1000)")
    if case.dt is not None:
        limit = case.resolved.stability_limit
        if case.dt >= limit:
            raise CaseError(
                case.path,
                "dt",
                f"{case.dt:.3g} s is above the stability limit {limit:.3g} s "
                "(edem._timestep.stability_limit: one contact's, or a packing's summed stiffness); use a "
                "smaller dt or omit it for T_c/50",
            )
