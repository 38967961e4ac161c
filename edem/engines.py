"""The engines behind ``--engine``: the core and the reference adapters, by one spec string each.

``edem`` is the core's compiled kernels, ``edem-reference`` its straightforward per-pair Python loop (the
reference the kernels are tested against). A spec is ``NAME`` or ``NAME:N`` (a resolution: the polygon's
vertex count for pymunk, the clump's sphere count for YADE). Every engine is a function
``run(case, resolution) -> RunResult`` that raises ``EngineMissing``, ``EngineRefusal`` or
``EngineFailure`` (from :mod:`edem.errors`) instead of crashing.
"""

from __future__ import annotations

import importlib

from .errors import EdemError

# name: (module, function, default resolution or None when the engine takes none)
ENGINES = {
    "edem": ("edem.fast", "run_fast", None),
    "edem-reference": ("edem.simulate", "run", None),
    "pymunk": ("reference.pymunk_engine", "run", 64),
    "yade-circle": ("reference.yade_engine", "run_circle", None),
    "yade-clump": ("reference.yade_engine", "run_clump", 9),
    "analytic": ("reference.analytic", "run", None),
}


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
    if not res.isdigit() or int(res) < 1:
        raise EdemError(f"--engine: the resolution in {spec!r} must be a positive integer")
    return name, int(res)


def engine_label(name: str, resolution: int | None) -> str:
    return name if resolution is None else f"{name}:{resolution}"


def run_engine(spec: str, case):
    """Run ``case`` in the engine named by ``spec`` and return its :class:`edem.output.RunResult`."""
    name, res = parse_engine(spec)
    module, func, _ = ENGINES[name]
    runner = getattr(importlib.import_module(module), func)
    result = runner(case) if res is None else runner(case, res)
    result.engine = engine_label(name, res)
    return result
