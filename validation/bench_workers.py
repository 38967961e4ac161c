"""``edem bench``'s workers: each (scene, engine, N, threads) timed in its own process.

Every engine starts from the scene (at rest, but in the flow) and runs WARMUP untimed steps, then the timed
steps, with the same dt (the core's T_c/50 for the ellipses, 7.7 µs), contact stiffness, restitution and
friction; each (scene, engine, N, threads) in its own process with OMP_NUM_THREADS = NUMBA_NUM_THREADS =
EDEM_THREADS = the thread count (``--threads``, default 1 and all cores; pymunk is single-threaded and runs
at 1 thread only). Figures at more than 1 thread need idle cores: with another process on a core, threads
that wait for each other at every step (YADE's OpenMP threads spin at their barriers by default) ran here
up to 130 × slower than at 1 thread; the report gives the load average before the first worker.

Engines: ``edem-ellipse``, ``edem-circle`` (the core), ``yade-circle``, ``yade-clump`` (5-sphere clumps of
the ellipses, reference/yade_bench_worker.py in Debian's python3), ``pymunk-circle``, ``pymunk-32gon``
(:func:`edem_reference.pymunk_engine.build`, with pymunk's own product rule for restitution and friction
instead of the per-contact Python callback, and pymunk's default 10 solver iterations). pymunk has no
stiffness: its contacts are impulses.

The core is timed on the path users run, :func:`edem.run` (what ``edem run`` calls), whole: from
its call to its return, on the scene's case after the warm-up (the state a edem.run of WARMUP steps left,
whose run also loads the compiled code; the tangential springs start afresh, as in every engine's start),
with ``output_interval`` = the run / RECORDS (the trajectory written RECORDS times besides the start),
every impact recorded and the energy checks every 64 steps. The same start is then timed in
:meth:`edem.CompiledSystem.advance` (the kernels alone, nothing recorded): ``body_steps_per_s`` is
edem.run's (the figure compared with the other engines), ``advance_body_steps_per_s`` the kernels',
``run_over_advance`` the ratio of their times. YADE and pymunk: their own loop over the timed steps.
YADE's clumps lie inside the ellipses they stand for: in the bed and the flow they first re-settle, at rest,
for RESETTLE s with YADE's numerical damping, once per N and scene (the re-settled state is cached with
the tiles for the other thread counts; its time is ``resettle_s``, not in the set-up); in the pour
they start on the lattice like every engine. The flow's clumps re-settle from the pre-flowed positions on
the floor and the left wall and then get the core's velocities and spins: they end up a few mm from the
core's grains (N = 500: median 3 mm, a tenth of the moving ones more than 9 mm: the wedge slumps on under the
damping), with as many contacts as the ellipses (2.9 per body at the end) and nearly the same flow (41 % of
the bodies faster than 5 cm/s at the start, 40 % at the end, the mean speed from 0.172 to 0.162 m/s; the
core's ellipses 41 %, 39 %, 0.174 to 0.179 m/s; presumably the core's velocities fit the shifted clumps
less well). Without the re-settling they would start with 0.37 contacts per body and fall into the gaps
between them (89 % of them faster than 5 cm/s at the end, 7.9 ms of free fall being 7.7 cm/s).
"""

from __future__ import annotations

import json
import math
import os
import resource
import subprocess
import sys
import time
from dataclasses import replace
from glob import glob
from pathlib import Path

import numpy as np

from edem_reference.processes import run_child

from .bench import ENGINES, POLYGON, RECORDS, YADE_WORKER, bench_case, motion

ROOT = Path(__file__).resolve().parents[1]
PYMUNK_ITERATIONS = 10
"""pymunk's own default number of solver iterations (the reference adapter raises it for accuracy)."""
TIMEOUT = 3600
EXIT_MISSING = 3


