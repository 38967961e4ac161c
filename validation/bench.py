"""``edem bench``: throughput of the core against YADE and pymunk on the same settled bed.

The scene: N polydisperse bodies (the mass-model cases' grains, :mod:`edem_validation.make_mass_cases`: √(ab)
4–6 mm, quartz, ellipses a/b 1.2–2.5, circles of the same areas) at rest in a box under gravity, the bed
about 20 grains deep and 0.5 m wide per 1000 bodies. The core pours a tile of TILE bodies from a lattice
and lets it settle once (cached in out/bench_states/); the bed of N bodies is N/TILE copies side by side
(plus a smaller tile for the rest), so every N has nearly the same contacts per body. Every engine starts from
that bed at rest and runs WARMUP untimed steps, then the timed steps, with the same dt (the core's
T_c/50 for the ellipses), contact stiffness, restitution and friction; each engine and N in its own
process with one thread (OMP_NUM_THREADS = NUMBA_NUM_THREADS = 1).

Engines: ``edem-ellipse``, ``edem-circle`` (the core's kernels, :class:`edem.fast.System`), ``yade-circle``,
``yade-clump`` (5-sphere clumps of the ellipses, reference/yade_bench_worker.py in Debian's python3),
``pymunk-circle``, ``pymunk-32gon`` (:func:`edem_reference.pymunk_engine.build`, with pymunk's own product
rule for restitution and friction instead of the per-contact Python callback, and pymunk's default 10 solver
iterations). pymunk has no stiffness: its contacts are impulses.

YADE's clumps lie inside the ellipses they stand for: they first re-settle for RESETTLE s with YADE's
numerical damping (part of their set-up time, reference/yade_bench_worker.py).

Reported per engine and N: body-steps per second in the timed steps (measured in the worker's CPU time,
since the machine may be shared; the wall time is in the JSON too), set-up time (from the worker's
start to the first timed step: imports, building, compiled code, warm-up), peak memory (the worker's
``ru_maxrss``), contacts per body ((2 body–body + body–wall)/N at the end), the ratio of the core's
ellipses to the engine at the same N, and per engine the cost exponent α of time per step ∝ N^α
(least squares over its sizes). Written to ``OUT/bench.json``, ``bench.md`` and ``bench.png``.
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
import time
from glob import glob
from pathlib import Path

import numpy as np

import edem_reference
from edem.errors import EdemError
from edem.safety import check_out, child_guard, owned_prefix, staged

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
SIZES = (1000, 4000, 16000)
CORE_SIZES = SIZES + (64000,)
QUICK_SIZES = (1000, 4000)
STEPS = 1000
WARMUP = 20
RESETTLE = 0.06
"""Simulated time (s) YADE's clumps re-settle (damped) before the warm-up: they lie inside the ellipses."""
TILE = 1000
TILE_WIDTH = 0.5
"""Box width (m) per TILE bodies: a bed about 20 grains deep."""
SETTLE = 0.6
"""Simulated time (s) a tile settles after the pour."""
CONTACT = {"stiffness": 1e6, "restitution": 0.5, "friction": 0.5, "tangential_stiffness_ratio": 1.0}
"""The contact law of the mass-model cases."""
POLYGON = 32
PYMUNK_ITERATIONS = 10
"""pymunk's own default number of solver iterations (the reference adapter raises it for accuracy)."""
TIMEOUT = 3600
SETTLE_CHUNK = 1000
"""Steps of the tile's settling per call of the kernels."""
KNOWN = ("bench.json", "bench.md", "bench.png")
"""What ``edem bench`` writes into its output folder (besides the manifest)."""
EXIT_MISSING = 3
TARGETS = (  # (description, engine the core's ellipses are compared with, sizes, least ratio)
    ("core ellipses ≥ YADE circles", "yade-circle", (4000, 16000), 1.0),
    ("core ellipses ≥ 8 × YADE 5-sphere clumps", "yade-clump", SIZES, 8.0),
    ("core ellipses ≥ 15 × pymunk 32-gons", "pymunk-32gon", SIZES, 15.0),
    ("core ellipses ≥ 1/4 × core circles", "edem-circle", CORE_SIZES, 0.25),
)


# ----------------------------------------------------------------------------------------------------------
# The scene

def _walls(width: float) -> list[dict]:
    return [{"point": [0.0, 0.0], "normal": [0.0, 1.0]}, {"point": [0.0, 0.0], "normal": [1.0, 0.0]},
            {"point": [width, 0.0], "normal": [-1.0, 0.0]}]


