"""The stiffest contact mode of a case, its contact time T_c, the stability limit and the default dt.

A contact's normal mode has ω² = k_n·M_n with the mobility M_n = 1/m_i + 1/m_j + (r_i×n)²/I_i + (r_j×n)²/I_j
(a wall contributes nothing). Per body the largest normal lever arm is 0 for a circle, |a − b| for an
ellipse (the largest offset of its lowest point from the centroid) and √(a²+b²) for a rectangle's corner;
the largest tangential lever arm is the bounding radius. The stiffest mode is bounded by the two most
mobile bodies in contact with each other (or one body on a wall), normal and tangential alike.

T_c = π/ω_max is the undamped half-period of that mode. The core's scheme (velocity Verlet with the dashpot
on the predicted full-step velocity v_{n+½} + (dt/2)(2a_n − a_{n−1}), :mod:`edem._forces`) is stable on the
damped oscillator for dt < 2(√(1+16ζ²) − 4ζ)/ω: the spectral radius of its linear map (state x, v, a_n,
a_{n−1}) reaches 1 there, computed for ζ from 0 to 16 (``tests/core/test_timestep.py``); the half-step dashpot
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
steps 0.14–0.29 (dt/T_c)² on the validation's first impacts, ``tests/core/test_timestep.py``). For ζ ≫ 1 the
limit is ≈ 1/(4ζω), so the default stays at π/25 ≈ 13 % of it whatever e. The default is also at
most the sampling interval and duration/1000. A dt above five times the damping-resolved default,
T_c / (10·max(1, 2ζ)), is inaccurate: :func:`verlet_restitution` gives the first-impact restitution the
integrator then produces.

All of these are resolved once per case (:func:`resolve`, a :class:`Resolved` that travels with the case as
``case.resolved``); the functions below read it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._forces import SLIDING_MOBILITY_FLOOR
from ._restitution import damping_ratio
from ._shapes import CIRCLE, ELLIPSE

DEFAULT_STEPS_PER_CONTACT = 50
ACCURATE_STEPS_PER_CONTACT = 10
"""Fewest steps per T_c (per T_c/(2ζ) when ζ > ½) a dt may give without an accuracy warning."""
MIN_STEPS_PER_RUN = 1000
"""The default dt gives at least this many steps per run."""
PACKING_CONTACTS = 7
"""Most contacts per body the packing limit allows for (measured: 7 on an ellipse, 6 on a circle)."""


@dataclass(frozen=True)
class Resolved:
    """A case's derived time-stepping parameters, each computed once (:func:`resolve`)."""

    stiffness: float
    """k_n (N/m)."""
    tangential_stiffness: float
    """k_t = ratio · k_n (N/m)."""
    damping_ratio: float
    """ζ whose force-clipped restitution is the case's e (:func:`edem._restitution.damping_ratio`)."""
    worst_damping_ratio: float
    """The largest ζ of any mode (:func:`worst_damping_ratio`)."""
    omega_max: float
    """The stiffest contact mode's angular frequency (rad/s, :func:`omega_max`)."""
    packing_omega: float
    """The packing's summed-stiffness frequency (rad/s, :func:`packing_omega`)."""
    stability_limit: float
    """Largest stable dt (s, :func:`stability_limit`)."""
    sample_interval: float
    duration: float
    case_dt: float | None
    """The case's own dt (s), None for the default."""

    @property
    def contact_time(self) -> float:
        """T_c = π/ω_max (s)."""
        return math.pi / self.omega_max

    @property
    def damping_factor(self) -> float:
        """max(1, 2ζ): how much faster than the spring the dashpot's rate c/m = 2ζω is."""
        return max(1.0, 2.0 * self.worst_damping_ratio)

    def dt_for(self, steps_per_contact: float) -> float:
        """T_c / (steps_per_contact · max(1, 2ζ)): the dt giving that many steps per the fastest rate."""
        return self.contact_time / (steps_per_contact * self.damping_factor)

    @property
    def accuracy_limit(self) -> float:
        """Largest dt without an accuracy warning: T_c/(10·max(1, 2ζ))."""
        return self.dt_for(ACCURATE_STEPS_PER_CONTACT)

    @property
    def default_dt(self) -> float:
        """T_c/(50·max(1, 2ζ)), at most the sampling interval and duration/1000 (s)."""
        return min(self.dt_for(DEFAULT_STEPS_PER_CONTACT), self.sample_interval,
                   self.duration / MIN_STEPS_PER_RUN)

    @property
    def dt(self) -> float:
        """The dt every stepping engine runs the case at: the case's, else :attr:`default_dt` (s)."""
        return self.case_dt if self.case_dt is not None else self.default_dt

    @property
    def dt_source(self) -> str:
        return "the case's dt" if self.case_dt is not None else "the default dt"


