"""What keeps a run honest: the cost budget before it starts, notes on accuracy, checks while it runs and a
progress line.

* **Budget.** Every engine's run is estimated as steps × the cost of a step before it starts: its elements
  (a body each, or as many as :meth:`~edem._engines.Engine.element_count` makes of it: pymunk's polygon
  vertices, a YADE clump's spheres, a level set's surface nodes), the pairs an engine without a neighbour
  search tests, and the step's fixed cost (:attr:`~edem._engines.Engine.step_overhead`: a step of one body
  costs the core 2 µs, eleven bodies' worth), in body-steps (:func:`step_cost`). Above
  :data:`MAX_BODY_STEPS` (1e10, about half an hour of the core's ellipses; ``--max-body-steps`` or
  ``EDEM_MAX_BODY_STEPS`` override it) the run is refused (:class:`CaseError`, exit 2) with the estimate and
  the field most responsible, judged by how far each factor of the estimate lies from an ordinary case
  (:data:`ORDINARY`); so is a case whose bodies' precomputed fields (a level set's grids) would hold more than
  :data:`MAX_GRID_POINTS`.
* **Notes** (a line on stderr, not a Python warning): a dt above :func:`edem._timestep.accuracy_limit` with
  the first-impact restitution the integrator will produce; an ``output_interval`` below dt (every step is
  sampled).
* **Checks** every 64 steps and at every sample (:class:`Watch`): non-finite numbers or energy, energy
  growth without a source, a contact overlap above :data:`OVERLAP_LIMIT` of the smaller body's smaller
  half-size, a body moving more than :data:`CROSSING_LIMIT` of its smaller half-size in one step. Each stops
  the run with :class:`SimulationBlowUp` (exit 1) and says what happened.
* **Progress**: a line on stderr after :attr:`Progress.first` s and then every :attr:`Progress.every` s of
  wall time (TTY or not): simulated time, steps/s, body-steps/s, ETA.
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import replace

import numpy as np

from ._errors import CaseError, EdemError, SimulationBlowUp
from ._timestep import MIN_STEPS_PER_RUN, verlet_restitution

MAX_BODY_STEPS = 1e10
"""Default budget of a run in body-steps."""
BUDGET_VARIABLE = "EDEM_MAX_BODY_STEPS"
MAX_TRAJECTORY_ROWS = 1e8
"""Most trajectory rows (body samples) a run may write, in every engine."""
MAX_GRID_POINTS = 1e7
"""Most points the fields an engine builds for the bodies before it runs may hold together (a level set's
grids: measured about 140 bytes per point in edem's process, which computes them and writes them as JSON,
and YADE holds them again: 1e7 points are about 1.4 GB in each)."""
ORDINARY = {"duration": 1.0, "bodies": 1e4, "stiffness": 1e6, "density": 2650.0, "size": 0.01}
"""An ordinary case (s, body-steps a step, N/m, kg/m³, m; k_t/k_n = 1, the engine at its default
resolution): the budget's refusal names the factor farthest from it."""
ENERGY_GROWTH_LIMIT = 0.05
"""A run stops when its mechanical energy exceeds the start's by this fraction of the energy scale."""
OVERLAP_LIMIT = 0.25
"""Largest contact overlap, as a fraction of the smaller body's smaller half-size (DEM runs at ≲ 1 %)."""
CROSSING_LIMIT = 0.25
"""Largest distance a body's point may move in one step, as a fraction of its smaller half-size."""


def note(text: str) -> None:
    print(f"edem: note: {text}", file=sys.stderr, flush=True)


def budget(limit: float | None = None) -> float:
    """The run budget: ``limit`` if given, else ``EDEM_MAX_BODY_STEPS``, else :data:`MAX_BODY_STEPS`."""
    source = "--max-body-steps"
    if limit is None:
        text = os.environ.get(BUDGET_VARIABLE)
        if text is None:
            return MAX_BODY_STEPS
        source = BUDGET_VARIABLE
        try:
            limit = float(text)
        except ValueError:
            limit = math.nan
    if not limit > 0 or not math.isfinite(limit):
        raise EdemError(f"--max-body-steps: {source} must be a positive number, got {limit!r}")
    return float(limit)


def run_dt(case) -> float:
    """The dt every stepping engine runs ``case`` at: the case's, else the default (``case.resolved.dt``)."""
    return case.resolved.dt


