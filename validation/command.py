"""``edem validate``: every seed case in every engine, the convergence families, the tilt sweep and the
seed's claims, checked against their references within ``validation/tolerances.toml``; every mass model in
the core, each of its metrics checked by its sanity check (:mod:`edem_validation.mass_models`); and the
report.

Exit status: 0 when every check is within tolerance, 1 when any is not (each failure on stderr) or an engine
is missing (unless ``--allow-missing``); bad input raises an EdemError whose message starts with the option
(or a CaseError naming the file and field), which ``edem.cli`` turns into exit status 2.
"""

from __future__ import annotations

import fnmatch
import platform
import stat
import sys
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from edem.case import load_case
from edem.engines import engine_label, package, parse_engine, run_engine
from edem.errors import EdemError
from edem.guards import note
from edem.safety import check_out
from edem.threads import cores, thread_count
from edem.timestep import default_dt

from . import chung_ooi, ensembles, families, frontier, gold, mass_models, metrics, report, silo
from .catalog import CASES_DIR, mass_case_paths, seed_case_paths
from .compare import FAILING, Row, judge, load_tolerances
from .options import TOLERANCE_SCALES
from .revision import revision
from .runner import Job, run_jobs

QUICK_CASES = ("drop_ar20_mu00", "drop_ar20_mu05", "collide_headon", "gas_ellipses")
"""The ``--quick`` subset: a frictionless and a frictional drop, a two-body collision, and the one mass model
that takes about a second in the core (300 ellipses colliding without walls or gravity)."""
REFERENCE_SOURCES = {
    "analytic": "analytic (rigid-body impact theory)",
    "analytic-circle": "analytic on the equal-area circles (yade-circle's shape-blind model)",
    "edem": "edem (the core)",
    "exact": "exact (conservation law)",
    "yade-levelset": "{label} (true-shape level sets, the core's law)",
}


@dataclass
class Plan:
    """What a run will do, checked before anything runs."""

    cases: list  # the seed cases
    mass_cases: list  # the mass models, run in the core only
    engines: list[str]
    jobs: list[Job]
    tolerances: object
    rows: list[tuple]  # (case, metric name, engine label): every check of the per-case tables
    families: list
    family_jobs: dict  # family name -> {value: [(case name, engine label) of each placement]}
    tilt_cases: list
    workers: int
    out: Path
    quick: bool
    levelset: str | None = None  # the label of the yade-levelset engine when it runs
    ensembles: list = field(default_factory=list)  # the mass models' ensembles (never in --quick)
    chung_ooi: list = field(default_factory=list)  # the Chung & Ooi suite's points (chung_ooi.Point)
    silo: list = field(default_factory=list)  # the silo family's (Silo, case, engine) runs


@dataclass
class Evaluation:
    plan: Plan
    outcomes: dict  # (case name, engine label) -> Outcome
    measured: dict  # (case name, engine label) -> {metric: value}
    rows: list[Row]
    mass_rows: list[Row]  # a mass-model metric each: its sanity check as source, its reason as message
    family_results: list
    claims: list[dict]
    tilt_curves: dict | None
    header: dict
    ensembles: list = field(default_factory=list)  # an ensembles.Comparison per ensemble and metric
    frontier: list = field(default_factory=list)  # a frontier.Point per run of the accuracy–cost frontier
    suite: object = None  # the Chung & Ooi suite's chung_ooi.Suite, when it ran
    silo: object = None  # the silo family's silo.Result

    @property
    def silo_rows(self) -> list[Row]:
        return self.silo.rows if self.silo else []

    @property
    def ensemble_rows(self) -> list[Row]:
        """The ensembles' checks, one row per ensemble and metric."""
        return [c.row for c in self.ensembles]

    @property
    def suite_rows(self) -> list[Row]:
        """The Chung & Ooi suite's checks, one row per point, metric, reference and engine."""
        return self.suite.rows if self.suite is not None else []

    def case_results(self, name: str) -> dict:
        """Engine label -> RunResult of each run of case ``name`` that succeeded, in the chosen engines."""
        return {e: o.result for (c, e), o in self.outcomes.items()
                if c == name and o.status == "ok" and e in self.plan.engines}