def _scene_case(spec: dict):
    """The case of a scene file (its bodies with their velocities and spins, its walls), as the core's and
    pymunk's workers run it."""
    keys = ("a", "b", "x", "y", "angle", "vx", "vy", "omega")
    rows = [{"shape": spec["bodies"]["shape"], "a": a, "b": b, "density": spec["bodies"]["density"], "x": x,
             "y": y, "angle": math.degrees(t), "vx": u, "vy": v, "spin": w} for a, b, x, y, t, u, v, w in
            zip(*(spec["bodies"][k] for k in keys), strict=True)]
    return bench_case(rows, spec["walls"], check=False)


def _timed(call, *args) -> tuple[float, float, object]:
    """(wall s, CPU s, result) of ``call(*args)``."""
    t0, c0 = time.perf_counter(), time.process_time()
    result = call(*args)
    return time.perf_counter() - t0, time.process_time() - c0, result


def _edem_worker(scene_path: Path) -> dict:
    start = time.perf_counter()
    from edem import CompiledSystem, State, __version__, run, thread_count

    spec = json.loads(scene_path.read_text())
    dt, steps = spec["dt"], spec["steps"]
    warmup = spec["warmup"] * dt
    case = replace(_scene_case(spec), dt=dt, duration=warmup, output_interval=warmup)
    warm = run(case).final  # the warm-up, which loads the compiled code of the whole run
    case = replace(case, duration=steps * dt, output_interval=steps * dt / RECORDS, bodies=tuple(
        replace(b, position=(f["x"], f["y"]), angle=f["angle"], velocity=(f["vx"], f["vy"]), spin=f["omega"])
        for b, f in zip(case.bodies, warm, strict=True)))
    setup = time.perf_counter() - start
    wall, cpu, timed = _timed(run, case)
    mass, inertia = [b.mass for b in case.bodies], [b.inertia for b in case.bodies]
    moved = {f"{k}_{when}": v for when, final in (("start", warm), ("end", timed.final)) for k, v in motion(
        [(f["vx"], f["vy"]) for f in final], [f["omega"] for f in final], mass, inertia).items()}
    result = moved | {"setup_s": setup, "wall_s": wall, "cpu_s": cpu, "impacts": len(timed.impacts),
              "kinetic_energy_j": float(timed.energy["kinetic"][-1]), "walls": len(case.walls),
              "samples": len(np.unique(timed.trajectory["t"])), "threads_used": timed.parameters["threads"],
              "version": f"edem {__version__} (edem.run)"}
    assert timed.steps == steps, (timed.steps, steps)
    del timed  # the peak memory is the run's or the kernels' alone, not the two together
    state = State.from_case(case)
    system = CompiledSystem(case, state, dt, threads=thread_count())
    system.forces()
    advance_wall, advance_cpu, _ = _timed(system.advance, steps)
    body, wall_contacts = system.contacts()
    followed, seeded = system.settled
    return result | {"advance_wall_s": advance_wall, "advance_cpu_s": advance_cpu,
                     "contacts_per_body": (2 * body + wall_contacts) / state.n,
                     "neighbour_builds": system.builds,
                     "followed_per_body_step": followed / (state.n * steps),
                     "seed_tests_per_body_step": seeded / (state.n * steps)}


