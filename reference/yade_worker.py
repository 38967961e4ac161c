"""Runs one case in YADE inside Debian's python3: ``python3 -I yade_worker.py SPEC.json OUT.json YADE_PY``.

Standalone on purpose: Debian's python3 has its own numpy and no edem, so this script imports neither and
takes everything from the JSON that reference/yade_engine.py writes (bodies as spheres in their body frame,
the mass and inertia to impose, walls as ``utils.wall`` arguments or, inclined, a fixed level-set box, or,
a segment, one fixed ``utils.facet`` triangle, kn, ks, ζ and friction, the sinks). The one module it imports
from its own folder is free_place (plain Python). It writes the trajectory samples, the contact changes, the
final state and the sinks' exits back as JSON; while it runs, ``PROGRESS_TAG ITER`` on stderr every
``PROGRESS_PERIOD`` wall seconds (the adapter turns them into edem's progress lines). Exit status: 0 done,
``EXIT_NO_YADE`` if YADE cannot be imported, 1 on any other error (traceback on stderr).

Contact parameters come from the materials through YADE's series rule (a zero counts as absent): bodies and
walls carry kn = 2k, ks = 2k_t, cs = 0; a body's cn is 2ζ√(k m) with m its mass and a wall's is 0, so a
body–wall contact gets k, k_t and 2ζ√(k m) exactly. Friction comes from a MatchMaker: tan φ_w on wall w,
tan φ between bodies. A spec with ``per_step`` false (a mass model) runs the PyRunner only every
``sample_steps`` to sample, the bodies' and walls' cn as the spec gives them (its ``cn`` fields). Else,
between bodies the series cn would be wrong: a PyRunner placed after the
InteractionLoop sets each new body–body contact's cn to 2ζ√(k m_i m_j/(m_i + m_j)) and replaces that step's
force with the one the law gives with it. The same PyRunner records which bodies touch and samples states.
"""

import json
import math
import os
import random
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # free_place, beside this file (python3 -I)
from free_place import free_place  # noqa: E402 - plain Python, shared with the pymunk adapter

EXIT_NO_YADE = 3
PROGRESS_TAG = "edem-progress"
PROGRESS_PERIOD = 1.0
"""Wall seconds between the worker's progress reports (a PyRunner on ``realPeriod``: a clock read a step)."""
CLUMP_DISCRETIZATION = 20
"""Grid YADE integrates a clump's own mass and inertia on (``own_mass``); else they are imposed (0: a sum)."""


