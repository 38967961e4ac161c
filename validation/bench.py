"""``edem bench``: throughput of the core against YADE and pymunk on three scenes, at 1 and more threads.

The grains: N polydisperse bodies (the mass-model cases' grains, :mod:`edem_validation.make_mass_cases`:
√(ab) 4–6 mm, quartz, ellipses a/b 1.2–2.5, circles of the same areas) in a box 0.5 m wide per 1000 bodies
under gravity. The core pours a tile of TILE bodies from a loose lattice (rows with 0.2 mm gaps, at rest)
and lets it settle once (SETTLE s, cached in the user's cache folder, :class:`Cache`); N bodies are N/TILE
copies of the tile side by side (plus a smaller tile for the rest, a rest below MIN_SIZE joining the last
tile; in the flow with gaps), so every N has nearly the same contacts per body. The scenes
(:data:`SCENES`, ``--scenes``):

- ``bed``: the settled bed (about 20 grains deep) at rest in the box (floor and two side walls).
- ``pour``: the same bodies on the tiles' loose lattice, at rest, falling into the same box. The bottom row
  reaches the floor after ≈ 6 ms, then a compaction front climbs the lattice; the POUR_STEPS timed steps
  (77 ms) end with ≈ 0.3 contacts per body for the ellipses and ≈ 1.4 for the circles (N a multiple of
  TILE), the upper rows still falling (the circles' pour is nearly at rest after ≈ 0.11 s, the ellipses'
  later: far beyond a bench's budget).
- ``flow``: the collapse (a dam break) under way. Each tile of the settled bed, its right wall removed (the
  floor and the left wall kept), collapses in the core for FLOW_LEAD = 0.15 s (``System.advance``, cached
  like the tiles, with the velocities and spins), and every engine starts from that state,
  velocities and spins included, on the same floor (an infinite line in the core and YADE, a box 1000 × the
  scene's extent long in pymunk, so no grain leaves it) and the left wall. At N = 1000 the timed steps start
  (after the warm-up) with 21 % of the ellipses (30 % of the circles) faster than 5 cm/s and 33 % (52 %)
  faster than 1 cm/s, mean speed 0.09 m/s (0.13 m/s), the fastest ≈ 1.1 m/s (1.3 m/s), 740 × (1900 ×) the
  bed's kinetic energy, the toe 6 cm (9 cm) past the removed wall, and end the same (20 %, 29 %). A smaller
  N is one narrower tile, of which more collapses (N = 500: 41 % of the ellipses, 65 % of the circles;
  N = 150: 78 %, 95 %). A longer lead moves hardly more of a 1000-body tile (17–26 % of the ellipses from
  0.02 s to 0.3 s): what moves is the wedge that slumps off the bed's right face (the bed is 0.2 m deep and
  0.5 m wide), the rest stays at rest. For N > TILE the scene is N/TILE copies of the pre-flowed tile (plus
  the smaller tile for the rest), each FLOW_GAP = 0.1 m from the rightmost grain of the one before: a row of
  equal dam breaks, the same flow per body for every N. The first tile keeps the left wall; the others'
  left faces, held by that wall in the pre-flow, are free from the warm-up on and start to collapse
  leftwards too (≈ 1 mm in the timed steps); a toe (its front at ≈ 1 m/s) and the next face do not meet
  within ≈ 0.07 s of timing (9000 steps). Pre-flowing the composed bed as a whole instead would move its
  right end only (the moving fraction ∝ 1/N) at N/TILE times the cost, and pre-flowing the tiles side by
  side would need walls between them (the walls are infinite lines). The pre-flow runs once per shape and
  tile size: ≈ 5 s for a 1000-body tile of ellipses, 2 s of circles (1 thread; 19400 and 16000 steps of
  the tile's own dt), the same for every N ≥ TILE (N = 16000 and 64000 copy that tile), after the tile's
  settling (which the bed needs anyway).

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

The core is timed on the path users run, :func:`edem.fast.run_fast` (what ``edem run`` calls), whole: from
its call to its return, on the scene's case after the warm-up (the state a run_fast of WARMUP steps left,
whose run also loads the compiled code; the tangential springs start afresh, as in every engine's start),
with ``output_interval`` = the run / RECORDS (the trajectory written RECORDS times besides the start),
every contact episode recorded and the energy checks every 64 steps. The same start is then timed in
:meth:`edem.fast.System.advance` (the kernels alone, nothing recorded): ``body_steps_per_s`` is
run_fast's (the figure compared with the other engines), ``advance_body_steps_per_s`` the kernels',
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

Reported per scene, engine, N and thread count: body-steps per second in the timed steps (measured in the
worker's CPU time at 1 thread, since the machine may be shared, and in wall time at more threads, whose
CPU time adds the threads up; both are in the JSON), the speed-up over the same engine at 1 thread (the
ratio of those figures), set-up time (from the worker's start to the first timed step: imports, building,
compiled code, warm-up), peak memory (the worker's ``ru_maxrss``; the core's covers both timed runs),
contacts per body ((2 body–body + body–wall)/N at the end), how much the bodies move in the engine at the
first and the last timed step (``moving_start``, ``moving_end``: the fraction faster than FAST = 5 cm/s;
``mean_speed_*`` m/s; ``kinetic_j_*`` J, in the JSON), the ratio of the core's ellipses to the engine at
the same N and thread count, and per scene and engine the cost exponent α of time per step ∝ N^α at 1
thread (least squares over its sizes). The targets (:data:`TARGETS` and below, :func:`summarise`, of the
core's ellipses, each scene): ≥ 2 × YADE circles at N = 4000 and 16000 in the pour and the flow, ≥ 8 ×
YADE clumps and ≥ 15 × pymunk 32-gons at N = 1000–16000, ≥ 1/4 × core circles at every N (these at 1
thread); at 2 threads ≥ 1.7 × 1 thread at N = 16000; α ≤ 1.05; peak memory < 500 MB at N = 64000 (the most
of its thread counts); and in the pour run_fast ≤ 1.25 × System.advance at every N and thread count. With
``--sizes`` each is judged at every N run; one whose size or thread count was not run is left out. Written
to ``OUT/bench.json``, ``bench.md`` and ``bench.png``, and nothing else outside the cache and a temporary
folder.

Before anything runs, ``--sizes`` is held to MIN_SIZE and to this machine's memory (MEMORY_PER_BODY),
``--threads`` to the cores, and every run to the run budget of ``edem run`` (:func:`check_budget`); each
refusal names its option (exit status 2). While it runs, a progress line (:class:`Progress`).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import replace
from glob import glob
from pathlib import Path
from typing import NamedTuple

import numpy as np

import edem_reference
from edem import guards
from edem.case import CSV_COLUMNS, Body, Case, ContactLaw, Wall, case_from_dict
from edem.engines import load, parse_engine
from edem.errors import EdemError
from edem.guards import note
from edem.safety import check_out, run_child, staged, temporary
from edem.shapes import Shape
from edem.threads import cores

ROOT = Path(__file__).resolve().parents[1]
YADE_WORKER = Path(edem_reference.__file__).with_name("yade_bench_worker.py")
"""Run by Debian's python3 as a script (it imports nothing of edem)."""
ENGINES = {  # name: (scene shape, worker)
    "edem-ellipse": ("ellipse", "edem"),
    "edem-circle": ("circle", "edem"),
    "yade-circle": ("circle", "yade"),
    "yade-clump": ("ellipse", "yade"),
    "pymunk-circle": ("circle", "pymunk"),
    "pymunk-32gon": ("ellipse", "pymunk"),
}
SINGLE_THREADED = ("pymunk",)
"""Workers that run at 1 thread only."""
MIN_SIZE = 38
"""Fewest bodies of a scene (``--sizes``): a tile of fewer has a box narrower than its widest grain, which
then starts inside a side wall (the lattice of every N from 2 to TILE tried: ellipses fail up to N = 37,
circles up to 24)."""
MEMORY_PER_BODY = 10e3
"""Bytes per body the largest of a bench's processes needs, about: the core's worker 562–598 MB at N = 64000
(9 kB per body: run_fast's trajectory and contact episodes), the scene's rows here 1.3 kB per body (492 MB
at N = 256000, measured)."""
SIZES = (1000, 4000, 16000)
CORE_SIZES = SIZES + (64000,)
QUICK_SIZES = (1000, 4000)
STEPS = 1000
POUR_STEPS = 10000
"""The pour's timed steps (≈ 77 ms): the lattice's bottom row lands after ≈ 800 steps, and by 10000 steps
the compaction front has climbed far enough for ≈ 0.3 contacts per ellipse (≈ 1.4 per circle)."""


