"""Case files (TOML): load, check and hold one physical case as frozen dataclasses.

A case is the same for every engine: the core and each reference adapter read a :class:`Case`. All values are
SI; angles are degrees in the file and radians here. Every problem is reported as a :class:`CaseError` that
names the file, the field and what is wrong.
"""

from __future__ import annotations

import csv
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import CaseError
from .shapes import RECTANGLE, SHAPE_CODES, Shape

DAMPING_MASSES = ("contact", "translational", "stick-slip")
WALL_POINTS = ("deepest", "mid-overlap")
IMPACTS = ("all", "none")
"""What a run records of its contact episodes: every one (summary.json's ``impacts``), or none."""
OVERLAP_TOLERANCE = 1e-3
"""Initial overlap (or wall penetration) allowed, as a fraction of the smaller body's smaller half-size."""

_TOP = {
    "name",
    "description",
    "duration",
    "gravity",
    "dt",
    "output_interval",
    "impacts",
    "contact",
    "walls",
    "sinks",
    "bodies",
    "bodies_csv",
}
_CONTACT = {"stiffness", "restitution", "friction", "tangential_stiffness_ratio", "damping_mass",
            "wall_point"}
_WALL = {"point", "normal", "start", "end", "friction"}
_SINK = {"region", "reinsert_region"}
_BODY = {"shape", "a", "b", "density", "position", "angle", "velocity", "spin"}
CSV_COLUMNS = ("shape", "a", "b", "density", "x", "y", "angle", "vx", "vy", "spin")


@dataclass(frozen=True)
class ContactLaw:
    stiffness: float
    restitution: float
    friction: float = 0.0
    tangential_stiffness_ratio: float = 1.0
    damping_mass: str = "contact"
    wall_point: str = "deepest"  # where a wall contact's force acts and its slip is taken: WALL_POINTS

    @property
    def tangential_stiffness(self) -> float:
        return self.stiffness * self.tangential_stiffness_ratio


@dataclass(frozen=True)
class Wall:
    """An infinite straight wall (``point``, ``normal``), or with ``end`` a segment from ``point`` to
    ``end``, both of whose faces act and whose ends are rounded (:func:`edem.geometry.wall_geometry`)."""

    point: tuple[float, float]  # a point of the wall's line; a segment's start
    normal: tuple[float, float]  # unit, into the region where the bodies are; a segment's left normal
    friction: float | None = None
    end: tuple[float, float] | None = None

    @property
    def is_segment(self) -> bool:
        return self.end is not None

    @property
    def axis(self) -> tuple[float, float, float]:
        """A segment's unit direction and length; (0, 0, 0) for an infinite wall (the kernels' form)."""
        if not self.is_segment:
            return (0.0, 0.0, 0.0)
        dx, dy = self.end[0] - self.point[0], self.end[1] - self.point[1]
        length = math.hypot(dx, dy)
        return (dx / length, dy / length, length)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Each of the (m, 2) ``points``' distance to a segment, or signed distance to an infinite wall
        (negative behind it)."""
        rel = np.asarray(points, dtype=float) - np.asarray(self.point)
        if not self.is_segment:
            return rel @ np.asarray(self.normal)
        ux, uy, length = self.axis
        t = np.clip(rel[:, 0] * ux + rel[:, 1] * uy, 0.0, length)
        return np.hypot(rel[:, 0] - t * ux, rel[:, 1] - t * uy)


@dataclass(frozen=True)
class Sink:
    """A body whose centre enters ``region`` (xmin, ymin, xmax, ymax) leaves the run, or with
    ``reinsert_region`` is put back there at rest where it overlaps nothing (:mod:`edem.sinks`)."""

    region: tuple[float, float, float, float]
    reinsert_region: tuple[float, float, float, float] | None = None


@dataclass(frozen=True, slots=True)
class Body:
    shape: Shape
    density: float
    position: tuple[float, float]
    angle: float  # radians
    velocity: tuple[float, float] = (0.0, 0.0)
    spin: float = 0.0

    @property
    def mass(self) -> float:
        return self.shape.mass(self.density)

    @property
    def inertia(self) -> float:
        return self.shape.inertia(self.density)


@dataclass(frozen=True)
class Case:
    name: str
    description: str
    duration: float
    contact: ContactLaw
    bodies: tuple[Body, ...]
    walls: tuple[Wall, ...] = ()
    sinks: tuple[Sink, ...] = ()
    gravity: tuple[float, float] = (0.0, -9.81)
    dt: float | None = None
    output_interval: float | None = None
    impacts: str = "all"
    path: Path | None = field(default=None, compare=False)

    def wall_friction(self, k: int) -> float:
        f = self.walls[k].friction
        return self.contact.friction if f is None else f

    @property
    def sample_interval(self) -> float:
        """Trajectory sampling interval: the file's ``output_interval``, else duration/1000."""
        return self.output_interval if self.output_interval is not None else self.duration / 1000.0


