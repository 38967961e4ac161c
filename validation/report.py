"""The report of ``edem validate``: ``index.md``, a self-contained ``index.html`` (plots embedded as
base64 PNG), ``results.csv`` (every per-case check; a mass-model row has its sanity check as the source and
its reason as the message), ``claims.csv``, ``convergence.csv`` and ``plots/``.

Everything is written into a temporary folder beside the target, which replaces it only once complete
(:func:`edem.safety.staged`): an interrupted run leaves the previous report as it was, and a folder that
edem did not write is never replaced. Folders of other commands inside the target (``bench/``) are carried
over.
"""

from __future__ import annotations

import csv
import math
import shutil
from pathlib import Path

from edem.safety import staged

from . import animate, chung_ooi, ensembles, families, frontier, plots, silo
from .document import STATUSES, Cell, Doc, slug
from .make_mass_cases import ENSEMBLE_BODIES, ENSEMBLE_SEEDS
from .metrics import METRICS
from .revision import revision_text

PRESERVED = ("bench",)
"""Sub-folders of the report folder that belong to other commands (``edem bench``) and are carried over as
they are (copied into the new report before it replaces the old)."""
STATUS_ORDER = STATUSES[:9]
"""The statuses of a check, in the order the counts are listed (document.STATUSES adds the claims')."""
FINDING_CASES = ("drop_ar20_mu05", "drop_ar15_mu05", "launch_ellipse")
"""The friction cases whose first impact tests the core's tangential compliance against yade-levelset."""
FINDING_METRICS = ("impact1_vx", "impact1_vy", "impact1_omega")
BEFORE_LEVELSET = {"info": 162, "reference (the core its own)": 41}
"""The counts of the report before yade-levelset became the core's reference (reports/ of that commit)."""
SHAPE_EFFECT = ("packing fraction of the settled bed", "run-out distance",
                "normalised run-out (L_f − L_i)/L_i", "slope angle of the deposit")
"""The mass-model metrics compared between a ``*_ellipses`` case and its ``*_circles`` twin."""


def _g(v, digits: int = 6) -> str:
    return "—" if v is None else f"{v:.{digits}g}"


def _pct(v) -> str:
    return "—" if v is None else f"{v:+.2%}"


# --- content -------------------------------------------------------------------------------------------

ROW_HEAD = ["metric", "unit", "engine", "reference", "source", "value", "abs error", "rel error", "tolerance",
            "status", "reason / note"]


def _row_cells(r) -> list[str]:
    tol = r.tolerance.describe(r.scale) if r.tolerance else ""
    note = r.tolerance.reason if r.tolerance else ""
    if r.message:
        note = f"{r.message}; {note}"
    return [r.metric, r.unit, r.engine, _g(r.reference), r.source, _g(r.value), _g(r.abs_error, 3),
            _pct(r.rel_error), tol, r.status, note]


def _unchecked(doc: Doc, ev, counts: dict):
    """What the unchecked rows are, and why the rest poses stay unchecked."""
    own = sum(r.status == "reference" and r.engine == "edem" for r in ev.rows)
    levelset = sum(r.status == "reference" and r.engine != "edem" for r in ev.rows)
    later = sum(r.status == "info" for r in ev.suite_rows + ev.silo_rows)
    doc.p(f"Unchecked rows: info {counts.get('info', 0)}, {later} of them from the Chung & Ooi suite and the "
          f"silo family, which came later (before yade-levelset: {BEFORE_LEVELSET['info']}); "
          f"rows where the core is its own reference {own} (before: "
          f"{BEFORE_LEVELSET['reference (the core its own)']}), yade-levelset's own reference rows "
          f"{levelset}. The core's rest poses of the "
          "drops and of launch_ellipse stay unchecked: the bodies still bounce or rock at the end, so the "
          "pose compounds every impact's difference; launch_rectangle's rest pose is not converged in n in "
          "yade-levelset (it tips onto its end at n = 20 and 40, not at 10 and 80).")


def _runs(doc: Doc, ev):
    doc.h(2, "Runs")
    rows = []
    for (case, engine), o in sorted(ev.outcomes.items()):
        r = o.result
        rows.append([case, engine, o.status, str(r.steps) if r else "—", _g(r.dt, 4) if r else "—",
                     f"{o.wall_time_s:.2f}", f"{frontier.cpu_seconds(o):.3g}" if r else "—", o.message])
    doc.p("wall: the job in its pool worker; CPU: the engine's own process (YADE's time loop in its "
          "subprocess, else the pool worker's).")
    doc.table(["case", "engine", "status", "steps", "dt (s)", "wall (s)", "CPU (s)", "message"], rows)


