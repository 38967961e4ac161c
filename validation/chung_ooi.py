"""Chung & Ooi's impact suite (Granular Matter 13:643, 2011: "Benchmark tests for verifying discrete element
modelling codes at particle impact level"), Tests 1–8 mapped to 2D discs and the project's linear law.

Each test is a few *points*: one small case (a disc on the infinite floor y = 0, or two discs; gravity off),
run in every engine that can run it, and checks of what the engine measured against a named reference:

* ``closed form``: the force-clipped linear spring–dashpot of the contact's reduced mass (docs/theory.md):
  overlap x(t) in closed form, the episode's end where the overlap returns to zero (the force ends earlier,
  at k x + c x' = 0; the bodies then separate at constant speed), the largest overlap where x' = 0;
* ``ODE``: the whole contact (normal spring–dashpot, Cundall–Strack tangential spring with its Coulomb cap,
  the discs' spins) integrated by scipy's ``solve_ivp`` (DOP853, rtol 1e-11) with the stick/slide switches
  as events, in global coordinates, the contact frame turning with the line of centres. Written here from
  the law's definition (edem/forces.py's docstring), not from the core's code: the core's law has the same
  definition, so this is the reference of the same-law engines (edem, yade-circle);
* ``rigid theory``: a rigid impact of discs with Newton restitution e and Coulomb friction μ (discs: the
  normal and tangential impulses decouple, so Newton, Poisson and Stronge agree). The reference of the
  impulse engines (pymunk, analytic); the core's too where the contact slides throughout, where the
  tangential spring's compliance does not matter (|u_t| > 3 μ (1 + e) |u_n| for a disc on a wall or two
  equal discs).

Normalisation (Maw, Barber & Fawcett; Thornton's form, as in Chung & Ooi's figures): Ψ1 = 2 u_t⁻/(μ(1+e)
|u_n⁻|), Ψ2 = 2 u_t⁺/(μ(1+e)|u_n⁻|) (u_t: the contact point's tangential velocity, before and after), the
normalised spin Ω = ω⁺R/(μ(1+e)|u_n⁻|) (clockwise positive: the rolling sense of a disc sliding in +x). For a
disc (I = m R²/2) on a rigid wall, rigid theory gives Ψ2 = 0 and Ω = Ψ1/3 up to Ψ1 = 6, then Ψ2 = Ψ1 − 6 and
Ω = 2 (a sphere's limit is Ψ1 = 7).

Stiffness: k_n (N/m per m) is the plane-strain effective modulus E* = 1/Σ((1 − ν²)/E) of the materials in
contact (a rigid wall adds nothing), the order of a 2D line contact's stiffness (which has no linear
closed form: δ ∝ F ln(1/F)); the normalised results do not depend on it. k_t/k_n = 1 (the project's
default). dt = T_c/200 with T_c = π/ω_max (edem.timestep.contact_time), sampled every step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from edem.case import Body, Case, ContactLaw, Wall
from edem.engines import engine_label, parse_engine
from edem.restitution import damping_ratio
from edem.shapes import Shape
from edem.timestep import contact_time

from .compare import Row, Tolerance, judge
from .metrics import episodes
from .runner import Job

ENGINES = ("edem", "yade-circle", "pymunk", "analytic")
"""The engines that run the suite (the others model ellipses by clumps or level sets: a disc adds nothing)."""
SAME_LAW = ("edem", "yade-circle")
"""Engines running the project's law (spring–dashpot, Cundall–Strack): checked against the closed form and
the ODE."""
IMPULSE = ("pymunk", "analytic")
"""Engines of rigid impulses: checked against rigid theory."""
STEPS_PER_CONTACT = 200
GAP = 0.01
"""Gap at the start, as a fraction of the smaller radius."""
KT_RATIO = 1.0


@dataclass(frozen=True)
class Material:
    name: str
    E: float  # Young's modulus, Pa  # noqa: N815
    nu: float
    rho: float


MATERIALS = {m.name: m for m in (
    Material("glass", 4.8e10, 0.20, 2800.0),  # Test 1
    Material("Al alloy", 7.0e10, 0.33, 2700.0),  # Tests 2, 5, 6
    Material("Mg alloy", 4.0e10, 0.35, 1800.0),  # Test 2
    Material("Al oxide", 3.8e11, 0.23, 4000.0),  # Tests 3, 4, 7
)}


def stiffness(*materials: Material) -> float:
    """k_n = E* = 1/Σ((1 − ν²)/E): one material for a disc on a rigid wall, two for a pair."""
    return 1.0 / sum((1.0 - m.nu ** 2) / m.E for m in materials)


TEST4 = {"R": 2.5e-3, "V": 3.9, "mu": 0.092, "e": 0.98, "material": "Al oxide"}
"""Chung & Ooi's Test 4 inputs: alumina sphere R = 2.5 mm at 3.9 m/s, μ = 0.092, e = 0.98."""