class Recorder:
    """The per-step PyRunner: fixes new body–body contacts, tracks contacts, samples the states."""

    def __init__(self, sim, spec, bodies, body_of, wall_of):
        self.sim, self.bodies, self.body_of, self.wall_of = sim, bodies, body_of, wall_of
        self.zeta, self.kn = spec["contact"]["zeta"], spec["contact"]["kn"]
        self.contact_mass = spec.get("damping_mass") == "contact"
        self.mass = [b.state.mass for b in bodies]
        self.cn_pairs = {}
        self.interval = spec["sample_interval"]
        self.tol = 1e-12 * max(self.interval, 1.0)
        self.next_t = 0.0
        self.samples, self.events = [], []
        self.pending = ()
        self.prev_t, self.prev_vel, self.prev_contacts = 0.0, self.velocities(), ()
        self.ori0_inv = [b.state.ori.inverse() for b in bodies]
        self.angle0 = [b["angle"] for b in spec["bodies"]]
        self.turn = [0.0] * len(bodies)
        self.raw = [0.0] * len(bodies)
        self.turn_t = [0.0] * len(bodies)
        self.turn_omega = [v[2] for v in self.prev_vel]

    def dashpot(self, mass):
        return 2.0 * self.zeta * math.sqrt(self.kn * mass)

    def velocities(self):
        out = []
        for b in self.bodies:
            v, w = b.state.vel, b.state.angVel
            out.append([v[0], v[1], w[2]])
        return out

    def angle(self, k, t, omega):
        """Body k's angle: its start angle plus the rotation about z since the start, unwrapped."""
        q = self.bodies[k].state.ori * self.ori0_inv[k]
        raw = 2.0 * math.atan2(q[2], q[3])
        guess = 0.5 * (omega + self.turn_omega[k]) * (t - self.turn_t[k])
        self.turn[k] += guess + math.remainder(raw - self.raw[k] - guess, 2.0 * math.pi)
        self.raw[k], self.turn_t[k], self.turn_omega[k] = raw, t, omega
        return self.angle0[k] + self.turn[k]

    def states(self, t, vel):
        out = []
        for k, b in enumerate(self.bodies):
            p = b.state.pos
            out.append([p[0], p[1], self.angle(k, t, vel[k][2])] + vel[k])
        return out

    def step(self):
        """Runs after the InteractionLoop: records the step before (its velocities are the current ones)
        and collects this step's contacts, fixing the new body–body ones (every new one when the damping
        mass is the contact's)."""
        self.record()
        touching = set()
        for inter in self.sim.interactions:  # the real ones
            id1, id2 = inter.id1, inter.id2
            new = inter.iterMadeReal == self.sim.iter
            if id1 in self.wall_of and id2 in self.wall_of:  # a plane across an inclined wall's fixed box
                continue
            if id1 in self.wall_of or id2 in self.wall_of:
                wall, body = (id1, id2) if id1 in self.wall_of else (id2, id1)
                pair = (self.body_of[body], f"wall:{self.wall_of[wall]}")
                touching.add(pair)
                if new and self.contact_mass:
                    self.fix(inter, "{}-{}".format(*pair), self.effective_mass(inter, (body,)))
            else:
                i, j = self.body_of[id1], self.body_of[id2]
                touching.update(((i, f"body:{j}"), (j, f"body:{i}")))
                if new:
                    if self.contact_mass:
                        mass = self.effective_mass(inter, (id1, id2))
                    else:
                        mass = self.mass[i] * self.mass[j] / (self.mass[i] + self.mass[j])
                    self.fix(inter, f"{min(i, j)}-{max(i, j)}", mass)
        self.pending = tuple(sorted(touching))

    def effective_mass(self, inter, ids):
        """The core's contact effective normal mass 1/Σ(1/m + (r × n)²/I) over the bodies ``ids``, r from
        each centre to YADE's contact point."""
        n, p, mobility = inter.geom.normal, inter.geom.contactPoint, 0.0
        for bid in ids:
            state = self.sim.bodies[bid].state
            r = p - state.pos
            mobility += 1.0 / state.mass + (r[0] * n[1] - r[1] * n[0]) ** 2 / state.inertia[2]
        return 1.0 / mobility

    def record(self):
        """Store the contacts of the step just done if they changed, and a trajectory sample when due."""
        t, vel, contacts = self.sim.time, self.velocities(), self.pending
        if contacts != self.prev_contacts:
            self.events.append([self.prev_t, self.prev_vel, self.prev_contacts])
            self.events.append([t, vel, contacts])
        self.prev_t, self.prev_vel, self.prev_contacts = t, vel, contacts
        if t >= self.next_t - self.tol:
            self.samples.append([t, self.states(t, vel)])
            # the first multiple of the interval beyond t, as edem.TrajectoryRecorder computes it
            self.next_t = (math.floor((t + self.tol) / self.interval) + 1.0) * self.interval

    def fix(self, inter, key, mass):
        """Give a new contact the cn of ``mass`` and replace this step's force by the law's with that cn.

        ``cn_pairs[key]``: the pair's cn (translational mass, one value), or every contact's in turn."""
        if self.contact_mass:
            cn = self.dashpot(mass)
            self.cn_pairs.setdefault(key, []).append(cn)
        else:
            cn = self.cn_pairs.setdefault(key, self.dashpot(mass))
        phys, geom, sim = inter.phys, inter.geom, self.sim
        s1, s2 = sim.bodies[inter.id1].state, sim.bodies[inter.id2].state
        n, p = geom.normal, geom.contactPoint
        c1, c2 = p - s1.pos, p - s2.pos
        rel = (s1.vel + s1.angVel.cross(c1)) - (s2.vel + s2.angVel.cross(c2))
        vn = n.dot(rel)
        fn = max(0.0, phys.kn * geom.penetrationDepth + cn * vn)
        shear = (rel - vn * n) * (phys.ks * sim.dt)
        cap = fn * phys.tangensOfFrictionAngle
        if shear.norm() > cap:
            shear = shear * (cap / shear.norm())
        change = fn * n + shear - phys.normalForce - phys.shearForce
        sim.forces.addF(inter.id1, -change)
        sim.forces.addF(inter.id2, change)
        sim.forces.addT(inter.id1, -c1.cross(change))
        sim.forces.addT(inter.id2, c2.cross(change))
        phys.cn, phys.Fv, phys.normalForce, phys.shearForce = cn, cn * vn, fn * n, shear


