"""Case files (TOML): load, check and hold one physical case as frozen dataclasses.

A case is the same for every engine: the core and each reference adapter read a :class:`Case`. All values are
SI; angles are degrees in the file and radians here. Every number lies in a stated range (:data:`SIZE`,
:data:`COORDINATE`, :data:`POSITIVE`, :data:`ANGLE`) within which every derived quantity is a normal float64,
and every problem is reported as a :class:`CaseError` that names the file, the field and what is wrong.
"""

from __future__ import annotations

import csv
import math
import operator
import os
import stat
import tomllib
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import CaseError
from .shapes import CIRCLE, RECTANGLE, SHAPE_CODES, SHAPE_NAMES, Shape

DAMPING_MASSES = ("contact", "translational", "stick-slip")
WALL_POINTS = ("deepest", "mid-overlap")
IMPACTS = ("all", "none")
"""What a run records of its contact episodes: every one (summary.json's ``impacts``), or none."""
OVERLAP_TOLERANCE = 1e-3
"""Initial overlap (or wall penetration) allowed, as a fraction of the smaller body's smaller half-size; two
walls closer than this fraction of the smallest half-size are one wall (refused)."""
CASE_FILE_LIMIT = 64 * 2**20
"""Largest case file read (bytes); many bodies go into a ``bodies_csv``, which has no limit."""


@dataclass(frozen=True)
class Range:
    """The closed range [low, high] a field's value must lie in, with what it means beyond."""

    low: float
    high: float
    unit: str
    why: str

    def holds(self, value):
        """Whether ``value`` (a float, or a numpy array elementwise) lies in the range; NaN does not."""
        return (self.low <= value) & (value <= self.high)


LENGTH_LIMIT = 1e12
"""Largest half-size and largest |coordinate| (position, wall point, segment end, sink region) in metres;
1/LENGTH_LIMIT is the smallest half-size."""
_FINITE = "beyond, masses, inertias, contact times or squared lengths leave float64's range (edem.case)"
SIZE = Range(1.0 / LENGTH_LIMIT, LENGTH_LIMIT, " m", _FINITE)
COORDINATE = Range(-LENGTH_LIMIT, LENGTH_LIMIT, " m", _FINITE)
POSITIVE = Range(1e-100, 1e100, "", _FINITE)
"""The range of densities, stiffnesses (k_n and k_t = tangential_stiffness_ratio·k_n), durations, dt and
output_interval (SI units). With these and half-sizes in :data:`SIZE`, a body's mass lies within
[3e-124, 4e124] kg, its inertia within [1e-148, 3e148] kg·m², a contact's ω² = Z·k·(1/m + R²/I) within
[2e-225, 2e225] s⁻² and a squared length or distance within [1e-24, 2e25] m²: normal float64 numbers far from
1e±308, so no mass, inertia, T_c, dt or squared distance overflows or underflows to 0 (a density of 1e-322
made a mass 0, a half-size of 1e300 made it inf, a stiffness of 1e308 made T_c 0); the default dt, at most
duration/1000, stays positive (``tests/test_input_edges.py`` computes them at the corners). Yet no DEM
case comes near the bounds: grains of 1 µm to 10 m in a field of 10 km lie 6 decades inside them."""
ANGLE = Range(-1e6, 1e6, "°", "beyond it the angle's rounding exceeds 1e-10° (at 1e16° it is 2°: no angle is "
              "left)")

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


