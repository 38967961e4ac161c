"""pymunk (Chipmunk2D) as a reference engine: impulse-based rigid contact on the cases the core runs.

Shapes: a circle is a ``pymunk.Circle``; a rectangle a 2a × 2b ``pymunk.Poly`` box; an ellipse a convex N-gon
(N = ``resolution``) with its vertices on the ellipse at equal parametric angles, (a cos t_i, b sin t_i) with
t_i = 2π(i + ½)/N in the body frame (inscribed: area (N/2)·a·b·sin(2π/N)). The half-step offset keeps vertices
off the axes, so tips meet face to face in a head-on collision; for N divisible by 4 each axis end is an edge.
Each infinite wall is a static box 2L long and L deep (L = 1000 × the case's extent) whose face lies on the
wall line, so nothing tunnels through it; a segment wall is a static ``pymunk.Segment`` of radius 0 from its
start to its end (both faces act; pymunk's segment collides as a capsule, so its ends are rounded with radius
0, like the core's), with the same restitution and friction as the other walls.

Sinks: after each step, a body whose centre is in a sink's region is recorded (t, body, its mass) and taken
out of the space at rest, where it left (the core's rule, :mod:`edem._sinks`); with a reinsert region it is
put back at rest at a free random place of it (:func:`edem_reference.free_place.free_place`), or waits out of
the space and is tried again after every later step.

Mass and moment of inertia are the true 2D body's (``case.bodies[k].mass``, ``.inertia``); with
``own_mass=True`` they are the pymunk shape's: density × its area, and pymunk's moment_for_circle/_poly
about the body's centre. pymunk multiplies two shapes' elasticity and friction; a pre_solve handler sets each
contact's instead: the case's restitution and friction between bodies, its restitution and
``case.wall_friction(k)`` on wall k. The contact stiffness, the tangential spring and the dashpot's mass have
no counterpart: pymunk resolves contacts with impulses (docs/engines/pymunk.md).
"""

from __future__ import annotations

import math
import random
import time
from dataclasses import dataclass, field

import numpy as np

from edem import (
    CIRCLE,
    ELLIPSE,
    RECTANGLE,
    SINK_SEED,
    SINK_TRIES,
    EngineMissing,
    EngineRefusal,
    ImpactRecorder,
    Progress,
    RunResult,
    SimulationBlowUp,
    TrajectoryRecorder,
    default_dt,
    engine_label,
    final_states,
)

from .free_place import free_place, sink_tables, wall_tuples

ITERATIONS = 30
"""Fewest solver sweeps per step; pymunk's default 10 leaves frictional impacts unconverged (docs/engines)."""


