"""The run budget and the options, one test each: the run budget counts each engine's real cost (a
step's fixed cost, a clump's spheres, an all-pairs engine's pairs, a level set's grid) and names the field
most responsible; ``edem bench`` writes only into --out and the user's cache folder, keeps to the run budget
and the machine's memory, prints its progress and refuses nonsense naming the option; ``edem validate``'s
--workers, --tolerance-scale and --tolerances; the thread counts and their variables. Nothing here asserts
on speed: a budget is tested by the estimate it computes (each test prints it)."""

import json
import math
import os
import subprocess
import sys
import threading
from pathlib import Path
from types import SimpleNamespace

import pytest

from edem import _guards as guards
from edem import _threads as threads
from edem import load_engine, parse_engine
from edem._case import case_from_dict, load_case
from edem._errors import CaseError, EdemError
from edem._shapes import Shape
from edem.cli import main, parser
from edem_reference import yade_bench_worker
from edem_reference.yade_engine import clump_spheres, sphere_count
from edem_reference.yade_levelset import grid_points, level_set, surface_nodes
from edem_validation import bench, command
from tests.conftest import ROOT
from tests.core.test_case_errors import GOOD

EDEM = str(Path(sys.executable).with_name("edem"))
DROP = ROOT / "validation" / "cases" / "drop_ar20_mu05.toml"
TINY = ["--scenes", "bed", "--engines", "edem-circle", "--sizes", "40", "--steps", "5"]
"""A bench of one run of a few seconds: 40 circles (the smallest tile is 38), five timed steps."""


@pytest.fixture(autouse=True)
def _fresh_notes():
    """Every test sees its own notes (edem._threads notes a cap once per process)."""
    threads._note_once.cache_clear()


def _bodies(n: int, shape: str = "ellipse", a: float = 0.01, b: float = 0.005) -> list[dict]:
    return [{"shape": shape, "a": a, **({"b": b} if shape != "circle" else {}), "density": 2650.0,
             "position": [0.1 * k, 0.05]} for k in range(n)]


def _case(bodies: list[dict], **top):
    data = {"name": "budget", "duration": 0.3, "contact": {"stiffness": 1e7, "restitution": 0.8},
            "walls": [{"point": [0.0, 0.0], "normal": [0.0, 1.0]}], "bodies": bodies} | top
    return case_from_dict(data)


# ----------------------------------------------------------------------------------------------------------
# The run budget

def test_a_step_costs_its_fixed_overhead():
    """One body, no walls, no gravity, 9.6e9 steps: 9.6e9 body-steps were accepted as about half an hour
    (a step of one body costs the core about 2 µs, not 0.18); now 12 body-steps a step, refused."""
    lone = _case(_bodies(1), duration=96000.0, dt=1e-5, gravity=[0.0, 0.0], walls=[], output_interval=1000.0)
    with pytest.raises(CaseError) as exc:
        guards.preflight(lone, load_engine("edem"), None)
    print(exc.value)
    assert exc.value.field == "duration" and "(12 per step × 9.6e+09 steps" in str(exc.value)