def _energy(doc: Doc, case, result, plot_dir: Path):
    """The core's energy history of ``case``, when its run recorded one."""
    if result.energy is not None:
        doc.img(plots.energy(case, result, plot_dir / f"{case.name}_energy.png"), f"{case.name} energy")


def _shape_effect(doc: Doc, rows):
    """Ellipses against circles, side by side, for every mass model run with both."""
    values = {(r.case, r.metric): r for r in rows}
    table = []
    for (case, metric), e in values.items():
        c = values.get((case.removesuffix("_ellipses") + "_circles", metric))
        if case.endswith("_ellipses") and metric in SHAPE_EFFECT and c is not None:
            ratio = e.value / c.value if c.value else None
            table.append([case.removesuffix("_ellipses"), metric, e.unit, _g(e.value, 4), _g(c.value, 4),
                          _g(ratio, 3)])
    if table:
        doc.p("The shape effect: the same model with polydisperse ellipses and with circles.")
        doc.table(["model", "metric", "unit", "ellipses", "circles", "ellipses / circles"], table)


def _mass_models(doc: Doc, ev, plot_dir: Path):
    if not ev.plan.mass_cases:
        return
    doc.h(2, "Mass models")
    doc.p("Hundreds of bodies in the core only; each metric passes or fails its sanity check (a physical "
          "expectation, not a reference value), and a failed check fails the run. These flows are chaotic: "
          "a change at round-off level moves their outcome. Measured: the kernels' contact routine changed "
          "between two runs that agree on every force to 1e-14, and the collapse's normalised run-out went "
          "from 3.49 to 3.39, its deposit slope from 13.7° to 15.5°, the pour's packing fraction from 0.8378 "
          "to 0.8380. Read these numbers as one sample of a spread of a few per cent (a degree or two for "
          "the slope); the checks' bands are wide against it.")
    _shape_effect(doc, ev.mass_rows)
    for case in ev.plan.mass_cases:
        doc.h(3, case.name)
        doc.p(case.description)
        doc.table(["metric", "unit", "value", "sanity check", "status", "reason"],
                  [[r.metric, r.unit, _g(r.value), r.source, r.status, r.message]
                   for r in ev.mass_rows if r.case == case.name])
        outcome = ev.outcomes[(case.name, "edem")]
        if outcome.status == "ok":
            doc.img(plots.snapshot(case, outcome.result, plot_dir / f"{case.name}_snapshot.png"),
                    f"{case.name} final configuration")
            _energy(doc, case, outcome.result, plot_dir)


def _ensembles(doc: Doc, ev):
    """The mass models' ensembles: each metric's mean ± standard error per engine, the check of the means,
    and the values per seed."""
    if not ev.ensembles:
        return
    doc.h(2, "Mass models in the references: ensembles")
    doc.p(f"Small copies of the pour and the collapse ({ENSEMBLE_BODIES} bodies), one case per seed of the "
          f"initial jitter (sizes, aspect ratios, angles; seeds {', '.join(map(str, ENSEMBLE_SEEDS))}), the "
          "same seeds in the core and in the reference: yade-circle for the circles, yade-levelset for the "
          "ellipses, both without the per-step Python hook (the materials carry the dashpots: "
          f"docs/engines/yade.md). The check: the means agree within {ensembles.SIGMAS:g} combined standard "
          "errors √(se_core² + se_ref²).")
    rows = []
    for c in ev.ensembles:
        r = c.row
        core, ref, spread, diff = "—", "—", None, None
        if r.value is not None:
            core, ref = ensembles.describe(c.values["edem"]), ensembles.describe(c.values[r.engine])
            _, diff, combined = ensembles.agreement(c.values["edem"], c.values[r.engine])
            spread = ensembles.SIGMAS * combined
        rows.append([c.model, c.metric, r.unit, core, r.engine, ref, _g(diff, 3), _g(spread, 3), r.status,
                     r.message])
    doc.table(["model", "metric", "unit", "core (mean ± s.e.)", "reference", "reference (mean ± s.e.)",
               "difference", f"{ensembles.SIGMAS:g} combined s.e.", "status", "note"], rows)
    doc.table(["model", "metric", "engine"] + [f"seed {s}" for s in ENSEMBLE_SEEDS],
              [[c.model, c.metric, e] + [_g(v, 5) for v in values]
               for c in ev.ensembles for e, values in c.values.items()])