def _pymunk_worker(scene_path: Path, polygon: int) -> dict:
    start = time.perf_counter()
    try:
        import pymunk
    except ImportError:
        raise SystemExit(EXIT_MISSING) from None
    from edem_reference.pymunk_engine import build

    spec = json.loads(scene_path.read_text())
    model = build(_scene_case(spec), resolution=polygon, iterations=PYMUNK_ITERATIONS)
    model.space.on_collision(pre_solve=pymunk.empty_callback)  # no Python in the loop: shapes' own values,
    for shape in model.owner:  # which pymunk multiplies: √e·√e = e, √μ·√μ = μ on every contact
        shape.elasticity = math.sqrt(spec["contact"]["restitution"])
        shape.friction = math.sqrt(spec["contact"]["friction"])
    dt = spec["dt"]
    for _ in range(spec["warmup"]):
        model.space.step(dt)
    setup = time.perf_counter() - start

    def run(steps):
        for _ in range(steps):
            model.space.step(dt)

    def moved(when):
        return {f"{k}_{when}": v for k, v in motion([tuple(b.velocity) for b in model.bodies],
                                                    [b.angular_velocity for b in model.bodies],
                                                    [b.mass for b in model.bodies],
                                                    [b.moment for b in model.bodies]).items()}

    start_motion = moved("start")
    wall, cpu, _ = _timed(run, spec["steps"])
    touching = [0]

    def count(arbiter):
        touching[0] += arbiter.contact_point_set.points != []

    for body in model.bodies:
        body.each_arbiter(count)
    return start_motion | moved("end") | {
        "setup_s": setup, "wall_s": wall, "cpu_s": cpu, "contacts_per_body": touching[0] / len(model.bodies),
        "walls": sum(kind == "wall" for kind, _ in model.owner.values()), "threads_used": 1,
        "version": f"pymunk {pymunk.version} (Chipmunk {pymunk.chipmunk_version})",
        "iterations": model.space.iterations}


def worker(argv: list[str]) -> int:
    """``python -m edem_validation.bench_workers ENGINE SCENE.json RESULT.json``: time one engine (edem or
    pymunk)."""
    engine, scene_path, out_path = argv
    kind = ENGINES[engine][1]
    result = _edem_worker(Path(scene_path)) if kind == "edem" else _pymunk_worker(
        Path(scene_path), POLYGON if ENGINES[engine][0] == "ellipse" else 0)
    result["maxrss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    result["steps"] = json.loads(Path(scene_path).read_text())["steps"]
    Path(out_path).write_text(json.dumps(result))
    return 0


def _yade_python() -> str | None:
    found = sorted(glob("/usr/lib/*/yade-double/py"))
    return found[0] if found and Path("/usr/bin/python3").is_file() else None


def run_worker(engine: str, scene_path: Path, workdir: Path, threads: int = 1) -> dict:
    """Run one engine on one scene with ``threads`` threads in a child process; its result, or status
    "missing" / "failed"."""
    shape, kind = ENGINES[engine]
    out = workdir / f"{engine}.json"
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), NUMBA_NUM_THREADS=str(threads),
               EDEM_THREADS=str(threads), OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    if kind == "yade":
        yade_py = _yade_python()
        if yade_py is None:
            return {"status": "missing", "message": "YADE is not installed (apt-get install yade)"}
        command = ["/usr/bin/python3", "-I", str(YADE_WORKER), str(scene_path), str(out), yade_py,
                   "circle" if shape == "circle" else "clump"]
    else:
        command = [sys.executable, "-m", "edem_validation.bench_workers", engine, str(scene_path), str(out)]
    start = time.perf_counter()
    try:
        proc = run_child(command, TIMEOUT, env=env, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return {"status": "failed", "message": f"timed out after {TIMEOUT} s"}
    if proc.returncode == EXIT_MISSING:
        return {"status": "missing", "message": (proc.stderr.strip() or f"{kind} is not installed")[-300:]}
    if proc.returncode != 0 or not out.is_file():
        message = proc.stderr.strip() or f"exit status {proc.returncode}"
        return {"status": "failed", "message": message[-600:]}
    result = json.loads(out.read_text())
    result.update(status="ok", process_s=time.perf_counter() - start)
    return result


def measure(result: dict, n: int, threads: int) -> None:
    """Body-steps per second of an ok result: from its CPU time at 1 thread, its wall time at more (CPU time
    adds the threads up); for the core also the kernels' alone and the ratio of the times."""
    clock = "cpu_s" if threads == 1 else "wall_s"
    result.update(clock=clock, timed_s=result[clock], body_steps_per_s=n * result["steps"] / result[clock])
    if "advance_" + clock in result:
        advance = result["advance_" + clock]
        result.update(advance_body_steps_per_s=n * result["steps"] / advance,
                      run_over_advance=result[clock] / advance)


if __name__ == "__main__":
    sys.exit(worker(sys.argv[1:]))
