"""The validation cases by family: the seed paper's examples and the mass models (both in cases/)."""

from __future__ import annotations

from pathlib import Path

CASES_DIR = Path(__file__).resolve().parent / "cases"
SEED_CASES = (
    "drop_ar15_mu00", "drop_ar15_mu05", "drop_ar20_mu00", "drop_ar20_mu05",
    "launch_circle", "launch_ellipse", "launch_rectangle",
    "collide_headon", "collide_oblique",
)  # fmt: skip


def seed_case_paths() -> list[Path]:
    """The seed paper's cases (Figs. 2–5), a few bodies each."""
    return [CASES_DIR / f"{name}.toml" for name in SEED_CASES]


def mass_case_paths() -> list[Path]:
    """Every other case in cases/: the mass models (hundreds of bodies)."""
    return sorted(p for p in CASES_DIR.glob("*.toml") if p.stem not in SEED_CASES)
