"""Command-line options of ``edem validate`` and ``edem bench`` (kept apart so ``edem --help`` stays fast)."""

from __future__ import annotations


def add_validate_arguments(p) -> None:
    p.add_argument("--cases", default="*", help="glob of case names in validation/cases (default: all)")
    p.add_argument(
        "--engines",
        default="edem,analytic,pymunk,yade-circle,yade-clump,yade-levelset",
        help="comma-separated engine specs (default: all)",
    )
    p.add_argument("--out", default="reports", help="report folder (default: reports/)")
    p.add_argument("--quick", action="store_true", help="the CI subset (a few minutes on two cores)")
    p.add_argument("--workers", type=int, default=None, help="parallel processes (default: all cores)")
    p.add_argument("--tolerance-scale", type=float, default=1.0, help="multiply every tolerance by F")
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
    p.add_argument("--steps", type=int, default=None, help="timed steps in the settled phase")
    p.add_argument("--out", default="reports/bench", help="output folder (default: reports/bench)")
    add_force_argument(p)


def add_force_argument(p) -> None:
    p.add_argument("--force", action="store_true",
                   help="move an --out that edem did not write aside (to OUT.edem-moved-TIME) instead of "
                        "refusing it; nothing is deleted")
