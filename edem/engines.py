"""The engines behind ``--engine``: the core and the reference adapters, by one spec string each.

``edem`` is the core's compiled kernels, ``edem-reference`` its straightforward per-pair Python loop (the
reference the kernels are tested against). A spec is ``NAME`` or ``NAME:N`` (a resolution: the polygon's
vertex count for pymunk, the clump's sphere count for YADE). Every engine is a function
``run(case, resolution) -> RunResult`` that raises ``EngineMissing``, ``EngineRefusal`` or
``EngineFailure`` (from :mod:`edem.errors`) instead of crashing.
"""

from __future__ import annotations

import importlib
import re

from .errors import EdemError

# name: (module, function, default resolution or None when the engine takes none)
ENGINES = {
    "edem": ("edem.fast", "run_fast", None),
    "edem-reference": ("edem.simulate", "run", None),
    "pymunk": ("reference.pymunk_engine", "run", 64),
    "yade-circle": ("reference.yade_engine", "run_circle", None),
    "yade-clump": ("reference.yade_engine", "run_clump", 9),
    "yade-levelset": ("reference.yade_levelset", "run", 40),
    "analytic": ("reference.analytic", "run", None),
}
MIN_RESOLUTION = {
    "pymunk": (3, "an ellipse as a polygon needs 3 or more vertices"),
    "yade-clump": (3, "fewer than 3 spheres do not span an ellipse's length and width (1 sphere is a circle, "
                      "2 a dumbbell without its middle)"),
    "yade-levelset": (4, "below 4 grid steps per semi-minor axis the grid, 2 steps past the body, no longer "
                         "resolves an ellipse (n = 5 is already 0.12 v0 off n = 80 on a first impact)"),
}
"""The smallest resolution an engine models an ellipse with, and why (every other engine: 1)."""


def parse_engine(spec: str) -> tuple[str, int | None]:
    """Split ``NAME[:N]`` into the engine's name and its resolution (the default if none is given)."""
    name, _, res = spec.strip().partition(":")
    if name not in ENGINES:
        raise EdemError(f"--engine: unknown engine {name!r} (known: {', '.join(ENGINES)})")
    default = ENGINES[name][2]
    if not res:
        return name, default
    if default is None:
        raise EdemError(f"--engine: {name} takes no resolution, got {spec!r}")
    minimum, why = MIN_RESOLUTION.get(name, (1, ""))
    if not re.fullmatch(r"[0-9]{1,9}", res) or int(res) < minimum:
        raise EdemError(f"--engine: the resolution in {spec!r} must be a positive integer (ASCII digits), at "
                        f"least {minimum}" + (f" ({name}: {why})" if why else ""))
    return name, int(res)


def engine_label(name: str, resolution: int | None) -> str:
    return name if resolution is None else f"{name}:{resolution}"


def run_engine(spec: str, case, max_body_steps: float | None = None):
    """Run ``case`` in the engine named by ``spec`` and return its :class:`edem.output.RunResult`; a run
    estimated above the budget (:func:`edem.guards.preflight`) is refused before it starts."""
    from .guards import preflight

    name, res = parse_engine(spec)
    preflight(case, name, res, max_body_steps)
    module, func, _ = ENGINES[name]
    runner = getattr(importlib.import_module(module), func)
    result = runner(case) if res is None else runner(case, res)
    result.engine = engine_label(name, res)
    return result
