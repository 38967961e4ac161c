"""The core's compiled time loop: the contact search and forces of a step on the neighbour lists, and the
loop of steps around the time step of :mod:`edem._integrator`.

The physics is not here: a candidate pair is settled by :func:`edem._follow._pair_step` (the followed pair,
else the seed's test of :mod:`edem._pencil` and the contact geometry of :mod:`edem._geometry`), a wall
contact by :func:`edem._geometry._wall_feature`, and its force by :func:`edem._forces._contact_force`, the
same compiled functions the readable loop (:mod:`edem._readable`) calls; the contacts are carried in the
:class:`edem._contacts.ContactState` both paths keep, and stepped by the same integrator. What this module
adds is the bookkeeping of speed: the neighbour lists, each pair's memory of the previous step (the
followed pair), and per-body slots that make the sums independent of the number of threads.

The contact list of a step is built in the readable loop's order (body i ascending; its walls, then its
partners j > i ascending), so every force is summed in the same order. Each body's contacts are found and
their forces computed independently of the others' (into its own slots), then the list is compacted and
each body's force gathered from its contacts in the list's order (:func:`contact_forces`): the same sums in
the same order whatever the number of threads, so :func:`advance_parallel` gives the numbers of
:func:`advance` bit for bit. The neighbour lists (:mod:`edem._neighbors`) are rebuilt at the start of a step
when the positions the step will reach are more than skin/2 from the last build. Arrays are read and
written in the loops of the kernels alone (the helpers take and return scalars and tuples); the kernels take
their arrays in tuples (``state``, ``shape``, ``walls``, ``lists``, ``contacts``, ``work``: see
:func:`contact_forces`, :func:`advance`). Impacts are logged in the loop
(:func:`edem._contacts.log_changes`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from ._contacts import (
    M_BUILDS,
    M_CONTACTS,
    M_ENDED,
    M_FOLLOWED,
    M_LOGGED,
    M_NEED_PAIRS,
    M_NEED_WALLS,
    M_PREVIOUS,
    M_SEEDED,
    M_SIDE,
    M_STARTED,
    M_STATUS,
    M_STEP,
    carried,
    impact_changes,
    log_changes,
    pair_key,
    seek,
    wall_key,
)
from ._follow import FOLLOWED, NOTHING, SEEDED, _pair_step
from ._forces import NEW, P_DT, P_GX, P_GY, P_MU, P_SKIN, _contact_force
from ._geometry import START, WALL_FEATURES, _wall_feature
from ._integrator import half_kick, kick, kick_drift, kick_drift_parallel, kick_parallel
from ._jit import inline, kernel, parallel_twin
from ._neighbors import build_pairs, build_reverse, build_walls
from ._primitives import count_in_regions, count_in_regions_parallel
from ._shapes import RECTANGLE

# status after advance()
DONE, FULL, GROW, SUNK = 0, 1, 2, 3
CHUNK = 32
"""Bodies per block of the contact search's parallel loop."""