def resolve(case) -> Resolved:
    """The :class:`Resolved` parameters of ``case`` (read them as ``case.resolved``, computed once)."""
    law = case.contact
    zeta = damping_ratio(law.restitution)
    worst = _worst_damping_ratio(case, zeta)
    omega, packing = _omega_max(case), _packing_omega(case)
    limit = 2.0 / ((math.hypot(1.0, 4.0 * worst) + 4.0 * worst) * max(omega, packing))  # 2(√(1+16ζ²) − 4ζ)/ω
    return Resolved(law.stiffness, law.tangential_stiffness, zeta, worst, omega, packing, limit,
                    case.sample_interval, case.duration, case.dt)


def _mobilities(body) -> tuple[float, float]:
    s = body.shape
    lever_n = 0.0 if s.code == CIRCLE else abs(s.a - s.b) if s.code == ELLIPSE else math.hypot(s.a, s.b)
    m, inertia = body.mass, body.inertia
    return 1.0 / m + lever_n**2 / inertia, 1.0 / m + s.bounding_radius**2 / inertia


def _omega_max(case) -> float:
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


def _worst_damping_ratio(case, zeta: float) -> float:
    if case.contact.damping_mass == "translational":
        worst = max(_mobilities(b)[0] * b.mass for b in case.bodies)
        zeta *= math.sqrt(worst)
    elif case.contact.damping_mass == "stick-slip":
        zeta /= math.sqrt(SLIDING_MOBILITY_FLOOR)
    return zeta


def _packing_omega(case) -> float:
    room = min(PACKING_CONTACTS, len(case.bodies) - 1 + len(case.walls))
    if room < 2:
        return 0.0
    mobility = max(1.0 / b.mass + b.shape.bounding_radius**2 / b.inertia for b in case.bodies)
    return math.sqrt(room * max(case.contact.stiffness, case.contact.tangential_stiffness) * mobility)


def omega_max(case) -> float:
    """Largest angular frequency (rad/s) of any normal or tangential contact mode the case can have."""
    return case.resolved.omega_max


def contact_time(case) -> float:
    """T_c = π/ω_max (s)."""
    return case.resolved.contact_time


def damping_factor(case) -> float:
    """max(1, 2ζ): how much faster than the spring the dashpot's rate c/m = 2ζω is."""
    return case.resolved.damping_factor


def resolved_dt(case, steps_per_contact: float) -> float:
    """T_c / (steps_per_contact · max(1, 2ζ)): the dt giving that many steps per the mode's fastest rate."""
    return case.resolved.dt_for(steps_per_contact)


def default_dt(case) -> float:
    """T_c/(50·max(1, 2ζ)), at most the sampling interval and duration/1000."""
    return case.resolved.default_dt


def accuracy_limit(case) -> float:
    """Largest dt without an accuracy warning: T_c/(10·max(1, 2ζ))."""
    return case.resolved.accuracy_limit


def worst_damping_ratio(case) -> float:
    """The largest ζ of any mode: the target ζ, raised by √(M_n·m_t) where the translational mass sizes it,
    and by 2 for the stick/slip mass (at most 4 m_n, :data:`edem._forces.SLIDING_MOBILITY_FLOOR`)."""
    return case.resolved.worst_damping_ratio


def packing_omega(case) -> float:
    """√(Z·max(k_n, k_t)·max_i(1/m_i + R_i²/I_i)) (rad/s), Z = min(PACKING_CONTACTS, other bodies + walls);
    0 for a body that can touch one thing only."""
    return case.resolved.packing_omega


def stability_limit(case) -> float:
    """Largest stable dt (s): 2(√(1+16ζ²) − 4ζ)/ω for the stiffest damped single-contact mode, and for the
    packing's summed stiffness (:func:`packing_omega`) where a body has room for more than one contact."""
    return case.resolved.stability_limit


def verlet_restitution(zeta: float, omega_dt: float, phase: float = 0.0) -> float:
    """Restitution the core's loop gives a force-clipped spring–dashpot of damping ratio ζ at a step of ω·dt,
    the contact starting ``phase`` (0 ≤ phase < 1) of a step before the first step's end
    (:func:`edem._integrator.one_contact_restitution`: the core's step and force law on one body against a
    wall, m = k = 1, unit approach speed)."""
    from ._integrator import one_contact_restitution

    return one_contact_restitution(zeta, omega_dt, phase)