FLOW_LEAD = 0.15
"""Simulated time (s) the core runs each settled tile without its right wall before the flow's timed run:
every engine starts from the state it leaves (positions, angles, velocities and spins)."""
FLOW_GAP = 0.1
"""Gap (m) in the flow between a pre-flowed tile's rightmost grain and the next tile's left face: its toe
(the front at ≈ 1 m/s after FLOW_LEAD) and that face do not meet within ≈ 0.07 s (9000 steps) of timing."""
FAST = 0.05
"""Speed (m/s) above which a grain counts as moving in the results (``moving_start``, ``moving_end``)."""


class Scene(NamedTuple):
    settled: bool
    """The settled bed's bodies (else the loose lattice it is poured from)."""
    right_wall: bool
    steps: int
    """Timed steps (``--steps`` overrides)."""
    text: str
    lead: float = 0.0
    """Simulated seconds each tile flows in the core (without the right wall) before every engine starts."""

    @property
    def resettle(self) -> float:
        """Seconds YADE's clumps re-settle (at rest, damped) before the warm-up: RESETTLE in the bed and the
        flow (the flow's clumps then get the core's velocities back), 0 in the pour."""
        return RESETTLE if self.settled else 0.0


SCENES = {
    "bed": Scene(True, True, STEPS, "the settled bed at rest in its box (floor, two side walls)"),
    "pour": Scene(False, True, POUR_STEPS, "the bed's bodies at rest on the loose lattice they were poured "
                  "from, falling into the box"),
    "flow": Scene(True, False, STEPS, f"the settled bed's tiles {FLOW_LEAD} s into their collapse without "
                  f"the right wall (dam break, the core's state with its velocities), {FLOW_GAP} m apart, on "
                  "the floor, the left wall kept", FLOW_LEAD),
}
WARMUP = 20
RECORDS = 10
"""Trajectory samples of the core's timed run_fast (besides the one at its start)."""
RESETTLE = 0.06
"""Simulated time (s) YADE's clumps re-settle (damped) before the warm-up, in the settled scenes: they lie
inside the ellipses."""
TILE = 1000
TILE_WIDTH = 0.5
"""Box width (m) per TILE bodies: a bed about 20 grains deep."""
SETTLE = 0.6
"""Simulated time (s) a tile settles after the pour."""
CONTACT = {"stiffness": 1e6, "restitution": 0.5, "friction": 0.5, "tangential_stiffness_ratio": 1.0}
"""The contact law of the mass-model cases."""
POLYGON = 32
BUDGET_SPECS = {"edem-ellipse": "edem", "edem-circle": "edem", "yade-circle": "yade-circle",
                "yade-clump": "yade-clump:5", "pymunk-circle": "pymunk", "pymunk-32gon": f"pymunk:{POLYGON}"}
"""The registered engine each bench engine is counted as by the run budget (the bench's YADE clumps have 5
spheres: CLUMP_SPHERES of reference/yade_bench_worker.py)."""
PYMUNK_ITERATIONS = 10
"""pymunk's own default number of solver iterations (the reference adapter raises it for accuracy)."""
TIMEOUT = 3600
SETTLE_CHUNK = 1000
"""Steps of the tile's settling per call of the kernels."""
EXIT_MISSING = 3
TARGETS = (  # (description, engine the core's ellipses are compared with, scenes, sizes, least ratio)
    ("core ellipses ≥ 2 × YADE circles", "yade-circle", ("pour", "flow"), (4000, 16000), 2.0),
    ("core ellipses ≥ 8 × YADE 5-sphere clumps", "yade-clump", tuple(SCENES), SIZES, 8.0),
    ("core ellipses ≥ 15 × pymunk 32-gons", "pymunk-32gon", tuple(SCENES), SIZES, 15.0),
    ("core ellipses ≥ 1/4 × core circles", "edem-circle", tuple(SCENES), CORE_SIZES, 0.25),
)
"""Compared at 1 thread."""
SPEEDUP = (2, (16000,), 1.7)
"""(threads, sizes, least speed-up over 1 thread) of the core's ellipses, each scene."""
ALPHA = 1.05
MEMORY = (64000, 500.0)
"""(least N, most peak MB) of the core's ellipses."""
RUN_OVER_ADVANCE = ("pour", 1.25)
"""(scene, most run_fast time ÷ System.advance time) of the core's ellipses, at every N and thread count."""


