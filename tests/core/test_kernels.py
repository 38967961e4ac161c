"""What the compiled path adds to the readable one, against it.

Both paths run one time step (edem._integrator), one contact state (edem._contacts), one seed's test,
contact geometry and force law, through one driver (edem._driver): comparing their trajectories compares a
source with itself. What differs is the contact search and its bookkeeping, tested here: the separating
axes and the followed pairs drop no contact the seed's test finds; the neighbour lists (with their skin and
rebuilds) and the followed pairs give exactly the all-pairs contacts, on dense random configurations as
they move and after 600 steps of 300 bodies on two threads; the per-body slots and their gather give the
readable loop's forces (circles, never followed: the same trajectories bit for bit); one and two threads
the same numbers bit for bit; the impact log drained when full and neighbour arrays grown inside the loop
change nothing; the cell list finds the brute-force candidates. Besides: a run without walls and gravity
conserves momentum, and a 1000-body pour loses no body through a wall. Each test prints its measurements
before it asserts.
"""

import dataclasses
import math

import numpy as np
import pytest

from edem import _compiled
from edem import _contacts as contacts
from edem import _follow as follow
from edem import _geometry as geometry
from edem import _pencil as pencil
from edem import _shapes as shapes
from edem._case import Body, Case, ContactLaw, Wall, case_from_dict, load_case
from edem._compiled import CompiledSystem, run_compiled
from edem._neighbors import VerletLists
from edem._observables import angular_momentum, linear_momentum
from edem._readable import AllPairs, run_readable
from edem._state import State
from tests.conftest import ROOT


def random_body(rng, circle_share=0.2, max_ratio=5.0):
    """Semi-axes of a body of random size (1–3 cm) and aspect ratio, a circle at odds circle_share."""
    r = rng.uniform(0.01, 0.03)
    if rng.random() < circle_share:
        return r, r
    ratio = math.sqrt(rng.uniform(1.0, max_ratio))
    return r * ratio, r / ratio


def random_pairs(n, seed=1):
    """Pairs of bodies at a random fraction (0.2–1.05) of the sum of their bounding radii: deep, shallow,
    4-point and containing overlaps, near misses and separations."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        ai, bi = random_body(rng)
        aj, bj = random_body(rng)
        ti, tj, direction = rng.uniform(0.0, 2.0 * math.pi, 3)
        dist = rng.uniform(0.2, 1.05) * (ai + aj)
        ci = rng.uniform(-1.0, 1.0, 2)
        cj = ci + dist * np.array([math.cos(direction), math.sin(direction)])
        yield ci, ti, ai, bi, cj, tj, aj, bj


def test_separation_tests_drop_no_contact():
    """What the compiled path adds before the seed's test, which the readable path runs on every pair within
    reach: a pair seen for the first time is dismissed by a separating axis from the centre line
    (edem._follow.pair_step), a pair apart last step by last step's axis, a pair in contact last step is
    followed from its two common points. Over 3000 random pairs (deep, shallow, 4-point and containing
    overlaps, near misses), each then moved and turned a little and settled again from what it left: every
    pair is in contact exactly when the seed's test says so, and a followed pair's depth is the seed's."""
    rng = np.random.default_rng(3)
    how = {}
    worst = 0.0
    for ci, ti, ai, bi, cj, tj, aj, bj in random_pairs(3000, seed=2):
        inverse = (1.0 / ai ** 2, 1.0 / bi ** 2, 1.0 / aj ** 2, 1.0 / bj ** 2)
        scale = max(ai, bi, aj, bj)
        persistent, kind, memo = False, follow.NOTHING, (0.0,) * 8
        for when in ("first", "next"):
            seeded = geometry.pair_geometry(ci, ti, ai, bi, cj, tj, aj, bj)
            hit, _, _, _, _, depth, kind, memo, settled = follow.pair_step(
                ci[0], ci[1], math.cos(ti), math.sin(ti), ai, bi, cj[0], cj[1], math.cos(tj), math.sin(tj),
                aj, bj, persistent, kind, memo, inverse)
            assert hit == (seeded is not None), (when, ci, ti, ai, bi, cj, tj, aj, bj)
            if hit:
                worst = max(worst, abs(depth - seeded.depth) / scale)
            how[when, int(settled)] = how.get((when, int(settled)), 0) + 1
            persistent = hit
            cj = cj + rng.normal(0.0, 1e-3 * scale, 2)
            tj = tj + rng.normal(0.0, 1e-2)
    names = {follow.AXIS: "separating axis", follow.CIRCLES: "two circles", follow.FOLLOWED: "followed",
             follow.SEEDED: "seed's test"}
    for when in ("first", "next"):
        counts = [f"{names[k]} {n}" for (w, k), n in sorted(how.items()) if w == when]
        print(f"{when} step: " + ", ".join(counts))
    print(f"worst depth of a followed pair against the seed's test: {worst:.2e} of the largest semi-axis")
    assert how["first", follow.AXIS] > 500 and how["next", follow.AXIS] > 500
    assert how["next", follow.FOLLOWED] > 500 and how["first", follow.SEEDED] > 500
    assert worst < 1e-10


