"""YADE as a reference engine: "yade-circle" and "yade-clump:n", spheres held in the x-y plane.

* ``run_circle``: every body is one sphere, a circle as itself and an ellipse or a rectangle as the circle of
  equal area (radius √(ab), √(4ab/π)): the shape-blind baseline.
* ``run_clump``: a circle is one sphere; an ellipse a clump of n inscribed spheres, centres evenly on
  [−c, c] along the major axis with c = (a² − b²)/a and radii b·√(1 − x²/(a² − b²)); a rectangle a clump of
  equal spheres of radius r = min(L/n, S) (L, S the half-long and half-short sides), n columns along the long
  side and ⌈S/r⌉ rows, centres evenly on [−(L − r), L − r] × [−(S − r), S − r] (so the clump touches all four
  sides; rows overlap rather than leave gaps).

Walls: an axis-aligned infinite wall is a ``utils.wall``; a segment wall (any angle) one fixed
``utils.facet`` triangle (:func:`segment_facet`); other walls are refused. Sinks run in the worker, a PyRunner
every step; their exits come back as ``RunResult.outflow`` (docs/engines.md, "Segment walls and sinks").

YADE runs in Debian's own python3 with its yade-double/py on ``sys.path`` (never the ``yade`` launcher, which
opens network servers), in a subprocess with OMP_NUM_THREADS=1: :mod:`edem_reference.yade_worker` reads the
case as JSON and writes its results as JSON in a temporary folder. Masses and moments of inertia are the true
2D body's (``own_mass=True`` keeps YADE's); kn, ks are the case's, cs = 0, and each contact's cn = 2ζ√(kn m*)
is sized from the translational masses, ζ = ``damping_ratio(e)``. docs/engines/yade.md maps every field.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np

from edem import (
    CIRCLE,
    ELLIPSE,
    OVERLAP_TOLERANCE,
    SINK_SEED,
    SINK_TRIES,
    EngineFailure,
    EngineMissing,
    EngineRefusal,
    ImpactRecorder,
    Progress,
    RunResult,
    SimulationBlowUp,
    TrajectoryRecorder,
    bounding_circle_pairs,
    damping_ratio,
    engine_label,
    final_states,
    run_dt,
    run_steps,
    temporary,
)

from .free_place import sink_tables, wall_clearance, wall_tuples
from .processes import run_child
from .yade_worker import EXIT_NO_YADE, PROGRESS_TAG

DEBIAN_PYTHON = "/usr/bin/python3"
YADE_PY = "/usr/lib/x86_64-linux-gnu/yade-double/py"
INSTALL = "apt-get update && apt-get install -y yade (as root)"
WORKER = Path(__file__).with_name("yade_worker.py")
DEFAULT_TIMEOUT = 900.0
"""Seconds a run may take before it is killed and reported as an EngineFailure."""
ERROR_LINES = 12
"""Last lines of YADE's stderr (blank and caret-marker lines left out) carried in an EngineFailure."""
SINK_PERIOD = 10
"""Steps between the sinks' checks above PER_STEP_MAX_BODIES bodies: the check is a Python loop over every
body (≈ 0.4 µs per body: 1.3 ms per step for the 3300-grain silo, several times YADE's step), so a mass
model checks every 10 steps; an exit's t is then late by up to 10 steps (1e-4 s in the silo, against
windows of 0.02–0.06 s: no bias in a rate)."""
PER_STEP_MAX_BODIES = 16
"""Largest case the worker tracks contacts in and fixes each new contact's cn in, with a Python hook every
step; above it (the mass models) the hook costs many times YADE's own step (docs/engines/yade.md, "Mass
models: no per-step hook": 688 against 35.5 µs per step for 120 circles), so the worker only samples and
the materials carry the dashpots (:func:`material_dashpots`)."""


def circle_spheres(body) -> list[tuple[float, float, float]]:
    """The body as one sphere (u, v, r) in its body frame: its circle of equal area."""
    return [(0.0, 0.0, math.sqrt(body.shape.area / math.pi))]


