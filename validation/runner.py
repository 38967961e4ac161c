"""The runs behind ``edem validate``: independent jobs (a case in one engine), run serially, in a local
process pool or on a Dask cluster, always returned in job order with the same results.

A job never raises: an engine's EngineMissing, EngineRefusal and every other error (EngineFailure,
SimulationBlowUp, a bug) become its outcome's status ``missing``, ``refused`` or ``error`` with the message.
With one worker the jobs run in this process, so a test can monkeypatch an engine or
``edem_validation.metrics.extract`` (tests/harness/test_validate.py injects a wrong core value that way).
"""

from __future__ import annotations

import concurrent.futures
import concurrent.futures.process
import multiprocessing
import os
import signal
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass

from edem import (
    EdemError,
    EngineMissing,
    EngineRefusal,
    RunResult,
    engine_label,
    parse_engine,
    remove_stale_temp,
    run_engine,
)
from edem_reference.processes import die_with_parent, exit_now


@dataclass(frozen=True)
class Job:
    """Run ``case`` in the engine ``spec``; ``groups`` are the metric groups to measure on it
    (:mod:`edem_validation.metrics`; none where the check measures the run itself: a mass model, a point of
    the Chung & Ooi suite, a silo)."""

    case: object
    spec: str
    groups: tuple[str, ...]

    @property
    def engine(self) -> str:
        return engine_label(*parse_engine(self.spec))

    @property
    def key(self) -> tuple[str, str]:
        return self.case.name, self.engine


@dataclass
class Outcome:
    job: Job
    status: str  # "ok" | "missing" | "refused" | "error"
    result: RunResult | None
    message: str = ""
    wall_time_s: float = 0.0
    cpu_time_s: float = 0.0  # this process's CPU time over the run (a YADE subprocess's is not in it)


def cpu_seconds(outcome: Outcome) -> float:
    """The run's CPU time: YADE's time loop, timed in its subprocess, else the pool worker's."""
    return outcome.result.parameters.get("yade_run_cpu_s", outcome.cpu_time_s)


def run_job(job: Job) -> Outcome:
    """Run one job and classify what happened."""
    start, cpu = time.perf_counter(), time.process_time()
    try:
        result = run_engine(job.spec, job.case)
        status, message = "ok", ""
    except EngineMissing as exc:
        result, status, message = None, "missing", str(exc)
    except EngineRefusal as exc:
        result, status, message = None, "refused", str(exc)
    except EdemError as exc:
        result, status, message = None, "error", f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # noqa: BLE001 - an adapter's bug is reported as that run's error, not a crash
        result, status = None, "error"
        message = f"{type(exc).__name__} (a bug in the engine or adapter): {exc}"
    return Outcome(job, status, result, message, time.perf_counter() - start, time.process_time() - cpu)


