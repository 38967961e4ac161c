"""The report of ``edem validate``: ``index.md``, a self-contained ``index.html`` (plots embedded as
base64 PNG), ``results.csv`` (every per-case check; a mass-model row has its sanity check as the source and
its reason as the message), ``claims.csv``, ``convergence.csv`` and ``plots/``.

Everything is written into a temporary folder beside the target, which replaces it only once complete
(:func:`edem.safety.staged`): an interrupted run leaves the previous report as it was, and a folder that
edem did not write is never replaced. Folders of other commands inside the target (``bench/``) are carried
over.
"""

from __future__ import annotations

import base64
import csv
import html
import shutil
from pathlib import Path

from edem.safety import staged

from . import families, plots
from .metrics import METRICS
from .revision import revision_text

PRESERVED = ("bench",)
"""Sub-folders of the report folder that belong to other commands (``edem bench``) and are kept."""
KNOWN = ("index.md", "index.html", "results.csv", "claims.csv", "convergence.csv", "plots/*.png",
         *(f"{name}/*" for name in PRESERVED))
"""Every file a report folder holds (what lets the report of an edem without manifests be replaced)."""
STATUS_ORDER = ("pass", "explained", "fail", "error", "missing", "refused", "info", "not comparable",
                "reference")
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


# --- a tiny document model, rendered to Markdown and to HTML ----------------------------------------------

class Doc:
    def __init__(self):
        self.blocks: list[tuple] = []

    def h(self, level: int, text: str):
        self.blocks.append(("h", level, text))

    def p(self, text: str):
        self.blocks.append(("p", text))

    def items(self, items: list[str]):
        if items:
            self.blocks.append(("ul", items))

    def table(self, head: list[str], rows: list[list[str]]):
        if rows:
            self.blocks.append(("table", head, rows))

    def img(self, path: Path, alt: str):
        self.blocks.append(("img", path, alt))

    def markdown(self, root: Path) -> str:
        out = []
        for block in self.blocks:
            kind = block[0]
            if kind == "h":
                out.append("#" * block[1] + " " + block[2])
            elif kind == "p":
                out.append(block[1])
            elif kind == "ul":
                out.append("\n".join(f"- {item}" for item in block[1]))
            elif kind == "table":
                def cell(text):
                    return str(text).replace("|", "\\|").replace("\n", " ")
                lines = ["| " + " | ".join(block[1]) + " |", "|" + "---|" * len(block[1])]
                lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in block[2]]
                out.append("\n".join(lines))
            else:
                out.append(f"![{block[2]}]({block[1].relative_to(root).as_posix()})")
        return "\n\n".join(out) + "\n"

    def html(self, title: str) -> str:
        out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>"
               "body{font-family:sans-serif;max-width:1400px;margin:auto;padding:1em}"
               "table{border-collapse:collapse;font-size:12px;margin:0.5em 0}"
               "td,th{border:1px solid #ccc;padding:2px 5px;vertical-align:top}th{background:#eee}"
               ".fail,.error,.missing{background:#fcc}.pass{background:#dfd}.explained{background:#efd}"
               ".refused,.info,.not.comparable{background:#eef}img{max-width:100%}</style></head><body>"]
        for block in self.blocks:
            kind = block[0]
            if kind == "h":
                out.append(f"<h{block[1]}>{html.escape(block[2])}</h{block[1]}>")
            elif kind == "p":
                out.append(f"<p>{html.escape(block[1])}</p>")
            elif kind == "ul":
                out.append("<ul>" + "".join(f"<li>{html.escape(i)}</li>" for i in block[1]) + "</ul>")
            elif kind == "table":
                head = "".join(f"<th>{html.escape(h)}</th>" for h in block[1])
                body = "".join("<tr>" + "".join(
                    f"<td class='{html.escape(str(c))}'>{html.escape(str(c))}</td>" if str(c) in STATUS_ORDER
                    else f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in block[2])
                out.append(f"<table><tr>{head}</tr>{body}</table>")
            else:
                data = base64.b64encode(block[1].read_bytes()).decode("ascii")
                out.append(f"<p><img alt='{html.escape(block[2])}' src='data:image/png;base64,{data}'></p>")
        return "\n".join(out) + "\n</body></html>\n"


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


def _header(doc: Doc, ev):
    hd = ev.header
    doc.table(["item", "value"], [
        ["commit", revision_text(hd)], ["date (UTC)", hd["date"]], ["Python", hd["python"]],
        ["numpy", hd["numpy"]], ["pymunk", hd["pymunk"]], ["Chipmunk", hd["chipmunk"]], ["YADE", hd["yade"]],
        ["engines", ", ".join(hd["engines"])], ["mode", "--quick" if hd["quick"] else "full"],
        ["workers", str(hd["workers"])], ["wall time", f"{hd.get('wall_time_s', 0.0):.0f} s"]])
    doc.table(["case", "dt (s)", "k_n (N/m per m)", "e", "μ", "duration (s)"],
              [[c["case"], _g(c["dt"], 4), _g(c["stiffness"], 3), _g(c["restitution"], 3),
                _g(c["friction"], 3), _g(c["duration"], 3)] for c in hd["cases"]])


def _summary(doc: Doc, ev, counts: dict, failed: list[str]):
    doc.h(2, "Summary")
    doc.table(["status", "count"], [[s, str(counts[s])] for s in STATUS_ORDER if s in counts])
    doc.p("pass: within tolerance; explained: within tolerance of the offset its reason predicts; info / not "
          "comparable: reported, not checked (the reason says why); missing / refused: the engine is not "
          "installed / cannot model the case; fail / error: the run fails.")
    own = sum(r.status == "reference" and r.engine == "edem" for r in ev.rows)
    levelset = sum(r.status == "reference" and r.engine != "edem" for r in ev.rows)
    doc.p(f"Unchecked rows: info {counts.get('info', 0)} (before yade-levelset: {BEFORE_LEVELSET['info']}); "
          f"rows where the core is its own reference {own} (before: "
          f"{BEFORE_LEVELSET['reference (the core its own)']}), yade-levelset's own reference rows "
          f"{levelset}. The core's rest poses of the "
          "drops and of launch_ellipse stay unchecked: the bodies still bounce or rock at the end, so the "
          "pose compounds every impact's difference; launch_rectangle's rest pose is not converged in n in "
          "yade-levelset (it tips onto its end at n = 20 and 40, not at 10 and 80).")
    missing = sorted({o.job.engine for o in ev.outcomes.values() if o.status == "missing"})
    if missing:
        doc.p("MISSING ENGINES: " + ", ".join(missing))
    if failed:
        doc.h(3, "Failures")
        doc.items(failed)


def _runs(doc: Doc, ev):
    doc.h(2, "Runs")
    rows = []
    for (case, engine), o in sorted(ev.outcomes.items()):
        r = o.result
        rows.append([case, engine, o.status, str(r.steps) if r else "—", _g(r.dt, 4) if r else "—",
                     f"{o.wall_time_s:.2f}", o.message])
    doc.table(["case", "engine", "status", "steps", "dt (s)", "wall (s)", "message"], rows)


def _cases(doc: Doc, ev, plot_dir: Path):
    doc.h(2, "Cases")
    for case in ev.plan.cases:
        doc.h(3, case.name)
        doc.p(case.description)
        rows = [r for r in ev.rows if r.case == case.name]
        doc.table(ROW_HEAD, [_row_cells(r) for r in rows])
        results = {e: o.result for (c, e), o in ev.outcomes.items() if c == case.name and o.status == "ok"}
        if results:
            doc.img(plots.trajectories(case, results, plot_dir / f"{case.name}_trajectory.png"),
                    f"{case.name} trajectories")
        if "edem" in results:
            _energy(doc, case, results["edem"], plot_dir)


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


def _metrics(doc: Doc):
    doc.h(2, "Metrics")
    doc.table(["metric", "unit", "what", "reference"],
              [[m.name, m.unit, m.description, "exact: conservation" if m.exact is not None else
                "analytic where it gives one, else the core" if m.closed_form else "the core"]
               for m in METRICS.values()])


def _claims(doc: Doc, ev):
    doc.h(2, "Claims")
    doc.p("The seed's findings as measured claims. The core's verdict is checked, and so is yade-levelset's "
          "(the core's law on true shapes); the other engines' are reported. 'differ' needs a relative "
          f"difference above {families.NOISE:.0%}; values are listed per case in the claim's order.")
    doc.table(["claim", "engine", "verdict", "status", "measured"],
              [[c["claim"], c["engine"], c["verdict"], c["status"], c["detail"]] for c in ev.claims])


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
        doc.table([fam.parameter, f"h = {fam.spacing_label}", fam.metric, "|error|", "run"],
                  [[f"{r['value']:g}", _g(r["h"], 4), _g(r["metric"], 8), _g(r["error"], 4), r["status"]]
                   for r in res.rows])
        doc.p(f"{res.status}: {res.message}")
        doc.img(plots.convergence(res, plot_dir / f"convergence_{fam.name}.png"), f"convergence {fam.name}")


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
             else ("", "", "", r.scale, r.status, "", "")), r.message] for r in ev.rows + ev.mass_rows])
    _csv(folder / "claims.csv", ["claim", "engine", "verdict", "status", "measured"],
         [[c["claim"], c["engine"], c["verdict"], c["status"], c["detail"]] for c in ev.claims])
    _csv(folder / "convergence.csv",
         ["family", "parameter", "value", "h", "metric", "value_of_metric", "reference", "error", "run",
          "fitted_order", "expected_order", "extrapolated", "status"],
         [[res.family.name, res.family.parameter, r["value"], r["h"], res.family.metric, r["metric"],
           res.reference, r["error"], r["status"], res.order, res.family.expected_order, res.extrapolated,
           res.status]
          for res in ev.family_results for r in res.rows])


