"""The Chung & Ooi suite's points: its materials, Test 4's inputs, and one small case per point (a disc on
the infinite floor y = 0, or two discs; gravity off), mapped to 2D discs and the project's linear law
(k_n = the plane-strain effective modulus of the materials, k_t/k_n = 1, dt = T_c/200)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from edem import Body, Case, ContactLaw, Shape, Wall, contact_time

from .theory import contact_ode

ENGINES = ("edem", "yade-circle", "pymunk", "analytic")
"""The engines that run the suite (the others model ellipses by clumps or level sets: a disc adds nothing)."""
SAME_LAW = ("edem", "yade-circle")
"""Engines running the project's law (spring–dashpot, Cundall–Strack): checked against the closed form and
the ODE (the impulse engines, pymunk and analytic, against rigid theory)."""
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


def _law(k: float, e: float, mu: float) -> ContactLaw:
    return ContactLaw(stiffness=k, restitution=e, friction=mu, tangential_stiffness_ratio=KT_RATIO)


def _finish(case: Case) -> Case:
    """dt = T_c/STEPS_PER_CONTACT, sampled every step; the duration: the flight to touching plus twice the
    closed form's impact (long enough for the slowest, most damped separation)."""
    dt = contact_time(case) / STEPS_PER_CONTACT
    ref = contact_ode(case, rtol=1e-8)
    gap = GAP * min(b.shape.a for b in case.bodies)
    speed = abs(ref["pre"][-1][1] if case.walls else case.bodies[0].velocity[0] - case.bodies[1].velocity[0])
    duration = gap / speed + 2.0 * ref["duration"] + 20 * dt
    return replace(case, dt=dt, duration=duration, output_interval=dt)


def wall_case(name: str, material: str, R: float, vt: float, vn: float, e: float, mu: float,
              spin: float = 0.0, description: str = "", finish: bool = True) -> Case:
    """A disc of ``material`` on the floor y = 0 (normal +y), arriving at (vt, −vn) with ``spin``; without
    ``finish`` no dt and duration (enough for the theory, which does not step)."""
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
