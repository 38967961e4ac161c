"""The "analytic" engine: closed forms for a case's first impact and the ballistic flight around it.

Covered: one body (circle, ellipse, or rectangle touching with one corner) on walls, rigid impact with Newton
restitution at the contact point and Coulomb friction (:func:`edem_reference.impact_theory.wall_impact`;
Stronge's energetic restitution where the slip changes), and two circles/ellipses colliding without friction
(:func:`edem_reference.impact_theory.pair_impact`). The bodies fly ballistically (uniform gravity, constant
spin); the first touching time is a root of a gap computed from support functions only (:mod:`edem._shapes`),
not from the core's contact code. For circles the impact record's ``t_end`` adds the force-clipped
spring–dashpot contact time of the case's stiffness. Anything else raises :class:`edem.EngineRefusal`.
See docs/engines/analytic.md.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import brentq

from edem import (
    CIRCLE,
    RECTANGLE,
    EngineRefusal,
    RunResult,
    TrajectoryRecorder,
    clipped_duration,
    damping_ratio,
    final_states,
    rectangle_corners,
    support,
    support_point,
)

from .engines import refuse_segments_and_sinks
from .impact_theory import pair_impact, wall_impact

ENGINE = "analytic"
ENGINE_VERSION = ("closed form: rigid instantaneous impact, Newton restitution at the contact point, "
                  "Coulomb friction (Stronge energetic restitution when the slip changes), frictionless "
                  "two-body impact")
DIRECTIONS = 96
"""Grid of normal directions searched before the exact maximisation of the two-body separation."""
SIMULTANEOUS = 1e-9
"""Two contacts closer than this (relative to the duration in time, to the body's size in gap) are refused;
the search for the next contact starts this fraction of the duration after the impact."""


def run(case) -> RunResult:
    """The case's first impact in closed form and the ballistic flight up to the next contact (or the end)."""
    started = time.perf_counter()
    refuse_segments_and_sinks("analytic", case, "the closed forms find contacts on infinite lines (a "
                              "segment's ends and its far face would need contact tests of their own)")
    n = len(case.bodies)
    if n > 2:
        raise EngineRefusal(f"analytic: {n} bodies; the closed forms cover one body on walls or two bodies")
    if n == 2 and any(b.shape.kind == "rectangle" for b in case.bodies):
        raise EngineRefusal("analytic: a rectangle with another body; only rectangle–wall impacts are "
                            "covered")
    g = np.asarray(case.gravity, dtype=float)
    state0 = np.array([[*b.position, b.angle, *b.velocity, b.spin] for b in case.bodies], dtype=float)
    t_min = SIMULTANEOUS * case.duration

    first = _first_contact(case, state0, 0.0, 0.0, "at the start")
    impacts, params = [], {"covers": "free flight (no contact before the end)"}
    t_end, ref, t_ref, next_contact = case.duration, state0, 0.0, None
    if first is not None:
        t_hit, body, other = first
        pre = _flight(state0, g, t_hit)
        post, impacts, detail = _impact(case, pre, t_hit, body, other)
        ref, t_ref = post, t_hit
        nxt = _first_contact(case, post, t_hit, t_hit + t_min, "just after the first impact")
        if nxt is not None:
            t_end, next_contact = nxt[0], {"t": nxt[0], "body": nxt[1], "other": nxt[2]}
        params = {"covers": "first impact", "first_impact": detail}
    params.update(span=[0.0, t_end], next_contact=next_contact, resolution=None, time_stepping="none",
                  restitution=case.contact.restitution, friction=case.contact.friction,
                  wall_friction=[case.wall_friction(k) for k in range(len(case.walls))],
                  masses=[b.mass for b in case.bodies], inertias=[b.inertia for b in case.bodies],
                  mass_used="true 2D mass and centroidal inertia (unit thickness)")

    def state_at(t):  # before the impact the initial flight, from it on the post-impact one
        return _flight(state0, g, t) if t < t_ref else _flight(ref, g, t - t_ref)

    recorder = TrajectoryRecorder(n, case.sample_interval)
    for t in case.sample_interval * np.arange(int(t_end / case.sample_interval) + 2):
        if t <= t_end:
            recorder.record(float(t), state_at(t))
    final = state_at(t_end)
    trajectory = recorder.finish(t_end, final)
    return RunResult(case=case.name, engine=ENGINE, engine_version=ENGINE_VERSION, dt=0.0, steps=0,
                     wall_time_s=time.perf_counter() - started, trajectory=trajectory, impacts=impacts,
                     final=final_states(final), parameters=params)


def _flight(state: np.ndarray, g: np.ndarray, dt: float) -> np.ndarray:
    """States (n, 6) after ``dt`` of ballistic flight: uniform gravity, constant spin."""
    out = state.copy()
    out[:, 0:2] += state[:, 3:5] * dt + 0.5 * g * dt * dt
    out[:, 2] += state[:, 5] * dt
    out[:, 3:5] += g * dt
    return out


def _wall_gap(body, row, wall) -> float:
    """Distance from wall to body along the wall's normal (negative when they overlap)."""
    nrm = np.asarray(wall.normal)
    return float(np.dot(row[:2] - np.asarray(wall.point), nrm)) - support(
        body.shape.code, body.shape.a, body.shape.b, row[2], -nrm)


def _separation(bi, ri, bj, rj) -> tuple[float, np.ndarray]:
    """Signed distance between two convex bodies and its normal u (from i towards j):
    ``max_u (c_j − c_i)·u − h_i(u) − h_j(−u)``, the distance when apart, minus the penetration depth when
    overlapping. The maximum is taken on a grid of directions, then exactly where the derivative
    ``(p_j(−u) − p_i(u))·u'`` (p: support points) changes sign."""
    d = rj[:2] - ri[:2]
    si, sj = bi.shape, bj.shape

    def u_of(phi):
        return np.array([math.cos(phi), math.sin(phi)])

    def sep(phi):
        u = u_of(phi)
        return float(d @ u) - support(si.code, si.a, si.b, ri[2], u) - support(sj.code, sj.a, sj.b, rj[2], -u)

    def slope(phi):
        u = u_of(phi)
        gap = d + support_point(sj.code, sj.a, sj.b, rj[2], -u) - support_point(si.code, si.a, si.b, ri[2], u)
        return float(gap @ np.array([-u[1], u[0]]))

    step = 2.0 * math.pi / DIRECTIONS
    best = max(range(DIRECTIONS), key=lambda k: sep(k * step)) * step
    lo, hi = best - step, best + step
    while slope(lo) < 0.0:
        lo -= step
    while slope(hi) > 0.0:
        hi += step
    phi = brentq(slope, lo, hi, xtol=1e-15, rtol=1e-15)
    return sep(phi), u_of(phi)


def _contact_gaps(case, state, t_ref):
    """Every possible contact as (body, other, gap(t), bound on |d gap/dt| over [t, t + dt])."""
    g = np.asarray(case.gravity, dtype=float)
    out = []
    for k, body in enumerate(case.bodies):
        spin_reach = abs(state[k, 5]) * body.shape.bounding_radius
        for w, wall in enumerate(case.walls):
            nrm = np.asarray(wall.normal)

            def gap(t, k=k, body=body, wall=wall):
                return _wall_gap(body, _flight(state[k:k + 1], g, t - t_ref)[0], wall)

            def rate(t, dt, k=k, nrm=nrm, spin_reach=spin_reach):
                vn = float(np.dot(state[k, 3:5] + g * (t - t_ref), nrm))
                return abs(vn) + abs(float(g @ nrm)) * dt + spin_reach

            out.append((k, f"wall:{w}", gap, rate))
    if len(case.bodies) == 2:
        bi, bj = case.bodies
        reach = float(np.hypot(*(state[1, 3:5] - state[0, 3:5]))) + sum(
            abs(state[k, 5]) * b.shape.bounding_radius for k, b in enumerate(case.bodies))

        def pair_gap(t):
            now = _flight(state, g, t - t_ref)
            return _separation(bi, now[0], bj, now[1])[0]

        out.append((0, "body:1", pair_gap, lambda t, dt: reach))
    return out


def _first_touch(gap, rate, t_lo, t_hi) -> float | None:
    """First t in (t_lo, t_hi] where ``gap`` (positive at t_lo) reaches zero, or None.

    Conservative advancement: over a step of gap/rate the gap cannot reach zero, because ``rate`` bounds
    its time derivative; steps are kept between 1e-9 and 1/64 of the interval, and the first step ending at
    a non-positive gap brackets the root for Brent's method.
    """
    min_step, max_step = 1e-9 * (t_hi - t_lo), (t_hi - t_lo) / 64.0
    t, g = t_lo, gap(t_lo)
    while t < t_hi:
        speed = rate(t, max_step)
        step = min(max(g / speed if speed > 0.0 else max_step, min_step), max_step, t_hi - t)
        g_next = gap(t + step)
        if g_next <= 0.0:
            return brentq(gap, t, t + step, xtol=1e-15, rtol=1e-15)
        t, g = t + step, g_next
    return None


def _first_contact(case, state, t_ref, t_lo, when) -> tuple[float, int, str] | None:
    """The earliest contact (t, body, other) in (t_lo, duration] of the flight from ``state`` at ``t_ref``;
    refuses a contact already closed at t_lo and two contacts at once."""
    hits = []
    for body, other, gap, rate in _contact_gaps(case, state, t_ref):
        if gap(t_lo) <= 0.0:
            raise EngineRefusal(f"analytic: body {body} touches {other} {when} (a sustained or resting "
                                "contact, not an impact)")
        t = _first_touch(gap, rate, t_lo, case.duration)
        if t is not None:
            hits.append((t, body, other))
    if not hits:
        return None
    hits.sort()
    if len(hits) > 1 and hits[1][0] - hits[0][0] <= SIMULTANEOUS * case.duration:
        raise EngineRefusal(f"analytic: body {hits[0][1]} touches {hits[0][2]} and body {hits[1][1]} touches "
                            f"{hits[1][2]} at the same time t = {hits[0][0]:.9g} s; one contact point only")
    return hits[0]


def _velocity(row) -> dict:
    return {"vx": float(row[3]), "vy": float(row[4]), "omega": float(row[5])}


def _circle_contact_time(case, masses) -> dict:
    """Force-clipped linear spring–dashpot contact time for circles: ζ from e, ω0 = √(k/m*)."""
    m_eff = 1.0 / sum(1.0 / m for m in masses)
    zeta = damping_ratio(case.contact.restitution)
    omega0 = math.sqrt(case.contact.stiffness / m_eff)
    return {"contact_time": clipped_duration(zeta, omega0), "damping_ratio": zeta, "omega0": omega0,
            "effective_mass": m_eff, "model": "force-clipped linear spring–dashpot (circles only)"}


def _impact(case, pre, t, body, other):
    """Apply the impact at time t: post states, the impact records and the details for ``parameters``."""
    post = pre.copy()
    e = case.contact.restitution
    if other.startswith("wall:"):
        w = int(other.split(":")[1])
        b, wall = case.bodies[body], case.walls[w]
        nrm = np.asarray(wall.normal)
        r = _wall_contact_arm(b, pre[body], wall, w)
        u_t = float(np.dot(pre[body, 3:5] + pre[body, 5] * np.array([-r[1], r[0]]), [nrm[1], -nrm[0]]))
        mu = case.wall_friction(w)
        try:
            res = wall_impact(b.mass, b.inertia, r, nrm, pre[body, 3:5], pre[body, 5], e, mu)
        except ValueError as exc:
            raise EngineRefusal(f"analytic: body {body} grazes {other} at t = {t:.9g} s ({exc})") from None
        post[body, 3:6] = res.vx, res.vy, res.omega
        law = ("Newton at the contact point (= Poisson = Stronge: u_n linear in the normal impulse)"
               if res.law_independent else "Stronge energetic restitution (Newton and Poisson differ here)")
        detail = {"body": body, "other": other, "t": t, "contact_point": (pre[body, :2] + r).tolist(),
                  "normal": nrm.tolist(), "tangent": [float(nrm[1]), 0.0 - float(nrm[0])],
                  "normal_impulse": res.p_n, "tangential_impulse": res.p_t, "initial_slip": u_t,
                  "friction": mu, "regime": res.regime,
                  "restitution_law": law, "friction_model": "Coulomb (rigid)" if mu > 0 else "frictionless"}
        if not res.law_independent:
            alt = wall_impact(b.mass, b.inertia, r, nrm, pre[body, 3:5], pre[body, 5], e, mu, law="poisson")
            detail["poisson_post"] = {"vx": alt.vx, "vy": alt.vy, "omega": alt.omega}
        pairs = [(body, other)]
        circles = [b] if b.shape.code == CIRCLE else []
    else:
        if case.contact.friction > 0.0:
            raise EngineRefusal(f"analytic: the first contact is between body 0 and body 1 with friction "
                                f"{case.contact.friction}; the two-body closed form is frictionless only")
        bi, bj = case.bodies
        gap, u = _separation(bi, pre[0], bj, pre[1])
        point = 0.5 * (pre[0, :2] + support_point(bi.shape.code, bi.shape.a, bi.shape.b, pre[0, 2], u)
                       + pre[1, :2] + support_point(bj.shape.code, bj.shape.a, bj.shape.b, pre[1, 2], -u))
        r1, r2 = point - pre[0, :2], point - pre[1, :2]
        try:
            res = pair_impact(bi.mass, bi.inertia, bj.mass, bj.inertia, r1, r2, u, pre[0, 3:5], pre[0, 5],
                              pre[1, 3:5], pre[1, 5], e)
        except ValueError as exc:
            raise EngineRefusal(f"analytic: bodies 0 and 1 graze at t = {t:.9g} s ({exc})") from None
        post[0, 3:6] = *res.v1, res.w1
        post[1, 3:6] = *res.v2, res.w2
        detail = {"body": 0, "other": "body:1", "t": t, "contact_point": point.tolist(), "normal": u.tolist(),
                  "gap_at_touch": gap, "normal_impulse": res.impulse, "mobility": res.mobility,
                  "restitution_law": "Newton at the contact point (frictionless: = Poisson = Stronge)",
                  "friction_model": "frictionless"}
        pairs = [(0, "body:1"), (1, "body:0")]
        circles = [bi, bj] if bi.shape.code == bj.shape.code == CIRCLE else []
    t_end = t
    if circles:
        detail["spring_dashpot"] = _circle_contact_time(case, [c.mass for c in circles])
        t_end = t + detail["spring_dashpot"]["contact_time"]
    records = [{"body": k, "other": o, "t_start": t, "t_end": t_end, "pre": _velocity(pre[k]),
                "post": _velocity(post[k])} for k, o in pairs]
    return post, records, detail


def _wall_contact_arm(body, row, wall, w) -> np.ndarray:
    """Centroid → contact point at touching; refuses a rectangle landing on two corners at once."""
    s = body.shape
    nrm = np.asarray(wall.normal)
    if s.code != RECTANGLE:
        return support_point(s.code, s.a, s.b, row[2], -nrm)
    corners = rectangle_corners(s.a, s.b, row[2])
    heights = corners @ nrm
    order = np.argsort(heights)
    if heights[order[1]] - heights[order[0]] <= SIMULTANEOUS * max(s.a, s.b):
        raise EngineRefusal(f"analytic: the rectangle lands on two corners at once on wall {w} (an edge "
                            "contact); one contact point only")
    return corners[order[0]]