def ellipse_spheres(a: float, b: float, n: int) -> list[tuple[float, float, float]]:
    """n inscribed spheres (u, v, r) of an ellipse in its body frame, along its major axis."""
    big, small = max(a, b), min(a, b)
    if n == 1 or big == small:
        spheres = [(0.0, 0.0, small)]
    else:
        c = (big * big - small * small) / big
        xs = [-c + 2.0 * c * i / (n - 1) for i in range(n)]
        focal = big * big - small * small
        spheres = [(x, 0.0, small * math.sqrt(max(0.0, 1.0 - x * x / focal))) for x in xs]
    return spheres if a >= b else [(0.0, u, r) for u, _, r in spheres]


def rectangle_grid(a: float, b: float, n: int) -> tuple[float, int]:
    """(sphere radius, rows) of the grid of :func:`rectangle_spheres`: n columns along the long side."""
    r = min(max(a, b) / n, min(a, b))
    return r, max(1, math.ceil(min(a, b) / r - 1e-9))


def rectangle_spheres(a: float, b: float, n: int) -> list[tuple[float, float, float]]:
    """A grid of equal spheres (u, v, r) filling a 2a × 2b rectangle, n columns along its long side."""
    big, small = max(a, b), min(a, b)
    r, rows = rectangle_grid(a, b, n)

    def centres(half: float, count: int) -> list[float]:
        reach = half - r
        return [0.0] if count == 1 else [-reach + 2.0 * reach * i / (count - 1) for i in range(count)]

    grid = [(x, y, r) for x in centres(big, n) for y in centres(small, rows)]
    return grid if a >= b else [(y, x, r) for x, y, r in grid]


def clump_spheres(body, n: int) -> list[tuple[float, float, float]]:
    s = body.shape
    if s.code == CIRCLE:
        return [(0.0, 0.0, s.a)]
    if s.code == ELLIPSE:
        return ellipse_spheres(s.a, s.b, n)
    return rectangle_spheres(s.a, s.b, n)


def sphere_count(shape, n: int) -> int:
    """How many spheres :func:`clump_spheres` makes of a body of ``shape`` (the run budget's count of it,
    without building them): 1 for a circle, n for an ellipse (1 if it is round), n columns × the rows of
    :func:`rectangle_grid` for a rectangle."""
    if shape.code == CIRCLE or (shape.code == ELLIPSE and (n == 1 or shape.a == shape.b)):
        return 1
    return n if shape.code == ELLIPSE else n * rectangle_grid(shape.a, shape.b, n)[1]


FACET_HEIGHT = 4.0
"""A segment facet's reach out of the plane, ± this many times the largest body reach (segment_facet)."""


def segment_facet(wall, height: float) -> dict:
    """A segment wall as one fixed ``utils.facet`` triangle: vertices (A, z = +H), (A, z = −H), (B, z = 0).

    Its cut by the plane z = 0, where the sphere centres stay, is exactly AB; Ig2_Facet_Sphere_ScGeom acts
    on a centre that projects inside the triangle through the face (both sides), else through the nearest
    edge or vertex: beyond A the vertical edge through A, beyond B the vertex B, so both ends are rounded
    (radius 0) like the core's. One triangle has no internal edge in the plane (a rectangle of two would have
    its diagonal crossing z = 0: a second contact there). H only has to keep the triangle non-degenerate."""
    (x0, y0), (x1, y1) = wall.point, wall.end
    return {"facet": [[x0, y0, height], [x0, y0, -height], [x1, y1, 0.0]],
            "segment": [list(wall.point), list(wall.end)]}