def run_steps(case, dt: float) -> int:
    return max(1, math.ceil(case.duration / dt - 1e-9))


def step_cost(engine, elements: float, bodies: int) -> float:
    """Body-steps of one step of ``engine`` (an :class:`edem._engines.Engine`) over ``bodies`` bodies made of
    ``elements`` elements: the elements, the pairs an engine without a neighbour search tests
    (:attr:`~edem._engines.Engine.pair_cost`) and the step's fixed cost."""
    return elements + engine.pair_cost * bodies * (bodies - 1) / 2 + engine.step_overhead


def _per_step(case, engine, resolution: int | None) -> float:
    """Body-steps of one step of ``case`` in ``engine`` at ``resolution`` (:func:`step_cost`)."""
    count = engine.element_count()
    return step_cost(engine, float(sum(count(b.shape, resolution) for b in case.bodies)), len(case.bodies))


def _causes(case, dt: float, engine, resolution: int | None):
    """(log10 of how far each factor of the estimate lies beyond an ordinary case, field, what it is)."""
    resolved = case.resolved
    tc = resolved.contact_time
    mobile = max(range(len(case.bodies)), key=lambda k: 1.0 / case.bodies[k].mass)
    body = case.bodies[mobile]
    size = min(body.shape.a, body.shape.b)
    dt_tc = tc / 50.0
    law = case.contact
    ordinary_ratio = replace(case, contact=replace(law, tangential_stiffness_ratio=1.0))
    base = _per_step(case, engine, engine.default_resolution)
    out = [
        (math.log10(case.duration / ORDINARY["duration"]), "duration", f"duration = {case.duration:g} s"),
        (math.log10(base / ORDINARY["bodies"]), "bodies",
         f"{len(case.bodies)} bodies ({base:.3g} body-steps a step in {engine.name or 'this engine'})"),
        (0.5 * math.log10(law.stiffness / ORDINARY["stiffness"]), "contact.stiffness",
         f"contact.stiffness = {law.stiffness:g} N/m (T_c = {tc:.3g} s)"),
        (math.log10(resolved.omega_max / ordinary_ratio.resolved.omega_max),
         "contact.tangential_stiffness_ratio",
         f"contact.tangential_stiffness_ratio = {law.tangential_stiffness_ratio:g} (the tangential stiffness "
         f"{law.tangential_stiffness:g} N/m sets T_c = {tc:.3g} s)"),
        (0.5 * math.log10(ORDINARY["density"] / body.density), f"bodies[{mobile}].density",
         f"bodies[{mobile}].density = {body.density:g} kg/m³, the lightest body's (T_c = {tc:.3g} s)"),
        (math.log10(ORDINARY["size"] / size), f"bodies[{mobile}].a",
         f"bodies[{mobile}] half-size {size:g} m, the lightest body's (T_c = {tc:.3g} s)"),
        (math.log10(resolved.damping_factor), "contact.restitution",
         f"contact.restitution = {law.restitution:g} (damping ratio "
         f"{resolved.worst_damping_ratio:.3g}: dt = T_c/(50·2ζ))"),
    ]
    if resolution != engine.default_resolution:
        per_step = _per_step(case, engine, resolution)
        out.append((math.log10(per_step / base), "--engine",
                    f"{engine.name}:{resolution}, a step {per_step / base:.3g} times the cost of "
                    f"{engine.name}:{engine.default_resolution}'s"))
    if case.dt is not None:
        out.append((math.log10(dt_tc / case.dt), "dt", f"dt = {case.dt:g} s (T_c/50 = {dt_tc:.3g} s)"))
    elif dt < dt_tc / resolved.damping_factor:
        field, what = (("output_interval", f"output_interval = {dt:g} s") if dt == case.output_interval
                       else ("duration", f"duration/{MIN_STEPS_PER_RUN} = {dt:g} s"))
        out.append((math.log10(dt_tc / resolved.damping_factor / dt), field, f"{what} caps the default dt"))
    return out


