"""Times YADE on a bench scene: ``python3 -I yade_bench_worker.py SCENE.json RESULT.json YADE_PY KIND``.

Runs inside Debian's own python3 with the caller's OMP_NUM_THREADS (YADE's OpenMP threads); imports neither
edem nor numpy and reads everything from the scene that validation/bench.py writes: bodies (semi-axes,
centre, angle, velocity, spin, true 2D mass and moment of inertia), walls, contact law, dt, warm-up and
timed steps, the clumps' re-settling time and its cache file. ``KIND`` is ``circle`` (one sphere per
body) or ``clump`` (each ellipse as the inscribed-circle clump of CLUMP_SPHERES spheres of docs/theory.md:
centres evenly on [−c, c], c = (a² − b²)/a, radii b·√(1 − x²/(a² − b²))).

Contact law: ``ViscElMat`` with absolute kn, ks, cn (YADE combines two materials' values in series), so the
bodies' kn = 2 k_n, ks = 2 k_t, and cn_i = 2ζ√(2 k_n m_i) gives the core's dashpot 2ζ√(k_n m*) between
equal masses; the walls' cn is sized so that a body of the mean mass gets 2ζ√(k_n m) on a wall. Friction
tan φ = μ everywhere. Every body (sphere or clump) is kept in the plane (blockedDOFs "zXY") and carries the
true 2D mass and inertia. No Python runs inside the timed loop.

The bodies start at rest. The clumps lie inside the ellipses they stand for, so in the ellipse bed they
hardly touch: before the warm-up they re-settle (from rest) for ``scene["resettle"]`` seconds (0 in the
pour, which starts on a loose lattice) with YADE's numerical damping RESETTLE_DAMPING (≈ 0.06 s brings them
from 0.3 to 3.6 contacts per body), which is switched off again for the timing. The re-settled state (every
body's and clump member's position, orientation, velocity and spin) is written to
``scene["resettle_cache"]`` (None: no cache) whole or not at all, and a later run with the same cache file
(the other thread counts, another bench) starts from it, unless it is not whole; ``resettle_s`` is the time
the re-settling took, outside ``setup_s``. Then, if the scene's bodies move (the flow), every body gets the
scene's velocity and spin (:func:`set_motion`; for clumps after their re-settling, on its positions), and
``moving_*``, ``mean_speed_*``, ``kinetic_j_*`` (:func:`motion`) report how much the bodies move at the
first and the last timed step.

The timed steps are measured in process CPU time (the machine may be shared) and in wall time, the end
polled every POLL s (``O.run(n, True)`` waits in steps of 40 ms, too coarse for a short run's wall time).
Exit status: 0 done, EXIT_NO_YADE if YADE cannot be imported, 1 on any other error.
"""

import json
import math
import os
import resource
import sys
import time

EXIT_NO_YADE = 3
CLUMP_SPHERES = 5
RESETTLE_DAMPING = 0.3
POLL = 1e-3


def clump_spheres(a, b, n=CLUMP_SPHERES):
    """(x, r) of the inscribed-circle clump of an ellipse in its body frame (a circle when a == b)."""
    if a <= b * (1.0 + 1e-12):
        return [(0.0, a)]
    c = (a * a - b * b) / a
    xs = [-c + 2.0 * c * k / (n - 1) for k in range(n)]
    return [(x, b * math.sqrt(max(0.0, 1.0 - x * x / (a * a - b * b)))) for x in xs]