def wall_arguments(k: int, wall, height: float | None = None) -> dict:
    """``utils.wall`` position, axis and sense for an axis-aligned case wall, a segment's facet
    (:func:`segment_facet`, ``height`` its H, required then); EngineRefusal for any other."""
    if wall.is_segment:
        if height is None:
            raise ValueError(f"wall {k} is a segment: its facet needs a height")
        return segment_facet(wall, height)
    nx, ny = wall.normal
    for axis, (along, across) in enumerate(((nx, ny), (ny, nx))):
        if abs(across) < 1e-12 and abs(abs(along) - 1.0) < 1e-12:
            return {"position": list(wall.point), "axis": axis, "sense": 1 if along > 0 else -1}
    raise EngineRefusal(f"wall {k} (point {wall.point}, normal {wall.normal}) is not axis-aligned: YADE's "
                        "utils.wall is a plane normal to x, y or z (give it the normal (±1, 0) or (0, ±1))")


def check_overlaps(case, spheres: list[list[tuple[float, float, float]]]) -> None:
    """EngineRefusal if a body's spheres start deeper in a wall or in another body's than the case allows."""
    placed = []
    for body, group in zip(case.bodies, spheres, strict=True):
        c, s = math.cos(body.angle), math.sin(body.angle)
        x, y = body.position
        placed.append([(x + c * u - s * v, y + s * u + c * v, r) for u, v, r in group])
    walls = wall_tuples(case)
    for k, body in enumerate(case.bodies):
        tol = OVERLAP_TOLERANCE * min(body.shape.a, body.shape.b)
        for w, wall in enumerate(walls):
            depth = max(r - wall_clearance(x, y, wall) for x, y, r in placed[k])
            if depth > tol:
                raise EngineRefusal(f"body {k}'s spheres start {depth:.3g} m inside wall {w} (the core's "
                                    f"{body.shape.kind} does not; tolerance {tol:.3g} m)")
    for i, j in bounding_circle_pairs(case.bodies):
        si, sj = case.bodies[i].shape, case.bodies[j].shape
        tol = OVERLAP_TOLERANCE * min(si.a, si.b, sj.a, sj.b)
        depth = max(ri + rj - math.hypot(xi - xj, yi - yj)
                    for xi, yi, ri in placed[i] for xj, yj, rj in placed[j])
        if depth > tol:
            raise EngineRefusal(f"the spheres of bodies {i} and {j} start overlapping by {depth:.3g} m "
                                f"(tolerance {tol:.3g} m)")


def run_circle(case, **options) -> RunResult:
    """Run ``case`` in YADE with every body as one sphere (its equal-area circle); see :func:`run_yade`."""
    return run_yade(case, "yade-circle", None, [circle_spheres(b) for b in case.bodies], **options)


def run_clump(case, resolution: int = 9, **options) -> RunResult:
    """Run ``case`` in YADE with each ellipse or rectangle as a clump driven by ``resolution``."""
    if resolution < 1:
        raise EngineRefusal(f"yade-clump: the resolution must be a positive sphere count, got {resolution}")
    spheres = [clump_spheres(b, resolution) for b in case.bodies]
    return run_yade(case, "yade-clump", resolution, spheres, **options)


