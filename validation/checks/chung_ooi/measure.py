"""What the Chung & Ooi suite measures: its metrics, from a run's first impact (the velocities
before and after, the duration) and trajectory (the largest overlap), or from any velocities before and
after (the theory's)."""

from __future__ import annotations

import math

import numpy as np

from ...metrics import finished_impacts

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


def normals(case, pre, post) -> dict:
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
    out): the first impact's velocities, its duration, and the largest overlap on the trajectory."""
    wall = bool(case.walls)
    eps = [finished_impacts(result, k, "wall:" if wall else "body:") for k in range(len(case.bodies))]
    if not all(eps):
        return {}
    first = [e[0] for e in eps]
    out = normals(case, [_state(f["pre"]) for f in first], [_state(f["post"]) for f in first])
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


def recoil_deg(m: dict, case) -> float:
    """The contact point's recoil angle atan(u_t⁺/u_n⁺) (degrees from the normal) from Ψ2 and the rebound."""
    mue = case.wall_friction(0) * (1.0 + case.contact.restitution)
    return math.degrees(math.atan2(m["psi2"] * mue / 2.0, m["rebound"]))
