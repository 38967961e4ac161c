"""The accuracy–cost frontier: each engine's approximation knob (pymunk's N, the YADE clump's n, the level
set's n, the core's dt) turned over its convergence family's values on a drop's first impact and on the
head-on collision, each run's error against rigid-body impact theory set against its CPU cost.

Error: the post-impact velocities' error in the kinetic-energy norm, relative to the incoming motion,
√(Σ m|Δv|² + I Δω²) / √(Σ m|v₀|² + I ω₀²) over the bodies. One number per run whatever the engine gets wrong
(restitution, spin, a spurious sideways velocity), zero-safe where a reference component is 0 (the
head-on pair's vy⁺), and weighting translation and spin by the energy they carry: 1 % is 1 % of the impact.
Cost: CPU seconds per simulated second, the engine's own process: YADE's time loop (``O.run``) in its
subprocess, timed there; the pool worker's for the engines that run in it (the core, pymunk), set-up
included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from matplotlib.figure import Figure

from edem import engine_label, parse_engine

from ..cells import g, pct
from ..check import Check, Found, Planned
from ..derived import first_impact
from ..document import Doc
from ..plots import save
from ..runner import Job, cpu_seconds
from .convergence import FAMILIES, FAMILY_CASE

CASES = {"drop": (FAMILY_CASE, ("impact",)), "collision": ("collide_headon", ("collide",))}
"""label -> (seed case, metric groups); the drop is taken to its first impact (derived.first_impact)."""
VELOCITIES = {"impact": [("impact1_vx", "impact1_vy", "impact1_omega")],
              "collide": [(f"body{k}_vx", f"body{k}_vy", f"body{k}_omega") for k in (0, 1)]}
"""Per metric group, each body's post-impact (vx, vy, ω) metrics."""
KNOBS = ("pymunk-N", "yade-clump-n", "yade-levelset-n", "edem-dt")
"""The convergence families whose knob and values the frontier turns."""
THRESHOLDS = (0.01, 0.03, 0.10)
METRIC = ("error: the post-impact velocities' error in the kinetic-energy norm relative to the incoming "
          "motion, √(Σ m|Δv|² + IΔω²)/√(Σ m|v₀|² + Iω₀²), against rigid-body impact theory (at YADE's e' "
          "for the clumps, whose dashpot takes the translational mass: a law, not a resolution, difference); "
          "one number per run whatever the approximation gets wrong (restitution, spin, the head-on pair's "
          "spurious vy⁺, where the reference is 0 and a relative error per component is undefined), 1 % "
          "being 1 % of the impact. Cost: CPU seconds per simulated second of the engine's own process: "
          "YADE's time loop (O.run) timed in its subprocess, start-up and scene building left out; the core "
          "and pymunk in the pool worker, set-up included (a first-impact run lasts milliseconds of "
          "simulated time, so a fixed cost weighs).")


@dataclass(frozen=True)
class Point:
    case: str  # "drop" or "collision"
    engine: str  # the engine's name (pymunk, yade-clump, ...)
    parameter: str
    value: float
    error: float | None
    cost: float | None
    status: str


def _knobs():
    return [f for f in FAMILIES if f.name in KNOBS]


def _base(label: str, seed):
    return first_impact(seed) if label == "drop" else seed


def members(seeds: dict) -> list[tuple[str, object, str, object, tuple]]:
    """(case label, family, value, engine spec, case, base case) of every frontier run on the seed cases
    present (the base: the case whose analytic run is the reference; a dt member is a copy of it)."""
    out = []
    for label, (name, _) in CASES.items():
        if name in seeds:
            base = _base(label, seeds[name])
            out += [(label, fam, v, *fam.member(base, v), base) for fam in _knobs() for v in fam.values]
    return out


def jobs(seeds: dict, engines: dict, quick: bool) -> list[Job]:
    """The frontier's runs (none in ``--quick``: its frontier holds what the quick family ran), each engine
    in ``engines`` (name -> spec) only, and the analytic reference of each case."""
    if quick:
        return []
    out = [Job(case, spec, CASES[label][1]) for label, fam, _, spec, case, _ in members(seeds)
           if fam.engine in engines]
    if "analytic" in engines:
        out += [Job(_base(label, seeds[name]), "analytic", groups) for label, (name, groups) in CASES.items()
                if name in seeds]
    return out


def _error(case, groups, values: dict, expected: dict) -> float | None:
    num = den = 0.0
    for body, names in zip(case.bodies, VELOCITIES[groups[0]], strict=True):
        if any(n not in values or expected.get(n) is None for n in names):
            return None
        dvx, dvy, dw = (values[n] - expected[n] for n in names)
        num += body.mass * (dvx * dvx + dvy * dvy) + body.inertia * dw * dw
        den += body.mass * math.hypot(*body.velocity) ** 2 + body.inertia * body.spin ** 2
    return math.sqrt(num / den)


