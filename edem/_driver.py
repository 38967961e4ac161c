"""The core's run driver, one for both of its paths: a case's run from its start to its :class:`RunResult`.

:func:`drive` steps a :class:`Stepper` (the compiled path, :class:`edem._compiled.CompiledSystem`, or the
readable path, :class:`edem._readable.AllPairs`: the same time step, :mod:`edem._integrator`, and the same
contact state, :class:`edem._contacts.ContactState`, with their own contact search) from the forces of the
start state to the end. It comes back from the stepper only where it does something besides stepping: a
trajectory sample, an energy check (every :data:`CHECK_INTERVAL` steps) and the last step; with sinks, after a
step that took a body into one (:mod:`edem._sinks`). The checks (:class:`edem._guards.Watch`) stop a run that
blew up.
"""

from __future__ import annotations

import math
import time

import numpy as np

from . import __version__
from ._contacts import ContactState
from ._forces import P_ZETA, PERSISTENT, parameters
from ._guards import Watch, run_steps
from ._integrator import start
from ._observables import kinetic_energy, potential_energy
from ._output import RunResult, TrajectoryRecorder, final_states
from ._primitives import unit
from ._sinks import Sinks
from ._state import State

CHECK_INTERVAL = 64
"""Steps between energy checks."""
ENERGY_COLUMNS = ("t", "kinetic", "potential", "elastic", "total")
INTEGRATOR = "velocity Verlet (kick-drift-kick)"


class Stepper:
    """What a path steps: a case's bodies, walls and contact law as the arrays the compiled functions take,
    advanced in place on ``state``, the forces of the last step and the contacts carried between steps.

    A path fills :meth:`contact_forces` (the forces at the current positions into :attr:`force`,
    :attr:`torque`, the step's contacts into :attr:`contact_state`) and :meth:`advance` (``steps`` steps:
    :func:`edem._integrator.kick_drift`, its contact forces, :func:`edem._integrator.kick`, the impacts).
    """

    path = ""
    """``parameters["path"]`` of its runs."""
    label = ""
    """What ``engine_version`` names it."""
    threads = 1

    def __init__(self, case, state: State, dt: float):
        self.case, self.state, self.dt = case, state, dt
        n = state.n
        self.radius = np.array([b.shape.bounding_radius for b in case.bodies], dtype=float)
        self.wall_point = np.array([w.point for w in case.walls], dtype=float).reshape(-1, 2)
        self.wall_normal = np.array([unit(*w.normal) for w in case.walls], dtype=float).reshape(-1, 2)
        self.wall_mu = np.array([case.wall_friction(k) for k in range(len(case.walls))], dtype=float)
        self.wall_axis = np.array([w.axis for w in case.walls], dtype=float).reshape(-1, 3)
        self.sinks = np.array([s.region for s in case.sinks], dtype=float).reshape(-1, 4)
        self.par = parameters(case.contact, case.resolved.damping_ratio, dt, case.gravity)
        self.force, self.torque = np.zeros((n, 2)), np.zeros(n)
        self.body, self.pred, self.history = np.zeros((n, 6)), np.zeros((n, 3)), np.zeros((n, 3))
        self.contact_state = ContactState(n, len(self.wall_point))

    def state_arrays(self) -> tuple:
        """``state`` of the compiled functions: (pos, angle, vel, omega)."""
        s = self.state
        return s.pos, s.angle, s.vel, s.omega

    def shape_arrays(self) -> tuple:
        """``shape``: (code, a, b, mass, inertia, bounding radius)."""
        s = self.state
        return s.code, s.a, s.b, s.mass, s.inertia, self.radius

    def wall_arrays(self) -> tuple:
        """``walls``: (point, unit normal, μ, axis, sinks' regions) (:func:`edem._kernels.contact_forces`)."""
        return self.wall_point, self.wall_normal, self.wall_mu, self.wall_axis, self.sinks

    def forces(self) -> None:
        """The start: forces and torques of the current state (its velocities full-step ones, every contact
        acting from now) into :attr:`force`, :attr:`torque`, and as the first step's history."""
        self.pred[:, :2], self.pred[:, 2] = self.state.vel, self.state.omega
        self.contact_forces(PERSISTENT)
        start(self.force, self.torque, self.history)

    def contact_forces(self, fresh: int) -> None:
        raise NotImplementedError

    def advance(self, steps: int, record: bool = False) -> int:
        raise NotImplementedError

    def stopped_in_sink(self) -> bool:
        """Whether the last :meth:`advance` stopped after a step that took a body into a sink."""
        return False

    def elastic_energy(self) -> float:
        return self.contact_state.elastic_energy(self.par)

    def counters(self) -> dict:
        """What the path adds to a run's ``parameters``."""
        return {}


