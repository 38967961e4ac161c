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

from edem.engines import engine_label, parse_engine

from . import families
from .runner import Job

CASES = {"drop": (families.FAMILY_CASE, ("impact",)), "collision": ("collide_headon", ("collide",))}
"""label -> (seed case, metric groups); the drop is taken to its first impact (families.first_impact)."""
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
    return [f for f in families.FAMILIES if f.name in KNOBS]


def _base(label: str, seed):
    return families.first_impact(seed) if label == "drop" else seed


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


def _error(case, groups, values: dict, reference: dict) -> float | None:
    num = den = 0.0
    for body, names in zip(case.bodies, VELOCITIES[groups[0]], strict=True):
        if any(n not in values or reference.get(n) is None for n in names):
            return None
        dvx, dvy, dw = (values[n] - reference[n] for n in names)
        num += body.mass * (dvx * dvx + dvy * dvy) + body.inertia * dw * dw
        den += body.mass * math.hypot(*body.velocity) ** 2 + body.inertia * body.spin ** 2
    return math.sqrt(num / den)


def cpu_seconds(outcome) -> float:
    """The run's CPU time: YADE's time loop, timed in its subprocess, else the pool worker's."""
    return outcome.result.parameters.get("yade_run_cpu_s", outcome.cpu_time_s)


def evaluate(plan, outcomes: dict, measured: dict, refs) -> list[Point]:
    """Every frontier run that was planned (by :func:`jobs` or a convergence family) as a Point."""
    seeds = {c.name: c for c in plan.cases}
    points = []
    for label, fam, value, spec, case, base in members(seeds):
        outcome = outcomes.get((case.name, engine_label(*parse_engine(spec))))
        if outcome is None:
            continue
        groups = CASES[label][1]
        kind = "analytic" if fam.reference == "finest" else fam.reference
        names = [n for body in VELOCITIES[groups[0]] for n in body]
        reference = {}
        for n in names:
            ref, _, origin = refs.get(base.name, n, kind)
            reference[n] = ref if origin != "edem" else None
        error = cost = None
        if outcome.status == "ok":
            error = _error(case, groups, measured.get(outcome.job.key, {}), reference)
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
