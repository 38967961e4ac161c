"""``edem bench``'s summary and report: the ratios, speed-ups, cost exponents and targets, the Markdown
tables and the plot.

Reported per scene, engine, N and thread count: body-steps per second in the timed steps (measured in the
worker's CPU time at 1 thread, since the machine may be shared, and in wall time at more threads, whose CPU
time adds the threads up; both are in the JSON), the speed-up over the same engine at 1 thread (the ratio of
those figures), set-up time (from the worker's start to the first timed step: imports, building, compiled
code, warm-up), peak memory (the worker's ``ru_maxrss``; the core's covers both timed runs), contacts per body
((2 body–body + body–wall)/N at the end), how much the bodies move in the engine at the first and the last
timed step (``moving_start``, ``moving_end``: the fraction faster than FAST = 5 cm/s; ``mean_speed_*`` m/s;
``kinetic_j_*`` J, in the JSON), the ratio of the core's ellipses to the engine at the same N and thread
count, and per scene and engine the cost exponent α of time per step ∝ N^α at 1 thread (least squares over its
sizes). The targets (:data:`TARGETS` and below, :func:`summarise`, of the core's ellipses, each scene): ≥ 2 ×
YADE circles at N = 4000 and 16000 in the pour and the flow, ≥ 8 × YADE clumps and ≥ 15 × pymunk 32-gons at N
= 1000–16000, ≥ 1/4 × core circles at every N (these at 1 thread); at 2 threads ≥ 1.7 × 1 thread at N = 16000;
α ≤ 1.05; peak memory < 500 MB at N = 64000 (the most of its thread counts); and in the pour edem.run ≤ 1.25 ×
CompiledSystem.advance at every N and thread count. With ``--sizes`` each is judged at every N run; one whose
size or thread count was not run is left out. Written to ``OUT/bench.json``, ``bench.md`` and ``bench.png``,
and nothing else outside the cache and a temporary folder.
"""

from __future__ import annotations

import math
import os
import platform
from pathlib import Path

import numpy as np

from .bench import (
    CONTACT,
    CORE_SIZES,
    ENGINES,
    FAST,
    RECORDS,
    SCENES,
    SINGLE_THREADED,
    SIZES,
    WARMUP,
    thread_text,
)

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
"""(scene, most edem.run time ÷ CompiledSystem.advance time) of the core's ellipses, at every N and thread
count."""


def fit_exponent(sizes, seconds_per_step) -> float | None:
    """α of time per step ∝ N^α by least squares in log-log, None with fewer than two sizes."""
    if len(sizes) < 2:
        return None
    return float(np.polyfit(np.log(sizes), np.log(seconds_per_step), 1)[0])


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
                                   f"({thread_text(top['threads'])}, the most of any thread count)",
                                   top["maxrss_mb"], most_mb, most=True))
        scene_name, most_ratio = RUN_OVER_ADVANCE
        for (n, threads), r in sorted(core.items()) if name == scene_name else ():
            targets.append(_target(name, f"core ellipses: edem.run ≤ {most_ratio} × CompiledSystem.advance "
                                   f"at N = {n}, {thread_text(threads)}", r["run_over_advance"], most_ratio,
                                   most=True))
    return {"alpha": alphas, "targets": targets}


def machine() -> dict:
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
        lines += ["Core ellipses (1 thread, CompiledSystem.advance), pairs within reach settled per "
                  "body-step by following the two common points of the step before (Newton's method, "
                  "certified) or by the seed's test: " + "; ".join(settled), ""]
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
             f"`edem.run` (trajectory {RECORDS} times, impacts, energy checks), its kernels alone "
             "(`CompiledSystem.advance`) beside it; in CPU time at 1 thread, wall time at more. pymunk is "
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
                label = f"{engine}, {thread_text(threads)}"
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