def preflight(case, engine, resolution: int | None, limit: float | None = None) -> None:
    """Refuse (:class:`CaseError`) a run of ``engine`` (an :class:`edem._engines.Engine`) estimated above the
    budget, or whose trajectory would exceed :data:`MAX_TRAJECTORY_ROWS`; print the accuracy notes."""
    stepping = engine.steps
    dt = run_dt(case) if stepping else 0.0
    _check_trajectory(case, max(case.sample_interval, dt))  # a stepping engine samples at most every step
    _check_grids(case, engine, resolution)
    if not stepping:
        return
    limit = budget(limit)
    steps = case.duration / dt
    per_step = _per_step(case, engine, resolution)
    estimate = steps * per_step
    if estimate > limit:
        _, field, what = max(_causes(case, dt, engine, resolution))
        raise CaseError(
            case.path, field,
            f"the run would take {estimate:.3g} body-steps ({per_step:g} per step × {steps:.3g} steps of "
            f"dt = {dt:.3g} s over {case.duration:g} s), above the budget {limit:.3g} "
            f"(--max-body-steps or {BUDGET_VARIABLE} to raise it); the main cause: {what}")
    accuracy_notes(case, dt)


def _check_grids(case, engine, resolution: int | None) -> None:
    """Refuse a case whose bodies' fields (:attr:`~edem._engines.Engine.grid_points`) would hold more than
    :data:`MAX_GRID_POINTS` together, before any is built."""
    count = engine.grid_count()
    if count is None:
        return
    points = [count(b.shape, resolution) for b in case.bodies]
    total = float(sum(points))
    if total > MAX_GRID_POINTS:
        k = max(range(len(points)), key=points.__getitem__)
        raise CaseError(case.path, "--engine",
                        f"{engine.name}:{resolution} would build fields of {total:.3g} points for the "
                        f"{len(points)} bodies (bodies[{k}]: {points[k]:.3g}), above {MAX_GRID_POINTS:.0e} "
                        f"(about {MAX_GRID_POINTS * 140 / 1e9:.1f} GB in edem and as much in the engine): "
                        "lower the resolution")


def _check_trajectory(case, interval: float) -> None:
    rows = len(case.bodies) * (case.duration / interval + 2)
    if rows > MAX_TRAJECTORY_ROWS:
        given = "" if case.output_interval is not None else " (the default, duration/1000)"
        raise CaseError(case.path, "output_interval",
                        f"the trajectory would hold {rows:.3g} rows ({len(case.bodies)} bodies × "
                        f"{case.duration:g} s / {interval:.3g} s{given}), above {MAX_TRAJECTORY_ROWS:.0e} "
                        f"(about {MAX_TRAJECTORY_ROWS * 150 / 1e9:.0f} GB of CSV): "
                        "set a larger output_interval")


def expected_error(case, dt: float) -> float:
    """Largest relative error of the first-impact restitution of the stiffest contact at ``dt``, over
    the phase at which the contact starts within a step (:func:`edem._timestep.verlet_restitution`)."""
    resolved, e = case.resolved, case.contact.restitution
    phases = np.linspace(0.0, 1.0, 8, endpoint=False)
    return max(abs(verlet_restitution(resolved.worst_damping_ratio, resolved.omega_max * dt, p) / e - 1.0)
               for p in phases)


def accuracy_notes(case, dt: float) -> None:
    """Notes on stderr: a dt above the accuracy limit (with the error to expect), a sampling below dt."""
    limit = case.resolved.accuracy_limit
    if dt > limit * (1.0 + 1e-9):
        note(f"dt = {dt:.3g} s is above the accuracy limit {limit:.3g} s "
             f"(T_c/{10 * case.resolved.damping_factor:.3g}): expect the first impact's restitution up to "
             f"{expected_error(case, dt):.0%} off {case.contact.restitution:g} "
             f"(at the limit: {expected_error(case, limit):.1%})")
    if case.sample_interval < dt:
        note(f"output_interval = {case.sample_interval:.3g} s is below dt = {dt:.3g} s: sampling every step")


def energy_scale(case, kinetic: float, mass: np.ndarray) -> float:
    """Energy against which growth is judged: kinetic energy plus Σ m|g|·size (J per metre)."""
    g = math.hypot(*case.gravity)
    sizes = np.array([b.shape.bounding_radius for b in case.bodies])
    return kinetic + float(np.sum(mass * g * sizes)) + 1e-300