def default_iterations(resolution: int) -> int:
    """Sweeps that converge a polygon's face contact: two vertices whose lever arms differ by ~2b·sin(π/N)
    make a nearly singular system for Gauss–Seidel, which needs about N²/4 sweeps (docs/engines/pymunk.md)."""
    return max(ITERATIONS, resolution * resolution // 4)
COLLISION_SLOP = 1e-6
"""Overlap (m) pymunk leaves uncorrected; its default 0.1 is meant for pixels."""
WALL_SCALE = 1000.0
"""A wall box's half-length and depth, in units of the case's extent."""


def _pymunk():
    try:
        import pymunk
    except ImportError:
        raise EngineMissing("pymunk is not installed: pip install 'edem[reference]'") from None
    return pymunk


def ellipse_vertices(a: float, b: float, n: int) -> list[tuple[float, float]]:
    """An ellipse's N-gon in its body frame: (a cos t_i, b sin t_i), t_i = 2π(i + ½)/N, counter-clockwise."""
    ts = [2.0 * math.pi * (i + 0.5) / n for i in range(n)]
    return [(a * math.cos(t), b * math.sin(t)) for t in ts]


def case_extent(case) -> float:
    """Diagonal (m) of the box holding every body's bounding circle and every wall's point (and end)."""
    lo, hi = np.array([np.inf, np.inf]), np.array([-np.inf, -np.inf])
    for body in case.bodies:
        r = body.shape.bounding_radius
        lo, hi = np.minimum(lo, np.subtract(body.position, r)), np.maximum(hi, np.add(body.position, r))
    for wall in case.walls:
        for point in (wall.point, wall.end if wall.is_segment else wall.point):
            lo, hi = np.minimum(lo, point), np.maximum(hi, point)
    return float(np.hypot(*(hi - lo)))


@dataclass
class Model:
    """A case built in pymunk: its space, one dynamic body per case body, and what each shape stands for."""

    space: object
    bodies: list
    shapes: list  # body k's shape
    owner: dict  # shape -> ("body", k) or ("wall", k)
    restitution: float
    friction: float
    wall_friction: list[float]
    wall_half_length: float
    touching: set = field(default_factory=set)  # (body, "wall:K" | "body:K") pairs in contact this step

    def state(self) -> np.ndarray:
        return np.array([(b.position.x, b.position.y, b.angle, b.velocity.x, b.velocity.y, b.angular_velocity)
                         for b in self.bodies])

    def velocities(self) -> np.ndarray:
        return np.array([(b.velocity.x, b.velocity.y, b.angular_velocity) for b in self.bodies])


def _pre_solve(arbiter, space, model: Model) -> None:
    """Set the contact's restitution and friction, and note the contact (pymunk calls this only for touching
    pairs, once per step)."""
    (kind_a, ia), (kind_b, ib) = (model.owner[s] for s in arbiter.shapes)
    arbiter.restitution = model.restitution
    if kind_a == "wall" or kind_b == "wall":
        k, w = (ib, ia) if kind_a == "wall" else (ia, ib)
        arbiter.friction = model.wall_friction[w]
        model.touching.add((k, f"wall:{w}"))
    else:
        arbiter.friction = model.friction
        model.touching.update({(ia, f"body:{ib}"), (ib, f"body:{ia}")})


def _shape(pymunk, body, spec, resolution: int):
    s = spec.shape
    if s.code == CIRCLE:
        return pymunk.Circle(body, s.a)
    if s.code == ELLIPSE:
        return pymunk.Poly(body, ellipse_vertices(s.a, s.b, resolution))
    return pymunk.Poly.create_box(body, (2.0 * s.a, 2.0 * s.b))


def _own_mass(pymunk, shape, spec) -> tuple[float, float]:
    """Density × the pymunk shape's area, and pymunk's moment of that mass about the body's centre."""
    m = spec.density * shape.area
    if isinstance(shape, pymunk.Circle):
        return m, pymunk.moment_for_circle(m, 0.0, shape.radius)
    return m, pymunk.moment_for_poly(m, shape.get_vertices())


def build(case, resolution: int = 64, own_mass: bool = False, iterations: int | None = None) -> Model:
    """The pymunk space for ``case``, ready to step (``iterations`` default: :func:`default_iterations`)."""
    pymunk = _pymunk()
    if resolution < 3 and any(b.shape.code == ELLIPSE for b in case.bodies):
        raise EngineRefusal(f"pymunk: an ellipse polygon needs 3 or more vertices, got {resolution}")
    space = pymunk.Space()
    space.gravity = case.gravity
    space.collision_slop = COLLISION_SLOP
    space.damping = 1.0
    space.iterations = default_iterations(resolution) if iterations is None else iterations
    space.sleep_time_threshold = math.inf
    owner, bodies, shapes = {}, [], []
    for k, spec in enumerate(case.bodies):
        body = pymunk.Body()
        shape = _shape(pymunk, body, spec, resolution)
        body.mass, body.moment = _own_mass(pymunk, shape, spec) if own_mass else (spec.mass, spec.inertia)
        body.position, body.angle = spec.position, spec.angle
        body.velocity, body.angular_velocity = spec.velocity, spec.spin
        space.add(body, shape)
        owner[shape] = ("body", k)
        bodies.append(body)
        shapes.append(shape)
    half = WALL_SCALE * case_extent(case)
    for w, wall in enumerate(case.walls):
        if wall.is_segment:
            shape = pymunk.Segment(space.static_body, wall.point, wall.end, 0.0)
            space.add(shape)
            owner[shape] = ("wall", w)
            continue
        anchor = pymunk.Body(body_type=pymunk.Body.STATIC)
        anchor.position = wall.point
        anchor.angle = math.atan2(-wall.normal[0], wall.normal[1])  # the local +y axis along the normal
        shape = pymunk.Poly(anchor, [(-half, -half), (half, -half), (half, 0.0), (-half, 0.0)])
        space.add(anchor, shape)
        owner[shape] = ("wall", w)
    model = Model(space=space, bodies=bodies, shapes=shapes, owner=owner,
                  restitution=case.contact.restitution, friction=case.contact.friction, wall_half_length=half,
                  wall_friction=[case.wall_friction(w) for w in range(len(case.walls))])
    space.on_collision(pre_solve=_pre_solve, data=model)
    return model


class Sinks:
    """A pymunk model's sinks: the exits (:attr:`rows`) and the bodies waiting for a free place."""

    def __init__(self, case, model: Model):
        self.case, self.model = case, model
        self.rng = random.Random(SINK_SEED)
        self.walls = wall_tuples(case)
        self.radius = [b.shape.bounding_radius for b in case.bodies]
        self.active = [True] * len(case.bodies)
        self.rows: list[tuple[float, int, float]] = []
        self.waiting: list[tuple[int, int]] = []  # (body, sink)

    def apply(self, t: float) -> None:
        """Take out every body whose centre is in a sink's region, put back those that can be."""
        for k, sink in enumerate(self.case.sinks):
            x0, y0, x1, y1 = sink.region
            for i, body in enumerate(self.model.bodies):
                if self.active[i] and x0 <= body.position.x <= x1 and y0 <= body.position.y <= y1:
                    self.rows.append((t, i, body.mass))
                    self.model.space.remove(body, self.model.shapes[i])
                    body.velocity, body.angular_velocity = (0.0, 0.0), 0.0
                    self.active[i] = False
                    if sink.reinsert_region is not None:
                        self.waiting.append((i, k))
        self.waiting = [(i, k) for i, k in self.waiting if not self._reinsert(i, k)]

    def _reinsert(self, i: int, k: int) -> bool:
        others = [(b.position.x, b.position.y, self.radius[j]) for j, b in enumerate(self.model.bodies)
                  if self.active[j]]
        place = free_place(self.rng, self.case.sinks[k].reinsert_region, self.radius[i], self.walls, others,
                           SINK_TRIES)
        if place is None:
            return False
        body = self.model.bodies[i]
        body.position, body.velocity, body.angular_velocity = place, (0.0, 0.0), 0.0
        self.model.space.add(body, self.model.shapes[i])
        self.active[i] = True
        return True

    def outflow(self) -> np.ndarray:
        return np.array(self.rows, dtype=float).reshape(-1, 3)


def _check(t: float, values: np.ndarray) -> None:
    if not np.isfinite(values).all():
        bad = sorted({int(k) for k in np.argwhere(~np.isfinite(values))[:, 0]})
        raise SimulationBlowUp(f"pymunk: non-finite state of bodies {bad} at t = {t:.6g} s")


def _parameters(case, model: Model, resolution: int, own_mass: bool, dt: float, pymunk) -> dict:
    kinds = {CIRCLE: "pymunk.Circle", ELLIPSE: f"pymunk.Poly {resolution}-gon, vertices on the ellipse at "
             f"t_i = 2π(i + 1/2)/{resolution}", RECTANGLE: "pymunk.Poly box 2a × 2b"}
    impulses = "not used: pymunk resolves contacts with impulses (no penalty spring)"
    return {
        "resolution": resolution,
        "shapes": [kinds[b.shape.code] for b in case.bodies],
        "own_mass": own_mass,
        "mass_source": ("pymunk shape: density × its area, moment_for_circle/_poly" if own_mass
                        else "case: true 2D body's mass and moment of inertia"),
        "masses": [b.mass for b in model.bodies],
        "inertias": [b.moment for b in model.bodies],
        "restitution": model.restitution,
        "friction": model.friction,
        "wall_friction": model.wall_friction,
        "combining": "set per contact in pre_solve (arbiter.restitution, .friction), not pymunk's products",
        "stiffness": impulses,
        "tangential_stiffness_ratio": impulses,
        "damping_mass": impulses,
        "wall_point": "pymunk's contact point (impulses: no overlap to take a middle of)",
        "gravity": list(case.gravity),
        "dt": dt,
        "dt_source": "case" if case.dt is not None else "edem.default_dt (the core's T_c/50)",
        "iterations": model.space.iterations,
        "collision_slop": model.space.collision_slop,
        "collision_bias": model.space.collision_bias,
        "damping": model.space.damping,
        "sleeping": "off",
        "walls": [f"pymunk.Segment {list(w.point)} to {list(w.end)}, radius 0 (both faces, rounded ends)"
                  if w.is_segment else "static box, face on the wall line" for w in case.walls],
        "sinks": sink_tables(case),
        "sink_rule": ("after every step: a centre in a region leaves the space at rest (recorded t, body, "
                      f"mass); reinserted at rest at a free place (random.Random({SINK_SEED}), {SINK_TRIES} "
                      "draws per try; bounding circles clear of bodies and walls), else tried after every "
                      "later step"),
        "wall_half_length": model.wall_half_length,
        "pymunk_version": pymunk.version,
        "chipmunk_version": pymunk.chipmunk_version,
    }


def run(case, resolution: int = 64, own_mass: bool = False, iterations: int | None = None) -> RunResult:
    """Run ``case`` in pymunk: ellipses as ``resolution``-gons, masses from the case unless ``own_mass``,
    ``iterations`` solver sweeps per step."""
    pymunk = _pymunk()
    start = time.perf_counter()
    model = build(case, resolution, own_mass, iterations)
    dt = case.dt if case.dt is not None else default_dt(case)
    steps = round(case.duration / dt)
    state = model.state()
    trajectory = TrajectoryRecorder(len(case.bodies), case.sample_interval)
    trajectory.record(0.0, state)
    impacts = ImpactRecorder(state[:, 3:])
    t = 0.0
    progress = Progress(steps, len(case.bodies), dt)
    sinks = Sinks(case, model) if case.sinks else None
    for i in range(1, steps + 1):
        model.touching = set()
        model.space.step(dt)
        progress.update(i)
        t = i * dt
        if sinks:
            sinks.apply(t)
        velocities = model.velocities()
        _check(t, velocities)
        impacts.step(t, velocities, model.touching)
        if trajectory.due(t):
            state = model.state()
            _check(t, state)
            trajectory.record(t, state)
    state = model.state()
    _check(t, state)
    return RunResult(case=case.name, engine=engine_label("pymunk", resolution),
                     engine_version=f"pymunk {pymunk.version} (Chipmunk {pymunk.chipmunk_version})", dt=dt,
                     steps=steps, wall_time_s=time.perf_counter() - start,
                     trajectory=trajectory.finish(t, state), impacts=impacts.finish(),
                     final=final_states(state),
                     parameters=_parameters(case, model, resolution, own_mass, dt, pymunk),
                     outflow=sinks.outflow() if sinks else None)
