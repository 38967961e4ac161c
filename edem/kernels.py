"""The core's compiled time loop: the contact list, the forces of a step and velocity-Verlet integration.

The physics is not here: a candidate pair is settled by :func:`edem.follow._pair_step` (the followed pair,
else the seed's test of :mod:`edem.pencil` and the contact geometry of :mod:`edem.geometry`), a wall
contact by :func:`edem.geometry._wall_contact`, and its force by :func:`edem.forces._contact_force`, the
same compiled functions the reference loop (:mod:`edem.simulate`) calls. What differs from the reference
loop is bookkeeping: the neighbour lists, each pair's memory of the previous step (the followed pair), and
the contact lists below.

The contact list of a step is built in the reference loop's order (body i ascending; its walls, then its
partners j > i ascending), so every force is summed in the same order. A contact's key is ``i·(6 n_walls + n)
+ p`` with ``p = 6 w + feature`` for wall w (the feature: :data:`edem.geometry.WALL_FEATURES`) and ``p = 6
n_walls + j`` for body j: keys ascend along the list, and the tangential spring ξ of a persistent contact is
found in body i's part of the previous step's list (``first``) by a merge (a contact not found there is new:
its dashpot's first-step weight, :mod:`edem.forces`). Each body's contacts are found and their forces computed
independently of the others' (into its own slots), then the list is compacted and each body's force gathered
from its contacts in the list's order (:func:`contact_forces`): the same sums in the same order whatever the
number of threads, so :func:`advance_parallel` gives the numbers of :func:`advance` bit for bit. A step is
kick–drift–kick velocity Verlet, with each body's predicted full-step velocity for the dashpots; the neighbour
lists (:mod:`edem.neighbors`) are rebuilt at the start of a step when the positions the step will reach are
more than skin/2 from the last build. Arrays are read and written in the loops of the kernels alone (the
helpers take and return scalars and tuples); the kernels take their arrays in tuples (``state``, ``shape``,
``walls``, ``lists``, ``contacts``, ``work``: see :func:`contact_forces`, :func:`advance`). Contact episodes
are logged in the loop (:func:`log_changes`) for :meth:`edem.fast.System.episodes`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from .follow import FOLLOWED, NOTHING, SEEDED, _pair_step
from .forces import NEW, P_DT, P_GX, P_GY, P_K, P_KT, P_MU, P_SKIN, PERSISTENT, _contact_force
from .geometry import START, WALL_FEATURES, _wall_feature
from .jit import inline, kernel, parallel_twin
from .neighbors import build_pairs, build_reverse, build_walls
from .shapes import RECTANGLE

# counters and flags (meta[...])
M_SIDE, M_CONTACTS, M_PREVIOUS, M_REPORTED, M_STARTED, M_ENDED, M_STATUS, M_BUILDS, M_NEED_PAIRS, \
    M_NEED_WALLS, M_FOLLOWED, M_SEEDED, M_LOGGED, M_STEP = range(14)
META_SIZE = 14
# status after advance()
DONE, FULL, GROW, SUNK = 0, 1, 2, 3
# a row of the episode log: the step, the episode (i·(n_walls + n) + (w | n_walls + j)), STARTED or ENDED,
# then body i's and body j's (vx, vy, ω): before the step for a start, after it for an end
L_STEP, L_EPISODE, L_KIND, L_VI, L_VJ = 0, 1, 2, 3, 6
LOG_WIDTH = 9
STARTED, ENDED = 0, 1
CHUNK = 32
"""Bodies per block of the contact search's parallel loop."""


