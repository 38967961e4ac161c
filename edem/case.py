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

from .errors import CaseError
from .shapes import SHAPE_CODES, Shape

DAMPING_MASSES = ("contact", "translational")
OVERLAP_TOLERANCE = 1e-3
"""Initial overlap (or wall penetration) allowed, as a fraction of the smaller body's smaller half-size."""

_TOP = {
    "name",
    "description",
    "duration",
    "gravity",
    "dt",
    "output_interval",
    "contact",
    "walls",
    "bodies",
    "bodies_csv",
}
_CONTACT = {"stiffness", "restitution", "friction", "tangential_stiffness_ratio", "damping_mass"}
_WALL = {"point", "normal", "friction"}
_BODY = {"shape", "a", "b", "density", "position", "angle", "velocity", "spin"}
CSV_COLUMNS = ("shape", "a", "b", "density", "x", "y", "angle", "vx", "vy", "spin")


@dataclass(frozen=True)
class ContactLaw:
    stiffness: float
    restitution: float
    friction: float = 0.0
    tangential_stiffness_ratio: float = 1.0
    damping_mass: str = "contact"

    @property
    def tangential_stiffness(self) -> float:
        return self.stiffness * self.tangential_stiffness_ratio


@dataclass(frozen=True)
class Wall:
    point: tuple[float, float]
    normal: tuple[float, float]  # unit, pointing into the region where the bodies are
    friction: float | None = None


@dataclass(frozen=True)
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
    gravity: tuple[float, float] = (0.0, -9.81)
    dt: float | None = None
    output_interval: float | None = None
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


def _csv_bodies(case_path: Path, name) -> list[Body]:
    path = (case_path.parent / name) if case_path is not None else Path(name)
    if not path.is_file():
        raise CaseError(case_path, "bodies_csv", f"file not found: {path}")
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
        header = set(rows[0]) if rows else set()
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise CaseError(path, "header", f"missing columns {missing} (need {','.join(CSV_COLUMNS)})")
    bodies = []
    for k, row in enumerate(rows, start=2):
        table: dict = {"shape": row["shape"].strip()}
        for col in ("a", "b", "density", "x", "y", "angle", "vx", "vy", "spin"):
            text = (row[col] or "").strip()
            if text == "":
                continue
            try:
                table[col] = float(text)
            except ValueError:
                raise CaseError(path, f"line {k}: {col}", f"not a number: {text!r}") from None
        if table["shape"] == "circle":
            table.pop("b", None)
        for src, dst in (("x", "position"), ("vx", "velocity")):
            y = "y" if src == "x" else "vy"
            if src in table or y in table:
                table[dst] = [table.pop(src, math.nan), table.pop(y, math.nan)]
        bodies.append(_body(_Reader(path, table, f"line {k}: ", _BODY)))
    if not bodies:
        raise CaseError(path, "rows", "no bodies in the file")
    return bodies


def load_case(path) -> Case:
    """Read and check a case file; raise :class:`CaseError` naming the file and field on any problem."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise CaseError(path, "file", "not found") from None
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
    )
    if not 0.0 < law.restitution <= 1.0:
        contact.fail("restitution", f"must be in (0, 1], got {law.restitution}")
    walls = []
    raw_walls = data.get("walls", [])
    if not isinstance(raw_walls, list):
        top.fail("walls", "must be an array of tables [[walls]]")
    for k, raw in enumerate(raw_walls):
        w = _Reader(path, raw, f"walls[{k}].", _WALL)
        nx, ny = w.vector("normal")
        length = math.hypot(nx, ny)
        if length < 1e-12:
            w.fail("normal", "has zero length")
        walls.append(
            Wall(
                point=w.vector("point"),
                normal=(nx / length, ny / length),
                friction=w.number("friction", nonnegative=True, required=False),
            )
        )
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
        gravity=top.vector("gravity", (0.0, -9.81)),
        dt=top.number("dt", positive=True, required=False),
        output_interval=top.number("output_interval", positive=True, required=False),
        path=path,
    )
    _check_pairs(case)
    _check_dt(case)
    return case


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
    for k, body in enumerate(case.bodies):
        tol = OVERLAP_TOLERANCE * min(body.shape.a, body.shape.b)
        for w, wall in enumerate(case.walls):
            hits = wall_geometry(
                body.shape.code,
                body.shape.a,
                body.shape.b,
                body.position,
                body.angle,
                wall.point,
                wall.normal,
            )
            depth = max((g.depth for g in hits), default=0.0)
            if depth > tol:
                raise CaseError(
                    case.path,
                    f"bodies[{k}].position",
                    f"body {k} starts {depth:.3g} m inside wall {w} (tolerance {tol:.3g} m)",
                )
    for i, j in bounding_circle_pairs(case.bodies):
        bi, bj = case.bodies[i], case.bodies[j]
        tol = OVERLAP_TOLERANCE * min(bi.shape.a, bi.shape.b, bj.shape.a, bj.shape.b)
        geo = pair_geometry(
            bi.position, bi.angle, bi.shape.a, bi.shape.b, bj.position, bj.angle, bj.shape.a, bj.shape.b
        )
        if geo is not None and geo.depth > tol:
            raise CaseError(
                case.path,
                f"bodies[{i}] and bodies[{j}]",
                f"overlap by {geo.depth:.3g} m at the start (tolerance {tol:.3g} m)",
            )


def bounding_circle_pairs(bodies) -> list[tuple[int, int]]:
    """Pairs (i < j) whose bounding circles overlap: a sweep along x, O(N log N) for spread-out bodies."""
    xs = [(b.position[0] - b.shape.bounding_radius, k) for k, b in enumerate(bodies)]
    xs.sort()
    pairs = []
    for n, (_, i) in enumerate(xs):
        bi = bodies[i]
        reach = bi.position[0] + bi.shape.bounding_radius
        for x_lo, j in xs[n + 1 :]:
            if x_lo > reach:
                break
            bj = bodies[j]
            if math.dist(bi.position, bj.position) <= bi.shape.bounding_radius + bj.shape.bounding_radius:
                pairs.append((min(i, j), max(i, j)))
    return pairs


def _check_dt(case: Case) -> None:
    from .timestep import stability_limit

    if case.dt is not None:
        limit = stability_limit(case)
        if case.dt >= limit:
            raise CaseError(
                case.path,
                "dt",
                f"{case.dt:.3g} s is above the stability limit {limit:.3g} s "
                "(2/ω_max with the dashpot's reduction); use a smaller dt or omit it for T_c/50",
            )