def test_the_tangential_stiffness_ratio_is_named_when_it_sets_the_time_step(tmp_path, capsys):
    """k_t/k_n = 1e12 was refused blaming contact.stiffness = 1e7; the tangential spring sets T_c there."""
    path = tmp_path / "case.toml"
    path.write_text(GOOD.replace("dt = 1.0e-6\n", "").replace("duration = 0.001", "duration = 0.3")
                    .replace("restitution = 0.8", "restitution = 0.8\ntangential_stiffness_ratio = 1.0e12"))
    status = main(["run", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    print(status, err.strip())
    assert status == 2 and ": contact.tangential_stiffness_ratio: the run would take" in err
    assert not (tmp_path / "out").exists()


def test_a_yade_clump_counts_the_spheres_of_a_rectangle():
    """A rectangle in yade-clump:n is a grid of about n² spheres; the budget counted it as one body (only
    ellipses were counted as their spheres)."""
    square = _case(_bodies(1, "rectangle", 0.02, 0.02))
    with pytest.raises(CaseError) as exc:
        guards.preflight(square, load_engine("yade-clump"), 1000)
    print(exc.value)
    assert exc.value.field == "--engine" and "(1.00028e+06 per step" in str(exc.value)
    for shape in (Shape("rectangle", 0.02, 0.005), Shape("rectangle", 0.005, 0.02),
                  Shape("ellipse", 0.01, 0.005), Shape("ellipse", 0.01, 0.01), Shape("circle", 0.01, 0.01)):
        for n in (1, 3, 9, 33, 100):
            assert sphere_count(shape, n) == len(clump_spheres(SimpleNamespace(shape=shape), n)), (shape, n)


def test_the_reference_path_counts_every_pair():
    """edem-readable tests every pair in Python (3 µs each): the 600-grain pour was estimated at 6e7
    body-steps (seconds) and would take hours; the core's own run passes."""
    pour = load_case(ROOT / "validation" / "cases" / "pour_ellipses.toml")
    with pytest.raises(CaseError) as exc:
        guards.preflight(pour, load_engine("edem-readable"), None)
    print(exc.value)
    assert exc.value.field == "bodies" and "(2.87599e+06 per step" in str(exc.value)
    guards.preflight(pour, load_engine("edem"), None)


def test_huge_clumps_and_level_sets_are_refused_up_front(tmp_path, capsys):
    """yade-clump:100000 passed the budget (YADE's collider then meets ~n²/3 overlapping member pairs) and
    yade-levelset:100000 asked numpy for 596 GiB: both now exceed their engine's largest resolution."""
    for spec, largest in (("yade-clump:100000", 1024), ("yade-levelset:100000", 640)):
        with pytest.raises(EdemError, match=f"exceeds the largest resolution, [a-z-]+:{largest}") as exc:
            parse_engine(spec)
        print(exc.value)
        assert main(["run", str(DROP), "--engine", spec, "--out", str(tmp_path / "out")]) == 2
        assert capsys.readouterr().err.startswith("edem: error: --engine: ")
    assert not (tmp_path / "out").exists()


def test_level_set_grids_are_bounded_before_they_are_built():
    """Ten a/b = 2 ellipses at the largest resolution would build 6.6e7 grid points (9 GB in edem): refused
    before any is built, naming --engine; at the default resolution they pass. The count is the grid built."""
    ten = _case(_bodies(10, "ellipse", 0.0141, 0.00707))
    with pytest.raises(CaseError) as exc:
        guards.preflight(ten, load_engine("yade-levelset"), 640)
    print(exc.value)
    assert exc.value.field == "--engine" and "fields of 6.58e+07 points" in str(exc.value)
    guards.preflight(ten, load_engine("yade-levelset"), 40)
    body = ten.bodies[0]
    for n in (4, 10, 40, 160):
        grid = level_set(body, n)
        assert grid_points(body.shape, n) == math.prod(grid["n"])
        assert surface_nodes(body.shape, n) == grid["nodes"]


# ----------------------------------------------------------------------------------------------------------
# edem validate's options

def test_validate_workers_are_capped_at_the_cores_and_the_runs(tmp_path, capsys):
    """--workers 1000 on a plan of a few runs started a process per run; now at most the cores and the
    runs, with a note. A non-positive count is exit status 2."""
    argv = ["validate", "--cases", "collide_headon", "--engines", "edem,analytic",
            "--out", str(tmp_path / "r")]
    plan = command.plan_run(parser().parse_args(argv + ["--workers", "1000"]))
    err = capsys.readouterr().err
    print(f"{len(plan.jobs)} runs, {threads.cores()} cores: {plan.workers} workers; {err.strip()}")
    assert plan.workers == min(threads.cores(), len(plan.jobs)) and "--workers 1000 capped at" in err
    assert command.plan_run(parser().parse_args(argv)).workers == plan.workers
    assert "capped" not in capsys.readouterr().err  # the default is not a request
    for bad in ("0", "-3"):
        assert main(argv + ["--workers", bad]) == 2
        assert capsys.readouterr().err.startswith("edem: error: --workers: must be at least 1")


def test_tolerances_that_are_not_a_text_file_are_named(tmp_path, capsys):
    """--tolerances a folder, a binary file, /dev/null or a FIFO: IsADirectoryError and UnicodeDecodeError
    tracebacks (and a FIFO blocks its reader); now one line naming --tolerances, exit status 2, nothing
    opened that could block (the FIFO in a process of its own, with a timeout, should that regress)."""
    folder, binary, fifo = tmp_path / "folder", tmp_path / "binary.toml", tmp_path / "fifo"
    folder.mkdir()
    binary.write_bytes(b"\xff\xfe\x00\x81 binary")
    os.mkfifo(fifo)
    argv = ["validate", "--cases", "collide_headon", "--engines", "analytic", "--out", str(tmp_path / "r")]
    for path in (folder, binary, Path("/dev/null"), fifo):
        if path == fifo:
            proc = subprocess.run([EDEM, *argv, "--tolerances", str(path)], capture_output=True, text=True,
                                  timeout=120)
            status, err = proc.returncode, proc.stderr
        else:
            status, err = main([*argv, "--tolerances", str(path)]), capsys.readouterr().err
        print(path.name, status, err.strip())
        assert status == 2 and err.startswith(f"edem: error: --tolerances: {path}")
        assert err.count("\n") == 1
    assert not (tmp_path / "r").exists()


# ----------------------------------------------------------------------------------------------------------
# Threads

def test_thread_counts_above_the_cores_are_capped_with_a_note(tmp_path, capsys, monkeypatch):
    """--threads 1000 and EDEM_THREADS=1000 were capped silently (at numba's count, which a NUMBA_NUM_THREADS
    of 1000 raised to 1000 threads on 2 cores); now at the cores and numba's count, with a note."""
    cores = threads.cores()
    assert threads.thread_count("1000") == cores
    assert f"--threads 1000 is more than the {cores} thread" in capsys.readouterr().err
    monkeypatch.setenv("EDEM_THREADS", "1000")
    assert threads.thread_count() == cores
    assert "EDEM_THREADS 1000 is more than" in capsys.readouterr().err
    monkeypatch.setenv("NUMBA_NUM_THREADS", "1000")
    assert threads.numba_threads() == 1000 and threads.thread_count() == cores
    err = capsys.readouterr().err
    print(err.strip())
    assert "NUMBA_NUM_THREADS 1000 is more than" in err
    monkeypatch.setenv("NUMBA_NUM_THREADS", "1")
    assert threads.thread_count("2") == 1


@pytest.mark.parametrize(("variable", "value"), [("EDEM_THREADS", "abc"), ("EDEM_THREADS", "0")])
def test_a_bad_edem_threads_stops_validate_before_it_runs(variable, value, tmp_path, capsys, monkeypatch):
    """A bad EDEM_THREADS made every core run of validate an error (exit 1 after the whole plan); now one
    line naming it before anything runs."""
    monkeypatch.setenv(variable, value)
    status = main(["validate", "--cases", "collide_headon", "--engines", "edem,analytic", "--workers", "1",
                   "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    print(status, err.strip())
    assert status == 2 and variable in err and repr(value) in err and err.count("\n") == 1
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("value", ["0", "abc", "-2"])
@pytest.mark.parametrize("command_line", [["validate", "--cases", "collide_headon", "--engines", "analytic"],
                                          ["bench", *TINY, "--threads", "1"]], ids=["validate", "bench"])
def test_a_bad_numba_num_threads_is_one_line_exit_2(command_line, value, tmp_path):
    """numba reads NUMBA_NUM_THREADS when it is imported: 0 was a ValueError traceback from
    numba/np/ufunc/parallel.py, 'abc' a warning and numba's default; now one line naming it, exit 2."""
    proc = subprocess.run([EDEM, *command_line, "--out", str(tmp_path / "out")], capture_output=True,
                          text=True, timeout=300, env=dict(os.environ, NUMBA_NUM_THREADS=value))
    print(proc.returncode, proc.stderr.strip())
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert f"NUMBA_NUM_THREADS = {value!r} is not a positive integer" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_a_bad_numba_num_threads_in_edem_run_is_one_line_exit_2(tmp_path):
    """The same for ``edem run``, whose case reader imports numba first (through edem._geometry)."""
    proc = subprocess.run([EDEM, "run", str(DROP), "--out", str(tmp_path / "out")], capture_output=True,
                          text=True, timeout=300, env=dict(os.environ, NUMBA_NUM_THREADS="0"))
    print(proc.returncode, proc.stderr.strip())
    assert proc.returncode == 2 and "NUMBA_NUM_THREADS = '0'" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------------------------------------
# edem bench

def _tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns for p in folder.rglob("*")} if folder.exists() \
        else {}


def test_bench_writes_its_cache_into_the_users_cache_folder(tmp_path, monkeypatch):
    """The scene cache was out/bench_states/ beside the sources (a read-only installation could not bench);
    now $XDG_CACHE_HOME/edem/bench_states (a relative XDG_CACHE_HOME is ignored: ~/.cache)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    project = _tree(ROOT / "out")
    assert main(["bench", *TINY, "--threads", "1", "--out", str(tmp_path / "bench")]) == 0
    cached = sorted(p.name for p in (tmp_path / "xdg" / "edem" / "bench_states").iterdir())
    print(cached)
    assert cached and all(name.startswith("tile_circle_40_") for name in cached)
    assert _tree(ROOT / "out") == project
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/cache")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert bench.cache_folder() == tmp_path / "home" / ".cache" / "edem" / "bench_states"


def test_bench_without_a_writable_cache_computes_its_scenes(tmp_path, monkeypatch, capsys):
    """A cache folder that cannot be made (here below a file): the bench still runs, with a note, and writes
    nothing outside --out."""
    (tmp_path / "file").write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "file"))
    project = _tree(ROOT / "out")
    assert main(["bench", *TINY, "--threads", "1", "--out", str(tmp_path / "bench")]) == 0
    err = capsys.readouterr().err
    print(err.strip())
    assert "edem: note: bench: no scene cache" in err and "every scene is computed" in err
    assert json.loads((tmp_path / "bench" / "bench.json").read_text())["results"][0]["status"] == "ok"
    assert _tree(ROOT / "out") == project and sorted(os.listdir(tmp_path)) == ["bench", "file"]


def test_a_truncated_or_foreign_cache_entry_is_computed_again(tmp_path):
    """An entry cut short (a bench killed mid-write under the old direct write, a full disk) or holding
    something else is not taken: the tile is computed again and the entry replaced whole; the same for YADE's
    re-settled clumps, which its worker reads and writes itself."""
    cache = bench.Cache(tmp_path)
    rows = bench._tile(40, "circle", cache)
    (entry,) = tmp_path.iterdir()
    whole = entry.read_text()
    for broken in (whole[: len(whole) // 2], "[]", json.dumps(rows[:-1]), "\xff"):
        entry.write_text(broken)
        assert bench._tile(40, "circle", cache) == rows
        assert entry.read_text() == whole
    resettled = str(tmp_path / "resettled.json")
    saved = {"seconds": 1.5, "steps": 10, "states": [[[0, 0, 0], [0, 0, 1], 0.0, [0, 0, 0], [0, 0, 0]]] * 3}
    yade_bench_worker._store(resettled, saved)
    assert yade_bench_worker._cached(resettled, 3) == saved
    assert yade_bench_worker._cached(resettled, 4) is None
    Path(resettled).write_text(json.dumps(saved)[:40])
    assert yade_bench_worker._cached(resettled, 3) is None and yade_bench_worker._cached(None, 3) is None
    print("whole entry", len(whole), "characters; left in the folder:", sorted(os.listdir(tmp_path)))
    assert sorted(os.listdir(tmp_path)) == sorted([entry.name, "resettled.json"])


def test_concurrent_benches_share_the_cache_safely(tmp_path):
    """Writers and a reader of one entry at once (two benches settling the same tile): the reader finds the
    whole entry or none, never a part of one, and no temporary file is left."""
    cache, big = bench.Cache(tmp_path), [{"x": k, "text": "y" * 200} for k in range(5000)]
    stop, seen = threading.Event(), []

    def write():
        for _ in range(20):
            cache.save("entry.json", big)

    def read():
        while not stop.is_set():
            seen.append(cache.load("entry.json", lambda data: len(data) == len(big)))

    reader = threading.Thread(target=read)
    reader.start()
    writers = [threading.Thread(target=write) for _ in range(3)]
    for w in writers:
        w.start()
    for w in writers:
        w.join()
    stop.set()
    reader.join()
    seen.append(cache.load("entry.json", lambda data: len(data) == len(big)))
    first = next(k for k, data in enumerate(seen) if data is not None)
    print(f"{len(seen)} reads, the first whole at read {first}")
    assert all(data == big for data in seen[first:]) and os.listdir(tmp_path) == ["entry.json"]


@pytest.mark.parametrize(("argv", "option"), [
    (["--sizes", "10000000"], "--sizes"),
    (["--sizes", "10000000", "--steps", "1"], "--sizes"),
    (["--steps", "1000000000"], "--steps"),
    (["--sizes", "2"], "--sizes"),
    (["--sizes", "37,1000"], "--sizes"),
    (["--sizes", "1e3"], "--sizes"),
    (["--sizes", "-5"], "--sizes"),
    (["--engines", "nope"], "--engines"),
    (["--engines", " , "], "--engines"),
    (["--scenes", "nope"], "--scenes"),
    (["--steps", "-1"], "--steps"),
    (["--threads", "1.5"], "--threads"),
    (["--engines", "pymunk-circle", "--threads", "2"], "--threads"),
], ids=lambda v: " ".join(v) if isinstance(v, list) else v)
def test_bench_refuses_nonsense_before_anything_runs(argv, option, tmp_path):
    """--sizes 10000000 ran silently into a MemoryError, --steps 1000000000 ran with no budget and no progress
    line, --sizes 2 was accepted and its scene then refused as a case file named None: each is now one line
    naming the option, exit status 2, before anything runs or is written."""
    proc = subprocess.run([EDEM, "bench", *argv, "--out", str(tmp_path / "bench")], capture_output=True,
                          text=True, timeout=300, env=dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "xdg")))
    print(proc.returncode, proc.stderr.strip())
    assert proc.returncode == 2 and proc.stderr.startswith(f"edem: error: {option}: ")
    assert proc.stderr.count("\n") == 1 and sorted(os.listdir(tmp_path)) == []


def test_bench_runs_are_held_to_the_run_budget(monkeypatch, capsys, tmp_path):
    """The bench's runs are estimated as edem run's (steps × the body-steps of a step) against the same
    budget (EDEM_MAX_BODY_STEPS): 40 circles for 2020 core steps of 51 body-steps is 1.03e5; the default
    bench fits the default budget."""
    monkeypatch.setenv("EDEM_MAX_BODY_STEPS", "1e5")
    status = main(["bench", *TINY[:-2], "--steps", "1000", "--out", str(tmp_path / "bench")])
    err = capsys.readouterr().err
    print(status, err.strip())
    assert status == 2 and "--steps: the bed scene at N = 40 in edem-circle would take 1.03e+05" in err
    monkeypatch.delenv("EDEM_MAX_BODY_STEPS")
    dt = bench.bench_dt()
    scenes = {name: dict(spec._asdict(), resettle=spec.resettle) for name, spec in bench.SCENES.items()}
    jobs = [(name, n, t, e) for name in scenes for n in bench.CORE_SIZES for t in (1, 2)
            for e in bench.ENGINES
            if (n in bench.SIZES or bench.ENGINES[e][1] == "edem") and (t == 1 or e.startswith("edem"))]
    largest = max(bench.job_steps(scenes[j[0]], j[3], dt) * bench.job_cost(j[3], j[1]) for j in jobs)
    print(f"{len(jobs)} runs of the default bench, the largest {largest:.3g} body-steps")
    bench.check_budget(jobs, scenes, dt)


def test_a_rest_below_the_smallest_tile_joins_the_last_tile():
    """N = 1001 made a tile of 1 body, whose box is narrower than a grain (refused as a case named None)."""
    print({n: bench.tiles(n) for n in (38, 1000, 1001, 1037, 1038, 2020)})
    assert bench.tiles(1001) == [1001] and bench.tiles(1037) == [1037] and bench.tiles(2020) == [1000, 1020]
    assert bench.tiles(1038) == [1000, 38] and bench.tiles(38) == [38] and bench.tiles(4000) == [1000] * 4


def test_bench_threads_are_capped_at_the_cores(tmp_path, capsys):
    """--threads 1000 ran the workers with 1000 threads on 2 cores; now at most the cores, with a note."""
    assert main(["bench", *TINY, "--threads", "1,1000", "--out", str(tmp_path / "bench")]) == 0
    report = json.loads((tmp_path / "bench" / "bench.json").read_text())
    err = capsys.readouterr().err
    print(report["threads"], [r["threads"] for r in report["results"]], err.strip())
    assert report["threads"] == sorted({1, threads.cores()})
    assert f"--threads 1000 capped at {threads.cores()}" in err


def test_bench_prints_a_progress_line(tmp_path, capsys, monkeypatch):
    """The bench printed nothing while a run went on (a worker of --steps 1000000000 was silent for 90 s and
    more); now a line after Progress.first s and every Progress.every s: which run of how many, what it is,
    for how long."""
    monkeypatch.setattr(guards.Progress, "first", 0.0)
    monkeypatch.setattr(guards.Progress, "every", 0.2)
    assert main(["bench", *TINY, "--threads", "1", "--out", str(tmp_path / "bench")]) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("edem bench: run")]
    print("\n".join(lines))
    assert lines and all(line.startswith("edem bench: run 1 of 1, ") for line in lines)
    assert any("bed in edem-circle at N = 40, 1 thread: " in line and "s so far" in line for line in lines)
