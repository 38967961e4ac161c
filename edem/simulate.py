"""The core's time loop: per-pair contact forces and velocity-Verlet integration (the reference path).

This is the readable driver, one contact at a time in Python (every pair within reach goes through the
seed's test), kept as the reference that the compiled mass-model loop (:mod:`edem.kernels`, with its
neighbour lists and followed pairs) is tested against. The physics is the same compiled code in both: the
seed's test and the contact geometry (:func:`edem.geometry.pair_geometry`,
:func:`edem.geometry.wall_geometry`) and the force law (:func:`edem.forces.contact_force`). One step
(kick–drift–kick velocity Verlet):

1. v ← v + (F/m) dt/2, ω ← ω + (T/I) dt/2 (forces of the previous step), and each body's predicted
   full-step velocity v + (dt/2)(2F_n − F_{n−1})/m for the dashpots (:mod:`edem.forces`);
2. x ← x + v dt, θ ← θ + ω dt;
3. contacts at the new positions, forces with the half-step velocities (the tangential spring's
   increment) and the predicted ones (the dashpot), which keeps the scheme explicit;
4. v ← v + (F/m) dt/2, ω ← ω + (T/I) dt/2.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import __version__
from .errors import EngineRefusal
from .forces import NEW, P_DT, PERSISTENT, contact_force, parameters
from .geometry import pair_geometry, wall_geometry
from .guards import Watch, run_dt, run_steps
from .observables import kinetic_energy, potential_energy
from .output import ImpactRecorder, RunResult, TrajectoryRecorder, final_states
from .restitution import damping_ratio
from .state import State
from .timestep import contact_time, stability_limit


@dataclass
class Contact:
    """One active contact: body i, partner (``"wall"``, w) or (``"body"``, j), the stored tangential
    displacement ξ (m) and the last normal overlap (m)."""

    xi: np.ndarray
    depth: float = 0.0


class ContactForces:
    """Computes every contact's force on the current state and keeps the tangential springs' history."""

    def __init__(self, case, state: State):
        self.case = case
        self.k = case.contact.stiffness
        self.kt = case.contact.tangential_stiffness
        self.zeta = damping_ratio(case.contact.restitution)
        self.par = parameters(case.contact, self.zeta, 0.0)
        self.walls = [
            (np.array(w.point), np.array(w.normal), case.wall_friction(k), w.end)
            for k, w in enumerate(case.walls)
        ]
        self.mu = case.contact.friction
        self.radius = np.array([b.shape.bounding_radius for b in case.bodies])
        self.contacts: dict[tuple, Contact] = {}

    def _apply(self, key, geo, i, j, state, predicted, fresh, mu, force, torque) -> None:
        """Add one contact's force (on j along +n, on i along −n) to ``force``/``torque``; j < 0 is a wall."""
        contact = self.contacts.get(key)
        age = PERSISTENT if contact is not None else fresh
        if contact is None:
            contact = self.contacts[key] = Contact(xi=np.zeros(2))
        wall = j < 0
        j = i if wall else j
        fx, fy, ti, tj, xi0, xi1 = contact_force(
            geo.normal[0], geo.normal[1], geo.point[0], geo.point[1], geo.depth, contact.xi[0], contact.xi[1],
            mu, self.par, wall, age, state.pos[i, 0], state.pos[i, 1],
            (state.vel[i, 0], state.vel[i, 1], state.omega[i]), tuple(predicted[i]), 1.0 / state.mass[i],
            1.0 / state.inertia[i], state.pos[j, 0], state.pos[j, 1],
            (state.vel[j, 0], state.vel[j, 1], state.omega[j]), tuple(predicted[j]), 1.0 / state.mass[j],
            1.0 / state.inertia[j])
        contact.xi = np.array([xi0, xi1])
        contact.depth = geo.depth
        force[i] -= (fx, fy)
        torque[i] -= ti
        if not wall:
            force[j] += (fx, fy)
            torque[j] += tj

    def __call__(self, state: State, dt: float, predicted=None, fresh: int = PERSISTENT):
        """Forces (n, 2) and torques (n,) at the current positions, using the current velocities and, for
        the dashpots, ``predicted`` (n, 3) full-step ones (default: the current ones, as at a run's start); a
        contact not there at the last call has age ``fresh`` (:data:`edem.forces.NEW` in a step)."""
        self.par[P_DT] = dt
        if predicted is None:
            predicted = state.velocities()
        force = state.mass[:, None] * np.asarray(self.case.gravity, dtype=float)
        torque = np.zeros(state.n)
        seen = set()
        for i in range(state.n):
            for w, (point, normal, mu, end) in enumerate(self.walls):
                for geo in wall_geometry(
                    state.code[i], state.a[i], state.b[i], state.pos[i], state.angle[i], point, normal, end
                ):
                    key = (i, "wall", w, geo.feature)
                    seen.add(key)
                    self._apply(key, geo, i, -1, state, predicted, fresh, mu, force, torque)
            for j in range(i + 1, state.n):
                if np.hypot(*(state.pos[j] - state.pos[i])) > self.radius[i] + self.radius[j]:
                    continue
                geo = pair_geometry(
                    state.pos[i],
                    state.angle[i],
                    state.a[i],
                    state.b[i],
                    state.pos[j],
                    state.angle[j],
                    state.a[j],
                    state.b[j],
                )
                if geo is None or geo.depth <= 0.0:
                    continue
                key = (i, "body", j, 0)
                seen.add(key)
                self._apply(key, geo, i, j, state, predicted, fresh, self.mu, force, torque)
        for key in [k for k in self.contacts if k not in seen]:
            del self.contacts[key]
        return force, torque

    def partners(self) -> set[tuple[int, str]]:
        """The (body, "wall:K" | "body:K") pairs in contact now, a two-body contact once for each body."""
        out = set()
        for i, kind, j, _ in self.contacts:
            out.add((i, f"{kind}:{j}"))
            if kind == "body":
                out.add((j, f"body:{i}"))
        return out

    def elastic_energy(self) -> float:
        """Energy stored in the normal and tangential springs (J per metre)."""
        return sum(
            0.5 * self.k * c.depth**2 + 0.5 * self.kt * float(c.xi @ c.xi) for c in self.contacts.values()
        )


