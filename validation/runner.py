"""The runs behind ``edem validate``: independent jobs (a case in one engine), run serially, in a local
process pool or on a Dask cluster, always returned in job order with the same results.

A job never raises: an engine's EngineMissing, EngineRefusal and every other error (EngineFailure,
SimulationBlowUp, a bug) become its outcome's status ``missing``, ``refused`` or ``error`` with the message.
With one worker the jobs run in this process, so a test can monkeypatch an engine or
``validation.metrics.extract`` (tests/test_validate.py injects a wrong core value that way).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import sys
import time
from dataclasses import dataclass

from edem.engines import engine_label, parse_engine, run_engine
from edem.errors import EdemError, EngineMissing, EngineRefusal
from edem.output import RunResult


@dataclass(frozen=True)
class Job:
    """Run ``case`` in the engine ``spec``; ``groups`` are the metric groups to measure on it (none for a
    mass model: :mod:`validation.mass_models` measures those)."""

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


def run_job(job: Job) -> Outcome:
    """Run one job and classify what happened."""
    start = time.perf_counter()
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
    return Outcome(job, status, result, message, time.perf_counter() - start)


def _progress(total: int):
    from tqdm import tqdm

    return tqdm(total=total, desc="edem validate", unit="run", file=sys.stderr,
                disable=not sys.stderr.isatty())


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
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(run_job, job): k for k, job in enumerate(jobs)}
            for future in concurrent.futures.as_completed(futures):
                outcomes[futures[future]] = future.result()
                bar.update()
        return outcomes
    finally:
        bar.close()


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
