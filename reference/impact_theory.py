"""Closed-form rigid-body impacts in 2D: one body on a rigid wall, two bodies without friction.

Formulas from docs/theory.md ("Rigid-body impact of an ellipse on a rigid floor") and Stronge,
*Impact Mechanics* (Cambridge, 2000: planar impact with friction, energetic restitution). Conventions: spin
counter-clockwise positive, ``r × P = r_x P_y − r_y P_x``, the velocity of a body point ``c + r`` is
``v + ω ẑ × r = (v_x − ω r_y, v_y + ω r_x)``.

Wall contact: ``n`` is the wall's unit normal into the body's side, ``t = (n_y, −n_x)`` (a floor with n = +y
has t = +x, docs/theory.md's frame). With ``r_n = r·n``, ``r_t = r·t`` an impulse ``P = p_n n + p_t t`` at the
contact changes the contact point's velocity ``(u_n, u_t)`` by ``W (p_n, p_t)``, with the mobilities
``W_nn = 1/m + r_t²/I``, ``W_tt = 1/m + r_n²/I``, ``W_nt = −r_n r_t/I`` (docs/theory.md's M_nn, M_tt, M_tn).

The spring–dashpot's restitution and contact time are in :mod:`edem._restitution` (not repeated here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

LAWS = ("stronge", "poisson")


@dataclass(frozen=True)
class WallImpact:
    """The body's velocity after a wall impact and the impulse ``P = p_n n + p_t t`` that produced it."""

    vx: float
    vy: float
    omega: float
    p_n: float
    p_t: float
    regime: str
    """"frictionless", or the slip phases in order: "stick", "slide", "slide, then stick",
    "slide, then reverse slide"."""
    law_independent: bool
    """True when u_n is linear in p_n throughout (one phase, no friction, or r_n r_t = 0): Newton's kinematic,
    Poisson's kinetic and Stronge's energetic restitution then give this same result."""


