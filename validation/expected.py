"""The expected value of a check of a (case, metric): the analytic engine's closed form, the analytic engine's
on a derived case (at YADE's e', or on the equal-area circles; run here, in this process: it is a closed
form), a conservation law's exact value, the core's, or yade-levelset's (the core's law on true shapes), as
the tolerance entry's ``reference`` or the metric's kind chooses it. The case tables, the convergence
families and the frontier look their expected values up here.
"""

from __future__ import annotations

from edem import run_engine

from . import derived, metrics

SOURCES = {
    "analytic": "analytic (rigid-body impact theory)",
    "analytic-circle": "analytic on the equal-area circles (yade-circle's shape-blind model)",
    "edem": "edem (the core)",
    "exact": "exact (conservation law)",
    "yade-levelset": "{label} (true-shape level sets, the core's law)",
}
"""The text of each source of an expected value, as the report's rows name it."""


def _translational(case, analytic) -> tuple[object, str]:
    e = derived.translational_dashpot_restitution(case, analytic)
    return (derived.with_restitution(case, e),
            f"analytic at e' = {e:.4f} (YADE's dashpot, translational mass)")


def _circles(case, analytic) -> tuple[object, str]:
    return derived.equal_area_circles(case), SOURCES["analytic-circle"]


DERIVED = {"analytic-translational": _translational, "analytic-circle": _circles}
"""Analytic expected values on a derived case: (case, the analytic result on it) -> (derived case, source
text)."""


class Expected:
    """Expected values of a (case, metric) from the runs' ``measured`` metrics and ``outcomes`` (both keyed
    (case name, engine label)); ``cases``: case name -> case, for the derived cases; ``levelset``: the label
    of the yade-levelset engine when it runs."""

    def __init__(self, cases: dict, measured: dict, outcomes: dict, levelset: str | None = None):
        self.cases, self.measured, self.outcomes, self.levelset = cases, measured, outcomes, levelset
        self.cache: dict[tuple[str, str], tuple[dict, str]] = {}

    def _analytic_derived(self, case_name: str, kind: str) -> tuple[dict, str]:
        if (case_name, kind) not in self.cache:
            outcome = self.outcomes.get((case_name, "analytic"))
            values, source = {}, ""
            if outcome is not None and outcome.status == "ok":
                case = self.cases[case_name]
                shifted, source = DERIVED[kind](case, outcome.result)
                values = metrics.extract(shifted, run_engine("analytic", shifted), metrics.groups_for(case),
                                         closed_form_only=True)
            self.cache[(case_name, kind)] = values, source
        return self.cache[(case_name, kind)]

    def get(self, case: str, metric: str, kind: str | None) -> tuple[float | None, str, str]:
        """(value, source text, origin: "exact", "analytic", "analytic-translational", "analytic-circle",
        "edem" or yade-levelset's label); the value is None, and the text says why, when there is none."""
        spec = metrics.METRICS[metric]
        if kind is None:
            kind = "exact" if spec.exact is not None else "analytic" if spec.closed_form else "edem"
        if kind == "exact":
            return spec.exact, SOURCES["exact"], kind
        if kind == "yade-levelset":
            value = self.measured.get((case, self.levelset), {}).get(metric)
            if value is not None:
                return value, SOURCES[kind].format(label=self.levelset), self.levelset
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
                return value, SOURCES["analytic"], kind
            outcome = self.outcomes.get((case, "analytic"))
            ok = outcome is None or outcome.status == "ok"
            why = "no closed form" if ok else f"analytic {outcome.status}"
            return self._core(case, metric, f"edem (the core; {why})")
        return self._core(case, metric, SOURCES["edem"])

    def _core(self, case: str, metric: str, source: str) -> tuple[float | None, str, str]:
        value = self.measured.get((case, "edem"), {}).get(metric)
        return value, source if value is not None else f"none ({source}: the core gave no value)", "edem"
