"""Chung & Ooi's impact suite (Granular Matter 13:643, 2011: "Benchmark tests for verifying discrete element
modelling codes at particle impact level"), Tests 1–8 mapped to 2D discs and the project's linear law.

Each test is a few *points*: one small case (a disc on the infinite floor y = 0, or two discs; gravity off),
run in every engine that can run it (:mod:`.cases`), and checks of what the engine measured (:mod:`.measure`)
against a named reference (:mod:`.theory`), within a tolerance with its reason (:mod:`.tolerances`):

* ``closed form``: the force-clipped linear spring–dashpot of the contact's reduced mass (docs/theory.md):
  overlap x(t) in closed form, the impact's end where the overlap returns to zero (the force ends earlier,
  at k x + c x' = 0; the bodies then separate at constant speed), the largest overlap where x' = 0;
* ``ODE``: the whole contact (normal spring–dashpot, Cundall–Strack tangential spring with its Coulomb cap,
  the discs' spins) integrated by scipy's ``solve_ivp`` (DOP853, rtol 1e-11) with the stick/slide switches
  as events, in global coordinates, the contact frame turning with the line of centres. Written in
  :mod:`.theory` from the law's definition (edem/_forces.py's docstring), not from the core's code: the
  core's law has the same definition, so this is the reference of the same-law engines (edem, yade-circle);
* ``rigid theory``: a rigid impact of discs with Newton restitution e and Coulomb friction μ (discs: the
  normal and tangential impulses decouple, so Newton, Poisson and Stronge agree). The reference of the
  impulse engines (pymunk, analytic); the core's too where the contact slides throughout, where the
  tangential spring's compliance does not matter (|u_t| > 3 μ (1 + e) |u_n| for a disc on a wall or two
  equal discs).

Normalisation (Maw, Barber & Fawcett; Thornton's form, as in Chung & Ooi's figures): Ψ1 = 2 u_t⁻/(μ(1+e)
|u_n⁻|), Ψ2 = 2 u_t⁺/(μ(1+e)|u_n⁻|) (u_t: the contact point's tangential velocity, before and after), the
normalised spin Ω = ω⁺R/(μ(1+e)|u_n⁻|) (clockwise positive: the rolling sense of a disc sliding in +x). For a
disc (I = m R²/2) on a rigid wall, rigid theory gives Ψ2 = 0 and Ω = Ψ1/3 up to Ψ1 = 6, then Ψ2 = Ψ1 − 6 and
Ω = 2 (a sphere's limit is Ψ1 = 7).

Stiffness: k_n (N/m per m) is the plane-strain effective modulus E* = 1/Σ((1 − ν²)/E) of the materials in
contact (a rigid wall adds nothing), the order of a 2D line contact's stiffness (which has no linear
closed form: δ ∝ F ln(1/F)); the normalised results do not depend on it. k_t/k_n = 1 (the project's
default). dt = T_c/200 with T_c = π/ω_max (edem.contact_time), sampled every step.
"""

from __future__ import annotations

import fnmatch
import functools
import math
from dataclasses import dataclass

from edem import engine_label, parse_engine

from ...cells import g, value_cell
from ...check import Check, Found, Planned, failures
from ...compare import Row, judge
from ...runner import Job
from . import cases, curves, plots
from .cases import ENGINES, SAME_LAW, TEST4
from .measure import METRICS, measure, psi1
from .theory import peak_spin, sliding_limit_deg, theory_of
from .tolerances import RIGID_SOURCE, SOURCES, checks

HEADING = "Chung & Ooi impact suite"


@functools.cache
def points(quick: bool = False) -> tuple:
    """The suite's points (:func:`.cases.points`), made once per process."""
    return tuple(cases.points(quick))


@dataclass
class Suite:
    """The suite's evaluation: its rows, and per point every engine's measurements."""

    points: list
    rows: list
    measured: dict  # (case name, engine) -> {metric: value}
    engines: list


def jobs(points_: list, engines: list[str]) -> list[Job]:
    """Every point in every chosen engine that runs the suite."""
    return [Job(p.case, e, ()) for p in points_ for e in engines if parse_engine(e)[0] in ENGINES]


