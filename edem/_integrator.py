"""Velocity Verlet (kick–drift–kick): the core's one time step, for every path that steps bodies.

A step of dt from the positions x_n, the velocities v_n, the forces F_n and the forces of the step before,
F_{n−1} (``history``):

1. :func:`kick_drift`: v_{n+½} = v_n + (dt/2) F_n/m (ω likewise with T/I); each body's predicted full-step
   velocity v̂_{n+1} = v_{n+½} + (dt/2)(2F_n − F_{n−1})/m for the dashpots (:mod:`edem._forces`: second
   order where the half-step velocity is first); the history becomes F_n; x_{n+1} = x_n + dt v_{n+½}, θ
   likewise;
2. the forces F_{n+1} at x_{n+1}: the springs with the half-step velocities, the dashpots with the predicted
   ones. They are the caller's: the compiled contact search (:func:`edem._kernels.contact_forces`), the
   readable loop over every pair (:mod:`edem._readable`), one body on a wall
   (:func:`one_contact_restitution`);
3. :func:`kick`: v_{n+1} = v_{n+½} + (dt/2) F_{n+1}/m.

A run starts with the forces of its start state, every contact acting from t = 0 (the velocities are
full-step ones), as their own history (:func:`start`). A body whose bounding radius is negative has left the
run (through a sink, :mod:`edem._sinks`): it does not move. The state comes as the kernels' tuples
(``state`` = (pos, angle, vel, omega), ``shape`` = (code, a, b, mass, inertia, radius), see
:func:`edem._kernels.contact_forces`) and ``body`` (n, 6) holds each body's 1/m and 1/I in columns 2 and 3.
The functions loop over the bodies with ``prange``: inlined into the compiled time loop, compiled as
parallel functions of their own for its parallel twin (:data:`kick_drift_parallel`, :data:`kick_parallel`:
numba's parallel passes lost the bit-for-bit results of a ``prange`` loop inlined into a parallel function),
and called as they are from Python.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ._forces import CONTACT, NEW, P_CONTACT_MASS, P_DT, P_K, P_KT, P_ZETA, PERSISTENT, _contact_force
from ._jit import inline, kernel, parallel_twin

MAX_STEPS = 1_000_000
"""Most steps :func:`one_contact_restitution` runs a contact for."""


@inline
def half_kick(v, f, m, half):
    """v + (dt/2)·f/m: a velocity (or spin, with a torque and an inertia) after half a step's kick."""
    return v + half * f / m


@inline
def start(force, torque, history):
    """The first step's history: the start state's forces (v̂ = v for the dashpots at the start)."""
    for i in prange(force.shape[0]):
        history[i, 0], history[i, 1], history[i, 2] = force[i, 0], force[i, 1], torque[i]


@inline
def kick_drift(state, shape, force, torque, history, pred, body, dt, before, keep):
    """Step 1: the half-step velocities, the dashpots' predicted full-step velocities ``pred`` (n, 3), the
    history, the drift (see the module's docstring); with ``keep``, each body's (vx, vy, ω) before the step
    into ``before`` (n, 3) (the impacts' velocities before the step they start in)."""
    # one array a statement: unpacked from a tuple (``pos, angle, vel, omega = state``), numba 0.60's
    # parallel twin lost the writes to ``angle`` in the prange loop (2 threads stepped other trajectories)
    pos = state[0]
    angle = state[1]
    vel = state[2]
    omega = state[3]
    radius, mass, inertia = shape[5], shape[3], shape[4]
    half = 0.5 * dt
    for i in prange(pos.shape[0]):
        if keep:
            before[i, 0], before[i, 1], before[i, 2] = vel[i, 0], vel[i, 1], omega[i]
        if radius[i] < 0.0:
            continue
        vel[i, 0] = half_kick(vel[i, 0], force[i, 0], mass[i], half)
        vel[i, 1] = half_kick(vel[i, 1], force[i, 1], mass[i], half)
        omega[i] = half_kick(omega[i], torque[i], inertia[i], half)
        # v_{n+½} + (dt/2)(2a_n − a_{n−1}), with the 1/m and 1/I of ``body`` (multiplications: a division
        # costs several times more)
        pred[i, 0] = vel[i, 0] + half * (2.0 * force[i, 0] - history[i, 0]) * body[i, 2]
        pred[i, 1] = vel[i, 1] + half * (2.0 * force[i, 1] - history[i, 1]) * body[i, 2]
        pred[i, 2] = omega[i] + half * (2.0 * torque[i] - history[i, 2]) * body[i, 3]
        history[i, 0], history[i, 1], history[i, 2] = force[i, 0], force[i, 1], torque[i]
        pos[i, 0] += dt * vel[i, 0]
        pos[i, 1] += dt * vel[i, 1]
        angle[i] += dt * omega[i]


