"""``edem bench``'s engines, sizes and scenes, and the run budget its runs are held to; the command is
:mod:`edem_validation.bench_command`, the timed workers :mod:`edem_validation.bench_workers`, the summary
and the report :mod:`edem_validation.bench_report`. The bench times the core against YADE and pymunk on
three scenes, at 1 and more threads.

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
  floor and the left wall kept), collapses in the core for FLOW_LEAD = 0.15 s (``CompiledSystem.advance``,
  cached like the tiles, with the velocities and spins), and every engine starts from that state, velocities
  and spins included, on the same floor (an infinite line in the core and YADE, a box 1000 × the scene's
  extent long in pymunk, so no grain leaves it) and the left wall. At N = 1000 the timed steps start (after
  the warm-up) with 21 % of the ellipses (30 % of the circles) faster than 5 cm/s and 33 % (52 %) faster than
  1 cm/s, mean speed 0.09 m/s (0.13 m/s), the fastest ≈ 1.1 m/s (1.3 m/s), 740 × (1900 ×) the bed's kinetic
  energy, the toe 6 cm (9 cm) past the removed wall, and end the same (20 %, 29 %). A smaller N is one
  narrower tile, of which more collapses (N = 500: 41 % of the ellipses, 65 % of the circles; N = 150: 78 %,
  95 %). A longer lead moves hardly more of a 1000-body tile (17–26 % of the ellipses from 0.02 s to 0.3 s):
  what moves is the wedge that slumps off the bed's right face (the bed is 0.2 m deep and 0.5 m wide), the
  rest stays at rest. For N > TILE the scene is N/TILE copies of the pre-flowed tile (plus the smaller tile
  for the rest), each FLOW_GAP = 0.1 m from the rightmost grain of the one before: a row of equal dam breaks,
  the same flow per body for every N. The first tile keeps the left wall; the others' left faces, held by that
  wall in the pre-flow, are free from the warm-up on and start to collapse leftwards too (≈ 1 mm in the timed
  steps); a toe (its front at ≈ 1 m/s) and the next face do not meet within ≈ 0.07 s of timing (9000 steps).
  Pre-flowing the composed bed as a whole instead would move its right end only (the moving fraction ∝ 1/N) at
  N/TILE times the cost, and pre-flowing the tiles side by side would need walls between them (the walls are
  infinite lines). The pre-flow runs once per shape and tile size: ≈ 5 s for a 1000-body tile of ellipses, 2 s
  of circles (1 thread; 19400 and 16000 steps of the tile's own dt), the same for every N ≥ TILE (N = 16000
  and 64000 copy that tile), after the tile's settling (which the bed needs anyway).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

import edem_reference
from edem import (
    BUDGET_VARIABLE,
    CSV_COLUMNS,
    Body,
    Case,
    ContactLaw,
    EdemError,
    Shape,
    Wall,
    budget,
    case_from_dict,
    load_engine,
    note,
    parse_engine,
    step_cost,
)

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
(9 kB per body: edem.run's trajectory and impacts), the scene's rows here 1.3 kB per body (492 MB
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
"""Trajectory samples of the core's timed edem.run (besides the one at its start)."""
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
SETTLE_CHUNK = 1000
"""Steps of the tile's settling per call of the kernels."""
# ----------------------------------------------------------------------------------------------------------
# The scenes

def _walls(width: float) -> list[dict]:
    """The box: floor, left wall, right wall."""
    return [{"point": [0.0, 0.0], "normal": [0.0, 1.0]}, {"point": [0.0, 0.0], "normal": [1.0, 0.0]},
            {"point": [width, 0.0], "normal": [-1.0, 0.0]}]