def sliding_limit_deg(mu: float, e: float, ratio: float = 3.0) -> float:
    """The incidence (from the normal, degrees) above which a rigid disc slides throughout:
    tan θ > ratio·μ(1+e) with ratio = W_tt/W_nn = 1 + R²m/I = 3 for a disc on a wall (a sphere's: 7/2)."""
    return math.degrees(math.atan(ratio * mu * (1.0 + e)))


def peak_spin(R: float, V: float, mu: float, e: float) -> float:
    """Rigid theory's largest post-impact spin (rad/s) over incidence at speed V: at the sliding limit,
    ω = 2 μ (1 + e) V cos θ / R (the friction impulse μ(1+e) m V cos θ times R/I)."""
    theta = math.radians(sliding_limit_deg(mu, e))
    return 2.0 * mu * (1.0 + e) * V * math.cos(theta) / R


# --- the references ------------------------------------------------------------------------------------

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


def _geometry(case, y):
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
        return _geometry(case, flown(t))[1]
    if delta_at(0.0) >= 0.0:
        return y0
    hi = 1e-9
    while delta_at(hi) < 0.0:
        hi *= 2.0
    return flown(brentq(delta_at, 0.0, hi, xtol=1e-18, rtol=1e-15))


def contact_ode(case, rtol: float = 1e-11) -> dict:
    """The first contact of ``case`` (a disc on wall 0, or two discs) integrated from touching to separation:
    the linear law (F_n = max(0, k δ + c δ'), c = 2ζ√(k m_n), m_n the reduced mass; F_t = −k_t ξ, ξ' = u_t
    in the turning contact frame, |F_t| ≤ μ F_n, ξ held at the cap while sliding; no friction once F_n is
    0). Returns the bodies' velocities after (``post``: [(vx, vy, ω)]), before (``pre``) and the duration
    from touching to separation."""
    discs = _discs(case)
    law = case.contact
    k, kt = law.stiffness, law.tangential_stiffness
    mu = case.wall_friction(0) if case.walls else law.friction
    wall = bool(case.walls)
    m_n = discs[0].m if wall else 1.0 / (1.0 / discs[0].m + 1.0 / discs[1].m)
    c = 2.0 * damping_ratio(law.restitution) * math.sqrt(k * m_n)
    pre = [(b.velocity[0], b.velocity[1], b.spin) for b in case.bodies]
    y = touching(case)

    def forces(y, mode, sign):
        n, delta, ra, rb, u = _geometry(case, y)
        t_hat = np.array([-n[1], n[0]])
        u_n, u_t = float(u @ n), float(u @ t_hat)
        fn = max(0.0, k * max(delta, 0.0) - c * u_n) if delta > 0 else 0.0
        ft = -kt * y[-1] if mode == "stick" else 0.0 if mode == "free" else -sign * mu * fn
        return n, t_hat, ra, rb, u_t, fn, ft

    def rhs(t, y, mode, sign):
        n, t_hat, ra, rb, u_t, fn, ft = forces(y, mode, sign)
        f = fn * n + ft * t_hat  # on B; −f on A
        dy = np.zeros_like(y)
        sides = [(len(case.bodies) - 1, rb, f)] + ([] if wall else [(0, ra, -f)])
        for j, r, fj in sides:
            b = discs[j]
            dy[5 * j:5 * j + 2] = y[5 * j + 2:5 * j + 4]
            dy[5 * j + 2:5 * j + 4] = fj / b.m
            dy[5 * j + 4] = (r[0] * fj[1] - r[1] * fj[0]) / b.I
        dy[-1] = u_t if mode == "stick" else 0.0
        return dy

    h = 1e-6 * math.sqrt(m_n / k)

    def fn_rate(t, y, mode, sign):
        """dF_n/dt along the flow (a central difference over ±h in time)."""
        dy = rhs(t, y, mode, sign)
        return (forces(y + h * dy, mode, sign)[5] - forces(y - h * dy, mode, sign)[5]) / (2.0 * h)

    def to_stick(y, sign):
        y = y.copy()
        y[-1] = sign * mu * forces(y, "slide", sign)[5] / kt
        return y

    mode, sign, t = ("stick" if mu > 0.0 else "free"), 1.0, 0.0
    switched = False  # just switched by an event: the new phase runs before any check
    done = False  # the normal force has returned to 0
    c_scale = k * math.sqrt(m_n / k) * max(abs(v) for b in case.bodies for v in b.velocity)  # ≈ k δ_max
    for _ in range(50):
        if mode == "free":  # frictionless: no tangential force, no switches
            def leave(t, y, *_):
                return 1.0
        elif mode == "stick":
            _, _, _, _, u_t, fn, _ = forces(y, "stick", sign)
            xi = y[-1]
            trial = kt * (abs(u_t) if xi == 0.0 else math.copysign(1.0, xi) * u_t)
            at_cap = kt * abs(xi) >= mu * fn * (1.0 - 1e-9) - 1e-300
            if not switched and at_cap and trial - mu * fn_rate(t, y, "stick", sign) > 0.0:
                sign = math.copysign(1.0, xi if xi != 0.0 else u_t)
                mode = "slide"
                continue

            def leave(t, y, *_, sign=sign):
                return kt * abs(y[-1]) - mu * forces(y, "stick", sign)[5]
        else:
            def leave(t, y, *_, sign=sign):
                u_t = forces(y, "slide", sign)[4]
                return sign * u_t - mu * fn_rate(t, y, "slide", sign) / kt
            if not switched and leave(t, y) < 0.0:
                y, mode = to_stick(y, sign), "stick"
                continue
        leave.terminal, leave.direction = True, (1 if mode == "stick" else -1)

        def apart(t, y, *_):
            return _geometry(case, y)[1]
        apart.terminal, apart.direction = True, -1

        def released(t, y, *_, done=done):  # the normal force returns to 0: no friction after it
            n, delta, _, _, u = _geometry(case, y)
            return 1.0 if done else k * delta - c * float(u @ n)
        released.terminal, released.direction = True, -1
        span = 50.0 * math.pi * math.sqrt(m_n / k)
        sol = solve_ivp(rhs, (t, t + span), y, method="DOP853", rtol=rtol, atol=1e-14, args=(mode, sign),
                        max_step=span / 2500.0,
                        events=(leave, apart, released), dense_output=True)
        switched = False
        t, y = sol.t[-1], sol.y[:, -1]
        if sol.t_events[1].size:
            break
        if sol.t_events[2].size:
            mode, done = "free", True
            continue
        if sol.t_events[0].size and forces(y, mode, sign)[5] <= 1e-4 * c_scale:  # at the release
            mode, done = "free", True
            continue
        if sol.t_events[0].size:
            if mode == "stick":
                sign, mode = math.copysign(1.0, y[-1]), "slide"
            else:
                y, mode = to_stick(y, sign), "stick"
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
    n = _geometry(case, y)[0]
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


