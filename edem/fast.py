"""The core's time loop on the compiled kernels: the same run as :func:`edem.simulate.run`, fast.

:class:`System` holds the arrays the kernels of :mod:`edem.kernels` advance (state, Verlet lists, the
contact lists with their tangential springs). :func:`run_fast` drives it exactly as the reference path's
loop runs: the kernels run many steps per call and come back to Python only where the reference path
does something besides stepping: a trajectory sample, an energy check (every 64 steps) and the last step.
Contact episodes are logged inside the kernels (a row per episode start or end, with the velocities the
impact recorder would take), the log drained to Python whenever it fills up, and paired into
:class:`edem.output.Episodes` at the end (:meth:`System.episodes`).

Threads: :func:`edem.threads.thread_count` (``EDEM_THREADS``, else every core, at most numba's); a system
of at least PARALLEL_BODIES bodies then steps with :func:`edem.kernels.advance_parallel`, fewer with the
one-thread loop (a parallel loop's start costs more than a few bodies' work). Both give the same numbers
bit for bit.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from . import __version__, forces, kernels
from .geometry import WALL_FEATURES
from .guards import Watch, run_dt, run_steps
from .neighbors import VerletLists
from .observables import kinetic_energy, potential_energy
from .output import Episodes, RunResult, TrajectoryRecorder, final_states
from .restitution import damping_ratio
from .sinks import Sinks
from .state import State
from .threads import thread_count
from .timestep import contact_time, stability_limit

CHECK_INTERVAL = 64
"""Steps between energy checks, as in the reference path."""
PARALLEL_BODIES = 256
"""Fewest bodies the parallel loop runs for."""
LOG_ROWS = 1 << 16
"""Rows of the kernels' episode log between two drains (more when one step changes more episodes)."""
ENERGY_COLUMNS = ("t", "kinetic", "potential", "elastic", "total")


