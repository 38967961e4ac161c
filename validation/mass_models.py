"""Metrics of the mass-model cases, each with a sanity check.

Entry point for the validate harness::

    mass_model_metrics(case, result) -> list[dict]

``case`` is an :class:`edem.case.Case`, ``result`` the :class:`edem.output.RunResult` of any engine. Each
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

from edem.observables import angular_momentum, kinetic_energy, linear_momentum, potential_energy
from edem.shapes import RECTANGLE
from edem.state import State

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