def _metrics(doc: Doc):
    doc.h(2, "Metrics")
    doc.table(["metric", "unit", "what", "reference"],
              [[m.name, m.unit, m.description, "exact: conservation" if m.exact is not None else
                "analytic where it gives one, else the core" if m.closed_form else "the core"]
               for m in METRICS.values()])


SEVERITY = ("error", "fail", "missing", "explained", "pass", "refused", "not comparable", "info", "reference")
"""Worst first: the status a cell of the case × engine matrix shows."""
COUNTED = ("pass", "explained", "fail", "error", "missing")
"""The statuses of the verdict's line of counts (the others follow it)."""


def _worst(statuses) -> str | None:
    return min(statuses, key=lambda s: SEVERITY.index(s) if s in SEVERITY else len(SEVERITY), default=None)


SUITE = "Chung & Ooi impact suite"
"""The section of the Chung & Ooi suite's cases."""
SILO = "Silo discharge: Beverloo's law"
"""The section of the silo family's rows."""


def _sections(ev) -> dict[str, str]:
    """The section of each case's name: its own, the tilt sweep's for a tilted drop, the suite's for its
    points."""
    out = {c.name: c.name for c in ev.plan.cases + ev.plan.mass_cases}
    return out | {c.name: "Tilt sweep" for c in ev.plan.tilt_cases} | {p.case.name: SUITE
                                                                        for p in ev.plan.chung_ooi} | {
        r.case: SILO for r in ev.silo_rows}


def _targets(ev) -> dict[str, str]:
    """The anchor of each name a failure line starts with: a case's section, the tilt sweep, convergence,
    the claims."""
    out = {name: slug(section) for name, section in _sections(ev).items()}
    return out | {"convergence": slug("Convergence"), "claim": slug("Claims")}


def _failure_link(line: str, targets: dict) -> Cell:
    """A failure line (``STATUS NAME ...``: ``command.failures``) linked to its section."""
    words = line.split(" ", 2)
    return Cell(line, href="#" + targets.get(words[1] if len(words) > 1 else "", slug("All results")))


def _verdict(doc: Doc, ev, counts: dict, failed: list[str]):
    hd = ev.header
    doc.h(2, "Verdict", contents=False)
    parts = [f"{'FAILS' if failed else 'PASSES'}:  "]
    for status in COUNTED:
        parts += [Cell(f"{status} {counts.get(status, 0)}", status=status), "  ·  "]
    doc.p(*parts[:-1], cls="verdict")
    others = ", ".join(f"{s} {counts[s]}" for s in STATUS_ORDER if s in counts and s not in COUNTED)
    doc.p(f"Shown, not checked: {others or 'none'}. pass: within tolerance; explained: within tolerance "
          "of the offset its reason predicts; info / not comparable: reported, not checked (the reason says "
          "why); reference: the value the others are checked against; missing / refused: the engine is not "
          "installed / cannot model the case; fail / error: the run fails.")
    if failed:
        targets = _targets(ev)
        doc.p("Failing checks:")
        doc.items([_failure_link(line, targets) for line in failed])
    missing = sorted({o.job.engine for o in ev.outcomes.values() if o.status == "missing"})
    if missing:
        doc.p("MISSING ENGINES: " + ", ".join(missing))
    versions = {}
    for o in ev.outcomes.values():
        if o.status == "ok":
            versions.setdefault(o.job.engine, o.result.engine_version.split(":")[0])
    doc.p(f"Commit {revision_text(hd)}, {hd['date']} (UTC); {'--quick' if hd['quick'] else 'full'} run on "
          f"{hd['workers']} workers in {hd.get('wall_time_s', 0.0):.0f} s; Python {hd['python']}, numpy "
          f"{hd['numpy']}. Engines: " + "; ".join(f"{e} ({versions.get(e, 'missing or not run')})"
                                                   for e in ev.plan.engines) + ".")
    _matrix(doc, ev)


def _matrix(doc: Doc, ev):
    """Case × engine: each cell the worst status of the case's checks in the engine, linked to the case."""
    section = _sections(ev)
    statuses: dict[tuple[str, str], list[str]] = {}
    for r in ev.rows + ev.mass_rows + ev.suite_rows + ev.silo_rows:
        statuses.setdefault((section.get(r.case, r.case), r.engine), []).append(r.status)
    rows = []
    for name in dict.fromkeys(section.values()):
        cells = [Cell(name, href="#" + slug(name))]
        for engine in ev.plan.engines:
            got = statuses.get((name, engine), [])
            worst = _worst(got)
            tally = ", ".join(f"{s} {got.count(s)}" for s in SEVERITY if s in got)
            cells.append(Cell(worst, href="#" + slug(name), status=worst, title=tally) if worst else "—")
        rows.append(cells)
    doc.p("Each case in each engine: the worst status of its checks (hover for the counts, click for the "
          "case). analytic is the closed forms' reference, not checked itself; the mass models run in the "
          "core only.")
    doc.table(["case"] + ev.plan.engines, rows)