# ----------------------------------------------------------------------------------------------------------
# The scenes

def _walls(width: float) -> list[dict]:
    """The box: floor, left wall, right wall."""
    return [{"point": [0.0, 0.0], "normal": [0.0, 1.0]}, {"point": [0.0, 0.0], "normal": [1.0, 0.0]},
            {"point": [width, 0.0], "normal": [-1.0, 0.0]}]


def _case(shape_rows: list[dict], walls: list[dict], duration: float = SETTLE, check: bool = True):
    """A case of the rows (velocities and spins too, if they have them): through the loader (``check``) or
    built directly (a composed bed's tiles touch)."""
    from edem_validation.make_mass_cases import body_dicts

    if check:
        return case_from_dict({"name": "bench", "duration": duration, "contact": dict(CONTACT),
                               "walls": walls, "bodies": body_dicts(shape_rows)})
    bodies = tuple(Body(Shape(r["shape"], r["a"], r["a"] if r["b"] == "" else r["b"]), r["density"],
                        (r["x"], r["y"]), math.radians(r["angle"]), (r.get("vx", 0.0), r.get("vy", 0.0)),
                        r.get("spin", 0.0)) for r in shape_rows)
    law = ContactLaw(CONTACT["stiffness"], CONTACT["restitution"], CONTACT["friction"],
                     CONTACT["tangential_stiffness_ratio"])
    return Case(name="bench", description="", duration=duration, contact=law, bodies=bodies,
                walls=tuple(Wall(tuple(w["point"]), tuple(w["normal"])) for w in walls))


class Cache:
    """The scenes' cache (settled tiles, pre-flowed tiles, YADE's re-settled clumps), kept between benches in
    the user's cache folder (:func:`cache_folder`), never in the project's.

    Concurrent benches share it: an entry is written to a temporary name in the same folder and renamed into
    place (``os.replace``, atomic), so a reader finds a whole entry or none; one that does not parse or does
    not hold what it should (a truncated or foreign file) is computed again and replaced. Without a folder
    (it could not be created) every scene is computed, and an entry that cannot be written is left out, each
    with a note on stderr."""

    def __init__(self, folder: Path | None):
        self.folder = folder

    @classmethod
    def open(cls) -> Cache:
        """The cache in :func:`cache_folder`, created if need be; without a folder (a note) if it cannot
        be."""
        try:
            folder = cache_folder()
            folder.mkdir(parents=True, exist_ok=True)
        except (OSError, RuntimeError) as exc:  # RuntimeError: no home folder to put ~/.cache in
            note(f"bench: no scene cache ({getattr(exc, 'strerror', None) or exc}): every scene is computed")
            return cls(None)
        return cls(folder)

    def path(self, name: str) -> str | None:
        """Where the entry ``name`` is (for a worker that reads and writes it itself); None without a
        cache."""
        return None if self.folder is None else str(self.folder / name)

    def load(self, name: str, valid):
        """The entry ``name``, or None when there is none or it is not whole (``valid(data)`` false)."""
        if self.folder is None:
            return None
        try:
            data = json.loads((self.folder / name).read_text())
        except (OSError, ValueError):  # none yet, unreadable, truncated, not JSON, not UTF-8
            return None
        return data if valid(data) else None

    def save(self, name: str, data) -> None:
        """Write the entry ``name`` whole or not at all."""
        if self.folder is None:
            return
        temporary_name = None
        try:
            fd, temporary_name = tempfile.mkstemp(dir=self.folder, prefix=f".{name}.tmp-")
            with open(fd, "w") as fh:
                json.dump(data, fh)
            os.replace(temporary_name, self.folder / name)
            temporary_name = None
        except OSError as exc:
            note(f"bench: the scene cache entry {self.folder / name} is not written "
                 f"({exc.strerror or exc}): it is computed again next time")
        finally:
            if temporary_name is not None:  # not renamed: a failed or interrupted write
                Path(temporary_name).unlink(missing_ok=True)