def build(scene, kind, wrapper, utils, Vector3):
    """Materials, walls and bodies of the scene (at rest) in YADE's Omega: (sim, body of each sphere id, wall
    ids, the id of each body's sphere or clump)."""
    sim = wrapper.Omega()
    sim.reset()
    contact = scene["contact"]
    k, kt, zeta, tan_phi = contact["kn"], contact["ks"], contact["zeta"], contact["friction"]
    bodies = scene["bodies"]
    mean_mass = sum(bodies["mass"]) / len(bodies["mass"])
    c_wall = 2.0 * zeta * math.sqrt(k * mean_mass) / (1.0 - 1.0 / math.sqrt(2.0))
    wall_mat = sim.materials.append(wrapper.ViscElMat(kn=2.0 * k, ks=2.0 * kt, cn=c_wall, cs=0.0,
                                                      frictionAngle=math.atan(tan_phi)))
    walls = set()
    for wall in scene["walls"]:
        nx, ny = wall["normal"]
        axis = 0 if abs(nx) > abs(ny) else 1
        sense = 1 if (nx if axis == 0 else ny) > 0 else -1
        x, y = wall["point"]
        walls.add(sim.bodies.append(utils.wall((x, y, 0.0), axis=axis, sense=sense, material=wall_mat)))
    owner, handles = {}, []
    for i in range(len(bodies["a"])):
        a, b, mass = bodies["a"][i], bodies["b"][i], bodies["mass"][i]
        x0, y0, angle = bodies["x"][i], bodies["y"][i], bodies["angle"][i]
        mat = sim.materials.append(wrapper.ViscElMat(kn=2.0 * k, ks=2.0 * kt, cs=0.0,
                                                     cn=2.0 * zeta * math.sqrt(2.0 * k * mass),
                                                     frictionAngle=math.atan(tan_phi)))
        members = clump_spheres(a, b) if kind == "clump" else [(0.0, math.sqrt(a * b))]
        c, s = math.cos(angle), math.sin(angle)
        spheres = [utils.sphere((x0 + c * u, y0 + s * u, 0.0), r, material=mat) for u, r in members]
        if len(spheres) == 1:
            ids = [sim.bodies.append(spheres[0])]
            body = sim.bodies[ids[0]]
        else:
            cid, ids = sim.bodies.appendClumped(spheres)
            body = sim.bodies[cid]
        body.state.mass = mass
        body.state.inertia = Vector3(bodies["inertia"][i], bodies["inertia"][i], bodies["inertia"][i])
        body.state.blockedDOFs = "zXY"
        for sid in ids:
            owner[sid] = i
        handles.append(body.id)
    gx, gy = scene["gravity"]
    sim.engines = [
        wrapper.ForceResetter(),
        wrapper.InsertionSortCollider([wrapper.Bo1_Sphere_Aabb(), wrapper.Bo1_Wall_Aabb()]),
        wrapper.InteractionLoop([wrapper.Ig2_Sphere_Sphere_ScGeom(), wrapper.Ig2_Wall_Sphere_ScGeom()],
                                [wrapper.Ip2_ViscElMat_ViscElMat_ViscElPhys()],
                                [wrapper.Law2_ScGeom_ViscElPhys_Basic()]),
        wrapper.NewtonIntegrator(damping=0.0, gravity=Vector3(gx, gy, 0.0)),
    ]
    sim.dt = scene["dt"]
    return sim, owner, walls, handles


def set_motion(sim, handles, owner, scene, Vector3):
    """Every body's velocity and spin as the scene gives them (a clump's members' too, as Clump::moveMembers
    would set them; the angular momentum too, which YADE's aspherical integrator would use)."""
    bodies = scene["bodies"]
    for i, bid in enumerate(handles):
        vx, vy, omega = bodies["vx"][i], bodies["vy"][i], bodies["omega"][i]
        state = sim.bodies[bid].state
        state.vel, state.angVel = Vector3(vx, vy, 0.0), Vector3(0.0, 0.0, omega)
        state.angMom = Vector3(0.0, 0.0, bodies["inertia"][i] * omega)
    for sid, i in owner.items():
        if sid != handles[i]:
            vx, vy, omega = bodies["vx"][i], bodies["vy"][i], bodies["omega"][i]
            centre, member = sim.bodies[handles[i]].state.pos, sim.bodies[sid].state
            dx, dy = member.pos[0] - centre[0], member.pos[1] - centre[1]
            member.vel = Vector3(vx - omega * dy, vy + omega * dx, 0.0)
            member.angVel = Vector3(0.0, 0.0, omega)


def motion(sim, handles, scene, when):
    """``moving_WHEN`` (the fraction of bodies faster than ``scene["fast"]``), ``mean_speed_WHEN`` (m/s) and
    ``kinetic_j_WHEN`` (J, translation and rotation in the plane, the true 2D mass and inertia)."""
    bodies, moving, speeds, kinetic = scene["bodies"], 0, 0.0, 0.0
    for i, bid in enumerate(handles):
        state = sim.bodies[bid].state
        speed = math.hypot(state.vel[0], state.vel[1])
        moving += speed > scene["fast"]
        speeds += speed
        kinetic += 0.5 * (bodies["mass"][i] * speed * speed + bodies["inertia"][i] * state.angVel[2] ** 2)
    n = len(handles)
    return {f"moving_{when}": moving / n, f"mean_speed_{when}": speeds / n, f"kinetic_j_{when}": kinetic}