class System:
    """A case's bodies, walls and contact law as the kernels' arrays, advanced in place on ``state``."""

    def __init__(self, case, state: State, dt: float, skin: float | None = None, threads: int = 1):
        self.state = state
        n = state.n
        self.threads = threads if n >= PARALLEL_BODIES else 1
        self._advance = kernels.advance_parallel if self.threads > 1 else kernels.advance
        self.radius = np.array([b.shape.bounding_radius for b in case.bodies], dtype=float)
        self.wall_point = np.array([w.point for w in case.walls], dtype=float).reshape(-1, 2)
        self.wall_normal = np.array([np.asarray(w.normal) / math.hypot(*w.normal) for w in case.walls],
                                    dtype=float).reshape(-1, 2)
        self.wall_mu = np.array([case.wall_friction(k) for k in range(len(case.walls))], dtype=float)
        self.wall_axis = np.array([w.axis for w in case.walls], dtype=float).reshape(-1, 3)
        self.sinks = np.array([s.region for s in case.sinks], dtype=float).reshape(-1, 4)
        self.lists = VerletLists(self.radius, (self.wall_point, self.wall_normal, self.wall_axis), skin)
        self.par = forces.parameters(case.contact, damping_ratio(case.contact.restitution), dt, case.gravity,
                                     self.lists.skin)
        self.force, self.torque = np.zeros((n, 2)), np.zeros(n)
        self.vel_prev, self.scratch, self.body = np.zeros((n, 3)), np.zeros((n, 2)), np.zeros((n, 6))
        self.pred, self.history = np.zeros((n, 3)), np.zeros((n, 3))
        self.meta = np.zeros(kernels.META_SIZE, dtype=np.int64)
        self.first, self.count = np.zeros((2, n + 1), dtype=np.int64), np.zeros(n, dtype=np.int64)
        self.logged: list[np.ndarray] = []
        self._allocate_contacts()

    def _allocate_contacts(self) -> None:
        """Contact and event arrays for as many contacts as the neighbour arrays can yield (kept contents)."""
        cap = len(self.lists.pair_j) + WALL_FEATURES * len(self.lists.wall_idx)
        old = self.ckey.shape[1] if hasattr(self, "ckey") else 0
        if cap <= old:
            return
        key, xi, depth = np.zeros((2, cap), dtype=np.int64), np.zeros((2, cap, 2)), np.zeros((2, cap))
        if old:
            key[:, :old], xi[:, :old], depth[:, :old] = self.ckey, self.cxi, self.cdepth
        self.ckey, self.cxi, self.cdepth = key, xi, depth
        self.slot_key, self.slots = np.zeros(cap, dtype=np.int64), np.zeros((cap, 7))
        self.events = np.zeros((2, cap), dtype=np.int64)
        if not hasattr(self, "log"):
            self.log = np.zeros((LOG_ROWS, kernels.LOG_WIDTH))

    def _arrays(self) -> tuple:
        """The kernels' (state, shape, walls, par, force, torque, lists, contacts) (:mod:`edem.kernels`)."""
        s, li = self.state, self.lists
        return ((s.pos, s.angle, s.vel, s.omega), (s.code, s.a, s.b, s.mass, s.inertia, self.radius),
                (self.wall_point, self.wall_normal, self.wall_mu, self.wall_axis, self.sinks), self.par,
                self.force, self.torque,
                (li.ref, li.pair_start, li.pair_j, li.pair_kind, li.pair_memo, li.wall_start, li.wall_idx,
                 li.rev_start, li.rev_pair, li.pair_slot),
                (self.ckey, self.cxi, self.cdepth, self.slot_key, self.slots, self.first, self.count))

    def forces(self) -> None:
        """Forces and torques of the current state (a run's start: the velocities are full-step ones, every
        contact acts from now) into ``force``, ``torque``, and as the history of the first step (the contact
        list and its springs advance as in a step); the neighbour lists are rebuilt first if some body moved
        too far."""
        if self.lists.update(self.state.pos):
            self._allocate_contacts()
            self.meta[kernels.M_BUILDS] += 1
        self.pred[:, :2], self.pred[:, 2] = self.state.vel, self.state.omega
        kernels.contact_forces(*self._arrays(), self.body, self.pred, forces.PERSISTENT, self.meta)
        self.history[:, :2], self.history[:, 2] = self.force, self.torque

    def advance(self, steps: int, record: bool = False) -> int:
        """Run ``steps`` steps; with ``record`` log every change of contact episodes (:meth:`episodes`).
        Return the number of steps done."""
        done = 0
        while done < steps:
            if self.threads > 1:
                numba.set_num_threads(self.threads)
            work = (self.events, self.vel_prev, self.scratch, self.body, self.pred, self.history, self.log)
            done += self._advance(steps - done, record, *self._arrays(), work, self.meta)
            status = self.meta[kernels.M_STATUS]
            if status == kernels.GROW:
                self.lists.grow(int(self.meta[kernels.M_NEED_PAIRS]), int(self.meta[kernels.M_NEED_WALLS]))
                self._allocate_contacts()
            elif status == kernels.FULL:  # empty the log (grown if short), then log the step that did not fit
                self._drain()
                need = int(self.meta[kernels.M_STARTED] + self.meta[kernels.M_ENDED])
                if need > len(self.log):
                    self.log = np.zeros((need, kernels.LOG_WIDTH))
                kernels.log_changes(self.state.n, len(self.wall_point), self.events, self.vel_prev,
                                    self.state.vel, self.state.omega, self.meta[kernels.M_STEP], self.log,
                                    self.meta)
            elif status == kernels.SUNK:  # a body's centre in a sink: the caller's (edem.sinks)
                break
        return done

    def _drain(self) -> None:
        count = self.meta[kernels.M_LOGGED]
        if count:
            self.logged.append(self.log[:count].copy())
            self.meta[kernels.M_LOGGED] = 0

    def episodes(self, dt: float) -> Episodes:
        """The logged contact episodes as :class:`edem.output.Episodes`: a wall episode as (body, "wall:K"),
        a two-body one as (i, "body:j") and (j, "body:i"), each starting at the step (t = step·dt) whose
        start the log holds with the body's velocities before it, ending at its end's step with those after
        it, as the reference loop's :class:`edem.output.ImpactRecorder` records them (in arrays: no Python
        object per episode until one is read)."""
        self._drain()
        log = np.concatenate(self.logged) if self.logged else np.zeros((0, kernels.LOG_WIDTH))
        self.logged = [log]
        n_walls = len(self.wall_point)
        i, p = np.divmod(log[:, kernels.L_EPISODE].astype(np.int64), n_walls + self.state.n)
        pair = p >= n_walls
        body = np.concatenate([i, p[pair] - n_walls])  # each row for body i, a pair's also for body j
        other = np.concatenate([p, n_walls + i[pair]])  # codes: wall K is K, body K is n_walls + K
        step = np.concatenate([log[:, kernels.L_STEP], log[pair, kernels.L_STEP]]).astype(np.int64)
        kind = np.concatenate([log[:, kernels.L_KIND], log[pair, kernels.L_KIND]])
        v = np.concatenate([log[:, kernels.L_VI:kernels.L_VI + 3], log[pair, kernels.L_VJ:kernels.L_VJ + 3]])
        order = np.lexsort((kind, step, other, body))  # each (body, other): start, end, start, ... in time
        body, other, step, kind, v = body[order], other[order], step[order], kind[order], v[order]
        starts = np.flatnonzero(kind == kernels.STARTED)
        after = np.minimum(starts + 1, len(kind) - 1)
        closed = (starts + 1 < len(kind)) & (kind[after] == kernels.ENDED) & (body[after] == body[starts]) & \
            (other[after] == other[starts])
        t_end = np.where(closed, step[after] * dt, np.nan)
        post = np.where(closed[:, None], v[after], np.nan)
        names = [f"wall:{k}" for k in range(n_walls)] + [f"body:{k}" for k in range(self.state.n)]
        return Episodes(body[starts], other[starts], names, step[starts] * dt, t_end, v[starts], post)

    def elastic_energy(self) -> float:
        return kernels.elastic_energy(self.ckey, self.cxi, self.cdepth, self.par, self.meta)

    def depths(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The current contacts as (body, other body or −1 for a wall, depth) arrays."""
        side, count = self.meta[kernels.M_SIDE], self.meta[kernels.M_CONTACTS]
        walls = WALL_FEATURES * len(self.wall_point)
        body, p = np.divmod(self.ckey[side, :count], walls + self.state.n)
        return body, np.where(p < walls, -1, p - walls), self.cdepth[side, :count]

    def contacts(self) -> tuple[int, int]:
        """(body–body contacts, body–wall contacts) of the current step."""
        side, count = self.meta[kernels.M_SIDE], self.meta[kernels.M_CONTACTS]
        p = self.ckey[side, :count] % (WALL_FEATURES * len(self.wall_point) + self.state.n)
        walls = int(np.count_nonzero(p < WALL_FEATURES * len(self.wall_point)))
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
def run_fast(case, dt: float | None = None, threads: int | None = None) -> RunResult:
    """Run ``case`` in the core on the compiled kernels; the same outputs as :func:`edem.simulate.run`
    (``threads``: see :func:`thread_count`)."""
    dt = dt if dt is not None else run_dt(case)
    steps = run_steps(case, dt)
    state = State.from_case(case)
    watch = Watch(case, state, dt, steps)
    watch.check_motion(state, 0.0)
    system = System(case, state, dt, threads=thread_count(threads))
    traj = TrajectoryRecorder(state.n, case.sample_interval)
    energy_rows = []
    start = time.perf_counter()

    def energies(t):
        kin, pot, el = kinetic_energy(state), potential_energy(state, case.gravity), system.elastic_energy()
        return (t, kin, pot, el, kin + pot + el)

    sinks = Sinks(case, system) if case.sinks else None

    def check(t, energy):  # less what the sinks took out and put in
        watch.check(state, t, energy - (sinks.injected if sinks else 0.0), *system.depths(), step)

    system.forces()
    e0 = energies(0.0)
    watch.begin(state, e0[4], e0[1], case)
    traj.record(0.0, state.table())
    energy_rows.append(e0)
    step = 0
    while step < steps:
        stop = _next_stop(traj, step, steps, dt)
        step += system.advance(stop - step, record=case.impacts == "all")
        t = step * dt
        if sinks and (system.meta[kernels.M_STATUS] == kernels.SUNK or sinks.waiting):
            sinks.apply(t)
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
        impacts=system.episodes(dt), final=final_states(state.table()),
        parameters={"path": "kernels", "stiffness": case.contact.stiffness,
                    "tangential_stiffness": case.contact.tangential_stiffness,
                    "damping_ratio": float(system.par[forces.P_ZETA]),
                    "damping_mass": case.contact.damping_mass, "wall_point": case.contact.wall_point,
                    "impacts_recorded": case.impacts, "threads": system.threads,
                    "contact_time": contact_time(case), "stability_limit": stability_limit(case),
                    "integrator": "velocity Verlet (kick-drift-kick)", "skin": system.lists.skin,
                    "neighbour_builds": system.builds, "pairs_followed": system.settled[0],
                    "seed_tests": system.settled[1]},
        energy={name: energy[:, k] for k, name in enumerate(ENERGY_COLUMNS)},
        outflow=sinks.outflow() if sinks else None,
    )