def _parameters(case, hd_case: dict) -> str:
    def pair(v) -> str:
        return f"({_g(v[0], 3)}, {_g(v[1], 3)})"

    bodies = "; ".join(f"{b.shape.kind}" + (f" a = {_g(b.shape.a, 3)} m, b = {_g(b.shape.b, 3)} m"
                                             if b.shape.kind != "circle" else f" r = {_g(b.shape.a, 3)} m")
                       + f", {_g(b.density, 4)} kg/m³, at {pair(b.position)} m, "
                       f"{_g(math.degrees(b.angle), 3)}°, v = {pair(b.velocity)} m/s, ω {_g(b.spin, 3)} rad/s"
                       for b in case.bodies[:3])
    more = f" (and {len(case.bodies) - 3} more)" if len(case.bodies) > 3 else ""
    return (f"dt {_g(hd_case['dt'], 4)} s, k_n {_g(hd_case['stiffness'], 3)} N/m per m, e "
            f"{_g(hd_case['restitution'], 3)}, μ {_g(hd_case['friction'], 3)}, duration "
            f"{_g(hd_case['duration'], 3)} s, gravity {tuple(case.gravity)} m/s², {len(case.walls)} wall(s). "
            f"Bodies: {bodies}{more}.")


def _value_cell(r) -> Cell:
    """A row as one cell of a case's metric × engine table: its value, coloured by its status, the whole
    check in the tooltip."""
    tol = r.tolerance.describe(r.scale) if r.tolerance else "none"
    note = "; ".join(x for x in (r.message, r.tolerance.reason if r.tolerance else "") if x)
    title = (f"{r.status}: value {_g(r.value)} {r.unit}, reference {_g(r.reference)} ({r.source}), error "
             f"{_pct(r.rel_error)}, tolerance {tol}" + (f"; {note}" if note else ""))
    return Cell(_g(r.value, 4) if r.value is not None else r.status, status=r.status, title=title)


def _case_table(rows: list, engines: list[str]) -> tuple[list[str], list[list]]:
    """Metric × engine: the reference once, each engine's value as a :func:`_value_cell`."""
    by = {(r.metric, r.engine): r for r in rows}
    shown = [e for e in engines if any(r.engine == e for r in rows)]
    table = []
    for metric in dict.fromkeys(r.metric for r in rows):
        refs = [r for r in rows if r.metric == metric and r.reference is not None and r.status != "reference"]
        reference = Cell(_g(refs[0].reference, 5), title=refs[0].source) if refs else "—"
        table.append([metric, METRICS[metric].unit if metric in METRICS else "", reference]
                     + [_value_cell(by[(metric, e)]) if (metric, e) in by else "" for e in shown])
    return ["metric", "unit", "reference"] + shown, table


def _expected(rows: list) -> list[str]:
    """The tolerances' reasons for a case's rows, each once with the engines and metrics it covers."""
    reasons: dict[str, dict[str, list[str]]] = {}
    for r in rows:
        if r.tolerance and r.status != "pass":
            reasons.setdefault(r.tolerance.reason, {}).setdefault(r.engine, []).append(r.metric)
    return [", ".join(f"{e} ({', '.join(ms)})" for e, ms in got.items()) + f": {reason}"
            for reason, got in reasons.items()]


def _cases(doc: Doc, ev, plot_dir: Path, animations: dict):
    doc.h(2, "Cases")
    doc.p("Per case: its description and parameters, its checks (metric × engine; the cell's colour is its "
          "status, hover for the reference, the error, the tolerance and its reason), its plots and its "
          "animation (not in --quick), and the differences the tolerances expect, with their reasons.")
    cases = {c["case"]: c for c in ev.header["cases"]}
    for case in ev.plan.cases:
        doc.h(3, case.name)
        doc.p(case.description)
        doc.p(_parameters(case, cases[case.name]))
        rows = [r for r in ev.rows if r.case == case.name]
        left, right = Doc(), Doc()
        left.table(*_case_table(rows, ev.plan.engines))
        results = ev.case_results(case.name)
        if results:
            right.img(plots.trajectories(case, results, plot_dir / f"{case.name}_trajectory.png"),
                      f"{case.name} trajectories")
        if case.name in animations:
            right.img(animations[case.name], f"{case.name}: the engines side by side")
        if "edem" in results:
            _energy(right, case, results["edem"], plot_dir)
        doc.columns(left, right)
        expected = _expected(rows)
        if expected:
            doc.p("Expected differences (rows not plainly passing) and their reasons:")
            doc.items(expected)