def _row(name: str, engine: str, outcome, got: dict, check: tuple, expected, scale: float) -> Row:
    """The row of one check (metric, source, tolerance, note) of ``engine``'s run on a point."""
    metric, source, tolerance, note = check
    unit, label = METRICS[metric][0], SOURCES[source]
    shown = f"{metric} (rigid)" if note == "sliding throughout" else metric
    if outcome.status != "ok":
        return Row(name, shown, unit, engine, None, expected, label, tolerance, outcome.status,
                   outcome.message, scale)
    if tolerance is None:
        return Row(name, shown, unit, engine, got.get(metric), expected, label, None, "not comparable", note,
                   scale)
    if metric not in got:
        return Row(name, shown, unit, engine, None, expected, label, tolerance, "fail",
                   "not measured (the run shows no such contact)", scale)
    status = judge(got[metric], expected, tolerance, scale)
    return Row(name, shown, unit, engine, got[metric], expected, label, tolerance, status, note, scale)


def evaluate(points_: list, outcomes: dict, engines: list[str], tolerance_scale: float = 1.0) -> Suite:
    """The suite's rows from the runs' ``outcomes`` ((case name, engine label) -> Outcome). A missing engine
    or a refused run is a row of that status for every check, never a pass."""
    labels = [engine_label(*parse_engine(e)) for e in engines if parse_engine(e)[0] in ENGINES]
    rows, measured = [], {}
    for point in points_:
        name = point.case.name
        expected = theory_of(point)
        for engine in labels:
            outcome = outcomes.get((name, engine))
            if outcome is None:
                continue
            got = measure(point.case, outcome.result) if outcome.status == "ok" else {}
            measured[(name, engine)] = got
            for check in checks(point, parse_engine(engine)[0], expected):
                rows.append(_row(name, engine, outcome, got, check, expected.values[check[1]].get(check[0]),
                                 tolerance_scale))
    return Suite(list(points_), rows, measured, labels)


def _figures(suite: Suite) -> dict:
    """The theory's curves and the engines' points of the suite's plots: Tests 4–6 normalised and Test 4
    against θ (with more than two of their points), Test 3 against e (more than two), the durations of the
    impulse engines left out (not comparable)."""
    out = {}
    if len([p for p in suite.points if p.test in (4, 5)]) > 2:
        out["oblique"] = (curves.oblique_curves(),
                          curves.measured_points(suite, (4, 5), "psi1", lambda p: psi1(p.case)))
        out["test4"] = (curves.test4_curves(), curves.measured_points(suite, (4,), "theta", lambda p: p.x))
    if sum(p.test == 3 for p in suite.points) > 2:
        curve = curves.restitution_curve()
        measured = curves.measured_points(suite, (3,), "e", lambda p: p.x)
        for engine, data in measured.items():  # the impulse engines' durations are not comparable: not drawn
            same = engine.split(":")[0] in SAME_LAW
            data["duration"] = data["duration"] / curve["elastic"] if same else data["duration"] * math.nan
        out["restitution"] = (curve, measured)
    return out


def _suite_table(rows: list, engines: list[str]) -> tuple[list[str], list[list]]:
    """Case and metric × engine, with the same-law expected value (closed form or ODE) and rigid theory."""
    by = {(r.case, r.metric, r.engine): r for r in rows}
    shown = [e for e in engines if any(r.engine == e for r in rows)]
    table = []
    for case, metric in dict.fromkeys((r.case, r.metric) for r in rows):
        got = [r for r in rows if (r.case, r.metric) == (case, metric)]
        same = next((r for r in got if r.source != RIGID_SOURCE), None)
        rigid = next((r for r in got if r.source == RIGID_SOURCE), None)
        table.append([case, metric, got[0].unit, g(same.expected, 6) if same else "—",
                      g(rigid.expected, 6) if rigid else "—"]
                     + [value_cell(by[(case, metric, e)]) if (case, metric, e) in by else "" for e in shown])
    return ["case", "metric", "unit", "closed form / ODE", "rigid theory"] + shown, table


