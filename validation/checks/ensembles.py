"""The mass models in the reference engines: the pour and the collapse as ensembles over the seeds of the
initial jitter, the same seeds in the core and in a reference, each metric's mean ± standard error
per engine, and a check that the two means agree.

The circles run in ``yade-circle``, the ellipses in ``yade-levelset:RESOLUTION``, both without the per-step
Python hook (:data:`edem_reference.yade_engine.PER_STEP_MAX_BODIES`; the materials carry the dashpots). The
cases are the small copies of :func:`edem_validation.make_mass_cases.ensemble_case` (ENSEMBLE_BODIES bodies):
the 600-grain cases cost about a minute per 0.1 s simulated in yade-levelset. docs/engines/yade-levelset.md
gives the measured costs and the resolution's effect on these metrics.

The check of a metric: |mean_ref − mean_core| ≤ SIGMAS × √(se_core² + se_ref²). No metric needs a stated
tolerance instead: every one agreed within that (docs/engines.md, "Mass models in the references").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..cells import g
from ..check import Check, Found, Planned, failures, message_failure
from ..compare import Row
from ..make_mass_cases import ENSEMBLE_BODIES, ENSEMBLE_SEEDS, ensemble_case
from ..runner import Job
from .mass_models import mass_model_metrics

RESOLUTION = 10
"""yade-levelset's grid steps per semi-minor axis in the ellipse ensembles (docs/engines/yade-levelset.md:
the cost per step and the resolution's effect on the ensemble metrics)."""
REFERENCES = {"circle": "yade-circle", "ellipse": f"yade-levelset:{RESOLUTION}"}
"""The reference engine of each shape's ensembles."""
METRICS = {
    "pour": ("packing fraction of the settled bed", "bed depth"),
    "collapse": ("run-out distance", "normalised run-out (L_f − L_i)/L_i", "final height H_f/H_i",
                 "slope angle of the deposit"),
}
"""The metrics compared, per kind of model (the others are sanity checks of one run, not outcomes)."""
SIGMAS = 3.0
"""Combined standard errors within which the two means must agree."""


@dataclass(frozen=True)
class Ensemble:
    """The seeds of one mass model (``model``, e.g. "pour_ellipses"), each a case, run in the core and in
    ``reference``."""

    model: str
    kind: str
    reference: str
    cases: tuple

    @property
    def engines(self) -> tuple[str, str]:
        return "edem", self.reference


@dataclass
class Comparison:
    """One metric of one ensemble: the per-seed values of each engine (None where a run gave none) and the
    check's row (``value`` the reference's mean, ``reference`` the core's)."""

    model: str
    metric: str
    values: dict  # engine -> [value per seed]
    row: Row


def plan(mass_cases, engine_names) -> list[Ensemble]:
    """The ensembles of the selected mass models (which run only with the core) whose reference engine is
    among ``engine_names`` (the engines' names, without resolutions)."""
    out = []
    for case in mass_cases:
        kind, _, rest = case.name.partition("_")
        shape = rest.removesuffix("s")
        reference = REFERENCES.get(shape)
        if kind in METRICS and reference and reference.split(":")[0] in engine_names:
            cases = tuple(ensemble_case(kind, shape, seed) for seed in ENSEMBLE_SEEDS)
            out.append(Ensemble(case.name, kind, reference, cases))
    return out


def jobs(ensembles: list[Ensemble]) -> list[Job]:
    """Every seed in every engine of each ensemble, yade-levelset's first: about 30 times the core's cost per
    body-step (docs/engines/yade-levelset.md), they enter the pool before everything else."""
    out = [Job(case, engine, ()) for ens in ensembles for engine in ens.engines for case in ens.cases]
    return sorted(out, key=lambda job: not job.spec.startswith("yade-levelset"))


def mean_se(values) -> tuple[float, float]:
    """(mean, standard error of the mean s/√n, s with n − 1)."""
    x = np.asarray(values, dtype=float)
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(len(x)))


def agreement(core, reference) -> tuple[bool, float, float]:
    """(the means agree within SIGMAS combined standard errors, mean_ref − mean_core, the combined standard
    error √(se_core² + se_ref²))."""
    (mc, sc), (mr, sr) = mean_se(core), mean_se(reference)
    combined = math.hypot(sc, sr)
    diff = mr - mc
    return abs(diff) <= SIGMAS * combined, diff, combined


def describe(values) -> str:
    """"mean ± s.e." of the values."""
    mean, se = mean_se(values)
    return f"{mean:.4g} ± {se:.2g}"


