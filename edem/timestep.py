"""The stiffest contact mode of a case, its contact time T_c, the stability limit and the default dt.

A contact's normal mode has ω² = k_n·M_n with the mobility M_n = 1/m_i + 1/m_j + (r_i×n)²/I_i + (r_j×n)²/I_j
(a wall contributes nothing). Per body the largest normal lever arm is 0 for a circle, |a − b| for an
ellipse (the largest offset of its lowest point from the centroid) and √(a²+b²) for a rectangle's corner;
the largest tangential lever arm is the bounding radius. The stiffest mode is bounded by the two most
mobile bodies in contact with each other (or one body on a wall), normal and tangential alike.

T_c = π/ω_max is the undamped half-period of that mode. The core's scheme (velocity Verlet with the dashpot
on the predicted full-step velocity v_{n+½} + (dt/2)(2a_n − a_{n−1}), :mod:`edem.forces`) is stable on the
damped oscillator for dt < 2(√(1+16ζ²) − 4ζ)/ω: the spectral radius of its linear map (state x, v, a_n,
a_{n−1}) reaches 1 there, computed for ζ from 0 to 16 (``tests/test_timestep.py``); the half-step dashpot
it replaced had 2(√(1+ζ²) − ζ)/ω. That holds for one contact alone. In a packing a body's contacts add
their springs and dashpots: on settled beds, pours and collapses of 460–1000 grains (k_n = 1e6, e = 0.5,
μ = 0.5; the scheme run on the linearised system of the live contacts, and the full runs) the contact
network went unstable at 0.84–0.94 × that limit (the most heavily damped mode, not the stiffest: several
dashpots on one body), velocities chattering step to step from 0.85–1.0 ×, while the run's guards fire
only at 1.6–2.1 ×. So with room for Z > 1 contacts per body (Z = min(PACKING_CONTACTS, other bodies +
walls)) the limit is also at most 2(√(1+16ζ²) − 4ζ)/√(Z·max(k_n, k_t)·max_i(1/m_i + R_i²/I_i)), R the
bounding radius: 0.53 × the single-contact limit on those scenes (Z = 7, the most contacts one ellipse
had there, walls included), 0.57–0.63 of every measured threshold. That is the limit a user-given dt
must stay under (:func:`stability_limit`; the default dt is 0.077 × the single-contact limit, 0.08–0.09
of the measured thresholds).

The default dt resolves the faster of the mode's two rates, the spring's ω and the dashpot's c/m = 2ζω, with
50 steps per π: dt = T_c / (50·max(1, 2ζ)) (T_c/50 for ζ ≤ ½, i.e. e ≳ 0.3; the restitution error there is
below 0.05 % for e = 0.5, and second order in dt: the worst over where a contact starts and ends in its
steps 0.14–0.29 (dt/T_c)² on the validation's first impacts, ``tests/test_timestep.py``). For ζ ≫ 1 the
limit is ≈ 1/(4ζω), so the default stays at π/25 ≈ 13 % of it whatever e. The default is also at
most the sampling interval and duration/1000. A dt above five times the damping-resolved default,
T_c / (10·max(1, 2ζ)), is inaccurate: :func:`verlet_restitution` gives the first-impact restitution the
integrator then produces.
"""

from __future__ import annotations

import math

from .forces import SLIDING_MOBILITY_FLOOR
from .restitution import damping_ratio
from .shapes import CIRCLE, ELLIPSE

DEFAULT_STEPS_PER_CONTACT = 50
ACCURATE_STEPS_PER_CONTACT = 10
"""Fewest steps per T_c (per T_c/(2ζ) when ζ > ½) a dt may give without an accuracy warning."""
MIN_STEPS_PER_RUN = 1000
"""The default dt gives at least this many steps per run."""
PACKING_CONTACTS = 7
"""Most contacts per body the packing limit allows for (measured: 7 on an ellipse, 6 on a circle)."""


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


def damping_factor(case) -> float:
    """max(1, 2ζ): how much faster than the spring the dashpot's rate c/m = 2ζω is."""
    return max(1.0, 2.0 * worst_damping_ratio(case))