def _next_stop(traj: TrajectoryRecorder, step: int, steps: int, dt: float) -> int:
    """The first step after ``step`` at which the driver samples, checks or ends."""
    stop = min(steps, (step // CHECK_INTERVAL + 1) * CHECK_INTERVAL)
    due = max(step + 1, math.ceil(traj.next_t / dt) - 1)
    while due < stop and not traj.due(due * dt):
        due += 1
    return min(stop, due)


@np.errstate(over="ignore", invalid="ignore")  # overflow is what the watch reports, with a message
def drive(case, make, dt: float | None = None) -> RunResult:
    """Run ``case`` on the stepper ``make(case, state, dt)`` returns and return its :class:`RunResult`
    (``dt``: the case's, else its default, ``case.resolved.dt``)."""
    dt = dt if dt is not None else case.resolved.dt
    steps = run_steps(case, dt)
    state = State.from_case(case)
    watch = Watch(case, state, dt, steps)
    watch.check_motion(state, 0.0)
    stepper = make(case, state, dt)
    traj = TrajectoryRecorder(state.n, case.sample_interval)
    energy_rows = []
    begun = time.perf_counter()

    def energies(t):
        kin, pot, el = kinetic_energy(state), potential_energy(state, case.gravity), stepper.elastic_energy()
        return (t, kin, pot, el, kin + pot + el)

    sinks = Sinks(case, stepper) if case.sinks else None

    def check(t, energy):  # less what the sinks took out and put in
        watch.check(state, t, energy - (sinks.injected if sinks else 0.0), *stepper.contact_state.depths(),
                    step)

    stepper.forces()
    e0 = energies(0.0)
    watch.begin(state, e0[4], e0[1], case)
    traj.record(0.0, state.table())
    energy_rows.append(e0)
    step = 0
    while step < steps:
        stop = _next_stop(traj, step, steps, dt)
        step += stepper.advance(stop - step, record=case.impacts == "all")
        t = step * dt
        if sinks and (stepper.stopped_in_sink() or sinks.waiting):
            sinks.apply(t)
        if traj.due(t) or step == steps:
            row = energies(t)
            check(t, row[4])
            energy_rows.append(row)
            traj.record(t, state.table())
        elif step % CHECK_INTERVAL == 0:
            check(t, energies(t)[4])
    wall = time.perf_counter() - begun
    energy = np.array(energy_rows)
    law, resolved = case.contact, case.resolved
    return RunResult(
        case=case.name, engine="edem", engine_version=f"edem {__version__} ({stepper.label})", dt=dt,
        steps=steps, wall_time_s=wall, trajectory=traj.finish(steps * dt, state.table()),
        impacts=stepper.contact_state.impacts(dt), final=final_states(state.table()),
        parameters={"path": stepper.path, "stiffness": law.stiffness,
                    "tangential_stiffness": law.tangential_stiffness,
                    "damping_ratio": float(stepper.par[P_ZETA]), "damping_mass": law.damping_mass,
                    "wall_point": law.wall_point, "impacts_recorded": case.impacts,
                    "threads": stepper.threads, "contact_time": resolved.contact_time,
                    "stability_limit": resolved.stability_limit, "integrator": INTEGRATOR,
                    **stepper.counters()},
        energy={name: energy[:, k] for k, name in enumerate(ENERGY_COLUMNS)},
        outflow=sinks.outflow() if sinks else None,
    )