@kernel
def _bodies_contacts(lo, hi, state, shape, walls, par, lists, contacts, body, pred, fresh, old_side):
    """Bodies lo ≤ i < hi: each one's contacts (its walls, then its partners j > i: the readable loop's
    order) with their forces into its slots of ``slot_key``/``slots``, and their count into ``count[i]``
    (see :func:`contact_forces`); (pairs followed, pairs settled by the seed's test). A call, not inlined:
    numba's parallel passes fail on the inlined body, so the parallel loop runs over blocks of CHUNK bodies,
    one call each. (The tuples are unpacked once per call: per body, each array's reference count would
    cost more than a body's candidates.)"""
    pos, vel, omega = state[0], state[2], state[3]
    code, a, b, radius = shape[0], shape[1], shape[2], shape[5]
    wall_point, wall_normal, wall_mu, wall_axis = walls[0], walls[1], walls[2], walls[3]
    _, pair_start, pair_j, pair_kind, pair_memo, wall_start, wall_idx, _, _, pair_slot = lists
    ckey, cspring, slot_key, slots, first, count = contacts[0], contacts[1], contacts[3], contacts[4], \
        contacts[5], contacts[6]
    n_walls = wall_point.shape[0]
    stride = WALL_FEATURES * n_walls + pos.shape[0]
    segments = False
    for w in range(n_walls):
        segments |= wall_axis[w, 2] > 0.0
    followed = seeded = 0
    for i in range(lo, hi):
        xi, yi, ci, si = pos[i, 0], pos[i, 1], body[i, 0], body[i, 1]
        rect = code[i] == RECTANGLE  # its corners (and a segment's ends), else its deepest point (and ends)
        features = (6 if rect else 3) if segments else (4 if rect else 1)
        n_wall = (wall_start[i + 1] - wall_start[i]) * features
        slot = base = WALL_FEATURES * wall_start[i] + pair_start[i]
        old, n_old = first[old_side, i], first[old_side, i + 1]  # body i's contacts in the previous list
        pair = -1
        for q in range(n_wall + pair_start[i + 1] - pair_start[i]):
            if q < n_wall:  # this body's walls first, then its partners j > i: the readable loop's order
                w, feature = wall_idx[wall_start[i] + q // features], q % features
                if not rect and feature > 0:
                    feature += START - 1
                depth, px, py, nx, ny = _wall_feature(
                    code[i], a[i], b[i], xi, yi, ci, si, wall_point[w, 0], wall_point[w, 1],
                    wall_normal[w, 0], wall_normal[w, 1], wall_axis[w, 0], wall_axis[w, 1], wall_axis[w, 2],
                    feature)
                if not depth > 0.0:  # as wall_geometry: a contact where depth > 0 (not NaN)
                    continue
                j = i  # (the wall plays body j: its state is not used)
                key, mu = wall_key(i, w, feature, stride), wall_mu[w]
            else:
                pair = pair_start[i] + q - n_wall
                pair_slot[pair] = -1
                j = pair_j[pair]
                dx, dy = pos[j, 0] - xi, pos[j, 1] - yi
                reach = radius[i] + radius[j]
                if dx * dx + dy * dy > reach * reach:
                    pair_kind[pair] = NOTHING
                    continue
                key, mu = pair_key(i, j, n_walls, stride), par[P_MU]
                old = seek(ckey, old_side, old, n_old, key)
                memo = (pair_memo[pair, 0], pair_memo[pair, 1], pair_memo[pair, 2], pair_memo[pair, 3],
                        pair_memo[pair, 4], pair_memo[pair, 5], pair_memo[pair, 6], pair_memo[pair, 7])
                found, nx, ny, px, py, depth, kind, memo, how = _pair_step(
                    xi, yi, ci, si, a[i], b[i], pos[j, 0], pos[j, 1], body[j, 0], body[j, 1], a[j], b[j],
                    old < n_old and ckey[old_side, old] == key, pair_kind[pair], memo,
                    (body[i, 4], body[i, 5], body[j, 4], body[j, 5]))
                pair_kind[pair] = kind
                followed += how == FOLLOWED
                seeded += how == SEEDED
                for m in range(8):
                    pair_memo[pair, m] = memo[m]
                if not found or depth <= 0.0:
                    continue
            # its ξ, if persistent
            old, spring_x, spring_y, age = carried(ckey, cspring, old_side, old, n_old, key, fresh)
            fx, fy, ti, tj, spring_x, spring_y = _contact_force(
                nx, ny, px, py, depth, spring_x, spring_y, mu, par, j == i, age, xi, yi,
                (vel[i, 0], vel[i, 1], omega[i]), (pred[i, 0], pred[i, 1], pred[i, 2]), body[i, 2],
                body[i, 3], pos[j, 0], pos[j, 1], (vel[j, 0], vel[j, 1], omega[j]),
                (pred[j, 0], pred[j, 1], pred[j, 2]), body[j, 2], body[j, 3])
            slot_key[slot] = key
            if j != i:
                pair_slot[pair] = slot
            slots[slot, 0], slots[slot, 1], slots[slot, 2], slots[slot, 3] = fx, fy, ti, tj
            slots[slot, 4], slots[slot, 5], slots[slot, 6] = spring_x, spring_y, depth
            slot += 1
        count[i] = slot - base
    return followed, seeded


@inline
def body_frames(angle, a, b, mass, inertia, body):
    """Each body's cos θ, sin θ, 1/m, 1/I, 1/a², 1/b² into ``body`` (n, 6)."""
    for i in prange(angle.shape[0]):
        body[i, 0], body[i, 1] = math.cos(angle[i]), math.sin(angle[i])
        body[i, 2], body[i, 3] = 1.0 / mass[i], 1.0 / inertia[i]
        body[i, 4], body[i, 5] = 1.0 / (a[i] * a[i]), 1.0 / (b[i] * b[i])


@kernel
def contact_forces(state, shape, walls, par, force, torque, lists, contacts, body, pred, fresh, meta):
    """Forces and torques at the current positions with the current (half-step) velocities and the
    predicted full-step velocities ``pred`` (n, 3) for the dashpots, gravity included; a contact not in the
    previous list has age ``fresh`` (:data:`edem._forces.NEW` in a step, PERSISTENT at a run's start). The
    new contact list goes to the other side of ``ckey``/``cspring``/``cdepth`` (body i's contacts from
    ``first[side, i]``), which ``meta`` then names. ``body`` (n, 6) receives each body's cos θ, sin θ, 1/m,
    1/I, 1/a², 1/b²; ``pair_kind``, ``pair_memo`` what each candidate pair leaves for the next step
    (:func:`_pair_step`).

    Body i's contacts (its walls, then its partners j > i) go into its own slots of ``slot_key``/``slots``
    (fx, fy, ri × f, rj × f, ξx, ξy, δ), from 6·wall_start[i] + pair_start[i] (in parallel over blocks of
    bodies where compiled so); a serial prefix sum places each body's part of the compacted list; then, per
    body (in parallel), its part of the list is written and its force gathered from its contacts in the
    list's order: those with bodies h < i, found through the neighbour lists' reverse candidates
    (``rev_start``, ``rev_pair``: the pairs (h, i), h ascending) and each pair's slot (``pair_slot``), then
    its own. Every sum is taken in the same order whatever the number of threads: the trajectories are the
    same bit for bit.

    The arrays come in tuples (see :meth:`edem._compiled.CompiledSystem.arrays`; a dozen arguments instead of
    thirty): ``state`` (pos, angle, vel, omega), ``shape`` (code, a, b, mass, inertia, radius), ``walls``
    (point, normal, μ, axis: a segment's unit direction and length, 0 for an infinite wall; sinks: their
    regions), ``lists`` (the neighbour lists: built_at, pair_start, pair_j, pair_kind, pair_memo, wall_start,
    wall_idx, rev_start, rev_pair, pair_slot), ``contacts`` (ckey, cspring, cdepth, slot_key, slots, first,
    count).
    """
    angle, a, b, mass, inertia = state[1], shape[1], shape[2], shape[3], shape[4]
    pair_start, wall_start, rev_start, rev_pair, pair_slot = lists[1], lists[5], lists[7], lists[8], lists[9]
    ckey, cspring, cdepth, slot_key, slots, first, count = contacts
    n = angle.shape[0]
    old_side = meta[M_SIDE]
    new_side = 1 - old_side
    body_frames(angle, a, b, mass, inertia, body)
    followed = seeded = 0
    for chunk in prange((n + CHUNK - 1) // CHUNK):
        lo = np.int64(chunk) * CHUNK  # a parallel loop's index is unsigned: uint64 with int64 gives float64
        settled_f, settled_s = _bodies_contacts(lo, min(n, lo + CHUNK), state, shape, walls, par, lists,
                                                contacts, body, pred, fresh, old_side)
        followed += settled_f
        seeded += settled_s
    total = 0
    for i in range(n):  # the compacted list: body i's contacts from first[new_side, i]
        first[new_side, i] = total
        total += count[i]
    first[new_side, n] = total
    for i in prange(n):  # the list; gravity, + the force of each contact (h, i) with h < i, − i's own
        base = WALL_FEATURES * wall_start[i] + pair_start[i]
        for m in range(count[i]):
            c, s = first[new_side, i] + m, base + m
            ckey[new_side, c], cdepth[new_side, c] = slot_key[s], slots[s, 6]
            cspring[new_side, c, 0], cspring[new_side, c, 1] = slots[s, 4], slots[s, 5]
        fx, fy, t = mass[i] * par[P_GX], mass[i] * par[P_GY], 0.0
        for r in range(rev_start[i], rev_start[i + 1]):
            s = pair_slot[rev_pair[r]]
            if s >= 0:
                fx, fy, t = fx + slots[s, 0], fy + slots[s, 1], t + slots[s, 3]
        for s in range(base, base + count[i]):
            fx, fy, t = fx - slots[s, 0], fy - slots[s, 1], t - slots[s, 2]
        force[i, 0], force[i, 1], torque[i] = fx, fy, t
    meta[M_SIDE], meta[M_PREVIOUS], meta[M_CONTACTS] = new_side, meta[M_CONTACTS], total
    meta[M_FOLLOWED] += followed
    meta[M_SEEDED] += seeded


contact_forces_parallel = parallel_twin(contact_forces.py_func, "contact_forces_parallel")


@kernel
def rebuild(pos, radius, walls, par, lists, capacity, meta) -> bool:
    """Rebuild the neighbour lists at ``pos`` (what the pairs left is forgotten); False (and the sizes
    needed in ``meta``) if an array or the contact ``capacity`` is too short."""
    built_at, pair_start, pair_j, pair_kind, _, wall_start, wall_idx, rev_start, rev_pair, _ = lists
    skin = par[P_SKIN]
    n_pairs = build_pairs(pos, radius, skin, pair_start, pair_j)
    n_walls = build_walls(pos, radius, skin, walls[0], walls[1], walls[3], wall_start, wall_idx)
    if n_pairs < 0 or n_walls < 0 or abs(n_pairs) + WALL_FEATURES * abs(n_walls) > capacity:
        meta[M_NEED_PAIRS], meta[M_NEED_WALLS] = abs(n_pairs), abs(n_walls)
        return False
    build_reverse(pair_start, pair_j, rev_start, rev_pair)
    built_at[:, :] = pos
    pair_kind[:] = NOTHING
    meta[M_BUILDS] += 1
    return True


@kernel
def advance(steps, record, state, shape, walls, par, force, torque, lists, contacts, work, meta) -> int:
    """Run up to ``steps`` time steps (:mod:`edem._integrator`; ``force``, ``torque`` hold the last step's,
    ``history`` (n, 3) the force and torque of the step before); return how many were done. With ``record``
    every change of impacts goes to ``log`` (:func:`edem._contacts.log_changes`); when a step's
    changes do not fit, it stops after that step (status ``FULL``, the changes left in ``events`` for the
    caller to log once it has emptied ``log``). Stops before a step (status ``GROW``) when the neighbour
    arrays must grow, and after a step that took a body's centre into a sink's region (status ``SUNK``, for
    the caller to take it out of the run or reinsert it: :mod:`edem._sinks`). A body with ``radius`` < 0 has
    left the run: it is in no contact and does not move.
    ``meta[M_STEP]`` counts the steps done over the calls. Every loop over the bodies is independent per
    body (in parallel in :func:`advance_parallel`). The tuples as in :func:`contact_forces`, and ``work``:
    (events, vel_prev, scratch, body, pred, history, log)."""
    pos, vel = state[0], state[2]
    radius, mass = shape[5], shape[3]
    wall_point, sinks = walls[0], walls[4]
    built_at = lists[0]
    ckey = contacts[0]
    events, vel_prev, scratch, body, pred, history, log = work
    n = pos.shape[0]
    dt = par[P_DT]
    half = 0.5 * dt
    limit = 0.25 * par[P_SKIN] ** 2
    for step in range(steps):
        far = bad = 0
        for i in prange(n):  # where the drift will take each body (the arithmetic of kick_drift)
            moves = 1.0 if radius[i] >= 0.0 else 0.0  # (a body that left the run through a sink stays put)
            scratch[i, 0] = pos[i, 0] + moves * dt * half_kick(vel[i, 0], force[i, 0], mass[i], half)
            scratch[i, 1] = pos[i, 1] + moves * dt * half_kick(vel[i, 1], force[i, 1], mass[i], half)
            dx, dy = scratch[i, 0] - built_at[i, 0], scratch[i, 1] - built_at[i, 1]
            far += 1 if dx * dx + dy * dy > limit else 0
            bad += 0 if math.isfinite(scratch[i, 0]) and math.isfinite(scratch[i, 1]) else 1
        # a run that blew up keeps its lists (binning NaN would index outside the grid); the caller's
        # checks stop it as the readable loop's do
        if far > 0 and bad == 0 and not rebuild(scratch, radius, walls, par, lists, ckey.shape[1], meta):
            meta[M_STATUS] = GROW
            return step
        kick_drift(state, shape, force, torque, history, pred, body, dt, vel_prev, record)
        contact_forces(state, shape, walls, par, force, torque, lists, contacts, body, pred, NEW, meta)
        kick(state, shape, force, torque, dt)
        meta[M_STEP] += 1
        if record and impact_changes(ckey, n, wall_point.shape[0], events, meta):
            if meta[M_LOGGED] + meta[M_STARTED] + meta[M_ENDED] > log.shape[0]:
                meta[M_STATUS] = FULL
                return step + 1
            log_changes(n, wall_point.shape[0], events, vel_prev, vel, state[3], meta[M_STEP], log, meta)
        if sinks.shape[0] > 0 and count_in_regions(pos, radius, sinks) > 0:
            meta[M_STATUS] = SUNK
            return step + 1
    meta[M_STATUS] = DONE
    return steps


advance_parallel = parallel_twin(advance.py_func, "advance_parallel", contact_forces=contact_forces_parallel,
                                 kick_drift=kick_drift_parallel, kick=kick_parallel,
                                 count_in_regions=count_in_regions_parallel)
"""The time loop with its body loops in parallel (numba's prange; the sums are per body: the same numbers
bit for bit as :func:`advance`)."""
