"""Cases derived from a seed case in code (dataclasses.replace): shortened to the first impact, re-tilted,
with another time step, stiffness, k_t/k_n or restitution, or with its bodies' equal-area circles; a derived
case's name is the seed's with ``@`` and what changed. The case tables' tilt sweep, the convergence families,
the frontier and the expected values on derived cases (:mod:`edem_validation.expected`) build on them.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from edem import Shape, clipped_restitution, contact_time, damping_ratio, support_point

FIRST_IMPACT_GAP = 0.01
"""Gap left between the body and the wall at the start of a first-impact case, as a fraction of its b."""
FIRST_IMPACT_SLACK = 0.5
"""How much further (as a fraction of b) the body may fall in an engine whose shape lies inside the ellipse
(an inscribed polygon or clump) before it touches."""
FIRST_IMPACT_SPAN = 3.0
"""A first-impact case then runs this many of its longest normal contact times π√(m/k)."""
FIRST_IMPACT_SAMPLES = 300
"""Trajectory samples of a first-impact case."""


def wall_frame(case):
    """The first wall's point and normal, and gravity's component along it (gravity must be normal to it)."""
    wall = case.walls[0]
    n = np.asarray(wall.normal, dtype=float)
    g = np.asarray(case.gravity, dtype=float)
    g_n = float(g @ n)
    if np.hypot(*(g - g_n * n)) > 1e-12 * max(1.0, abs(g_n)):
        raise ValueError(f"case {case.name}: gravity is not normal to wall 0")
    return np.asarray(wall.point, dtype=float), n, g_n


def height(case) -> float:
    """Distance (m) from wall 0 to body 0 along the wall's normal."""
    point, n, _ = wall_frame(case)
    body = case.bodies[0]
    return float((np.asarray(body.position) - point) @ n) - body.shape.support(body.angle, -n)


def first_impact(case, name: str | None = None):
    """``case`` started just before body 0 meets wall 0 with the speed it would have reached, and stopped
    a few contact times after: the same first impact at a fraction of the cost."""
    _, n, g_n = wall_frame(case)
    body = case.bodies[0]
    fall = height(case)
    gap = min(fall, FIRST_IMPACT_GAP * min(body.shape.a, body.shape.b))
    v = np.asarray(body.velocity, dtype=float)
    v_n = -math.sqrt((v @ n) ** 2 + 2.0 * abs(g_n) * (fall - gap))
    moved = replace(body, position=tuple(np.asarray(body.position) - (fall - gap) * n),
                    velocity=tuple(v - (v @ n) * n + v_n * n))
    flight = (gap + FIRST_IMPACT_SLACK * min(body.shape.a, body.shape.b)) / abs(v_n)
    duration = flight + FIRST_IMPACT_SPAN * math.pi * math.sqrt(body.mass / case.contact.stiffness)
    return replace(case, name=name or f"{case.name}@first", bodies=(moved, *case.bodies[1:]),
                   duration=duration, output_interval=duration / FIRST_IMPACT_SAMPLES)


def tilted(case, degrees: float):
    """The first-impact case of body 0 turned to ``degrees``, its lowest point as high above wall 0."""
    _, n, _ = wall_frame(case)
    body = case.bodies[0]
    angle = math.radians(degrees)
    lift = body.shape.support(angle, -n) - body.shape.support(body.angle, -n)
    turned = replace(body, angle=angle, position=tuple(np.asarray(body.position) + lift * n))
    return first_impact(replace(case, bodies=(turned, *case.bodies[1:])), f"{case.name}@tilt{degrees:g}")


def with_dt(case, steps_per_contact: float):
    """``case`` with dt = T_c / steps_per_contact (T_c: edem.contact_time)."""
    dt = contact_time(case) / steps_per_contact
    return replace(case, name=f"{case.name}@dt{steps_per_contact:g}", dt=dt,
                   output_interval=max(case.output_interval, dt))  # (sampling every step, without a note)


def with_stiffness(case, stiffness: float):
    """``case`` with normal stiffness ``stiffness`` (N/m per m), k_t/k_n kept, dt left to follow it."""
    return replace(case, name=f"{case.name}@k{stiffness:.0e}",
                   contact=replace(case.contact, stiffness=stiffness))


def with_kt_ratio(case, ratio: float):
    """``case`` with k_t/k_n = ``ratio`` (the tangential spring; dt left to follow it)."""
    return replace(case, name=f"{case.name}@kt{ratio:g}",
                   contact=replace(case.contact, tangential_stiffness_ratio=ratio))


def translational_dashpot_restitution(case, analytic) -> float:
    """The restitution e' of the first impact's contact when its dashpot c = 2ζ√(k m) is sized with the
    translational mass m (a wall: the body's; two bodies: their reduced mass), as YADE does, instead of the
    contact's normal effective mass m_n = 1/M: ζ' = ζ√(m M), e' = clipped_restitution(ζ') (a/b = 2, tilt
    30°: 0.8 → 0.746). M comes from the contact of ``analytic`` (the analytic engine's result)."""
    detail = analytic.parameters["first_impact"]
    if "mobility" in detail:
        mobility = detail["mobility"]
        m = 1.0 / sum(1.0 / b.mass for b in case.bodies)
    else:
        body = case.bodies[detail["body"]]
        n = np.asarray(detail["normal"])
        angle = body.angle + body.spin * detail["t"]
        r = support_point(body.shape.code, body.shape.a, body.shape.b, angle, -n)
        mobility = 1.0 / body.mass + float(r[0] * n[1] - r[1] * n[0]) ** 2 / body.inertia
        m = body.mass
    return clipped_restitution(damping_ratio(case.contact.restitution) * math.sqrt(m * mobility))


def equal_area_circles(case):
    """``case`` with every body its circle of equal area (radius √(area/π): mass kept, inertia m r²/2), the
    shape-blind model of ``yade-circle``."""
    circles = tuple(replace(b, shape=Shape("circle", r, r))
                    for b in case.bodies for r in [math.sqrt(b.shape.area / math.pi)])
    return replace(case, name=f"{case.name}@circles", bodies=circles)


def with_restitution(case, restitution: float):
    """``case`` with the contact restitution ``restitution``."""
    return replace(case, name=f"{case.name}@e{restitution:.4f}",
                   contact=replace(case.contact, restitution=restitution))