def wall_impact(m, I, r_contact, n, v, omega, e, mu, law="stronge") -> WallImpact:  # noqa: E741
    """Rigid body (mass m, moment of inertia I about the centroid) hitting a rigid wall at one point.

    ``r_contact``: centroid → contact point; ``n``: wall normal into the body's side; ``v``, ``omega``: the
    centroid's velocity and the spin before; ``e``: restitution; ``mu``: Coulomb friction coefficient.

    The normal impulse p is the clock (Stronge): along it ``du/dp = W (1, f)`` with the friction ratio
    ``f = −sgn(u_t) μ`` while sliding; when the slip stops the contact sticks (``f = −W_nt/W_tt``, u_t stays
    0) if ``μ ≥ μ_crit = |W_nt|/W_tt``, else it slides the other way (sign of W_nt). Compression ends at
    ``u_n = 0`` (impulse p_c, normal work W_c = ∫u_n dp < 0). The impact ends where

    * ``law="stronge"`` (energetic): the normal work of restitution is ``−e² W_c``; never gains energy;
    * ``law="poisson"`` (kinetic): ``p = (1 + e) p_c``; differs from Stronge when a_n = du_n/dp changes
      (the slip stops or reverses with ``r_n r_t ≠ 0``).

    Each phase is linear in p, so both are exact piecewise (a quadratic per phase for Stronge). With no
    initial slip the path is one phase and the result is docs/theory.md's formulas (Newton = Poisson =
    Stronge): ``μ_eff = min(μ, μ_crit)``, ``p_t = −sgn(W_nt) μ_eff p_n``, ``p_n = −(1+e) u_n / (W_nn − μ_eff
    |W_nt|)``; for the dropped ellipse ``μ_crit = |d| h/(k² + h²)`` (:func:`ellipse_floor_drop`). With initial
    slip or spin the three laws can differ (docs/theory.md); Newton's is not offered.
    """
    if law not in LAWS:
        raise ValueError(f"law must be one of {LAWS}, got {law!r}")
    if not 0.0 <= e <= 1.0 or mu < 0.0:
        raise ValueError(f"need 0 <= e <= 1 and mu >= 0, got e={e}, mu={mu}")
    norm = math.hypot(n[0], n[1])
    nx, ny = float(n[0]) / norm, float(n[1]) / norm
    tx, ty = ny, -nx
    rx, ry = float(r_contact[0]), float(r_contact[1])
    vx, vy, omega = float(v[0]), float(v[1]), float(omega)
    r_n, r_t = rx * nx + ry * ny, rx * tx + ry * ty
    ux, uy = vx - omega * ry, vy + omega * rx
    u_n, u_t = ux * nx + uy * ny, ux * tx + uy * ty
    if u_n >= 0.0:
        raise ValueError(f"the contact point is not approaching the wall (u_n = {u_n:.6g} m/s)")
    w_nn, w_tt, w_nt = 1.0 / m + r_t * r_t / I, 1.0 / m + r_n * r_n / I, -r_n * r_t / I
    if abs(u_t) <= 1e-12 * abs(u_n):
        u_t = 0.0

    p = p_t = work_c = 0.0
    remaining = None  # after compression: the normal impulse (Poisson) or normal work (Stronge) still to go
    phases: list[tuple[str, float]] = []
    slopes: list[float] = []
    # Each pass runs one phase to its end: the slip stopping, the end of compression or the end of the
    # impact. A phase with a_n <= 0 (sliding, large μ) always stops slipping first, since W is positive
    # definite, and after the slip stops a_n > 0; so at most four passes.
    for _ in range(6):
        f, phase = _friction_ratio(u_t, w_nt, w_tt, mu)
        if not phases or phases[-1] != (phase, f):
            phases.append((phase, f))
        a_n, a_t = w_nn + w_nt * f, 0.0 if phase == "stick" else w_nt + w_tt * f
        slopes.append(a_n)
        span = -u_t / a_t if u_t * a_t < 0.0 else math.inf  # normal impulse until the slip stops
        if remaining is None:
            dp = -u_n / a_n if a_n > 0.0 else math.inf
        elif law == "poisson":
            dp = remaining
        else:
            dp = 2.0 * remaining / (u_n + math.sqrt(u_n * u_n + 2.0 * a_n * remaining))
        stops = span < dp
        dp = min(dp, span)
        work = u_n * dp + 0.5 * a_n * dp * dp
        p, p_t = p + dp, p_t + f * dp
        u_n, u_t = u_n + a_n * dp, 0.0 if stops else u_t + a_t * dp
        if remaining is None:
            work_c += work
            if not stops:  # end of compression
                u_n = 0.0
                remaining = e * p if law == "poisson" else -e * e * work_c
                if remaining == 0.0:
                    break
        elif stops:
            remaining -= dp if law == "poisson" else work
        else:
            break
    else:  # pragma: no cover - bounded above
        raise RuntimeError("impact phases did not terminate")

    px, py = p * nx + p_t * tx, p * ny + p_t * ty
    regime = "frictionless" if mu == 0.0 else ", then ".join(
        "reverse slide" if k and name == "slide" else name for k, (name, _) in enumerate(phases))
    independent = max(slopes) - min(slopes) <= 1e-12 * max(slopes)
    return WallImpact(vx=vx + px / m, vy=vy + py / m, omega=omega + (rx * py - ry * px) / I,
                      p_n=p, p_t=p_t, regime=regime, law_independent=independent)


def _friction_ratio(u_t, w_nt, w_tt, mu) -> tuple[float, str]:
    """dp_t/dp in the current phase and its name: sliding against u_t, sticking, or sliding from rest."""
    if u_t != 0.0:
        return -math.copysign(mu, u_t), "slide"
    if mu * w_tt >= abs(w_nt):
        return -w_nt / w_tt, "stick"
    return -math.copysign(mu, w_nt), "slide"


@dataclass(frozen=True)
class PairImpact:
    """Both bodies' velocities and spins after a frictionless impact, the impulse J on body 2 along n."""

    v1: tuple[float, float]
    w1: float
    v2: tuple[float, float]
    w2: float
    impulse: float
    u_n: float
    """Normal relative velocity of the contact points before (body 2 minus body 1), negative."""
    mobility: float
    """K = 1/m1 + 1/m2 + (r1×n)²/I1 + (r2×n)²/I2."""


