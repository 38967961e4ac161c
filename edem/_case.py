"""Case files (TOML): load, check and hold one physical case as frozen dataclasses.

A case is the same for every engine: the core and each reference adapter read a :class:`Case`. All values are
SI; angles are degrees in the file and radians here. Every number lies in a stated range (:data:`SIZE`,
:data:`COORDINATE`, :data:`POSITIVE`, :data:`ANGLE`) within which every derived quantity is a normal float64,
and every problem is reported as a :class:`CaseError` that names the file, the field and what is wrong.
"""

from __future__ import annotations

import functools
import math
import os
import stat
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._errors import CaseError
from ._shapes import SHAPE_CODES, Shape

DAMPING_MASSES = ("contact", "translational", "stick-slip")
WALL_POINTS = ("deepest", "mid-overlap")
IMPACTS = ("all", "none")
"""What a run records of its impacts: every one (summary.json's ``impacts``), or none."""
OVERLAP_TOLERANCE = 1e-3
"""Initial overlap (or wall penetration) allowed, as a fraction of the smaller body's smaller half-size; two
walls closer than this fraction of the smallest half-size are one wall (refused,
:mod:`edem._start_checks`)."""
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
_FINITE = "beyond, masses, inertias, contact times or squared lengths leave float64's range (edem/_case.py)"
SIZE = Range(1.0 / LENGTH_LIMIT, LENGTH_LIMIT, " m", _FINITE)
COORDINATE = Range(-LENGTH_LIMIT, LENGTH_LIMIT, " m", _FINITE)
POSITIVE = Range(1e-100, 1e100, "", _FINITE)
"""The range of densities, stiffnesses (k_n and k_t = tangential_stiffness_ratio·k_n), durations, dt and
output_interval (SI units). With these and half-sizes in :data:`SIZE`, a body's mass lies within
[3e-124, 4e124] kg, its inertia within [1e-148, 3e148] kg·m², a contact's ω² = Z·k·(1/m + R²/I) within
[2e-225, 2e225] s⁻² and a squared length or distance within [1e-24, 2e25] m²: normal float64 numbers far from
1e±308, so no mass, inertia, T_c, dt or squared distance overflows or underflows to 0 (a density of 1e-322
made a mass 0, a half-size of 1e300 made it inf, a stiffness of 1e308 made T_c 0); the default dt, at most
duration/1000, stays positive (``tests/core/test_input_edges.py`` computes them at the corners). Yet no DEM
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
    ``end``, both of whose faces act and whose ends are rounded (:func:`edem._geometry.wall_geometry`)."""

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
        from ._primitives import direction

        return direction(self.end[0] - self.point[0], self.end[1] - self.point[1])

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Each of the (m, 2) ``points``' distance to a segment, or signed distance to an infinite wall
        (negative behind it) (:func:`edem._primitives.wall_distance`)."""
        from ._primitives import wall_distances

        points = np.asarray(points, dtype=float).reshape(-1, 2)
        return wall_distances(points[:, 0], points[:, 1], *self.point, *self.normal, *self.axis)


@dataclass(frozen=True)
class Sink:
    """A body whose centre enters ``region`` (xmin, ymin, xmax, ymax) leaves the run, or with
    ``reinsert_region`` is put back there at rest where it overlaps nothing (:mod:`edem._sinks`)."""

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

    @functools.cached_property
    def resolved(self):
        """The case's time-stepping parameters (dt, ζ, stiffnesses, T_c, the stability limit), computed once:
        an :class:`edem._timestep.Resolved`."""
        from ._timestep import resolve

        return resolve(self)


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
    from ._primitives import direction, unit

    if segment:
        start, end = w.vector("start", within=COORDINATE), w.vector("end", within=COORDINATE)
        if not math.hypot(end[0] - start[0], end[1] - start[1]) > 1e-12 * max(1.0, *map(abs, start + end)):
            w.fail("end", f"the segment has zero length (start {list(start)} = end {list(end)})")
        ux, uy, _ = direction(end[0] - start[0], end[1] - start[1])
        return Wall(point=start, normal=(-uy, ux), friction=friction, end=end)  # its left normal
    nx, ny = w.vector("normal")
    if nx == ny == 0.0:
        w.fail("normal", "has zero length")
    exponent = math.frexp(max(abs(nx), abs(ny)))[1]  # scaled by a power of 2 (exact) so that |n| is finite
    return Wall(point=w.vector("point", within=COORDINATE),
                normal=unit(math.ldexp(nx, -exponent), math.ldexp(ny, -exponent)), friction=friction)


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
        from ._case_csv import csv_bodies  # (it reads each row through this module's _body)

        bodies.extend(csv_bodies(path, top.string("bodies_csv")))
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
    from ._start_checks import check_start

    check_start(case)
    return case


def bounding_circle_pairs(bodies) -> np.ndarray:
    """Pairs (i < j, sorted) of bodies whose bounding circles overlap or touch
    (:func:`edem._neighbors.circle_pairs`)."""
    from ._neighbors import circle_pairs

    pos = np.array([b.position for b in bodies], dtype=float).reshape(-1, 2)
    return circle_pairs(pos, np.array([b.shape.bounding_radius for b in bodies], dtype=float))