def cache_folder() -> Path:
    """The scenes' cache folder: ``$XDG_CACHE_HOME/edem/bench_states`` (an absolute XDG_CACHE_HOME, as the XDG
    base directory specification has it), else ``~/.cache/edem/bench_states``."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    return (Path(base) if os.path.isabs(base) else Path.home() / ".cache") / "edem" / "bench_states"


def _rows_of(data, n: int) -> bool:
    """Whether ``data`` is ``n`` rows of a bodies CSV, each with every column: a whole cache entry."""
    return isinstance(data, list) and len(data) == n and all(
        isinstance(row, dict) and set(CSV_COLUMNS) <= row.keys() for row in data)


def tiles(n: int) -> list[int]:
    """The tiles of an N-body scene: N // TILE of TILE bodies and one of the rest; a rest below MIN_SIZE
    joins the last tile (alone, its box would be narrower than a grain)."""
    sizes = [TILE] * (n // TILE) + ([n % TILE] if n % TILE else [])
    if len(sizes) > 1 and sizes[-1] < MIN_SIZE:
        sizes[-2:] = [sizes[-2] + sizes[-1]]
    return sizes


def _tile(n: int, shape: str, cache: Cache, settled: bool = True) -> list[dict]:
    """``n`` bodies on a lattice in a box TILE_WIDTH·n/TILE wide, poured in and settled for SETTLE s with
    the core (else as on the lattice)."""
    from edem_validation.make_mass_cases import lattice

    width = TILE_WIDTH * n / TILE
    rows = lattice(21, n, shape, 0.0, width, 0.0)
    if not settled:
        return rows
    key = hashlib.sha256(json.dumps([rows, CONTACT, SETTLE, width]).encode()).hexdigest()[:16]
    name = f"tile_{shape}_{n}_{key}.json"
    cached = cache.load(name, lambda data: _rows_of(data, n))
    if cached is not None:
        return cached
    from edem.fast import System, thread_count
    from edem.state import State
    from edem.timestep import default_dt

    case = _case(rows, _walls(width))
    dt = default_dt(case)
    state = State.from_case(case)
    system = System(case, state, dt, threads=thread_count())
    system.forces()
    total = math.ceil(SETTLE / dt)
    for done in range(0, total, SETTLE_CHUNK):  # back in Python now and then: Ctrl-C stops it
        system.advance(min(SETTLE_CHUNK, total - done))
    for row, (x, y), angle in zip(rows, state.pos, state.angle, strict=True):
        row.update(x=float(x), y=float(y), angle=math.degrees(float(angle)))
    cache.save(name, rows)
    return rows


def _flowing_tile(n: int, shape: str, cache: Cache, lead: float = FLOW_LEAD) -> list[dict]:
    """The settled tile of ``n`` bodies after ``lead`` s of collapse in the core without its right wall (the
    floor and the left wall kept), with the velocities and spins: cached in ``cache`` like the tiles."""
    rows = _tile(n, shape, cache)
    width = TILE_WIDTH * n / TILE
    walls = _walls(width)[:2]
    key = hashlib.sha256(json.dumps([rows, CONTACT, walls, lead]).encode()).hexdigest()[:16]
    name = f"flow_{shape}_{n}_{key}.json"
    cached = cache.load(name, lambda data: isinstance(data, dict) and _rows_of(data.get("rows"), n))
    if cached is not None:
        return cached["rows"]
    from edem.fast import System, thread_count
    from edem.state import State
    from edem.timestep import default_dt

    case = _case(rows, walls, duration=lead, check=False)  # settled: the bodies touch
    dt = default_dt(case)
    state = State.from_case(case)
    start, threads = time.perf_counter(), thread_count()
    system = System(case, state, dt, threads=threads)
    system.forces()
    total = math.ceil(lead / dt)
    for done in range(0, total, SETTLE_CHUNK):  # back in Python now and then: Ctrl-C stops it
        system.advance(min(SETTLE_CHUNK, total - done))
    seconds = time.perf_counter() - start
    rows = [dict(row, x=float(x), y=float(y), angle=math.degrees(float(angle)), vx=float(vx), vy=float(vy),
                 spin=float(spin)) for row, (x, y), angle, (vx, vy), spin
            in zip(rows, state.pos, state.angle, state.vel, state.omega, strict=True)]
    print(f"pre-flowed a tile of {n} {shape}s for {lead} s ({total} steps) in {seconds:.1f} s, "
          f"{_thread_text(threads)}: {motion(state.vel, state.omega, state.mass, state.inertia)}", flush=True)
    cache.save(name, {"lead": lead, "steps": total, "dt": dt, "seconds": seconds, "threads": threads,
                      "rows": rows})
    return rows


def motion(vel, omega, mass, inertia) -> dict:
    """How much the bodies move: the fraction faster than FAST, the mean speed (m/s), the kinetic energy
    (J, translation and rotation)."""
    vel, omega, mass, inertia = (np.asarray(v, dtype=float) for v in (vel, omega, mass, inertia))
    speed = np.hypot(vel[:, 0], vel[:, 1])
    return {"moving": float(np.mean(speed > FAST)), "mean_speed": float(speed.mean()),
            "kinetic_j": float(0.5 * np.sum(mass * speed**2 + inertia * omega**2))}


def scene(n: int, shape: str, cache: Cache, settled: bool = True,
          lead: float = 0.0) -> tuple[list[dict], float]:
    """The ``n`` bodies (rows as in a bodies CSV) of the settled bed (else of its lattice; with ``lead``, of
    its tiles that long into their collapse, FLOW_GAP apart), and the box's width (with ``lead``, the
    rightmost grain's edge)."""
    rows, x0, right = [], 0.0, 0.0
    for size in tiles(n):
        tile = _flowing_tile(size, shape, cache, lead) if lead else _tile(size, shape, cache, settled)
        for row in tile:
            rows.append(dict(row, x=row["x"] + x0))
        if lead:
            right = x0 + max(row["x"] + row["a"] for row in tile)
            x0 = right + FLOW_GAP
        else:
            x0 += TILE_WIDTH * size / TILE
    return rows, right if lead else x0


def write_scene(path: Path, name: str, n: int, shape: str, dt: float, steps: int, cache: Cache) -> None:
    """The file every worker reads: bodies with their true 2D masses and their velocities and spins (nonzero
    in the flow only), the walls of scene ``name``, the file of YADE's clumps' re-settled state (in
    ``cache``, named by all that decides it, the bodies' state included), contact law, dt, FAST."""
    from edem.restitution import damping_ratio

    spec = SCENES[name]
    rows, width = scene(n, shape, cache, spec.settled, spec.lead)
    box = _walls(width)
    walls = box if spec.right_wall else box[:2]
    case = _case(rows, walls, check=False)
    bodies = {"shape": shape, "a": [b.shape.a for b in case.bodies], "b": [b.shape.b for b in case.bodies],
              "x": [b.position[0] for b in case.bodies], "y": [b.position[1] for b in case.bodies],
              "angle": [b.angle for b in case.bodies], "vx": [b.velocity[0] for b in case.bodies],
              "vy": [b.velocity[1] for b in case.bodies], "omega": [b.spin for b in case.bodies],
              "mass": [b.mass for b in case.bodies], "inertia": [b.inertia for b in case.bodies],
              "density": case.bodies[0].density}
    contact = {"kn": CONTACT["stiffness"], "ks": CONTACT["stiffness"] * CONTACT["tangential_stiffness_ratio"],
               "zeta": damping_ratio(CONTACT["restitution"]), "friction": CONTACT["friction"],
               "restitution": CONTACT["restitution"]}
    gravity, resettle = [0.0, -9.81], spec.resettle
    key = hashlib.sha256(json.dumps([bodies, box, contact, gravity, dt, resettle]).encode()
                         + YADE_WORKER.read_bytes()).hexdigest()[:16]
    resettled = cache.path(f"resettled_{shape}_{n}_{key}.json") if resettle else None
    path.write_text(json.dumps({"scene": name, "n": n, "width": width, "bodies": bodies, "walls": walls,
                                "contact": contact, "gravity": gravity,
                                "dt": dt, "steps": steps, "warmup": WARMUP, "resettle": resettle,
                                "fast": FAST, "resettle_cache": resettled}))