def _case(shape_rows: list[dict], width: float, duration: float = SETTLE, check: bool = True):
    """A case of the bed: through the loader (``check``) or built directly (a composed bed's tiles touch)."""
    from edem.case import Body, Case, ContactLaw, Wall, case_from_dict
    from edem.shapes import Shape
    from edem_validation.make_mass_cases import body_dicts

    if check:
        return case_from_dict({"name": "bench", "duration": duration, "contact": dict(CONTACT),
                               "walls": _walls(width), "bodies": body_dicts(shape_rows)})
    bodies = tuple(Body(Shape(r["shape"], r["a"], r["a"] if r["b"] == "" else r["b"]), r["density"],
                        (r["x"], r["y"]), math.radians(r["angle"])) for r in shape_rows)
    walls = tuple(Wall(tuple(w["point"]), tuple(w["normal"])) for w in _walls(width))
    law = ContactLaw(CONTACT["stiffness"], CONTACT["restitution"], CONTACT["friction"],
                     CONTACT["tangential_stiffness_ratio"])
    return Case(name="bench", description="", duration=duration, contact=law, bodies=bodies, walls=walls)


def _tile(n: int, shape: str, cache: Path) -> list[dict]:
    """``n`` bodies poured into a box TILE_WIDTH·n/TILE wide and settled for SETTLE s with the core."""
    from edem_validation.make_mass_cases import lattice

    width = TILE_WIDTH * n / TILE
    rows = lattice(21, n, shape, 0.0, width, 0.0)
    key = hashlib.sha256(json.dumps([rows, CONTACT, SETTLE, width]).encode()).hexdigest()[:16]
    path = cache / f"tile_{shape}_{n}_{key}.json"
    if path.is_file():
        return json.loads(path.read_text())
    from edem.fast import System
    from edem.state import State
    from edem.timestep import default_dt

    case = _case(rows, width)
    dt = default_dt(case)
    state = State.from_case(case)
    system = System(case, state, dt)
    system.forces()
    total = math.ceil(SETTLE / dt)
    for done in range(0, total, SETTLE_CHUNK):  # back in Python now and then: Ctrl-C stops it
        system.advance(min(SETTLE_CHUNK, total - done))
    for row, (x, y), angle in zip(rows, state.pos, state.angle, strict=True):
        row.update(x=float(x), y=float(y), angle=math.degrees(float(angle)))
    cache.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(rows))
    return rows


