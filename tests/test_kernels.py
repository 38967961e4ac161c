"""The compiled time loop and the neighbour search against the reference loop.

Both run the same compiled seed's test, geometry and force law; what the kernels add (the separation test
and the followed pair, the neighbour lists, the contact lists with the springs) agrees with the reference
loop's per-pair seed's test and dictionary of contacts: a new pair's geometry exactly, forces to 1e-11;
a small mass model gives the same trajectories, impacts and energies; the cell list finds exactly the
brute-force pairs; a run without walls and gravity conserves momentum; a 1000-body pour loses no body
through a wall. Each test prints its worst deviation before it asserts.
"""

import dataclasses
import math

import numpy as np
import pytest

from edem import fast, follow, geometry, kernels, pencil, shapes
from edem.case import Body, Case, ContactLaw, Wall, case_from_dict, load_case
from edem.errors import SimulationBlowUp
from edem.fast import System, run_fast
from edem.neighbors import VerletLists
from edem.observables import angular_momentum, linear_momentum
from edem.simulate import ContactForces, run
from edem.state import State
from edem_validation.make_mass_cases import body_dicts, lattice

from .conftest import ROOT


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


def test_time_loop_pair_step_matches_geometry():
    """Normal, point and depth of every pair (circle, ellipse, mixed) as the time loop settles a pair seen for
    the first time (separation test from the centre line, then the seed's test: edem.follow.pair_step)
    against the reference loop's edem.geometry.pair_geometry."""
    worst = {"normal": 0.0, "point": 0.0, "depth": 0.0}
    found = 0
    for ci, ti, ai, bi, cj, tj, aj, bj in random_pairs(3000, seed=2):
        ref = geometry.pair_geometry(ci, ti, ai, bi, cj, tj, aj, bj)
        inverse = (1.0 / ai ** 2, 1.0 / bi ** 2, 1.0 / aj ** 2, 1.0 / bj ** 2)
        hit, nx, ny, px, py, depth = follow.pair_step(
            ci[0], ci[1], math.cos(ti), math.sin(ti), ai, bi, cj[0], cj[1], math.cos(tj), math.sin(tj), aj,
            bj, False, follow.NOTHING, (0.0,) * 8, inverse)[:6]
        assert hit == (ref is not None), (ci, ti, ai, bi, cj, tj, aj, bj)
        if hit:
            scale = max(ai, bi, aj, bj)
            found += 1
            worst["normal"] = max(worst["normal"], float(np.abs(np.array([nx, ny]) - ref.normal).max()))
            worst["point"] = max(worst["point"], float(np.abs(np.array([px, py]) - ref.point).max()) / scale)
            worst["depth"] = max(worst["depth"], abs(depth - ref.depth) / scale)
    print(f"{found} contacts; worst deviations: normal {worst['normal']:.2e}, point {worst['point']:.2e} and "
          f"depth {worst['depth']:.2e} of the largest semi-axis")
    assert max(worst.values()) == 0.0


@pytest.mark.parametrize("a,b", [(0.01, 0.01), (0.02, 0.01)])
def test_identical_concentric_bodies_are_contained(a, b):
    """Identical bodies at the same centre: containment with no points (their pencil has the ellipse itself
    as a member, whose "lines" would give spurious points)."""
    ref = pencil.seed_contact((0.0, 0.0), 0.3, a, b, (0.0, 0.0), 0.3, a, b)
    print("pencil:", ref.status, ref.contained, len(ref.points))
    assert (len(ref.points), ref.contained) == (0, True)