def _scene_case(spec: dict):
    """The case of a scene file (its bodies with their velocities and spins, its walls), as the core's and
    pymunk's workers run it."""
    keys = ("a", "b", "x", "y", "angle", "vx", "vy", "omega")
    rows = [{"shape": spec["bodies"]["shape"], "a": a, "b": b, "density": spec["bodies"]["density"], "x": x,
             "y": y, "angle": math.degrees(t), "vx": u, "vy": v, "spin": w} for a, b, x, y, t, u, v, w in
            zip(*(spec["bodies"][k] for k in keys), strict=True)]
    return _case(rows, spec["walls"], check=False)


def bench_dt() -> float:
    """The common dt: the core's default (T_c/50 of the stiffest mode, which depends on the bodies' sizes
    and masses only) for a tile of ellipses and of circles, the smaller."""
    from edem.timestep import default_dt
    from edem_validation.make_mass_cases import lattice

    return min(default_dt(_case(lattice(21, TILE, shape, 0.0, TILE_WIDTH, 0.0), _walls(TILE_WIDTH),
                                check=False)) for shape in ("ellipse", "circle"))


# ----------------------------------------------------------------------------------------------------------
# Workers (each in its own process)

def _timed(call, *args) -> tuple[float, float, object]:
    """(wall s, CPU s, result) of ``call(*args)``."""
    t0, c0 = time.perf_counter(), time.process_time()
    result = call(*args)
    return time.perf_counter() - t0, time.process_time() - c0, result


def _edem_worker(scene_path: Path) -> dict:
    start = time.perf_counter()
    from edem import __version__
    from edem.fast import System, run_fast, thread_count
    from edem.state import State

    spec = json.loads(scene_path.read_text())
    dt, steps = spec["dt"], spec["steps"]
    warmup = spec["warmup"] * dt
    case = replace(_scene_case(spec), dt=dt, duration=warmup, output_interval=warmup)
    warm = run_fast(case).final  # the warm-up, which loads the compiled code of the whole run
    case = replace(case, duration=steps * dt, output_interval=steps * dt / RECORDS, bodies=tuple(
        replace(b, position=(f["x"], f["y"]), angle=f["angle"], velocity=(f["vx"], f["vy"]), spin=f["omega"])
        for b, f in zip(case.bodies, warm, strict=True)))
    setup = time.perf_counter() - start
    wall, cpu, run = _timed(run_fast, case)
    mass, inertia = [b.mass for b in case.bodies], [b.inertia for b in case.bodies]
    moved = {f"{k}_{when}": v for when, final in (("start", warm), ("end", run.final)) for k, v in motion(
        [(f["vx"], f["vy"]) for f in final], [f["omega"] for f in final], mass, inertia).items()}
    result = moved | {"setup_s": setup, "wall_s": wall, "cpu_s": cpu, "episodes": len(run.impacts),
              "kinetic_energy_j": float(run.energy["kinetic"][-1]), "walls": len(case.walls),
              "samples": len(np.unique(run.trajectory["t"])), "threads_used": run.parameters["threads"],
              "version": f"edem {__version__} (run_fast)"}
    assert run.steps == steps, (run.steps, steps)
    del run  # the peak memory is run_fast's or the kernels' alone, not the two together
    state = State.from_case(case)
    system = System(case, state, dt, threads=thread_count())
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
    """``python -m edem_validation.bench ENGINE SCENE.json RESULT.json``: time one engine (edem or pymunk)."""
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
        command = [sys.executable, "-m", "edem_validation.bench", engine, str(scene_path), str(out)]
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


# ----------------------------------------------------------------------------------------------------------
# The command

def _integers(option: str, text: str, least: int, why: str = "") -> list[int]:
    try:
        values = sorted({int(s) for s in text.split(",") if s.strip()})
    except ValueError:
        values = []
    if not values or min(values) < least:
        raise EdemError(f"--{option}: takes comma-separated integers >= {least}{why}, got {text!r}")
    return values


def _names(option: str, text: str | None, known) -> list[str]:
    if not text:
        return list(known)
    names = [e.strip() for e in text.split(",") if e.strip()]
    unknown = [e for e in names if e not in known]
    if unknown or not names:
        what = f"unknown {option} {unknown}" if unknown else f"no {option} given"
        raise EdemError(f"--{option}: {what} (known: {', '.join(known)})")
    return list(dict.fromkeys(names))


def _sizes(args) -> list[int]:
    """``--sizes`` (at least MIN_SIZE, and as many bodies as this machine's memory holds), else the default
    sizes."""
    if not args.sizes:
        return list(QUICK_SIZES if args.quick else CORE_SIZES)
    sizes = _integers("sizes", args.sizes, MIN_SIZE, " (fewer make a box narrower than a grain)")
    memory = _memory()
    if sizes[-1] * MEMORY_PER_BODY > memory:
        raise EdemError(f"--sizes: N = {sizes[-1]} needs about {sizes[-1] * MEMORY_PER_BODY / 1e9:.3g} "
                        f"GB ({MEMORY_PER_BODY / 1e3:.0f} kB per body), more than the {memory / 1e9:.3g} GB "
                        "this process may use")
    return sizes


def _memory() -> float:
    """Bytes this process may use: the machine's memory, or less under an address-space or data limit."""
    total = float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    for limit in (resource.RLIMIT_AS, resource.RLIMIT_DATA):
        soft = resource.getrlimit(limit)[0]
        if soft != resource.RLIM_INFINITY:
            total = min(total, float(soft))
    return total


def _threads(args) -> list[int]:
    """``--threads`` (default: 1 and every core), each at most the cores (a note says so): more threads
    than cores wait for each other, and that is not what the bench measures."""
    most = cores()
    if not args.threads:
        return sorted({1, most})
    counts = _integers("threads", args.threads, 1)
    if counts[-1] > most:
        note(f"--threads {counts[-1]} capped at {most}, the cores this process may run on")
    return sorted({min(count, most) for count in counts})