def validated_case_paths() -> list[Path]:
    """The case files ``edem validate`` measures: the seed cases and the mass models."""
    return sorted(seed_case_paths() + mass_case_paths())


def _select_cases(pattern: str, quick: bool, others: bool = False) -> tuple[list, list]:
    """(seed cases, mass models) whose names match ``pattern``, within the --quick subset if ``quick``;
    none may match when ``others`` (the pattern selects cases of the Chung & Ooi suite)."""
    paths = validated_case_paths()
    chosen = [p for p in paths
              if fnmatch.fnmatchcase(p.stem, pattern) and (not quick or p.stem in QUICK_CASES)]
    if not chosen and not others:
        scope = " in the --quick subset" if quick else ""
        raise EdemError(f"--cases: {pattern!r} matches no validation case{scope} in {CASES_DIR} (known: "
                        f"{', '.join(p.stem for p in paths)})")
    mass = set(mass_case_paths())
    return [load_case(p) for p in chosen if p not in mass], [load_case(p) for p in chosen if p in mass]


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


def plan_run(args) -> Plan:
    """Check every option and build the job list; EdemError naming the option on bad input."""
    if args.workers is not None and args.workers < 1:
        raise EdemError(f"--workers: must be at least 1, got {args.workers}")
    low, high = TOLERANCE_SCALES
    if not low <= args.tolerance_scale <= high:
        raise EdemError(f"--tolerance-scale: must be a number from {low:g} to {high:g}, got "
                        f"{args.tolerance_scale}")
    thread_count()  # a bad EDEM_THREADS is the user's error now, not every core run's later
    suite = [p for p in chung_ooi.points(args.quick) if fnmatch.fnmatchcase(p.case.name, args.cases)]
    cases, mass_cases = _select_cases(args.cases, args.quick, others=bool(suite))
    engines = _select_engines(args.engines)
    if "edem" not in engines:
        if not cases and not suite:
            raise EdemError(f"--cases: {args.cases!r} matches only mass models, which run in the core alone, "
                            "and edem is not among --engines")
        mass_cases = []
    if args.update_gold and (args.quick or "edem" not in engines or args.cases != "*"):
        raise EdemError("--update-gold: needs a full run of the core on every case (no --quick, --cases '*', "
                        "edem among --engines)")
    out = check_out(args.out, "validate", force=args.force, preserved=report.PRESERVED)
    tolerances = _tolerances(args.tolerances)
    names = {parse_engine(e)[0]: e for e in engines}
    levelset = names.get("yade-levelset")
    ensemble_plan = [] if args.quick else ensembles.plan(mass_cases, names)
    silo_runs = silo.plan(names, args.quick) if "edem" in names and args.cases == "*" else []
    jobs = [Job(case, engine, ()) for _, case, engine in silo_runs]  # the longest runs first
    jobs += ensembles.jobs(ensemble_plan)
    jobs += [Job(c, "edem", ()) for c in sorted(mass_cases, key=_body_steps, reverse=True)]
    rows = []
    for case in cases:
        groups = metrics.groups_for(case)
        jobs += [Job(case, e, groups) for e in engines]
        rows += [(case.name, m, e) for m in metrics.metric_names(case, groups) for e in engines
                 if e != "analytic" and e != own_reference(tolerances, levelset, case.name, m)]
    seed = {c.name: c for c in cases}
    tilt_cases = []
    if families.TILT_CASE in seed and not args.quick:
        tilt_cases = [families.tilted(seed[families.TILT_CASE], d) for d in families.TILTS]
        tilt_engines = [names[n] for n in families.TILT_ENGINES if n in names]
        jobs += [Job(c, e, metrics.FIRST_IMPACT) for c in tilt_cases for e in tilt_engines]
        rows += [(c.name, m, e) for c in tilt_cases for m in families.TILT_METRICS for e in tilt_engines
                 if e != "analytic"]
    chosen = [families.QUICK_FAMILY] if args.quick else list(families.FAMILIES)
    chosen = [f for f in chosen if f.engine in names and f.case in seed]
    family_jobs = {}
    for fam in chosen:
        base, members = fam.jobs(seed[fam.case])
        placed = {v: (spec, fam.placements(case)) for v, spec, case in members}
        family_jobs[fam.name] = {v: [(c.name, engine_label(*parse_engine(spec))) for c in cases]
                                 for v, (spec, cases) in placed.items()}
        jobs += [Job(c, spec, fam.groups) for spec, cases in placed.values() for c in cases]
        if fam.reference != "finest":
            jobs.append(Job(base, "analytic", fam.groups))
            family_jobs[fam.name]["reference"] = (base.name, "analytic")
    jobs += frontier.jobs(seed, names, args.quick)
    jobs += chung_ooi.jobs(suite, engines)
    tolerances.check_coverage([r for r in rows if checked(tolerances, r[2])])
    jobs = _unique(jobs)
    return Plan(cases, mass_cases, engines, jobs, tolerances, rows, chosen, family_jobs, tilt_cases,
                _workers(args.workers, len(jobs)), out, args.quick, levelset, ensemble_plan, suite, silo_runs)