# --- the cases -----------------------------------------------------------------------------------------

def _law(k: float, e: float, mu: float) -> ContactLaw:
    return ContactLaw(stiffness=k, restitution=e, friction=mu, tangential_stiffness_ratio=KT_RATIO)


def _finish(case: Case) -> Case:
    """dt = T_c/STEPS_PER_CONTACT, sampled every step; the duration: the flight to touching plus twice the
    closed form's episode (long enough for the slowest, most damped separation)."""
    dt = contact_time(case) / STEPS_PER_CONTACT
    ref = contact_ode(case, rtol=1e-8)
    gap = GAP * min(b.shape.a for b in case.bodies)
    speed = abs(ref["pre"][-1][1] if case.walls else case.bodies[0].velocity[0] - case.bodies[1].velocity[0])
    duration = gap / speed + 2.0 * ref["duration"] + 20 * dt
    return replace(case, dt=dt, duration=duration, output_interval=dt)


def wall_case(name: str, material: str, R: float, vt: float, vn: float, e: float, mu: float,
              spin: float = 0.0, description: str = "", finish: bool = True) -> Case:
    """A disc of ``material`` on the floor y = 0 (normal +y), arriving at (vt, −vn) with ``spin``; without
    ``finish`` no dt and duration (enough for the references, which do not step)."""
    mat = MATERIALS[material]
    body = Body(Shape("circle", R, R), mat.rho, (0.0, R * (1.0 + GAP)), 0.0, (vt, -vn), spin)
    case = Case(name, description, 1.0, _law(stiffness(mat), e, mu), (body,),
                (Wall((0.0, 0.0), (0.0, 1.0)),), gravity=(0.0, 0.0))
    return _finish(case) if finish else case


def pair_case(name: str, materials: tuple[str, str], radii: tuple[float, float], v1: tuple, v2: tuple,
              e: float, mu: float, spins: tuple = (0.0, 0.0), description: str = "") -> Case:
    """Two discs on the x axis, body 0 left, touching after a small gap, with velocities v1, v2."""
    mats = [MATERIALS[m] for m in materials]
    gap = GAP * min(radii)
    x1, x2 = -radii[0] - 0.5 * gap, radii[1] + 0.5 * gap
    flight = gap / (v1[0] - v2[0])  # so that they touch on the x axis: the normal at touching is x
    bodies = tuple(Body(Shape("circle", r, r), m.rho, (x, -v[1] * flight), 0.0, v, w)
                   for r, m, x, v, w in zip(radii, mats, (x1, x2), (v1, v2), spins, strict=True))
    k = stiffness(*mats)
    case = Case(name, description, 1.0, _law(k, e, mu), bodies, (), gravity=(0.0, 0.0))
    return _finish(case)


@dataclass(frozen=True)
class Point:
    """One case of the suite: its test, what is swept and its value, and the metrics checked."""

    test: int
    title: str
    case: Case
    kind: str  # "normal" or "oblique"
    x: float | None = None  # the swept value (θ in degrees, e, Ψ1, ...)
    x_label: str = ""
    quick: bool = False

    @property
    def engines(self) -> tuple[str, ...]:
        return ENGINES


def _psi(mu, e, vt, vn) -> float:
    return 2.0 * vt / (mu * (1.0 + e) * vn)