def scene(n: int, shape: str, cache: Path) -> tuple[list[dict], float]:
    """The settled bed of ``n`` bodies (rows as in a bodies CSV) and its box width."""
    sizes = [TILE] * (n // TILE) + ([n % TILE] if n % TILE else [])
    rows, x0 = [], 0.0
    for size in sizes:
        for row in _tile(size, shape, cache):
            rows.append(dict(row, x=row["x"] + x0))
        x0 += TILE_WIDTH * size / TILE
    return rows, x0


def write_scene(path: Path, n: int, shape: str, dt: float, steps: int, cache: Path) -> None:
    """The scene file every worker reads: bodies with their true 2D masses, walls, contact law, dt."""
    from edem.restitution import damping_ratio

    rows, width = scene(n, shape, cache)
    case = _case(rows, width, check=False)
    bodies = {"shape": shape, "a": [b.shape.a for b in case.bodies], "b": [b.shape.b for b in case.bodies],
              "x": [b.position[0] for b in case.bodies], "y": [b.position[1] for b in case.bodies],
              "angle": [b.angle for b in case.bodies], "mass": [b.mass for b in case.bodies],
              "inertia": [b.inertia for b in case.bodies], "density": case.bodies[0].density}
    contact = {"kn": CONTACT["stiffness"], "ks": CONTACT["stiffness"] * CONTACT["tangential_stiffness_ratio"],
               "zeta": damping_ratio(CONTACT["restitution"]), "friction": CONTACT["friction"],
               "restitution": CONTACT["restitution"]}
    path.write_text(json.dumps({"n": n, "width": width, "bodies": bodies, "walls": _walls(width),
                                "contact": contact, "gravity": [0.0, -9.81], "dt": dt, "steps": steps,
                                "warmup": WARMUP, "resettle": RESETTLE}))


def bench_dt() -> float:
    """The common dt: the core's default (T_c/50 of the stiffest mode, which depends on the bodies' sizes
    and masses only) for a tile of ellipses and of circles, the smaller."""
    from edem.timestep import default_dt
    from edem_validation.make_mass_cases import lattice

    return min(default_dt(_case(lattice(21, TILE, shape, 0.0, TILE_WIDTH, 0.0), TILE_WIDTH, check=False))
               for shape in ("ellipse", "circle"))


# ----------------------------------------------------------------------------------------------------------
# Workers (each in its own process)

def _edem_worker(scene_path: Path) -> dict:
    start = time.perf_counter()
    from edem import __version__
    from edem.fast import System
    from edem.state import State

    spec = json.loads(scene_path.read_text())
    rows = [{"shape": spec["bodies"]["shape"], "a": a, "b": b, "density": spec["bodies"]["density"], "x": x,
             "y": y, "angle": math.degrees(t)} for a, b, x, y, t in
            zip(*(spec["bodies"][k] for k in ("a", "b", "x", "y", "angle")), strict=True)]
    case = _case(rows, spec["width"], check=False)
    state = State.from_case(case)
    system = System(case, state, spec["dt"])
    system.forces()
    system.advance(spec["warmup"])
    setup = time.perf_counter() - start
    before = system.settled
    t0, c0 = time.perf_counter(), time.process_time()
    system.advance(spec["steps"])
    timed, cpu = time.perf_counter() - t0, time.process_time() - c0
    body, wall = system.contacts()
    followed, seeded = (now - then for now, then in zip(system.settled, before, strict=True))
    return {"setup_s": setup, "wall_s": timed, "timed_s": cpu,
            "contacts_per_body": (2 * body + wall) / state.n,
            "version": f"edem {__version__} (kernels)", "neighbour_builds": system.builds,
            "followed_per_body_step": followed / (state.n * spec["steps"]),
            "seed_tests_per_body_step": seeded / (state.n * spec["steps"])}


def _pymunk_worker(scene_path: Path, polygon: int) -> dict:
    start = time.perf_counter()
    try:
        import pymunk
    except ImportError:
        raise SystemExit(EXIT_MISSING) from None
    from edem_reference.pymunk_engine import build

    spec = json.loads(scene_path.read_text())
    rows = [{"shape": spec["bodies"]["shape"], "a": a, "b": b, "density": spec["bodies"]["density"], "x": x,
             "y": y, "angle": math.degrees(t)} for a, b, x, y, t in
            zip(*(spec["bodies"][k] for k in ("a", "b", "x", "y", "angle")), strict=True)]
    model = build(_case(rows, spec["width"], check=False), resolution=polygon, iterations=PYMUNK_ITERATIONS)
    model.space.on_collision(pre_solve=pymunk.empty_callback)  # no Python in the loop: shapes' own values,
    for shape in model.owner:  # which pymunk multiplies: √e·√e = e, √μ·√μ = μ on every contact
        shape.elasticity = math.sqrt(spec["contact"]["restitution"])
        shape.friction = math.sqrt(spec["contact"]["friction"])
    dt = spec["dt"]
    for _ in range(spec["warmup"]):
        model.space.step(dt)
    setup = time.perf_counter() - start
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(spec["steps"]):
        model.space.step(dt)
    timed, cpu = time.perf_counter() - t0, time.process_time() - c0
    touching = [0]

    def count(arbiter):
        touching[0] += arbiter.contact_point_set.points != []

    for body in model.bodies:
        body.each_arbiter(count)
    return {"setup_s": setup, "wall_s": timed, "timed_s": cpu,
            "contacts_per_body": touching[0] / len(model.bodies),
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


def run_worker(engine: str, scene_path: Path, workdir: Path) -> dict:
    """Run one engine on one scene in a child process; its result, or status "missing" / "failed"."""
    shape, kind = ENGINES[engine]
    out = workdir / f"{engine}.json"
    env = dict(os.environ, OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               MKL_NUM_THREADS="1")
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
        proc = subprocess.run(command, env=env, cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT,
                              preexec_fn=child_guard())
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


# ----------------------------------------------------------------------------------------------------------
# The command

def _sizes(args) -> list[int]:
    if args.sizes:
        try:
            sizes = sorted({int(s) for s in args.sizes.split(",") if s.strip()})
        except ValueError:
            sizes = []
        if not sizes or min(sizes) < 2:
            raise EdemError(f"--sizes: takes comma-separated integers >= 2, got {args.sizes!r}")
        return sizes
    return list(QUICK_SIZES if args.quick else CORE_SIZES)


def _engines(args) -> list[str]:
    if not args.engines:
        return list(ENGINES)
    names = [e.strip() for e in args.engines.split(",") if e.strip()]
    unknown = [e for e in names if e not in ENGINES]
    if unknown:
        raise EdemError(f"--engines: unknown engines {unknown} (known: {', '.join(ENGINES)})")
    return names


def fit_exponent(sizes, seconds_per_step) -> float | None:
    """α of time per step ∝ N^α by least squares in log-log, None with fewer than two sizes."""
    if len(sizes) < 2:
        return None
    return float(np.polyfit(np.log(sizes), np.log(seconds_per_step), 1)[0])


def summarise(rows: list[dict], explicit_sizes: bool) -> dict:
    """Ratios to the core's ellipses, each engine's α, and the targets with how far each is from being met."""
    best = {(r["engine"], r["n"]): r for r in rows if r["status"] == "ok"}
    for r in rows:
        core = best.get(("edem-ellipse", r["n"]))
        if r["status"] == "ok" and core:
            r["ratio_core_ellipses"] = core["body_steps_per_s"] / r["body_steps_per_s"]
    alphas = {}
    for engine in ENGINES:
        ok = sorted((r["n"], r["timed_s"] / r["steps"]) for r in rows
                    if r["engine"] == engine and r["status"] == "ok")
        alphas[engine] = fit_exponent([n for n, _ in ok], [t for _, t in ok])
    targets = []
    for text, peer, sizes, least in TARGETS:
        for n in sizes if not explicit_sizes else sorted({r["n"] for r in rows}):
            core, other = best.get(("edem-ellipse", n)), best.get((peer, n))
            if core is None or other is None:
                continue
            ratio = core["body_steps_per_s"] / other["body_steps_per_s"]
            targets.append({"target": f"{text} at N = {n}", "value": ratio, "goal": least,
                            "met": ratio >= least, "missed_by": None if ratio >= least else least / ratio})
    alpha = alphas.get("edem-ellipse")
    if alpha is not None:
        targets.append({"target": "core ellipses: cost exponent α ≤ 1.05", "value": alpha, "goal": 1.05,
                        "met": alpha <= 1.05, "missed_by": None if alpha <= 1.05 else alpha - 1.05})
    core_rows = [r for r in rows if r["engine"] == "edem-ellipse" and r["status"] == "ok"]
    big = max(core_rows, key=lambda r: r["n"], default=None)
    if big is not None and big["n"] >= 64000:
        mb = big["maxrss_mb"]
        targets.append({"target": f"core ellipses: peak memory < 500 MB at N = {big['n']}", "value": mb,
                        "goal": 500.0, "met": mb < 500.0, "missed_by": None if mb < 500.0 else mb / 500.0})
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
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(), "versions": versions}


def _fmt(value, digits=3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}g}"