def checked(tolerances, engine: str) -> bool:
    """Whether the engine's rows are checked: always for this project's engines, and for another package's
    where the tolerances file names it; else they are info rows."""
    return package(parse_engine(engine)[0]) == "edem" or tolerances.covers(engine)


def _planned_dt(case) -> float:
    """The time step the core will take: the case's own, else the default."""
    return case.dt or default_dt(case)


def _body_steps(case) -> float:
    """Bodies × steps: a case's cost in the core, by which the mass models enter the pool (biggest first)."""
    return len(case.bodies) * case.duration / _planned_dt(case)


def own_reference(tolerances, levelset: str | None, case: str, metric: str) -> str | None:
    """The engine whose own value is the reference of (case, metric), shown rather than checked: yade-levelset
    (``levelset``, its label, when it runs) where the core's tolerance entry takes it as the core's reference,
    else the core where the metric has no closed form and no conservation law; None otherwise."""
    core = tolerances.find(case, metric, "edem")
    if levelset and core is not None and core.reference == "yade-levelset":
        return levelset
    spec = metrics.METRICS[metric]
    return "edem" if spec.exact is None and not spec.closed_form else None


def _unique(jobs: list[Job]) -> list[Job]:
    seen, out = set(), []
    for job in jobs:
        if job.key not in seen:
            seen.add(job.key)
            out.append(job)
    return out


def _translational(case, analytic) -> tuple[object, str]:
    e = families.translational_dashpot_restitution(case, analytic)
    return (families.with_restitution(case, e),
            f"analytic at e' = {e:.4f} (YADE's dashpot, translational mass)")


def _circles(case, analytic) -> tuple[object, str]:
    return families.equal_area_circles(case), REFERENCE_SOURCES["analytic-circle"]


DERIVED = {"analytic-translational": _translational, "analytic-circle": _circles}
"""Analytic references on a derived case: (case, the analytic result on it) -> (derived case, source text)."""