def evaluate(seeds: dict, results) -> list[Point]:
    """Every frontier run that was planned (by :func:`jobs` or a convergence family) as a Point."""
    points = []
    for label, fam, value, spec, case, base in members(seeds):
        outcome = results.outcomes.get((case.name, engine_label(*parse_engine(spec))))
        if outcome is None:
            continue
        groups = CASES[label][1]
        kind = "analytic" if fam.reference == "finest" else fam.reference
        names = [n for body in VELOCITIES[groups[0]] for n in body]
        expected = {}
        for n in names:
            value_n, _, origin = results.expected.get(base.name, n, kind)
            expected[n] = value_n if origin != "edem" else None
        error = cost = None
        if outcome.status == "ok":
            error = _error(case, groups, results.measured.get(outcome.job.key, {}), expected)
            cost = cpu_seconds(outcome) / case.duration
        status = outcome.status if outcome.status != "ok" else "ok" if error is not None else "not measured"
        points.append(Point(label, fam.engine, fam.parameter, value, error, cost, status))
    return points


def cheapest(points: list[Point]) -> list[dict]:
    """Per case and engine, the cheapest setting whose error is within each of :data:`THRESHOLDS`."""
    out = []
    for label in CASES:
        for engine in dict.fromkeys(p.engine for p in points if p.case == label):
            runs = [p for p in points if p.case == label and p.engine == engine and p.error is not None]
            row = {"case": label, "engine": engine, "parameter": next(p.parameter for p in points
                                                                      if p.engine == engine)}
            for t in THRESHOLDS:
                within = [p for p in runs if p.error <= t]
                row[t] = min(within, key=lambda p: p.cost) if within else None
            out.append(row)
    return out


HEADING = "Accuracy–cost frontier"


class Frontier(Check):
    name = "frontier"

    def plan(self, context):
        runs = jobs(context.seed, context.names, context.quick)
        return Planned(runs)

    def evaluate(self, planned, results):
        return Found(data=evaluate(results.context.seed, results))

    def section(self, found, page):
        if found.data:
            _section(found.data, page)


def _section(points: list, page) -> None:
    doc = page.doc
    doc.h(2, HEADING)
    doc.p("Each engine's approximation knob (pymunk's polygon N, the YADE clump's n spheres, the level set's "
          "grid n, the core's dt = T_c/s) over its convergence family's values, on the first impact of "
          f"{FAMILY_CASE} (drop) and on collide_headon (collision). Metric: " + METRIC)
    if page.context.quick:
        doc.p("--quick runs no frontier runs of its own: this is the quick family (pymunk N = 8, 16, 32).")
    left, right = Doc(), Doc()
    right.img(plot(points, page.plots / "frontier.png"), "accuracy-cost frontier")
    left.p("The cheapest setting of each engine that reaches each error (its CPU s per simulated s):")
    levels = THRESHOLDS
    left.table(["case", "engine"] + [f"≤ {t:.0%}" for t in levels],
               [[row["case"], row["engine"], *(_setting(row["parameter"], row[t]) for t in levels)]
                for row in cheapest(points)])
    doc.columns(left, right)
    runs = Doc()
    runs.table(["case", "engine", "knob", "error", "CPU s / simulated s", "run"],
               [[p.case, p.engine, f"{p.parameter} = {p.value:g}", pct(p.error).lstrip("+"), g(p.cost, 3),
                 p.status] for p in points])
    doc.details("every run of the frontier", runs)


def _setting(parameter: str, point) -> str:
    return f"{parameter} = {point.value:g} ({g(point.cost, 3)})" if point else "not reached"


def plot(points: list, path):
    """Error against CPU seconds per simulated second, log-log, one line per engine and case (drop: solid,
    collision: dashed), each point labelled with its knob's value; the thresholds as dotted lines."""
    fig = Figure(figsize=(8, 5.5), layout="constrained")
    ax = fig.subplots()
    colours = {}
    for (case, engine) in dict.fromkeys((p.case, p.engine) for p in points):
        runs = sorted((p for p in points if (p.case, p.engine) == (case, engine) and p.error and p.cost),
                      key=lambda p: p.cost)
        if not runs:
            continue
        colour = colours.setdefault(engine, f"C{len(colours)}")
        ax.loglog([p.cost for p in runs], [p.error for p in runs], "o-" if case == "drop" else "s--",
                  color=colour, label=f"{engine} ({case}, {runs[0].parameter})", ms=4, lw=1.2)
        for p in runs:
            ax.annotate(f"{p.value:g}", (p.cost, p.error), textcoords="offset points", xytext=(3, 3),
                        fontsize=6, color=colour)
    for t in THRESHOLDS:
        ax.axhline(t, color="grey", lw=0.6, ls=":")
        ax.annotate(f"{t:.0%}", (1.0, t), xycoords=("axes fraction", "data"), fontsize=7, color="grey",
                    ha="right", va="bottom")
    ax.set_xlabel("cost: CPU s per simulated s")
    ax.set_ylabel("error: post-impact velocities, energy norm, relative")
    ax.set_title("accuracy–cost frontier (lower left is better)", fontsize=10)
    ax.legend(fontsize=7)
    return save(fig, path)


CHECK = Frontier()