@pytest.mark.parametrize("a,b", [(0.01, 0.01), (0.02, 0.01)])
def test_identical_concentric_bodies_are_contained(a, b):
    """Identical bodies at the same centre: containment with no points (their pencil has the ellipse itself
    as a member, whose "lines" would give spurious points)."""
    ref = pencil.seed_contact((0.0, 0.0), 0.3, a, b, (0.0, 0.0), 0.3, a, b)
    print("pencil:", ref.status, ref.contained, len(ref.points))
    assert (len(ref.points), ref.contained) == (0, True)


def overlapping_case(n=40, friction=0.5, seed=5, box=0.25):
    """A case of ellipses and circles placed at random in a small box (``box`` wide), overlapping (built
    directly: the loader refuses overlaps), with random velocities and spins; one wall has its own
    friction."""
    rng = np.random.default_rng(seed)
    bodies = []
    for _ in range(n):
        a, b = random_body(rng, circle_share=0.3, max_ratio=4.0)
        kind = "circle" if a == b else "ellipse"
        bodies.append(Body(shapes.Shape(kind, a, b), 2650.0, tuple(rng.uniform(0.0, box, 2)),
                           rng.uniform(0.0, 2.0 * math.pi), tuple(rng.uniform(-1.0, 1.0, 2)),
                           rng.uniform(-30, 30)))
    walls = (Wall((0.0, 0.0), (0.0, 1.0)), Wall((0.0, 0.0), (1.0, 0.0), friction=0.2),
             Wall((box, 0.0), (-1.0, 0.0)), Wall((0.0, box), (0.6, -0.8)))
    law = ContactLaw(stiffness=1e6, restitution=0.5, friction=friction)
    return Case(name="overlapping", description="", duration=1e-3, contact=law, bodies=tuple(bodies),
                walls=walls)


def current_contacts(stepper) -> dict[int, float]:
    """The contacts of ``stepper``'s last force evaluation: key (pair or wall and feature) → depth."""
    state = stepper.contact_state
    side, count = int(state.meta[contacts.M_SIDE]), int(state.meta[contacts.M_CONTACTS])
    return dict(zip(state.key[side, :count].tolist(), state.depth[side, :count].tolist(), strict=True))