def run_yade(case, name: str, resolution: int | None, spheres, *, own_mass: bool = False,
             timeout: float = DEFAULT_TIMEOUT, python: str = DEBIAN_PYTHON, yade_py: str = YADE_PY,
             extra_engine: str | None = None) -> RunResult:
    """Run ``case`` in YADE with ``spheres[k]`` (u, v, r in the body frame) standing for body k.

    ``own_mass`` keeps YADE's own sphere or clump mass and inertia instead of the 2D body's; ``timeout`` (s)
    bounds the run; ``python`` and ``yade_py`` locate Debian's interpreter and YADE's Python package;
    ``extra_engine`` (testing hook) names a YADE class the worker appends to ``O.engines``.
    """
    label = engine_label(name, resolution)
    reach = [max(math.hypot(u, v) + r for u, v, r in group) for group in spheres]
    walls = [wall_arguments(k, w, FACET_HEIGHT * max(reach)) for k, w in enumerate(case.walls)]
    check_overlaps(case, spheres)
    spec = yade_spec(case, walls, python, yade_py, extra_engine)
    spec["own_mass"] = own_mass
    spec["bodies"] = [{"spheres": group, "mass": b.mass, "inertia": b.inertia, "density": b.density,
                       "position": list(b.position), "angle": b.angle, "velocity": list(b.velocity),
                       "spin": b.spin, "reach": r}
                      for b, group, r in zip(case.bodies, spheres, reach, strict=True)]
    materials = material_dashpots(case, spec)
    if resolution is None:
        model = "each body one sphere: a circle itself, an ellipse or a rectangle its equal-area circle"
    else:
        model = (f"a circle one sphere, an ellipse {resolution} inscribed spheres, a rectangle a grid of "
                 f"spheres {resolution} along its long side (bumpy clumps)")

    def described(out: dict) -> dict:
        return {
            "model": model, "resolution": resolution,
            "contact_law": "ViscElMat, Ip2_ViscElMat_ViscElMat_ViscElPhys (frictAngle MatchMaker), "
                           "Law2_ScGeom_ViscElPhys_Basic; new body-body contacts' cn set by the worker",
            "cn": materials or "2ζ√(kn m*), m* = the body's mass on a wall, m_i m_j/(m_i + m_j) between "
                                "bodies",
            "damping_mass": f"translational (the case asks {case.contact.damping_mass!r})",
            "wall_point": f"mid-overlap, ScGeom's contact point (the case asks {case.contact.wall_point!r})",
            "mass_source": "YADE's own (own_mass=True)" if own_mass else "the 2D body's (m = ρ·area·1 m)",
            "bodies": [{"body": k, "shape": b.shape.kind, "spheres": spec["bodies"][k]["spheres"], **held}
                       for k, (b, held) in enumerate(zip(case.bodies, out["bodies"], strict=True))],
        }

    return run_spec(case, label, spec, described, python, yade_py, timeout)


def yade_spec(case, walls: list[dict], python: str, yade_py: str, extra_engine: str | None) -> dict:
    """The worker's input common to every YADE model (all but the bodies); EngineMissing without YADE."""
    if not Path(python).is_file() or not Path(yade_py).is_dir():
        raise EngineMissing(f"YADE is not installed ({python} or {yade_py} is missing): {INSTALL}")
    dt = run_dt(case)
    return {
        "dt": dt, "steps": run_steps(case, dt),
        "per_step": len(case.bodies) <= PER_STEP_MAX_BODIES,
        "sample_steps": max(1, math.ceil(case.sample_interval / dt - 1e-9)),
        "sample_interval": case.sample_interval, "gravity": list(case.gravity), "extra_engine": extra_engine,
        "contact": {"kn": case.contact.stiffness, "ks": case.contact.tangential_stiffness,
                    "zeta": damping_ratio(case.contact.restitution), "friction": case.contact.friction},
        "walls": [dict(w, friction=case.wall_friction(k)) for k, w in enumerate(walls)],
        "sinks": sink_tables(case),
        "free_walls": wall_tuples(case), "seed": SINK_SEED, "tries": SINK_TRIES,
        "sink_period": 1 if len(case.bodies) <= PER_STEP_MAX_BODIES else SINK_PERIOD,
    }


