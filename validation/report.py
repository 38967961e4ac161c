"""The report of ``edem validate``: ``index.md``, a self-contained ``index.html`` (plots embedded as
base64 PNG), ``results.csv`` (every check's rows), each check's own CSV files and ``plots/``.

The page: the verdict (the counts, the failing checks linked to their sections, the versions, the case ×
engine matrix) and what each check adds below it, the contents, each check's section in the list's order
(:data:`edem_validation.checks.NAMES`), then every listed row, the runs and the metrics. This module knows no
check by name: it loops over what each found.

Everything is written into a temporary folder beside the target, which replaces it only once complete
(:func:`edem.staged`): an interrupted run leaves the previous report as it was, and a folder that
edem did not write is never replaced. Folders of other commands inside the target (``bench/``) are carried
over.
"""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

from edem import staged

from .cells import ROW_HEAD, g, row_cells
from .check import Page
from .document import STATUSES, Cell, Doc, slug
from .metrics import METRICS
from .revision import revision_text
from .runner import cpu_seconds

PRESERVED = ("bench",)
"""Sub-folders of the report folder that belong to other commands (``edem bench``) and are carried over as
they are (copied into the new report before it replaces the old)."""
STATUS_ORDER = STATUSES[:9]
"""The statuses of a check, in the order the counts are listed (document.STATUSES adds the texts of verdicts
that colour a cell)."""
SEVERITY = ("error", "fail", "missing", "explained", "pass", "refused", "not comparable", "info", "reference")
"""Worst first: the status a cell of the case × engine matrix shows."""
COUNTED = ("pass", "explained", "fail", "error", "missing")
"""The statuses of the verdict's line of counts (the others follow it)."""
RESULTS = "All results"
"""The section of every listed row."""


def _worst(statuses) -> str | None:
    return min(statuses, key=lambda s: SEVERITY.index(s) if s in SEVERITY else len(SEVERITY), default=None)


def _verdict(doc: Doc, ev, counts: dict, failed: list):
    hd, engines = ev.header, ev.plan.context.engines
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
        doc.p("Failing checks:")
        doc.items([Cell(f.line, href="#" + slug(f.heading)) for f in failed])
    outcomes = ev.results.outcomes.values()
    missing = sorted({o.job.engine for o in outcomes if o.status == "missing"})
    if missing:
        doc.p("MISSING ENGINES: " + ", ".join(missing))
    versions = {}
    for o in outcomes:
        if o.status == "ok":
            versions.setdefault(o.job.engine, o.result.engine_version.split(":")[0])
    doc.p(f"Commit {revision_text(hd)}, {hd['date']} (UTC); {'--quick' if hd['quick'] else 'full'} run on "
          f"{hd['workers']} workers in {hd.get('wall_time_s', 0.0):.0f} s; Python {hd['python']}, numpy "
          f"{hd['numpy']}. Engines: " + "; ".join(f"{e} ({versions.get(e, 'missing or not run')})"
                                                   for e in engines) + ".")
    _matrix(doc, ev)


def _matrix(doc: Doc, ev):
    """Case × engine: each cell the worst status of the case's checks in the engine, linked to the case."""
    lines: dict[str, list] = {}
    for _, found in ev.found:
        for heading, rows in found.matrix.items():
            lines.setdefault(heading, []).extend(rows)
    engines, table = ev.plan.context.engines, []
    for name, rows in lines.items():
        cells = [Cell(name, href="#" + slug(name))]
        for engine in engines:
            got = [r.status for r in rows if r.engine == engine]
            worst = _worst(got)
            tally = ", ".join(f"{s} {got.count(s)}" for s in SEVERITY if s in got)
            cells.append(Cell(worst, href="#" + slug(name), status=worst, title=tally) if worst else "—")
        table.append(cells)
    doc.p("Each case in each engine: the worst status of its checks (hover for the counts, click for the "
          "case). analytic is the closed forms' reference, not checked itself; the mass models run in the "
          "core only.")
    doc.table(["case"] + engines, table)