class _Reader:
    """Typed access to one TOML table, naming the field on every error."""

    def __init__(self, path, table: dict, prefix: str, allowed: set[str]):
        self.path, self.table, self.prefix = path, table, prefix
        if not isinstance(table, dict):
            raise CaseError(path, prefix.rstrip("."), "must be a table")
        for key in table:
            if key not in allowed:
                raise CaseError(path, prefix + key, f"unknown field (allowed: {', '.join(sorted(allowed))})")

    def fail(self, key: str, problem: str):
        raise CaseError(self.path, self.prefix + key, problem)

    def number(self, key, default=None, *, positive=False, nonnegative=False, required=None):
        if key not in self.table:
            if default is None and required is not False:
                self.fail(key, "missing field")
            return default
        value = self.table[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, f"must be a number, got {type(value).__name__} {value!r}")
        value = float(value)
        if not math.isfinite(value):
            self.fail(key, f"must be finite, got {value}")
        if positive and value <= 0:
            self.fail(key, f"must be positive, got {value}")
        if nonnegative and value < 0:
            self.fail(key, f"must not be negative, got {value}")
        return value

    def vector(self, key, default=None):
        if key not in self.table:
            if default is None:
                self.fail(key, "missing field")
            return default
        value = self.table[key]
        if not isinstance(value, list) or len(value) != 2:
            self.fail(key, f"must be a list of two numbers, got {value!r}")
        out = []
        for v in value:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                self.fail(key, f"must be a list of two finite numbers, got {value!r}")
            out.append(float(v))
        return (out[0], out[1])

    def string(self, key, default=None, choices=None):
        if key not in self.table:
            if default is None:
                self.fail(key, "missing field")
            return default
        value = self.table[key]
        if not isinstance(value, str):
            self.fail(key, f"must be a string, got {value!r}")
        if choices is not None and value not in choices:
            self.fail(key, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
        return value


def _wall(w: _Reader) -> Wall:
    """An infinite wall (point, normal) or a segment (start, end)."""
    friction = w.number("friction", nonnegative=True, required=False)
    line, segment = [k for k in ("point", "normal") if k in w.table], [k for k in ("start", "end")
                                                                        if k in w.table]
    if line and segment:
        w.fail(line[0], f"an infinite wall (point, normal) or a segment (start, end), not both: "
               f"{line[0]} and {segment[0]} given")
    if segment:
        start, end = w.vector("start"), w.vector("end")
        length = math.hypot(end[0] - start[0], end[1] - start[1])
        if not length > 1e-12 * max(1.0, *map(abs, start + end)):
            w.fail("end", f"the segment has zero length (start {list(start)} = end {list(end)})")
        return Wall(point=start, normal=(-(end[1] - start[1]) / length, (end[0] - start[0]) / length),
                    friction=friction, end=end)
    nx, ny = w.vector("normal")
    length = math.hypot(nx, ny)
    if length < 1e-12:
        w.fail("normal", "has zero length")
    return Wall(point=w.vector("point"), normal=(nx / length, ny / length), friction=friction)


def _region(s: _Reader, key: str, required: bool = True):
    """A region [xmin, ymin, xmax, ymax] with min < max."""
    if key not in s.table:
        if required:
            s.fail(key, "missing field")
        return None
    value = s.table[key]
    if (not isinstance(value, list) or len(value) != 4
            or any(isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)
                   for v in value)):
        s.fail(key, f"must be [xmin, ymin, xmax, ymax], four finite numbers, got {value!r}")
    x0, y0, x1, y1 = map(float, value)
    if not (x0 < x1 and y0 < y1):
        s.fail(key, f"needs xmin < xmax and ymin < ymax, got {value!r}")
    return (x0, y0, x1, y1)