def material_dashpots(case, spec: dict, scale: float = 1.0) -> str:
    """Without the per-step hook (``spec["per_step"]`` false): cn on the materials, for YADE's series rule
    1/cn = 1/cn_1 + 1/cn_2, and what that gives, in words ("" with the hook).

    Body i carries √2·scale·2ζ√(k m_i): between bodies of equal mass m the series gives scale·2ζ√(k m/2),
    exact; of masses m_i, m_j √2 √(m_i+m_j)/(√m_i+√m_j) times the exact value (+2.0 % at m_j/m_i = 2.25, the
    mass models' largest). Each wall carries c̄/(√2 − 1), c̄ the bodies' mean cn: a body of cn c̄ then meets a
    wall with c̄/√2, exact; others √2/(1 + (√2 − 1) c_i/c̄) times it (±6 % at c_i/c̄ = 0.8, 1.2). ``scale``
    turns the translational mass into a typical contact mass (√(m_n/m) over the contacts)."""
    if spec["per_step"]:
        return ""
    zeta, kn = spec["contact"]["zeta"], spec["contact"]["kn"]
    cns = [math.sqrt(2.0) * scale * 2.0 * zeta * math.sqrt(kn * b.mass) for b in case.bodies]
    for body, cn in zip(spec["bodies"], cns, strict=True):
        body["cn"] = cn
    for wall in spec["walls"]:
        wall["cn"] = float(np.mean(cns)) / (math.sqrt(2.0) - 1.0)
    return (f"no per-step hook ({len(case.bodies)} bodies > {PER_STEP_MAX_BODIES}): material cn, body i "
            f"√2·{scale:.4f}·2ζ√(kn m_i), walls c̄/(√2 − 1); the series rule gives {scale:.4f}·2ζ√(kn m*) "
            "exactly between equal masses and for a body of the mean cn on a wall, within +2 % and ±6 % "
            "otherwise")


def _progress(spec: dict, bodies: int):
    """A function of one of the worker's stderr lines: a line ``PROGRESS_TAG ITER`` becomes edem's progress
    line (:class:`edem.Progress`, which prints after 5 s and every 10 s) and gives True."""
    progress = Progress(spec["steps"], bodies, spec["dt"])

    def on_line(line: str) -> bool:
        tag, _, step = line.partition(" ")
        if tag != PROGRESS_TAG or not step.isdigit():
            return False
        progress.update(int(step))
        return True

    return on_line


def _run_worker(case, label: str, spec: dict, python: str, yade_py: str, timeout: float) -> dict:
    """Run the worker on ``spec`` in a temporary folder and return its JSON output. The worker dies with this
    process (also on SIGKILL); the folder is named after this process, so that a later edem removes it if
    this process is killed (:func:`edem.remove_stale_temp`)."""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    with temporary("edem-yade-") as tmp:
        spec_path, out_path = Path(tmp) / "case.json", Path(tmp) / "result.json"
        spec_path.write_text(json.dumps(spec))
        try:
            command = [python, "-I", str(WORKER), str(spec_path), str(out_path), yade_py]
            proc = run_child(command, timeout, on_stderr_line=_progress(spec, len(case.bodies)), cwd=tmp,
                             env=env)
        except subprocess.TimeoutExpired:
            raise EngineFailure(f"{label} on {case.name}: YADE did not finish within {timeout:g} s and was "
                                "stopped (pass a larger timeout=)") from None
        except OSError as exc:
            raise EngineMissing(f"cannot start {python} ({exc}): {INSTALL}") from None
        lines = [line for line in proc.stderr.splitlines() if line.strip(" ^~")]  # no caret markers
        tail = "\n".join(lines[-ERROR_LINES:])
        if proc.returncode == EXIT_NO_YADE:
            raise EngineMissing(f"YADE cannot be imported by {python}: {tail}\nInstall it: {INSTALL}")
        if proc.returncode != 0:
            how = (f"was killed by {signal.Signals(-proc.returncode).name}" if proc.returncode < 0
                   else f"failed (exit status {proc.returncode})")
            raise EngineFailure(f"{label} on {case.name}: YADE {how}:\n{tail}")
        return json.loads(out_path.read_text())