TEST4_ANGLES = (5.0, 10.0, 15.0, 20.0, 25.0, 28.0, 30.0, 35.0, 45.0, 60.0, 75.0)
QUICK_ANGLES = (10.0, 45.0)
RESTITUTIONS = (0.1, 0.3, 0.5, 0.7, 0.9, 1.0)
TEST5_PSI = (1.0, 3.0, 5.0, 8.0, 12.0)
TEST6_PSI = (-8.0, -3.0, 3.0, 8.0)


def points(quick: bool = False) -> list[Point]:
    """The suite's points (``quick``: Test 1 and two Test 4 angles, one in each regime)."""
    out = []
    glass_r, v = 0.01, 10.0
    out.append(Point(1, "Test 1: normal impact of two identical discs (glass, e = 1)",
                     pair_case("co1_glass_pair", ("glass", "glass"), (glass_r, glass_r), (v, 0.0), (-v, 0.0),
                               1.0, 0.0, description="two glass discs head-on at ±10 m/s, elastic"),
                     "normal", quick=True))
    for mat in ("Al alloy", "Mg alloy"):
        slug = mat.split()[0].lower()
        out.append(Point(2, "Test 2: normal impact of a disc on a rigid wall, two materials (e = 1)",
                         wall_case(f"co2_{slug}_wall", mat, 0.1, 0.0, 0.2, 1.0, 0.0,
                                   description=f"{mat} disc R = 0.1 m on a rigid wall at 0.2 m/s, elastic"),
                         "normal", x_label=mat))
    t4 = TEST4
    for e in RESTITUTIONS:
        out.append(Point(3, "Test 3: normal impact on a wall, restitution e from 0.1 to 1",
                         wall_case(f"co3_e{e:g}", t4["material"], t4["R"], 0.0, t4["V"], e, 0.0,
                                   description=f"alumina disc on a wall at 3.9 m/s, e = {e:g}"),
                         "normal", e, "e"))
    for deg in (QUICK_ANGLES if quick else TEST4_ANGLES):
        th = math.radians(deg)
        out.append(Point(4, "Test 4: oblique impact on a wall at 3.9 m/s, incidence θ (alumina, μ = 0.092)",
                         wall_case(f"co4_theta{deg:g}", t4["material"], t4["R"], t4["V"] * math.sin(th),
                                   t4["V"] * math.cos(th), t4["e"], t4["mu"],
                                   description=f"alumina disc at 3.9 m/s, {deg:g}° from the normal"),
                         "oblique", deg, "θ (deg)", quick=deg in QUICK_ANGLES))
    if quick:
        return [p for p in out if p.quick]
    mu5, e5, vn5 = 0.4, 0.5, 0.2
    for psi in TEST5_PSI:
        vt = psi * mu5 * (1.0 + e5) * vn5 / 2.0
        out.append(Point(5, "Test 5: oblique impact on a wall, constant normal velocity 0.2 m/s, varying "
                            "tangential velocity (Al alloy, μ = 0.4, e = 0.5)",
                         wall_case(f"co5_psi{psi:g}", "Al alloy", 0.1, vt, vn5, e5, mu5,
                                   description=f"Al alloy disc, v_n = 0.2 m/s, v_t = {vt:.3g} m/s"),
                         "oblique", psi, "Ψ1"))
    for psi in TEST6_PSI:
        spin = psi * mu5 * (1.0 + e5) * vn5 / (2.0 * 0.1)
        out.append(Point(6, "Test 6: normal approach of a spinning disc on a wall (Al alloy, μ = 0.4, "
                            "e = 0.5)",
                         wall_case(f"co6_psi{psi:g}", "Al alloy", 0.1, 0.0, vn5, e5, mu5, spin=spin,
                                   description=f"Al alloy disc, v_n = 0.2 m/s, ω = {spin:.3g} rad/s"),
                         "oblique", psi, "Ψ1"))
    vn7 = 1.0
    for psi in (2.0, 10.0):
        vt = psi * t4["mu"] * (1.0 + t4["e"]) * 2 * vn7 / 2.0 / 2.0  # relative u_t = 2 vt, u_n = 2 vn7
        out.append(Point(7, "Test 7: oblique impact of two identical discs (alumina)",
                         pair_case(f"co7_psi{psi:g}", (t4["material"],) * 2, (t4["R"],) * 2, (vn7, vt),
                                   (-vn7, -vt), t4["e"], t4["mu"],
                                   description=f"two alumina discs at ±({vn7}, {vt:.3g}) m/s"),
                         "oblique", psi, "Ψ1"))
    spin7 = 2.0 * vn7 / t4["R"]
    out.append(Point(7, "Test 7: two identical discs with equal spins, head-on (alumina)",
                     pair_case("co7_spins", (t4["material"],) * 2, (t4["R"],) * 2, (vn7, 0.0), (-vn7, 0.0),
                               t4["e"], t4["mu"], spins=(spin7, spin7),
                               description=f"two alumina discs head-on at ±1 m/s, both spinning {spin7:g} "
                                           "rad/s"),
                     "oblique", None, "spins"))
    out.append(Point(8, "Test 8: normal impact of discs of different sizes and materials (glass R = 10 mm on "
                        "Al alloy R = 20 mm, e = 0.8)",
                     pair_case("co8_normal", ("glass", "Al alloy"), (0.01, 0.02), (2.0, 0.0), (-1.0, 0.0),
                               0.8, 0.0,
                               description="glass R = 10 mm at 2 m/s onto Al alloy R = 20 mm at −1 m/s"),
                     "normal"))
    out.append(Point(8, "Test 8: oblique impact of discs of different sizes and materials (μ = 0.3, e = 0.8)",
                     pair_case("co8_oblique", ("glass", "Al alloy"), (0.01, 0.02), (2.0, 0.5), (-1.0, 0.0),
                               0.8, 0.3, description="as co8_normal with 0.5 m/s sideways on the glass disc"),
                     "oblique"))
    return out