def _float(value) -> float | None:
    """A TOML number as a float (an integer beyond float64's range as ±inf); None for anything else."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def _shown(value) -> str:
    """``value`` as an error message shows it: an integer too large for a float by its size, not its
    hundreds of digits; a long text by its start and length; a list item by item."""
    if isinstance(value, list):
        return "[" + ", ".join(map(_shown, value)) + "]"
    if isinstance(value, int) and not isinstance(value, bool) and math.isinf(_float(value)):
        return f"an integer too large for a float ({value.bit_length()} bits)"
    if isinstance(value, str) and len(value) > 40:
        return f"{value[:30]!r}… ({len(value)} characters)"
    return repr(value)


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

    def number(self, key, default=None, *, within: Range | None = None, nonnegative=False, required=None):
        """The field as a finite float, not negative if ``nonnegative``, in ``within`` if given (a range of
        positive values: "must be positive" for a value <= 0)."""
        if key not in self.table:
            if default is None and required is not False:
                self.fail(key, "missing field")
            return default
        value = _float(self.table[key])
        if value is None:
            raw = self.table[key]
            self.fail(key, f"must be a number, got {type(raw).__name__} {_shown(raw)}")
        if not math.isfinite(value):
            self.fail(key, f"must be finite, got {_shown(self.table[key])}")
        if nonnegative and value < 0:
            self.fail(key, f"must not be negative, got {value}")
        if within is not None and not within.holds(value):
            if within.low > 0 and value <= 0:
                self.fail(key, f"must be positive, got {value}")
            self.fail(key, _outside(within, value))
        return value

    def vector(self, key, default=None, *, within: Range | None = None):
        """The field as two finite floats, each in ``within`` if given."""
        if key not in self.table:
            if default is None:
                self.fail(key, "missing field")
            return default
        return tuple(self.numbers(key, 2, "a list of two numbers", within))

    def numbers(self, key, count: int, what: str, within: Range | None) -> list[float]:
        """The field, a list of ``count`` finite floats each in ``within`` if given; ``what`` names the form
        in the error."""
        value = self.table[key]
        out = [_float(v) for v in value] if isinstance(value, list) and len(value) == count else [None]
        if any(v is None or not math.isfinite(v) for v in out):
            self.fail(key, f"must be {what}, all finite, got {_shown(value)}")
        bad = [v for v in out if within is not None and not within.holds(v)]
        if bad:
            self.fail(key, _outside(within, bad[0]))
        return out

    def string(self, key, default=None, choices=None):
        if key not in self.table:
            if default is None:
                self.fail(key, "missing field")
            return default
        value = self.table[key]
        if not isinstance(value, str):
            self.fail(key, f"must be a string, got {_shown(value)}")
        if choices is not None and value not in choices:
            self.fail(key, f"must be one of {', '.join(map(repr, choices))}, got {_shown(value)}")
        return value


def _outside(within: Range, value: float) -> str:
    return f"{value:g}{within.unit} is outside [{within.low:g}, {within.high:g}]{within.unit}: {within.why}"


def _wall(w: _Reader) -> Wall:
    """An infinite wall (point, normal) or a segment (start, end)."""
    friction = w.number("friction", nonnegative=True, required=False)
    line, segment = [k for k in ("point", "normal") if k in w.table], [k for k in ("start", "end")
                                                                        if k in w.table]
    if line and segment:
        w.fail(line[0], f"an infinite wall (point, normal) or a segment (start, end), not both: "
               f"{line[0]} and {segment[0]} given")
    if segment:
        start, end = w.vector("start", within=COORDINATE), w.vector("end", within=COORDINATE)
        length = math.hypot(end[0] - start[0], end[1] - start[1])
        if not length > 1e-12 * max(1.0, *map(abs, start + end)):
            w.fail("end", f"the segment has zero length (start {list(start)} = end {list(end)})")
        return Wall(point=start, normal=(-(end[1] - start[1]) / length, (end[0] - start[0]) / length),
                    friction=friction, end=end)
    nx, ny = w.vector("normal")
    if nx == ny == 0.0:
        w.fail("normal", "has zero length")
    exponent = math.frexp(max(abs(nx), abs(ny)))[1]  # scaled by a power of 2 (exact) so that |n| is finite
    nx, ny = math.ldexp(nx, -exponent), math.ldexp(ny, -exponent)
    length = math.hypot(nx, ny)
    return Wall(point=w.vector("point", within=COORDINATE), normal=(nx / length, ny / length),
                friction=friction)


def _region(s: _Reader, key: str, required: bool = True):
    """A region [xmin, ymin, xmax, ymax] with min < max, its coordinates in :data:`COORDINATE`."""
    if key not in s.table:
        if required:
            s.fail(key, "missing field")
        return None
    x0, y0, x1, y1 = s.numbers(key, 4, "[xmin, ymin, xmax, ymax], four numbers", COORDINATE)
    if not (x0 < x1 and y0 < y1):
        s.fail(key, f"needs xmin < xmax and ymin < ymax, got {s.table[key]!r}")
    return (x0, y0, x1, y1)


def _sink(s: _Reader) -> Sink:
    return Sink(region=_region(s, "region"), reinsert_region=_region(s, "reinsert_region", required=False))


def _body(reader: _Reader) -> Body:
    kind = reader.string("shape", choices=tuple(SHAPE_CODES))
    a = reader.number("a", within=SIZE)
    if kind == "circle":
        if "b" in reader.table:
            reader.fail("b", "a circle has only a radius 'a': remove 'b' (in a bodies CSV: leave it empty)")
        b = a
    else:
        b = reader.number("b", within=SIZE)
    return Body(
        shape=Shape(kind, a, b),
        density=reader.number("density", within=POSITIVE),
        position=reader.vector("position", within=COORDINATE),
        angle=math.radians(reader.number("angle", 0.0, within=ANGLE)),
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
            raise CaseError(path, f"line {line}: {col}", f"not a number: {_shown(text)}") from None
    for src, y, dst in (("x", "y", "position"), ("vx", "vy", "velocity")):
        if src in table or y in table:
            table[dst] = [table.pop(src, math.nan), table.pop(y, math.nan)]
    return _body(_Reader(path, table, f"line {line}: ", _BODY))


def _csv_header(path: Path, header: list[str]) -> None:
    """A missing, unknown or repeated column (or no header at all) is a :class:`CaseError`."""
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


def _stripped_numbers(cells) -> tuple[list[float], int]:
    """A row's number cells that Python's ``float`` did not all take: stripped, NaN where blank or not a
    number; with the count of blank ones."""
    stripped = [t.strip() for t in cells]
    numbers = []
    for text in stripped:
        try:
            numbers.append(float(text) if text else math.nan)
        except ValueError:
            numbers.append(math.nan)
    return numbers, stripped.count("")


def _csv_read(path: Path) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A bodies CSV read row by row, each number kept as 8 bytes whatever its cell's length (no text is
    kept, so memory is bounded by the number of rows): the header, the data rows' line numbers, shape codes
    (-1 for an unknown shape), numbers ((n, 9), the columns of ``CSV_COLUMNS[1:]``, NaN where blank or not
    a number) and count of blank cells. A UTF-8 byte-order mark is allowed and blank lines are skipped; a
    bad header, a header and no rows, or a row with another number of fields is a :class:`CaseError`."""
    lines, codes, blanks, numbers = array("q"), array("b"), array("b"), array("d")
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            header = [h.strip() for h in next(reader, [])]
            _csv_header(path, header)
            shape = header.index("shape")
            take = operator.itemgetter(*(header.index(c) for c in CSV_COLUMNS[1:]))
            for row in reader:
                if not row:
                    continue
                if len(row) != len(header):
                    raise CaseError(path, f"line {reader.line_num}",
                                    f"{len(row)} fields, the header has {len(header)}")
                lines.append(reader.line_num)
                codes.append(SHAPE_CODES.get(row[shape].strip(), -1))
                cells = take(row)
                try:  # the fast path: every cell a number or empty
                    numbers.extend([float(t) if t else math.nan for t in cells])
                    blanks.append(cells.count(""))
                except ValueError:
                    row_numbers, row_blanks = _stripped_numbers(cells)
                    numbers.extend(row_numbers)
                    blanks.append(row_blanks)
    except UnicodeDecodeError as exc:
        raise CaseError(path, "file", f"not UTF-8 text (byte {exc.start}): {exc.reason}") from None
    except (OSError, csv.Error) as exc:
        where = f"line {reader.line_num}: " if isinstance(exc, csv.Error) else ""
        why = getattr(exc, "strerror", None) or exc
        raise CaseError(path, "file", f"cannot be read: {where}{why}") from None
    if not lines:
        raise CaseError(path, "rows", "no rows: the file has a header and no bodies")
    return (header, np.frombuffer(lines, dtype=np.int64), np.frombuffer(codes, dtype=np.int8),
            np.frombuffer(numbers).reshape(-1, len(CSV_COLUMNS) - 1), np.frombuffer(blanks, dtype=np.int8))


