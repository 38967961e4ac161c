"""The ``edem`` command: ``run`` one case in one engine, ``validate`` the core, ``bench`` its speed.

``run`` is the core's; every other subcommand comes from an entry point of the group ``edem.commands``, a
function that adds its subparser (with ``func`` set) to the subparsers it is given: ``validate`` and
``bench`` from this project's ``edem_validation`` package.

Exit status: 0 success; 1 a check failed, a run blew up or an engine failed, or edem itself failed (an
unexpected error: one line naming what edem was doing, the traceback with ``--debug``); 2 bad input (case
file, option, an --out edem may not replace); 3 a reference engine is missing; 4 an engine refused the case
(outside what it models); 130 interrupted (Ctrl-C), with the previous output left as it was.
"""

from __future__ import annotations

import argparse
import io
import os
import sys
import traceback
from importlib.metadata import entry_points
from pathlib import Path

from ._engines import engine_names
from ._errors import CaseError, EdemError, EngineMissing, EngineRefusal, UsageError
from ._safety import EXIT_INTERRUPTED, remove_stale_temp
from ._threads import numba_threads

EXIT_FAIL, EXIT_INPUT, EXIT_MISSING, EXIT_REFUSED = 1, 2, 3, 4
COMMANDS = "edem.commands"
NAME_BYTES = 200
"""The longest case name that can name the default output folder out/NAME/ENGINE (with its temporary
folders' suffixes it stays within a file system's 255-byte names)."""
DOING = ["starting"]
"""What edem is doing now, for the one line an unexpected error prints (:func:`doing`)."""


def doing(what: str) -> None:
    """Say what edem does from here on (named by the last-resort error message)."""
    DOING[0] = what


def _run(args) -> int:
    from ._case import load_case
    from ._engines import engine_label, parse_engine, run_engine
    from ._output import write_run
    from ._safety import check_out, is_safe_name

    doing(f"reading the case file {args.case}")
    case = load_case(args.case)
    label = engine_label(*parse_engine(args.engine))
    if args.out is None and not is_safe_name(case.name):
        raise CaseError(args.case, "name", f"{case.name!r} cannot name the output folder out/NAME/ENGINE "
                        "(letters, digits, '.', '_' and '-' only, not '.' or '..'): rename it or give --out")
    if args.out is None and len(case.name) > NAME_BYTES:
        raise CaseError(args.case, "name", f"{len(case.name)} characters, too long to name the output folder "
                        f"out/NAME/ENGINE (at most {NAME_BYTES}): shorten it or give --out")
    out = Path(args.out) if args.out is not None else Path("out") / case.name / label.replace(":", "-")
    check_out(out, "run", force=args.force)  # before the run, which may take long
    if args.threads is not None:
        from ._compiled import thread_count

        os.environ["EDEM_THREADS"] = str(thread_count(args.threads))  # the core's engine reads it
    doing(f"running {case.name} ({args.case}) in {label}")
    result = run_engine(args.engine, case, max_body_steps=args.max_body_steps)
    doing(f"writing the output of {case.name} ({args.case}) to {out}")
    write_run(result, out, force=args.force)
    doing(f"printing the summary of {case.name} (the output in {out} is complete)")
    first = result.impacts[0] if result.impacts else None
    print(
        f"{case.name} [{label}]: {result.steps} steps of dt = {result.dt:.4g} s "
        f"in {result.wall_time_s:.2f} s, "
        f"{len(result.impacts)} impacts -> {out}"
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
                   help="NAME or NAME:N, a registered engine: " + " | ".join(engine_names())
                   + " (default: edem)")
    r.add_argument("--out", help="output folder (default: out/CASE/ENGINE)")
    r.add_argument("--max-body-steps", type=float, metavar="N",
                   help="refuse a run estimated above N body-steps (default: $EDEM_MAX_BODY_STEPS or 1e10)")
    r.add_argument("--threads", metavar="N",
                   help="the core's threads (default: $EDEM_THREADS, else all cores; fewer than "
                        "256 bodies (PARALLEL_BODIES, edem/_compiled.py) run on one; the results are the "
                        "same bit for bit)")
    add_force_argument(r)
    r.set_defaults(func=_run)
    _add_commands(sub)
    for command in sub.choices.values():
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help="print the traceback of an unexpected error (also $EDEM_DEBUG=1)")
    return p


