"""The tilt sweep: a seed drop turned to each tilt, first impact only, in the engines that model its shape;
its rows are the case tables' (the same tolerances file), its theory the analytic impact at every degree, at
the case's e and at YADE's e'."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from edem import EdemError, run_engine

from ... import derived, metrics
from ...cells import ROW_HEAD, row_cells
from ...plots import save
from ...runner import Job

TILT_CASE = "drop_ar20_mu00"
TILTS = (0, 15, 30, 45, 60, 75, 90)
TILT_METRICS = ("impact1_restitution", "impact1_omega")
TILT_ENGINES = ("edem", "analytic", "pymunk", "yade-clump", "yade-levelset")
TILT_SKIPPED = ("yade-circle: the equal-area circle is shape-blind, its first impact is the same at every "
                "tilt (vy+/v0 = e, ω = 0), and at most tilts it would start inside the floor a first-impact "
                "case leaves just below the ellipse")
CURVE_STEP = 1.0
"""Degrees between the points of the analytic curves drawn in the tilt plot."""
HEADING = "Tilt sweep"


def plan(context) -> tuple[list, list[Job], list[tuple]]:
    """The tilted cases (none in ``--quick`` or without the seed drop), their runs and their checks
    (case, metric, engine)."""
    if TILT_CASE not in context.seed or context.quick:
        return [], [], []
    cases = [derived.tilted(context.seed[TILT_CASE], d) for d in TILTS]
    names = context.names
    engines = [names[n] for n in TILT_ENGINES if n in names]
    jobs = [Job(c, e, metrics.FIRST_IMPACT) for c in cases for e in engines]
    checks = [(c.name, m, e) for c in cases for m in TILT_METRICS for e in engines if e != "analytic"]
    return cases, jobs, checks


def tilt_curves(seed, run_analytic) -> dict[str, np.ndarray]:
    """The analytic curves of the sweep: tilt (deg), vy+/v0 and ω at the case's e and at YADE's e'."""
    rows = []
    for deg in np.arange(0.0, 90.0 + 0.5 * CURVE_STEP, CURVE_STEP):
        case = derived.tilted(seed, float(deg))
        rigid = run_analytic(case)
        soft = run_analytic(derived.with_restitution(case, derived.translational_dashpot_restitution(case,
                                                                                                      rigid)))
        rows.append([deg] + [r.impacts[0]["post"]["vy"] / -r.impacts[0]["pre"]["vy"] for r in (rigid, soft)]
                    + [r.impacts[0]["post"]["omega"] for r in (rigid, soft)])
    data = np.array(rows)
    return {"tilt": data[:, 0], "restitution": data[:, 1], "restitution_translational": data[:, 2],
            "omega": data[:, 3], "omega_translational": data[:, 4]}


def evaluate(cases: list, seed, measured: dict) -> dict:
    """The sweep's analytic curves (None when the analytic engine refused a tilt: the rows stand, the plot
    has none) and each engine's measurements (label -> {"tilt", metric: [...]})."""
    try:
        curves = tilt_curves(seed, lambda case: run_engine("analytic", case))
    except EdemError:
        curves = None
    points = {}
    for case in cases:
        tilt = float(case.name.rsplit("@tilt", 1)[1])
        for (c, engine), m in measured.items():
            if c == case.name:
                data = points.setdefault(engine, {"tilt": [], **{k: [] for k in TILT_METRICS}})
                data["tilt"].append(tilt)
                for k in TILT_METRICS:
                    data[k].append(m.get(k, float("nan")))
    return {"cases": cases, "curves": curves, "points": points}


def section(sweep: dict, rows: list, page) -> None:
    doc = page.doc
    doc.h(2, HEADING)
    doc.p(f"{TILT_CASE} turned to each tilt, first impact only. Not run: {TILT_SKIPPED}.")
    names = {c.name for c in sweep["cases"]}
    doc.table(["case"] + ROW_HEAD, [[r.case] + row_cells(r) for r in rows if r.case in names])
    if sweep["curves"]:
        doc.img(plot(sweep["curves"], sweep["points"], page.plots / "tilt_sweep.png"), "tilt sweep")
    else:
        doc.p("No analytic curves: the analytic engine did not run on every tilt.")


def plot(curves: dict, points: dict, path):
    """Apparent restitution and post-impact spin against tilt: analytic curves at e and at YADE's e', and
    each engine's measurements (``points``: label -> {"tilt", metric: array})."""
    fig = Figure(figsize=(12, 4.5), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, metric, label in ((axes[0], "restitution", "vy+/v0 (1)"), (axes[1], "omega", "ω after (rad/s)")):
        ax.plot(curves["tilt"], curves[metric], "-", color="k", label="analytic (e)")
        ax.plot(curves["tilt"], curves[f"{metric}_translational"], ":", color="k",
                label="analytic (e', YADE's dashpot)")
        for engine, data in points.items():
            ax.plot(data["tilt"], data[f"impact1_{metric}"], "o", ms=5, label=engine, alpha=0.8)
        ax.set_xlabel("tilt (deg)")
        ax.set_ylabel(label)
        ax.axhline(0.0, color="grey", lw=0.5)
    axes[0].legend(fontsize=8)
    fig.suptitle("tilt sweep: a/b = 2 ellipse dropped on a frictionless floor, first impact")
    return save(fig, path)