class References:
    """Reference values of a (case, metric): the analytic engine's, the analytic engine's on a derived case
    (at YADE's e', or on the equal-area circles; run here, in this process: it is a closed form), the core's,
    yade-levelset's, or a conservation law's exact value."""

    def __init__(self, cases: dict, measured: dict, outcomes: dict, levelset: str | None = None):
        self.cases, self.measured, self.outcomes, self.levelset = cases, measured, outcomes, levelset
        self.derived: dict[tuple[str, str], tuple[dict, str]] = {}

    def _analytic_derived(self, case_name: str, kind: str) -> tuple[dict, str]:
        if (case_name, kind) not in self.derived:
            outcome = self.outcomes.get((case_name, "analytic"))
            values, source = {}, ""
            if outcome is not None and outcome.status == "ok":
                case = self.cases[case_name]
                shifted, source = DERIVED[kind](case, outcome.result)
                values = metrics.extract(shifted, run_engine("analytic", shifted), metrics.groups_for(case),
                                         closed_form_only=True)
            self.derived[(case_name, kind)] = values, source
        return self.derived[(case_name, kind)]

    def get(self, case: str, metric: str, kind: str | None) -> tuple[float | None, str, str]:
        """(value, source text, origin: "exact", "analytic", "analytic-translational", "analytic-circle",
        "edem" or yade-levelset's label); the value is None, and the text says why, when there is none."""
        spec = metrics.METRICS[metric]
        if kind is None:
            kind = "exact" if spec.exact is not None else "analytic" if spec.closed_form else "edem"
        if kind == "exact":
            return spec.exact, REFERENCE_SOURCES["exact"], kind
        if kind == "yade-levelset":
            value = self.measured.get((case, self.levelset), {}).get(metric)
            if value is not None:
                return value, REFERENCE_SOURCES[kind].format(label=self.levelset), self.levelset
            outcome = self.outcomes.get((case, self.levelset))
            why = "not run" if outcome is None else "no value" if outcome.status == "ok" else outcome.status
            return self._core(case, metric, f"edem (the core; yade-levelset {why})")
        if kind in DERIVED:
            values, source = self._analytic_derived(case, kind)
            if metric in values:
                return values[metric], source, kind
            kind = "analytic"
        if kind == "analytic":
            value = self.measured.get((case, "analytic"), {}).get(metric)
            if value is not None:
                return value, REFERENCE_SOURCES["analytic"], kind
            outcome = self.outcomes.get((case, "analytic"))
            ok = outcome is None or outcome.status == "ok"
            why = "no closed form" if ok else f"analytic {outcome.status}"
            return self._core(case, metric, f"edem (the core; {why})")
        return self._core(case, metric, REFERENCE_SOURCES["edem"])

    def _core(self, case: str, metric: str, source: str) -> tuple[float | None, str, str]:
        value = self.measured.get((case, "edem"), {}).get(metric)
        return value, source if value is not None else f"none ({source}: the core gave no value)", "edem"


def _row(plan, refs, outcomes, measured, case, metric, engine, scale) -> Row:
    tol = plan.tolerances.lookup(case, metric, engine) if checked(plan.tolerances, engine) else None
    unit = metrics.METRICS[metric].unit
    outcome = outcomes[(case, engine)]
    if outcome.status != "ok":
        return Row(case, metric, unit, engine, None, None, "", tol, outcome.status, outcome.message, scale)
    ref, source, origin = refs.get(case, metric, tol and tol.reference)
    value = measured[(case, engine)].get(metric)
    if tol is None:  # another package's engine that the tolerances file does not name: shown, not checked
        return Row(case, metric, unit, engine, value, ref, source, None, "info",
                   f"not checked: another package's engine, not in {plan.tolerances.path.name}", scale)
    if origin == engine:  # the engine is its own reference here: shown, not checked
        return Row(case, metric, unit, engine, value, ref, source, None, "reference", "", scale)
    if ref is None:  # the core did not run or failed (its own rows say so): nothing to compare with
        return Row(case, metric, unit, engine, value, None, source, tol, "info", "no reference", scale)
    if value is None:
        return Row(case, metric, unit, engine, None, ref, source, tol, tol.status or "fail",
                   "not measured (the run shows no such event)", scale)
    return Row(case, metric, unit, engine, value, ref, source, tol, judge(value, ref, tol, scale), "", scale)


def _reference_rows(plan, outcomes, measured) -> list[Row]:
    """The values of the engine that is its own reference (the core, or yade-levelset where the core is
    checked against it): shown, not checked."""
    out = []
    for case in plan.cases:
        for m in metrics.metric_names(case, metrics.groups_for(case)):
            engine = own_reference(plan.tolerances, plan.levelset, case.name, m)
            if engine not in plan.engines:
                continue
            outcome = outcomes[(case.name, engine)]
            value = measured.get((case.name, engine), {}).get(m)
            status = "reference" if outcome.status == "ok" else outcome.status
            source = REFERENCE_SOURCES["edem" if engine == "edem" else "yade-levelset"].format(label=engine)
            out.append(Row(case.name, m, metrics.METRICS[m].unit, engine, value, value, source, None, status,
                           outcome.message))
    return out


def _mass_rows(plan, outcomes) -> list[Row]:
    """Each mass model's metrics in the core, passed or failed by their sanity checks; one row with the run's
    status instead when the run did not succeed."""
    rows = []
    for case in plan.mass_cases:
        outcome = outcomes[(case.name, "edem")]
        if outcome.status != "ok":
            rows.append(Row(case.name, "run", "", "edem", None, None, "the core runs the case", None,
                            outcome.status, outcome.message))
            continue
        rows += [Row(case.name, m["metric"], m["unit"], "edem", m["value"], None, m["check"], None,
                     "pass" if m["passed"] else "fail", m["reason"])
                 for m in mass_models.mass_model_metrics(case, outcome.result)]
    return rows