def pair_impact(m1, I1, m2, I2, r1, r2, n, v1, w1, v2, w2, e) -> PairImpact:  # noqa: E741
    """Frictionless impact of two rigid bodies at one point (docs/theory.md's two-body formula).

    ``r1``, ``r2``: from each centroid to the contact point; ``n``: unit normal from body 1 towards body 2.
    ``u_n = n·[(v2 + w2 ẑ×r2) − (v1 + w1 ẑ×r1)] < 0``, ``J = −(1+e) u_n / K`` with
    ``K = 1/m1 + 1/m2 + (r1×n)²/I1 + (r2×n)²/I2``; body 2 receives ``J n`` and body 1 ``−J n``. Linear and
    angular momentum are conserved; the kinetic energy drops by ``(1−e²) u_n²/(2K)``.
    """
    norm = math.hypot(n[0], n[1])
    nx, ny = float(n[0]) / norm, float(n[1]) / norm
    (r1x, r1y), (r2x, r2y), (v1x, v1y), (v2x, v2y) = ((float(x), float(y)) for x, y in (r1, r2, v1, v2))
    w1, w2 = float(w1), float(w2)
    c1, c2 = r1x * ny - r1y * nx, r2x * ny - r2y * nx  # r × n
    u_n = (v2x - w2 * r2y - v1x + w1 * r1y) * nx + (v2y + w2 * r2x - v1y - w1 * r1x) * ny
    if u_n >= 0.0:
        raise ValueError(f"the bodies are not approaching at the contact (u_n = {u_n:.6g} m/s)")
    k = 1.0 / m1 + 1.0 / m2 + c1 * c1 / I1 + c2 * c2 / I2
    j = -(1.0 + e) * u_n / k
    return PairImpact(v1=(v1x - j * nx / m1, v1y - j * ny / m1), w1=w1 - j * c1 / I1,
                      v2=(v2x + j * nx / m2, v2y + j * ny / m2), w2=w2 + j * c2 / I2,
                      impulse=j, u_n=u_n, mobility=k)


def ellipse_floor_drop(a, b, theta, m, I, v0, e, mu) -> dict:  # noqa: E741
    """The explicit formulas of docs/theory.md for an ellipse (semi-axes a, b, tilt θ in radians, mass m,
    inertia I) dropped without spin at speed v0 > 0 onto a floor with restitution e and friction μ.

    Lowest point at centroid + (d, −h): ``h = √(a² sin²θ + b² cos²θ)``, ``d = −(a²−b²) sinθ cosθ / h``;
    ``k² = I/m``, ``M_tt = 1/m + h²/I``, ``M_nn = 1/m + d²/I``, ``M_tn = d h/I``, ``κ = d²/k²``;
    ``μ_crit = |d| h/(k² + h²)``, ``μ_eff = min(μ, μ_crit)``, ``P_n = (1+e) v0 / (1/m + (d² − μ_eff|d|h)/I)``,
    ``P_t = −sgn(d) μ_eff P_n``, ``vx = P_t/m``, ``vy = −v0 + P_n/m``, ``ω = (d P_n + h P_t)/I``.
    ``apparent_restitution`` is the frictionless vy⁺/v0 = (e − κ)/(1 + κ).
    """
    s, c = math.sin(theta), math.cos(theta)
    h = math.sqrt(a * a * s * s + b * b * c * c)
    d = -(a * a - b * b) * s * c / h
    k2 = I / m
    mu_crit = abs(d) * h / (k2 + h * h)
    mu_eff = min(mu, mu_crit)
    p_n = (1.0 + e) * v0 / (1.0 / m + (d * d - mu_eff * abs(d) * h) / I)
    p_t = -math.copysign(1.0, d) * mu_eff * p_n if d != 0.0 else 0.0
    kappa = d * d / k2
    return {"h": h, "d": d, "k2": k2, "M_nn": 1.0 / m + d * d / I, "M_tt": 1.0 / m + h * h / I,
            "M_tn": d * h / I, "kappa": kappa, "mu_crit": mu_crit, "mu_eff": mu_eff, "P_n": p_n, "P_t": p_t,
            "vx": p_t / m, "vy": -v0 + p_n / m, "omega": (d * p_n + h * p_t) / I,
            "apparent_restitution": (e - kappa) / (1.0 + kappa)}
