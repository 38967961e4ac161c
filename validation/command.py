"""``edem validate``: every check of :data:`edem_validation.checks.CHECKS` planned from the options, their
runs in a process pool (:mod:`edem_validation.runner`), each check evaluated on the runs' outcomes, and the
report (:mod:`edem_validation.report`). This module knows no check by name: it loops over the list.

Exit status: 0 when every check is within tolerance, 1 when any is not (each failure on stderr) or an engine
is missing (unless ``--allow-missing``); bad input raises an EdemError whose message starts with the option
(or a CaseError naming the file and field), which ``edem.cli`` turns into exit status 2.
"""

from __future__ import annotations

import platform
import stat
import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from edem import EdemError, check_out, cores, engine_label, note, parse_engine, thread_count

from . import catalog, checks, metrics, report
from .check import Context, Results
from .compare import load_tolerances
from .expected import Expected
from .options import TOLERANCE_SCALES
from .revision import revision
from .runner import Job, run_jobs


@dataclass
class Plan:
    """What a run will do, checked before anything runs: its context, each check's plan (in the list's
    order), the runs (each once), the pool's size and the report's folder."""

    context: Context
    planned: list  # (check, Planned)
    jobs: list[Job]
    workers: int
    out: Path


@dataclass
class Evaluation:
    """What the run found: the runs' results and each check's findings (in the list's order)."""

    plan: Plan
    results: Results
    found: list  # (check, Found)
    header: dict

    @property
    def rows(self) -> list:
        """Every check's rows, in the list's order: results.csv."""
        return [r for _, found in self.found for r in found.rows]


def _select_engines(text: str) -> list[str]:
    specs = [s.strip() for s in text.split(",") if s.strip()]
    if not specs:
        raise EdemError("--engines: no engine given")
    labels = {}
    for spec in specs:
        try:
            labels.setdefault(engine_label(*parse_engine(spec)), spec)
        except EdemError as exc:
            raise EdemError(f"--engines: {exc}".replace("--engine: ", "")) from None
    return list(labels)


