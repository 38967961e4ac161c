"""Ctrl-C and kill: `edem run`, `edem bench` and `edem validate` stop within 2 s with exit status 130 and
one line, leave the previous output byte-identical and no temporary folder, and leave no process behind,
also when the parent is killed with SIGKILL."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT
from tests.core.test_run_output import dead_folders
from tests.harness.test_safety import VALIDATE

EDEM = str(Path(sys.executable).with_name("edem"))
LONG = (ROOT / "validation" / "cases" / "collide_headon.toml").read_text().replace(
    "duration = 0.04", "duration = 1000.0").replace("output_interval = 1.0e-5", "output_interval = 1.0")


def group(pgid: int) -> list[tuple[int, str]]:
    """The live (not zombie) processes of process group ``pgid``: (pid, command line)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        state, _ppid, pgrp = stat.rsplit(")", 1)[1].split()[:3]
        if int(pgrp) == pgid and state != "Z":
            found.append((int(entry.name), cmdline))
    return found


def wait_for(predicate, timeout: float) -> float | None:
    """Seconds until ``predicate()`` holds, or None after ``timeout``."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if predicate():
            return time.monotonic() - start
        time.sleep(0.05)
    return None


STARTED: list[subprocess.Popen] = []
"""The processes this module started, each in its own process group: their groups are killed and they are
reaped after each test, so a failing test leaves no process (nor a Popen still running) behind."""


@pytest.fixture(autouse=True)
def _no_leftovers():
    yield
    while STARTED:
        proc = STARTED.pop()
        if group(proc.pid):
            print(f"killing the leftover process group {proc.pid}: {group(proc.pid)}")
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:  # it ended meanwhile
                pass
        proc.communicate(timeout=30)


def spawn(command, tmp_path, **env):
    """``command`` in ``tmp_path``, in its own session (process group), with its own temporary directory
    ``tmp_path/tmp`` and the extra environment ``env``; killed and reaped after the test."""
    (tmp_path / "tmp").mkdir(exist_ok=True)
    env = dict(os.environ, TMPDIR=str(tmp_path / "tmp"), **env)
    proc = subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    STARTED.append(proc)
    return proc


def start(argv, tmp_path):
    """``edem ARGV`` (:func:`spawn`)."""
    return spawn([EDEM, *argv], tmp_path)


def interrupt(proc, sig=signal.SIGINT) -> tuple[float, str]:
    """Send ``sig`` to the process group (Ctrl-C reaches every process of the terminal's group); the seconds
    until the parent exits, and its stderr."""
    sent = time.monotonic()
    os.killpg(proc.pid, sig)
    _, err = proc.communicate(timeout=30)
    return time.monotonic() - sent, err


def tree(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def yade_running(proc) -> bool:
    return any("yade_worker.py" in cmd for _, cmd in group(proc.pid))


@pytest.mark.parametrize("argv", [
    ["run", "long.toml", "--out", "out"],
    ["run", "long.toml", "--engine", "yade-circle", "--out", "out", "--max-body-steps", "1e12"],
    ["bench", "--sizes", "200", "--steps", "10000000", "--engines", "edem-ellipse", "--out", "out"],
], ids=["run-edem", "run-yade", "bench"])
def test_ctrl_c_stops_a_long_run(argv, tmp_path):
    (tmp_path / "long.toml").write_text(LONG)
    proc = start(argv, tmp_path)
    time.sleep(3.0)   # into the time loop (the kernels are compiled and cached by then)
    children = group(proc.pid)
    seconds, err = interrupt(proc)
    print(f"{argv}: processes {[cmd[:80] for _, cmd in children]}; exit {proc.returncode} {seconds:.2f} s "
          f"after SIGINT; stderr: {err!r}")
    assert proc.returncode == 130 and seconds < 2.0
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("edem: interrupted")
    assert [line for line in err.splitlines() if "interrupted" in line] == [err.strip().splitlines()[-1]]
    assert wait_for(lambda: not group(proc.pid), 2.0) is not None, group(proc.pid)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml", "tmp"]   # no out, no .out.tmp-*
    assert list((tmp_path / "tmp").iterdir()) == []


@pytest.mark.slow
def test_validate_killed_leaves_the_report_and_no_process(tmp_path):
    """SIGINT, then SIGKILL, of `edem validate --quick --workers 2` while its pool runs YADE."""
    rep = tmp_path / "rep"
    made = subprocess.run([EDEM, *VALIDATE, "--out", str(rep)], capture_output=True, text=True, timeout=300)
    assert made.returncode == 0, made.stderr
    before = tree(rep)
    argv = ["validate", "--quick", "--out", str(rep), "--workers", "2"]

    proc = start(argv, tmp_path)
    ready = wait_for(lambda: yade_running(proc), 60)
    seconds, err = interrupt(proc)
    gone = wait_for(lambda: not group(proc.pid), 5.0)
    print(f"SIGINT: YADE up after {ready} s; exit {proc.returncode} {seconds:.2f} s after SIGINT, its "
          f"processes gone {gone} s after that; stderr: {err!r}")
    assert ready is not None
    assert proc.returncode == 130 and seconds < 2.0
    lines = [line for line in err.strip().splitlines()   # less the progress lines: validate's and its runs'
             if not line.startswith(("edem validate: ", "edem: t = "))]
    assert "Traceback" not in err
    assert lines == ["edem: interrupted: stopped, the previous output is left as it was"]
    assert gone is not None, group(proc.pid)
    assert tree(rep) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep", "tmp"]
    assert list((tmp_path / "tmp").iterdir()) == []

    proc = start(argv, tmp_path)
    ready = wait_for(lambda: yade_running(proc), 60)
    children = group(proc.pid)
    proc.kill()   # the parent alone: its children must notice
    proc.communicate(timeout=30)
    gone = wait_for(lambda: not group(proc.pid), 5.0)
    print(f"SIGKILL: YADE up after {ready} s; processes {[pid for pid, _ in children]}; all gone {gone} s "
          f"after the parent; left behind: {group(proc.pid)}")
    assert ready is not None and len(children) >= 4   # edem, its two workers, YADE
    assert gone is not None
    assert tree(rep) == before
    print(f"temporary folders left by SIGKILL: {os.listdir(tmp_path / 'tmp')}")
    dead_folders(tmp_path / "tmp", "edem-yade-")   # as a SIGKILLed `edem run` leaves it

    proc = start(["run", "nothing.toml"], tmp_path)   # the next start (a bad input, exit 2) cleans up
    proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep", "tmp"]
    assert list((tmp_path / "tmp").iterdir()) == []


WORKER = """
import signal, sys, tempfile, time
from edem import _safety as safety
from edem_reference.processes import run_child
from edem_validation.runner import _on_sigterm
signal.signal(signal.SIGTERM, _on_sigterm)
safety.make_temporary(tempfile.gettempdir(), "edem-yade-")
class Slow:
    def __del__(self):
        time.sleep(0.01)
print("ready", flush=True)
if sys.argv[1] == "child":
    run_child([sys.executable, "-c", "import time; print(flush=True); time.sleep(600)"], 900)
else:
    while True:
        Slow()
"""


@pytest.mark.parametrize("where", ["child", "finaliser"])
def test_a_pool_worker_stopped_by_sigterm_exits_at_once_and_cleans_up(where, tmp_path):
    """A validate pool worker's SIGTERM (the parent stopping the pool): exit 143 within 1 s with nothing on
    stderr, its child process killed and its temporary folder removed, whether the signal lands while it
    waits for a child (YADE) or inside a finaliser. The handler once raised an exception to unwind the job:
    landing in a finaliser (pymunk's space free, logging's lock release), Python printed and ignored it, and
    the worker went on (CI: a Traceback on validate's stderr, and once a hang)."""
    worker = spawn([sys.executable, "-c", WORKER, where], tmp_path)
    assert worker.stdout.readline() == "ready\n"
    time.sleep(0.5)
    children = [pid for pid, _ in group(worker.pid) if pid != worker.pid]
    folders = os.listdir(tmp_path / "tmp")
    sent = time.monotonic()
    worker.send_signal(signal.SIGTERM)
    _, err = worker.communicate(timeout=30)
    seconds = time.monotonic() - sent
    print(f"{where}: children {children}, folders {folders}; exit {worker.returncode} {seconds:.2f} s after "
          f"SIGTERM; left: {group(worker.pid)}, {os.listdir(tmp_path / 'tmp')}; stderr {err!r}")
    assert len(folders) == 1 and len(children) == (1 if where == "child" else 0)
    assert worker.returncode == 128 + signal.SIGTERM and seconds < 1.0 and err == ""
    assert group(worker.pid) == [] and os.listdir(tmp_path / "tmp") == []


SPINNER = """
import os
import tempfile
import numba
from edem import _safety as safety

@numba.njit
def _spin(n):
    x = 0.5
    for _ in range(n):
        x = 3.9 * x * (1.0 - x)
    return x

def spin(n):
    safety.make_temporary(tempfile.gettempdir(), "edem-yade-")   # as a YADE job's
    _spin(1)   # compiled now: the loop starts right after the line
    os.write(1, b"spinning\\n")   # one write, atomic on a pipe: the two workers' lines never interleave
    return _spin(n)
"""
POOL = """
import sys
from edem_validation.runner import worker_pool
import spinner
try:
    with worker_pool(2) as pool:
        print("pool", flush=True)
        jobs = [pool.submit(spinner.spin, 10**12) for _ in range(2)]
        print(jobs[0].result())
except KeyboardInterrupt:
    sys.exit(130)
"""


def spinning_pool(tmp_path):
    """A pool of 2 edem workers (``worker_pool``), each in a numba loop of ~10^12 iterations after making a
    temporary folder; the parent, in its own process group, and the workers' pids."""
    (tmp_path / "spinner.py").write_text(SPINNER)
    proc = spawn([sys.executable, "-c", POOL], tmp_path, PYTHONPATH=str(tmp_path))
    lines = [proc.stdout.readline() for _ in range(3)]
    assert lines == ["pool\n", "spinning\n", "spinning\n"]
    time.sleep(0.5)
    workers = [pid for pid, _ in group(proc.pid) if pid != proc.pid]
    assert len(workers) >= 2 and len(os.listdir(tmp_path / "tmp")) == 2
    return proc, workers


def test_a_pool_worker_in_compiled_code_dies_with_its_parent(tmp_path):
    """SIGKILL of the parent while both pool workers run a compiled (numba) loop: both gone within 2 s. With
    the parent's death signalled as SIGTERM, whose Python handler runs only when the loop returns, they ran
    on: what CI saw in validate (a worker alive 30 s after its parent). Their temporary folders stay for the
    next start to remove (``test_validate_killed_leaves_the_report_and_no_process``)."""
    proc, workers = spinning_pool(tmp_path)
    proc.kill()
    gone = wait_for(lambda: not [pid for pid, _ in group(proc.pid) if pid in workers], 2.0)
    print(f"workers {workers}; gone {gone} s after the parent's SIGKILL; left {group(proc.pid)}")
    assert gone is not None


def test_ctrl_c_stops_pool_workers_in_compiled_code(tmp_path):
    """Ctrl-C of the parent while both workers run a compiled loop: they cannot run their SIGTERM handler,
    so they are killed after the grace; the parent exits 130 within 2 s, no worker and no temporary folder
    left (the killed workers' folders removed by the parent)."""
    proc, workers = spinning_pool(tmp_path)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    seconds = time.monotonic() - sent
    gone = wait_for(lambda: not group(proc.pid), 2.0)
    left = os.listdir(tmp_path / "tmp")
    print(f"workers {workers}; exit {proc.returncode} {seconds:.2f} s after SIGINT, all gone {gone} s after "
          f"that; left {group(proc.pid)}, {left}; stderr {err!r}")
    assert proc.returncode == 130 and seconds < 2.0 and err == ""
    assert gone is not None and left == []