@kernel
def _bodies_contacts(lo, hi, state, shape, walls, par, lists, contacts, body, pred, fresh, old_side):
    """Bodies lo ≤ i < hi: each one's contacts (its walls, then its partners j > i: the reference path's
    order) with their forces into its slots of ``slot_key``/``slots``, and their count into ``count[i]``
    (see :func:`contact_forces`); (pairs followed, pairs settled by the seed's test). A call, not inlined:
    numba's parallel passes fail on the inlined body, so the parallel loop runs over blocks of CHUNK bodies,
    one call each. (The tuples are unpacked once per call: per body, each array's reference count would
    cost more than a body's candidates.)"""
    pos, vel, omega = state[0], state[2], state[3]
    code, a, b, radius = shape[0], shape[1], shape[2], shape[5]
    wall_point, wall_normal, wall_mu, wall_axis = walls[0], walls[1], walls[2], walls[3]
    _, pair_start, pair_j, pair_kind, pair_memo, wall_start, wall_idx, _, _, pair_slot = lists
    ckey, cxi, slot_key, slots, first, count = contacts[0], contacts[1], contacts[3], contacts[4], \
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
            if q < n_wall:  # this body's walls first, then its partners j > i: the reference path's order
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
                key, mu = i * stride + WALL_FEATURES * w + feature, wall_mu[w]
            else:
                pair = pair_start[i] + q - n_wall
                pair_slot[pair] = -1
                j = pair_j[pair]
                dx, dy = pos[j, 0] - xi, pos[j, 1] - yi
                reach = radius[i] + radius[j]
                if dx * dx + dy * dy > reach * reach:
                    pair_kind[pair] = NOTHING
                    continue
                key, mu = i * stride + WALL_FEATURES * n_walls + j, par[P_MU]
                while old < n_old and ckey[old_side, old] < key:
                    old += 1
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
            while old < n_old and ckey[old_side, old] < key:  # this contact's ξ in the previous list
                old += 1
            xi0 = xi1 = 0.0
            age = fresh
            if old < n_old and ckey[old_side, old] == key:
                xi0, xi1, age = cxi[old_side, old, 0], cxi[old_side, old, 1], PERSISTENT
            fx, fy, ti, tj, xi0, xi1 = _contact_force(
                nx, ny, px, py, depth, xi0, xi1, mu, par, j == i, age, xi, yi,
                (vel[i, 0], vel[i, 1], omega[i]), (pred[i, 0], pred[i, 1], pred[i, 2]), body[i, 2],
                body[i, 3], pos[j, 0], pos[j, 1], (vel[j, 0], vel[j, 1], omega[j]),
                (pred[j, 0], pred[j, 1], pred[j, 2]), body[j, 2], body[j, 3])
            slot_key[slot] = key
            if j != i:
                pair_slot[pair] = slot
            slots[slot, 0], slots[slot, 1], slots[slot, 2], slots[slot, 3] = fx, fy, ti, tj
            slots[slot, 4], slots[slot, 5], slots[slot, 6] = xi0, xi1, depth
            slot += 1
        count[i] = slot - base
    return followed, seeded


@kernel
def contact_forces(state, shape, walls, par, force, torque, lists, contacts, body, pred, fresh, meta):
    """Forces and torques at the current positions with the current (half-step) velocities and the
    predicted full-step velocities ``pred`` (n, 3) for the dashpots, gravity included; a contact not in the
    previous list has age ``fresh`` (:data:`edem.forces.NEW` in a step, PERSISTENT at a run's start). The
    new contact list goes to the other side of ``ckey``/``cxi``/``cdepth`` (body i's contacts from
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

    The arrays come in tuples (see :meth:`edem.fast.System._arrays`; a dozen arguments instead of thirty):
    ``state`` (pos, angle, vel, omega), ``shape`` (code, a, b, mass, inertia, radius),
    ``walls`` (point, normal, μ, axis: a segment's unit direction and length, 0 for an infinite wall;
    sinks: their regions), ``lists`` (the neighbour lists: ref, pair_start, pair_j, pair_kind,
    pair_memo, wall_start, wall_idx, rev_start, rev_pair, pair_slot), ``contacts`` (ckey, cxi, cdepth,
    slot_key, slots, first, count).
    """
    angle, a, b, mass, inertia = state[1], shape[1], shape[2], shape[3], shape[4]
    pair_start, wall_start, rev_start, rev_pair, pair_slot = lists[1], lists[5], lists[7], lists[8], lists[9]
    ckey, cxi, cdepth, slot_key, slots, first, count = contacts
    n = angle.shape[0]
    old_side = meta[M_SIDE]
    new_side = 1 - old_side
    for i in prange(n):
        body[i, 0], body[i, 1] = math.cos(angle[i]), math.sin(angle[i])
        body[i, 2], body[i, 3] = 1.0 / mass[i], 1.0 / inertia[i]
        body[i, 4], body[i, 5] = 1.0 / (a[i] * a[i]), 1.0 / (b[i] * b[i])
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
            cxi[new_side, c, 0], cxi[new_side, c, 1] = slots[s, 4], slots[s, 5]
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


@inline
def _episode(key, n, n_walls):
    """The episode of a contact key, feature dropped: ``i·(n_walls + n) + (w | n_walls + j)``."""
    stride = WALL_FEATURES * n_walls + n
    i, p = key // stride, key % stride
    return i * (n_walls + n) + (p // WALL_FEATURES if p < WALL_FEATURES * n_walls
                                else p - (WALL_FEATURES - 1) * n_walls)