@pytest.mark.parametrize("seed", [5, 6, 7])
def test_compiled_contacts_are_the_all_pairs_contacts(seed):
    """The two paths differ in their contact search: the readable path tries every pair whose bounding
    circles meet with the seed's test; the compiled path tries the candidates of its neighbour lists (a
    skin, rebuilt when a body has moved more than skin/2), dismisses a pair by a separating axis and follows
    a pair in contact from its last points. 60 overlapping bodies in a small box with four walls (one of its
    own friction), moved by their velocities and spins 30 times (the lists rebuilt every few moves): the
    same contacts every time (each pair, wall and feature), depths to 1e-10 of the largest semi-axis, forces
    and torques (each contact's in its body's slot, gathered per body) to 1e-10."""
    case = overlapping_case(n=60, seed=seed)
    dt, move = 1e-5, 4e-4
    states = State.from_case(case), State.from_case(case)
    readable, compiled = AllPairs(case, states[0], dt), CompiledSystem(case, states[1], dt)
    size = max(b.shape.bounding_radius for b in case.bodies)
    worst = {"depth": 0.0, "force": 0.0}
    sizes = []
    for _ in range(30):
        readable.forces()
        compiled.forces()
        found, expected = current_contacts(compiled), current_contacts(readable)
        assert found.keys() == expected.keys()
        sizes.append(len(expected))
        worst["depth"] = max([worst["depth"]] + [abs(found[k] - expected[k]) / size for k in expected])
        scale = float(np.abs(readable.force).max())
        worst["force"] = max(worst["force"], float(np.abs(compiled.force - readable.force).max()) / scale,
                             float(np.abs(compiled.torque - readable.torque).max()) / (scale * size))
        for s in states:
            s.pos += move * s.vel
            s.angle += move * s.omega
    followed, seeded = compiled.settled
    print(f"{min(sizes)}-{max(sizes)} contacts an evaluation; compiled: {compiled.builds} list builds, "
          f"{followed} pairs followed, {seeded} seed's tests; worst deviations: depth {worst['depth']:.2e}, "
          f"force {worst['force']:.2e}")
    assert compiled.builds > 3 and followed > 100 and seeded > 100
    assert worst["depth"] < 1e-10 and worst["force"] < 1e-10


