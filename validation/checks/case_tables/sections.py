"""The case tables' part of the report: the note on the unchecked rows below the verdict, the tangential-
compliance finding, and a section per seed case (its parameters, its metric × engine table, its plots and
animation, and the differences its tolerances expect)."""

from __future__ import annotations

import math

from ... import plots
from ...animate import seed_animations
from ...cells import g, value_cell
from ...document import Cell, Doc
from ...metrics import METRICS

FINDING_CASES = ("drop_ar20_mu05", "drop_ar15_mu05", "launch_ellipse")
"""The friction cases whose first impact tests the core's tangential compliance against yade-levelset."""
FINDING_METRICS = ("impact1_vx", "impact1_vy", "impact1_omega")
BEFORE_LEVELSET = {"info": 162, "reference (the core its own)": 41}
"""The counts of the report before yade-levelset became the core's reference (reports/ of that commit)."""
LATER = ("chung_ooi", "silo")
"""The checks that came after it, whose info rows the note counts apart."""


def note(rows: list, page) -> None:
    """What the unchecked rows are, and why the rest poses stay unchecked."""
    own = sum(r.status == "reference" and r.engine == "edem" for r in rows)
    levelset = sum(r.status == "reference" and r.engine != "edem" for r in rows)
    later = sum(r.status == "info" for check, found in page.found if check.name in LATER
                for r in found.rows)
    doc, info = page.doc, page.counts.get("info", 0)
    doc.p(f"Unchecked rows: info {info}, {later} of them from the Chung & Ooi suite and "
          f"the silo family, which came later (before yade-levelset: {BEFORE_LEVELSET['info']}); "
          f"rows where the core is its own reference {own} (before: "
          f"{BEFORE_LEVELSET['reference (the core its own)']}), yade-levelset's own reference rows "
          f"{levelset}. The core's rest poses of the "
          "drops and of launch_ellipse stay unchecked: the bodies still bounce or rock at the end, so the "
          "pose compounds every impact's difference; launch_rectangle's rest pose is not converged in n in "
          "yade-levelset (it tips onto its end at n = 20 and 40, not at 10 and 80).")


def finding(page) -> None:
    """The friction cases' first impact in the core, yade-levelset and rigid-body theory, from this run."""
    context, measured, doc = page.context, page.results.measured, page.doc
    engines = [e for e in ("edem", context.levelset, "analytic") if e in context.engines]
    rows = [[case, m] + [g(measured.get((case, e), {}).get(m), 5) for e in engines]
            for case in FINDING_CASES for m in FINDING_METRICS if (case, "edem") in measured]
    if not rows or context.levelset is None:
        return
    doc.h(2, "The tangential-compliance finding")
    doc.p("First impact of the friction cases, post-impact vx (m/s), vy (m/s), ω (rad/s). The core's Cundall–"
          "Strack spring (k_t/k_n = 1) takes it tens of % away from rigid Coulomb theory (analytic); "
          "yade-levelset runs the same law on a true ellipse with an unrelated contact algorithm and agrees "
          "with the core within its resolution error in vx and vy. Its |ω⁺| is 0.1–2.2 % larger: YADE "
          "applies the contact force, and takes the contact velocity, at the middle of the overlap, the "
          "core at the deepest point, which shortens the friction force's lever arm by half the overlap "
          "depth (predicted +2.0 %, +0.6 %, −0.1 % from the core's own contact history, "
          "tests/harness/test_explanations.py; checked as the bias of the ω rows).")
    doc.table(["case", "metric"] + engines, rows)


def _parameters(case, hd_case: dict) -> str:
    def pair(v) -> str:
        return f"({g(v[0], 3)}, {g(v[1], 3)})"

    bodies = "; ".join(f"{b.shape.kind}" + (f" a = {g(b.shape.a, 3)} m, b = {g(b.shape.b, 3)} m"
                                             if b.shape.kind != "circle" else f" r = {g(b.shape.a, 3)} m")
                       + f", {g(b.density, 4)} kg/m³, at {pair(b.position)} m, "
                       f"{g(math.degrees(b.angle), 3)}°, v = {pair(b.velocity)} m/s, ω {g(b.spin, 3)} rad/s"
                       for b in case.bodies[:3])
    more = f" (and {len(case.bodies) - 3} more)" if len(case.bodies) > 3 else ""
    return (f"dt {g(hd_case['dt'], 4)} s, k_n {g(hd_case['stiffness'], 3)} N/m per m, e "
            f"{g(hd_case['restitution'], 3)}, μ {g(hd_case['friction'], 3)}, duration "
            f"{g(hd_case['duration'], 3)} s, gravity {tuple(case.gravity)} m/s², {len(case.walls)} wall(s). "
            f"Bodies: {bodies}{more}.")


def _case_table(rows: list, engines: list[str]) -> tuple[list[str], list[list]]:
    """Metric × engine: the expected value once, each engine's value as a :func:`value_cell`."""
    by = {(r.metric, r.engine): r for r in rows}
    shown = [e for e in engines if any(r.engine == e for r in rows)]
    table = []
    for metric in dict.fromkeys(r.metric for r in rows):
        checked = [r for r in rows
                   if r.metric == metric and r.expected is not None and r.status != "reference"]
        expected = Cell(g(checked[0].expected, 5), title=checked[0].source) if checked else "—"
        table.append([metric, METRICS[metric].unit if metric in METRICS else "", expected]
                     + [value_cell(by[(metric, e)]) if (metric, e) in by else "" for e in shown])
    return ["metric", "unit", "reference"] + shown, table


def _expected_differences(rows: list) -> list[str]:
    """The tolerances' reasons for a case's rows, each once with the engines and metrics it covers."""
    reasons: dict[str, dict[str, list[str]]] = {}
    for r in rows:
        if r.tolerance and r.status != "pass":
            reasons.setdefault(r.tolerance.reason, {}).setdefault(r.engine, []).append(r.metric)
    return [", ".join(f"{e} ({', '.join(ms)})" for e, ms in got.items()) + f": {reason}"
            for reason, got in reasons.items()]


def cases(found_rows: list, parameters: dict, page) -> None:
    """A section per seed case."""
    doc, context, results = page.doc, page.context, page.results
    animations = seed_animations(context, results, page.workers, page.plots)
    doc.h(2, "Cases")
    doc.p("Per case: its description and parameters, its checks (metric × engine; the cell's colour is its "
          "status, hover for the reference, the error, the tolerance and its reason), its plots and its "
          "animation (not in --quick), and the differences the tolerances expect, with their reasons.")
    for case in context.seed.values():
        doc.h(3, case.name)
        doc.p(case.description)
        doc.p(_parameters(case, parameters[case.name]))
        rows = [r for r in found_rows if r.case == case.name]
        left, right = Doc(), Doc()
        left.table(*_case_table(rows, context.engines))
        got = results.case_results(case.name)
        if got:
            right.img(plots.trajectories(case, got, page.plots / f"{case.name}_trajectory.png"),
                      f"{case.name} trajectories")
        if case.name in animations:
            right.img(animations[case.name], f"{case.name}: the engines side by side")
        if "edem" in got:
            plots.energy_image(right, case, got["edem"], page.plots)
        doc.columns(left, right)
        expected = _expected_differences(rows)
        if expected:
            doc.p("Expected differences (rows not plainly passing) and their reasons:")
            doc.items(expected)
