"""The quantities ``edem validate`` compares, each with its unit, measured from one engine's RunResult.

A metric belongs to a group; a case gets the groups that apply to it (:func:`groups_for`):

* ``impact``: the first wall impact of body 0: post vx, vy, ω, the apparent restitution vy⁺/v0
  (v0 = −pre vy), the contact duration t_end − t_start and the fraction of kinetic energy it took;
* ``bounce``: the centroid's highest y and its time in the flights after the first two impacts;
* ``rest``: the final pose, y and the angle mod π in [−π/2, π/2) (not for circles: the angle is unseen);
* ``launch``: horizontal travel and total rotation of body 0 from the start to the end;
* ``collide``: both bodies' velocities and spins after their first contact, its duration, the kinetic
  energy it took, and the drift of linear and angular momentum from the start to the end.

``closed_form`` metrics are the ones the analytic engine gives (its rigid first impact and the ballistic
flight after it); ``exact`` metrics have a value fixed by a conservation law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Metric:
    name: str
    unit: str
    group: str
    description: str
    closed_form: bool = False
    exact: float | None = None


METRICS = {m.name: m for m in (
    Metric("impact1_vx", "m/s", "impact", "first impact: post vx", closed_form=True),
    Metric("impact1_vy", "m/s", "impact", "first impact: post vy", closed_form=True),
    Metric("impact1_omega", "rad/s", "impact", "first impact: post spin", closed_form=True),
    Metric("impact1_restitution", "1", "impact", "first impact: apparent restitution vy+/v0",
           closed_form=True),
    Metric("impact1_duration", "s", "impact", "first impact: contact duration", closed_form=True),
    Metric("impact1_energy_loss", "1", "impact", "first impact: fraction of kinetic energy lost",
           closed_form=True),
    Metric("bounce1_height", "m", "bounce", "peak centroid y after impact 1", closed_form=True),
    Metric("bounce1_time", "s", "bounce", "time of that peak", closed_form=True),
    Metric("bounce2_height", "m", "bounce", "peak centroid y after impact 2"),
    Metric("bounce2_time", "s", "bounce", "time of that peak"),
    Metric("rest_y", "m", "rest", "final centroid y"),
    Metric("rest_angle", "rad", "rest", "final angle mod pi, in [-pi/2, pi/2)"),
    Metric("travel_x", "m", "launch", "horizontal travel, final x - initial x"),
    Metric("rotation", "rad", "launch", "total rotation, final angle - initial angle"),
    Metric("body0_vx", "m/s", "collide", "body 0 after the collision: vx", closed_form=True),
    Metric("body0_vy", "m/s", "collide", "body 0 after the collision: vy", closed_form=True),
    Metric("body0_omega", "rad/s", "collide", "body 0 after the collision: spin", closed_form=True),
    Metric("body1_vx", "m/s", "collide", "body 1 after the collision: vx", closed_form=True),
    Metric("body1_vy", "m/s", "collide", "body 1 after the collision: vy", closed_form=True),
    Metric("body1_omega", "rad/s", "collide", "body 1 after the collision: spin", closed_form=True),
    Metric("collision_duration", "s", "collide", "collision: contact duration", closed_form=True),
    Metric("collision_energy_loss", "1", "collide", "collision: fraction of kinetic energy lost",
           closed_form=True),
    Metric("momentum_drift", "1", "collide", "|P_end - P_0| / sum m|v_0|", exact=0.0),
    Metric("angular_momentum_drift", "1", "collide", "|L_end - L_0| / sum m|v_0| R (about the origin)",
           exact=0.0),
)}

GROUPS = {"drop": ("impact", "bounce", "rest"), "launch": ("impact", "bounce", "rest", "launch"),
          "collide": ("collide",)}
"""Metric groups by the case's kind, the prefix of its name before the first underscore."""
FIRST_IMPACT = ("impact",)
"""The groups of a case shortened to its first impact (the convergence families and the tilt sweep)."""


def groups_for(case) -> tuple[str, ...]:
    kind = case.name.split("_", 1)[0]
    if kind not in GROUPS:
        raise ValueError(f"case {case.name!r}: no metrics for kind {kind!r} (known: {', '.join(GROUPS)})")
    return GROUPS[kind]


def metric_names(case, groups) -> list[str]:
    """The metrics of ``groups`` that apply to ``case``, in table order."""
    circle = case.bodies[0].shape.kind == "circle"
    return [m.name for m in METRICS.values() if m.group in groups and not (circle and m.name == "rest_angle")]


def kinetic_energy(body, v: dict) -> float:
    """½ m |v|² + ½ I ω² (J per metre) of ``body`` (an edem.Body) at ``v`` (vx, vy, omega)."""
    return 0.5 * body.mass * (v["vx"] ** 2 + v["vy"] ** 2) + 0.5 * body.inertia * v["omega"] ** 2