def _family_results(plan, outcomes, measured, refs) -> list:
    results = []
    for fam in plan.families:
        members = plan.family_jobs[fam.name]
        got = {}
        for value in fam.values:
            keys = members[value]
            status = next((outcomes[k].status for k in keys if outcomes[k].status != "ok"), "ok")
            got[value] = (status, [measured.get(k, {}).get(fam.metric) for k in keys])
        if fam.reference == "finest":
            key = members[fam.reference_value][0]
            ref = measured.get(key, {}).get(fam.metric)
            source = f"{key[1]} at {fam.parameter} = {fam.reference_value:g}"
        else:
            ref, source, _ = refs.get(members["reference"][0], fam.metric, fam.reference)
        results.append(families.evaluate_family(fam, got, ref, source))
    return results


def _claims(plan, measured) -> list[dict]:
    out = []
    present = {c.name for c in plan.cases}
    for claim in families.CLAIMS:
        if not set(claim.cases) <= present:
            continue
        for engine in plan.engines:
            values = {c: measured.get((c, engine), {}) for c in claim.cases}
            holds, detail = families.evaluate_claim(claim, values)
            if parse_engine(engine)[0] in families.CHECKED_CLAIM_ENGINES:
                status = "pass" if holds else "fail" if holds is False else "error"
            else:
                status = "info"
            verdict = {True: "holds", False: "does not hold", None: "not measured"}[holds]
            out.append({"claim": claim.text, "engine": engine, "status": status, "verdict": verdict,
                        "detail": detail})
    return out


def header(plan, outcomes) -> dict:
    """Commit, date, versions, and each case's dt and stiffness."""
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
    cases = []
    for case in plan.cases + plan.mass_cases:
        core = outcomes.get((case.name, "edem"))
        dt = core.result.dt if core is not None and core.status == "ok" else _planned_dt(case)
        cases.append({"case": case.name, "dt": dt, "stiffness": case.contact.stiffness,
                      "restitution": case.contact.restitution, "friction": case.contact.friction,
                      "duration": case.duration})
    return revision() | {
        "date": datetime.now(UTC).isoformat(timespec="seconds"), "python": platform.python_version(),
        "numpy": np.__version__, "pymunk": pymunk_version, "chipmunk": chipmunk, "yade": yade,
        "engines": plan.engines, "quick": plan.quick, "workers": plan.workers, "cases": cases}


def evaluate(plan: Plan, results, scale: float) -> Evaluation:
    """Metrics, rows, mass-model rows, families and claims from the runs' outcomes."""
    outcomes = {o.job.key: o for o in results}
    mass = {c.name for c in plan.mass_cases} | {c.name for ens in plan.ensembles for c in ens.cases} | \
        {p.case.name for p in plan.chung_ooi} | {case.name for _, case, _ in plan.silo}
    measured = {key: metrics.extract(o.job.case, o.result, o.job.groups,
                                     closed_form_only=key[1] == "analytic")
                for key, o in outcomes.items() if o.status == "ok" and key[0] not in mass}
    cases = {o.job.case.name: o.job.case for o in results}
    refs = References(cases, measured, outcomes, plan.levelset)
    rows = [_row(plan, refs, outcomes, measured, *triple, scale) for triple in plan.rows]
    rows += _reference_rows(plan, outcomes, measured)
    order = {(c, m): k for k, (c, m, _) in enumerate(plan.rows)}
    rows.sort(key=lambda r: (order.get((r.case, r.metric), len(order)), r.engine != "edem"))
    curves = None
    if plan.tilt_cases:
        try:
            curves = families.tilt_curves(next(c for c in plan.cases if c.name == families.TILT_CASE),
                                          lambda case: run_engine("analytic", case))
        except EdemError:  # the analytic engine refused a tilt: the rows stand, the plot has no curves
            curves = None
    return Evaluation(plan, outcomes, measured, rows, _mass_rows(plan, outcomes),
                      _family_results(plan, outcomes, measured, refs), _claims(plan, measured), curves,
                      header(plan, outcomes), ensembles.compare(plan.ensembles, outcomes),
                      frontier.evaluate(plan, outcomes, measured, refs),
                      chung_ooi.evaluate(plan.chung_ooi, outcomes, plan.engines, scale) if plan.chung_ooi
                      else None, silo.evaluate(plan.silo, outcomes) if plan.silo else None)


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.6g}"


