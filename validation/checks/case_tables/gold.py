"""The core's metrics on the seed cases, kept as gold (``validation/gold/core_metrics.json``) for CI.

The file holds a header (commit, date, versions, the comparison tolerance) and every metric of every seed
case at 17 significant digits. Gold changes only through ``edem validate --update-gold``, which moves the
old file to ``core_metrics.previous.json`` beside the new one for review.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from ... import metrics
from ...compare import within
from ...runner import Job, run_jobs

GOLD_DIR = Path(__file__).resolve().parents[2] / "gold"
GOLD = GOLD_DIR / "core_metrics.json"
PREVIOUS = GOLD_DIR / "core_metrics.previous.json"
RTOL, ATOL = 1e-9, 1e-12
"""The core is deterministic: gold is compared to 1e-9, with 1e-12 for values that are zero to round-off."""
HEADER_KEYS = ("commit", "uncommitted_changes", "date", "python", "numpy", "pymunk", "chipmunk", "yade")


def dumps(header: dict, values: dict) -> str:
    """The gold file's text: the header as JSON, then one line per metric with its value at 17 digits."""
    lines = ["{", f' "header": {json.dumps(header, sort_keys=True)},', ' "metrics": {']
    cases = sorted(values)
    for i, case in enumerate(cases):
        items = [f"   {json.dumps(m)}: {v:.17g}" for m, v in sorted(values[case].items())]
        lines += [f'  {json.dumps(case)}: {{', ",\n".join(items), "  }" + ("," if i < len(cases) - 1 else "")]
    lines += [" }", "}", ""]
    return "\n".join(lines)


def read(path: Path = GOLD) -> tuple[dict, dict]:
    """(header, {case: {metric: value}})."""
    data = json.loads(Path(path).read_text())
    return data["header"], {c: {m: float(v) for m, v in ms.items()} for c, ms in data["metrics"].items()}


def update(values: dict, run: dict, path: Path = GOLD) -> Path:
    """Rewrite gold with ``values`` (case -> metric -> value) and the header of the ``run`` that measured
    them; the old file becomes ``core_metrics.previous.json``."""
    header = {k: run[k] for k in HEADER_KEYS} | {"rtol": RTOL, "atol": ATOL, "engine": "edem (the core)"}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = dumps(header, values)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(text)
    if path.exists():
        os.replace(path, path.with_name(PREVIOUS.name))
    os.replace(tmp, path)
    return path


def recompute(cases, workers: int = 1) -> dict:
    """The core's metrics on ``cases`` now."""
    jobs = [Job(c, "edem", metrics.groups_for(c)) for c in cases]
    out = {}
    for outcome in run_jobs(jobs, workers):
        if outcome.status != "ok":
            raise RuntimeError(f"the core failed on {outcome.job.case.name}: {outcome.message}")
        out[outcome.job.case.name] = metrics.extract(outcome.job.case, outcome.result, outcome.job.groups)
    return out


def differences(current: dict, gold: dict, rtol: float = RTOL, atol: float = ATOL) -> list[tuple]:
    """(case, metric, gold, current, relative difference) of every value that moved or is on one side only."""
    rows = []
    for case in sorted(set(gold) | set(current)):
        g, c = gold.get(case, {}), current.get(case, {})
        for m in sorted(set(g) | set(c)):
            old, new = g.get(m), c.get(m)
            if old is None or new is None or not within(new, old, rtol, atol):
                rel = abs(new - old) / abs(old) if old and new is not None else math.nan
                rows.append((case, m, old, new, rel))
    return rows


def table(rows: list[tuple]) -> str:
    """The differences as a fixed-width table."""
    def cell(v):
        return "missing" if v is None else f"{v:.17g}"

    lines = [f"{'case':<20} {'metric':<24} {'gold':>24} {'current':>24} {'rel. diff':>10}"]
    lines += [f"{c:<20} {m:<24} {cell(g):>24} {cell(n):>24} {r:>10.3g}" for c, m, g, n, r in rows]
    return "\n".join(lines)