def build(spec, wrapper, utils, Vector3, Quaternion):
    """Materials, walls and bodies of the case in a fresh scene.

    Returns (sim, bodies, body_of, wall_of, friction, info): one YADE body (sphere or clump) per case body,
    the case body of each member sphere's id, the case wall of each wall's id, the friction MatchMaker's
    entries and what YADE holds for each body."""
    sim = wrapper.Omega()
    sim.reset()
    contact = spec["contact"]
    kn, ks, zeta = 2.0 * contact["kn"], 2.0 * contact["ks"], contact["zeta"]
    body_of, wall_of, bodies, info, wall_mats, friction = {}, {}, [], [], [], []
    for k, wall in enumerate(spec["walls"]):
        mat = sim.materials.append(wrapper.ViscElMat(kn=kn, cn=wall.get("cn", 0.0), ks=ks, cs=0.0,
                                                     frictionAngle=math.atan(wall["friction"])))
        if "facet" in wall:  # a segment: one fixed triangle whose cut by z = 0 is the segment
            wid = sim.bodies.append(utils.facet([Vector3(*v) for v in wall["facet"]], material=mat,
                                                fixed=True))
        elif "levelset" in wall:  # an inclined wall: a fixed level-set box
            wid = sim.bodies.append(level_set_body(wall, mat, wrapper, utils, Vector3, Quaternion, True)[0])
        else:
            x, y = wall["position"]
            wid = sim.bodies.append(utils.wall((x, y, 0.0), axis=wall["axis"], sense=wall["sense"],
                                               material=mat))
        wall_of[wid] = k
        wall_mats.append((mat, math.atan(wall["friction"])))
    for k, body in enumerate(spec["bodies"]):
        mat = wrapper.ViscElMat(kn=kn, cn=0.0, ks=ks, cs=0.0, frictionAngle=math.atan(contact["friction"]),
                                density=body["density"])
        mat_id = sim.materials.append(mat)
        friction += [(wall_mat, mat_id, angle) for wall_mat, angle in wall_mats]
        x0, y0 = body["position"]
        c, s = math.cos(body["angle"]), math.sin(body["angle"])
        held = {}
        if "levelset" in body:
            b, held = level_set_body(body, mat, wrapper, utils, Vector3, Quaternion)
            members = [sim.bodies.append(b)]
        else:
            spheres = [utils.sphere((x0 + c * u - s * v, y0 + s * u + c * v, 0.0), r, material=mat)
                       for u, v, r in body["spheres"]]
            if len(spheres) == 1:
                members = [sim.bodies.append(spheres[0])]
                b = sim.bodies[members[0]]
                b.state.ori = Quaternion(Vector3(0.0, 0.0, 1.0), body["angle"])
            else:
                disc = CLUMP_DISCRETIZATION if spec["own_mass"] else 0
                cid, members = sim.bodies.appendClumped(spheres, discretization=disc)
                b = sim.bodies[cid]
        if not spec["own_mass"]:
            b.state.mass = body["mass"]
            b.state.inertia = Vector3(body["inertia"], body["inertia"], body["inertia"])
        mat.cn = body.get("cn", 2.0 * zeta * math.sqrt(contact["kn"] * b.state.mass))
        b.state.blockedDOFs = "zXY"
        vx, vy = body["velocity"]
        spin = body["spin"]
        b.state.vel = Vector3(vx, vy, 0.0)
        b.state.angVel = Vector3(0.0, 0.0, spin)
        for mid in members:
            body_of[mid] = k
            m = sim.bodies[mid].state
            rx, ry = m.pos[0] - b.state.pos[0], m.pos[1] - b.state.pos[1]
            m.vel = Vector3(vx - spin * ry, vy + spin * rx, 0.0)
            m.angVel = Vector3(0.0, 0.0, spin)
        bodies.append(b)
        info.append({"mass": b.state.mass, "inertia": list(b.state.inertia), "members": len(members),
                     "centroid_offset": [b.state.pos[0] - x0, b.state.pos[1] - y0],
                     "material": {"kn": mat.kn, "cn": mat.cn, "ks": mat.ks, "cs": mat.cs,
                                  "frictionAngle": mat.frictionAngle}, **held})
    return sim, bodies, body_of, wall_of, friction, info