@np.errstate(over="ignore", invalid="ignore")  # overflow is what the watch reports, with a message
def run(case, *, dt: float | None = None) -> RunResult:
    """Run ``case`` in the core (reference path) and return its trajectory, impacts and summary."""
    if case.sinks:
        raise EngineRefusal(f"edem-reference on {case.name}: sinks are the kernels' (edem.sinks); run it in "
                            "edem")
    dt = dt if dt is not None else run_dt(case)
    steps = run_steps(case, dt)
    state = State.from_case(case)
    forces = ContactForces(case, state)
    watch = Watch(case, state, dt, steps)
    traj = TrajectoryRecorder(state.n, case.sample_interval)
    impacts = ImpactRecorder(state.velocities())
    energy_rows = []
    start = time.perf_counter()

    def energies(t):
        kin, pot, el = kinetic_energy(state), potential_energy(state, case.gravity), forces.elastic_energy()
        return (t, kin, pot, el, kin + pot + el)

    def check(t, energy, step):
        keys = [(i, j if kind == "body" else -1, c.depth) for (i, kind, j, _), c in forces.contacts.items()]
        i, j, depth = np.array(keys, dtype=float).reshape(-1, 3).T
        watch.check(state, t, energy, i.astype(int), j.astype(int), depth, step)

    watch.check_motion(state, 0.0)
    f, tq = forces(state, dt)
    history = np.column_stack([f, tq])
    e0 = energies(0.0)
    watch.begin(state, e0[4], e0[1], case)
    traj.record(0.0, state.table())
    energy_rows.append(e0)
    inertias = np.column_stack([state.mass, state.mass, state.inertia])  # per (vx, vy, ω)
    for step in range(1, steps + 1):
        t = step * dt
        state.vel += (0.5 * dt) * f / state.mass[:, None]
        state.omega += (0.5 * dt) * tq / state.inertia
        now = np.column_stack([f, tq])
        predicted = state.velocities() + (0.5 * dt) * (2.0 * now - history) / inertias
        history = now
        state.pos += dt * state.vel
        state.angle += dt * state.omega
        f, tq = forces(state, dt, predicted, NEW)
        state.vel += (0.5 * dt) * f / state.mass[:, None]
        state.omega += (0.5 * dt) * tq / state.inertia
        if case.impacts == "all":
            impacts.step(t, state.velocities(), forces.partners())
        if traj.due(t) or step == steps:
            row = energies(t)
            check(t, row[4], step)
            energy_rows.append(row)
            traj.record(t, state.table())
        elif step % 64 == 0:
            check(t, energies(t)[4], step)
    wall = time.perf_counter() - start
    energy = np.array(energy_rows)
    return RunResult(
        case=case.name,
        engine="edem",
        engine_version=f"edem {__version__} (reference path)",
        dt=dt,
        steps=steps,
        wall_time_s=wall,
        trajectory=traj.finish(steps * dt, state.table()),
        impacts=impacts.finish(),
        final=final_states(state.table()),
        parameters={
            "path": "reference",
            "stiffness": forces.k,
            "tangential_stiffness": forces.kt,
            "damping_ratio": forces.zeta,
            "damping_mass": case.contact.damping_mass,
            "contact_time": contact_time(case),
            "stability_limit": stability_limit(case),
            "integrator": "velocity Verlet (kick-drift-kick)",
        },
        energy={
            name: energy[:, k] for k, name in enumerate(("t", "kinetic", "potential", "elastic", "total"))
        },
    )