def _tolerances(text: str | None):
    """The tolerances table of ``--tolerances`` (default: validation/tolerances.toml); EdemError naming the
    option when the path is missing, a folder, not a regular file (a device, a FIFO: never opened, which
    could block) or not UTF-8 text."""
    if text is None:
        return load_tolerances()
    path = Path(text)
    try:
        mode = path.stat().st_mode
    except OSError as exc:
        raise EdemError(f"--tolerances: {path}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(mode):
        raise EdemError(f"--tolerances: {path} is a folder, not a tolerances file")
    if not stat.S_ISREG(mode):
        raise EdemError(f"--tolerances: {path} is not a regular file (a device, a FIFO or a socket): give "
                        "a TOML file")
    try:
        return load_tolerances(path)
    except UnicodeDecodeError as exc:
        raise EdemError(f"--tolerances: {path} is not UTF-8 text (byte {exc.start}): {exc.reason}") from None
    except OSError as exc:
        raise EdemError(f"--tolerances: {path} cannot be read: {exc.strerror or exc}") from None


def _workers(requested: int | None, jobs: int) -> int:
    """The pool's size: ``--workers`` (default: every core), at most the cores and the jobs, with a note when
    that caps a request (each job is one process at one thread, so a worker more than the cores only waits;
    one more than the jobs only costs its memory)."""
    most = min(cores(), max(jobs, 1))
    if requested is None:
        return most
    if requested > most:
        note(f"--workers {requested} capped at {most} (the {cores()} cores, the {jobs} runs)")
    return min(requested, most)


def _context(args) -> tuple[Context, Path]:
    """The options checked, the case files they select, and the report's folder; EdemError naming the option
    on bad input."""
    if args.workers is not None and args.workers < 1:
        raise EdemError(f"--workers: must be at least 1, got {args.workers}")
    low, high = TOLERANCE_SCALES
    if not low <= args.tolerance_scale <= high:
        raise EdemError(f"--tolerance-scale: must be a number from {low:g} to {high:g}, got "
                        f"{args.tolerance_scale}")
    thread_count()  # a bad EDEM_THREADS is the user's error now, not every core run's later
    others = any(check.makes(args.cases, args.quick) for check in checks.CHECKS)
    seed, mass = catalog.select(args.cases, args.quick, others)
    engines = _select_engines(args.engines)
    if "edem" not in engines:
        mass = catalog.without_core(args.cases, seed, others)
    if args.update_gold and (args.quick or "edem" not in engines or args.cases != "*"):
        raise EdemError("--update-gold: needs a full run of the core on every case (no --quick, --cases '*', "
                        "edem among --engines)")
    out = check_out(args.out, "validate", force=args.force, preserved=report.PRESERVED)
    context = Context(args.quick, args.cases, engines, _tolerances(args.tolerances),
                      {c.name: c for c in seed}, mass)
    return context, out


def plan_run(args) -> Plan:
    """Check every option and plan every check; the runs of the checks of a higher priority first, then in
    the list's order, each (case, engine) once."""
    context, out = _context(args)
    planned = [(check, check.plan(context)) for check in checks.CHECKS]
    seen, jobs = set(), []
    for _, p in sorted(planned, key=lambda item: -item[0].priority):
        for job in p.jobs:
            if job.key not in seen:
                seen.add(job.key)
                jobs.append(job)
    return Plan(context, planned, jobs, _workers(args.workers, len(jobs)), out)


def header(plan: Plan, outcomes: dict) -> dict:
    """Commit, date, versions, the engines and the pool."""
    try:
        import pymunk

        pymunk_version, chipmunk = pymunk.version, pymunk.chipmunk_version
    except ImportError:
        pymunk_version = chipmunk = "missing"
    yade = next((o.result.parameters.get("yade_version") for o in outcomes.values()
                 if o.status == "ok" and o.job.engine.startswith("yade")), None)
    if yade is None:
        yade_status = [o.status for o in outcomes.values() if o.job.engine.startswith("yade")]
        yade = "missing" if "missing" in yade_status else "not run"
    return revision() | {
        "date": datetime.now(UTC).isoformat(timespec="seconds"), "python": platform.python_version(),
        "numpy": np.__version__, "pymunk": pymunk_version, "chipmunk": chipmunk, "yade": yade,
        "engines": plan.context.engines, "quick": plan.context.quick, "workers": plan.workers}


def evaluate(plan: Plan, outcomes: list, scale: float) -> Evaluation:
    """The validation metrics of every run that has metric groups, the expected values, and each check's
    findings from the runs' outcomes."""
    by_key = {o.job.key: o for o in outcomes}
    measured = {key: metrics.extract(o.job.case, o.result, o.job.groups,
                                     closed_form_only=key[1] == "analytic")
                for key, o in by_key.items() if o.status == "ok" and o.job.groups}
    cases = {o.job.case.name: o.job.case for o in outcomes}
    expected = Expected(cases, measured, by_key, plan.context.levelset)
    results = Results(plan.context, by_key, measured, expected, scale)
    found = [(check, check.evaluate(planned, results)) for check, planned in plan.planned]
    return Evaluation(plan, results, found, header(plan, by_key))


def failures(ev: Evaluation) -> list:
    """Every check's failures (:class:`edem_validation.check.Failure`), in the list's order."""
    return [f for _, found in ev.found for f in found.failures]


def summary(ev: Evaluation) -> dict[str, int]:
    """How many checks of each status, over every check."""
    counts: dict[str, int] = {}
    for _, found in ev.found:
        for status in found.statuses:
            counts[status] = counts.get(status, 0) + 1
    return counts


def main(args) -> int:
    """Run ``edem validate`` with parsed ``args``; returns the exit status (bad input raises EdemError)."""
    start = time.perf_counter()
    plan = plan_run(args)
    where = f"Dask at {args.dask_scheduler}" if args.dask_scheduler else f"{plan.workers} workers"
    parts = ", ".join(p.summary for _, p in plan.planned if p.summary)
    print(f"edem validate: {len(plan.jobs)} runs ({parts}) on {where}", flush=True)
    outcomes = run_jobs(plan.jobs, plan.workers, args.dask_scheduler)
    ev = evaluate(plan, outcomes, args.tolerance_scale)
    ev.header["wall_time_s"] = time.perf_counter() - start
    bad, counts = failures(ev), summary(ev)
    report.write(ev, plan.out, counts, bad, force=args.force)
    if args.update_gold:
        for check, found in ev.found:
            path = check.update_gold(found, ev.header)
            if path is not None:
                print(f"edem validate: gold rewritten: {path} (previous values beside it)")
    missing = {o.job.engine: o.message for o in ev.results.outcomes.values() if o.status == "missing"}
    for engine, message in sorted(missing.items()):
        print(f"edem validate: MISSING engine {engine}: {message}"
              f"{'' if args.allow_missing else ' (its rows fail the run; --allow-missing accepts that)'}",
              file=sys.stderr)
    for failure in bad:
        print(failure.line, file=sys.stderr)
    print("edem validate: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
          + f" in {ev.header['wall_time_s']:.0f} s -> {plan.out / 'index.md'}")
    return 1 if bad or (missing and not args.allow_missing) else 0