def _results(doc: Doc, ev):
    doc.h(2, RESULTS)
    doc.p("Every check (results.csv): type words into the box to filter the rows (all must match), click a "
          "column's head to sort by it.")
    rows = [r for check, found in ev.found if check.listed for r in found.rows]
    doc.table(["case"] + ROW_HEAD, [[r.case] + row_cells(r) for r in rows], sortable="results")


def _runs(doc: Doc, ev):
    doc.h(2, "Runs")
    rows = []
    for (case, engine), o in sorted(ev.results.outcomes.items()):
        r = o.result
        rows.append([case, engine, o.status, str(r.steps) if r else "—", g(r.dt, 4) if r else "—",
                     f"{o.wall_time_s:.2f}", f"{cpu_seconds(o):.3g}" if r else "—", o.message])
    doc.p("wall: the job in its pool worker; CPU: the engine's own process (YADE's time loop in its "
          "subprocess, else the pool worker's).")
    doc.table(["case", "engine", "status", "steps", "dt (s)", "wall (s)", "CPU (s)", "message"], rows)


def _metrics(doc: Doc):
    doc.h(2, "Metrics")
    doc.table(["metric", "unit", "what", "reference"],
              [[m.name, m.unit, m.description, "exact: conservation" if m.exact is not None else
                "analytic where it gives one, else the core" if m.closed_form else "the core"]
               for m in METRICS.values()])


def _repr(v) -> str:
    return "" if v is None else repr(v)


def _csv(path: Path, head: list[str], rows: list[list]):
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(head)
        writer.writerows(rows)


RESULTS_HEAD = ["case", "metric", "unit", "engine", "reference", "source", "value", "abs_error", "rel_error",
                "rtol", "atol", "bias", "tolerance_scale", "status", "tolerance_status", "reason", "message"]


def _write_csvs(ev, folder: Path):
    _csv(folder / "results.csv", RESULTS_HEAD,
         [[r.case, r.metric, r.unit, r.engine, _repr(r.expected), r.source, _repr(r.value),
           _repr(r.abs_error), _repr(r.rel_error),
           *((t.rtol, t.atol, t.bias, r.scale, r.status, t.status or "", t.reason) if (t := r.tolerance)
             else ("", "", "", r.scale, r.status, "", "")), r.message]
          for r in ev.rows])
    for check, found in ev.found:
        for name, (head, rows) in check.tables(found).items():
            _csv(folder / name, head, rows)


def build(ev, folder: Path, counts: dict, failed: list) -> Doc:
    """The report's document, verdict first; its plots and animations are written into ``folder/plots``."""
    plot_dir = folder / "plots"
    plot_dir.mkdir()
    doc = Doc()
    doc.h(1, "edem validate: the ellipse core against pymunk, YADE and theory")
    _verdict(doc, ev, counts, failed)
    page = Page(doc, plot_dir, ev.plan.context, ev.results, ev.plan.workers, counts, ev.found)
    for check, found in ev.found:
        check.note(found, page)
    contents = len(doc.blocks)
    for check, found in ev.found:
        check.section(found, page)
    _results(doc, ev)
    _runs(doc, ev)
    _metrics(doc)
    doc.insert_contents(contents)
    return doc


def write(ev, out: Path, counts: dict, failed: list, force: bool = False) -> Path:
    """Write the whole report into a temporary folder, then swap it in for ``out``
    (:func:`edem.staged`: a folder edem did not write is refused, or with ``force`` moved aside)."""
    out = Path(out)
    context = ev.plan.context
    with staged(out, "validate", force=force, preserved=PRESERVED, engines=context.engines,
                quick=context.quick) as tmp:
        doc = build(ev, tmp, counts, failed)
        (tmp / "index.md").write_text(doc.markdown(tmp))
        (tmp / "index.html").write_text(doc.html("edem validate"))
        _write_csvs(ev, tmp)
        for name in PRESERVED:
            if (out / name).is_dir():
                shutil.copytree(out / name, tmp / name, symlinks=True)
    return out