def job_steps(scene: dict, engine: str, dt: float) -> int:
    """Steps the worker of ``engine`` takes in ``scene``: the warm-up and the timed steps (twice for the core:
    run_fast, then System.advance), after YADE's clumps' re-settling."""
    shape, kind = ENGINES[engine]
    steps = WARMUP + scene["steps"] * (2 if kind == "edem" else 1)
    return steps + (round(scene["resettle"] / dt) if (kind, shape) == ("yade", "ellipse") else 0)


def job_cost(engine: str, n: int) -> float:
    """Body-steps of one step of ``engine`` on ``n`` bodies, as the run budget counts them
    (:func:`edem.guards.step_cost`, the engine of :data:`BUDGET_SPECS`)."""
    name, resolution = parse_engine(BUDGET_SPECS[engine])
    counted = load(name)
    grain = Shape("ellipse", 2.0, 1.0) if ENGINES[engine][0] == "ellipse" else Shape("circle", 1.0, 1.0)
    return guards.step_cost(counted, n * counted.element_count()(grain, resolution), n)


def check_budget(jobs: list[tuple], scenes: dict, dt: float) -> None:
    """Refuse, before anything runs, a bench whose costliest run (scene, N, threads, engine) is estimated
    above the run budget (:func:`edem.guards.budget`: EDEM_MAX_BODY_STEPS, else 1e10), naming ``--steps`` or
    ``--sizes``, whichever lies farther beyond its default."""
    def estimate(job):
        name, n, _, engine = job
        return job_steps(scenes[name], engine, dt) * job_cost(engine, n)

    limit = guards.budget()
    worst = max(jobs, key=estimate)
    if estimate(worst) <= limit:
        return
    name, n, _, engine = worst
    steps = job_steps(scenes[name], engine, dt)
    option = "--steps" if scenes[name]["steps"] / SCENES[name].steps > n / max(CORE_SIZES) else "--sizes"
    raise EdemError(f"{option}: the {name} scene at N = {n} in {engine} would take {estimate(worst):.3g} "
                    f"body-steps ({steps} steps × {job_cost(engine, n):.3g} a step), above the run budget "
                    f"{limit:.3g} ({guards.BUDGET_VARIABLE} to raise it)")


class Progress:
    """The bench's progress line on stderr, as a run's (:class:`edem.guards.Progress`): after PROGRESS_FIRST
    s and then every PROGRESS_EVERY s, what is running, which of how many runs, for how long, and the
    bench's time so far (a thread: a worker or a scene's settling does not come back before it is done)."""

    def __init__(self, total: int):
        self.total, self.start = total, time.monotonic()
        self.now = (1, "starting", self.start)  # (run, what, since when): replaced whole, read whole
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._report, daemon=True)

    def __enter__(self) -> Progress:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join()

    def doing(self, k: int, what: str) -> None:
        """Run ``k`` (from 1) of the total is at ``what`` from now on."""
        self.now = (k, what, time.monotonic())

    def _report(self) -> None:
        wait = guards.PROGRESS_FIRST
        while not self.stop.wait(wait):
            k, what, since = self.now
            now = time.monotonic()
            print(f"edem bench: run {k} of {self.total}, {what}: {now - since:.0f} s so far "
                  f"({now - self.start:.0f} s since the bench started)", file=sys.stderr, flush=True)
            wait = guards.PROGRESS_EVERY


def fit_exponent(sizes, seconds_per_step) -> float | None:
    """α of time per step ∝ N^α by least squares in log-log, None with fewer than two sizes."""
    if len(sizes) < 2:
        return None
    return float(np.polyfit(np.log(sizes), np.log(seconds_per_step), 1)[0])


def _thread_text(threads: int) -> str:
    return f"{threads} thread{'s' * (threads > 1)}"


def _target(scene_name: str, text: str, value: float, goal: float, most: bool = False,
            difference: bool = False) -> dict:
    """A target of ``scene_name``: ``value`` ≥ ``goal`` (≤ with ``most``), missed by a factor (by the
    ``difference``)."""
    met = value <= goal if most else value >= goal
    by = value - goal if difference else value / goal if most else goal / value
    return {"scene": scene_name, "target": f"{scene_name}: {text}", "value": value, "goal": goal, "met": met,
            "missed_by": None if met else by, "by": "difference" if difference else "factor"}


def summarise(rows: list[dict], explicit_sizes: bool) -> dict:
    """Ratios to the core's ellipses and speed-ups over 1 thread, each scene's engines' α (1 thread), and
    the targets with how far each is from being met."""
    best = {(r["scene"], r["engine"], r["n"], r["threads"]): r for r in rows if r["status"] == "ok"}
    for (name, engine, n, threads), r in best.items():
        core, single = best.get((name, "edem-ellipse", n, threads)), best.get((name, engine, n, 1))
        if core:
            r["ratio_core_ellipses"] = core["body_steps_per_s"] / r["body_steps_per_s"]
        if single:
            r["speedup"] = r["body_steps_per_s"] / single["body_steps_per_s"]
    names = list(dict.fromkeys(r["scene"] for r in rows))
    alphas = {name: {} for name in names}
    for name in names:
        for engine in ENGINES:
            ok = sorted((n, r["timed_s"] / r["steps"]) for (s, e, n, t), r in best.items()
                        if (s, e, t) == (name, engine, 1))
            alphas[name][engine] = fit_exponent([n for n, _ in ok], [t for _, t in ok])
    run_sizes = sorted({r["n"] for r in rows})
    targets = []
    for name in names:
        core = {(n, t): r for (s, e, n, t), r in best.items() if (s, e) == (name, "edem-ellipse")}
        for text, peer, scenes, sizes, least in TARGETS:
            for n in run_sizes if explicit_sizes else sizes:
                other = best.get((name, peer, n, 1))
                if name in scenes and (n, 1) in core and other is not None:
                    ratio = core[n, 1]["body_steps_per_s"] / other["body_steps_per_s"]
                    targets.append(_target(name, f"{text} at N = {n}", ratio, least))
        threads, sizes, least = SPEEDUP
        for n in run_sizes if explicit_sizes else sizes:
            if (n, threads) in core and (n, 1) in core:
                targets.append(_target(name, f"core ellipses at {threads} threads ≥ {least} × 1 thread at "
                                       f"N = {n}", core[n, threads]["speedup"], least))
        alpha = alphas[name].get("edem-ellipse")
        if alpha is not None:
            targets.append(_target(name, f"core ellipses: cost exponent α ≤ {ALPHA}", alpha, ALPHA, most=True,
                                   difference=True))
        least_n, most_mb = MEMORY
        big = [r for (n, _), r in core.items() if n >= least_n]
        if big:
            top = max(big, key=lambda r: (r["n"], r["maxrss_mb"]))
            targets.append(_target(name, f"core ellipses: peak memory < {most_mb:.0f} MB at N = {top['n']} "
                                   f"({_thread_text(top['threads'])}, the most of any thread count)",
                                   top["maxrss_mb"], most_mb, most=True))
        scene_name, most_ratio = RUN_OVER_ADVANCE
        for (n, threads), r in sorted(core.items()) if name == scene_name else ():
            targets.append(_target(name, f"core ellipses: run_fast ≤ {most_ratio} × System.advance at "
                                   f"N = {n}, {_thread_text(threads)}", r["run_over_advance"], most_ratio,
                                   most=True))
    return {"alpha": alphas, "targets": targets}


