"""The core's time loop on the compiled kernels: the same run as :func:`edem.simulate.run`, fast.

:class:`System` holds the arrays the kernels of :mod:`edem.kernels` advance (state, Verlet lists, the
contact lists with their tangential springs). :func:`run_fast` drives it exactly as the reference path's
loop runs: the kernels run many steps per call and come back to Python only where the reference path
does something besides stepping: a trajectory sample, an energy check (every 64 steps), the last step, and
a step where some body's set of contact partners changed, which the impact recorder must see (with the
velocities of the step before, given to the recorder first when it missed that step).
"""

from __future__ import annotations

import math
import time

import numpy as np

from . import __version__, forces, kernels
from .guards import Watch, run_dt, run_steps
from .neighbors import VerletLists
from .observables import kinetic_energy, potential_energy
from .output import ImpactRecorder, RunResult, TrajectoryRecorder, final_states
from .restitution import damping_ratio
from .state import State
from .timestep import contact_time, stability_limit

CHECK_INTERVAL = 64
"""Steps between energy checks, as in the reference path."""
ENERGY_COLUMNS = ("t", "kinetic", "potential", "elastic", "total")


class System:
    """A case's bodies, walls and contact law as the kernels' arrays, advanced in place on ``state``."""

    def __init__(self, case, state: State, dt: float, skin: float | None = None):
        self.state = state
        n = state.n
        self.radius = np.array([b.shape.bounding_radius for b in case.bodies], dtype=float)
        self.wall_point = np.array([w.point for w in case.walls], dtype=float).reshape(-1, 2)
        self.wall_normal = np.array([np.asarray(w.normal) / math.hypot(*w.normal) for w in case.walls],
                                    dtype=float).reshape(-1, 2)
        self.wall_mu = np.array([case.wall_friction(k) for k in range(len(case.walls))], dtype=float)
        self.lists = VerletLists(self.radius, (self.wall_point, self.wall_normal), skin)
        self.par = forces.parameters(case.contact, damping_ratio(case.contact.restitution), dt, case.gravity,
                                     self.lists.skin)
        self.force, self.torque = np.zeros((n, 2)), np.zeros(n)
        self.vel_prev, self.scratch, self.body = np.zeros((n, 3)), np.zeros((n, 2)), np.zeros((n, 6))
        self.pred, self.history = np.zeros((n, 3)), np.zeros((n, 3))
        self.meta = np.zeros(kernels.META_SIZE, dtype=np.int64)
        self._allocate_contacts()

    def _allocate_contacts(self) -> None:
        """Contact and event arrays for as many contacts as the neighbour arrays can yield (kept contents)."""
        cap = len(self.lists.pair_j) + 4 * len(self.lists.wall_idx)
        old = self.ckey.shape[1] if hasattr(self, "ckey") else 0
        if cap <= old:
            return
        key, xi, depth = np.zeros((2, cap), dtype=np.int64), np.zeros((2, cap, 2)), np.zeros((2, cap))
        if old:
            key[:, :old], xi[:, :old], depth[:, :old] = self.ckey, self.cxi, self.cdepth
        self.ckey, self.cxi, self.cdepth = key, xi, depth
        self.events = np.zeros((2, cap), dtype=np.int64)

    def _arrays(self) -> tuple:
        s, li = self.state, self.lists
        return (s.pos, s.angle, s.vel, s.omega, s.code, s.a, s.b, s.mass, s.inertia, self.radius,
                self.wall_point, self.wall_normal, self.wall_mu, self.par, self.force, self.torque,
                li.ref, li.pair_start, li.pair_j, li.pair_kind, li.pair_memo, li.wall_start, li.wall_idx,
                self.ckey, self.cxi, self.cdepth)

    def forces(self) -> None:
        """Forces and torques of the current state (a run's start: the velocities are full-step ones, every
        contact acts from now) into ``force``, ``torque``, and as the history of the first step (the contact
        list and its springs advance as in a step); the neighbour lists are rebuilt first if some body moved
        too far."""
        if self.lists.update(self.state.pos):
            self._allocate_contacts()
            self.meta[kernels.M_BUILDS] += 1
        arrays = self._arrays()
        self.pred[:, :2], self.pred[:, 2] = self.state.vel, self.state.omega
        kernels.contact_forces(*arrays[:16], *arrays[17:], self.body, self.pred, forces.PERSISTENT, self.meta)
        self.history[:, :2], self.history[:, 2] = self.force, self.torque

    def advance(self, steps: int, record: bool = False) -> int:
        """Run up to ``steps`` steps; with ``record`` stop after a step whose contact partners changed
        (then :attr:`changed` is True). Return the number of steps done."""
        done = 0
        while done < steps:
            done += kernels.advance(steps - done, record, *self._arrays(), self.events, self.vel_prev,
                                    self.scratch, self.body, self.pred, self.history, self.meta)
            status = self.meta[kernels.M_STATUS]
            if status == kernels.GROW:
                self.lists.grow(int(self.meta[kernels.M_NEED_PAIRS]), int(self.meta[kernels.M_NEED_WALLS]))
                self._allocate_contacts()
            elif status == kernels.EVENT:
                break
        return done

    @property
    def changed(self) -> bool:
        """Whether the last :meth:`advance` stopped at a change of contact partners."""
        return self.meta[kernels.M_STATUS] == kernels.EVENT

    def partner_changes(self) -> tuple[list, list]:
        """The (body, "wall:K" | "body:K") pairs that started and ended touching in the last step."""
        stride = len(self.wall_point) + self.state.n
        n_walls = len(self.wall_point)

        def partners(codes):
            out = []
            for code in codes.tolist():
                i, p = divmod(code, stride)
                if p < n_walls:
                    out.append((i, f"wall:{p}"))
                else:
                    out += [(i, f"body:{p - n_walls}"), (p - n_walls, f"body:{i}")]
            return out

        return (partners(self.events[0, :self.meta[kernels.M_STARTED]]),
                partners(self.events[1, :self.meta[kernels.M_ENDED]]))

    def elastic_energy(self) -> float:
        return kernels.elastic_energy(self.ckey, self.cxi, self.cdepth, self.par, self.meta)

    def depths(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The current contacts as (body, other body or −1 for a wall, depth) arrays."""
        side, count = self.meta[kernels.M_SIDE], self.meta[kernels.M_CONTACTS]
        walls = 4 * len(self.wall_point)
        body, p = np.divmod(self.ckey[side, :count], walls + self.state.n)
        return body, np.where(p < walls, -1, p - walls), self.cdepth[side, :count]

    def contacts(self) -> tuple[int, int]:
        """(body–body contacts, body–wall contacts) of the current step."""
        side, count = self.meta[kernels.M_SIDE], self.meta[kernels.M_CONTACTS]
        p = self.ckey[side, :count] % (4 * len(self.wall_point) + self.state.n)
        walls = int(np.count_nonzero(p < 4 * len(self.wall_point)))
        return int(count) - walls, walls

    @property
    def builds(self) -> int:
        return int(self.meta[kernels.M_BUILDS])

    @property
    def settled(self) -> tuple[int, int]:
        """(followed, seeded): pairs of ellipses within reach settled so far by following last step's two
        common points, and by the seed's test."""
        return int(self.meta[kernels.M_FOLLOWED]), int(self.meta[kernels.M_SEEDED])


def _next_stop(traj: TrajectoryRecorder, step: int, steps: int, dt: float) -> int:
    """The first step after ``step`` at which the reference loop samples, checks or ends."""
    stop = min(steps, (step // CHECK_INTERVAL + 1) * CHECK_INTERVAL)
    due = max(step + 1, math.ceil(traj.next_t / dt) - 1)
    while due < stop and not traj.due(due * dt):
        due += 1
    return min(stop, due)


@np.errstate(over="ignore", invalid="ignore")  # overflow is what the watch reports, with a message
def run_fast(case, dt: float | None = None) -> RunResult:
    """Run ``case`` in the core on the compiled kernels; the same outputs as :func:`edem.simulate.run`."""
    dt = dt if dt is not None else run_dt(case)
    steps = run_steps(case, dt)
    state = State.from_case(case)
    watch = Watch(case, state, dt, steps)
    watch.check_motion(state, 0.0)
    system = System(case, state, dt)
    traj = TrajectoryRecorder(state.n, case.sample_interval)
    impacts = ImpactRecorder(state.velocities())
    partners: set = set()
    reported = 0
    energy_rows = []
    start = time.perf_counter()

    def energies(t):
        kin, pot, el = kinetic_energy(state), potential_energy(state, case.gravity), system.elastic_energy()
        return (t, kin, pot, el, kin + pot + el)

    def check(t, energy):
        watch.check(state, t, energy, *system.depths(), step)

    system.forces()
    e0 = energies(0.0)
    watch.begin(state, e0[4], e0[1], case)
    traj.record(0.0, state.table())
    energy_rows.append(e0)
    step = 0
    while step < steps:
        stop = _next_stop(traj, step, steps, dt)
        step += system.advance(stop - step, record=True)
        t = step * dt
        if system.changed:
            if reported != step - 1:
                impacts.step((step - 1) * dt, system.vel_prev, partners)
            started, ended = system.partner_changes()
            partners.difference_update(ended)
            partners.update(started)
            impacts.step(t, state.velocities(), partners)
            reported = step
        if step != stop:
            continue
        if traj.due(t) or step == steps:
            row = energies(t)
            check(t, row[4])
            energy_rows.append(row)
            traj.record(t, state.table())
        elif step % CHECK_INTERVAL == 0:
            check(t, energies(t)[4])
    wall = time.perf_counter() - start
    energy = np.array(energy_rows)
    return RunResult(
        case=case.name, engine="edem", engine_version=f"edem {__version__} (kernels)", dt=dt,
        steps=steps, wall_time_s=wall, trajectory=traj.finish(steps * dt, state.table()),
        impacts=impacts.finish(), final=final_states(state.table()),
        parameters={"path": "kernels", "stiffness": case.contact.stiffness,
                    "tangential_stiffness": case.contact.tangential_stiffness,
                    "damping_ratio": float(system.par[forces.P_ZETA]),
                    "damping_mass": case.contact.damping_mass,
                    "contact_time": contact_time(case), "stability_limit": stability_limit(case),
                    "integrator": "velocity Verlet (kick-drift-kick)", "skin": system.lists.skin,
                    "neighbour_builds": system.builds, "pairs_followed": system.settled[0],
                    "seed_tests": system.settled[1]},
        energy={name: energy[:, k] for k, name in enumerate(ENERGY_COLUMNS)},
    )