class SinkRunner:
    """The PyRunner after NewtonIntegrator when the case has sinks: every ``sink_period`` steps, a body whose
    centre is in a sink's region is recorded (t at the end of the step, its case index, its mass) and
    parked at rest where it left (all DOFs blocked, its members' mask 0 so that the collider pairs them
    with nothing, their interactions erased); with a reinsert region it is put back at rest at a free
    place (free_place), its clump members moved with it, or tried again every later step."""

    def __init__(self, sim, spec, bodies, body_of, collider, Vector3):
        self.sim, self.bodies, self.collider, self.Vector3 = sim, bodies, collider, Vector3
        self.members = [[] for _ in bodies]
        for mid, k in sorted(body_of.items()):
            self.members[k].append(mid)
        self.masks = [[sim.bodies[m].mask for m in group] for group in self.members]
        self.reach = [b["reach"] for b in spec["bodies"]]
        self.sinks, self.walls, self.tries = spec["sinks"], spec["free_walls"], spec["tries"]
        self.rng = random.Random(spec["seed"])
        self.active = [True] * len(bodies)
        self.rows, self.waiting = [], []

    def step(self):
        t = self.sim.time + self.sim.dt  # O.time advances after the engines
        for k, sink in enumerate(self.sinks):
            x0, y0, x1, y1 = sink["region"]
            for i, b in enumerate(self.bodies):
                p = b.state.pos
                if self.active[i] and x0 <= p[0] <= x1 and y0 <= p[1] <= y1:
                    self.rows.append([t, i, b.state.mass])
                    self.park(i)
                    if sink["reinsert_region"] is not None:
                        self.waiting.append((i, k))
        self.waiting = [(i, k) for i, k in self.waiting if not self.reinsert(i, k)]

    def rest(self, i):
        zero = self.Vector3(0.0, 0.0, 0.0)
        for state in [self.bodies[i].state] + [self.sim.bodies[m].state for m in self.members[i]]:
            state.vel, state.angVel = zero, zero

    def park(self, i):
        self.active[i] = False
        self.rest(i)
        self.bodies[i].state.blockedDOFs = "xyzXYZ"
        for m in self.members[i]:
            member = self.sim.bodies[m]
            member.mask = 0
            for inter in member.intrs():
                self.sim.interactions.erase(inter.id1, inter.id2)

    def reinsert(self, i, k):
        x0, y0, x1, y1 = self.sinks[k]["reinsert_region"]
        reach = self.reach[i] + max(self.reach)  # only the bodies that can meet the region matter
        others = []
        for j, body in enumerate(self.bodies):
            p = body.state.pos
            if self.active[j] and x0 - reach < p[0] < x1 + reach and y0 - reach < p[1] < y1 + reach:
                others.append((p[0], p[1], self.reach[j]))
        place = free_place(self.rng, self.sinks[k]["reinsert_region"], self.reach[i], self.walls, others,
                           self.tries)
        if place is None:
            return False
        b = self.bodies[i]
        shift = self.Vector3(place[0], place[1], 0.0) - b.state.pos
        for m, mask in zip(self.members[i], self.masks[i], strict=True):
            member = self.sim.bodies[m]
            if member.id != b.id:  # a clump's members, which NewtonIntegrator would move only next step
                member.state.pos = member.state.pos + shift
            member.mask = mask
        b.state.pos = b.state.pos + shift
        b.state.blockedDOFs = "zXY"
        self.rest(i)
        self.active[i] = True
        self.collider.doSort = True
        return True


def level_set_body(body, mat, wrapper, utils, Vector3, Quaternion, fixed=False):
    """A z-invariant 2D LevelSet body (``fixed``: not dynamic) from the grid and signed-distance field in
    ``body["levelset"]``, at its position and angle, and what the grid alone gives (area = volume / thickness
    of one step, I_zz per density, ∫r² dA, centroid in the body frame)."""
    from yade.minieigenHP import Vector3i

    ls = body["levelset"]
    grid = wrapper.RegularGrid(min=Vector3(*ls["min"]), nGP=Vector3i(*ls["n"]), spacing=ls["spacing"])
    shape = wrapper.LevelSet(twoD=True, lsGrid=grid, distField=ls["field"], nSurfNodes=ls["nodes"],
                             nodesPath=2)
    b = wrapper.Body()
    b.shape = shape
    volume, inertia = shape.volume(), shape.inertia()
    x0, y0 = body["position"]
    utils._commonBodySetup(b, volume, inertia, material=mat, pos=Vector3(x0, y0, 0.0), fixed=fixed)
    b.aspherical = True
    b.state.ori = b.state.refOri = Quaternion(Vector3(0.0, 0.0, 1.0), body["angle"])
    thickness = ls["spacing"]
    return b, {"surface_nodes": len(shape.surfNodes), "grid_area": volume / thickness,
               "grid_polar_moment": inertia[2] / thickness, "grid_centre": list(shape.center())[:2]}