def _machine() -> dict:
    info = Path("/proc/cpuinfo").read_text().splitlines() if Path("/proc/cpuinfo").is_file() else []
    cpu = next((line.split(":", 1)[1].strip() for line in info if line.startswith("model name")),
               platform.processor())
    versions = {"python": platform.python_version(), "numpy": np.__version__}
    for module, attribute in (("numba", "__version__"), ("pymunk", "version")):
        try:
            versions[module] = getattr(__import__(module), attribute)
        except ImportError:
            versions[module] = "missing"
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(), "versions": versions,
            "load_average": os.getloadavg()[0]}


def _fmt(value, digits=3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}g}"


def _scene_table(report: dict, name: str) -> list[str]:
    info = report["scenes"][name]
    lines = [f"## Scene `{name}`", "", f"{info['text']}; {info['steps']} timed steps "
             f"({info['steps'] * report['dt'] * 1e3:.3g} ms simulated) after {WARMUP} warm-up steps"
             + (f" (YADE's clumps re-settle {info['resettle']} s first, once per N: its time is `resettle_s` "
                "in the JSON, not in set-up)." if info["resettle"] else ".")
             + (f" Every engine starts from the core's state {info['lead']} s into the collapse, velocities "
                "and spins included (YADE's clumps get them after re-settling from its positions)."
                if info.get("lead") else ""), "",
             "| engine | N | threads | status | body-steps/s | advance body-steps/s | run/advance "
             f"| × 1 thread | set-up s | peak MB | contacts/body | moving > {FAST * 100:.0f} cm/s, start "
             "→ end | mean speed m/s, start → end | core ellipses ÷ this |",
             "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in report["results"]:
        if r["scene"] != name:
            continue
        threads = f"{r['threads']} (single-threaded)" if ENGINES[r["engine"]][1] in SINGLE_THREADED else \
            str(r["threads"])
        head = f"| {r['engine']} | {r['n']} | {threads} |"
        if r["status"] == "ok":
            advance = r.get("advance_body_steps_per_s")
            cells = (f"{r['body_steps_per_s']:.3e}", "–" if advance is None else f"{advance:.3e}",
                     _fmt(r.get("run_over_advance")), _fmt(r.get("speedup")), f"{r['setup_s']:.2f}",
                     f"{r['maxrss_mb']:.0f}", f"{r['contacts_per_body']:.2f}",
                     f"{r['moving_start']:.0%} → {r['moving_end']:.0%}",
                     f"{r['mean_speed_start']:.3f} → {r['mean_speed_end']:.3f}",
                     _fmt(r.get("ratio_core_ellipses")))
            lines.append(f"{head} ok | " + " | ".join(cells) + " |")
        else:
            lines.append(f"{head} **{r['status']}**: {r['message'][:120]} | | | | | | | | | | |")
    alphas = ", ".join(f"{e} {_fmt(a)}" for e, a in report["summary"]["alpha"][name].items() if a is not None)
    lines += ["", f"Cost exponent α (time per step ∝ N^α, 1 thread): {alphas or '–'}", ""]
    settled = [f"N = {r['n']}: {r['followed_per_body_step']:.3f} followed, "
               f"{r['seed_tests_per_body_step']:.4f} by the seed's test" for r in report["results"]
               if (r["scene"], r["engine"], r["threads"], r["status"]) == (name, "edem-ellipse", 1, "ok")]
    if settled:
        lines += ["Core ellipses (1 thread, System.advance), pairs within reach settled per body-step by "
                  "following the two common points of the step before (Newton's method, certified) or by the "
                  "seed's test: " + "; ".join(settled), ""]
    return lines


def table(report: dict) -> str:
    """The Markdown report: a table per scene, the exponents and the targets."""
    machine = report["machine"]
    from edem_validation.revision import revision_text

    lines = [f"# `edem bench` ({report['date']})", "", f"Command: `{report['command']}`  ",
             f"Commit: {revision_text(report)}  ",
             f"Machine: {machine['cpu']}, {machine['cores']} cores, load average "
             f"{machine['load_average']:.2f} before the first worker (1 min); {machine['platform']}  ",
             "Grains: polydisperse (√(ab) 4–6 mm, ellipses a/b 1.2–2.5), "
             f"k_n = {CONTACT['stiffness']:.0e} N/m, e = {CONTACT['restitution']}, "
             f"μ = {CONTACT['friction']}, dt = {report['dt']:.4g} s. Body-steps/s: the core's "
             f"`run_fast` (trajectory {RECORDS} times, contact episodes, energy checks), its kernels alone "
             "(`System.advance`) beside it; in CPU time at 1 thread, wall time at more. pymunk is "
             "single-threaded: it runs at 1 thread only.", ""]
    for name in report["scenes"]:
        lines += _scene_table(report, name)
    lines += ["## Targets", ""]
    for t in report["summary"]["targets"]:
        by = "" if t["met"] else f" by {_fmt(t['missed_by'])}" if t["by"] == "difference" else \
            f" by a factor {_fmt(t['missed_by'])}"
        lines.append(f"- {t['target']}: {_fmt(t['value'])} (goal {_fmt(t['goal'])}) — "
                     f"{'met' if t['met'] else '**missed**'}{by}")
    return "\n".join(lines) + "\n"


def plot(report: dict, path: Path) -> None:
    """A row per scene: throughput and time per step against N, 1 thread solid, more threads dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(report["scenes"])
    fig, axes = plt.subplots(len(names), 2, figsize=(12, 4.6 * len(names)), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for (ax1, ax2), name in zip(axes, names, strict=True):
        for k, engine in enumerate(ENGINES):
            for threads in report["threads"]:
                ok = sorted((r["n"], r["body_steps_per_s"], r["timed_s"] / r["steps"])
                            for r in report["results"] if r["status"] == "ok"
                            and (r["scene"], r["engine"], r["threads"]) == (name, engine, threads))
                if not ok:
                    continue
                n, rate, per_step = (np.array(v) for v in zip(*ok, strict=True))
                style = dict(color=colours[k % len(colours)], marker="o", ls="-" if threads == 1 else "--",
                             mfc=None if threads == 1 else "none")
                label = f"{engine}, {_thread_text(threads)}"
                alpha = report["summary"]["alpha"][name][engine] if threads == 1 else None
                ax1.loglog(n, rate, label=label, **style)
                ax2.loglog(n, per_step, label=label + (f" (α = {_fmt(alpha)})" if alpha is not None else ""),
                           **style)
        for ax, ylabel in ((ax1, "body-steps per second"), (ax2, "seconds per step")):
            ax.set_xlabel("N (bodies)")
            ax.set_ylabel(ylabel)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7)
        ax1.set_title(f"{name}: throughput")
        ax2.set_title(f"{name}: time per step")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(args) -> int:
    """``edem bench``: run every scene, engine, size and thread count, print the tables, write
    OUT/bench.{json,md,png}."""
    sizes, engines = _sizes(args), _names("engines", args.engines, ENGINES)
    names, thread_counts = _names("scenes", args.scenes, SCENES), _threads(args)
    if args.steps is not None and args.steps < 1:
        raise EdemError(f"--steps: must be at least 1, got {args.steps}")
    scenes = {name: dict(SCENES[name]._asdict(), steps=args.steps or SCENES[name].steps,
                         resettle=SCENES[name].resettle) for name in names}
    jobs = [(name, n, threads, engine) for name in names for n in sizes for threads in thread_counts
            for engine in engines
            if not ((not args.sizes and n not in SIZES and ENGINES[engine][1] != "edem")
                    or (ENGINES[engine][1] in SINGLE_THREADED and threads != 1))]
    if not jobs:
        raise EdemError(f"--threads: {', '.join(engines)} run at 1 thread only, and --threads has no 1: "
                        "nothing to run")
    dt = bench_dt()
    check_budget(jobs, scenes, dt)
    out = check_out(args.out, "bench", force=args.force)
    machine = _machine()  # before the workers: its load average is the other processes'
    cache = Cache.open()
    rows, files = [], {}
    with temporary("edem-bench-") as tmp:
        with Progress(len(jobs)) as progress:
            for k, (name, n, threads, engine) in enumerate(jobs, 1):
                shape = ENGINES[engine][0]
                if (name, n, shape) not in files:
                    progress.doing(k, f"building the {name} scene of {n} {shape}s")
                    files[name, n, shape] = Path(tmp) / f"scene_{name}_{shape}_{n}.json"
                    write_scene(files[name, n, shape], name, n, shape, dt, scenes[name]["steps"], cache)
                progress.doing(k, f"{name} in {engine} at N = {n}, {_thread_text(threads)}")
                head = f"{name:4s} {engine:14s} N = {n:6d}, {_thread_text(threads)}:"
                workdir = Path(tmp) / f"{name}_{engine}_{n}_{threads}"
                workdir.mkdir()
                result = run_worker(engine, files[name, n, shape], workdir, threads)
                result.update(scene=name, engine=engine, n=n, threads=threads)
                if result["status"] == "ok":
                    measure(result, n, threads)
                    core = f" (kernels {result['advance_body_steps_per_s']:.3e}, run/advance " \
                        f"{result['run_over_advance']:.2f})" if "run_over_advance" in result else ""
                    print(f"{head} {result['body_steps_per_s']:.3e} body-steps/s{core}, set-up "
                          f"{result['setup_s']:.2f} s, peak {result['maxrss_mb']:.0f} MB, "
                          f"{result['contacts_per_body']:.2f} contacts/body, moving "
                          f"{result['moving_start']:.0%} → {result['moving_end']:.0%}", flush=True)
                else:
                    print(f"{head} {result['status']}: {result['message'][:200]}", flush=True)
                rows.append(result)
    options = (("scenes", args.scenes), ("sizes", args.sizes), ("engines", args.engines),
               ("threads", args.threads), ("steps", args.steps), ("out", args.out))
    command = "edem bench" + "".join(f" --{k} {v}" for k, v in options if v)
    from edem_validation.revision import revision

    report = {"date": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "command": command + " --quick" * args.quick,
              **revision(), "machine": machine, "dt": dt, "scenes": scenes, "threads": thread_counts,
              "warmup": WARMUP, "records": RECORDS, "resettle": RESETTLE, "contact": CONTACT, "tile": TILE,
              "flow_lead": FLOW_LEAD, "flow_gap": FLOW_GAP, "fast": FAST,
              "results": rows}
    report["summary"] = summarise(rows, bool(args.sizes))
    markdown = table(report)
    with staged(out, "bench", force=args.force, sizes=sizes, engines=engines, scenes=names,
                threads=thread_counts) as staging:
        (staging / "bench.json").write_text(json.dumps(report, indent=1) + "\n")
        (staging / "bench.md").write_text(markdown)
        plot(report, staging / "bench.png")
    print()
    print(markdown)
    return 0 if all(r["status"] != "failed" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(worker(sys.argv[1:]))