class _Tolerant(io.TextIOBase):
    """A standard stream whose writes never raise: a character its encoding lacks is written escaped
    (``\\u2603`` in an ASCII locale), and once the stream fails (a pipe closed by ``head``, a full disk
    behind ``> /dev/full``) the rest goes to /dev/null, with one note on stderr. So a complete output is never
    lost because a progress or final line could not be printed."""

    def __init__(self, stream, name: str):
        self.stream, self.name, self.failed = stream, name, False

    def write(self, text: str) -> int:
        if not self.failed:
            try:
                return self.stream.write(text)
            except UnicodeEncodeError:
                encoding = self.stream.encoding or "ascii"
                return self.write(text.encode(encoding, "backslashreplace").decode(encoding))
            except OSError as exc:
                self._fail(exc)
        return len(text)

    def flush(self) -> None:
        if not self.failed:
            try:
                self.stream.flush()
            except OSError as exc:
                self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        self.failed = True
        try:  # the buffered rest, and the interpreter's own flush at exit, go nowhere instead of failing
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self.stream.fileno())
            os.close(devnull)
        except (OSError, ValueError):
            pass
        if self.name == "stdout":
            print(f"edem: note: standard output failed ({exc.strerror or exc}); edem goes on without it",
                  file=sys.stderr)

    def fileno(self) -> int:
        return self.stream.fileno()

    def isatty(self) -> bool:
        return not self.failed and self.stream.isatty()

    @property
    def encoding(self):
        return self.stream.encoding


def _tolerant_streams() -> None:
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        if stream is not None and not isinstance(stream, _Tolerant) and hasattr(stream, "fileno"):
            setattr(sys, name, _Tolerant(stream, name))


def _unexpected(exc: BaseException, debug: bool) -> int:
    """The last resort: one line naming what edem was doing, the error and where it was raised; the
    traceback only with ``--debug``."""
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" at {Path(frames[-1].filename).name}:{frames[-1].lineno}" if frames else ""
    if isinstance(exc, MemoryError):
        print(f"edem: error: out of memory while {DOING[0]}{where}", file=sys.stderr)
        return EXIT_FAIL
    if debug:
        traceback.print_exception(exc, file=sys.stderr)
    text = str(exc).splitlines()[0][:300] if str(exc) else ""
    print(f"edem: error: unexpected {type(exc).__name__} while {DOING[0]}{where}: {text} (an edem bug: "
          "please report it with the command" + ("" if debug else "; --debug prints the traceback") + ")",
          file=sys.stderr)
    return EXIT_FAIL


def main(argv=None) -> int:
    _tolerant_streams()
    debug = os.environ.get("EDEM_DEBUG", "") not in ("", "0")
    try:
        try:
            os.getcwd()
        except OSError:
            print("edem: error: the working folder no longer exists (removed by another shell?): cd to a "
                  "folder that exists", file=sys.stderr)
            return EXIT_INPUT
        DOING[0] = "reading the command line"
        args = parser().parse_args(argv)
        debug = debug or getattr(args, "debug", False)
        numba_threads()  # a bad NUMBA_NUM_THREADS fails numba's import, wherever it comes first
        DOING[0] = f"running edem {args.command}"
        remove_stale_temp()
        return args.func(args)
    except KeyboardInterrupt:
        print("edem: interrupted: stopped, the previous output is left as it was", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (CaseError, UsageError) as exc:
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
    except Exception as exc:  # noqa: BLE001 - the last resort: a line, not a traceback
        return _unexpected(exc, debug)


if __name__ == "__main__":
    sys.exit(main())
