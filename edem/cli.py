"""The ``edem`` command: ``run`` one case in one engine, ``validate`` the core, ``bench`` its speed.

``run`` is the core's; every other subcommand comes from an entry point of the group ``edem.commands``, a
function that adds its subparser (with ``func`` set) to the subparsers it is given: ``validate`` and
``bench`` from this project's ``edem_validation`` package.

Exit status: 0 success; 1 a check failed, a run blew up or an engine failed; 2 bad input (case file,
option, an --out edem may not replace); 3 a reference engine is missing; 4 an engine refused the case
(outside what it models); 130 interrupted (Ctrl-C), with the previous output left as it was.
"""

from __future__ import annotations

import argparse
import os
import sys
from importlib.metadata import entry_points
from pathlib import Path

from .engines import names
from .errors import CaseError, EdemError, EngineMissing, EngineRefusal
from .safety import EXIT_INTERRUPTED, remove_stale_temp

EXIT_FAIL, EXIT_INPUT, EXIT_MISSING, EXIT_REFUSED = 1, 2, 3, 4
COMMANDS = "edem.commands"


def _run(args) -> int:
    from .case import load_case
    from .engines import engine_label, parse_engine, run_engine
    from .output import RUN_FILES, write_run
    from .safety import check_out, is_safe_name

    case = load_case(args.case)
    label = engine_label(*parse_engine(args.engine))
    if args.out is None and not is_safe_name(case.name):
        raise CaseError(args.case, "name", f"{case.name!r} cannot name the output folder out/NAME/ENGINE "
                        "(letters, digits, '.', '_' and '-' only, not '.' or '..'): rename it or give --out")
    out = Path(args.out) if args.out is not None else Path("out") / case.name / label.replace(":", "-")
    check_out(out, "run", force=args.force, known=RUN_FILES)  # before the run, which may take long
    if args.threads is not None:
        from .fast import thread_count

        os.environ["EDEM_THREADS"] = str(thread_count(args.threads))  # the core's engine reads it
    result = run_engine(args.engine, case, max_body_steps=args.max_body_steps)
    write_run(result, out, force=args.force)
    first = result.impacts[0] if result.impacts else None
    print(
        f"{case.name} [{label}]: {result.steps} steps of dt = {result.dt:.4g} s "
        f"in {result.wall_time_s:.2f} s, "
        f"{len(result.impacts)} contact episodes -> {out}"
    )
    if first and first["post"]:
        pre, post = first["pre"], first["post"]
        print(
            f"  first impact (body {first['body']} with {first['other']}, t = {first['t_start']:.5f} s): "
            f"pre v = ({pre['vx']:.4f}, {pre['vy']:.4f}) m/s, w = {pre['omega']:.3f} rad/s; "
            f"post v = ({post['vx']:.4f}, {post['vy']:.4f}) m/s, w = {post['omega']:.3f} rad/s"
        )
    return 0


def add_force_argument(p) -> None:
    p.add_argument("--force", action="store_true",
                   help="move an --out that edem did not write aside (to OUT.edem-moved-TIME) instead of "
                        "refusing it; nothing is deleted")


def _add_commands(sub) -> None:
    """The subcommands of the ``edem.commands`` entry points; one that does not load is a warning naming it
    (``edem run`` still works)."""
    for ep in entry_points(group=COMMANDS):
        try:
            ep.load()(sub)
        except Exception as exc:  # noqa: BLE001 - a broken plug-in is a message naming it, not a traceback
            dist = f" of {ep.dist.name}" if ep.dist is not None else ""
            print(f"edem: warning: command {ep.name!r} (entry point {ep.value}{dist}) does not load: "
                  f"{type(exc).__name__}: {exc}", file=sys.stderr)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="edem", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run one case in one engine; writes trajectory.csv and summary.json")
    r.add_argument("case", help="case file (TOML)")
    r.add_argument("--engine", default="edem",
                   help="NAME or NAME:N, a registered engine: " + " | ".join(names()) + " (default: edem)")
    r.add_argument("--out", help="output folder (default: out/CASE/ENGINE)")
    r.add_argument("--max-body-steps", type=float, metavar="N",
                   help="refuse a run estimated above N body-steps (default: $EDEM_MAX_BODY_STEPS or 1e10)")
    r.add_argument("--threads", metavar="N",
                   help="the core's threads (default: $EDEM_THREADS, else all cores; fewer than "
                        "edem.fast.PARALLEL_BODIES = 256 bodies run on one; the results are the same bit for "
                        "bit)")
    add_force_argument(r)
    r.set_defaults(func=_run)
    _add_commands(sub)
    return p


def main(argv=None) -> int:
    try:
        args = parser().parse_args(argv)
        remove_stale_temp()
        return args.func(args)
    except KeyboardInterrupt:
        print("edem: interrupted: stopped, the previous output is left as it was", file=sys.stderr)
        return EXIT_INTERRUPTED
    except CaseError as exc:
        print(f"edem: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except EngineMissing as exc:
        print(f"edem: engine missing: {exc}", file=sys.stderr)
        return EXIT_MISSING
    except EngineRefusal as exc:
        print(f"edem: engine refused the case: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    except EdemError as exc:
        print(f"edem: error: {exc}", file=sys.stderr)
        return EXIT_INPUT if str(exc).startswith("--") else EXIT_FAIL


if __name__ == "__main__":
    sys.exit(main())
