"""The mass models: hundreds of bodies in the core only (``validation/cases/``, the case files beside the
seed cases), each metric passed or failed by its sanity check, and a section of the report with each
model's table, its snapshots and its energy history.

The metrics, for this check and for the ensembles (:mod:`edem_validation.checks.ensembles`)::

    mass_model_metrics(case, result) -> list[dict]

``case`` is an :class:`edem.Case`, ``result`` the :class:`edem.RunResult` of any engine. Each
dict has the keys ``metric`` (name), ``unit``, ``value`` (float), ``check`` (the condition, in words),
``passed`` (bool) and ``reason`` (why the check is a sane expectation, and the numbers behind it). The
case's name picks the metrics (an empty list for other cases):

- ``pour_*``: packing fraction of the settled bed, deepest wall overlap (no body below the floor), the
  mechanical energy decaying, the bed at rest at the end;
- ``collapse_*``: run-out distance and normalised run-out, final height, slope angle of the deposit,
  deepest wall overlap, the mechanical energy decaying;
- ``gas_*`` (no walls, no gravity): drift of the linear and the angular momentum, the energy decaying.

Energies come from ``result.energy`` when the engine gives it (kinetic + potential + elastic), else from the
trajectory's samples (kinetic + potential). Lengths use each body's support function ``h(u)``.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.collections import PatchCollection
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from edem import RECTANGLE, State, angular_momentum, kinetic_energy, linear_momentum, potential_energy

from .. import plots
from ..catalog import planned_dt
from ..cells import g
from ..check import Check, Found, Planned, failures
from ..compare import Row
from ..runner import Job

MAX_WALL_OVERLAP = 0.5
"""Deepest allowed overlap of a body with a wall, as a fraction of that body's smaller half-size."""


def mass_model_metrics(case, result) -> list[dict]:
    """The metrics of a mass-model case (see the module docstring); [] for any other case."""
    for prefix, metrics in (("pour_", _pour), ("collapse_", _collapse), ("gas_", _gas)):
        if case.name.startswith(prefix):
            return metrics(case, result)
    return []


def _metric(metric, unit, value, check, passed, reason) -> dict:
    return {"metric": metric, "unit": unit, "value": float(value), "check": check, "passed": bool(passed),
            "reason": reason}


def support(state: State, angle, ux, uy) -> np.ndarray:
    """h(u) of every body for the unit direction (ux, uy) (``angle`` may be (samples, n))."""
    c, s = np.cos(angle), np.sin(angle)
    px, py = ux * c + uy * s, -ux * s + uy * c
    rect = state.code == RECTANGLE
    return np.where(rect, state.a * np.abs(px) + state.b * np.abs(py), np.hypot(state.a * px, state.b * py))


