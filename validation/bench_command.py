"""``edem bench``: run every scene, engine, size and thread count, print the tables, write
OUT/bench.{json,md,png}.

Before anything runs, ``--sizes`` is held to MIN_SIZE and to this machine's memory (MEMORY_PER_BODY),
``--threads`` to the cores, and every run to the run budget of ``edem run`` (:func:`check_budget`); each
refusal names its option (exit status 2). While it runs, a progress line (:class:`Progress`).
"""

from __future__ import annotations

import json
import os
import resource
import sys
import threading
import time
from pathlib import Path

from edem import EdemError, check_out, cores, note, staged, temporary
from edem import Progress as RunProgress

from . import bench
from .bench_report import machine, plot, summarise, table
from .bench_workers import measure, run_worker
from .revision import revision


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
        return list(bench.QUICK_SIZES if args.quick else bench.CORE_SIZES)
    sizes = _integers("sizes", args.sizes, bench.MIN_SIZE, " (fewer make a box narrower than a grain)")
    memory, per_body = _memory(), bench.MEMORY_PER_BODY
    if sizes[-1] * per_body > memory:
        raise EdemError(f"--sizes: N = {sizes[-1]} needs about {sizes[-1] * per_body / 1e9:.3g} "
                        f"GB ({per_body / 1e3:.0f} kB per body), more than the {memory / 1e9:.3g} GB "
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


class Progress:
    """The bench's progress line on stderr, as a run's (:class:`edem.Progress`): after its ``first``
    s and then every ``every`` s, what is running, which of how many runs, for how long, and the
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
        wait = RunProgress.first
        while not self.stop.wait(wait):
            k, what, since = self.now
            now = time.monotonic()
            print(f"edem bench: run {k} of {self.total}, {what}: {now - since:.0f} s so far "
                  f"({now - self.start:.0f} s since the bench started)", file=sys.stderr, flush=True)
            wait = RunProgress.every


def main(args) -> int:
    """``edem bench``: run every scene, engine, size and thread count, print the tables, write
    OUT/bench.{json,md,png}."""
    sizes, engines = _sizes(args), _names("engines", args.engines, bench.ENGINES)
    names, thread_counts = _names("scenes", args.scenes, bench.SCENES), _threads(args)
    if args.steps is not None and args.steps < 1:
        raise EdemError(f"--steps: must be at least 1, got {args.steps}")
    scenes = {name: dict(bench.SCENES[name]._asdict(), steps=args.steps or bench.SCENES[name].steps,
                         resettle=bench.SCENES[name].resettle) for name in names}
    jobs = [(name, n, threads, engine) for name in names for n in sizes for threads in thread_counts
            for engine in engines
            if not ((not args.sizes and n not in bench.SIZES and bench.ENGINES[engine][1] != "edem")
                    or (bench.ENGINES[engine][1] in bench.SINGLE_THREADED and threads != 1))]
    if not jobs:
        raise EdemError(f"--threads: {', '.join(engines)} run at 1 thread only, and --threads has no 1: "
                        "nothing to run")
    dt = bench.bench_dt()
    bench.check_budget(jobs, scenes, dt)
    out = check_out(args.out, "bench", force=args.force)
    host = machine()  # before the workers: its load average is the other processes'
    cache = bench.Cache.open()
    rows, files = [], {}
    with temporary("edem-bench-") as tmp:
        with Progress(len(jobs)) as progress:
            for k, (name, n, threads, engine) in enumerate(jobs, 1):
                shape = bench.ENGINES[engine][0]
                if (name, n, shape) not in files:
                    progress.doing(k, f"building the {name} scene of {n} {shape}s")
                    files[name, n, shape] = Path(tmp) / f"scene_{name}_{shape}_{n}.json"
                    bench.write_scene(files[name, n, shape], name, n, shape, dt, scenes[name]["steps"], cache)
                progress.doing(k, f"{name} in {engine} at N = {n}, {bench.thread_text(threads)}")
                head = f"{name:4s} {engine:14s} N = {n:6d}, {bench.thread_text(threads)}:"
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
    report = {"date": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "command": command + " --quick" * args.quick,
              **revision(), "machine": host, "dt": dt, "scenes": scenes, "threads": thread_counts,
              "warmup": bench.WARMUP, "records": bench.RECORDS, "resettle": bench.RESETTLE,
              "contact": bench.CONTACT, "tile": bench.TILE, "flow_lead": bench.FLOW_LEAD,
              "flow_gap": bench.FLOW_GAP, "fast": bench.FAST, "results": rows}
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