def _claims(doc: Doc, ev):
    doc.h(2, "Claims")
    doc.p("The seed's findings as measured claims, claim × engine. The verdicts of "
          f"{' and '.join(families.CHECKED_CLAIM_ENGINES)} are checked (yade-levelset: the core's law on "
          "true shapes; green when the claim holds, red when not), the other engines' reported (grey); "
          "hover a cell for the measured values (per case, in the claim's order). "
          f"'differ' needs a relative difference above {families.NOISE:.0%}.")
    engines = list(dict.fromkeys(c["engine"] for c in ev.claims))
    got = {(c["claim"], c["engine"]): c for c in ev.claims}
    rows = []
    for text in dict.fromkeys(c["claim"] for c in ev.claims):
        cells = [text]
        for e in engines:
            c = got[(text, e)]
            checked = c["status"] != "info"
            cells.append(Cell(c["verdict"], status=c["status"],
                              title=f"{'checked' if checked else 'reported'}: {c['detail']}"))
        rows.append(cells)
    doc.table(["claim"] + engines, rows)
    values = Doc()
    values.table(["claim", "engine", "verdict", "status", "measured"],
                 [[c["claim"], c["engine"], c["verdict"], c["status"], c["detail"]] for c in ev.claims])
    doc.details("the measured values, claim by claim", values)


def _frontier(doc: Doc, ev, plot_dir: Path):
    points = ev.frontier
    if not points:
        return
    doc.h(2, "Accuracy–cost frontier")
    doc.p("Each engine's approximation knob (pymunk's polygon N, the YADE clump's n spheres, the level set's "
          "grid n, the core's dt = T_c/s) over its convergence family's values, on the first impact of "
          f"{families.FAMILY_CASE} (drop) and on collide_headon (collision). Metric: " + frontier.METRIC)
    if ev.plan.quick:
        doc.p("--quick runs no frontier runs of its own: this is the quick family (pymunk N = 8, 16, 32).")
    left, right = Doc(), Doc()
    right.img(plots.frontier(points, plot_dir / "frontier.png"), "accuracy-cost frontier")
    left.p("The cheapest setting of each engine that reaches each error (its CPU s per simulated s):")
    levels = frontier.THRESHOLDS
    left.table(["case", "engine"] + [f"≤ {t:.0%}" for t in levels],
               [[row["case"], row["engine"], *(_setting(row["parameter"], row[t]) for t in levels)]
                for row in frontier.cheapest(points)])
    doc.columns(left, right)
    runs = Doc()
    runs.table(["case", "engine", "knob", "error", "CPU s / simulated s", "run"],
               [[p.case, p.engine, f"{p.parameter} = {p.value:g}", _pct(p.error).lstrip("+"), _g(p.cost, 3),
                 p.status] for p in points])
    doc.details("every run of the frontier", runs)


def _setting(parameter: str, point) -> str:
    return f"{parameter} = {point.value:g} ({_g(point.cost, 3)})" if point else "not reached"


def _results(doc: Doc, ev):
    doc.h(2, "All results")
    doc.p("Every check (results.csv): type words into the box to filter the rows (all must match), click a "
          "column's head to sort by it.")
    doc.table(["case"] + ROW_HEAD, [[r.case] + _row_cells(r) for r in ev.rows + ev.mass_rows + ev.suite_rows],
              sortable="results")


