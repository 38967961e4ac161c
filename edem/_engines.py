"""The engines behind ``--engine``: every entry point of the group ``edem.engines``, by one spec string each.

An entry point names an :class:`Engine`: its run function and what the budget and ``--engine`` need to know
of it. This project registers the core's two (:data:`EDEM`, its compiled kernels; :data:`EDEM_READABLE`,
``edem-readable``, the same time step with its contact search written as a plain loop over every pair, the
path a reader follows) and, from its ``edem_reference`` package (the folder ``reference/``), pymunk, the
YADE engines and the closed forms; another installed
package adds its own the same way (``[project.entry-points."edem.engines"]`` in its pyproject), and
``edem run`` and ``edem validate`` run it. Only the entry point a spec names is loaded.

A spec is ``NAME`` or ``NAME:N`` (a resolution: the polygon's vertex count for pymunk, the clump's sphere
count for YADE). An engine's run function is ``run(case) -> RunResult``, or ``run(case, resolution)`` when
it takes a resolution; it raises ``EngineMissing``, ``EngineRefusal`` or ``EngineFailure`` (from
:mod:`edem._errors`) instead of crashing.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib import import_module
from importlib.metadata import EntryPoint, entry_points

from ._errors import EdemError, UsageError

GROUP = "edem.engines"
RENAMED = {"edem-reference": "edem-readable"}
"""Engines this project registered under another name before (old name → new name): a spec naming the old
one is refused with a message naming the new one, exit status 2."""
STEP_OVERHEAD = 11.0
"""The core's fixed cost of a step, in body-steps (the budget's unit, 0.18 µs: 1e10 of them are about half an
hour of the core's ellipses): measured 1.97–2.09 µs per step of one body at rest on a floor (``run_compiled``,
one thread, 2000 and 40000 steps), 1.84 µs for one body alone (3e6 steps)."""


@dataclass(frozen=True)
class Engine:
    """What an ``edem.engines`` entry point names."""

    run: Callable | str
    """``run(case)``, or ``run(case, resolution)`` when the engine takes a resolution; or its name,
    ``"module:function"``, looked up when the engine runs (so its module loads only then, and a test's
    monkeypatch of the function takes effect)."""
    default_resolution: int | None = None
    """The resolution a spec without ``:N`` gets; None when the engine takes none."""
    min_resolution: int = 1
    min_reason: str = ""
    """Why a resolution below :attr:`min_resolution` does not model an ellipse."""
    max_resolution: int | None = None
    max_reason: str = ""
    ellipse_elements: bool = False
    """The budget counts each ellipse as ``resolution`` bodies (polygon vertices)."""
    elements: Callable | str | None = None
    """``elements(shape, resolution) -> int`` (or its name, as :attr:`run`): how many elements the engine
    steps for one body of ``shape`` (:class:`edem._shapes.Shape`), each counted by the budget as a body: a
    YADE clump's spheres, a level set's surface nodes. None: one per body (or :attr:`ellipse_elements`)."""
    grid_points: Callable | str | None = None
    """``grid_points(shape, resolution) -> int`` (or its name): the points of the field the engine builds for
    one body before it runs (a level set's grid); the budget refuses a case whose bodies' fields would hold
    more than :data:`edem._guards.MAX_GRID_POINTS` (memory). None: the engine builds none."""
    step_overhead: float = STEP_OVERHEAD
    """A step's fixed cost, beyond its bodies, in body-steps (the budget's unit): what a step of one body
    costs more than that body."""
    pair_cost: float = 0.0
    """Body-steps per pair of bodies per step, for an engine that tests every pair (the core's readable
    path, whose Python loop has no neighbour search); 0 for one that finds its pairs in a grid."""
    steps: bool = True
    """False for closed forms: no time steps, so no step budget (the trajectory's size is still checked)."""
    name: str = ""
    """The entry point's name, filled in by :func:`load_engine`."""

    def function(self) -> Callable:
        """The run function."""
        return _resolve(self.run)

    def element_count(self) -> Callable:
        """``count(shape, resolution)``: the elements the budget counts one body as (:attr:`elements`, else
        ``resolution`` for an ellipse with :attr:`ellipse_elements`, else 1)."""
        if self.elements is not None:
            return _resolve(self.elements)
        if self.ellipse_elements:
            return lambda shape, resolution: resolution if shape.kind == "ellipse" else 1
        return lambda shape, resolution: 1

    def grid_count(self) -> Callable | None:
        """:attr:`grid_points` as a function, None when the engine builds no field."""
        return None if self.grid_points is None else _resolve(self.grid_points)


def _resolve(what: Callable | str) -> Callable:
    """``what``, or the function ``"module:function"`` names."""
    if callable(what):
        return what
    module, _, attr = what.partition(":")
    return getattr(import_module(module), attr)


EDEM = Engine("edem._compiled:run_compiled")
EDEM_READABLE = Engine("edem._readable:run_readable", step_overhead=190.0, pair_cost=16.0)
"""Measured (one thread): 33 µs per step of one body; 2.9–3.2 µs per pair of bodies per step (128 free
ellipses, 23.7 ms per step; a settled bed of 300 circles, 143 ms)."""


@functools.cache
def _registry() -> dict[str, list[EntryPoint]]:
    out: dict[str, list[EntryPoint]] = {}
    for ep in entry_points(group=GROUP):
        out.setdefault(ep.name, []).append(ep)
    return out


def engine_names() -> list[str]:
    """The registered engines' names."""
    return sorted(_registry())


def engine_package(name: str) -> str | None:
    """The distribution that registers the engine ``name`` (``edem`` for this project's seven)."""
    load_engine(name)  # an unknown or broken engine: its EdemError
    dist = _registry()[name][0].dist
    return dist.name if dist is not None else None


def _origin(ep: EntryPoint) -> str:
    dist = ep.dist
    source = f" of {dist.name} {dist.version}" if dist is not None else ""
    return f"entry point {ep.name} = {ep.value}{source}"


@functools.cache
def load_engine(name: str) -> Engine:
    """The engine registered as ``name``; EdemError listing the registered engines when there is none, and
    naming the entry point when it does not load or names no :class:`Engine`."""
    found = _registry().get(name, [])
    if not found and name in RENAMED:
        raise UsageError(f"--engine: {name!r} was renamed: the engine is now called {RENAMED[name]!r}")
    if not found:
        raise EdemError(f"--engine: unknown engine {name!r} (registered: {', '.join(engine_names())})")
    if len(found) > 1:
        raise EdemError(f"engine {name!r} is registered twice: {'; '.join(map(_origin, found))}")
    ep = found[0]
    try:
        engine = ep.load()
    except Exception as exc:  # noqa: BLE001 - a broken plug-in is a message naming it, not a traceback
        raise EdemError(f"engine {name!r} does not load ({_origin(ep)}): "
                        f"{type(exc).__name__}: {exc}") from None
    if not isinstance(engine, Engine):
        raise EdemError(f"engine {name!r} ({_origin(ep)}) is a {type(engine).__name__}, not an "
                        "edem.Engine")
    return replace(engine, name=name)


def parse_engine(spec: str) -> tuple[str, int | None]:
    """Split ``NAME[:N]`` into the engine's name and its resolution (the default if none is given)."""
    name, _, res = spec.strip().partition(":")
    engine = load_engine(name)
    if not res:
        return name, engine.default_resolution
    if engine.default_resolution is None:
        raise EdemError(f"--engine: {name} takes no resolution, got {spec!r}")
    minimum, why = engine.min_resolution, engine.min_reason
    if not re.fullmatch(r"[0-9]{1,9}", res) or int(res) < minimum:
        raise EdemError(f"--engine: the resolution in {spec!r} must be a positive integer (ASCII digits), at "
                        f"least {minimum}" + (f" ({name}: {why})" if why else ""))
    if engine.max_resolution is not None and int(res) > engine.max_resolution:
        raise EdemError(f"--engine: {spec!r} exceeds the largest resolution, {name}:{engine.max_resolution}"
                        + (f" ({engine.max_reason})" if engine.max_reason else ""))
    return name, int(res)


def engine_label(name: str, resolution: int | None) -> str:
    return name if resolution is None else f"{name}:{resolution}"


def run_engine(spec: str, case, max_body_steps: float | None = None):
    """Run ``case`` in the engine named by ``spec`` and return its :class:`edem._output.RunResult`; a run
    estimated above the budget (:func:`edem._guards.preflight`) is refused before it starts."""
    from ._guards import preflight

    name, res = parse_engine(spec)
    engine = load_engine(name)
    preflight(case, engine, res, max_body_steps)
    run = engine.function()
    result = run(case) if res is None else run(case, res)
    result.engine = engine_label(name, res)
    return result