class Progress:
    """A progress line on stderr after :attr:`first` s, then every :attr:`every` s."""

    first, every = 5.0, 10.0
    """Seconds of wall time before the first line and between two lines (the bench's progress line too)."""

    def __init__(self, steps: int, bodies: int, dt: float):
        self.steps, self.bodies, self.dt = steps, bodies, dt
        self.start = time.monotonic()
        self.next = self.start + self.first

    def update(self, step: int) -> None:
        now = time.monotonic()
        if now < self.next:
            return
        self.next = now + self.every
        rate = step / max(now - self.start, 1e-9)
        eta = (self.steps - step) / max(rate, 1e-300)
        print(f"edem: t = {step * self.dt:.4g} of {self.steps * self.dt:.4g} s ({step / self.steps:.0%}), "
              f"{rate:.3g} steps/s, {rate * self.bodies:.3g} body-steps/s, ETA {eta:.0f} s",
              file=sys.stderr, flush=True)


class Watch:
    """The checks of one core run (both paths) and its progress line."""

    def __init__(self, case, state, dt: float, steps: int):
        self.dt = dt
        self.dt_source = case.resolved.dt_source
        self.half = np.minimum(state.a, state.b)
        self.reach = np.array([b.shape.bounding_radius for b in case.bodies])
        self.progress = Progress(steps, state.n, dt)
        self.start_energy = self.scale = math.nan

    def begin(self, state, energy: float, kinetic: float, case) -> None:
        """Remember the start state's energy (after :meth:`check_motion` and its forces)."""
        self.start_energy, self.scale = energy, energy_scale(case, kinetic, state.mass)
        if not (math.isfinite(energy) and math.isfinite(self.scale)):
            raise SimulationBlowUp(f"the start state's energy overflows ({energy:.3g} J/m): speeds or sizes "
                                   "beyond what double precision can hold")

    def check_motion(self, state, t: float) -> None:
        """Non-finite numbers, or a body whose point moves more than CROSSING_LIMIT of its size per step."""
        if not (np.all(np.isfinite(state.pos)) and np.all(np.isfinite(state.vel))
                and np.all(np.isfinite(state.omega))):
            raise SimulationBlowUp(f"t = {t:.6g} s: non-finite positions or velocities (the run blew up at "
                                   f"{self.dt_source} {self.dt:.3g} s)")
        travel = (np.hypot(state.vel[:, 0], state.vel[:, 1]) + np.abs(state.omega) * self.reach) * self.dt
        ratio = travel / self.half
        k = int(np.argmax(ratio))
        if ratio[k] > CROSSING_LIMIT:
            raise SimulationBlowUp(
                f"t = {t:.6g} s: body {k} moves {travel[k]:.3g} m per step of {self.dt_source} "
                f"{self.dt:.3g} s, {ratio[k]:.3g} of its smaller half-size {self.half[k]:.3g} m "
                f"(limit {CROSSING_LIMIT}): it would pass through what it meets; use dt < "
                f"{CROSSING_LIMIT * self.dt / ratio[k]:.3g} s")

    def check(self, state, t: float, energy: float, bodies: np.ndarray, others: np.ndarray,
              depths: np.ndarray, step: int) -> None:
        """Every check, on the contacts (body, other body or −1 for a wall, depth) of the current step."""
        self.check_motion(state, t)
        if not math.isfinite(energy):
            raise SimulationBlowUp(f"t = {t:.6g} s: the mechanical energy is {energy} (overflow)")
        if energy - self.start_energy > ENERGY_GROWTH_LIMIT * self.scale:
            raise SimulationBlowUp(
                f"t = {t:.6g} s: mechanical energy grew by {energy - self.start_energy:.3g} J/m "
                f"(> {ENERGY_GROWTH_LIMIT:.0%} of the energy scale {self.scale:.3g} J/m) without a source; "
                f"{self.dt_source} {self.dt:.3g} s is too large for the contact stiffness")
        if len(depths):
            size = np.minimum(self.half[bodies], np.where(others >= 0, self.half[others], np.inf))
            ratio = depths / size
            m = int(np.argmax(ratio))
            if ratio[m] > OVERLAP_LIMIT:
                other = f"body {others[m]}" if others[m] >= 0 else "a wall"
                raise SimulationBlowUp(
                    f"t = {t:.6g} s: body {bodies[m]} overlaps {other} by {depths[m]:.3g} m, "
                    f"{ratio[m]:.3g} of the smaller half-size (limit {OVERLAP_LIMIT}): the contact is too "
                    "soft for the load (raise contact.stiffness) or the bodies met too fast")
        self.progress.update(step)