def _sink(s: _Reader) -> Sink:
    return Sink(region=_region(s, "region"), reinsert_region=_region(s, "reinsert_region", required=False))


def _body(reader: _Reader) -> Body:
    kind = reader.string("shape", choices=tuple(SHAPE_CODES))
    a = reader.number("a", positive=True)
    if kind == "circle":
        if "b" in reader.table:
            reader.fail("b", "a circle has only a radius 'a'; remove 'b'")
        b = a
    else:
        b = reader.number("b", positive=True)
    return Body(
        shape=Shape(kind, a, b),
        density=reader.number("density", positive=True),
        position=reader.vector("position"),
        angle=math.radians(reader.number("angle", 0.0)),
        velocity=reader.vector("velocity", (0.0, 0.0)),
        spin=reader.number("spin", 0.0),
    )


def _csv_row(path: Path, line: int, row: dict) -> Body:
    """One CSV row (column: text) as a body, checked like a ``[[bodies]]`` table."""
    table: dict = {"shape": row["shape"].strip()}
    for col in CSV_COLUMNS[1:]:
        text = row[col].strip()
        if text == "":
            continue
        try:
            table[col] = float(text)
        except ValueError:
            raise CaseError(path, f"line {line}: {col}", f"not a number: {text!r}") from None
    if table["shape"] == "circle":
        table.pop("b", None)
    for src, y, dst in (("x", "y", "position"), ("vx", "vy", "velocity")):
        if src in table or y in table:
            table[dst] = [table.pop(src, math.nan), table.pop(y, math.nan)]
    return _body(_Reader(path, table, f"line {line}: ", _BODY))