def overlapping_case(n=40, friction=0.5, seed=5):
    """A case of ellipses and circles placed at random in a small box, overlapping (built directly: the
    loader refuses overlaps), with random velocities and spins; one wall has its own friction."""
    rng = np.random.default_rng(seed)
    bodies = []
    for _ in range(n):
        a, b = random_body(rng, circle_share=0.3, max_ratio=4.0)
        kind = "circle" if a == b else "ellipse"
        bodies.append(Body(shapes.Shape(kind, a, b), 2650.0, tuple(rng.uniform(0.0, 0.25, 2)),
                           rng.uniform(0.0, 2.0 * math.pi), tuple(rng.uniform(-1.0, 1.0, 2)),
                           rng.uniform(-30, 30)))
    walls = (Wall((0.0, 0.0), (0.0, 1.0)), Wall((0.0, 0.0), (1.0, 0.0), friction=0.2),
             Wall((0.25, 0.0), (-1.0, 0.0)), Wall((0.0, 0.25), (0.6, -0.8)))
    law = ContactLaw(stiffness=1e6, restitution=0.5, friction=friction)
    return Case(name="overlapping", description="", duration=1e-3, contact=law, bodies=tuple(bodies),
                walls=walls)


@pytest.mark.parametrize("damping_mass", ["contact", "translational", "stick-slip"])
def test_forces_match_reference(damping_mass):
    """Forces and torques on 40 overlapping bodies (with walls), kernel against edem.simulate, over three
    evaluations in which the bodies move, so that the tangential springs carry over and some slide."""
    case = overlapping_case()
    case = dataclasses.replace(case, contact=dataclasses.replace(case.contact, damping_mass=damping_mass))
    dt = 1e-5
    ref_state, state = State.from_case(case), State.from_case(case)
    reference, system = ContactForces(case, ref_state), System(case, state, dt)
    worst = 0.0
    for _ in range(3):
        f_ref, t_ref = reference(ref_state, dt)
        system.forces()
        scale = float(np.abs(f_ref).max())
        arm = max(b.shape.bounding_radius for b in case.bodies)
        worst = max(worst, float(np.abs(system.force - f_ref).max()) / scale,
                    float(np.abs(system.torque - t_ref).max()) / (scale * arm))
        assert system.elastic_energy() == pytest.approx(reference.elastic_energy(), rel=1e-12)
        for s in (ref_state, state):
            s.pos += 20 * dt * s.vel
            s.angle += 20 * dt * s.omega
    sliding = sum(1 for c in reference.contacts.values() if c.xi @ c.xi > 0)
    print(f"{len(reference.contacts)} contacts ({sliding} with a spring); worst force deviation {worst:.2e}")
    assert system.contacts() == (sum(k[1] == "body" for k in reference.contacts),
                                 sum(k[1] == "wall" for k in reference.contacts))
    assert worst < 1e-11


def small_mass_model(friction=0.5):
    """64 bodies (32 ellipses above 32 circles) thrown down into a 0.1 m box, with spins."""
    rng = np.random.default_rng(6)
    circles = lattice(7, 32, "circle", 0.0, 0.1, 0.0)
    top = max(r["y"] + r["a"] for r in circles)
    table = circles + lattice(8, 32, "ellipse", 0.0, 0.1, top)
    for row in table:
        row.update(vx=float(rng.uniform(-0.2, 0.2)), vy=float(rng.uniform(-0.6, -0.2)),
                   spin=float(rng.uniform(-20, 20)))
    data = {"name": "small_mass_model", "duration": 450 * 7.5e-6, "dt": 7.5e-6, "output_interval": 7.5e-5,
            "contact": {"stiffness": 1e6, "restitution": 0.5, "friction": friction},
            "walls": [{"point": [0.0, 0.0], "normal": [0.0, 1.0]},
                      {"point": [0.0, 0.0], "normal": [1.0, 0.0]},
                      {"point": [0.1, 0.0], "normal": [-1.0, 0.0], "friction": 0.3}],
            "bodies": body_dicts(table)}
    return case_from_dict(data)