def lattice(seed, n, shape, width, y0=0.0, gap=2e-4):
    """``n`` bodies at rest on a loose lattice of rows in a box ``width`` wide from the height ``y0``, as the
    mass models' (validation/make_mass_cases.py; not imported: the core's tests run without the harness):
    equivalent radius √(ab) uniform in 4–6 mm, ellipses' a/b in 1.2–2.5 at random angles. The case file's
    ``[[bodies]]`` tables."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.004, 0.006, n)
    ratio = np.ones(n) if shape == "circle" else np.sqrt(rng.uniform(1.2, 2.5, n))
    a, b = r * ratio, r / ratio
    angle = rng.uniform(0.0, math.pi, n) if shape == "ellipse" else np.zeros(n)
    hx, hy = np.hypot(a * np.cos(angle), b * np.sin(angle)), np.hypot(a * np.sin(angle), b * np.cos(angle))
    centres = np.empty((n, 2))
    x, y, row_start, row_height = 0.0, y0, 0, 0.0
    for k in range(n):
        if x + 2.0 * hx[k] + gap > width and k > row_start:
            centres[row_start:k, 1] = y + gap + row_height
            x, y, row_start, row_height = 0.0, y + 2.0 * row_height + gap, k, 0.0
        centres[k, 0] = x + gap + hx[k]
        x += 2.0 * hx[k] + gap
        row_height = max(row_height, hy[k])
    centres[row_start:, 1] = y + gap + row_height
    bodies = []
    for k in range(n):
        body = {"shape": shape, "a": float(a[k]), "density": 2650.0,
                "position": [float(centres[k, 0]), float(centres[k, 1])],
                "angle": math.degrees(float(angle[k])), "velocity": [0.0, 0.0], "spin": 0.0}
        if shape != "circle":
            body["b"] = float(b[k])
        bodies.append(body)
    return bodies


def small_mass_model(friction=0.5, upper="ellipse"):
    """64 bodies (32 ellipses, or ``upper`` shapes, above 32 circles) thrown down into a 0.1 m box, with
    spins."""
    rng = np.random.default_rng(6)
    circles = lattice(7, 32, "circle", 0.1)
    top = max(body["position"][1] + body["a"] for body in circles)
    bodies = circles + lattice(8, 32, upper, 0.1, top)
    for body in bodies:
        body["velocity"] = [float(rng.uniform(-0.2, 0.2)), float(rng.uniform(-0.6, -0.2))]
        body["spin"] = float(rng.uniform(-20, 20))
    data = {"name": "small_mass_model", "duration": 450 * 7.5e-6, "dt": 7.5e-6, "output_interval": 7.5e-5,
            "contact": {"stiffness": 1e6, "restitution": 0.5, "friction": friction},
            "walls": [{"point": [0.0, 0.0], "normal": [0.0, 1.0]},
                      {"point": [0.0, 0.0], "normal": [1.0, 0.0]},
                      {"point": [0.1, 0.0], "normal": [-1.0, 0.0], "friction": 0.3}],
            "bodies": bodies}
    return case_from_dict(data)


def test_circles_are_the_same_bit_for_bit_in_both_paths():
    """Two circles are settled in closed form on both paths (never followed), so with circles alone what
    differs between the kernels and the readable loop is their bookkeeping: neighbour lists rebuilt as the
    bodies move against every pair, each contact's force in its body's slot gathered through the reverse
    candidates against sums in the loop, the contact list compacted per body against one appended to.
    450 steps of 64 circles with persistent frictional contacts give the same trajectories, impacts and
    energies bit for bit."""
    case = small_mass_model(upper="circle")
    readable, compiled = run_readable(case), run_compiled(case)
    print(f"{len(readable.impacts)} impacts; {compiled.parameters['neighbour_builds']} neighbour-list builds")
    assert len(readable.impacts) > 50 and compiled.parameters["neighbour_builds"] > 1
    for column in readable.trajectory:
        np.testing.assert_array_equal(compiled.trajectory[column], readable.trajectory[column])
    assert compiled.impacts == readable.impacts
    for k in readable.energy:
        np.testing.assert_array_equal(compiled.energy[k], readable.energy[k])


def pour300():
    """300 ellipses on a loose lattice thrown down into a box: 600 steps of many new contacts."""
    rng = np.random.default_rng(7)
    bodies = lattice(21, 300, "ellipse", 0.15)
    for body in bodies:
        body["velocity"] = [float(rng.uniform(-0.2, 0.2)), float(rng.uniform(-0.5, 0.0))]
    return case_from_dict({"name": "pour300", "duration": 600 * 2e-5, "dt": 2e-5, "output_interval": 2e-4,
                           "contact": {"stiffness": 1e6, "restitution": 0.5, "friction": 0.5},
                           "walls": [{"point": [0.0, 0.0], "normal": [0.0, 1.0]},
                                     {"point": [0.0, 0.0], "normal": [1.0, 0.0]},
                                     {"point": [0.15, 0.0], "normal": [-1.0, 0.0]}],
                           "bodies": bodies})


@pytest.fixture(scope="module")
def pour300_run():
    """The 300-body pour and its run at one thread (shared: the log's and the threads' tests compare with
    it)."""
    case = pour300()
    return case, run_compiled(case, threads=1)


@pytest.mark.slow
def test_followed_contacts_are_the_all_pairs_contacts_after_600_steps():
    """The compiled path at many bodies: 300 overlapping bodies in a 0.6 m box, 600 steps at 2 threads (the
    parallel loop's search; pairs followed step after step between the list builds), then the readable
    path's search over every pair at the state they reached: the same contacts, depths to 1e-10 of the
    largest semi-axis."""
    case, dt = overlapping_case(n=300, seed=8, box=0.6), 1e-5
    state = State.from_case(case)
    compiled = CompiledSystem(case, state, dt, threads=_compiled.thread_count(2))
    compiled.forces()
    compiled.advance(600)
    final = State.from_case(case)
    for name in ("pos", "angle", "vel", "omega"):
        getattr(final, name)[:] = getattr(state, name)
    readable = AllPairs(case, final, dt)
    readable.forces()
    found, expected = current_contacts(compiled), current_contacts(readable)
    size = max(b.shape.bounding_radius for b in case.bodies)
    worst = max(abs(found[k] - expected.get(k, math.inf)) / size for k in found) if found else 0.0
    followed, seeded = compiled.settled
    print(f"threads {compiled.threads}; {compiled.builds} list builds, {followed} pair-steps followed, "
          f"{seeded} seed's tests; {len(expected)} contacts at the end ({len(found)} in the compiled path); "
          f"worst depth deviation {worst:.2e}")
    assert found.keys() == expected.keys() and len(expected) > 300
    assert followed > seeded > 0 and compiled.builds > 10
    assert worst < 1e-10

def test_impact_log_drained_when_full_loses_nothing(pour300_run, monkeypatch):
    """The kernels log impacts in compiled code and stop only when the log is full: a log of 4 rows
    (drained many times, grown where one step changes more impacts) gives the same impacts as the
    default, and ``impacts = "none"`` the same trajectory bit for bit, with no impacts."""
    case, full = pour300_run
    drains = []
    drain = contacts.ContactState.drain
    monkeypatch.setattr(contacts, "LOG_ROWS", 4)
    monkeypatch.setattr(contacts.ContactState, "drain",
                        lambda self: (drains.append(int(self.meta[contacts.M_LOGGED])), drain(self))[1])
    small = run_compiled(case, threads=1)
    none = run_compiled(dataclasses.replace(case, impacts="none"), threads=1)
    print(f"{len(full.impacts)} impacts; the smallest log drained {sum(1 for d in drains if d)} times")
    assert sum(1 for d in drains if d) > 10
    assert small.impacts == full.impacts
    assert none.impacts == [] and none.parameters["impacts_recorded"] == "none"
    for column in full.trajectory:
        np.testing.assert_array_equal(none.trajectory[column], full.trajectory[column])


@pytest.mark.slow
def test_trajectories_bit_identical_at_one_and_two_threads(pour300_run):
    """A 300-body pour (above edem._compiled.PARALLEL_BODIES: the parallel loop runs) at 1 and 2 threads:
    every force is gathered per body in the same order, so positions, velocities, impacts and energies are
    the same bit for bit."""
    case, one = pour300_run
    assert len(case.bodies) >= _compiled.PARALLEL_BODIES
    two = run_compiled(case, threads=2)
    print(f"threads used: {one.parameters['threads']}, {two.parameters['threads']}; "
          f"{len(one.impacts)} impacts")
    assert (one.parameters["threads"], two.parameters["threads"]) == (1, min(2, _compiled.thread_count()))
    assert len(one.impacts) > 100
    for column in one.trajectory:
        np.testing.assert_array_equal(two.trajectory[column], one.trajectory[column])
    assert two.impacts == one.impacts
    for k in one.energy:
        np.testing.assert_array_equal(two.energy[k], one.energy[k])


def test_growing_neighbour_arrays_changes_nothing():
    """A run whose neighbour arrays start too short (they grow inside the loop) is bit-for-bit the same."""
    case = small_mass_model()
    dt = case.dt
    states = [State.from_case(case), State.from_case(case)]
    systems = [CompiledSystem(case, s, dt, skin=1e-4) for s in states]
    for system in systems:
        system.forces()
        system.lists.built_at[:] = np.inf  # the first step rebuilds the lists inside the loop
    systems[1].lists.pair_j = np.zeros(8, dtype=np.int64)
    for system in systems:
        system.advance(300)
    print(f"neighbour builds: {systems[0].builds}")
    assert systems[0].builds > 2
    np.testing.assert_array_equal(states[0].pos, states[1].pos)
    np.testing.assert_array_equal(states[0].omega, states[1].omega)


@pytest.mark.parametrize("spread", [0.3, 30.0])
def test_neighbour_search_matches_brute_force(spread):
    """Candidate pairs and walls against brute-force loops: exact with no skin; with a skin, every pair whose
    bounding circles overlap after moves below skin/2 is still a candidate. ``spread`` 30 puts a few bodies
    far away (the grid's cell count is then capped)."""
    rng = np.random.default_rng(9)
    n = 500
    radius = rng.uniform(0.004, 0.012, n)
    pos = rng.uniform(0.0, 0.3, (n, 2))
    pos[:5] *= spread
    walls = (np.array([[0.0, 0.0], [0.3, 0.0]]), np.array([[0.0, 1.0], [-0.6, 0.8]]), np.zeros((2, 3)))

    def brute(p, reach):
        d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
        i, j = np.nonzero(np.triu(d <= radius[:, None] + radius[None, :] + reach, 1))
        dist = np.einsum("nwk,wk->nw", p[:, None, :] - walls[0][None], walls[1])
        bi, bw = np.nonzero(dist <= radius[:, None] + reach)
        return set(zip(i.tolist(), j.tolist(), strict=True)), set(zip(bi.tolist(), bw.tolist(), strict=True))

    exact = VerletLists(radius, walls, skin=0.0)
    exact.build(pos)
    pairs, wall_pairs = brute(pos, 0.0)
    assert set(map(tuple, exact.pairs().tolist())) == pairs
    assert set(map(tuple, exact.walls().tolist())) == wall_pairs
    lists = VerletLists(radius, walls, skin=0.004)
    lists.build(pos)
    moved = pos + rng.uniform(-1.0, 1.0, (n, 2)) * 0.0014
    assert not lists.update(moved)
    pairs, wall_pairs = brute(moved, 0.0)
    assert pairs <= set(map(tuple, lists.pairs().tolist()))
    assert wall_pairs <= set(map(tuple, lists.walls().tolist()))
    assert lists.update(moved + 0.003)
    print(f"{len(pairs)} overlapping pairs, {len(lists.pairs())} candidates with the skin")


@pytest.mark.slow
@pytest.mark.parametrize("friction", [0.0, 0.5])
def test_momentum_conserved_without_walls_and_gravity(friction):
    """The gas_ellipses case (300 colliding ellipses, no walls, no gravity): linear and angular momentum."""
    case = load_case(ROOT / "validation" / "cases" / "gas_ellipses.toml")
    case = dataclasses.replace(case, duration=0.02,
                               contact=dataclasses.replace(case.contact, friction=friction))
    result = run_compiled(case)
    start, end = State.from_case(case), State.from_final(case, result.final)
    scale = float(np.sum(start.mass * np.hypot(*start.vel.T)))
    size = float(np.abs(start.pos).max())
    drift = float(np.abs(linear_momentum(end) - linear_momentum(start)).max()) / scale
    turn = abs(angular_momentum(end) - angular_momentum(start)) / (scale * size)
    collisions = sum(1 for e in result.impacts if e["other"].startswith("body")) // 2
    print(f"μ = {friction}: {collisions} collisions; momentum drift {drift:.2e}, angular {turn:.2e} "
          "(of Σm|v|)")
    assert collisions > 100
    assert drift < 1e-13 and turn < 1e-13


@pytest.mark.slow
def test_no_body_tunnels_through_a_wall_in_a_1000_body_pour():
    """1000 ellipses thrown down (1 m/s) into a 0.5 m box for 0.03 s: at every sample every centre is inside
    the box and no body is deeper than half its minor semi-axis in a wall."""
    bodies = lattice(10, 1000, "ellipse", 0.5)
    for body in bodies:
        body["velocity"] = [0.0, -1.0]
    walls = [{"point": [0.0, 0.0], "normal": [0.0, 1.0]}, {"point": [0.0, 0.0], "normal": [1.0, 0.0]},
             {"point": [0.5, 0.0], "normal": [-1.0, 0.0]}]
    case = case_from_dict({"name": "pour_1000", "duration": 0.03, "output_interval": 1e-3,
                           "contact": {"stiffness": 1e6, "restitution": 0.5, "friction": 0.5}, "walls": walls,
                           "bodies": bodies})
    result = run_compiled(case)
    tr = result.trajectory
    body = tr["body"]
    a = np.array([b.shape.a for b in case.bodies])[body]
    b = np.array([b.shape.b for b in case.bodies])[body]
    worst = 0.0
    c, s = np.cos(tr["angle"]), np.sin(tr["angle"])
    for wall in case.walls:
        nx, ny = wall.normal
        # depth of the deepest point: h(−n) − (c − p)·n, with the support function of each sampled ellipse
        h = np.hypot(a * (-nx * c - ny * s), b * (nx * s - ny * c))
        depth = h - ((tr["x"] - wall.point[0]) * nx + (tr["y"] - wall.point[1]) * ny)
        worst = max(worst, float((depth / b).max()))
    wall_hits = sum(1 for e in result.impacts if e["other"].startswith("wall"))
    print(f"{wall_hits} wall impacts; deepest wall overlap {worst:.3f} of the minor semi-axis")
    assert wall_hits > 30
    assert worst < 0.5
    assert tr["x"].min() > 0.0 and tr["x"].max() < 0.5 and tr["y"].min() > 0.0