# --- measurements ----------------------------------------------------------------------------------------

METRICS = {
    "rebound": ("1", "normal restitution: −u_n⁺/u_n⁻ (the centroids' normal relative velocity)"),
    "duration": ("s", "contact duration, touching to separation (zero overlap)"),
    "max_overlap": ("m", "largest overlap δ (sampled every step)"),
    "e_t": ("1", "tangential restitution u_t⁺/u_t⁻ at the contact point"),
    "psi2": ("1", "normalised recoil Ψ2 = 2 u_t⁺/(μ(1+e)|u_n⁻|)"),
    "spin_norm": ("1", "normalised spin Ω = −ω⁺R/(μ(1+e)|u_n⁻|)"),
    "omega": ("rad/s", "spin after the impact (body 0)"),
    "body0_vx": ("m/s", "body 0 after: vx"),
    "body0_vy": ("m/s", "body 0 after: vy"),
    "body0_omega": ("rad/s", "body 0 after: spin"),
    "body1_vx": ("m/s", "body 1 after: vx"),
    "body1_omega": ("rad/s", "body 1 after: spin"),
}
"""The suite's metrics: unit, meaning (u: the contact point's velocity; for a pair, body 1's minus
body 0's)."""


def _normals(case, pre, post) -> dict:
    """The metrics of the velocities before and after (``pre``, ``post``: [(vx, vy, ω)] per body)."""
    e, wall = case.contact.restitution, bool(case.walls)
    mu = case.wall_friction(0) if wall else case.contact.friction
    R = [b.shape.a for b in case.bodies]
    if wall:  # the floor: n = +y, the contact point at −R ŷ, u_t = vx + ωR
        (vx0, vy0, w0), (vx1, vy1, w1) = pre[0], post[0]
        u_n0, u_n1 = vy0, vy1
        u_t0, u_t1 = vx0 + w0 * R[0], vx1 + w1 * R[0]
    else:  # along x: n = +x from body 0 to 1; the contact point at +R0 x̂ of body 0, −R1 x̂ of body 1
        def rel(v):
            (ax, ay, aw), (bx, by, bw) = v
            return bx - ax, (by - bw * R[1]) - (ay + aw * R[0])
        u_n0, u_t0 = rel(pre)
        u_n1, u_t1 = rel(post)
    out = {"rebound": -u_n1 / u_n0}
    if mu > 0.0:
        scale = mu * (1.0 + e) * abs(u_n0)
        if u_t0 != 0.0:
            out["e_t"] = u_t1 / u_t0
        if wall:
            out |= {"psi2": 2.0 * u_t1 / scale, "spin_norm": -post[0][2] * R[0] / scale, "omega": post[0][2]}
    if not wall:
        out |= {"body0_vx": post[0][0], "body0_vy": post[0][1], "body0_omega": post[0][2],
                "body1_vx": post[1][0], "body1_omega": post[1][2]}
    return {k: float(v) for k, v in out.items()}


def psi1(case) -> float:
    """The normalised incidence Ψ1 = 2 u_t⁻/(μ(1+e)|u_n⁻|) of a wall case."""
    (vx, vy, w), R = (*case.bodies[0].velocity, case.bodies[0].spin), case.bodies[0].shape.a
    return 2.0 * (vx + w * R) / (case.wall_friction(0) * (1.0 + case.contact.restitution) * abs(vy))


def _state(v) -> tuple:
    return v["vx"], v["vy"], v["omega"]


def measure(case, result) -> dict:
    """The suite's metrics measured on one engine's run of ``case`` (a metric the run does not show is left
    out): the first contact episode's velocities, its duration, and the largest overlap on the trajectory."""
    wall = bool(case.walls)
    eps = [episodes(result, k, "wall:" if wall else "body:") for k in range(len(case.bodies))]
    if not all(eps):
        return {}
    first = [e[0] for e in eps]
    out = _normals(case, [_state(f["pre"]) for f in first], [_state(f["post"]) for f in first])
    if first[0]["t_end"] > first[0]["t_start"] + 1.5 * max(result.dt, 1e-300):
        out["duration"] = float(first[0]["t_end"] - first[0]["t_start"])
    tracks = [result.body_track(k) for k in range(len(case.bodies))]
    if wall:
        gap = tracks[0]["y"] - case.bodies[0].shape.a
    else:
        gap = (np.hypot(tracks[1]["x"] - tracks[0]["x"], tracks[1]["y"] - tracks[0]["y"])
               - case.bodies[0].shape.a - case.bodies[1].shape.a)
    if gap.min() < 0.0:
        out["max_overlap"] = float(-gap.min())
    return out


