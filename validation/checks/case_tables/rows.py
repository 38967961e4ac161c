"""The rows of the case tables: one per (case, metric, engine), the engine's value against the expected value
within the tolerance of ``validation/tolerances.toml``; and the rows of the engine that is its own reference
(shown, not checked)."""

from __future__ import annotations

from edem import engine_package, parse_engine

from ... import metrics
from ...compare import Row, judge
from ...expected import SOURCES


def checked(tolerances, engine: str) -> bool:
    """Whether the engine's rows are checked: always for this project's engines, and for another package's
    where the tolerances file names it; else they are info rows."""
    return engine_package(parse_engine(engine)[0]) == "edem" or tolerances.covers(engine)


def own_reference(tolerances, levelset: str | None, case: str, metric: str) -> str | None:
    """The engine whose own value is the expected value of (case, metric), shown rather than checked:
    yade-levelset (``levelset``, its label, when it runs) where the core's tolerance entry takes it as the
    core's reference, else the core where the metric has no closed form and no conservation law; None
    otherwise."""
    core = tolerances.find(case, metric, "edem")
    if levelset and core is not None and core.reference == "yade-levelset":
        return levelset
    spec = metrics.METRICS[metric]
    return "edem" if spec.exact is None and not spec.closed_form else None


def triples(case, context) -> list[tuple]:
    """(case, metric, engine) of every check of a seed case: each metric of its groups in every engine but
    the analytic one and the metric's own reference."""
    names = metrics.metric_names(case, metrics.groups_for(case))
    return [(case.name, m, e) for m in names for e in context.engines
            if e != "analytic" and e != own_reference(context.tolerances, context.levelset, case.name, m)]


def row(results, case: str, metric: str, engine: str) -> Row:
    """The check of ``engine``'s value of ``metric`` on ``case``."""
    scale, measured, tolerances = results.scale, results.measured, results.context.tolerances
    tol = tolerances.lookup(case, metric, engine) if checked(tolerances, engine) else None
    unit = metrics.METRICS[metric].unit
    outcome = results.outcomes[(case, engine)]
    if outcome.status != "ok":
        return Row(case, metric, unit, engine, None, None, "", tol, outcome.status, outcome.message, scale)
    expected, source, origin = results.expected.get(case, metric, tol and tol.reference)
    value = measured[(case, engine)].get(metric)
    if tol is None:  # another package's engine that the tolerances file does not name: shown, not checked
        return Row(case, metric, unit, engine, value, expected, source, None, "info",
                   f"not checked: another package's engine, not in {tolerances.path.name}", scale)
    if origin == engine:  # the engine is its own reference here: shown, not checked
        return Row(case, metric, unit, engine, value, expected, source, None, "reference", "", scale)
    if expected is None:  # the core did not run or failed (its own rows say so): nothing to compare with
        return Row(case, metric, unit, engine, value, None, source, tol, "info", "no reference", scale)
    if value is None:
        return Row(case, metric, unit, engine, None, expected, source, tol, tol.status or "fail",
                   "not measured (the run shows no such event)", scale)
    status = judge(value, expected, tol, scale)
    return Row(case, metric, unit, engine, value, expected, source, tol, status, "", scale)


def reference_rows(cases, results) -> list[Row]:
    """The values of the engine that is its own reference (the core, or yade-levelset where the core is
    checked against it): shown, not checked."""
    context, out = results.context, []
    for case in cases:
        for m in metrics.metric_names(case, metrics.groups_for(case)):
            engine = own_reference(context.tolerances, context.levelset, case.name, m)
            if engine not in context.engines:
                continue
            outcome = results.outcomes[(case.name, engine)]
            value = results.measured.get((case.name, engine), {}).get(m)
            status = "reference" if outcome.status == "ok" else outcome.status
            source = SOURCES["edem" if engine == "edem" else "yade-levelset"].format(label=engine)
            out.append(Row(case.name, m, metrics.METRICS[m].unit, engine, value, value, source, None, status,
                           outcome.message))
    return out
