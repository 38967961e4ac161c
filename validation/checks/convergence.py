"""The convergence families: each engine's resolution knob (pymunk's polygon N, the YADE clump's n spheres,
the level set's grid n, the core's dt and stiffness) turned over a few values on a derived case of a seed
case, the error of one metric against its expected value fitted as C·h^p and checked against the order the
family's reason predicts. Its rows are in ``convergence.csv`` and the report's "Convergence" section.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from matplotlib.figure import Figure

from edem import clipped_duration, damping_ratio, engine_label, parse_engine

from ..cells import g
from ..check import Check, Failure, Found, Planned
from ..compare import FAILING
from ..derived import first_impact, tilted, wall_frame, with_dt, with_stiffness
from ..metrics import METRICS
from ..plots import save
from ..runner import Job

FAMILY_CASE = "drop_ar20_mu00"
"""The seed case most families refine, shortened to its first impact (a/b = 2, tilt 30°, frictionless)."""


@dataclass(frozen=True)
class Family:
    """One resolution knob turned over ``values``. ``prepare(seed)`` is the family's first-impact case,
    ``member(base, value)`` the (engine spec, case) of one run and ``spacing(value)`` its resolution h
    (smaller is finer). The error of ``metric`` against ``reference`` ("analytic" or "analytic-translational"
    on the base case, or "finest": the member at ``reference_value``) is fitted as C·h^p; the check asks
    the finest run to beat the coarsest and, unless ``min_order`` is None (a convergence known not to be
    monotone), p ≥ ``min_order``. ``case`` is the seed case refined, ``groups`` the metric groups measured
    (the first impact's, or ``("collide",)``)."""

    name: str
    title: str
    engine: str
    parameter: str
    values: tuple
    prepare: object
    member: object
    spacing: object
    spacing_label: str
    metric: str
    expected_order: float
    min_order: float | None
    reference: str
    reason: str
    reference_value: float | None = None
    case: str = FAMILY_CASE
    groups: tuple = ("impact",)
    placed: bool = False
    """Whether each member runs in every :func:`placements` and its error is the worst of them."""

    def jobs(self, seed) -> tuple[object, list[tuple[object, str, object]]]:
        """The base case, and (value, engine spec, case) of every member (the "finest" reference last)."""
        base = self.prepare(seed)
        values = self.values + ((self.reference_value,) if self.reference == "finest" else ())
        return base, [(v, *self.member(base, v)) for v in values]

    def placements(self, case) -> list:
        """A member's cases: itself first, then (if ``placed``) its other placements on the step grid."""
        return placements(case) if self.placed else [case]


PLACEMENT_STARTS = (0.0, 0.25, 0.5, 0.75)
"""Where in a step a placed member's contact starts: its body moved back along its approach by these
fractions of a step's travel."""
PLACEMENT_LENGTHS = (0.0, 0.25, 0.5, 0.75)
"""How a placed member's contact falls on the steps: its dt shortened so that the contact lasts these
fractions of a step longer."""


def placements(case) -> list:
    """``case`` and its 15 other placements on the step grid (:data:`PLACEMENT_STARTS` ×
    :data:`PLACEMENT_LENGTHS`). A contact that starts and ends within a step carries an error at each end that
    depends on where in its step that end falls; for a damped contact each is O(dt²), and they cancel when the
    contact lasts a whole number of steps and add when it lasts a half more. One run per dt samples that at a
    phase that drifts with dt (an order fitted to it is erratic: 1.09 for the tilted ellipse, whose worst
    error over the placements falls as dt^2.00, ``tests/core/test_timestep.py``); the worst over the 16 is the
    error bound at that dt. Body 0 approaches wall 0 along its normal at the case's speed."""
    _, n, _ = wall_frame(case)
    body = case.bodies[0]
    speed = abs(float(np.asarray(body.velocity, dtype=float) @ n))
    lasts = _contact_duration(case)
    out = []
    for length in PLACEMENT_LENGTHS:
        dt = case.dt / (1.0 + length * case.dt / lasts)
        for start in PLACEMENT_STARTS:
            if (length, start) == (0.0, 0.0):
                out.append(case)
                continue
            moved = replace(body, position=tuple(np.asarray(body.position) + start * speed * dt * n))
            out.append(replace(case, name=f"{case.name}@place{length:g},{start:g}", dt=dt,
                               bodies=(moved, *case.bodies[1:]), duration=case.duration + dt))
    return out


def _contact_duration(case) -> float:
    """The force-clipped contact time (s) of body 0 on a wall at the case's e, sized with its mass (the
    placements need it only to spread a contact's length over a step)."""
    omega = math.sqrt(case.contact.stiffness / case.bodies[0].mass)
    return clipped_duration(damping_ratio(case.contact.restitution), omega)


def _stiffer(base, k: float):
    return first_impact(with_dt(with_stiffness(base, k), 500), f"{base.name}@k{k:.0e}")


CLUMP_STIFFNESS = 1e9
"""k_n of the clump family: its overlap (~0.04 mm) stays below the rise between neighbouring spheres."""


def _dt_family(name: str, pose: str, prepare, reason: str) -> Family:
    """The core's time-step family on the first impact ``prepare(seed)``: dt = T_c/s for s = 10 … 200 against
    the run at T_c/2000, gravity off, each member's error the worst over its 16 :func:`placements`."""
    return Family(name, f"the core: time step dt = T_c/s ({pose})", "edem", "T_c/dt", (10, 20, 50, 100, 200),
                  lambda seed: replace(prepare(seed), gravity=(0.0, 0.0)),
                  lambda base, s: ("edem", with_dt(base, s)), lambda s: 1.0 / s, "dt/T_c",
                  "impact1_restitution", 2.0, 1.8, "finest", reason, reference_value=2000, placed=True)


_DT_REASON = (
    "the dashpot on the predicted full-step velocity, its first step weighted by where the contact starts "
    "(edem/_forces.py), makes a damped contact second order in dt. Each member's error is the worst over 16 "
    "placements on the step grid (4 points in a step where the contact starts × 4 fractions of a step it "
    "lasts): the errors of the contact's start and end, O(dt²) each, depend on where in their steps they "
    "fall and cancel or add with the fraction of a step the contact lasts, so one run per dt samples an "
    "error that jumps between 0 and its bound (the turning ellipse's single runs fit order 1.09). Measured "
    "against the core at T_c/2000, since the rigid limit differs by the finite-stiffness error. Gravity is "
    "off: the velocities before and after are those of the steps around the contact, and gravity adds an "
    "O(g·dt) error of where the contact falls in a step (1.6e-5 at T_c/200)")


FAMILIES = (
    Family("pymunk-N", "pymunk: ellipse as an N-gon", "pymunk", "N", (8, 16, 32, 64, 128), first_impact,
           lambda base, n: (f"pymunk:{n}", base), lambda n: 1.0 / n, "1/N", "impact1_restitution", 1.0, 0.5,
           "analytic",
           "the contact vertex lies up to π/N (in the ellipse's parameter) from the true support point, so "
           "the lever arm d, which vy+ depends on most, is off by O(1/N), erratic in N; the 1/N² of the "
           "polygon's corners enters only its area and inertia, which the adapter takes from the ellipse"),
    Family("yade-clump-n", "YADE: ellipse as a clump of n inscribed spheres (k_n = 1e9)", "yade-clump", "n",
           (3, 5, 9, 17, 33), lambda seed: first_impact(with_stiffness(seed, CLUMP_STIFFNESS)),
           lambda base, n: (f"yade-clump:{n}", base), lambda n: 1.0 / n, "1/n", "impact1_omega", 1.0, None,
           "analytic-translational",
           "which sphere touches first, and where its normal points, jumps with n: convergence is not "
           "monotone, so only the finest against the coarsest is checked. At the cases' k_n = 1e7 "
           "the 0.4 mm overlap spans several spheres for n ≳ 9, whose springs add: the contact stiffens with "
           "n instead of approaching the ellipse's, so the family runs at k_n = 1e9. Reference: the analytic "
           "impact at e' (YADE sizes the dashpot with the translational mass)"),
    _dt_family("edem-dt", "the ellipse lying flat",
               lambda seed: replace(tilted(seed, 0.0), name=f"{seed.name}@flat"),
               _DT_REASON + "; lying flat, its lever arm does not turn (as a circle)"),
    _dt_family("edem-dt-turning", "the ellipse at 30°, turning in contact", first_impact,
               _DT_REASON + "; tilted 30°, it turns during the contact, its lever arm with it"),
    Family("edem-k", "the core: stiffness k_n at dt = T_c/500", "edem", "k_n (N/m per m)",
           (1e6, 3e6, 1e7, 3e7, 1e8), first_impact, lambda base, k: ("edem", _stiffer(base, k)),
           lambda k: 1.0 / k, "1/k_n", "impact1_omega", 0.5, 0.3, "analytic",
           "the ellipse turns during the contact, whose duration ∝ k^-1/2, which moves the lever arm: "
           "error ∝ k^-1/2 against the rigid impact; dt = T_c/500 keeps the dt error (erratic in where "
           "the impact falls within a step) below it"),
    Family("yade-levelset-n", "YADE level sets: grid step h = b/n (collide_headon)", "yade-levelset", "n",
           (10, 20, 40, 80, 160), lambda seed: seed, lambda base, n: (f"yade-levelset:{n}", base),
           lambda n: 1.0 / n, "1/n", "body0_vy", 1.0, 0.8, "analytic",
           "no surface node sits exactly at an ellipse's tip, and the field's gradient there tilts the "
           "contact normal by about h/b: the head-on pair, symmetric in the core (vy+ = 0 by symmetry, the "
           "analytic value), leaves with a spurious vy+ ∝ h. A systematic first-order error, unlike the "
           "first wall impacts, where the lever arm is off by up to half a node spacing and the error falls "
           "unevenly in n (docs/engines/yade-levelset.md), so a fitted order there means nothing",
           case="collide_headon", groups=("collide",)),
)
QUICK_FAMILY = replace(FAMILIES[0], values=(8, 16, 32))
"""The one family of ``--quick``: three pymunk polygons, each a few hundred steps."""


@dataclass
class FamilyResult:
    family: Family
    expected: float | None
    source: str
    rows: list[dict]
    """Per member: value, h, the metric's value, its absolute error (None where the run failed)."""
    order: float | None
    status: str
    message: str
    extrapolated: float | None = None
    """The metric at h → 0: Richardson's extrapolation of the two finest members with the fitted order."""


def evaluate_family(family: Family, measured: dict, expected: float | None, source: str) -> FamilyResult:
    """Errors, the fitted order and the check, from ``measured``: value -> (status, the metric's values in
    the member's placements, each a float or None). A row's metric is the member's own (its first
    placement), its error the worst over the placements."""
    rows = []
    for v in family.values:
        status, values = measured[v]
        if status == "ok" and any(x is None for x in values):
            status = "not measured"
        value = values[0]
        error = (max(abs(x - expected) for x in values) if status == "ok" and expected is not None
                 else None)
        rows.append({"value": v, "h": family.spacing(v), "metric": value, "error": error, "status": status,
                     "placements": len(values)})
    bad = sorted({r["status"] for r in rows if r["status"] != "ok"})
    if bad or expected is None:
        status = next((s for s in ("missing", "refused") if s in bad), "error")
        return FamilyResult(family, expected, source, rows, None, status,
                            "runs " + ", ".join(bad) if bad else "no reference value")
    h = np.array([r["h"] for r in rows])
    err = np.array([r["error"] for r in rows])
    if np.any(err <= 0.0):
        return FamilyResult(family, expected, source, rows, None, "error",
                            "an error of exactly 0 cannot be fitted")
    order = float(np.polyfit(np.log(h), np.log(err), 1)[0])
    (h1, v1), (h2, v2) = [(r["h"], r["metric"]) for r in rows[-2:]]
    extrapolated = v2 + (v2 - v1) / ((h1 / h2) ** order - 1.0)
    finer = err[-1] < err[0]
    fast = family.min_order is None or order >= family.min_order
    need = "finest error < coarsest"
    if family.min_order is not None:
        need += f", order ≥ {family.min_order:g}"
    message = (f"fitted order {order:.2f} (expected {family.expected_order:g}); finest {err[-1]:.3g} vs "
               f"coarsest {err[0]:.3g}; extrapolated to h → 0: {extrapolated:.4g} (reference "
               f"{expected:.4g}); check: {need}")
    return FamilyResult(family, expected, source, rows, order, "pass" if finer and fast else "fail", message,
                        extrapolated)


HEADING = "Convergence"
HEAD = ["family", "parameter", "value", "h", "metric", "value_of_metric", "reference", "error", "placements",
        "run", "fitted_order", "expected_order", "extrapolated", "status"]
"""The columns of convergence.csv."""


class Convergence(Check):
    name = "convergence"

    def plan(self, context):
        """The families whose engine runs and whose seed case is selected (``--quick``: QUICK_FAMILY), each
        member in each of its placements, and the analytic run of its base case unless it is measured
        against its finest member."""
        chosen = [QUICK_FAMILY] if context.quick else list(FAMILIES)
        chosen = [f for f in chosen if f.engine in context.names and f.case in context.seed]
        jobs, planned = [], []
        for fam in chosen:
            base, members = fam.jobs(context.seed[fam.case])
            placed = {v: (spec, fam.placements(case)) for v, spec, case in members}
            keys = {v: [(c.name, engine_label(*parse_engine(spec))) for c in cases]
                    for v, (spec, cases) in placed.items()}
            jobs += [Job(c, spec, fam.groups) for spec, cases in placed.values() for c in cases]
            if fam.reference != "finest":
                jobs.append(Job(base, "analytic", fam.groups))
            planned.append((fam, keys, base.name))
        return Planned(jobs, planned, f"{len(chosen)} families")

    def evaluate(self, planned, results):
        out, outcomes = [], results.outcomes
        for fam, keys, base in planned.data:
            got = {}
            for value in fam.values:
                runs = keys[value]
                status = next((outcomes[k].status for k in runs if outcomes[k].status != "ok"), "ok")
                got[value] = (status, [results.measured.get(k, {}).get(fam.metric) for k in runs])
            if fam.reference == "finest":
                key = keys[fam.reference_value][0]
                expected = results.measured.get(key, {}).get(fam.metric)
                source = f"{key[1]} at {fam.parameter} = {fam.reference_value:g}"
            else:
                expected, source, _ = results.expected.get(base, fam.metric, fam.reference)
            out.append(evaluate_family(fam, got, expected, source))
        failed = [Failure(f"{f.status.upper()} convergence {f.family.name}: {f.message}", HEADING)
                  for f in out if f.status in FAILING]
        return Found(verdicts=[f.status for f in out], failures=failed, data=out)

    def section(self, found, page):
        if not found.data:
            return
        doc = page.doc
        doc.h(2, HEADING)
        for res in found.data:
            fam = res.family
            doc.h(3, fam.title)
            scope = " (first impact only)" if fam.groups == ("impact",) else ""
            doc.p(f"Metric {fam.metric} on {fam.case}{scope}, against {g(res.expected, 8)} from "
                  f"{res.source}; extrapolated to h → 0: {g(res.extrapolated, 6)}. Expected order "
                  f"{fam.expected_order:g}: {fam.reason}.")
            worst = (f"|error|, the worst of {res.rows[0]['placements']} placements"
                     if res.rows and res.rows[0]["placements"] > 1 else "|error|")
            doc.table([fam.parameter, f"h = {fam.spacing_label}", fam.metric, worst, "run"],
                      [[f"{r['value']:g}", g(r["h"], 4), g(r["metric"], 8), g(r["error"], 4), r["status"]]
                       for r in res.rows])
            doc.p(f"{res.status}: {res.message}")
            doc.img(plot(res, page.plots / f"convergence_{fam.name}.png"), f"convergence {fam.name}")

    def tables(self, found):
        return {"convergence.csv": (HEAD, [
            [res.family.name, res.family.parameter, r["value"], r["h"], res.family.metric, r["metric"],
             res.expected, r["error"], r["placements"], r["status"], res.order, res.family.expected_order,
             res.extrapolated, res.status] for res in found.data for r in res.rows])}


def plot(result, path):
    """|error| against resolution h on log-log axes: the measurements, the fitted C·h^p and the expected
    slope through the coarsest point."""
    fam = result.family
    rows = [r for r in result.rows if r["error"]]
    fig = Figure(figsize=(6.5, 4.5), layout="constrained")
    ax = fig.subplots()
    if rows:
        h = np.array([r["h"] for r in rows])
        err = np.array([r["error"] for r in rows])
        ax.loglog(h, err, "o", color="k", label="measured")
        for r in rows:
            ax.annotate(f"{r['value']:g}", (r["h"], r["error"]), textcoords="offset points", xytext=(4, 4),
                        fontsize=7)
        if result.order is not None:
            c = np.exp(np.polyfit(np.log(h), np.log(err), 1)[1])
            ax.loglog(h, c * h**result.order, "-", label=f"fitted: order {result.order:.2f}")
        k = np.argmax(h)
        ax.loglog(h, err[k] * (h / h[k]) ** fam.expected_order, "--",
                  label=f"expected: order {fam.expected_order:g}")
    unit = METRICS[fam.metric].unit
    ax.set_xlabel(f"h = {fam.spacing_label}")
    ax.set_ylabel(f"|{fam.metric} − reference| ({unit})")
    ax.set_title(fam.title, fontsize=10)
    ax.legend(fontsize=8)
    return save(fig, path)


CHECK = Convergence()