def _finding(doc: Doc, ev):
    """The friction cases' first impact in the core, yade-levelset and rigid-body theory, from this run."""
    engines = [e for e in ("edem", ev.plan.levelset, "analytic") if e in ev.plan.engines]
    rows = [[case, m] + [_g(ev.measured.get((case, e), {}).get(m), 5) for e in engines]
            for case in FINDING_CASES for m in FINDING_METRICS if (case, "edem") in ev.measured]
    if not rows or ev.plan.levelset is None:
        return
    doc.h(2, "The tangential-compliance finding")
    doc.p("First impact of the friction cases, post-impact vx (m/s), vy (m/s), ω (rad/s). The core's Cundall–"
          "Strack spring (k_t/k_n = 1) takes it tens of % away from rigid Coulomb theory (analytic); "
          "yade-levelset runs the same law on a true ellipse with an unrelated contact algorithm and agrees "
          "with the core within its resolution error in vx and vy. Its |ω⁺| is 0.1–2.2 % larger: YADE "
          "applies the contact force, and takes the contact velocity, at the middle of the overlap, the "
          "core at the deepest point, which shortens the friction force's lever arm by half the overlap "
          "depth (predicted +2.0 %, +0.6 %, −0.1 % from the core's own contact history, "
          "tests/test_explanations.py; checked as the bias of the ω rows).")
    doc.table(["case", "metric"] + engines, rows)


def _tilt(doc: Doc, ev, plot_dir: Path):
    if not ev.plan.tilt_cases:
        return
    doc.h(2, "Tilt sweep")
    doc.p(f"{families.TILT_CASE} turned to each tilt, first impact only. Not run: {families.TILT_SKIPPED}.")
    names = {c.name for c in ev.plan.tilt_cases}
    rows = [r for r in ev.rows if r.case in names]
    doc.table(["case"] + ROW_HEAD, [[r.case] + _row_cells(r) for r in rows])
    points = {}
    for case in ev.plan.tilt_cases:
        tilt = float(case.name.rsplit("@tilt", 1)[1])
        for (c, engine), m in ev.measured.items():
            if c == case.name:
                data = points.setdefault(engine, {"tilt": [], **{k: [] for k in families.TILT_METRICS}})
                data["tilt"].append(tilt)
                for k in families.TILT_METRICS:
                    data[k].append(m.get(k, float("nan")))
    if ev.tilt_curves:
        doc.img(plots.tilt_sweep(ev.tilt_curves, points, plot_dir / "tilt_sweep.png"), "tilt sweep")
    else:
        doc.p("No analytic curves: the analytic engine did not run on every tilt.")


def _convergence(doc: Doc, ev, plot_dir: Path):
    if not ev.family_results:
        return
    doc.h(2, "Convergence")
    for res in ev.family_results:
        fam = res.family
        doc.h(3, fam.title)
        scope = " (first impact only)" if fam.groups == ("impact",) else ""
        doc.p(f"Metric {fam.metric} on {fam.case}{scope}, against {_g(res.reference, 8)} from "
              f"{res.reference_source}; extrapolated to h → 0: {_g(res.extrapolated, 6)}. Expected order "
              f"{fam.expected_order:g}: {fam.reason}.")
        worst = (f"|error|, the worst of {res.rows[0]['placements']} placements"
                 if res.rows and res.rows[0]["placements"] > 1 else "|error|")
        doc.table([fam.parameter, f"h = {fam.spacing_label}", fam.metric, worst, "run"],
                  [[f"{r['value']:g}", _g(r["h"], 4), _g(r["metric"], 8), _g(r["error"], 4), r["status"]]
                   for r in res.rows])
        doc.p(f"{res.status}: {res.message}")
        doc.img(plots.convergence(res, plot_dir / f"convergence_{fam.name}.png"), f"convergence {fam.name}")


def _suite_table(rows: list, engines: list[str]) -> tuple[list[str], list[list]]:
    """Case and metric × engine, with the same-law reference (closed form or ODE) and rigid theory."""
    by = {(r.case, r.metric, r.engine): r for r in rows}
    shown = [e for e in engines if any(r.engine == e for r in rows)]
    table = []
    for case, metric in dict.fromkeys((r.case, r.metric) for r in rows):
        got = [r for r in rows if (r.case, r.metric) == (case, metric)]
        same = next((r for r in got if r.source != chung_ooi.RIGID_SOURCE), None)
        rigid = next((r for r in got if r.source == chung_ooi.RIGID_SOURCE), None)
        table.append([case, metric, got[0].unit, _g(same.reference, 6) if same else "—",
                      _g(rigid.reference, 6) if rigid else "—"]
                     + [_value_cell(by[(case, metric, e)]) if (case, metric, e) in by else "" for e in shown])
    return ["case", "metric", "unit", "closed form / ODE", "rigid theory"] + shown, table


