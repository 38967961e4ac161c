"""The case tables: every seed case (``validation/cases/``, :data:`edem_validation.catalog.SEED_CASES`) in
every engine, each of its metrics (:mod:`edem_validation.metrics`) checked against its expected value
(:mod:`edem_validation.expected`) within the tolerance of ``validation/tolerances.toml`` (or the file of
``--tolerances``), and the tilt sweep (:mod:`.tilt`) under the same file; the core's metrics on the seed cases
are its gold values (:mod:`.gold`). Report: the unchecked rows' note, the tangential-compliance finding, a
section per case (:mod:`.sections`) and the tilt sweep's.
"""

from __future__ import annotations

from ...catalog import planned_dt
from ...check import Check, Found, Planned, failures
from ...metrics import groups_for
from ...runner import Job
from . import gold, rows, sections, tilt


class CaseTables(Check):
    name = "case_tables"

    def plan(self, context):
        """Every seed case in every engine and its checks, then the tilt sweep's; every check's tolerance
        looked up now, so that a gap in the file fails before anything runs."""
        jobs, checks = [], []
        for case in context.seed.values():
            groups = groups_for(case)
            jobs += [Job(case, e, groups) for e in context.engines]
            checks += rows.triples(case, context)
        tilted, tilt_jobs, tilt_checks = tilt.plan(context)
        checks += tilt_checks
        context.tolerances.check_coverage([t for t in checks if rows.checked(context.tolerances, t[2])])
        summary = f"{len(context.seed)} cases × {len(context.engines)} engines, {len(tilted)} tilts"
        return Planned(jobs + tilt_jobs, {"checks": checks, "tilted": tilted}, summary)

    def evaluate(self, planned, results):
        checks, tilted, context = planned.data["checks"], planned.data["tilted"], results.context
        found = [rows.row(results, *triple) for triple in checks]
        found += rows.reference_rows(context.seed.values(), results)
        order = {(c, m): k for k, (c, m, _) in enumerate(checks)}
        found.sort(key=lambda r: (order.get((r.case, r.metric), len(order)), r.engine != "edem"))
        names = {c.name for c in tilted}
        matrix = {name: [r for r in found if r.case == name] for name in context.seed}
        if tilted:
            matrix[tilt.HEADING] = [r for r in found if r.case in names]
        sweep = tilt.evaluate(tilted, context.seed[tilt.TILT_CASE], results.measured) if tilted else None
        core = {name: results.measured[(name, "edem")] for name in context.seed
                if (name, "edem") in results.measured}
        return Found(found, failures=failures(found, lambda r: tilt.HEADING if r.case in names else r.case),
                     matrix=matrix, data={"sweep": sweep, "parameters": self._parameters(context, results),
                                          "core": core, "complete": len(core) == len(context.seed)})

    @staticmethod
    def _parameters(context, results) -> dict:
        """Each seed case's dt (the core's, else the one it would take), stiffness, restitution, friction
        and duration."""
        out = {}
        for case in context.seed.values():
            core = results.outcomes.get((case.name, "edem"))
            dt = core.result.dt if core is not None and core.status == "ok" else planned_dt(case)
            out[case.name] = {"dt": dt, "stiffness": case.contact.stiffness,
                              "restitution": case.contact.restitution, "friction": case.contact.friction,
                              "duration": case.duration}
        return out

    def note(self, found, page):
        sections.note(found.rows, page)

    def section(self, found, page):
        sections.finding(page)
        sections.cases(found.rows, found.data["parameters"], page)
        if found.data["sweep"] is not None:
            tilt.section(found.data["sweep"], found.rows, page)

    def update_gold(self, found, header):
        """The core's metrics on every seed case; RuntimeError if it did not run one."""
        if not found.data["complete"]:
            raise RuntimeError("the core did not run every seed case: gold left unchanged")
        return gold.update(found.data["core"], header)


CHECK = CaseTables()