def bench_case(shape_rows: list[dict], walls: list[dict], duration: float = SETTLE, check: bool = True):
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
    from edem import CompiledSystem, State, default_dt, thread_count

    case = bench_case(rows, _walls(width))
    dt = default_dt(case)
    state = State.from_case(case)
    system = CompiledSystem(case, state, dt, threads=thread_count())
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
    from edem import CompiledSystem, State, default_dt, thread_count

    case = bench_case(rows, walls, duration=lead, check=False)  # settled: the bodies touch
    dt = default_dt(case)
    state = State.from_case(case)
    start, threads = time.perf_counter(), thread_count()
    system = CompiledSystem(case, state, dt, threads=threads)
    system.forces()
    total = math.ceil(lead / dt)
    for done in range(0, total, SETTLE_CHUNK):  # back in Python now and then: Ctrl-C stops it
        system.advance(min(SETTLE_CHUNK, total - done))
    seconds = time.perf_counter() - start
    rows = [dict(row, x=float(x), y=float(y), angle=math.degrees(float(angle)), vx=float(vx), vy=float(vy),
                 spin=float(spin)) for row, (x, y), angle, (vx, vy), spin
            in zip(rows, state.pos, state.angle, state.vel, state.omega, strict=True)]
    print(f"pre-flowed a tile of {n} {shape}s for {lead} s ({total} steps) in {seconds:.1f} s, "
          f"{thread_text(threads)}: {motion(state.vel, state.omega, state.mass, state.inertia)}", flush=True)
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
    from edem import damping_ratio

    spec = SCENES[name]
    rows, width = scene(n, shape, cache, spec.settled, spec.lead)
    box = _walls(width)
    walls = box if spec.right_wall else box[:2]
    case = bench_case(rows, walls, check=False)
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


def bench_dt() -> float:
    """The common dt: the core's default (T_c/50 of the stiffest mode, which depends on the bodies' sizes
    and masses only) for a tile of ellipses and of circles, the smaller."""
    from edem import default_dt
    from edem_validation.make_mass_cases import lattice

    return min(default_dt(bench_case(lattice(21, TILE, shape, 0.0, TILE_WIDTH, 0.0), _walls(TILE_WIDTH),
                                check=False)) for shape in ("ellipse", "circle"))


# ----------------------------------------------------------------------------------------------------------
# The run budget

def job_steps(scene: dict, engine: str, dt: float) -> int:
    """Steps the worker of ``engine`` takes in ``scene``: the warm-up and the timed steps (twice for the core:
    edem.run, then CompiledSystem.advance), after YADE's clumps' re-settling."""
    shape, kind = ENGINES[engine]
    steps = WARMUP + scene["steps"] * (2 if kind == "edem" else 1)
    return steps + (round(scene["resettle"] / dt) if (kind, shape) == ("yade", "ellipse") else 0)


def job_cost(engine: str, n: int) -> float:
    """Body-steps of one step of ``engine`` on ``n`` bodies, as the run budget counts them
    (:func:`edem.step_cost`, the engine of :data:`BUDGET_SPECS`)."""
    name, resolution = parse_engine(BUDGET_SPECS[engine])
    counted = load_engine(name)
    grain = Shape("ellipse", 2.0, 1.0) if ENGINES[engine][0] == "ellipse" else Shape("circle", 1.0, 1.0)
    return step_cost(counted, n * counted.element_count()(grain, resolution), n)


def check_budget(jobs: list[tuple], scenes: dict, dt: float) -> None:
    """Refuse, before anything runs, a bench whose costliest run (scene, N, threads, engine) is estimated
    above the run budget (:func:`edem.budget`: EDEM_MAX_BODY_STEPS, else 1e10), naming ``--steps`` or
    ``--sizes``, whichever lies farther beyond its default."""
    def estimate(job):
        name, n, _, engine = job
        return job_steps(scenes[name], engine, dt) * job_cost(engine, n)

    limit = budget()
    worst = max(jobs, key=estimate)
    if estimate(worst) <= limit:
        return
    name, n, _, engine = worst
    steps = job_steps(scenes[name], engine, dt)
    option = "--steps" if scenes[name]["steps"] / SCENES[name].steps > n / max(CORE_SIZES) else "--sizes"
    raise EdemError(f"{option}: the {name} scene at N = {n} in {engine} would take {estimate(worst):.3g} "
                    f"body-steps ({steps} steps × {job_cost(engine, n):.3g} a step), above the run budget "
                    f"{limit:.3g} ({BUDGET_VARIABLE} to raise it)")


def thread_text(threads: int) -> str:
    return f"{threads} thread{'s' * (threads > 1)}"
