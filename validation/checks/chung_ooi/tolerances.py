"""What the Chung & Ooi suite checks in each engine, against which expected value, within which tolerance
and why: a velocity's tolerance is a fraction of the impact's scale (|u_n⁻|, |u_n⁻|/R, ...), a duration's a
number of steps, each engine's with its measured reason."""

from __future__ import annotations

import numpy as np

from ...compare import Tolerance
from .cases import SAME_LAW
from .theory import Theory, geometry, touching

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
    n, _, ra, rb, u = geometry(case, y)
    u_n = abs(float(u @ n))
    u_t = abs(float(u @ np.array([-n[1], n[0]])))
    mu = case.wall_friction(0) if case.walls else case.contact.friction
    mue = mu * (1.0 + case.contact.restitution)
    R = [b.shape.a for b in case.bodies]
    return float({"psi2": 2.0 / mue if mue else 1.0, "spin_norm": 1.0 / mue if mue else 1.0,
                  "e_t": u_n / u_t if u_t else 1.0, "omega": u_n / R[0], "body0_omega": u_n / R[0],
                  "body1_omega": u_n / R[-1], "rebound": 1.0}.get(metric, u_n))


def checks(point, engine: str, theory: Theory) -> list[tuple[str, str, Tolerance | None, str]]:
    """(metric, the theory's source of its expected value, tolerance or None for a not-comparable row, note)
    of ``engine`` on ``point``."""
    case, name = point.case, point.case.name
    out = []

    def tol(metric, rtol, atol, reason):
        return Tolerance(name, metric, engine, rtol, atol, reason)
    fraction, why = FRACTION[engine]
    same_law = engine in SAME_LAW
    source = "ODE" if same_law else "rigid theory"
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
        out.append(("rebound", source, tol("rebound", 0.0, *REBOUND[engine]), ""))
        if same_law:
            steps, reason = DURATION[engine]
            out.append(("duration", "ODE", tol("duration", 0.0, steps * case.dt, reason), ""))
    for metric in TANGENTIAL:
        if metric in theory.values["rigid theory"] and point.kind == "oblique":
            out.append((metric, source, tol(metric, 0.0, fraction * scale(case, metric), why), ""))
            if engine == "edem" and theory.sliding and point.test == 4:
                out.append((metric, "rigid theory",
                            tol(metric, 0.0, RIGID_IN_SLIDING[0] * scale(case, metric), RIGID_IN_SLIDING[1]),
                            "sliding throughout"))
        elif metric in theory.values["rigid theory"]:  # the normal tests' pairs: velocities after
            out.append((metric, source, tol(metric, 0.0, fraction * scale(case, metric), why), ""))
    return out
