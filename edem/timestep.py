"""The stiffest contact mode of a case, its contact time T_c, the stability limit and the default dt.

A contact's normal mode has ω² = k_n·M_n with the mobility M_n = 1/m_i + 1/m_j + (r_i×n)²/I_i + (r_j×n)²/I_j
(a wall contributes nothing). Per body the largest normal lever arm is 0 for a circle, |a − b| for an
ellipse (the largest offset of its lowest point from the centroid) and √(a²+b²) for a rectangle's corner;
the largest tangential lever arm is the bounding radius. The stiffest mode is bounded by the two most
mobile bodies in contact with each other (or one body on a wall), normal and tangential alike.

T_c = π/ω_max is the undamped half-period of that mode; the default dt is T_c/50 (restitution is biased
high by +0.006 at T_c/50 for e = 0.5, REFERENCE_NOTES.md). Explicit integration of a damped oscillator is
stable for dt < 2(√(1+ζ²) − ζ)/ω, the limit a user-given dt must stay under.
"""

from __future__ import annotations

import math

from .restitution import damping_ratio
from .shapes import CIRCLE, ELLIPSE

DEFAULT_STEPS_PER_CONTACT = 50


def _mobilities(body) -> tuple[float, float]:
    s = body.shape
    lever_n = 0.0 if s.code == CIRCLE else abs(s.a - s.b) if s.code == ELLIPSE else math.hypot(s.a, s.b)
    m, inertia = body.mass, body.inertia
    return 1.0 / m + lever_n**2 / inertia, 1.0 / m + s.bounding_radius**2 / inertia


def omega_max(case) -> float:
    """Largest angular frequency (rad/s) of any normal or tangential contact mode the case can have."""
    mob = [_mobilities(b) for b in case.bodies]
    mob_n = sorted((m[0] for m in mob), reverse=True)
    mob_t = sorted((m[1] for m in mob), reverse=True)
    kn, kt = case.contact.stiffness, case.contact.tangential_stiffness
    candidates = []
    if case.walls:
        candidates += [kn * mob_n[0], kt * mob_t[0]]
    if len(case.bodies) > 1:
        candidates += [kn * (mob_n[0] + mob_n[1]), kt * (mob_t[0] + mob_t[1])]
    if not candidates:  # a lone body with nothing to hit: any dt works; use its wall-free normal mode
        candidates = [kn * mob_n[0]]
    return math.sqrt(max(candidates))


def contact_time(case) -> float:
    """T_c = π/ω_max (s)."""
    return math.pi / omega_max(case)


def default_dt(case) -> float:
    return contact_time(case) / DEFAULT_STEPS_PER_CONTACT


def worst_damping_ratio(case) -> float:
    """The largest ζ of any mode: the target ζ, raised by √(M_n·m_t) where the translational mass sizes it."""
    zeta = damping_ratio(case.contact.restitution)
    if case.contact.damping_mass == "translational":
        worst = max(_mobilities(b)[0] * b.mass for b in case.bodies)
        zeta *= math.sqrt(worst)
    return zeta


def stability_limit(case) -> float:
    """Largest stable dt (s) of the explicit integrator for the stiffest damped mode."""
    zeta = worst_damping_ratio(case)
    return 2.0 * (math.sqrt(1.0 + zeta * zeta) - zeta) / omega_max(case)