def _chung_ooi(doc: Doc, ev, plot_dir: Path):
    """The Chung & Ooi suite: the mapping, the Test 4 closed forms, a table per test and their plots."""
    suite = ev.suite
    if suite is None:
        return
    t4 = chung_ooi.TEST4
    limit = chung_ooi.sliding_limit_deg(t4["mu"], t4["e"])
    peak = chung_ooi.peak_spin(t4["R"], t4["V"], t4["mu"], t4["e"])
    doc.h(2, SUITE)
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
    if ev.plan.quick:
        doc.p("--quick: Test 1 and two Test 4 angles (one sticking, one sliding) only.")
    for test in dict.fromkeys(p.test for p in suite.points):
        names = {p.case.name for p in suite.points if p.test == test}
        title = next(p.title for p in suite.points if p.test == test)
        doc.h(3, f"Test {test}")
        doc.p(title + ".")
        doc.table(*_suite_table([r for r in suite.rows if r.case in names], suite.engines))
    wall = [p for p in suite.points if p.test in (4, 5)]
    if len(wall) > 2:
        doc.img(plots.chung_ooi_oblique(chung_ooi.oblique_curves(),
                                        chung_ooi.measured_points(suite, (4, 5), "psi1",
                                                                  lambda p: chung_ooi.psi1(p.case)),
                                        plot_dir / "chung_ooi_normalised.png"), "Chung & Ooi normalised")
        doc.img(plots.chung_ooi_test4(chung_ooi.test4_curves(),
                                      chung_ooi.measured_points(suite, (4,), "theta", lambda p: p.x),
                                      limit, plot_dir / "chung_ooi_test4.png"), "Chung & Ooi Test 4")
    if sum(p.test == 3 for p in suite.points) > 2:
        curve = chung_ooi.restitution_curve()
        points = chung_ooi.measured_points(suite, (3,), "e", lambda p: p.x)
        for engine, data in points.items():  # the impulse engines' durations are not comparable: not drawn
            same = engine.split(":")[0] in chung_ooi.SAME_LAW
            data["duration"] = data["duration"] / curve["elastic"] if same else data["duration"] * math.nan
        doc.img(plots.chung_ooi_restitution(curve, points, plot_dir / "chung_ooi_restitution.png"),
                "Chung & Ooi Test 3")
    reasons: dict[tuple[str, str], list[str]] = {}
    for r in suite.rows:
        if r.tolerance:
            reasons.setdefault((r.engine, r.tolerance.reason), []).append(r.metric)
    doc.p("The tolerances' reasons, per engine (the metrics each covers):")
    doc.items([f"{engine} ({', '.join(dict.fromkeys(ms))}): {reason}"
               for (engine, reason), ms in reasons.items()])


def _repr(v) -> str:
    return "" if v is None else repr(v)


def _csv(path: Path, head: list[str], rows: list[list]):
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(head)
        writer.writerows(rows)


def _write_csvs(ev, folder: Path):
    _csv(folder / "results.csv",
         ["case", "metric", "unit", "engine", "reference", "source", "value", "abs_error", "rel_error",
          "rtol", "atol", "bias", "tolerance_scale", "status", "tolerance_status", "reason", "message"],
         [[r.case, r.metric, r.unit, r.engine, _repr(r.reference), r.source, _repr(r.value),
           _repr(r.abs_error), _repr(r.rel_error),
           *((t.rtol, t.atol, t.bias, r.scale, r.status, t.status or "", t.reason) if (t := r.tolerance)
             else ("", "", "", r.scale, r.status, "", "")), r.message]
          for r in ev.rows + ev.mass_rows + ev.ensemble_rows + ev.suite_rows + ev.silo_rows])
    _csv(folder / "claims.csv", ["claim", "engine", "verdict", "status", "measured"],
         [[c["claim"], c["engine"], c["verdict"], c["status"], c["detail"]] for c in ev.claims])
    _csv(folder / "convergence.csv",
         ["family", "parameter", "value", "h", "metric", "value_of_metric", "reference", "error",
          "placements", "run", "fitted_order", "expected_order", "extrapolated", "status"],
         [[res.family.name, res.family.parameter, r["value"], r["h"], res.family.metric, r["metric"],
           res.reference, r["error"], r["placements"], r["status"], res.order, res.family.expected_order,
           res.extrapolated, res.status]
          for res in ev.family_results for r in res.rows])


