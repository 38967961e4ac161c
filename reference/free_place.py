"""A free place for a body a sink puts back: the reference engines' one implementation of
:meth:`edem._sinks.Sinks._reinsert`'s rule (a random point of the reinsert region where the body's bounding
circle overlaps no other body's bounding circle and no wall).

Plain Python on purpose (no numpy, no edem): the pymunk adapter imports it as
``edem_reference.free_place`` and the YADE worker, which runs in Debian's python3 without edem, from its own
folder. Walls are given as :func:`wall_tuples` makes them from a case.
"""

from __future__ import annotations

import math


def wall_tuples(case) -> list[list[float]]:
    """The case's walls as plain lists: ``[px, py, nx, ny]`` for an infinite wall (the bodies on the side
    of ``n``), ``[x0, y0, x1, y1, 0]`` for a segment (both faces)."""
    out = []
    for wall in case.walls:
        if wall.is_segment:
            out.append([*wall.point, *wall.end, 0.0])
        else:
            out.append([*wall.point, *wall.normal])
    return out


def sink_tables(case) -> list[dict]:
    """The case's sinks as plain tables, ``{"region": [...], "reinsert_region": [...] or None}``."""
    return [{"region": list(s.region),
             "reinsert_region": None if s.reinsert_region is None else list(s.reinsert_region)}
            for s in case.sinks]


def wall_clearance(x: float, y: float, wall) -> float:
    """Distance from (x, y) to a segment, or the signed distance to an infinite wall (negative behind it)."""
    if len(wall) == 5:
        x0, y0, x1, y1, _ = wall
        ux, uy = x1 - x0, y1 - y0
        t = min(1.0, max(0.0, ((x - x0) * ux + (y - y0) * uy) / (ux * ux + uy * uy)))
        return math.hypot(x - x0 - t * ux, y - y0 - t * uy)
    px, py, nx, ny = wall
    return (x - px) * nx + (y - py) * ny


def free_place(rng, region, radius: float, walls, others, tries: int):
    """A point of ``region`` (xmin, ymin, xmax, ymax) drawn from ``rng`` (``random.Random``) where a circle
    of ``radius`` is at least ``radius`` from every wall and its gap to every circle (x, y, r) of ``others``
    exceeds ``radius``; None after ``tries`` draws."""
    x0, y0, x1, y1 = region
    for _ in range(tries):
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        if all(wall_clearance(x, y, w) >= radius for w in walls) and all(
                math.hypot(x - ox, y - oy) - r > radius for ox, oy, r in others):
            return x, y
    return None