@kernel
def episode_changes(ckey, n, n_walls, events, meta) -> bool:
    """Episodes started and ended between the previous list (empty until one was reported) and the
    current one, into ``events[0, :started]`` and ``events[1, :ended]``; True if any."""
    new, n_new = meta[M_SIDE], meta[M_CONTACTS]
    old, n_old = 1 - new, (meta[M_PREVIOUS] if meta[M_REPORTED] else 0)
    count = [0, 0]
    for row, side, length in ((0, new, n_new), (1, old, n_old)):  # each list's distinct episodes
        for m in range(length):
            e = _episode(ckey[side, m], n, n_walls)
            if count[row] == 0 or events[row, count[row] - 1] != e:
                events[row, count[row]] = e
                count[row] += 1
    started = ended = p_new = p_old = 0  # merge, writing behind the read positions
    while p_new < count[0] or p_old < count[1]:
        e_new = events[0, p_new] if p_new < count[0] else -1
        e_old = events[1, p_old] if p_old < count[1] else -1
        if e_old < 0 or (0 <= e_new < e_old):
            events[0, started] = e_new
            started, p_new = started + 1, p_new + 1
        elif e_new < 0 or e_old < e_new:
            events[1, ended] = e_old
            ended, p_old = ended + 1, p_old + 1
        else:
            p_new, p_old = p_new + 1, p_old + 1
    meta[M_STARTED], meta[M_ENDED], meta[M_REPORTED] = started, ended, 1
    return started + ended > 0


@kernel
def log_changes(n, n_walls, events, vel_prev, vel, omega, now, log, meta) -> None:
    """Append the episodes :func:`episode_changes` found after step ``now`` to ``log`` (rows from
    ``meta[M_LOGGED]``; the caller made room for them): a start with both bodies' velocities before the step
    (``vel_prev``), an end with those after it."""
    row, span = meta[M_LOGGED], n_walls + n
    for kind, count in ((STARTED, meta[M_STARTED]), (ENDED, meta[M_ENDED])):
        for m in range(count):
            e = events[kind, m]
            i, p = e // span, e % span
            j = i if p < n_walls else p - n_walls
            log[row, L_STEP], log[row, L_EPISODE], log[row, L_KIND] = now, e, kind
            for col, k in ((L_VI, i), (L_VJ, j)):
                if kind == STARTED:
                    log[row, col], log[row, col + 1], log[row, col + 2] = vel_prev[k, 0], vel_prev[k, 1], \
                        vel_prev[k, 2]
                else:
                    log[row, col], log[row, col + 1], log[row, col + 2] = vel[k, 0], vel[k, 1], omega[k]
            row += 1
    meta[M_LOGGED] = row


@kernel
def elastic_energy(ckey, cxi, cdepth, par, meta) -> float:
    """Energy in the normal and tangential springs of the current contacts (J per metre)."""
    side, total = meta[M_SIDE], 0.0
    for m in range(meta[M_CONTACTS]):
        total += (0.5 * par[P_K] * cdepth[side, m] ** 2
                  + 0.5 * par[P_KT] * (cxi[side, m, 0] ** 2 + cxi[side, m, 1] ** 2))
    return total


@kernel
def rebuild(pos, radius, walls, par, lists, capacity, meta) -> bool:
    """Rebuild the neighbour lists at ``pos`` (what the pairs left is forgotten); False (and the sizes
    needed in ``meta``) if an array or the contact ``capacity`` is too short."""
    ref, pair_start, pair_j, pair_kind, _, wall_start, wall_idx, rev_start, rev_pair, _ = lists
    skin = par[P_SKIN]
    n_pairs = build_pairs(pos, radius, skin, pair_start, pair_j)
    n_walls = build_walls(pos, radius, skin, walls[0], walls[1], walls[3], wall_start, wall_idx)
    if n_pairs < 0 or n_walls < 0 or abs(n_pairs) + WALL_FEATURES * abs(n_walls) > capacity:
        meta[M_NEED_PAIRS], meta[M_NEED_WALLS] = abs(n_pairs), abs(n_walls)
        return False
    build_reverse(pair_start, pair_j, rev_start, rev_pair)
    ref[:, :] = pos
    pair_kind[:] = NOTHING
    meta[M_BUILDS] += 1
    return True


