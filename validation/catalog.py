"""The validation case files (``validation/cases/``): the seed paper's examples and the mass models, and which
of them ``--cases`` and ``--quick`` select."""

from __future__ import annotations

import fnmatch
from pathlib import Path

from edem import EdemError

CASES_DIR = Path(__file__).resolve().parent / "cases"
SEED_CASES = (
    "drop_ar15_mu00", "drop_ar15_mu05", "drop_ar20_mu00", "drop_ar20_mu05",
    "launch_circle", "launch_ellipse", "launch_rectangle",
    "collide_headon", "collide_oblique",
)  # fmt: skip
QUICK_CASES = ("drop_ar20_mu00", "drop_ar20_mu05", "collide_headon", "gas_ellipses")
"""The ``--quick`` subset: a frictionless and a frictional drop, a two-body collision, and the one mass model
that takes about a second in the core (300 ellipses colliding without walls or gravity)."""


def seed_case_paths() -> list[Path]:
    """The seed paper's cases (Figs. 2–5), a few bodies each."""
    return [CASES_DIR / f"{name}.toml" for name in SEED_CASES]


def mass_case_paths() -> list[Path]:
    """Every other case in cases/: the mass models (hundreds of bodies)."""
    return sorted(p for p in CASES_DIR.glob("*.toml") if p.stem not in SEED_CASES)


def validated_case_paths() -> list[Path]:
    """The case files ``edem validate`` measures: the seed cases and the mass models."""
    return sorted(seed_case_paths() + mass_case_paths())


def select(pattern: str, quick: bool, others: bool = False) -> tuple[list, list]:
    """(seed cases, mass models) whose names match ``pattern``, within the --quick subset if ``quick``;
    none may match when ``others`` (the pattern selects cases a check makes itself)."""
    from edem import load_case

    paths = validated_case_paths()
    chosen = [p for p in paths
              if fnmatch.fnmatchcase(p.stem, pattern) and (not quick or p.stem in QUICK_CASES)]
    if not chosen and not others:
        scope = " in the --quick subset" if quick else ""
        raise EdemError(f"--cases: {pattern!r} matches no validation case{scope} in {CASES_DIR} (known: "
                        f"{', '.join(p.stem for p in paths)})")
    mass = set(mass_case_paths())
    return [load_case(p) for p in chosen if p not in mass], [load_case(p) for p in chosen if p in mass]


def without_core(pattern: str, seed: list, others: bool) -> list:
    """The mass models to run when the core is not among the engines: none, as they run in the core alone;
    EdemError naming --cases when nothing else is selected."""
    if not seed and not others:
        raise EdemError(f"--cases: {pattern!r} matches only mass models, which run in the core alone, "
                        "and edem is not among --engines")
    return []


def planned_dt(case) -> float:
    """The time step the core will take on ``case``: its own, else the default."""
    from edem import default_dt

    return case.dt or default_dt(case)