def _csv_raise_first(path: Path, header: list[str], lines: np.ndarray) -> None:
    """Read the rows at ``lines`` again, as text, through :func:`_csv_row`, whose error names the first
    one's line and field."""
    wanted = set(lines.tolist())
    with open(path, newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(fh)
        next(reader)
        for row in reader:
            if row and reader.line_num in wanted:
                _csv_row(path, reader.line_num, dict(zip(header, row, strict=True)))


def _csv_bodies(case_path: Path, name) -> list[Body]:
    """The bodies of a CSV, checked column by column with numpy exactly as :func:`_body` checks a table; the
    first bad row (in file order) is then read again by :func:`_csv_row`, whose error names its line and
    field."""
    path = (case_path.parent / name) if case_path is not None else Path(name)
    problem = _not_a_file(path)
    if problem is not None:
        raise CaseError(case_path, "bodies_csv", f"{str(path)!r}: {problem}")
    header, lines, code, values, blanks = _csv_read(path)
    a, b, density, x, y, angle, vx, vy, spin = values.T
    empty = np.isnan(values)
    circle = code == CIRCLE
    bad = (code < 0) | (empty.sum(axis=1) != blanks) | np.isinf(values).any(axis=1)  # not a number, ±inf, NaN
    bad |= ~SIZE.holds(a) | np.where(circle, ~empty[:, 1], ~SIZE.holds(b)) | ~POSITIVE.holds(density)
    bad |= ~COORDINATE.holds(x) | ~COORDINATE.holds(y) | (~empty[:, 5] & ~ANGLE.holds(angle))
    bad |= empty[:, 6] != empty[:, 7]
    if bad.any():
        _csv_raise_first(path, header, lines[bad])
    b = np.where(circle, a, b)
    angle, vx, vy, spin = (np.nan_to_num(v, nan=0.0) for v in (angle, vx, vy, spin))
    return [
        Body(Shape(SHAPE_NAMES[kind], ak, bk), dk, (xk, yk), math.radians(tk), (uk, wk), sk)
        for kind, ak, bk, dk, xk, yk, tk, uk, wk, sk in zip(
            code.tolist(), *(v.tolist() for v in (a, b, density, x, y, angle, vx, vy, spin)), strict=True)
    ]


_KINDS = {stat.S_IFIFO: "a FIFO", stat.S_IFCHR: "a character device", stat.S_IFBLK: "a block device",
          stat.S_IFSOCK: "a socket"}


def _not_a_file(path: Path) -> str | None:
    """Why ``path`` cannot be read as a file, before anything is read from it: None for a regular file (or a
    link to one); a FIFO would block the read forever and /dev/zero never end."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "not found"
    except OSError as exc:  # a symbolic-link loop, no permission, a name too long, ...
        return f"cannot be read: {exc.strerror or exc}"
    except ValueError:
        return "cannot be read: the name holds a NUL character"
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a folder, not a file"
    return f"is not a regular file ({_KINDS.get(stat.S_IFMT(mode), 'a special file')})"


def load_case(path) -> Case:
    """Read and check a case file; raise :class:`CaseError` naming the file and field on any problem."""
    if not str(path).strip():
        raise CaseError(repr(str(path)), "file", "empty path: no case file named")
    path = Path(path)
    return case_from_dict(_read_toml(path), path)


def _read_toml(path: Path) -> dict:
    """The table of a case file: a regular file of at most :data:`CASE_FILE_LIMIT` bytes, UTF-8 text (a
    leading byte-order mark, as Notepad writes, dropped) in TOML."""
    problem = _not_a_file(path)
    if problem is not None:
        raise CaseError(path, "file", problem)
    try:
        with open(path, "rb") as fh:
            if os.fstat(fh.fileno()).st_size > CASE_FILE_LIMIT:
                raise CaseError(path, "file", f"larger than {CASE_FILE_LIMIT >> 20} MB, too large for a case "
                                "file (many bodies go into a bodies_csv)")
            data = fh.read()
    except OSError as exc:  # no permission, ...
        raise CaseError(path, "file", f"cannot be read: {exc.strerror or exc}") from None
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise CaseError(path, "file", "UTF-16 text: save it as UTF-8")
    try:
        return tomllib.loads(data.decode("utf-8").removeprefix("\ufeff"))
    except UnicodeDecodeError as exc:
        raise CaseError(path, "file", f"not UTF-8 text (byte {exc.start}): {exc.reason}") from None
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(path, "file", f"not valid TOML: {exc}") from None
    except ValueError as exc:  # an integer beyond Python's 4300 digits
        why = str(exc).split(";")[0]  # not its advice to raise the limit
        raise CaseError(path, "file", f"not valid TOML: an integer too long: {why}") from None
    except RecursionError:
        raise CaseError(path, "file", "not valid TOML: arrays or tables nested too deeply") from None


def case_from_dict(data: dict, path=None) -> Case:
    top = _Reader(path, data, "", _TOP)
    name = top.string("name", Path(path).stem if path is not None else "case")
    if "contact" not in data:
        top.fail("contact", "missing table [contact]")
    contact = _Reader(path, data["contact"], "contact.", _CONTACT)
    law = ContactLaw(
        stiffness=contact.number("stiffness", within=POSITIVE),
        restitution=contact.number("restitution"),
        friction=contact.number("friction", 0.0, nonnegative=True),
        tangential_stiffness_ratio=contact.number("tangential_stiffness_ratio", 1.0, within=POSITIVE),
        damping_mass=contact.string("damping_mass", "contact", DAMPING_MASSES),
        wall_point=contact.string("wall_point", "deepest", WALL_POINTS),
    )
    if not 0.0 < law.restitution <= 1.0:
        contact.fail("restitution", f"must be in (0, 1], got {law.restitution}")
    if not POSITIVE.holds(law.tangential_stiffness):
        contact.fail("tangential_stiffness_ratio",
                     f"makes k_t = ratio × stiffness {law.tangential_stiffness:g} N/m, outside "
                     f"[{POSITIVE.low:g}, {POSITIVE.high:g}] N/m: {POSITIVE.why}")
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
        duration=top.number("duration", within=POSITIVE),
        contact=law,
        bodies=tuple(bodies),
        walls=tuple(walls),
        sinks=tuple(sinks),
        gravity=top.vector("gravity", (0.0, -9.81)),
        dt=top.number("dt", within=POSITIVE, required=False),
        output_interval=top.number("output_interval", within=POSITIVE, required=False),
        impacts=top.string("impacts", "all", IMPACTS),
        path=path,
    )
    _check_pairs(case)
    _check_sinks(case)
    _check_dt(case)
    return case


def _check_sinks(case: Case) -> None:
    """A reinsert region must leave room for the largest body (clear of every wall at some point of a
    50 × 50 grid over it) and must not meet any sink's region (its own, or another's: two sinks reinserting
    into each other's region would pass a body to and fro at every step)."""
    from .sinks import clear_of_walls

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
    reach = np.where(code == RECTANGLE, np.hypot(a, b), np.maximum(a, b))  # the bounding radii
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


def _check_walls(case: Case, tol: float, lo: np.ndarray, hi: np.ndarray) -> None:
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
    """Support function h(u) of each body (centred at the origin) in the directions (ux, uy), vectorised."""
    c, s = np.cos(angle), np.sin(angle)
    px, py = ux * c + uy * s, uy * c - ux * s
    return np.where(code == RECTANGLE, a * np.abs(px) + b * np.abs(py), np.hypot(a * px, b * py))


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


def bounding_circle_pairs(bodies) -> np.ndarray:
    """Pairs (i < j, sorted) of bodies whose bounding circles overlap (:func:`circle_pairs`)."""
    pos = np.array([b.position for b in bodies], dtype=float).reshape(-1, 2)
    return circle_pairs(pos, np.array([b.shape.bounding_radius for b in bodies], dtype=float))


def _check_dt(case: Case) -> None:
    from .timestep import stability_limit

    if case.dt is not None and case.dt > case.duration:
        raise CaseError(case.path, "dt", f"{case.dt:.3g} s is longer than the duration {case.duration:.3g} "
                        f"s: the run would be one step, to t = {case.dt:.3g} s; use a dt of at most the "
                        "duration, or omit it (the default is at most duration/1000)")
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