def _csv_rows(path: Path) -> tuple[list[int], list[list[str]]]:
    """The data rows of a bodies CSV (a UTF-8 BOM allowed, blank lines skipped) with their line numbers, in
    the order of :data:`CSV_COLUMNS`; a header-only file, a missing, unknown or repeated column, or a row
    with another number of fields than the header is a :class:`CaseError`."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            header = [h.strip() for h in next(reader, [])]
            lines, rows = [], []
            for row in reader:
                if row:
                    lines.append(reader.line_num)
                    rows.append(row)
    except UnicodeDecodeError as exc:
        raise CaseError(path, "file", f"not UTF-8 text (byte {exc.start}): {exc.reason}") from None
    except (OSError, csv.Error) as exc:
        raise CaseError(path, "file", f"cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
    if not header:
        raise CaseError(path, "header", f"empty file: no header (need {','.join(CSV_COLUMNS)}) and no rows")
    unknown = [h for h in header if h not in CSV_COLUMNS]
    if unknown:
        raise CaseError(path, "header", f"unknown column {unknown[0]!r} (known: {','.join(CSV_COLUMNS)})")
    if len(set(header)) < len(header):
        raise CaseError(path, "header", f"a column appears more than once: {','.join(header)}")
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise CaseError(path, "header", f"missing columns {missing} (need {','.join(CSV_COLUMNS)})")
    if not rows:
        raise CaseError(path, "rows", "no rows: the file has a header and no bodies")
    for line, row in zip(lines, rows, strict=True):
        if len(row) != len(header):
            raise CaseError(path, f"line {line}", f"{len(row)} fields, the header has {len(header)}")
    order = [header.index(c) for c in CSV_COLUMNS]
    if order != list(range(len(CSV_COLUMNS))):
        rows = [[row[k] for k in order] for row in rows]
    return lines, rows


def _floats(texts: np.ndarray, empty: np.ndarray) -> np.ndarray:
    """A column of stripped texts as floats, NaN where empty (numpy's parser, else Python's ``float``)."""
    try:
        return np.where(empty, "nan", texts).astype(float)
    except ValueError:
        return np.array([float(t) if t else math.nan for t in texts.tolist()])


def _csv_bodies(case_path: Path, name) -> list[Body]:
    """The bodies of a CSV, checked column by column with numpy; the first bad row (in file order) is then
    read again by :func:`_csv_row`, whose error names its line and field."""
    path = (case_path.parent / name) if case_path is not None else Path(name)
    if not path.is_file():
        raise CaseError(case_path, "bodies_csv", f"file not found: {path}")
    lines, rows = _csv_rows(path)
    columns = [np.char.strip(np.array([row[m] for row in rows], dtype=str)) for m in range(len(CSV_COLUMNS))]
    del rows  # the text again, as numpy arrays: a row for an error message is rebuilt from them
    shape, numbers = columns[0], columns[1:]
    empty = [col == "" for col in numbers]
    try:
        values = [_floats(col, e) for col, e in zip(numbers, empty, strict=True)]
    except ValueError:  # a cell that is not a number: the first bad row says which
        for k, line in enumerate(lines):
            _csv_row(path, line, {c: str(col[k]) for c, col in zip(CSV_COLUMNS, columns, strict=True)})
        raise
    a, b, density, x, y, angle, vx, vy, spin = values
    b = np.where(shape == "circle", a, b)
    bad = ~np.isin(shape, list(SHAPE_CODES))
    for v, e in zip(values, empty, strict=True):
        bad |= ~np.isfinite(v) & ~e  # "nan", "inf" typed in a cell
    bad |= ~(a > 0) | ~(b > 0) | ~(density > 0) | empty[3] | empty[4] | (empty[6] != empty[7])
    for k in np.flatnonzero(bad):  # the first raises
        _csv_row(path, lines[k], {c: str(col[k]) for c, col in zip(CSV_COLUMNS, columns, strict=True)})
    angle, vx, vy, spin = (np.nan_to_num(v, nan=0.0) for v in (angle, vx, vy, spin))
    return [
        Body(Shape(kind, ak, bk), dk, (xk, yk), math.radians(tk), (uk, wk), sk)
        for kind, ak, bk, dk, xk, yk, tk, uk, wk, sk in zip(
            shape.tolist(), *(v.tolist() for v in (a, b, density, x, y, angle, vx, vy, spin)), strict=True)
    ]


def load_case(path) -> Case:
    """Read and check a case file; raise :class:`CaseError` naming the file and field on any problem."""
    if not str(path).strip():
        raise CaseError(repr(str(path)), "file", "empty path: no case file named")
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise CaseError(path, "file", "not found") from None
    except IsADirectoryError:
        raise CaseError(path, "file", "is a folder, not a case file") from None
    except OSError as exc:  # a symbolic-link loop, no permission, ...
        raise CaseError(path, "file", f"cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise CaseError(path, "file", f"not UTF-8 text (byte {exc.start}): {exc.reason}") from None
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(path, "file", f"not valid TOML: {exc}") from None
    return case_from_dict(data, path)


def case_from_dict(data: dict, path=None) -> Case:
    top = _Reader(path, data, "", _TOP)
    name = top.string("name", Path(path).stem if path is not None else "case")
    if "contact" not in data:
        top.fail("contact", "missing table [contact]")
    contact = _Reader(path, data["contact"], "contact.", _CONTACT)
    law = ContactLaw(
        stiffness=contact.number("stiffness", positive=True),
        restitution=contact.number("restitution"),
        friction=contact.number("friction", 0.0, nonnegative=True),
        tangential_stiffness_ratio=contact.number("tangential_stiffness_ratio", 1.0, positive=True),
        damping_mass=contact.string("damping_mass", "contact", DAMPING_MASSES),
        wall_point=contact.string("wall_point", "deepest", WALL_POINTS),
    )
    if not 0.0 < law.restitution <= 1.0:
        contact.fail("restitution", f"must be in (0, 1], got {law.restitution}")
    walls = []
    raw_walls = data.get("walls", [])
    if not isinstance(raw_walls, list):
        top.fail("walls", "must be an array of tables [[walls]]")
    for k, raw in enumerate(raw_walls):
        walls.append(_wall(_Reader(path, raw, f"walls[{k}].", _WALL)))
    raw_sinks = data.get("sinks", [])
    if not isinstance(raw_sinks, list):
        top.fail("sinks", "must be an array of tables [[sinks]]")
    sinks = [_sink(_Reader(path, raw, f"sinks[{k}].", _SINK)) for k, raw in enumerate(raw_sinks)]
    bodies = []
    raw_bodies = data.get("bodies", [])
    if not isinstance(raw_bodies, list):
        top.fail("bodies", "must be an array of tables [[bodies]]")
    for k, raw in enumerate(raw_bodies):
        bodies.append(_body(_Reader(path, raw, f"bodies[{k}].", _BODY)))
    if "bodies_csv" in data:
        bodies.extend(_csv_bodies(path, top.string("bodies_csv")))
    if not bodies:
        top.fail("bodies", "the case has no bodies")
    case = Case(
        name=name,
        description=top.string("description", ""),
        duration=top.number("duration", positive=True),
        contact=law,
        bodies=tuple(bodies),
        walls=tuple(walls),
        sinks=tuple(sinks),
        gravity=top.vector("gravity", (0.0, -9.81)),
        dt=top.number("dt", positive=True, required=False),
        output_interval=top.number("output_interval", positive=True, required=False),
        impacts=top.string("impacts", "all", IMPACTS),
        path=path,
    )
    _check_pairs(case)
    _check_sinks(case)
    _check_dt(case)
    return case


def _check_sinks(case: Case) -> None:
    """A reinsert region must leave room for the largest body (clear of every wall at some point of a
    50 × 50 grid over it) and must not meet its own sink's region."""
    from .sinks import clear_of_walls

    largest = max(b.shape.bounding_radius for b in case.bodies)
    for k, sink in enumerate(case.sinks):
        if sink.reinsert_region is None:
            continue
        x0, y0, x1, y1 = sink.reinsert_region
        sx0, sy0, sx1, sy1 = sink.region
        if x0 <= sx1 and sx0 <= x1 and y0 <= sy1 and sy0 <= y1:
            raise CaseError(case.path, f"sinks[{k}].reinsert_region",
                            f"{list(sink.reinsert_region)} meets the sink's region {list(sink.region)}: a "
                            "reinserted body would leave again")
        grid = np.stack(np.meshgrid(np.linspace(x0, x1, 50), np.linspace(y0, y1, 50)), -1).reshape(-1, 2)
        if not clear_of_walls(case, grid, largest).any():
            raise CaseError(case.path, f"sinks[{k}].reinsert_region",
                            f"{list(sink.reinsert_region)} has no place for the largest body (bounding "
                            f"radius {largest:.3g} m) clear of the walls: enlarge it or move it")