@inline
def kick(state, shape, force, torque, dt):
    """Step 3: the full-step velocities from the new forces."""
    vel = state[2]  # one array a statement, as in kick_drift
    omega = state[3]
    radius, mass, inertia = shape[5], shape[3], shape[4]
    half = 0.5 * dt
    for i in prange(vel.shape[0]):
        if radius[i] < 0.0:
            continue
        vel[i, 0] = half_kick(vel[i, 0], force[i, 0], mass[i], half)
        vel[i, 1] = half_kick(vel[i, 1], force[i, 1], mass[i], half)
        omega[i] = half_kick(omega[i], torque[i], inertia[i], half)


kick_drift_parallel = parallel_twin(kick_drift.py_func, "kick_drift_parallel")
kick_parallel = parallel_twin(kick.py_func, "kick_parallel")


@kernel
def one_contact_restitution(zeta, omega_dt, phase):
    """Restitution of one force-clipped spring–dashpot of damping ratio ζ at a step of ω·dt, in units of
    m = k = 1 and unit approach speed, the contact starting ``phase`` (0 ≤ phase < 1) of a step before the
    first step's end: a point body on a wall, moved by the core's step and pushed by the core's force law
    (:func:`edem._forces._contact_force`, no friction), run to the first step with no overlap (at most
    :data:`MAX_STEPS`)."""
    pos, angle = np.array([[-phase * omega_dt, 0.0]]), np.zeros(1)  # x is the depth in the wall
    vel, omega, ones = np.array([[1.0, 0.0]]), np.zeros(1), np.ones(1)
    state, shape = (pos, angle, vel, omega), (np.zeros(1, dtype=np.int64), ones, ones, ones, ones, ones)
    force, torque, history, pred, body = np.zeros((1, 2)), np.zeros(1), np.zeros((1, 3)), np.zeros((1, 3)), \
        np.ones((1, 6))
    par = np.zeros(10)
    par[P_K], par[P_KT], par[P_ZETA], par[P_DT], par[P_CONTACT_MASS] = 1.0, 1.0, zeta, omega_dt, CONTACT
    touched = False
    for _ in range(MAX_STEPS):
        kick_drift(state, shape, force, torque, history, pred, body, omega_dt, history, False)
        depth = pos[0, 0]
        force[0, 0] = 0.0
        if depth > 0.0:  # the normal (1, 0) from the body into the wall, the contact at the body's point
            fx = _contact_force(1.0, 0.0, depth, 0.0, depth, 0.0, 0.0, 0.0, par, True,
                                PERSISTENT if touched else NEW, depth, 0.0, (vel[0, 0], vel[0, 1], omega[0]),
                                (pred[0, 0], pred[0, 1], pred[0, 2]), 1.0, 1.0, 0.0, 0.0, (0.0, 0.0, 0.0),
                                (0.0, 0.0, 0.0), 0.0, 0.0)[0]
            force[0, 0] = -fx
        kick(state, shape, force, torque, omega_dt)
        touched = touched or depth > 0.0
        if touched and depth <= 0.0:
            break
    return -vel[0, 0]