def table(report: dict) -> str:
    """The Markdown report: the table, the exponents and the targets."""
    machine = report["machine"]
    from edem_validation.revision import revision_text

    lines = [f"# `edem bench` ({report['date']})", "", f"Command: `{report['command']}`  ",
             f"Commit: {revision_text(report)}  ",
             f"Machine: {machine['cpu']}, {machine['cores']} cores, one thread per engine; "
             f"{machine['platform']}  ",
             "Scene: settled bed of polydisperse grains (√(ab) 4–6 mm, ellipses a/b 1.2–2.5), "
             f"k_n = {CONTACT['stiffness']:.0e} N/m, e = {CONTACT['restitution']}, "
             f"μ = {CONTACT['friction']}, dt = {report['dt']:.4g} s, {report['steps']} timed steps "
             f"(CPU time) after {WARMUP} warm-up steps (YADE's clumps re-settle {RESETTLE} s first).", "",
             "| engine | N | status | body-steps/s | set-up s | peak MB | contacts/body "
             "| core ellipses ÷ this |", "|---|---:|---|---:|---:|---:|---:|---:|"]
    for r in report["results"]:
        if r["status"] == "ok":
            cells = (f"{r['body_steps_per_s']:.3e}", f"{r['setup_s']:.2f}", f"{r['maxrss_mb']:.0f}",
                     f"{r['contacts_per_body']:.2f}", _fmt(r.get("ratio_core_ellipses")))
            lines.append(f"| {r['engine']} | {r['n']} | ok | " + " | ".join(cells) + " |")
        else:
            lines.append(f"| {r['engine']} | {r['n']} | **{r['status']}**: {r['message'][:120]} | | | | | |")
    alphas = ", ".join(f"{e} {_fmt(a)}" for e, a in report["summary"]["alpha"].items() if a is not None)
    lines += ["", f"Cost exponent α (time per step ∝ N^α): {alphas}", ""]
    settled = [f"N = {r['n']}: {r['followed_per_body_step']:.3f} followed, "
               f"{r['seed_tests_per_body_step']:.4f} by the seed's test" for r in report["results"]
               if r["engine"] == "edem-ellipse" and r["status"] == "ok"]
    if settled:
        lines += ["Core ellipses, pairs within reach settled per body-step by following the two common "
                  "points of the step before (Newton's method, certified) or by the seed's test: "
                  + "; ".join(settled), ""]
    lines += ["## Targets", ""]
    for t in report["summary"]["targets"]:
        by = "" if t["met"] else f" by {_fmt(t['missed_by'])}" if "α" in t["target"] else \
            f" by a factor {_fmt(t['missed_by'])}"
        lines.append(f"- {t['target']}: {_fmt(t['value'])} (goal {_fmt(t['goal'])}) — "
                     f"{'met' if t['met'] else '**missed**'}{by}")
    return "\n".join(lines) + "\n"