def compare(ensembles: list[Ensemble], outcomes: dict) -> list[Comparison]:
    """Each ensemble's metrics from the runs' ``outcomes`` ((case name, engine) -> Outcome), checked."""
    out = []
    for ens in ensembles:
        measured, failed = {}, []
        for engine in ens.engines:
            for case in ens.cases:
                outcome = outcomes[(case.name, engine)]
                if outcome.status == "ok":
                    measured[(case.name, engine)] = {m["metric"]: m for m in
                                                     mass_model_metrics(case, outcome.result)}
                else:
                    failed.append(f"{case.name} [{engine}] {outcome.status}: {outcome.message}")
        units = {name: m["unit"] for metrics in measured.values() for name, m in metrics.items()}
        for metric in METRICS[ens.kind]:
            values = {e: [measured.get((c.name, e), {}).get(metric, {}).get("value") for c in ens.cases]
                      for e in ens.engines}
            row = _check(ens, metric, units.get(metric, ""), values, failed)
            out.append(Comparison(ens.model, metric, values, row))
    return out


def _check(ens: Ensemble, metric: str, unit: str, values: dict, failed: list[str]) -> Row:
    core, ref = values["edem"], values[ens.reference]
    source = f"edem (the core), the mean of {len(ens.cases)} seeds"
    if failed or None in core + ref or any(not math.isfinite(v) for v in core + ref):
        why = "; ".join(failed) or "a run gave no value"
        return Row(ens.model, metric, unit, ens.reference, None, None, source, None, "error", why)
    holds, diff, combined = agreement(core, ref)
    within = f"{'within' if holds else 'beyond'} {SIGMAS:g} combined s.e. ({SIGMAS * combined:.3g})"
    message = (f"core {describe(core)}, {ens.reference} {describe(ref)} ({len(core)} seeds each); difference "
               f"{diff:+.3g}, {within}")
    return Row(ens.model, metric, unit, ens.reference, mean_se(ref)[0], mean_se(core)[0], source, None,
               "pass" if holds else "fail", message)


HEADING = "Mass models in the references: ensembles"


class Ensembles(Check):
    """Not in ``--quick``; its rows are in its section and results.csv."""

    name = "ensembles"
    priority = 2
    listed = False

    def plan(self, context):
        ensembles = [] if context.quick else plan(context.mass, context.names)
        return Planned(jobs(ensembles), ensembles, f"{len(ensembles)} ensembles")

    def evaluate(self, planned, results):
        comparisons = compare(planned.data, results.outcomes)
        rows = [c.row for c in comparisons]
        return Found(rows, failures=failures(rows, HEADING, message_failure("ensemble")), data=comparisons)

    def section(self, found, page):
        if found.data:
            _section(found.data, page.doc)


def _section(comparisons: list, doc) -> None:
    """Each metric's mean ± standard error per engine, the check of the means, and the values per seed."""
    doc.h(2, HEADING)
    doc.p(f"Small copies of the pour and the collapse ({ENSEMBLE_BODIES} bodies), one case per seed of the "
          f"initial jitter (sizes, aspect ratios, angles; seeds {', '.join(map(str, ENSEMBLE_SEEDS))}), the "
          "same seeds in the core and in the reference: yade-circle for the circles, yade-levelset for the "
          "ellipses, both without the per-step Python hook (the materials carry the dashpots: "
          f"docs/engines/yade.md). The check: the means agree within {SIGMAS:g} combined standard "
          "errors √(se_core² + se_ref²).")
    rows = []
    for c in comparisons:
        r = c.row
        core, ref, spread, diff = "—", "—", None, None
        if r.value is not None:
            core, ref = describe(c.values["edem"]), describe(c.values[r.engine])
            _, diff, combined = agreement(c.values["edem"], c.values[r.engine])
            spread = SIGMAS * combined
        rows.append([c.model, c.metric, r.unit, core, r.engine, ref, g(diff, 3), g(spread, 3), r.status,
                     r.message])
    doc.table(["model", "metric", "unit", "core (mean ± s.e.)", "reference", "reference (mean ± s.e.)",
               "difference", f"{SIGMAS:g} combined s.e.", "status", "note"], rows)
    doc.table(["model", "metric", "engine"] + [f"seed {s}" for s in ENSEMBLE_SEEDS],
              [[c.model, c.metric, e] + [g(v, 5) for v in values]
               for c in comparisons for e, values in c.values.items()])


CHECK = Ensembles()