def test_trajectories_match_reference():
    """450 steps of a 64-body mass model with persistent frictional contacts: trajectory, impacts and energy
    rows of the kernels against the reference path (velocity-scaled where values cross zero)."""
    case = small_mass_model()
    ref, fast = run(case), run_fast(case)
    assert (ref.parameters["path"], fast.parameters["path"]) == ("reference", "kernels")
    assert ref.steps == fast.steps and len(ref.trajectory["t"]) == len(fast.trajectory["t"])
    size = max(b.shape.bounding_radius for b in case.bodies)
    speed = float(np.abs(np.concatenate([ref.trajectory["vx"], ref.trajectory["vy"]])).max())
    scale = {"x": size, "y": size, "angle": 1.0, "vx": speed, "vy": speed, "omega": speed / size}
    np.testing.assert_array_equal(fast.trajectory["t"], ref.trajectory["t"])
    worst = max(float(np.abs(fast.trajectory[c] - ref.trajectory[c]).max()) / scale[c] for c in scale)
    persistent = [e for e in ref.impacts if e["t_end"] is None or e["t_end"] - e["t_start"] > 100 * ref.dt]
    followed, seeded = fast.parameters["pairs_followed"], fast.parameters["seed_tests"]
    print(f"{len(ref.impacts)} episodes ({len(persistent)} over 100 steps); kernels: {followed} pair-steps "
          f"followed, {seeded} by the seed's test; worst trajectory deviation {worst:.2e}")
    assert worst < 1e-9
    assert followed > 5 * seeded > 0  # both ways of settling a pair were taken
    assert [(e["body"], e["other"], e["t_start"], e["t_end"]) for e in fast.impacts] == \
        [(e["body"], e["other"], e["t_start"], e["t_end"]) for e in ref.impacts]
    for e_fast, e_ref in zip(fast.impacts, ref.impacts, strict=True):
        for when in ("pre", "post"):
            if e_ref[when] is not None:
                assert all(abs(e_fast[when][k] - e_ref[when][k]) <= 1e-9 * scale[k]
                           for k in ("vx", "vy", "omega"))
    for k in ref.energy:
        np.testing.assert_allclose(fast.energy[k], ref.energy[k], rtol=1e-9,
                                   atol=1e-12 * np.abs(ref.energy["total"]).max())
    assert len(persistent) > 20


def pour300():
    """300 ellipses on a loose lattice thrown down into a box: 600 steps of many new contacts."""
    rng = np.random.default_rng(7)
    table = lattice(21, 300, "ellipse", 0.0, 0.15, 0.0)
    for row in table:
        row["vx"], row["vy"] = float(rng.uniform(-0.2, 0.2)), float(rng.uniform(-0.5, 0.0))
    return case_from_dict({"name": "pour300", "duration": 600 * 2e-5, "dt": 2e-5, "output_interval": 2e-4,
                           "contact": {"stiffness": 1e6, "restitution": 0.5, "friction": 0.5},
                           "walls": [{"point": [0.0, 0.0], "normal": [0.0, 1.0]},
                                     {"point": [0.0, 0.0], "normal": [1.0, 0.0]},
                                     {"point": [0.15, 0.0], "normal": [-1.0, 0.0]}],
                           "bodies": body_dicts(table)})


def test_episode_log_drained_when_full_loses_nothing(monkeypatch):
    """The kernels log contact episodes in compiled code and stop only when the log is full: a log of 4 rows
    (drained many times, grown where one step changes more episodes) gives the same episodes as the
    default, and ``impacts = "none"`` the same trajectory bit for bit, with no episodes."""
    case = pour300()
    full = run_fast(case)
    drains = []
    drain = fast.System._drain
    monkeypatch.setattr(fast, "LOG_ROWS", 4)
    monkeypatch.setattr(fast.System, "_drain", lambda self: (drains.append(int(self.meta[kernels.M_LOGGED])),
                                                             drain(self))[1])
    small = run_fast(case)
    none = run_fast(dataclasses.replace(case, impacts="none"))
    print(f"{len(full.impacts)} episodes; the smallest log drained {sum(1 for d in drains if d)} times")
    assert sum(1 for d in drains if d) > 10
    assert small.impacts == full.impacts
    assert none.impacts == [] and none.parameters["impacts_recorded"] == "none"
    for column in full.trajectory:
        np.testing.assert_array_equal(none.trajectory[column], full.trajectory[column])