# --- references and checks ------------------------------------------------------------------------------

@dataclass
class References:
    """A point's reference values by name: "closed form", "ODE", "rigid theory"."""

    values: dict = field(default_factory=dict)  # source -> {metric: value}
    sliding: bool = False  # rigid theory: the contact slides throughout


def references(point: Point) -> References:
    """The point's closed form (normal tests), its ODE and its rigid theory, each as the suite's metrics."""
    case = point.case
    ode, rigid = contact_ode(case), rigid_impact(case)
    pre = ode["pre"]
    refs = References({"ODE": _normals(case, pre, ode["post"]) | {"duration": ode["duration"]},
                       "rigid theory": _normals(case, pre, rigid["post"])}, rigid["sliding"])
    if point.kind == "normal":
        m = [b.mass for b in case.bodies]
        m_star = m[0] if case.walls else m[0] * m[1] / (m[0] + m[1])
        v0 = abs(pre[0][1] if case.walls else pre[1][0] - pre[0][0])  # the normal approach speed
        closed = normal_closed_form(m_star, case.contact.stiffness, case.contact.restitution, v0)
        refs.values["closed form"] = {"rebound": case.contact.restitution, "duration": closed["duration"],
                                      "max_overlap": closed["max_overlap"]}
    return refs


ODE_SOURCE = "ODE (solve_ivp DOP853, rtol 1e-11: the same law, written independently)"
CLOSED_SOURCE = "closed form (force-clipped linear spring–dashpot)"
RIGID_SOURCE = "rigid theory (discs: Newton e, Coulomb μ)"
SOURCES = {"ODE": ODE_SOURCE, "closed form": CLOSED_SOURCE, "rigid theory": RIGID_SOURCE}

TANGENTIAL = ("e_t", "psi2", "spin_norm", "omega", "body0_vx", "body0_vy", "body0_omega", "body1_vx",
              "body1_omega")
FRACTION = {
    "edem": (5e-4, "dt = T_c/200 and a second-order scheme (spring, dashpot, the slip's midpoint rule): "
                   "measured ≤ 1e-4 of the impact's scale"),
    "yade-circle": (5e-3, "YADE's contact point at mid-overlap (lever arm R − δ/2: δ/2R ≈ 4e-4–7e-4 here) "
                          "and its shear spring's first step grown by slip × dt (an O(dt) phase error): "
                          "measured ≤ 1.9e-3 of the impact's scale (co5_psi5's Ψ2)"),
    "pymunk": (1e-4, "rigid impulses with Coulomb friction, the same theory: Gauss–Seidel converged to ~3e-6 "
                     "on the pairs, round-off on a wall"),
    "analytic": (1e-9, "two implementations of the same rigid closed form: round-off"),
}
"""Per engine: the tolerance of the velocity metrics as a fraction of the impact's scale (:func:`scale`),
and its reason."""
REBOUND = {
    "edem": (5e-5, "the dashpot second order in dt at T_c/200: measured ≤ 1e-5"),
    "yade-circle": (3e-3, "YADE's dashpot acts in full from its first step whatever part of the step the "
                          "contact existed (the core weights it by the phase): O(dt), ∝ ζ; measured ≤ 1.5e-3 "
                          "(Test 6, e = 0.5), −1.0e-3 at e = 0.1"),
    "pymunk": (1e-5, "Newton restitution applied by the impulse solver: exact on a wall (1e-10), "
                     "Gauss–Seidel converged to ≤ 2e-6 between two discs"),
    "analytic": (1e-9, "the same closed form: round-off"),
}
OVERLAP = {
    "edem": (1e-4, "sampled every step: the peak missed by ≤ (ω dt)²/8 ≈ 3e-5 at T_c/200; measured ≤ 1e-5"),
    "yade-circle": (2.5e-2, "YADE's first-step dashpot (as for the rebound) pushes back harder at large ζ: "
                            "measured −1.2 % at e = 0.1, −0.2 % at e = 0.5"),
}
DURATION = {
    "edem": (1.0, "the episode starts and ends at step times, each within one dt of the true instant (dt = "
                  "T_c/200: 0.5 % of T_c); measured ≤ 0.6 dt"),
    "yade-circle": (2.0, "step times as for the core, and YADE's first-step dashpot (as for the rebound) "
                         "shortens the overdamped contact: measured −1.4 dt at e = 0.1, ≤ 0.6 dt otherwise"),
}
"""Per same-law engine: the duration's tolerance in steps dt, and its reason."""
RIGID_IN_SLIDING = (1e-3, "sliding throughout (tan θ > 3μ(1+e)): the tangential force is μF_n from the first "
                          "steps, so the compliance drops out; measured ≤ 1e-6 of the scale at e = 0.98")
NOT_COMPARABLE = {"pymunk": "pymunk's impulses take one step: no contact duration and no overlap to compare",
                  "analytic": "rigid: no contact duration or overlap (its circle contact time is the "
                              "zero-force instant, not the episode's zero-overlap end)"}