def recorded(case, label: str, out: dict):
    """The worker's samples and contact changes replayed into edem's recorders: (trajectory, impacts, final);
    SimulationBlowUp on non-finite states."""
    n = len(case.bodies)
    traj = TrajectoryRecorder(n, case.sample_interval)
    for t, states in out["samples"]:
        traj.record(t, np.array(states, dtype=float))
    final = np.array(out["final"], dtype=float)
    trajectory = traj.finish(out["time"], final)
    if not (np.all(np.isfinite(final)) and all(np.all(np.isfinite(v)) for v in trajectory.values())):
        raise SimulationBlowUp(f"{label} on {case.name}: YADE produced non-finite positions or velocities")
    impacts = ImpactRecorder(np.array(out["initial_velocities"], dtype=float))
    for t, velocities, contacts in out["events"]:
        impacts.step(t, np.array(velocities, dtype=float), [(int(b), str(o)) for b, o in contacts])
    return trajectory, impacts.finish(), final_states(final)


def _wall_body(wall: dict) -> dict:
    """What a wall of the spec became in YADE: ``utils.wall``'s arguments, or an inclined wall's fixed
    level-set box (reference/yade_levelset.py)."""
    if "facet" in wall:
        return {"utils.facet": {"vertices": wall["facet"], "segment": wall["segment"]}}
    if "levelset" not in wall:
        return {"utils.wall": {key: wall[key] for key in ("position", "axis", "sense")}}
    return {"levelset_box": {"centre": wall["position"], "angle": wall["angle"],
                             "half_size": wall["half_size"], "reach": wall["reach"],
                             "spacing": wall["levelset"]["spacing"], "grid": wall["levelset"]["n"]}}


def run_spec(case, label: str, spec: dict, described, python: str, yade_py: str, timeout: float) -> RunResult:
    """Run the worker on ``spec`` and return its RunResult: trajectory and impacts through edem's recorders,
    the mapping common to every YADE model in ``parameters`` with the model's own, ``described(out)``."""
    start = time.perf_counter()
    out = _run_worker(case, label, spec, python, yade_py, timeout)
    wall_time = time.perf_counter() - start
    trajectory, impacts, final = recorded(case, label, out)
    contact = spec["contact"]
    parameters = {
        "yade_version": out["yade_version"], "interpreter": "Debian python3 -I, OMP_NUM_THREADS=1",
        "O.dt": out["dt"], "dt_source": "case" if case.dt is not None else "default_dt",
        "steps": out["steps"], "yade_run_s": out["run_s"],
        "yade_run_cpu_s": out["run_cpu_s"], "blockedDOFs": "zXY",
        "integrator": "NewtonIntegrator(damping=0)", "gravity": [*case.gravity, 0.0],
        "kn": contact["kn"], "ks": contact["ks"], "cs": 0.0, "zeta": contact["zeta"],
        "cn_pairs": out["cn_pairs"], "frictionAngle": math.atan(contact["friction"]),
        "walls": [{"wall": k, **_wall_body(w),
                   "material": {"kn": 2.0 * contact["kn"], "cn": w.get("cn", 0.0), "ks": 2.0 * contact["ks"],
                                "cs": 0.0},
                   "frictionAngle": math.atan(w["friction"])} for k, w in enumerate(spec["walls"])],
        **described(out),
    }
    outflow = None
    if case.sinks:
        outflow = np.array(out["outflow"], dtype=float).reshape(-1, 3)
        parameters["sinks"] = spec["sinks"]
        parameters["sink_rule"] = (
            f"a PyRunner after NewtonIntegrator, every {spec['sink_period']} step(s): a body whose centre is "
            "in a region is recorded (t = the end of that step, body, mass) and parked at rest where it left "
            "(blockedDOFs xyzXYZ, mask 0, its interactions erased; not O.bodies.erase, so that it can come "
            "back); with a reinsert region it is put back at rest (mask and blockedDOFs zXY restored, clump "
            f"members moved with it) at a free place (random.Random({SINK_SEED}), {SINK_TRIES} draws per "
            "try; bounding circles clear of bodies and walls), else tried again at every later check")
    return RunResult(case=case.name, engine=label, engine_version=f"YADE {out['yade_version']}",
                     dt=out["dt"], steps=out["steps"], wall_time_s=wall_time, trajectory=trajectory,
                     impacts=impacts, final=final, parameters=parameters, outflow=outflow)