def resettle(sim, steps, cache, Vector3, Quaternion):
    """Re-settle ``steps`` steps with numerical damping, or load the state a run before left in ``cache``;
    (seconds the re-settling took, whether it came from the cache)."""
    if not steps:
        return 0.0, False
    saved = _cached(cache, len(sim.bodies))
    if saved is not None:
        for body, (pos, axis, angle, vel, spin) in zip(sim.bodies, saved["states"], strict=True):
            body.state.pos, body.state.vel, body.state.angVel = Vector3(*pos), Vector3(*vel), Vector3(*spin)
            body.state.ori = Quaternion(Vector3(*axis), angle)
        return saved["seconds"], True
    start = time.perf_counter()
    sim.engines[-1].damping = RESETTLE_DAMPING
    sim.run(steps, True)
    sim.engines[-1].damping = 0.0
    seconds = time.perf_counter() - start
    if cache:
        states = []
        for body in sim.bodies:
            axis, angle = body.state.ori.toAxisAngle()
            states.append([list(body.state.pos), list(axis), float(angle), list(body.state.vel),
                           list(body.state.angVel)])
        _store(cache, {"seconds": seconds, "steps": steps, "states": states})
    return seconds, False


def _cached(cache, bodies):
    """The re-settled state in ``cache`` if it is whole (a state for each of the ``bodies``), else None (no
    cache, none yet, or a truncated or unreadable file: it is computed again)."""
    if not cache:
        return None
    try:
        with open(cache) as fh:
            saved = json.load(fh)
        whole = len(saved["states"]) == bodies and all(len(state) == 5 for state in saved["states"])
        return saved if whole and isinstance(saved["seconds"], (int, float)) else None
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _store(cache, saved):
    """Write ``saved`` to ``cache`` whole or not at all: to a temporary name of this process in the same
    folder, renamed into place (concurrent benches share the folder); one that cannot be written is left
    out, with a line on stderr."""
    temporary = f"{cache}.tmp-{os.getpid()}"
    try:
        with open(temporary, "w") as fh:
            json.dump(saved, fh)
        os.replace(temporary, cache)
    except OSError as exc:
        print(f"re-settled state not cached in {cache}: {exc}", file=sys.stderr)
    finally:
        if os.path.exists(temporary):
            os.remove(temporary)


def contacts_per_body(sim, owner, walls, n):
    """(2 × body–body contacts + body–wall contacts)/N, a clump's member contacts counted once per pair."""
    pairs = set()
    for inter in sim.interactions:
        if not inter.isReal:
            continue
        ends = [("wall", i) if i in walls else ("body", owner[i]) for i in (inter.id1, inter.id2)]
        if ends[0] != ends[1]:
            pairs.add(tuple(sorted(ends)))
    return sum(2 if kinds[0][0] == kinds[1][0] == "body" else 1 for kinds in pairs) / n


def main(argv):
    start = time.perf_counter()
    scene_path, out_path, yade_py, kind = argv[1:5]
    with open(scene_path) as fh:
        scene = json.load(fh)
    sys.path.insert(0, yade_py)
    try:
        import yade
        from yade import utils, wrapper
        from yade.minieigenHP import Quaternion, Vector3
    except Exception as exc:
        print(f"cannot import yade from {yade_py}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_NO_YADE
    sim, owner, walls, handles = build(scene, kind, wrapper, utils, Vector3)
    n = len(scene["bodies"]["a"])
    steps = round(scene["resettle"] / scene["dt"]) if kind == "clump" else 0
    resettle_s, cached = resettle(sim, steps, scene["resettle_cache"], Vector3, Quaternion)
    bodies = scene["bodies"]
    moving = any(v != 0.0 for key in ("vx", "vy", "omega") for v in bodies[key])
    if moving:  # the flow: the core's velocities and spins, on the re-settled bodies for clumps
        set_motion(sim, handles, owner, scene, Vector3)
    sim.run(scene["warmup"], True)
    setup = time.perf_counter() - start - (0.0 if cached else resettle_s)
    start_motion = motion(sim, handles, scene, "start")
    t0, c0, start_iter = time.perf_counter(), time.process_time(), sim.iter
    sim.run(scene["steps"])
    while sim.running:
        time.sleep(POLL)
    timed, cpu = time.perf_counter() - t0, time.process_time() - c0
    assert sim.iter == start_iter + scene["steps"], (sim.iter, start_iter)
    result = {"setup_s": setup, "wall_s": timed, "cpu_s": cpu, "steps": scene["steps"], "n": n,
              "resettle_steps": steps, "resettle_s": resettle_s, "resettle_cached": cached,
              "walls": len(walls), "threads_used": sim.numThreads,
              "contacts_per_body": contacts_per_body(sim, owner, walls, n),
              "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
              "version": f"YADE {yade.config.version}", "spheres": len(owner), **start_motion,
              **motion(sim, handles, scene, "end")}
    with open(out_path, "w") as fh:
        json.dump(result, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