def failures(ev: Evaluation) -> list[str]:
    """One line per failed check, naming what failed and by how much."""
    lines = []
    for r in ev.rows + ev.suite_rows:
        if r.status in FAILING:
            tol = r.tolerance.describe(r.scale) if r.tolerance else ""
            note = f": {r.message}" if r.message else ""
            lines.append(f"{r.status.upper()} {r.case} {r.metric} [{r.engine}]: value {_fmt(r.value)} "
                         f"{r.unit}, reference {_fmt(r.reference)} ({r.source}), "
                         f"|error| {_fmt(r.abs_error)}, tolerance {tol}{note}")
    for r in ev.mass_rows:
        if r.status in FAILING:
            lines.append(f"{r.status.upper()} {r.case} {r.metric} [{r.engine}]: value {_fmt(r.value)} "
                         f"{r.unit}, sanity check {r.source}: {r.message}")
    for r in ev.ensemble_rows:
        if r.status in FAILING:
            lines.append(f"{r.status.upper()} ensemble {r.case} {r.metric} [{r.engine}]: {r.message}")
    for r in ev.silo_rows:
        if r.status in FAILING:
            lines.append(f"{r.status.upper()} silo {r.case} {r.metric} [{r.engine}]: {r.message}")
    for f in ev.family_results:
        if f.status in FAILING:
            lines.append(f"{f.status.upper()} convergence {f.family.name}: {f.message}")
    for c in ev.claims:
        if c["status"] in FAILING:
            lines.append(f"FAIL claim [{c['engine']}]: {c['claim']}: {c['detail']}")
    return lines


def summary(ev: Evaluation) -> dict[str, int]:
    counts: dict[str, int] = {}
    for status in [r.status for r in ev.rows + ev.mass_rows + ev.ensemble_rows + ev.suite_rows
                   + ev.silo_rows] + \
            [f.status for f in ev.family_results] + [c["status"] for c in ev.claims]:
        counts[status] = counts.get(status, 0) + 1
    return counts


def main(args) -> int:
    """Run ``edem validate`` with parsed ``args``; returns the exit status (bad input raises EdemError)."""
    start = time.perf_counter()
    plan = plan_run(args)
    where = f"Dask at {args.dask_scheduler}" if args.dask_scheduler else f"{plan.workers} workers"
    print(f"edem validate: {len(plan.jobs)} runs ({len(plan.cases)} cases × {len(plan.engines)} engines, "
          f"{len(plan.mass_cases)} mass models, {len(plan.ensembles)} ensembles, {len(plan.families)} "
          f"families, {len(plan.tilt_cases)} tilts, {len(plan.chung_ooi)} Chung & Ooi points, "
          f"{len(plan.silo)} silo runs) on {where}",
          flush=True)
    results = run_jobs(plan.jobs, plan.workers, args.dask_scheduler)
    ev = evaluate(plan, results, args.tolerance_scale)
    ev.header["wall_time_s"] = time.perf_counter() - start
    bad, counts = failures(ev), summary(ev)
    report.write(ev, plan.out, counts, bad, force=args.force)
    if args.update_gold:
        path = gold.update(ev)
        print(f"edem validate: gold rewritten: {path} (previous values beside it)")
    missing = {o.job.engine: o.message for o in ev.outcomes.values() if o.status == "missing"}
    for engine, message in sorted(missing.items()):
        print(f"edem validate: MISSING engine {engine}: {message}"
              f"{'' if args.allow_missing else ' (its rows fail the run; --allow-missing accepts that)'}",
              file=sys.stderr)
    for line in bad:
        print(line, file=sys.stderr)
    print("edem validate: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
          + f" in {ev.header['wall_time_s']:.0f} s -> {plan.out / 'index.md'}")
    return 1 if bad or (missing and not args.allow_missing) else 0