def scale(case, metric: str) -> float:
    """The metric's scale in which a velocity tolerance is a fraction of the impact: |u_n⁻| for a velocity,
    |u_n⁻|/R for a spin, 2/(μ(1+e)) for Ψ2, 1/(μ(1+e)) for Ω, |u_n⁻/u_t⁻| for e_t, 1 for the rebound."""
    y = touching(case)
    n, _, ra, rb, u = _geometry(case, y)
    u_n = abs(float(u @ n))
    u_t = abs(float(u @ np.array([-n[1], n[0]])))
    mu = case.wall_friction(0) if case.walls else case.contact.friction
    mue = mu * (1.0 + case.contact.restitution)
    R = [b.shape.a for b in case.bodies]
    return float({"psi2": 2.0 / mue if mue else 1.0, "spin_norm": 1.0 / mue if mue else 1.0,
                  "e_t": u_n / u_t if u_t else 1.0, "omega": u_n / R[0], "body0_omega": u_n / R[0],
                  "body1_omega": u_n / R[-1], "rebound": 1.0}.get(metric, u_n))


def checks(point: Point, engine: str, refs: References) -> list[tuple[str, str, Tolerance | None, str]]:
    """(metric, reference name, tolerance or None for a not-comparable row, note) of ``engine`` on
    ``point``."""
    case, name = point.case, point.case.name
    out = []

    def tol(metric, rtol, atol, reason):
        return Tolerance(name, metric, engine, rtol, atol, reason)
    fraction, why = FRACTION[engine]
    same_law = engine in SAME_LAW
    ref = "ODE" if same_law else "rigid theory"
    if point.kind == "normal":
        out.append(("rebound", "closed form", tol("rebound", 0.0, *REBOUND[engine]), ""))
        if same_law:
            steps, reason = DURATION[engine]
            out.append(("duration", "closed form", tol("duration", 0.0, steps * case.dt, reason), ""))
            out.append(("max_overlap", "closed form", tol("max_overlap", *OVERLAP[engine][:1], 0.0,
                                                          OVERLAP[engine][1]), ""))
        elif engine == "pymunk":
            out += [(m, "closed form", None, NOT_COMPARABLE[engine]) for m in ("duration", "max_overlap")]
    else:
        out.append(("rebound", ref, tol("rebound", 0.0, *REBOUND[engine]), ""))
        if same_law:
            steps, reason = DURATION[engine]
            out.append(("duration", "ODE", tol("duration", 0.0, steps * case.dt, reason), ""))
    for metric in TANGENTIAL:
        if metric in refs.values["rigid theory"] and point.kind == "oblique":
            out.append((metric, ref, tol(metric, 0.0, fraction * scale(case, metric), why), ""))
            if engine == "edem" and refs.sliding and point.test == 4:
                out.append((metric, "rigid theory",
                            tol(metric, 0.0, RIGID_IN_SLIDING[0] * scale(case, metric), RIGID_IN_SLIDING[1]),
                            "sliding throughout"))
        elif metric in refs.values["rigid theory"]:  # the normal tests' pairs: velocities after
            out.append((metric, ref, tol(metric, 0.0, fraction * scale(case, metric), why), ""))
    return out


@dataclass
class Suite:
    """The suite's evaluation: its rows, and per point the references and every engine's measurements."""

    points: list
    rows: list
    refs: dict  # case name -> References
    measured: dict  # (case name, engine) -> {metric: value}
    engines: list


def jobs(points_: list, engines: list[str]) -> list[Job]:
    """Every point in every chosen engine that runs the suite."""
    return [Job(p.case, e, ()) for p in points_ for e in engines if parse_engine(e)[0] in ENGINES]


def evaluate(points_: list, outcomes: dict, engines: list[str], tolerance_scale: float = 1.0) -> Suite:
    """The suite's rows from the runs' ``outcomes`` ((case name, engine label) -> Outcome). A missing engine
    or a refused run is a row of that status for every check, never a pass."""
    labels = [engine_label(*parse_engine(e)) for e in engines if parse_engine(e)[0] in ENGINES]
    rows, refs, measured = [], {}, {}
    for point in points_:
        name = point.case.name
        refs[name] = r = references(point)
        for engine in labels:
            outcome = outcomes.get((name, engine))
            if outcome is None:
                continue
            got = measure(point.case, outcome.result) if outcome.status == "ok" else {}
            measured[(name, engine)] = got
            for metric, source, tolerance, note in checks(point, parse_engine(engine)[0], r):
                ref = r.values[source].get(metric)
                unit = METRICS[metric][0]
                label = SOURCES[source]
                shown = f"{metric} (rigid)" if note == "sliding throughout" else metric
                if outcome.status != "ok":
                    rows.append(Row(name, shown, unit, engine, None, ref, label, tolerance, outcome.status,
                                    outcome.message, tolerance_scale))
                elif tolerance is None:
                    rows.append(Row(name, shown, unit, engine, got.get(metric), ref, label, None,
                                    "not comparable", note, tolerance_scale))
                elif metric not in got:
                    rows.append(Row(name, shown, unit, engine, None, ref, label, tolerance, "fail",
                                    "not measured (the run shows no such contact)", tolerance_scale))
                else:
                    status = judge(got[metric], ref, tolerance, tolerance_scale)
                    rows.append(Row(name, shown, unit, engine, got[metric], ref, label, tolerance, status,
                                    note, tolerance_scale))
    return Suite(list(points_), rows, refs, measured, labels)


