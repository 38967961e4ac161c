"""Times YADE on the bench's bed: ``python3 -I yade_bench_worker.py SCENE.json RESULT.json YADE_PY KIND``.

Runs inside Debian's own python3 (OMP_NUM_THREADS=1 set by the caller); imports neither edem nor numpy and
reads everything from the scene that validation/bench.py writes: bodies (semi-axes, centre, angle, true 2D
mass and moment of inertia), walls, contact law, dt, warm-up and timed steps. ``KIND`` is ``circle`` (one
sphere per body) or ``clump`` (each ellipse as the inscribed-circle clump of CLUMP_SPHERES spheres of
docs/theory.md: centres evenly on [−c, c], c = (a² − b²)/a, radii b·√(1 − x²/(a² − b²))).

Contact law: ``ViscElMat`` with absolute kn, ks, cn (YADE combines two materials' values in series), so the
bodies' kn = 2 k_n, ks = 2 k_t, and cn_i = 2ζ√(2 k_n m_i) gives the core's dashpot 2ζ√(k_n m*) between
equal masses; the walls' cn is sized so that a body of the mean mass gets 2ζ√(k_n m) on a wall. Friction
tan φ = μ everywhere. Every body (sphere or clump) is kept in the plane (blockedDOFs "zXY") and carries the
true 2D mass and inertia. No Python runs inside the timed loop.

The clumps lie inside the ellipses they stand for, so in the ellipse bed they hardly touch: before the
warm-up they re-settle for ``scene["resettle"]`` seconds with YADE's numerical damping RESETTLE_DAMPING
(≈ 0.06 s brings them from 0.3 to 3.6 contacts per body), which is switched off again for the timing.
The timed steps are measured in process CPU time (the machine may be shared) and in wall time.
Exit status: 0 done, EXIT_NO_YADE if YADE cannot be imported, 1 on any other error.
"""

import json
import math
import resource
import sys
import time

EXIT_NO_YADE = 3
CLUMP_SPHERES = 5
RESETTLE_DAMPING = 0.3


def clump_spheres(a, b, n=CLUMP_SPHERES):
    """(x, r) of the inscribed-circle clump of an ellipse in its body frame (a circle when a == b)."""
    if a <= b * (1.0 + 1e-12):
        return [(0.0, a)]
    c = (a * a - b * b) / a
    xs = [-c + 2.0 * c * k / (n - 1) for k in range(n)]
    return [(x, b * math.sqrt(max(0.0, 1.0 - x * x / (a * a - b * b)))) for x in xs]


def build(scene, kind, wrapper, utils, Vector3):
    """Materials, walls and bodies of the scene in YADE's Omega: (sim, body of each sphere id, wall ids)."""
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
    owner = {}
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
    return sim, owner, walls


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
        from yade.minieigenHP import Vector3
    except Exception as exc:
        print(f"cannot import yade from {yade_py}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_NO_YADE
    sim, owner, walls = build(scene, kind, wrapper, utils, Vector3)
    n = len(scene["bodies"]["a"])
    resettle = round(scene["resettle"] / scene["dt"]) if kind == "clump" else 0
    if resettle:
        sim.engines[-1].damping = RESETTLE_DAMPING
        sim.run(resettle, True)
        sim.engines[-1].damping = 0.0
    sim.run(scene["warmup"], True)
    setup = time.perf_counter() - start
    t0, c0 = time.perf_counter(), time.process_time()
    sim.run(scene["steps"], True)
    timed, cpu = time.perf_counter() - t0, time.process_time() - c0
    result = {"setup_s": setup, "wall_s": timed, "timed_s": cpu, "steps": scene["steps"], "n": n,
              "resettle_steps": resettle,
              "contacts_per_body": contacts_per_body(sim, owner, walls, n),
              "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
              "version": f"YADE {yade.config.version}", "spheres": len(owner)}
    with open(out_path, "w") as fh:
        json.dump(result, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