class _LogProgress:
    """The progress of the runs when stderr is not a terminal (a CI log): a line every
    :data:`LOG_EVERY` s of wall time (after the first interval), never a redrawn bar."""

    def __init__(self, total: int):
        self.total, self.done = total, 0
        self.start = time.monotonic()
        self.next = self.start + LOG_EVERY

    def update(self) -> None:
        self.done += 1
        now = time.monotonic()
        if now >= self.next and self.done < self.total:
            self.next = now + LOG_EVERY
            elapsed = now - self.start
            eta = elapsed * (self.total - self.done) / self.done
            print(f"edem validate: {self.done} of {self.total} runs done in {elapsed:.0f} s, ETA {eta:.0f} s",
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        pass


LOG_EVERY = 10.0
"""Wall seconds between progress lines of ``edem validate`` in a log."""


def _progress(total: int):
    """A bar on a terminal, else :class:`_LogProgress`."""
    if not sys.stderr.isatty():
        return _LogProgress(total)
    from tqdm import tqdm

    return tqdm(total=total, desc="edem validate", unit="run", file=sys.stderr)


def run_jobs(jobs: list[Job], workers: int = 1, scheduler: str | None = None) -> list[Outcome]:
    """Every job's outcome, in job order: serially for ``workers == 1``, else in a process pool of
    ``workers``, or on the Dask scheduler at ``scheduler`` (its workers need this project installed)."""
    if scheduler:
        return _run_dask(jobs, scheduler)
    bar = _progress(len(jobs))
    try:
        if workers == 1:
            outcomes = []
            for job in jobs:
                outcomes.append(run_job(job))
                bar.update()
            return outcomes
        outcomes = [None] * len(jobs)
        with worker_pool(workers) as pool:
            futures = {pool.submit(run_job, job): k for k, job in enumerate(jobs)}
            for future in concurrent.futures.as_completed(futures):
                outcomes[futures[future]] = future.result()
                bar.update()
        return outcomes
    finally:
        bar.close()


STOP_GRACE = 1.0
"""Seconds the pool's workers get to end their job (kill YADE, remove temporary folders) when stopped."""


def _on_sigterm(signum, frame):
    exit_now(128 + signum)


def _start_worker(parent: int) -> None:
    """A pool worker's set-up: Ctrl-C is the parent's to handle (it stops the workers); SIGTERM, from the
    parent stopping the pool, ends the worker at once, its YADE child killed and its temporary folders removed
    (:func:`edem_reference.processes.exit_now`); the parent's death kills it (SIGKILL, not SIGTERM: a worker
    in compiled code, a numba kernel or LLVM compiling one, runs no Python signal handler until that returns,
    and CI saw one outlive its SIGKILLed parent by more than 30 s); its YADE child then dies with it (its own
    parent-death signal) and the next edem start removes its temporary folders
    (:func:`edem.remove_stale_temp`). The core runs on one thread unless EDEM_THREADS says otherwise."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_sigterm)
    die_with_parent(signal.SIGKILL, parent)
    os.environ.setdefault("EDEM_THREADS", "1")  # the workers share the cores: one thread each


@contextmanager
def worker_pool(workers: int):
    """A process pool of ``workers`` edem workers (:func:`_start_worker`, spawned: no state inherited from
    this process); on any exception in the block (Ctrl-C, a bug) its queued jobs are cancelled and its
    workers ended at once (:func:`_stop`), else the pool is shut down when the block ends."""
    context = multiprocessing.get_context("spawn")
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                                  initializer=_start_worker, initargs=(os.getpid(),))
    try:
        yield pool
    except BaseException:  # stop now, not after the queued jobs
        _stop(pool)
        raise
    pool.shutdown()


def _stop(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Cancel the queued jobs and end the workers: SIGTERM, then SIGKILL after :data:`STOP_GRACE` (a worker
    in compiled code does not run its SIGTERM handler in time); then remove the temporary folders of the
    workers killed outright (their YADE children died with them)."""
    processes = list(pool._processes.values())  # the executor has no public handle on its workers
    manager = pool._executor_manager_thread  # (nor on its manager thread; shutdown forgets it)
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    deadline = time.monotonic() + STOP_GRACE
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
    for process in processes:
        if process.is_alive():
            process.kill()
            process.join()
    remove_stale_temp()
    # A worker killed while it wrote its result leaves the executor's manager thread blocked for ever on
    # the rest of that message, and the interpreter joins that thread at exit: edem then hung after
    # printing its interrupted line (seen under load). The workers are gone; let exit skip that join.
    if manager is not None:
        concurrent.futures.process._threads_wakeups.pop(manager, None)


def connect(scheduler: str):
    """A dask.distributed Client on ``scheduler``; EdemError (bad input) if Dask is absent or unreachable."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise EdemError("--dask-scheduler: dask.distributed is not installed: "
                        "pip install 'dask[distributed]'") from None
    try:
        return Client(scheduler, timeout="5s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise EdemError(f"--dask-scheduler: cannot connect to {scheduler!r}: {exc}") from None


def _run_dask(jobs: list[Job], scheduler: str) -> list[Outcome]:
    from dask.distributed import as_completed

    client = connect(scheduler)
    bar = _progress(len(jobs))
    try:
        futures = client.map(run_job, jobs, pure=False)
        index = {f.key: k for k, f in enumerate(futures)}
        outcomes = [None] * len(jobs)
        for future in as_completed(futures):
            outcomes[index[future.key]] = future.result()
            bar.update()
        return outcomes
    finally:
        bar.close()
        client.close()