def _samples(case, result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Trajectory samples as (samples, n) arrays of x, y, angle."""
    tr, n = result.trajectory, len(case.bodies)
    return tuple(tr[c].reshape(-1, n) for c in ("x", "y", "angle"))


def _wall_overlap(case, result) -> dict:
    """Deepest overlap of a body with a wall over all samples, relative to the body's smaller half-size."""
    state = State.from_case(case)
    x, y, angle = _samples(case, result)
    size = np.minimum(state.a, state.b)
    deepest = 0.0
    for wall in case.walls:
        nx, ny = wall.normal
        depth = support(state, angle, -nx, -ny) - ((x - wall.point[0]) * nx + (y - wall.point[1]) * ny)
        deepest = max(deepest, float((depth / size).max()))
    return _metric("deepest wall overlap", "half-size", deepest,
                   f"<= {MAX_WALL_OVERLAP} of the body's smaller half-size", deepest <= MAX_WALL_OVERLAP,
                   "a body sinking into or through the floor or a side wall would show as an overlap of the "
                   "order of its size; an impact or a load overlaps by force/stiffness, a few to 10 per cent")


def _energy(case, result) -> tuple[np.ndarray, np.ndarray]:
    """(t, total mechanical energy) per sample."""
    if result.energy is not None:
        return result.energy["t"], result.energy["total"]
    state = State.from_case(case)
    table = np.column_stack([result.trajectory[c] for c in ("x", "y", "vx", "vy", "omega")])
    total = []
    for sample in table.reshape(-1, len(case.bodies), 5):
        state.pos[:], state.vel[:], state.omega[:] = sample[:, :2], sample[:, 2:4], sample[:, 4]
        total.append(kinetic_energy(state) + potential_energy(state, case.gravity))
    return result.trajectory["t"][::len(case.bodies)], np.array(total)


def _energy_decay(case, result) -> dict:
    """The mechanical energy ends below its start and never rises above it by 0.1 % of what is lost."""
    _, total = _energy(case, result)
    lost = float(total[0] - total[-1])
    rise = float(total.max() - total[0])
    return _metric("mechanical energy lost", "J/m", lost, "> 0, and never above the start by more than 0.1 % "
                   "of it", lost > 0.0 and rise <= 1e-3 * lost, "damped, frictional contacts only dissipate "
                   f"(largest rise above the start {rise:.3g} J/m)")


def _surface(state: State, lo: float, hi: float, width: float) -> tuple[np.ndarray, np.ndarray]:
    """(bin centres, height of the highest body top in each bin) over [lo, hi] in bins of ``width``."""
    top = state.pos[:, 1] + support(state, state.angle, 0.0, 1.0)
    edges = np.arange(lo, hi + width, width)
    which = np.digitize(state.pos[:, 0], edges) - 1
    heights = np.array([top[which == k].max() if np.any(which == k) else 0.0 for k in range(len(edges) - 1)])
    return 0.5 * (edges[:-1] + edges[1:]), heights


def _diameter(state: State) -> float:
    return float(2.0 * np.sqrt(state.a * state.b).mean())


def packing_fraction(state: State, window: tuple[float, float, float, float], spacing: float) -> float:
    """Solid area fraction in ``window`` (x0, x1, y0, y1): the share of grid points at ``spacing`` inside
    some body (circles and ellipses)."""
    x0, x1, y0, y1 = window
    gx, gy = np.meshgrid(np.arange(x0, x1, spacing) + 0.5 * spacing,
                         np.arange(y0, y1, spacing) + 0.5 * spacing)
    inside = np.zeros(gx.shape, dtype=bool)
    for (cx, cy), a, b, th in zip(state.pos, state.a, state.b, state.angle, strict=True):
        i0, i1 = np.searchsorted(gx[0], [cx - a, cx + a])
        j0, j1 = np.searchsorted(gy[:, 0], [cy - a, cy + a])
        if i0 == i1 or j0 == j1:
            continue
        dx, dy = gx[j0:j1, i0:i1] - cx, gy[j0:j1, i0:i1] - cy
        u, v = dx * math.cos(th) + dy * math.sin(th), -dx * math.sin(th) + dy * math.cos(th)
        inside[j0:j1, i0:i1] |= (u / a) ** 2 + (v / b) ** 2 <= 1.0
    return float(inside.mean())


def _side_walls(case) -> tuple[float, float]:
    """x of the box's left and right walls (the walls whose normals are ±x)."""
    xs = {int(round(w.normal[0])): w.point[0] for w in case.walls if abs(w.normal[1]) < 1e-12}
    return xs.get(1, -math.inf), xs.get(-1, math.inf)


def _pour(case, result) -> list[dict]:
    state = State.from_final(case, result.final)
    d = _diameter(state)
    left, right = _side_walls(case)
    _, heights = _surface(state, left, right, 2.0 * d)
    bed = float(np.median(heights))
    window = (left + 2.0 * d, right - 2.0 * d, 2.0 * d, bed - 2.0 * d)
    phi = packing_fraction(state, window, d / 25.0)
    t, total = _energy(case, result)
    kinetic = kinetic_energy(state)
    lost = float(total[0] - total[-1])
    return [
        _metric("packing fraction of the settled bed", "1", phi, "0.70 <= φ <= 0.907",
                0.70 <= phi <= 0.907, f"solid area fraction {2 * d:.3g} m away from the walls, the floor and "
                f"the surface (bed {bed:.3g} m deep); random 2D packings of polydisperse discs and of "
                "ellipses of moderate aspect ratio lie near 0.8 (lower with friction), and no 2D packing of "
                "discs beats the hexagonal 0.907"),
        _metric("bed depth", "m", bed, "> 0", bed > 0.0, "median height of the bed's surface in bins two "
                "grains wide"),
        _wall_overlap(case, result),
        _energy_decay(case, result),
        _metric("kinetic energy left at the end", "J/m", kinetic, "<= 1e-4 × the mechanical energy lost",
                kinetic <= 1e-4 * lost, f"a settled bed is at rest: after {t[-1]:.3g} s the kinetic energy "
                f"is {kinetic / max(lost, 1e-300):.1e} of the {lost:.3g} J/m dissipated"),
    ]


def deposit_front(state: State, start: float, gap: float) -> tuple[float, int]:
    """(x of the deposit's front, number of bodies beyond it): the union of the bodies' x extents from
    ``start`` on, up to the first hole wider than ``gap``; isolated bodies beyond it have rolled away."""
    half = support(state, state.angle, 1.0, 0.0)
    order = np.argsort(state.pos[:, 0] - half)
    reach = start
    for k in order:
        if state.pos[k, 0] - half[k] > reach + gap:
            break
        reach = max(reach, state.pos[k, 0] + half[k])
    return reach, int(np.sum(state.pos[:, 0] - half > reach))


def _collapse(case, result) -> list[dict]:
    start, state = State.from_case(case), State.from_final(case, result.final)
    d = _diameter(state)
    wall = _side_walls(case)[0]
    length = float(np.max(start.pos[:, 0] + support(start, start.angle, 1.0, 0.0))) - wall
    height = float(np.max(start.pos[:, 1] + support(start, start.angle, 0.0, 1.0)))
    aspect = height / length
    front, runaways = deposit_front(state, wall, d)
    run_out = front - wall - length
    xs, heights = _surface(state, wall, front, 2.0 * d)
    final_height = float(heights.max())
    slope = (heights >= 0.2 * final_height) & (heights <= 0.8 * final_height)
    fit = np.polyfit(xs[slope], heights[slope], 1)[0] if slope.sum() >= 2 else math.nan
    angle = math.degrees(math.atan(-fit))
    normalised = run_out / length
    return [
        _metric("run-out distance", "m", run_out, "> 0", run_out > 0.0, f"front of the deposit {front:.3g} m "
                f"from the wall (the union of the bodies' extents up to the first hole wider than a grain; "
                f"{runaways} bodies rolled beyond it), less the column's width {length:.3g} m"),
        _metric("normalised run-out (L_f − L_i)/L_i", "1", normalised, f"between 0.5a and 4a (a = H_i/L_i = "
                f"{aspect:.2f})", 0.5 * aspect <= normalised <= 4.0 * aspect,
                "columns of aspect ratio a ≲ 3 spread to about 1–2 a in experiments and 2D simulations "
                "(Lajeunesse et al. 2005, Staron & Hinch 2005); the band is wide because discs without "
                "rolling resistance run out further"),
        _metric("final height H_f/H_i", "1", final_height / height, "between 0.2 and 1", 0.2 <= final_height /
                height <= 1.0, f"a column of aspect ratio {aspect:.2f} loses height as it spreads; it cannot "
                "grow"),
        _metric("slope angle of the deposit", "deg", angle, "between 3° and 35°", 3.0 <= angle <= 35.0,
                "least-squares slope of the surface where it is 20–80 % of the deposit's height; a collapse "
                "deposit lies flatter than the material's angle of repose (≈ 25–30° for μ = 0.5)"),
        _wall_overlap(case, result),
        _energy_decay(case, result),
    ]


def _gas(case, result) -> list[dict]:
    start, end = State.from_case(case), State.from_final(case, result.final)
    scale = float(np.sum(start.mass * np.hypot(*start.vel.T)))
    size = float(np.abs(np.concatenate([start.pos, end.pos])).max())
    drift = float(np.abs(linear_momentum(end) - linear_momentum(start)).max()) / scale
    turn = abs(angular_momentum(end) - angular_momentum(start)) / (scale * size)
    return [
        _metric("linear momentum drift", "1", drift, "<= 1e-12 of Σ m|v|", drift <= 1e-12,
                "no walls and no gravity: every contact force acts on both bodies, equal and opposite"),
        _metric("angular momentum drift", "1", turn, "<= 1e-12 of Σ m|v| × the extent", turn <= 1e-12,
                "no walls and no gravity: each contact's force acts at one point on both bodies"),
        _energy_decay(case, result),
    ]


SHAPE_EFFECT = ("packing fraction of the settled bed", "run-out distance",
                "normalised run-out (L_f − L_i)/L_i", "slope angle of the deposit")
"""The metrics compared between a ``*_ellipses`` case and its ``*_circles`` twin."""


def _body_steps(case) -> float:
    """Bodies × steps: a case's cost in the core, by which the mass models enter the pool (biggest first)."""
    return len(case.bodies) * case.duration / planned_dt(case)


def _failure_line(r: Row) -> str:
    return (f"{r.status.upper()} {r.case} {r.metric} [{r.engine}]: value {g(r.value)} {r.unit}, sanity check "
            f"{r.source}: {r.message}")


class MassModels(Check):
    name = "mass_models"
    priority = 1

    def plan(self, context):
        jobs = [Job(c, "edem", ()) for c in sorted(context.mass, key=_body_steps, reverse=True)]
        return Planned(jobs, None, f"{len(context.mass)} mass models")

    def evaluate(self, planned, results):
        """Each mass model's metrics in the core, passed or failed by their sanity checks; one row with the
        run's status instead when the run did not succeed."""
        rows = []
        for case in results.context.mass:
            outcome = results.outcomes[(case.name, "edem")]
            if outcome.status != "ok":
                rows.append(Row(case.name, "run", "", "edem", None, None, "the core runs the case", None,
                                outcome.status, outcome.message))
                continue
            rows += [Row(case.name, m["metric"], m["unit"], "edem", m["value"], None, m["check"], None,
                         "pass" if m["passed"] else "fail", m["reason"])
                     for m in mass_model_metrics(case, outcome.result)]
        matrix = {c.name: [r for r in rows if r.case == c.name] for c in results.context.mass}
        return Found(rows, failures=failures(rows, lambda r: r.case, _failure_line), matrix=matrix)

    def section(self, found, page):
        mass, doc = page.context.mass, page.doc
        if not mass:
            return
        doc.h(2, "Mass models")
        doc.p("Hundreds of bodies in the core only; each metric passes or fails its sanity check (a physical "
              "expectation, not a reference value), and a failed check fails the run. These flows are "
              "chaotic: a change at round-off level moves their outcome. Measured: the kernels' contact "
              "routine changed between two runs that agree on every force to 1e-14, and the collapse's "
              "normalised run-out went from 3.49 to 3.39, its deposit slope from 13.7° to 15.5°, the pour's "
              "packing fraction from 0.8378 to 0.8380. Read these numbers as one sample of a spread of a few "
              "per cent (a degree or two for the slope); the checks' bands are wide against it.")
        _shape_effect(doc, found.rows)
        for case in mass:
            doc.h(3, case.name)
            doc.p(case.description)
            doc.table(["metric", "unit", "value", "sanity check", "status", "reason"],
                      [[r.metric, r.unit, g(r.value), r.source, r.status, r.message]
                       for r in found.rows if r.case == case.name])
            outcome = page.results.outcomes[(case.name, "edem")]
            if outcome.status == "ok":
                doc.img(snapshot(case, outcome.result, page.plots / f"{case.name}_snapshot.png"),
                        f"{case.name} final configuration")
                plots.energy_image(doc, case, outcome.result, page.plots)


def _shape_effect(doc, rows):
    """Ellipses against circles, side by side, for every mass model run with both."""
    values = {(r.case, r.metric): r for r in rows}
    table = []
    for (case, metric), e in values.items():
        c = values.get((case.removesuffix("_ellipses") + "_circles", metric))
        if case.endswith("_ellipses") and metric in SHAPE_EFFECT and c is not None:
            ratio = e.value / c.value if c.value else None
            table.append([case.removesuffix("_ellipses"), metric, e.unit, g(e.value, 4), g(c.value, 4),
                          g(ratio, 3)])
    if table:
        doc.p("The shape effect: the same model with polydisperse ellipses and with circles.")
        doc.table(["model", "metric", "unit", "ellipses", "circles", "ellipses / circles"], table)


SNAPSHOTS = 4
"""How many times a mass model's snapshot shows, evenly spaced from the start to the end."""
ASPECT_RANGE = (1.0, 2.5)
"""The snapshots' colour scale of aspect ratios, the same in every one: a circle to the mass models' most
elongated ellipse."""


def _draw_bodies(ax, case, states, a, b):
    bodies = PatchCollection([Ellipse((x, y), 2 * a[k], 2 * b[k], angle=np.degrees(angle))
                              for k, (x, y, angle) in enumerate(states)], cmap="viridis", clim=ASPECT_RANGE,
                             edgecolor="k", linewidth=0.3)
    bodies.set_array(np.maximum(a, b) / np.minimum(a, b))
    ax.add_collection(bodies)
    for wall in case.walls:
        (px, py), (nx, ny) = wall.point, wall.normal
        ax.axline((px, py), (px - ny, py + nx), color="k", lw=1.5)
    return bodies


def snapshot(case, result, path):
    """The configuration at :data:`SNAPSHOTS` times, start to end: every body as its ellipse (a circle when
    a = b), coloured by its aspect ratio, and the walls, on equal axes in metres, the same in every panel."""
    traj, n = result.trajectory, len(case.bodies)
    samples = len(traj["t"]) // n
    picks = np.unique(np.linspace(0, samples - 1, SNAPSHOTS).round().astype(int))
    frames = [np.column_stack([traj[k][s * n:(s + 1) * n] for k in ("x", "y", "angle")]) for s in picks]
    a, b = np.array([[body.shape.a, body.shape.b] for body in case.bodies]).T
    r = np.maximum(a, b)
    every = np.vstack(frames)
    x, y, rr = every[:, 0], every[:, 1], np.tile(r, len(frames))
    wx, wy = [w.point[0] for w in case.walls], [w.point[1] for w in case.walls]
    x0, x1 = min([(x - rr).min(), *wx]), max([(x + rr).max(), *wx])
    y0, y1 = min([(y - rr).min(), *wy]), max([(y + rr).max(), *wy])
    pad = 0.04 * max(x1 - x0, y1 - y0)
    ratio = (y1 - y0 + 2 * pad) / (x1 - x0 + 2 * pad)
    fig = Figure(figsize=(12, min(9.0, max(3.0, 6 * ratio + 1.0) * 2)), layout="constrained")
    axes = fig.subplots(2, (len(frames) + 1) // 2, squeeze=False).ravel()
    for ax, s, states in zip(axes, picks, frames, strict=False):
        bodies = _draw_bodies(ax, case, states, a, b)
        ax.set_xlim(x0 - pad, x1 + pad)
        ax.set_ylim(y0 - pad, y1 + pad)
        ax.set_aspect("equal")
        ax.set_title(f"t = {traj['t'][s * n]:.3g} s", fontsize=9)
        ax.tick_params(labelsize=7)
    fig.colorbar(bodies, ax=axes.tolist(), label="aspect ratio (major / minor axis)", shrink=0.6)
    fig.suptitle(f"{case.name}: the core's configuration at {len(frames)} times, {n} bodies (x, y in m)",
                 fontsize=10)
    return plots.save(fig, path)


CHECK = MassModels()