def resolved_dt(case, steps_per_contact: float) -> float:
    """T_c / (steps_per_contact · max(1, 2ζ)): the dt giving that many steps per the mode's fastest rate."""
    return contact_time(case) / (steps_per_contact * damping_factor(case))


def default_dt(case) -> float:
    """T_c/(50·max(1, 2ζ)), at most the sampling interval and duration/1000."""
    return min(resolved_dt(case, DEFAULT_STEPS_PER_CONTACT), case.sample_interval,
               case.duration / MIN_STEPS_PER_RUN)


def accuracy_limit(case) -> float:
    """Largest dt without an accuracy warning: T_c/(10·max(1, 2ζ))."""
    return resolved_dt(case, ACCURATE_STEPS_PER_CONTACT)


def verlet_restitution(zeta: float, omega_dt: float, phase: float = 0.0) -> float:
    """Restitution the core's loop gives a force-clipped spring–dashpot of damping ratio ζ at a step of ω·dt,
    the contact starting ``phase`` (0 ≤ phase < 1) of a step before the first step's end.

    The same scheme as :mod:`edem.simulate` and :mod:`edem.forces` (kick–drift–kick, the dashpot on the
    predicted full-step velocity, its first step weighted by ½ + min(1, τ/dt)), in units of m = k = 1 and
    unit approach speed, run to the first step with no overlap (at most 10⁶ steps)."""
    dt, depth, speed, force, previous = omega_dt, -phase * omega_dt, 1.0, 0.0, 0.0
    touched = False
    for _ in range(1_000_000):
        predicted = speed - 0.5 * dt * (3.0 * force - previous)  # v_{n+½} − (dt/2)(2F_n − F_{n−1})
        speed -= 0.5 * dt * force
        depth += dt * speed
        weight = 1.0 if touched else 0.5 + (depth / (speed * dt) if speed * dt > depth else 1.0)
        previous, force = force, (max(0.0, depth + weight * 2.0 * zeta * predicted) if depth > 0.0 else 0.0)
        speed -= 0.5 * dt * force
        touched = touched or depth > 0.0
        if touched and depth <= 0.0:
            break
    return -speed


def worst_damping_ratio(case) -> float:
    """The largest ζ of any mode: the target ζ, raised by √(M_n·m_t) where the translational mass sizes it,
    and by 2 for the stick/slip mass (at most 4 m_n, :data:`edem.forces.SLIDING_MOBILITY_FLOOR`)."""
    zeta = damping_ratio(case.contact.restitution)
    if case.contact.damping_mass == "translational":
        worst = max(_mobilities(b)[0] * b.mass for b in case.bodies)
        zeta *= math.sqrt(worst)
    elif case.contact.damping_mass == "stick-slip":
        zeta /= math.sqrt(SLIDING_MOBILITY_FLOOR)
    return zeta


def packing_omega(case) -> float:
    """√(Z·max(k_n, k_t)·max_i(1/m_i + R_i²/I_i)) (rad/s), Z = min(PACKING_CONTACTS, other bodies + walls);
    0 for a body that can touch one thing only."""
    room = min(PACKING_CONTACTS, len(case.bodies) - 1 + len(case.walls))
    if room < 2:
        return 0.0
    mobility = max(1.0 / b.mass + b.shape.bounding_radius**2 / b.inertia for b in case.bodies)
    return math.sqrt(room * max(case.contact.stiffness, case.contact.tangential_stiffness) * mobility)


def stability_limit(case) -> float:
    """Largest stable dt (s): 2(√(1+16ζ²) − 4ζ)/ω for the stiffest damped single-contact mode, and for the
    packing's summed stiffness (:func:`packing_omega`) where a body has room for more than one contact."""
    zeta = worst_damping_ratio(case)
    omega = max(omega_max(case), packing_omega(case))
    return 2.0 / ((math.hypot(1.0, 4.0 * zeta) + 4.0 * zeta) * omega)  # 2(√(1+16ζ²) − 4ζ)/ω