def _check_pairs(case: Case) -> None:
    from .geometry import pair_geometry, wall_geometry  # the contact module needs shapes only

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
    for k, w in _wall_suspects(case.walls, pos, angle, code, a, b, OVERLAP_TOLERANCE * half):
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
    pairs = circle_pairs(pos, np.where(code == RECTANGLE, np.hypot(a, b), np.maximum(a, b)))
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


def _support(ux, uy, angle, code, a, b):
    """Support function h(u) of each body (centred at the origin) in the directions (ux, uy), vectorised."""
    c, s = np.cos(angle), np.sin(angle)
    px, py = ux * c + uy * s, uy * c - ux * s
    return np.where(code == RECTANGLE, a * np.abs(px) + b * np.abs(py), np.hypot(a * px, b * py))


_SLACK = 1e-9
"""Relative slack of the vectorised pre-checks, so that rounding never hides a case the exact check flags."""


def _wall_suspects(walls, pos, angle, code, a, b, tol):
    """(body, wall) pairs, body by body, whose support-function depth h(−n) − (c − p)·n exceeds ``tol``
    (less a slack), or, on a segment, whose bounding circle reaches it: the exact check looks at these
    only."""
    hits = []
    reach = np.where(code == RECTANGLE, np.hypot(a, b), np.maximum(a, b))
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