class ChungOoi(Check):
    name = "chung_ooi"

    def makes(self, pattern, quick):
        return any(fnmatch.fnmatchcase(p.case.name, pattern) for p in points(quick))

    def plan(self, context):
        chosen = [p for p in points(context.quick) if fnmatch.fnmatchcase(p.case.name, context.pattern)]
        return Planned(jobs(chosen, context.engines), chosen, f"{len(chosen)} Chung & Ooi points")

    def evaluate(self, planned, results):
        if not planned.data:
            return Found()
        suite = evaluate(planned.data, results.outcomes, results.context.engines, results.scale)
        return Found(suite.rows, failures=failures(suite.rows, HEADING), matrix={HEADING: suite.rows},
                     data={"suite": suite, "figures": _figures(suite)})

    def section(self, found, page):
        if found.data is not None:
            _section(found.data["suite"], found.data["figures"], page)


def _section(suite: Suite, figures: dict, page) -> None:
    """The mapping, the Test 4 closed forms, a table per test, their plots and the tolerances' reasons."""
    doc = page.doc
    t4 = TEST4
    limit = sliding_limit_deg(t4["mu"], t4["e"])
    peak = peak_spin(t4["R"], t4["V"], t4["mu"], t4["e"])
    doc.h(2, HEADING)
    doc.p("Chung & Ooi (Granular Matter 13:643, 2011), Tests 1–8 at particle-impact level, mapped to 2D "
          "discs (I = mR²/2) and the project's linear law (k_n = the plane-strain E* of the materials, "
          "k_t/k_n = 1, dt = T_c/200, gravity off; docs/chung_ooi.md). References: the force-clipped "
          "spring–dashpot's closed form (normal tests), an independent solve_ivp integration of the same law "
          "(the ODE: the same-law engines edem and yade-circle), rigid-body theory (the impulse engines "
          "pymunk and analytic; the core too where it slides throughout). Every tolerance has its reason in "
          "the cell's tooltip; a velocity's is a fraction of the impact's scale (|u_n⁻|, |u_n⁻|/R, ...).")
    doc.p(f"Test 4's closed forms (R = {t4['R'] * 1e3:g} mm, V = {t4['V']:g} m/s, μ = {t4['mu']:g}, "
          f"e = {t4['e']:g}): a rigid disc slides throughout for tan θ > 3μ(1 + e), θ > {limit:.2f}°; the "
          f"largest rigid spin, at that angle, is 2μ(1 + e)V cos θ/R = {peak:.1f} rad/s (a sphere's limit "
          "would be tan θ > 3.5μ(1 + e)).")
    if page.context.quick:
        doc.p("--quick: Test 1 and two Test 4 angles (one sticking, one sliding) only.")
    for test in dict.fromkeys(p.test for p in suite.points):
        names = {p.case.name for p in suite.points if p.test == test}
        title = next(p.title for p in suite.points if p.test == test)
        doc.h(3, f"Test {test}")
        doc.p(title + ".")
        doc.table(*_suite_table([r for r in suite.rows if r.case in names], suite.engines))
    if "oblique" in figures:
        doc.img(plots.oblique(*figures["oblique"], page.plots / "chung_ooi_normalised.png"),
                "Chung & Ooi normalised")
        doc.img(plots.test4(*figures["test4"], limit, page.plots / "chung_ooi_test4.png"),
                "Chung & Ooi Test 4")
    if "restitution" in figures:
        doc.img(plots.restitution(*figures["restitution"], page.plots / "chung_ooi_restitution.png"),
                "Chung & Ooi Test 3")
    reasons: dict[tuple[str, str], list[str]] = {}
    for r in suite.rows:
        if r.tolerance:
            reasons.setdefault((r.engine, r.tolerance.reason), []).append(r.metric)
    doc.p("The tolerances' reasons, per engine (the metrics each covers):")
    doc.items([f"{engine} ({', '.join(dict.fromkeys(ms))}): {reason}"
               for (engine, reason), ms in reasons.items()])


CHECK = ChungOoi()