# --- the report's plot data -----------------------------------------------------------------------------

CURVE_PSI = tuple(np.linspace(0.25, 14.0, 28))
CURVE_THETA = tuple(np.linspace(1.0, 85.0, 43))
CURVE_E = tuple(np.linspace(0.05, 1.0, 39))


def _wall_metrics(case) -> dict[str, dict]:
    """ODE and rigid theory's metrics of a wall case (no stepping)."""
    pre = [(*case.bodies[0].velocity, case.bodies[0].spin)]
    return {"ODE": _normals(case, pre, contact_ode(case, rtol=1e-9)["post"]),
            "rigid theory": _normals(case, pre, rigid_impact(case)["post"])}


def recoil_deg(m: dict, case) -> float:
    """The contact point's recoil angle atan(u_t⁺/u_n⁺) (degrees from the normal) from Ψ2 and the rebound."""
    mue = case.wall_friction(0) * (1.0 + case.contact.restitution)
    return math.degrees(math.atan2(m["psi2"] * mue / 2.0, m["rebound"]))


def oblique_curves() -> dict:
    """Ψ2 and Ω against Ψ1: rigid theory (the same in these units for every μ and e) and the ODE at Test 4's
    and Test 5's μ and e."""
    out = {}
    for label, (mu, e, mat, R, vn) in {"Test 4 (μ 0.092, e 0.98)": (0.092, 0.98, "Al oxide", 2.5e-3, 3.0),
                                       "Test 5 (μ 0.4, e 0.5)": (0.4, 0.5, "Al alloy", 0.1, 0.2)}.items():
        rows = []
        for psi in CURVE_PSI:
            case = wall_case("curve", mat, R, psi * mu * (1 + e) * vn / 2, vn, e, mu, finish=False)
            rows.append((psi, _wall_metrics(case)))
        for source in ("ODE", "rigid theory"):
            if source == "rigid theory" and out.get("rigid theory"):
                continue
            name = "rigid theory" if source == "rigid theory" else f"ODE, {label}"
            out[name] = {"psi1": np.array([r[0] for r in rows]),
                         **{k: np.array([r[1][source][k] for r in rows]) for k in ("psi2", "spin_norm")}}
    return out


def test4_curves() -> dict:
    """e_t, ω and the recoil angle against θ at Test 4's inputs: rigid theory and the ODE."""
    t4 = TEST4
    data = {"ODE": [], "rigid theory": []}
    for deg in CURVE_THETA:
        th = math.radians(deg)
        case = wall_case("curve", t4["material"], t4["R"], t4["V"] * math.sin(th), t4["V"] * math.cos(th),
                         t4["e"], t4["mu"], finish=False)
        for source, m in _wall_metrics(case).items():
            data[source].append({"theta": deg, "e_t": m["e_t"], "omega": m["omega"],
                                 "recoil_deg": recoil_deg(m, case)})
    return {k: {key: np.array([r[key] for r in v]) for key in v[0]} for k, v in data.items()}


def restitution_curve() -> dict:
    """Test 3's closed form: the rebound and the duration over the elastic T_c against e."""
    t4 = TEST4
    m = MATERIALS[t4["material"]].rho * math.pi * t4["R"] ** 2
    k = stiffness(MATERIALS[t4["material"]])
    elastic = normal_closed_form(m, k, 1.0, t4["V"])["duration"]
    rows = [normal_closed_form(m, k, e, t4["V"]) for e in CURVE_E]
    return {"e": np.array(CURVE_E), "rebound": np.array([r["rebound"] for r in rows]),
            "duration": np.array([r["duration"] / elastic for r in rows]), "elastic": elastic}


PLOTTED = ("psi2", "spin_norm", "e_t", "omega", "recoil_deg", "rebound", "duration")


def measured_points(suite: Suite, tests: tuple[int, ...], key: str, x) -> dict:
    """engine -> {key: …, metric: …} of the suite's points in ``tests`` (NaN where a run shows no value);
    ``x(point)`` the abscissa."""
    out = {}
    for p in suite.points:
        if p.test not in tests:
            continue
        for engine in suite.engines:
            got = suite.measured.get((p.case.name, engine))
            if not got:
                continue
            row = out.setdefault(engine, {})
            values = dict(got)
            if "psi2" in got:
                values["recoil_deg"] = recoil_deg(got, p.case)
            row.setdefault(key, []).append(x(p))
            for name in PLOTTED:
                row.setdefault(name, []).append(values.get(name, math.nan))
    return {e: {k: np.array(v, dtype=float) for k, v in d.items()} for e, d in out.items()}