def test_trajectories_bit_identical_at_one_and_two_threads():
    """A 300-body pour (above edem.fast.PARALLEL_BODIES: the parallel loop runs) at 1 and 2 threads: every
    force is gathered per body in the same order, so positions, velocities, episodes and energies are the
    same bit for bit."""
    case = pour300()
    assert len(case.bodies) >= fast.PARALLEL_BODIES
    one, two = run_fast(case, threads=1), run_fast(case, threads=2)
    print(f"threads used: {one.parameters['threads']}, {two.parameters['threads']}; "
          f"{len(one.impacts)} episodes")
    assert (one.parameters["threads"], two.parameters["threads"]) == (1, min(2, fast.thread_count()))
    assert len(one.impacts) > 100
    for column in one.trajectory:
        np.testing.assert_array_equal(two.trajectory[column], one.trajectory[column])
    assert two.impacts == one.impacts
    for k in one.energy:
        np.testing.assert_array_equal(two.energy[k], one.energy[k])


@pytest.mark.parametrize("cause", ["dt", "infinite"])
def test_blow_up_stops_both_paths_alike(cause):
    """Energy growth (a dt 80 times the case's, which the loader would refuse) or non-finite numbers (a body
    launched at infinite speed) stop the kernels with the reference path's error, at the same step."""
    case = small_mass_model()
    if cause == "dt":
        case = dataclasses.replace(case, dt=case.dt * 80, duration=case.dt * 80 * 640)
    else:
        bodies = (dataclasses.replace(case.bodies[0], velocity=(math.inf, 0.0)),) + case.bodies[1:]
        case = dataclasses.replace(case, bodies=bodies, duration=case.dt * 200)
    errors = []
    for runner in (run, run_fast):
        with pytest.raises(SimulationBlowUp) as info, np.errstate(all="ignore"):
            runner(case)
        errors.append(str(info.value))
    print(errors[0])
    assert errors[0] == errors[1]


def test_growing_neighbour_arrays_changes_nothing():
    """A run whose neighbour arrays start too short (they grow inside the loop) is bit-for-bit the same."""
    case = small_mass_model()
    dt = case.dt
    states = [State.from_case(case), State.from_case(case)]
    systems = [System(case, s, dt, skin=1e-4) for s in states]
    for system in systems:
        system.forces()
        system.lists.ref[:] = np.inf  # the first step rebuilds the lists inside the loop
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


@pytest.mark.parametrize("friction", [0.0, 0.5])
def test_momentum_conserved_without_walls_and_gravity(friction):
    """The gas_ellipses case (300 colliding ellipses, no walls, no gravity): linear and angular momentum."""
    case = load_case(ROOT / "validation" / "cases" / "gas_ellipses.toml")
    case = dataclasses.replace(case, duration=0.02,
                               contact=dataclasses.replace(case.contact, friction=friction))
    result = run_fast(case)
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


def test_no_body_tunnels_through_a_wall_in_a_1000_body_pour():
    """1000 ellipses thrown down (1 m/s) into a 0.5 m box for 0.03 s: at every sample every centre is inside
    the box and no body is deeper than half its minor semi-axis in a wall."""
    table = lattice(10, 1000, "ellipse", 0.0, 0.5, 0.0)
    for row in table:
        row["vy"] = -1.0
    walls = [{"point": [0.0, 0.0], "normal": [0.0, 1.0]}, {"point": [0.0, 0.0], "normal": [1.0, 0.0]},
             {"point": [0.5, 0.0], "normal": [-1.0, 0.0]}]
    case = case_from_dict({"name": "pour_1000", "duration": 0.03, "output_interval": 1e-3,
                           "contact": {"stiffness": 1e6, "restitution": 0.5, "friction": 0.5}, "walls": walls,
                           "bodies": body_dicts(table)})
    result = run_fast(case)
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
    print(f"{wall_hits} wall contact episodes; deepest wall overlap {worst:.3f} of the minor semi-axis")
    assert wall_hits > 30
    assert worst < 0.5
    assert tr["x"].min() > 0.0 and tr["x"].max() < 0.5 and tr["y"].min() > 0.0