def plot(report: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.8))
    for engine in ENGINES:
        ok = sorted((r["n"], r["body_steps_per_s"], r["timed_s"] / r["steps"]) for r in report["results"]
                    if r["engine"] == engine and r["status"] == "ok")
        if not ok:
            continue
        n, rate, per_step = (np.array(v) for v in zip(*ok, strict=True))
        alpha = report["summary"]["alpha"][engine]
        ax1.loglog(n, rate, "o-", label=engine)
        ax2.loglog(n, per_step, "o-", label=f"{engine} (α = {_fmt(alpha)})")
    for ax, ylabel in ((ax1, "body-steps per second"), (ax2, "seconds per step")):
        ax.set_xlabel("N (bodies)")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    ax1.set_title("throughput, settled bed, one thread")
    ax2.set_title("time per step")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(args) -> int:
    """``edem bench``: run every engine at every size, print the table, write OUT/bench.{json,md,png}."""
    sizes, engines = _sizes(args), _engines(args)
    steps = args.steps if args.steps is not None else STEPS
    if steps < 1:
        raise EdemError(f"--steps: must be at least 1, got {steps}")
    out = check_out(args.out, "bench", force=args.force, known=KNOWN)
    cache = ROOT / "out" / "bench_states"
    dt = bench_dt()
    rows = []
    with tempfile.TemporaryDirectory(prefix=owned_prefix("edem-bench-")) as tmp:
        for n in sizes:
            scenes = {}
            for engine in engines:
                if not args.sizes and n not in SIZES and not engine.startswith("edem"):
                    continue
                shape = ENGINES[engine][0]
                if shape not in scenes:
                    scenes[shape] = Path(tmp) / f"scene_{shape}_{n}.json"
                    write_scene(scenes[shape], n, shape, dt, steps, cache)
                workdir = Path(tmp) / f"{engine}_{n}"
                workdir.mkdir()
                result = run_worker(engine, scenes[shape], workdir)
                result.update(engine=engine, n=n)
                if result["status"] == "ok":
                    result["body_steps_per_s"] = n * result["steps"] / result["timed_s"]
                    print(f"{engine:14s} N = {n:6d}: {result['body_steps_per_s']:.3e} body-steps/s, set-up "
                          f"{result['setup_s']:.2f} s, peak {result['maxrss_mb']:.0f} MB, "
                          f"{result['contacts_per_body']:.2f} contacts/body", flush=True)
                else:
                    print(f"{engine:14s} N = {n:6d}: {result['status']}: {result['message'][:200]}",
                          flush=True)
                rows.append(result)
    options = (("sizes", args.sizes), ("engines", args.engines), ("steps", args.steps), ("out", args.out))
    command = "edem bench" + "".join(f" --{k} {v}" for k, v in options if v)
    from edem_validation.revision import revision

    report = {"date": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "command": command + " --quick" * args.quick,
              **revision(), "machine": _machine(), "dt": dt, "steps": steps, "warmup": WARMUP,
              "resettle": RESETTLE, "contact": CONTACT, "tile": TILE, "results": rows}
    report["summary"] = summarise(rows, bool(args.sizes))
    markdown = table(report)
    with staged(out, "bench", force=args.force, known=KNOWN, sizes=sizes, engines=engines) as staging:
        (staging / "bench.json").write_text(json.dumps(report, indent=1) + "\n")
        (staging / "bench.md").write_text(markdown)
        plot(report, staging / "bench.png")
    print()
    print(markdown)
    return 0 if all(r["status"] != "failed" for r in rows) else 1


if __name__ == "__main__":
    sys.exit(worker(sys.argv[1:]))
