"""Linear spring–dashpot normal contact: restitution, contact time and the damping ratio for a target e.

The overlap x obeys m* x'' + c x' + k x = 0 from x(0) = 0, x'(0) = v0, with ω0 = √(k/m*) and
ζ = c / (2√(k m*)). DEM codes (this one, YADE) clip attraction, so the contact ends when the force
k x + c x' returns to zero, not when the overlap does; the restitution of that force-based end is what the
core's dashpot is sized from (see docs/theory.md):

* ζ < 1: e = exp(−2ζ·arccos ζ / √(1−ζ²)), duration 2·arccos ζ / ωd with ωd = ω0√(1−ζ²);
* ζ = 1: e = e⁻², duration 2/ω0;
* ζ > 1: roots s1 > s2 of s² + 2ζω0 s + ω0² = 0; the force vanishes at t* = 2 ln(s2/s1)/(s1 − s2) and
  e = −(s1 e^{s1 t*} − s2 e^{s2 t*}) / (s1 − s2).

The overlap-based end (attraction allowed) gives the textbook e = exp(−πζ/√(1−ζ²)), kept for comparison.
"""

from __future__ import annotations

import math
from functools import lru_cache

from scipy.optimize import brentq


def clipped_restitution(zeta: float) -> float:
    """Restitution of a linear spring–dashpot whose contact ends when the force returns to zero."""
    if zeta < 0:
        raise ValueError(f"damping ratio must be >= 0, got {zeta}")
    if zeta == 0.0:
        return 1.0
    if abs(zeta - 1.0) < 1e-9:
        return math.exp(-2.0)
    if zeta < 1.0:
        return math.exp(-2.0 * zeta * math.acos(zeta) / math.sqrt(1.0 - zeta * zeta))
    s1, s2 = _overdamped_roots(zeta)
    t = 4.0 * math.log(-s2) / (s1 - s2)  # ln(s2/s1) = 2 ln(−s2) as s1·s2 = 1
    return -(s1 * math.exp(s1 * t) - s2 * math.exp(s2 * t)) / (s1 - s2)


def _overdamped_roots(zeta: float) -> tuple[float, float]:
    """Roots s1 > s2 of s² + 2ζs + 1 = 0 (ζ > 1, units of ω0) without cancellation or overflow up to the
    largest float: s2 = −ζ(1 + √(1 − 1/ζ²)) and s1 = 1/s2."""
    s2 = -zeta * (1.0 + math.sqrt((1.0 - 1.0 / zeta) * (1.0 + 1.0 / zeta)))
    return 1.0 / s2, s2


def clipped_duration(zeta: float, omega0: float) -> float:
    """Contact duration (s) of the force-clipped spring–dashpot."""
    if abs(zeta - 1.0) < 1e-9:
        return 2.0 / omega0
    if zeta < 1.0:
        return 2.0 * math.acos(zeta) / (omega0 * math.sqrt(1.0 - zeta * zeta))
    s1, s2 = _overdamped_roots(zeta)
    return 4.0 * math.log(-s2) / ((s1 - s2) * omega0)


def overlap_restitution(zeta: float) -> float:
    """Restitution when the contact ends at zero overlap (attraction allowed), ζ < 1."""
    return math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta * zeta))


def overlap_damping_ratio(e: float) -> float:
    """Inverse of :func:`overlap_restitution`: ζ = −ln e / √(π² + ln² e)."""
    return -math.log(e) / math.sqrt(math.pi**2 + math.log(e) ** 2)


@lru_cache(maxsize=256)
def damping_ratio(e: float) -> float:
    """The ζ whose force-clipped restitution is ``e`` (0 < e ≤ 1), solved with Brent's method to 1e-15."""
    if not 0.0 < e <= 1.0:
        raise ValueError(f"restitution must be in (0, 1], got {e}")
    if e == 1.0:
        return 0.0
    hi = 1.0
    while clipped_restitution(hi) > e:
        hi *= 2.0
    return brentq(lambda z: clipped_restitution(z) - e, 0.0, hi, xtol=1e-15, rtol=1e-15)
