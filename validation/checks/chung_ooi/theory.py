"""The Chung & Ooi suite's theory, three references written from their definitions, not from the core's code:

* the force-clipped linear spring–dashpot of the contact's reduced mass, in closed form
  (:func:`normal_closed_form`);
* the whole contact integrated by scipy's ``solve_ivp`` (:func:`contact_ode`): normal spring–dashpot,
  Cundall–Strack tangential spring with its Coulomb cap, the discs' spins, the stick/slide switches as
  events, in global coordinates with the contact frame turning with the line of centres (the law's
  definition, edem/_forces.py's docstring: the reference of the same-law engines);
* a rigid impact of discs with Newton restitution and Coulomb friction (:func:`rigid_impact`);

and each point's values of them (:func:`theory`), as the suite's metrics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from edem import damping_ratio

from .measure import normals


def sliding_limit_deg(mu: float, e: float, ratio: float = 3.0) -> float:
    """The incidence (from the normal, degrees) above which a rigid disc slides throughout:
    tan θ > ratio·μ(1+e) with ratio = W_tt/W_nn = 1 + R²m/I = 3 for a disc on a wall (a sphere's: 7/2)."""
    return math.degrees(math.atan(ratio * mu * (1.0 + e)))


def peak_spin(R: float, V: float, mu: float, e: float) -> float:
    """Rigid theory's largest post-impact spin (rad/s) over incidence at speed V: at the sliding limit,
    ω = 2 μ (1 + e) V cos θ / R (the friction impulse μ(1+e) m V cos θ times R/I)."""
    theta = math.radians(sliding_limit_deg(mu, e))
    return 2.0 * mu * (1.0 + e) * V * math.cos(theta) / R


@dataclass(frozen=True)
class Disc:
    R: float
    m: float
    I: float  # noqa: E741, N815


def _discs(case) -> list[Disc]:
    return [Disc(b.shape.a, b.mass, b.inertia) for b in case.bodies]


def normal_closed_form(m_star: float, k: float, e: float, v0: float) -> dict:
    """The force-clipped spring–dashpot x'' = −(k x + c x')/m*, x(0) = 0, x'(0) = v0 > 0,
    ζ = damping_ratio(e): ``t_force`` where the force k x + c x' returns to 0, ``duration`` where the overlap
    does (the bodies separate at constant speed after t_force), ``max_overlap`` and its time ``t_peak``,
    ``rebound`` = −x'(t_force)/v0, ``T_c`` = π/ω_d (ζ < 1)."""
    zeta = damping_ratio(e)
    w0 = math.sqrt(k / m_star)
    if zeta < 1.0:
        wd = w0 * math.sqrt(1.0 - zeta * zeta)

        def x(t):
            return v0 / wd * math.exp(-zeta * w0 * t) * math.sin(wd * t)

        def xd(t):
            return v0 * math.exp(-zeta * w0 * t) * (math.cos(wd * t) - zeta * w0 / wd * math.sin(wd * t))
        upper = math.pi / wd
        t_c = math.pi / wd
    elif zeta == 1.0:  # critical: x = v0 t e^(−ω0 t)
        def x(t):
            return v0 * t * math.exp(-w0 * t)

        def xd(t):
            return v0 * (1.0 - w0 * t) * math.exp(-w0 * t)
        upper, t_c = 1.0 / w0, math.inf
    else:  # overdamped: roots s1 > s2 of s² + 2ζω0 s + ω0² = 0
        root = math.sqrt(zeta * zeta - 1.0)
        s1, s2 = w0 * (-zeta + root), w0 * (-zeta - root)

        def x(t):
            return v0 / (s1 - s2) * (math.exp(s1 * t) - math.exp(s2 * t))

        def xd(t):
            return v0 / (s1 - s2) * (s1 * math.exp(s1 * t) - s2 * math.exp(s2 * t))
        upper, t_c = 1.0 / w0, math.inf
    c = 2.0 * zeta * math.sqrt(k * m_star)

    def force(t):
        return k * x(t) + c * xd(t)
    while force(upper) > 0.0:
        upper *= 2.0
    t_peak = brentq(xd, 0.0, upper, xtol=1e-16 * upper, rtol=1e-15) if zeta > 0 else math.pi / (2 * w0)
    t_force = brentq(force, t_peak, upper, xtol=1e-16 * upper, rtol=1e-15) if zeta > 0 else math.pi / w0
    rebound = -xd(t_force)
    tail = x(t_force) / rebound if rebound > 0 else 0.0
    return {"zeta": zeta, "omega0": w0, "T_c": t_c, "t_force": t_force, "duration": t_force + max(tail, 0.0),
            "max_overlap": x(t_peak), "t_peak": t_peak, "rebound": rebound / v0}


def geometry(case, y):
    """(n, δ, rA, rB, u) at the state ``y``: the contact between the case's two bodies (A = body 0, B =
    body 1; n from A to B, the contact point the overlap's middle, r from each centre to it, u the velocity
    of B's contact point relative to A's) or of body 0 (B) on wall 0 (A: rA None; n the wall's normal, the
    contact point the disc's deepest point)."""
    if case.walls:
        R = case.bodies[0].shape.a
        n = np.asarray(case.walls[0].normal, float)
        p = y[0:2]
        delta = R - float((p - np.asarray(case.walls[0].point)) @ n)
        rb = -R * n
        ub = y[2:4] + y[4] * np.array([-rb[1], rb[0]])
        return n, delta, None, rb, ub
    R1, R2 = case.bodies[0].shape.a, case.bodies[1].shape.a
    d = y[5:7] - y[0:2]
    dist = math.hypot(*d)
    n = d / dist
    delta = R1 + R2 - dist
    ra, rb = n * (R1 - 0.5 * delta), -n * (R2 - 0.5 * delta)
    ua = y[2:4] + y[4] * np.array([-ra[1], ra[0]])
    ub = y[7:9] + y[9] * np.array([-rb[1], rb[0]])
    return n, delta, ra, rb, ub - ua


def touching(case) -> np.ndarray:
    """The state (x, y, vx, vy, ω per body, then ξ = 0) where the bodies' straight flights first touch."""
    y0 = []
    for b in case.bodies:
        y0 += [*b.position, *b.velocity, b.spin]
    y0 = np.array(y0 + [0.0])

    def flown(t):
        y = y0.copy()
        for j in range(len(case.bodies)):
            y[5 * j:5 * j + 2] += t * y[5 * j + 2:5 * j + 4]
        return y

    def delta_at(t):
        return geometry(case, flown(t))[1]
    if delta_at(0.0) >= 0.0:
        return y0
    hi = 1e-9
    while delta_at(hi) < 0.0:
        hi *= 2.0
    return flown(brentq(delta_at, 0.0, hi, xtol=1e-18, rtol=1e-15))

class _Contact:
    """The linear law on the first contact of ``case`` (see :func:`contact_ode`): its forces, the equations
    of motion and the events of each phase ("stick", "slide", or "free": no tangential force)."""

    def __init__(self, case):
        self.case, self.discs = case, _discs(case)
        law = case.contact
        self.k, self.kt = law.stiffness, law.tangential_stiffness
        self.mu = case.wall_friction(0) if case.walls else law.friction
        self.wall = bool(case.walls)
        discs = self.discs
        self.m_n = discs[0].m if self.wall else 1.0 / (1.0 / discs[0].m + 1.0 / discs[1].m)
        self.c = 2.0 * damping_ratio(law.restitution) * math.sqrt(self.k * self.m_n)
        self.h = 1e-6 * math.sqrt(self.m_n / self.k)

    def forces(self, y, mode, sign):
        n, delta, ra, rb, u = geometry(self.case, y)
        t_hat = np.array([-n[1], n[0]])
        u_n, u_t = float(u @ n), float(u @ t_hat)
        fn = max(0.0, self.k * max(delta, 0.0) - self.c * u_n) if delta > 0 else 0.0
        ft = -self.kt * y[-1] if mode == "stick" else 0.0 if mode == "free" else -sign * self.mu * fn
        return n, t_hat, ra, rb, u_t, fn, ft

    def rhs(self, t, y, mode, sign):
        n, t_hat, ra, rb, u_t, fn, ft = self.forces(y, mode, sign)
        f = fn * n + ft * t_hat  # on B; −f on A
        dy = np.zeros_like(y)
        sides = [(len(self.case.bodies) - 1, rb, f)] + ([] if self.wall else [(0, ra, -f)])
        for j, r, fj in sides:
            b = self.discs[j]
            dy[5 * j:5 * j + 2] = y[5 * j + 2:5 * j + 4]
            dy[5 * j + 2:5 * j + 4] = fj / b.m
            dy[5 * j + 4] = (r[0] * fj[1] - r[1] * fj[0]) / b.I
        dy[-1] = u_t if mode == "stick" else 0.0
        return dy

    def fn_rate(self, t, y, mode, sign):
        """dF_n/dt along the flow (a central difference over ±h in time)."""
        dy, h = self.rhs(t, y, mode, sign), self.h
        return (self.forces(y + h * dy, mode, sign)[5] - self.forces(y - h * dy, mode, sign)[5]) / (2.0 * h)

    def to_stick(self, y, sign):
        y = y.copy()
        y[-1] = sign * self.mu * self.forces(y, "slide", sign)[5] / self.kt
        return y

    def leave(self, t, y, mode, sign, switched):
        """(mode, sign, y, the event that ends the phase); the event None where the phase switches before it
        runs (sticking at the cap while the trial force grows: slide; sliding back below it: stick)."""
        mu, kt = self.mu, self.kt
        if mode == "free":  # frictionless: no tangential force, no switches
            def leave(t, y, *_):
                return 1.0
        elif mode == "stick":
            _, _, _, _, u_t, fn, _ = self.forces(y, "stick", sign)
            xi = y[-1]
            trial = kt * (abs(u_t) if xi == 0.0 else math.copysign(1.0, xi) * u_t)
            at_cap = kt * abs(xi) >= mu * fn * (1.0 - 1e-9) - 1e-300
            if not switched and at_cap and trial - mu * self.fn_rate(t, y, "stick", sign) > 0.0:
                return "slide", math.copysign(1.0, xi if xi != 0.0 else u_t), y, None

            def leave(t, y, *_, sign=sign):
                return kt * abs(y[-1]) - mu * self.forces(y, "stick", sign)[5]
        else:
            def leave(t, y, *_, sign=sign):
                u_t = self.forces(y, "slide", sign)[4]
                return sign * u_t - mu * self.fn_rate(t, y, "slide", sign) / kt
            if not switched and leave(t, y) < 0.0:
                return "stick", sign, self.to_stick(y, sign), None
        leave.terminal, leave.direction = True, (1 if mode == "stick" else -1)
        return mode, sign, y, leave

    def solve(self, t, y, mode, sign, leave, done, rtol):
        """The phase from ``t`` until it leaves its mode, the bodies part or the normal force returns to 0."""
        case, k, c = self.case, self.k, self.c

        def apart(t, y, *_):
            return geometry(case, y)[1]
        apart.terminal, apart.direction = True, -1

        def released(t, y, *_, done=done):  # the normal force returns to 0: no friction after it
            n, delta, _, _, u = geometry(case, y)
            return 1.0 if done else k * delta - c * float(u @ n)
        released.terminal, released.direction = True, -1
        span = 50.0 * math.pi * math.sqrt(self.m_n / k)
        return solve_ivp(self.rhs, (t, t + span), y, method="DOP853", rtol=rtol, atol=1e-14,
                         args=(mode, sign), max_step=span / 2500.0, events=(leave, apart, released),
                         dense_output=True)


def contact_ode(case, rtol: float = 1e-11) -> dict:
    """The first contact of ``case`` (a disc on wall 0, or two discs) integrated from touching to separation:
    the linear law (F_n = max(0, k δ + c δ'), c = 2ζ√(k m_n), m_n the reduced mass; F_t = −k_t ξ, ξ' = u_t
    in the turning contact frame, |F_t| ≤ μ F_n, ξ held at the cap while sliding; no friction once F_n is
    0). Returns the bodies' velocities after (``post``: [(vx, vy, ω)]), before (``pre``) and the duration
    from touching to separation."""
    contact = _Contact(case)
    pre = [(b.velocity[0], b.velocity[1], b.spin) for b in case.bodies]
    y = touching(case)
    mode, sign, t = ("stick" if contact.mu > 0.0 else "free"), 1.0, 0.0
    switched = False  # just switched by an event: the new phase runs before any check
    done = False  # the normal force has returned to 0
    k, m_n = contact.k, contact.m_n
    c_scale = k * math.sqrt(m_n / k) * max(abs(v) for b in case.bodies for v in b.velocity)  # ≈ k δ_max
    for _ in range(50):
        mode, sign, y, leave = contact.leave(t, y, mode, sign, switched)
        if leave is None:
            continue
        sol = contact.solve(t, y, mode, sign, leave, done, rtol)
        switched = False
        t, y = sol.t[-1], sol.y[:, -1]
        if sol.t_events[1].size:
            break
        if sol.t_events[2].size or (sol.t_events[0].size
                                    and contact.forces(y, mode, sign)[5] <= 1e-4 * c_scale):  # the release
            mode, done = "free", True
            continue
        if sol.t_events[0].size:
            if mode == "stick":
                sign, mode = math.copysign(1.0, y[-1]), "slide"
            else:
                y, mode = contact.to_stick(y, sign), "stick"
            switched = True
            continue
        raise RuntimeError(f"contact ODE: no separation within 50 contact times ({sol.message})")
    else:
        raise RuntimeError("contact ODE: too many stick/slide switches")
    post = [tuple(float(v) for v in y[5 * j + 2:5 * j + 5]) for j in range(len(case.bodies))]
    return {"pre": pre, "post": post, "duration": float(t)}


def rigid_impact(case) -> dict:
    """Rigid impact of discs: P_n = (1 + e)|u_n|/W_nn, P_t = −sgn(u_t) min(μ P_n, |u_t|/W_tt), W_nn = Σ 1/m,
    W_tt = Σ (1/m + R²/I) (a wall adds nothing), at the line of centres (the wall's normal) at touching."""
    discs = _discs(case)
    wall = bool(case.walls)
    e = case.contact.restitution
    mu = case.wall_friction(0) if wall else case.contact.friction
    y = touching(case)
    n = geometry(case, y)[0]
    R = [d.R for d in discs]
    # rigid contact point: at the radius, not the overlap
    rb = -R[-1] * n
    ub = y[-4:-2] + y[-2] * np.array([-rb[1], rb[0]])
    if wall:
        u = ub
    else:
        ra = R[0] * n
        u = ub - (y[2:4] + y[4] * np.array([-ra[1], ra[0]]))
    t_hat = np.array([-n[1], n[0]])
    u_n, u_t = float(u @ n), float(u @ t_hat)
    w_nn = sum(1.0 / d.m for d in discs)
    w_tt = sum(1.0 / d.m + d.R ** 2 / d.I for d in discs)
    p_n = -(1.0 + e) * u_n / w_nn
    p_t = -math.copysign(min(mu * p_n, abs(u_t) / w_tt), u_t)
    p = p_n * n + p_t * t_hat  # on B
    post = []
    sides = [(0, ra, -p), (1, rb, p)] if not wall else [(0, rb, p)]
    for j, r, pj in sides:
        b, v = discs[j], y[5 * j + 2:5 * j + 5]
        post.append((v[0] + pj[0] / b.m, v[1] + pj[1] / b.m, v[2] + (r[0] * pj[1] - r[1] * pj[0]) / b.I))
    return {"post": post, "sliding": abs(u_t) > mu * p_n * w_tt, "u_n": u_n, "u_t": u_t}


@dataclass
class Theory:
    """A point's expected values by their source: "closed form", "ODE", "rigid theory"."""

    values: dict = field(default_factory=dict)  # source -> {metric: value}
    sliding: bool = False  # rigid theory: the contact slides throughout


def theory_of(point) -> Theory:
    """The point's closed form (normal tests), its ODE and its rigid theory, each as the suite's metrics."""
    case = point.case
    ode, rigid = contact_ode(case), rigid_impact(case)
    pre = ode["pre"]
    out = Theory({"ODE": normals(case, pre, ode["post"]) | {"duration": ode["duration"]},
                  "rigid theory": normals(case, pre, rigid["post"])}, rigid["sliding"])
    if point.kind == "normal":
        m = [b.mass for b in case.bodies]
        m_star = m[0] if case.walls else m[0] * m[1] / (m[0] + m[1])
        v0 = abs(pre[0][1] if case.walls else pre[1][0] - pre[0][0])  # the normal approach speed
        closed = normal_closed_form(m_star, case.contact.stiffness, case.contact.restitution, v0)
        out.values["closed form"] = {"rebound": case.contact.restitution, "duration": closed["duration"],
                                     "max_overlap": closed["max_overlap"]}
    return out
