"""The ``edem validate`` and ``edem bench`` subcommands, registered in the group ``edem.commands`` (this
project's pyproject), and their options; kept apart from the commands so that ``edem --help`` stays fast.

Their modules load when the command runs: without the ``validation`` extra's packages (:data:`NEEDS`) the
command says which extra to install.
"""

from __future__ import annotations

from importlib import import_module
from importlib.util import find_spec

from edem import EdemError, add_force_argument

TOLERANCE_SCALES = (1e-6, 1e3)
"""The range of ``--tolerance-scale``: at 1e-6 the tightest tolerance (rtol 1e-3) is 1e-9, still far above
double rounding, and tightening until the core fails needs 1e-5 (it is 2e-7 off collide_headon's rtol of
2e-3); at 1e3 the loosest (rtol 0.4) is 400, a check that passes anything within 400 times its reference.
Outside, the scale tests round-off or nothing (``1e-300`` was accepted)."""
NEEDS = ("matplotlib", "tqdm")
"""What the commands import beyond the core's packages: the ``validation`` extra (which adds pymunk, an
engine that is reported as missing without it)."""


def _main(command: str, module: str):
    """The command's function: its module's ``main``, or an EdemError naming the extra to install when a
    package it needs is missing (``edem.cli`` has checked ``NUMBA_NUM_THREADS`` before: the module imports
    numba, which reads the variable then)."""

    def main(args) -> int:
        missing = [name for name in NEEDS if find_spec(name) is None]
        if missing:
            raise EdemError(f"edem {command} needs the validation extra ({', '.join(missing)} not "
                            "installed): pip install 'edem[validation]'")
        return import_module(f"{__package__}.{module}").main(args)

    return main


def add_validate_command(sub) -> None:
    v = sub.add_parser("validate", help="run the validation cases in every engine and write the report")
    add_validate_arguments(v)
    v.set_defaults(func=_main("validate", "command"))


def add_bench_command(sub) -> None:
    b = sub.add_parser("bench", help="throughput of the core against YADE and pymunk on three scenes")
    add_bench_arguments(b)
    b.set_defaults(func=_main("bench", "bench_command"))


def add_validate_arguments(p) -> None:
    p.add_argument("--cases", default="*", help="glob of case names in validation/cases (default: all)")
    p.add_argument(
        "--engines",
        default="edem,analytic,pymunk,yade-circle,yade-clump,yade-levelset",
        help="comma-separated engine specs (default: all)",
    )
    p.add_argument("--out", default="reports", help="report folder (default: reports/)")
    p.add_argument("--quick", action="store_true", help="the CI subset (a few minutes on two cores)")
    p.add_argument("--workers", type=int, default=None,
                   help="parallel processes (default: all cores; at most the cores and the runs)")
    p.add_argument("--tolerance-scale", type=float, default=1.0,
                   help=f"multiply every tolerance by F ({TOLERANCE_SCALES[0]:g} to {TOLERANCE_SCALES[1]:g})")
    p.add_argument("--update-gold", action="store_true", help="rewrite validation/gold from this run")
    p.add_argument("--allow-missing", action="store_true", help="missing engines do not fail the run")
    p.add_argument("--dask-scheduler", default=None, help="run on a Dask cluster at this address")
    p.add_argument("--tolerances", default=None,
                   help="tolerances file (default: validation/tolerances.toml)")
    add_force_argument(p)


def add_bench_arguments(p) -> None:
    p.add_argument("--quick", action="store_true", help="N = 1000 and 4000 only")
    p.add_argument("--sizes", default=None, help="comma-separated N (overrides the default set)")
    p.add_argument("--engines", default=None, help="comma-separated subset of the bench's engines")
    p.add_argument("--scenes", default=None, help="comma-separated subset of bed,pour,flow (default: all)")
    p.add_argument("--threads", default=None,
                   help="comma-separated thread counts (default: 1 and all cores; pymunk runs at 1 only)")
    p.add_argument("--steps", type=int, default=None,
                   help="timed steps of every scene (default: 1000 bed and flow, 10000 pour)")
    p.add_argument("--out", default="reports/bench", help="output folder (default: reports/bench)")
    add_force_argument(p)
