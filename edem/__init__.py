"""edem: a 2D discrete element method with true elliptical elements.

Load a case, run it, read the result::

    from edem import load_case, run
    result = run(load_case("validation/cases/drop_ar20_mu00.toml"))
    result.impacts[0]["post"]

This module is the core's whole public API: every name below, and nothing else, is meant for use outside
``edem/`` (the adapters in ``reference/`` and the harness in ``validation/`` import only these, which
``tests/core/test_public_api.py`` checks). The modules named with a leading underscore (``edem._kernels``,
``edem._driver``, …) are the core's own and may change without notice. A name is imported from its
module when first asked for, so ``import edem`` loads neither numba nor the kernels.

* **A case and its run**: :func:`load_case`, :func:`case_from_dict` and the case's parts (:class:`Case`,
  :class:`Body`, :class:`Wall`, :class:`Sink`, :class:`ContactLaw`, :class:`Shape`; :data:`CSV_COLUMNS`,
  a bodies file's columns); :func:`run` (the core, on its compiled kernels), :func:`run_engine` (any
  registered engine by its spec, ``NAME[:N]``); :class:`RunResult`, :func:`write_run`, :func:`read_summary`.
* **Errors** (each a :class:`EdemError`): :class:`CaseError`, :class:`UsageError`,
  :class:`SimulationBlowUp`, :class:`EngineMissing`, :class:`EngineRefusal`, :class:`EngineFailure`.
* **Engines** (the entry points of the group ``edem.engines``): :class:`Engine`, what an entry point names;
  :func:`engine_names`, :func:`load_engine`, :func:`parse_engine`, :func:`engine_label`,
  :func:`engine_package`.
* **The adapter kit** (what another engine's adapter needs to give the core's outputs): the recorders
  :class:`TrajectoryRecorder`, :class:`ImpactRecorder`, :func:`final_states`; the time step
  :func:`default_dt`, :func:`resolved_dt`, :func:`contact_time`, :func:`run_dt`, :func:`run_steps`; the
  contact law's damping :func:`damping_ratio`, :func:`clipped_restitution`, :func:`clipped_duration`; the
  progress line :class:`Progress`; the sink rule's draws :data:`SINK_SEED`, :data:`SINK_TRIES`; the shape
  codes :data:`CIRCLE`, :data:`ELLIPSE`, :data:`RECTANGLE` and :func:`support`, :func:`support_point`,
  :func:`rectangle_corners`; the start's overlap rule :data:`OVERLAP_TOLERANCE`,
  :func:`bounding_circle_pairs`; temporary folders edem cleans up, :func:`temporary`,
  :func:`remove_own_temporary`.
* **The harness kit** (what ``edem validate`` and ``edem bench`` use besides): the compiled path's stepper
  :class:`CompiledSystem` on a :class:`State` (the bench times it), :func:`thread_count`, :func:`cores`;
  :func:`kinetic_energy`, :func:`potential_energy`, :func:`linear_momentum`, :func:`angular_momentum`;
  :func:`pair_geometry`, :func:`wall_geometry`; the run budget :func:`budget`, :func:`step_cost`,
  :data:`BUDGET_VARIABLE`; a note on stderr, :func:`note`; output folders :func:`check_out`, :func:`staged`,
  :func:`remove_stale_temp`; a subcommand's ``--force``, :func:`add_force_argument`.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

__version__ = "0.1.0"

_PUBLIC = {
    # a case and its run
    "_case": ("load_case", "case_from_dict", "Case", "Body", "Wall", "Sink", "ContactLaw", "CSV_COLUMNS",
              "OVERLAP_TOLERANCE", "bounding_circle_pairs"),
    "_shapes": ("Shape", "CIRCLE", "ELLIPSE", "RECTANGLE", "support", "support_point", "rectangle_corners"),
    "_output": ("RunResult", "TrajectoryRecorder", "ImpactRecorder", "final_states", "write_run",
                "read_summary"),
    # errors
    "_errors": ("EdemError", "CaseError", "UsageError", "SimulationBlowUp", "EngineMissing", "EngineRefusal",
                "EngineFailure"),
    # engines
    "_engines": ("Engine", "engine_names", "load_engine", "parse_engine", "engine_label", "engine_package",
                 "run_engine"),
    # the adapter kit
    "_timestep": ("default_dt", "resolved_dt", "contact_time"),
    "_guards": ("run_dt", "run_steps", "Progress", "budget", "step_cost", "BUDGET_VARIABLE", "note"),
    "_restitution": ("damping_ratio", "clipped_restitution", "clipped_duration"),
    "_sinks": ("SINK_SEED", "SINK_TRIES"),
    "_safety": ("temporary", "remove_own_temporary", "check_out", "staged", "remove_stale_temp"),
    # the harness kit
    "_compiled": ("CompiledSystem",),
    "_state": ("State",),
    "_threads": ("thread_count", "cores"),
    "_observables": ("kinetic_energy", "potential_energy", "linear_momentum", "angular_momentum"),
    "_geometry": ("pair_geometry", "wall_geometry"),
    "cli": ("add_force_argument",),
}
_WHERE = {name: module for module, names in _PUBLIC.items() for name in names}
_WHERE["run"] = "_compiled"  # the core's run: its compiled path's, ``run_compiled``
__all__ = sorted([*_WHERE, "__version__"])


def __getattr__(name: str):
    """A public name, imported from its module when first asked for."""
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'edem' has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{module}"), "run_compiled" if name == "run" else name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__


if TYPE_CHECKING:  # what a type checker and an editor follow; at run time the names come from __getattr__
    from ._case import (
        CSV_COLUMNS,
        OVERLAP_TOLERANCE,
        Body,
        Case,
        ContactLaw,
        Sink,
        Wall,
        bounding_circle_pairs,
        case_from_dict,
        load_case,
    )
    from ._compiled import CompiledSystem
    from ._compiled import run_compiled as run
    from ._engines import (
        Engine,
        engine_label,
        engine_names,
        engine_package,
        load_engine,
        parse_engine,
        run_engine,
    )
    from ._errors import (
        CaseError,
        EdemError,
        EngineFailure,
        EngineMissing,
        EngineRefusal,
        SimulationBlowUp,
        UsageError,
    )
    from ._geometry import pair_geometry, wall_geometry
    from ._guards import BUDGET_VARIABLE, Progress, budget, note, run_dt, run_steps, step_cost
    from ._observables import angular_momentum, kinetic_energy, linear_momentum, potential_energy
    from ._output import ImpactRecorder, RunResult, TrajectoryRecorder, final_states, read_summary, write_run
    from ._restitution import clipped_duration, clipped_restitution, damping_ratio
    from ._safety import check_out, remove_own_temporary, remove_stale_temp, staged, temporary
    from ._shapes import CIRCLE, ELLIPSE, RECTANGLE, Shape, rectangle_corners, support, support_point
    from ._sinks import SINK_SEED, SINK_TRIES
    from ._state import State
    from ._threads import cores, thread_count
    from ._timestep import contact_time, default_dt, resolved_dt
    from .cli import add_force_argument