def build(ev, folder: Path, counts: dict, failed: list[str]) -> Doc:
    """The report's document; its plots are written into ``folder/plots``."""
    plot_dir = folder / "plots"
    plot_dir.mkdir()
    doc = Doc()
    doc.h(1, "edem validate: the ellipse core against pymunk, YADE and theory")
    _header(doc, ev)
    _summary(doc, ev, counts, failed)
    _claims(doc, ev)
    _finding(doc, ev)
    _metrics(doc)
    _cases(doc, ev, plot_dir)
    _mass_models(doc, ev, plot_dir)
    _tilt(doc, ev, plot_dir)
    _convergence(doc, ev, plot_dir)
    _runs(doc, ev)
    return doc


def write(ev, out: Path, counts: dict, failed: list[str], force: bool = False) -> Path:
    """Write the whole report into a temporary folder, then swap it in for ``out``
    (:func:`edem.safety.staged`: a folder edem did not write is refused, or with ``force`` moved aside)."""
    out = Path(out)
    plan = ev.plan
    with staged(out, "validate", force=force, known=KNOWN, engines=plan.engines, quick=plan.quick) as tmp:
        doc = build(ev, tmp, counts, failed)
        (tmp / "index.md").write_text(doc.markdown(tmp))
        (tmp / "index.html").write_text(doc.html("edem validate"))
        _write_csvs(ev, tmp)
        for name in PRESERVED:
            if (out / name).is_dir():
                shutil.copytree(out / name, tmp / name, symlinks=True)
    return out