def finished_impacts(result, body: int, prefix: str) -> list[dict]:
    """The body's finished impacts with partners starting with ``prefix``, in time order."""
    return [e for e in result.impacts if e["body"] == body and e["other"].startswith(prefix) and e["post"]]


def _impact(case, result) -> dict[str, float]:
    eps = finished_impacts(result, 0, "wall:")
    if not eps:
        return {}
    first, body = eps[0], case.bodies[0]
    pre, post = first["pre"], first["post"]
    ke = kinetic_energy(body, pre)
    out = {"impact1_vx": post["vx"], "impact1_vy": post["vy"], "impact1_omega": post["omega"],
           "impact1_restitution": -post["vy"] / pre["vy"],
           "impact1_energy_loss": 1.0 - kinetic_energy(body, post) / ke}
    if first["t_end"] > first["t_start"]:  # a rigid impact (the analytic engine's) takes no time
        out["impact1_duration"] = first["t_end"] - first["t_start"]
    return out


def _bounce(case, result) -> dict[str, float]:
    eps = finished_impacts(result, 0, "wall:")
    track = result.body_track(0)
    t, y = track["t"], track["y"]
    out = {}
    for k in (1, 2):
        if len(eps) < k:
            break
        t_next = eps[k]["t_start"] if len(eps) > k else math.inf
        inside = (t >= eps[k - 1]["t_end"]) & (t <= t_next)
        if not inside.any():
            break
        i = int(np.flatnonzero(inside)[np.argmax(y[inside])])
        out[f"bounce{k}_height"], out[f"bounce{k}_time"] = float(y[i]), float(t[i])
    return out


def angle_mod_pi(angle: float) -> float:
    """The angle folded into [−π/2, π/2): an ellipse or a rectangle looks the same turned by π."""
    return (angle + 0.5 * math.pi) % math.pi - 0.5 * math.pi


def _rest(case, result) -> dict[str, float]:
    final = result.final[0]
    return {"rest_y": final["y"], "rest_angle": angle_mod_pi(final["angle"])}


def _launch(case, result) -> dict[str, float]:
    body, final = case.bodies[0], result.final[0]
    return {"travel_x": final["x"] - body.position[0], "rotation": final["angle"] - body.angle}


def momenta(case, states) -> tuple[np.ndarray, float]:
    """Linear momentum (2,) and angular momentum about the origin of ``states`` (x, y, vx, vy, omega)."""
    p, ang = np.zeros(2), 0.0
    for body, s in zip(case.bodies, states, strict=True):
        p += body.mass * np.array([s["vx"], s["vy"]])
        ang += body.mass * (s["x"] * s["vy"] - s["y"] * s["vx"]) + body.inertia * s["omega"]
    return p, ang


def _collide(case, result) -> dict[str, float]:
    out = {}
    start = [{"x": b.position[0], "y": b.position[1], "vx": b.velocity[0], "vy": b.velocity[1],
              "omega": b.spin} for b in case.bodies]
    hits = [finished_impacts(result, k, "body:") for k in (0, 1)]
    if all(hits):
        pre = post = 0.0
        for k, eps in enumerate(hits):
            first = eps[0]
            out.update({f"body{k}_vx": first["post"]["vx"], f"body{k}_vy": first["post"]["vy"],
                        f"body{k}_omega": first["post"]["omega"]})
            pre += kinetic_energy(case.bodies[k], first["pre"])
            post += kinetic_energy(case.bodies[k], first["post"])
        out["collision_energy_loss"] = 1.0 - post / pre
        if hits[0][0]["t_end"] > hits[0][0]["t_start"]:
            out["collision_duration"] = hits[0][0]["t_end"] - hits[0][0]["t_start"]
    speed = sum(b.mass * math.hypot(*b.velocity) for b in case.bodies)
    reach = sum(b.mass * math.hypot(*b.velocity) * b.shape.bounding_radius for b in case.bodies)
    p0, l0 = momenta(case, start)
    p1, l1 = momenta(case, result.final)
    out["momentum_drift"] = float(np.hypot(*(p1 - p0))) / speed
    out["angular_momentum_drift"] = abs(l1 - l0) / reach
    return out


_EXTRACT = {"impact": _impact, "bounce": _bounce, "rest": _rest, "launch": _launch, "collide": _collide}


def extract(case, result, groups, closed_form_only: bool = False) -> dict[str, float]:
    """The metrics of ``groups`` measured on ``result`` (a metric the run does not show is left out).

    ``closed_form_only`` keeps only the closed-form metrics (for the analytic engine, whose final state is
    the ballistic flight's at the next contact, not a rest pose).
    """
    wanted = set(metric_names(case, groups))
    out = {}
    for group in groups:
        out.update(_EXTRACT[group](case, result))
    return {name: float(v) for name, v in out.items()
            if name in wanted and (METRICS[name].closed_form or not closed_form_only)}