@kernel
def advance(steps, record, state, shape, walls, par, force, torque, lists, contacts, work, meta) -> int:
    """Run up to ``steps`` velocity-Verlet steps (``force``, ``torque`` hold the last step's, ``history``
    (n, 3) the force and torque of the step before); return how many were done. With ``record`` every
    change of contact episodes goes to ``log`` (:func:`log_changes`); when a step's changes do not fit, it
    stops after that step (status ``FULL``, the changes left in ``events`` for the caller to log once it has
    emptied ``log``). Stops before a step (status ``GROW``) when the neighbour arrays must grow, and after
    a step that took a body's centre into a sink's region (status ``SUNK``, for the caller to take it out
    of the run or reinsert it: :mod:`edem.sinks`). A body with ``radius`` < 0 has left the run: it is in
    no contact and does not move.
    ``meta[M_STEP]`` counts the steps done over the calls. Every loop over the bodies is independent per
    body (in parallel in :func:`advance_parallel`). The tuples as in :func:`contact_forces`, and ``work``:
    (events, vel_prev, scratch, body, pred, history, log)."""
    pos, angle, vel, omega = state
    radius, mass, inertia = shape[5], shape[3], shape[4]
    wall_point, sinks = walls[0], walls[4]
    ref = lists[0]
    ckey = contacts[0]
    events, vel_prev, scratch, body, pred, history, log = work
    n = pos.shape[0]
    dt = par[P_DT]
    half = 0.5 * dt
    limit = 0.25 * par[P_SKIN] ** 2
    for step in range(steps):
        far = bad = 0
        for i in prange(n):  # where the drift will take each body (same arithmetic as below)
            moves = 1.0 if radius[i] >= 0.0 else 0.0  # (a body that left the run through a sink stays put)
            scratch[i, 0] = pos[i, 0] + moves * dt * (vel[i, 0] + half * force[i, 0] / mass[i])
            scratch[i, 1] = pos[i, 1] + moves * dt * (vel[i, 1] + half * force[i, 1] / mass[i])
            dx, dy = scratch[i, 0] - ref[i, 0], scratch[i, 1] - ref[i, 1]
            far += 1 if dx * dx + dy * dy > limit else 0
            bad += 0 if math.isfinite(scratch[i, 0]) and math.isfinite(scratch[i, 1]) else 1
        # a run that blew up keeps its lists (binning NaN would index outside the grid); the caller's
        # checks stop it as the reference path's do
        if far > 0 and bad == 0 and not rebuild(scratch, radius, walls, par, lists, ckey.shape[1], meta):
            meta[M_STATUS] = GROW
            return step
        for i in prange(n):
            if record:
                vel_prev[i, 0], vel_prev[i, 1], vel_prev[i, 2] = vel[i, 0], vel[i, 1], omega[i]
            if radius[i] < 0.0:
                continue
            vel[i, 0] += half * force[i, 0] / mass[i]
            vel[i, 1] += half * force[i, 1] / mass[i]
            omega[i] += half * torque[i] / inertia[i]
            # the dashpots' full-step velocity: v_{n+½} + (dt/2)(2a_n − a_{n−1}) (edem.forces), with the 1/m
            # and 1/I of ``body`` (multiplications: a division costs several times more)
            pred[i, 0] = vel[i, 0] + half * (2.0 * force[i, 0] - history[i, 0]) * body[i, 2]
            pred[i, 1] = vel[i, 1] + half * (2.0 * force[i, 1] - history[i, 1]) * body[i, 2]
            pred[i, 2] = omega[i] + half * (2.0 * torque[i] - history[i, 2]) * body[i, 3]
            history[i, 0], history[i, 1], history[i, 2] = force[i, 0], force[i, 1], torque[i]
            pos[i, 0] += dt * vel[i, 0]
            pos[i, 1] += dt * vel[i, 1]
            angle[i] += dt * omega[i]
        contact_forces(state, shape, walls, par, force, torque, lists, contacts, body, pred, NEW, meta)
        sunk = 0
        for i in prange(n):
            if radius[i] < 0.0:
                continue
            vel[i, 0] += half * force[i, 0] / mass[i]
            vel[i, 1] += half * force[i, 1] / mass[i]
            omega[i] += half * torque[i] / inertia[i]
            for k in range(sinks.shape[0]):
                if sinks[k, 0] <= pos[i, 0] <= sinks[k, 2] and sinks[k, 1] <= pos[i, 1] <= sinks[k, 3]:
                    sunk += 1
        meta[M_STEP] += 1
        if record and episode_changes(ckey, n, wall_point.shape[0], events, meta):
            if meta[M_LOGGED] + meta[M_STARTED] + meta[M_ENDED] > log.shape[0]:
                meta[M_STATUS] = FULL
                return step + 1
            log_changes(n, wall_point.shape[0], events, vel_prev, vel, omega, meta[M_STEP], log, meta)
        if sunk > 0:
            meta[M_STATUS] = SUNK
            return step + 1
    meta[M_STATUS] = DONE
    return steps


advance_parallel = parallel_twin(advance.py_func, "advance_parallel", contact_forces=contact_forces_parallel)
"""The time loop with its body loops in parallel (numba's prange; the sums are per body: the same numbers
bit for bit as :func:`advance`)."""