def simulate(spec, yade, wrapper, utils, Vector3, Quaternion):
    sim, bodies, body_of, wall_of, friction, info = build(spec, wrapper, utils, Vector3, Quaternion)
    rec = Recorder(sim, spec, bodies, body_of, wall_of)
    import __main__

    if spec.get("per_step", True):
        __main__.edem_yade_step, hook_period = rec.step, 1
    else:  # samples only, every sample interval: the materials' cn stand (no contacts tracked or fixed)
        __main__.edem_yade_step, hook_period = rec.record, spec["sample_steps"]
    gx, gy = spec["gravity"]
    angle = wrapper.MatchMaker(matches=friction, algo="val", val=math.atan(spec["contact"]["friction"]))
    if spec.get("model") == "levelset":  # LS-DEM needs a collider without a Verlet distance
        collider = wrapper.InsertionSortCollider([wrapper.Bo1_LevelSet_Aabb(), wrapper.Bo1_Wall_Aabb()],
                                                 verletDist=0.0)
        geometry = [wrapper.Ig2_LevelSet_LevelSet_ScGeom(), wrapper.Ig2_Wall_LevelSet_ScGeom()]
    else:
        collider = wrapper.InsertionSortCollider([wrapper.Bo1_Sphere_Aabb(), wrapper.Bo1_Wall_Aabb(),
                                                  wrapper.Bo1_Facet_Aabb()])
        geometry = [wrapper.Ig2_Sphere_Sphere_ScGeom(), wrapper.Ig2_Wall_Sphere_ScGeom(),
                    wrapper.Ig2_Facet_Sphere_ScGeom()]
    engines = [
        wrapper.ForceResetter(),
        collider,
        wrapper.InteractionLoop(geometry, [wrapper.Ip2_ViscElMat_ViscElMat_ViscElPhys(frictAngle=angle)],
                                [wrapper.Law2_ScGeom_ViscElPhys_Basic()]),
        wrapper.PyRunner(command="edem_yade_step()", iterPeriod=hook_period, initRun=True),
        wrapper.NewtonIntegrator(damping=0.0, gravity=Vector3(gx, gy, 0.0)),
    ]
    sinks = None
    if spec.get("sinks"):
        sinks = SinkRunner(sim, spec, bodies, body_of, collider, Vector3)
        __main__.edem_yade_sinks = sinks.step
        engines.append(wrapper.PyRunner(command="edem_yade_sinks()", iterPeriod=spec.get("sink_period", 1),
                                        initRun=True))
    if spec["extra_engine"]:
        engines.append(getattr(wrapper, spec["extra_engine"])())
    __main__.edem_yade_progress = lambda: print(f"{PROGRESS_TAG} {sim.iter}", file=sys.stderr, flush=True)
    engines.append(wrapper.PyRunner(command="edem_yade_progress()", realPeriod=PROGRESS_PERIOD))
    sim.engines = engines
    sim.dt = spec["dt"]
    steps = spec["steps"]
    start, cpu = time.perf_counter(), time.process_time()
    sim.run(steps, True)
    run_s, run_cpu_s = time.perf_counter() - start, time.process_time() - cpu
    if sim.iter != steps:
        raise RuntimeError(f"YADE stopped at iteration {sim.iter} of {steps} (its message is above)")
    rec.record()
    initial = [[b["velocity"][0], b["velocity"][1], b["spin"]] for b in spec["bodies"]]
    return {"yade_version": yade.config.version, "dt": sim.dt, "steps": sim.iter, "time": sim.time,
            "run_s": run_s, "run_cpu_s": run_cpu_s, "samples": rec.samples, "events": rec.events,
            "initial_velocities": initial,
            "final": rec.states(sim.time, rec.velocities()), "bodies": info, "cn_pairs": rec.cn_pairs,
            "outflow": sinks.rows if sinks else []}


def main(argv):
    spec_path, out_path, yade_py = argv[1:4]
    with open(spec_path) as fh:
        spec = json.load(fh)
    sys.path.insert(0, yade_py)
    try:
        import yade
        from yade import utils, wrapper
        from yade.minieigenHP import Quaternion, Vector3
    except Exception as exc:
        print(f"cannot import yade from {yade_py}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_NO_YADE
    result = simulate(spec, yade, wrapper, utils, Vector3, Quaternion)
    with open(out_path, "w") as fh:
        json.dump(result, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