def _silo(doc: Doc, ev, plot_dir: Path):
    """The silo family: each run's discharge rate, the Beverloo fits beside the published values, the plot."""
    result = ev.silo
    if result is None:
        return
    doc.h(2, SILO)
    doc.p("A flat-bottomed 2D silo of polydisperse discs (±10 %, d = "
          f"{silo.DIAMETER * 1e3:g} mm, μ = 0.5, e = 0.5, k_n = 1e6 N/m per m), width max(2.5 D, D + 30 d) "
          f"and fill {silo.FILL:g} widths (Mankoc et al. 2007's rules for a rate independent of both), every "
          "grain that leaves put back at rest above the fill. W: the outflow record's mass rate over "
          f"{silo.WINDOWS} windows after a {silo.TRANSIENT:g} s transient, mean ± standard error. "
          "References: Beverloo's exponent 3/2; k and C of Staron, Lagrée & Popinet (EPJE 37:5, 2014: "
          "rigid discs, μ = 0.5, C = 1.22, k = 2.17) and Bhateja (2017: C ≈ 1.2–1.5 by the density used); "
          f"the disc silo in {silo.REFERENCE} with the same law (within {silo.AGREE:.0%} or "
          f"{silo.SIGMAS:g} combined standard errors). The equal-area ellipses (a/b = 2) are measured "
          "against the discs (no published 2D rate to check them against; Tang & Behringer 2016: aligned "
          "elongated grains arch and clog more).")
    path = plots.silo(result, plot_dir / "silo.png")
    doc.img(path, "discharge rate against D − k d")
    doc.table(["run", "shape", "D/d", "engine", "W (kg/s/m)", "s.e.", "grains measured", "status", "note"],
              [[s.name, s.shape, s.d_over, engine, _g(got.rate if got else None, 4),
                _g(got.se if got else None, 2), got.exits if got else "—", status, message]
               for s, engine, got, status, message in result.runs])
    fits = []
    if "free" in result.fits:
        a, k, n, sk, sn = result.fits["free"]
        fits.append(["W = A (D − k d)^n, all free", f"{n:.3f} ± {sn:.3f}", f"{k:.2f} ± {sk:.2f}", "—", "—"])
    for label in ("grain", "bulk"):
        if label in result.fits:
            c, k, sc, sk, rho = result.fits[label]
            fits.append([f"W = C ρ √g (D − k d)^3/2, ρ = {'ρ_p' if label == 'grain' else 'φ ρ_p'}", "3/2",
                         f"{k:.2f} ± {sk:.2f}", f"{c:.3f} ± {sc:.3f}", f"{rho:.4g}"])
    for source, c, k in silo.PUBLISHED:
        fits.append([source, "3/2", _g(k, 3) if k else "—", str(c), "—"])
    doc.table(["fit or source", "exponent n", "k (d)", "C", "ρ (kg/m³)"], fits)
    doc.table(["case"] + ROW_HEAD, [[r.case] + _row_cells(r) for r in result.rows])


def build(ev, folder: Path, counts: dict, failed: list[str]) -> Doc:
    """The report's document, verdict first; its plots and animations are written into ``folder/plots``."""
    plot_dir = folder / "plots"
    plot_dir.mkdir()
    animations = animate.seed_animations(ev, plot_dir)
    doc = Doc()
    doc.h(1, "edem validate: the ellipse core against pymunk, YADE and theory")
    _verdict(doc, ev, counts, failed)
    _unchecked(doc, ev, counts)
    contents = len(doc.blocks)
    _claims(doc, ev)
    _finding(doc, ev)
    _cases(doc, ev, plot_dir, animations)
    _mass_models(doc, ev, plot_dir)
    _ensembles(doc, ev)
    _silo(doc, ev, plot_dir)
    _frontier(doc, ev, plot_dir)
    _tilt(doc, ev, plot_dir)
    _convergence(doc, ev, plot_dir)
    _chung_ooi(doc, ev, plot_dir)
    _results(doc, ev)
    _runs(doc, ev)
    _metrics(doc)
    doc.insert_contents(contents)
    return doc


def write(ev, out: Path, counts: dict, failed: list[str], force: bool = False) -> Path:
    """Write the whole report into a temporary folder, then swap it in for ``out``
    (:func:`edem.safety.staged`: a folder edem did not write is refused, or with ``force`` moved aside)."""
    out = Path(out)
    plan = ev.plan
    with staged(out, "validate", force=force, preserved=PRESERVED, engines=plan.engines,
                quick=plan.quick) as tmp:
        doc = build(ev, tmp, counts, failed)
        (tmp / "index.md").write_text(doc.markdown(tmp))
        (tmp / "index.html").write_text(doc.html("edem validate"))
        _write_csvs(ev, tmp)
        for name in PRESERVED:
            if (out / name).is_dir():
                shutil.copytree(out / name, tmp / name, symlinks=True)
    return out
