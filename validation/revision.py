"""The project's git revision, as the validation report and the bench record it."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def git_output(*argv) -> str | None:
    """What ``git argv`` prints in the project's folder (stripped), or None where git fails."""
    try:
        done = subprocess.run(["git", *argv], cwd=ROOT, capture_output=True, text=True, timeout=10,
                              check=False)
    except OSError:
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def revision() -> dict:
    """The project's commit and whether its tree has uncommitted changes (None where git cannot say).
    ``reports/`` is the report's own output, not an input: a report regenerated in place does not count."""
    dirty = git_output("status", "--porcelain", "--", ".", ":(exclude)reports")
    return {"commit": git_output("rev-parse", "HEAD") or "none (no commit yet)",
            "uncommitted_changes": bool(dirty) if dirty is not None else None}


def revision_text(stamp: dict) -> str:
    """The commit of :func:`revision` as a report shows it."""
    flags = {True: " (uncommitted changes)", False: "", None: " (git status unknown)"}
    return stamp["commit"] + flags[stamp["uncommitted_changes"]]
