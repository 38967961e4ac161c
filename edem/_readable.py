"""The core's readable path (engine ``edem-readable``): the compiled path's time step, contact state and
physics, with the contact search written as a plain loop over every pair of bodies.

One step (:meth:`AllPairs.step`), in the order a reader can follow a contact from its detection to its
force and to the integrator:

1. :func:`edem._integrator.kick_drift`: the half-step velocities, the dashpots' predicted full-step
   velocities, the drift;
2. :meth:`AllPairs.contact_forces`: for each body i, its contacts with each wall
   (:func:`edem._geometry.wall_contact`) and with each body j > i whose bounding circle meets its own (the
   seed's test and the contact geometry, :func:`edem._geometry.pair_contact`, every step); each contact's
   tangential spring ξ carried from the step before (:func:`edem._contacts.carried`), its force
   (:func:`edem._forces.contact_force`) added to both bodies, and its key, ξ and depth into the step's
   contact list (:meth:`edem._contacts.ContactState.commit`);
3. :func:`edem._integrator.kick`: the full-step velocities;
4. the impacts that started and ended (:meth:`edem._contacts.ContactState.record`).

The compiled path (:mod:`edem._kernels`, :class:`edem._compiled.CompiledSystem`) runs the same functions; what
it adds is speed: neighbour lists instead of every pair, pairs followed from the step before instead of the
seed's test, and per-body slots that keep its sums in this loop's order on any number of threads. Both paths
go through one driver (:func:`edem._driver.drive`).
"""

from __future__ import annotations

import numpy as np

from ._contacts import M_SIDE, M_STEP, carried, pair_key, wall_key
from ._driver import Stepper, drive
from ._errors import EngineRefusal
from ._forces import NEW, P_GX, P_GY, P_MU, contact_force
from ._geometry import pair_contact, wall_contact, wall_features
from ._integrator import kick, kick_drift
from ._kernels import body_frames
from ._output import RunResult


class AllPairs(Stepper):
    """The core's step over every pair of bodies, one contact at a time (the readable path)."""

    path, label = "readable", "readable path"

    def contact_forces(self, fresh: int) -> None:
        """Forces and torques at the current positions (gravity included) into :attr:`force`,
        :attr:`torque`: the springs with the current (half-step) velocities, the dashpots with the
        predicted ones (:attr:`pred`); a contact not in the previous list has age ``fresh``
        (:data:`edem._forces.NEW` in a step)."""
        s, contacts, body, par = self.state, self.contact_state, self.body, self.par
        body_frames(s.angle, s.a, s.b, s.mass, s.inertia, body)  # cos θ, sin θ, 1/m, 1/I, 1/a², 1/b²
        force = s.mass[:, None] * np.array([par[P_GX], par[P_GY]])
        torque = np.zeros(s.n)
        keys, springs, depths, first = [], [], [], []
        side = int(contacts.meta[M_SIDE])  # the previous step's list

        def act(i, j, key, geometry, mu, old, end):
            """One contact of body i with body j (j = −1: a wall): its ξ, its force on both, into the list."""
            nx, ny, px, py, depth = geometry
            old, spring_x, spring_y, age = carried(contacts.key, contacts.spring, side, old, end, key, fresh)
            wall = j < 0
            k = i if wall else j  # (a wall plays body j: its state is not used)
            fx, fy, ti, tj, spring_x, spring_y = contact_force(
                nx, ny, px, py, depth, spring_x, spring_y, mu, par, wall, age, s.pos[i, 0], s.pos[i, 1],
                (s.vel[i, 0], s.vel[i, 1], s.omega[i]), tuple(self.pred[i]), body[i, 2], body[i, 3],
                s.pos[k, 0], s.pos[k, 1], (s.vel[k, 0], s.vel[k, 1], s.omega[k]), tuple(self.pred[k]),
                body[k, 2], body[k, 3])
            keys.append(key)
            springs.append((spring_x, spring_y))
            depths.append(depth)
            force[i] -= (fx, fy)
            torque[i] -= ti
            if not wall:
                force[j] += (fx, fy)
                torque[j] += tj
            return old

        stride, n_walls = contacts.stride, len(self.wall_point)
        for i in range(s.n):
            first.append(len(keys))
            old, end = int(contacts.first[side, i]), int(contacts.first[side, i + 1])
            x, y, c, sn = s.pos[i, 0], s.pos[i, 1], body[i, 0], body[i, 1]
            for w in range(n_walls):  # its walls first, then its partners j > i: keys ascend
                (wx, wy), (nx, ny) = self.wall_point[w], self.wall_normal[w]
                ux, uy, length = self.wall_axis[w]
                for feature in wall_features(s.code[i], length > 0.0):
                    geometry = wall_contact(s.code[i], s.a[i], s.b[i], x, y, c, sn, wx, wy, nx, ny, ux, uy,
                                            length, feature)
                    if geometry[0] > 0.0:  # (depth, point, normal) → (normal, point, depth)
                        depth, px, py, mx, my = geometry
                        old = act(i, -1, wall_key(i, w, feature, stride), (mx, my, px, py, depth),
                                  self.wall_mu[w], old, end)
            for j in range(i + 1, s.n):
                dx, dy = s.pos[j, 0] - x, s.pos[j, 1] - y
                reach = self.radius[i] + self.radius[j]
                if dx * dx + dy * dy > reach * reach:  # bounding circles apart
                    continue
                found, nx, ny, px, py, depth = pair_contact(x, y, c, sn, s.a[i], s.b[i], s.pos[j, 0],
                                                            s.pos[j, 1], body[j, 0], body[j, 1], s.a[j],
                                                            s.b[j], True)
                if found and depth > 0.0:
                    old = act(i, j, pair_key(i, j, n_walls, stride), (nx, ny, px, py, depth), par[P_MU],
                              old, end)
        first.append(len(keys))
        contacts.commit(keys, springs, depths, first)
        self.force[:], self.torque[:] = force, torque

    def step(self, record: bool) -> None:
        """One time step (see the module's docstring)."""
        s, contacts = self.state, self.contact_state
        kick_drift(self.state_arrays(), self.shape_arrays(), self.force, self.torque, self.history, self.pred,
                   self.body, self.dt, contacts.vel_prev, record)
        self.contact_forces(NEW)
        kick(self.state_arrays(), self.shape_arrays(), self.force, self.torque, self.dt)
        contacts.meta[M_STEP] += 1
        if record:
            contacts.record(s.vel, s.omega)

    def advance(self, steps: int, record: bool = False) -> int:
        for _ in range(steps):
            self.step(record)
        return steps


def run_readable(case, *, dt: float | None = None) -> RunResult:
    """Run ``case`` in the core's readable path and return its trajectory, impacts and summary."""
    if case.sinks:
        raise EngineRefusal(f"edem-readable on {case.name}: sinks are the kernels' (edem._sinks); run it in "
                            "edem")
    return drive(case, AllPairs, dt)