def circle_pairs(pos: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(m, 2) pairs (i < j, sorted) whose circles (centres ``pos``, radii ``radius``) overlap or touch.

    A cell grid, numpy-vectorised: centres binned in square cells of side 2·max(radius) (enlarged so that
    neither axis has more than 2³⁰ cells), each cell's bodies paired with those of the same cell and of four
    neighbours (a half-stencil), sorted by a hash of the cell; O(N log N) for bodies of similar sizes."""
    n = len(radius)
    if n < 2:
        return np.empty((0, 2), dtype=np.int64)
    lo, span = pos.min(axis=0), np.ptp(pos, axis=0)
    cell = max(2.0 * float(radius.max()), float(span.max()) / 2**30, 1e-300)
    cx, cy = (np.minimum((pos - lo) / cell, 2**30).astype(np.int64).T)
    stride = int(cy.max()) + 3  # rows 0 and max + 2 stay empty: a neighbour never wraps to another column
    key = cx * stride + cy + 1
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    cells, first, count = np.unique(sorted_key, return_index=True, return_counts=True)
    rank = np.arange(n) - np.repeat(first, count)  # each sorted body's place within its cell
    out = []
    for offset in (0, 1, stride - 1, stride, stride + 1):
        if offset == 0:  # the same cell: the bodies after this one
            base, many = np.arange(n) + 1, np.repeat(count, count) - rank - 1
        else:
            where = np.searchsorted(cells, sorted_key + offset)
            found = cells[np.minimum(where, len(cells) - 1)] == sorted_key + offset
            base = np.where(found, first[np.minimum(where, len(cells) - 1)], 0)
            many = np.where(found, count[np.minimum(where, len(cells) - 1)], 0)
        total = int(many.sum())
        if total == 0:
            continue
        src = np.repeat(np.arange(n), many)
        partner = np.arange(total) - np.repeat(np.cumsum(many) - many, many) + np.repeat(base, many)
        i, j = order[src], order[partner]
        reach = radius[i] + radius[j]
        near = (pos[j, 0] - pos[i, 0]) ** 2 + (pos[j, 1] - pos[i, 1]) ** 2 <= reach * reach * (1 + 1e-12)
        out.append(np.column_stack([np.minimum(i[near], j[near]), np.maximum(i[near], j[near])]))
    if not out:
        return np.empty((0, 2), dtype=np.int64)
    pairs = np.concatenate(out)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def bounding_circle_pairs(bodies) -> np.ndarray:
    """Pairs (i < j, sorted) of bodies whose bounding circles overlap (:func:`circle_pairs`)."""
    pos = np.array([b.position for b in bodies], dtype=float).reshape(-1, 2)
    return circle_pairs(pos, np.array([b.shape.bounding_radius for b in bodies], dtype=float))


def _check_dt(case: Case) -> None:
    from .timestep import stability_limit

    if case.dt is not None:
        limit = stability_limit(case)
        if case.dt >= limit:
            raise CaseError(
                case.path,
                "dt",
                f"{case.dt:.3g} s is above the stability limit {limit:.3g} s "
                "(edem.timestep.stability_limit: one contact's, or a packing's summed stiffness); use a "
                "smaller dt or omit it for T_c/50",
            )
