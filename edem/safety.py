"""What edem promises about the user's files and processes.

* **Output folders.** Every folder edem writes (a run's output, the validate report, the bench report) carries
  a manifest, :data:`MARKER`, naming what wrote it (kind, command, edem version, time, details such as the
  case and engine) and every file it wrote. A path may be replaced only if it does not exist, is an empty
  folder, or is a folder of the same kind whose every file is in its manifest or matches the writer's
  ``known`` patterns (the files that kind always writes: what lets an older, unmarked output folder be
  replaced). Anything else is refused with exit status 2 (an :class:`EdemError` starting with ``--out:``);
  ``--force`` moves it aside to ``NAME.edem-moved-<time>``, it never deletes it.
* **Temporary folders** are named ``PREFIX<pid>-<random>`` so that the next start removes those whose owning
  process is dead (:func:`remove_stale`) and leaves a concurrent run's alone.
* **Child processes** ask Linux to signal them when their parent dies (:func:`die_with_parent`), so a killed
  edem leaves no YADE or pool process behind.
"""

from __future__ import annotations

import ctypes
import fnmatch
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

from . import __version__
from .errors import EdemError

MARKER = ".edem-output.json"
"""The manifest in every output folder edem writes."""
SAFE_NAME = re.compile(r"[A-Za-z0-9._-]+")
"""What a case name may be to serve as a folder name."""
TEMP_PREFIXES = ("edem-yade-", "edem-bench-")
"""Temporary folders in the system's temporary directory, each ``PREFIX<pid>-<random>``."""
EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C (SIGINT), as a shell reports it: 128 + 2."""
PR_SET_PDEATHSIG = 1


def is_safe_name(name: str) -> bool:
    """Whether ``name`` can be a folder name as it is: only ``[A-Za-z0-9._-]``, and not ``.`` or ``..``."""
    return bool(SAFE_NAME.fullmatch(name)) and name not in (".", "..")


# ----------------------------------------------------------------------------------------------------------
# Output folders

def _files(folder: Path) -> list[str]:
    """Every file (or symbolic link) below ``folder``, as POSIX paths relative to it; links not followed."""
    found = []
    for root, dirs, names in os.walk(folder):
        base = Path(root)
        links = [d for d in dirs if (base / d).is_symlink()]
        dirs[:] = [d for d in dirs if d not in links]
        found += [(base / n).relative_to(folder).as_posix() for n in names + links]
    return sorted(found)


def write_marker(folder: Path, kind: str, **details) -> None:
    """Write the manifest of ``folder``: what wrote it and every file in it now."""
    manifest = {"written_by": "edem", "kind": kind, **details, "command": shlex.join(sys.argv),
                "edem_version": __version__, "time": datetime.now(UTC).isoformat(timespec="seconds"),
                "pid": os.getpid(), "files": [f for f in _files(folder) if f != MARKER]}
    (Path(folder) / MARKER).write_text(json.dumps(manifest, indent=1) + "\n")


def _manifest(folder: Path) -> dict | None:
    try:
        data = json.loads((folder / MARKER).read_text())
    except (OSError, ValueError):
        return None
    ok = isinstance(data, dict) and data.get("written_by") == "edem" and isinstance(data.get("files"), list)
    return data if ok else None


def _refusal(out: Path, kind: str, known: tuple[str, ...]) -> str | None:
    """Why ``out`` may not be replaced by a ``kind`` output folder, or None when it may."""
    if out.is_symlink():
        return "is a symbolic link"
    if not out.exists():
        return None
    if not out.is_dir():
        return "is a file, not a folder"
    manifest = _manifest(out)
    if manifest is not None and manifest.get("kind") != kind:
        return f"holds the output of edem {manifest.get('kind')}, not of edem {kind}"
    allowed = [MARKER, *known, *(manifest["files"] if manifest else ())]
    for name in _files(out):
        if not any(fnmatch.fnmatchcase(name, pattern) for pattern in allowed):
            return f"holds {name}, which edem did not write"
    return None


def check_out(out, kind: str, *, force: bool = False, known: tuple[str, ...] = ()) -> Path:
    """``out`` as a Path if edem may write a ``kind`` output folder there (see the module's docstring);
    else an EdemError starting with ``--out:``, naming the path and the reason. Checked before any run."""
    out = Path(out)
    if not str(out).strip():
        raise EdemError("--out: empty path")
    if out.name in ("", "..") or out.absolute() in (Path.cwd(), *Path.cwd().parents):
        raise EdemError(f"--out: {out} is the working folder, one above it or the root: name a folder below")
    above = next((p for p in out.absolute().parents if p.exists()), None)
    if above is not None and not above.is_dir():
        raise EdemError(f"--out: {out}: {above} is a file, not a folder")
    if above is not None and not os.access(above, os.W_OK | os.X_OK):
        raise EdemError(f"--out: {out}: cannot write in {above} (permission denied)")
    reason = _refusal(out, kind, known)
    if reason and not force:
        raise _refused(out, reason)
    return out


def _refused(out: Path, reason: str) -> EdemError:
    return EdemError(f"--out: {out} {reason}; refusing to replace it (choose another folder, or --force to "
                     "move it aside)")


def replace_dir(new: Path, target: Path, *, force: bool = False, known: tuple[str, ...] = ()) -> None:
    """Move the finished folder ``new`` (with its manifest) to ``target``: an edem output there of the same
    kind is replaced, anything else refused (see :func:`check_out`) or, with ``force``, moved aside."""
    new, target = Path(new), Path(target)
    reason = _refusal(target, _manifest(new)["kind"], known)
    old = None
    if reason and not force:
        raise _refused(target, reason)
    if reason:
        aside = target.with_name(f"{target.name}.edem-moved-{time.strftime('%Y%m%d-%H%M%S')}")
        while aside.exists() or aside.is_symlink():
            aside = aside.with_name(aside.name + "-1")
        target.rename(aside)
        print(f"edem: {target} {reason}: moved it aside to {aside}", file=sys.stderr)
    elif target.exists():
        old = Path(tempfile.mkdtemp(prefix=owned_prefix(f".{target.name}.old-"), dir=target.parent))
        target.rename(old / "folder")
    new.rename(target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


@contextmanager
def staged(out, kind: str, *, force: bool = False, known: tuple[str, ...] = (), **details):
    """A temporary folder beside ``out`` to write a ``kind`` output into. When the block completes, the
    folder gets its manifest (with ``details``) and replaces ``out`` (:func:`replace_dir`); on any error or
    interrupt it is removed and ``out`` is left as it was."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for prefix in (f".{out.name}.tmp-", f".{out.name}.old-"):
        remove_stale(out.parent, prefix)
    tmp = Path(tempfile.mkdtemp(prefix=owned_prefix(f".{out.name}.tmp-"), dir=out.parent))
    try:
        tmp.chmod(0o755)  # mkdtemp's 0700 would become the output folder's
        yield tmp
        write_marker(tmp, kind, **details)
        replace_dir(tmp, out, force=force, known=known)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


# ----------------------------------------------------------------------------------------------------------
# Temporary folders and child processes

def owned_prefix(prefix: str) -> str:
    """``prefix`` with this process's id: the name of a temporary folder this process owns."""
    return f"{prefix}{os.getpid()}-"


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:  # no /proc (not Linux: os.kill's answer stands), or it ended meanwhile
        return sys.platform != "linux"
    return state != "Z"


def remove_stale(folder, prefix: str) -> list[Path]:
    """Remove the folders ``PREFIX<pid>-*`` in ``folder`` whose process is dead; the ones removed."""
    pattern = re.compile(re.escape(prefix) + r"(\d+)-")
    removed = []
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return removed
    for path in entries:
        match = pattern.match(path.name)
        if match and path.is_dir() and not path.is_symlink() and not _alive(int(match.group(1))):
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def remove_stale_temp() -> None:
    """Remove the temporary folders of edem processes that died (SIGKILL) before removing them."""
    for prefix in TEMP_PREFIXES:
        remove_stale(tempfile.gettempdir(), prefix)


_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform == "linux" else None


def die_with_parent(sig: int = signal.SIGKILL, parent: int | None = None) -> None:
    """Have Linux send ``sig`` to this process when its parent dies (prctl PR_SET_PDEATHSIG; a no-op
    elsewhere). With ``parent`` (the pid it was started by), exit at once if that parent is already gone.
    Safe as a ``subprocess`` ``preexec_fn``."""
    if _LIBC is None:
        return
    _LIBC.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    if parent is not None and os.getppid() != parent:
        os._exit(1)


def child_guard():
    """A ``preexec_fn`` for ``subprocess``: the child is killed when this process dies."""
    parent = os.getpid()
    return lambda: die_with_parent(signal.SIGKILL, parent)


_CHILDREN: set[int] = set()
"""The children :func:`run_child` runs now: what :func:`exit_now` kills."""


def run_child(command: list[str], timeout: float, on_stderr_line=None,
              **popen) -> subprocess.CompletedProcess:
    """``subprocess.run(command, capture_output=True, text=True, timeout=timeout)`` for a child that dies with
    this process (:func:`child_guard`, also on SIGKILL) and that :func:`exit_now` kills first. The child is
    killed and reaped on any exception (TimeoutExpired, KeyboardInterrupt), which is then raised. With
    ``on_stderr_line``, each line of the child's stderr is passed to it as it comes (a progress report) and
    kept in the result's stderr unless it returns True."""
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          preexec_fn=child_guard(), **popen) as proc:
        _CHILDREN.add(proc.pid)
        try:
            if on_stderr_line is None:
                out, err = proc.communicate(timeout=timeout)
            else:
                out, err = _relay(proc, timeout, on_stderr_line)
        except BaseException:
            proc.kill()
            proc.wait()
            raise
        finally:
            _CHILDREN.discard(proc.pid)
    return subprocess.CompletedProcess(command, proc.returncode, out, err)


def _relay(proc: subprocess.Popen, timeout: float, on_line) -> tuple[str, str]:
    """The child's stdout and stderr, its stderr read line by line (in a thread) and passed to ``on_line`` as
    it comes, the lines it returns True for left out; TimeoutExpired after ``timeout`` s, also when the child
    writes nothing."""
    out, kept = [], []

    def read_stderr():
        for line in proc.stderr:
            if not on_line(line.rstrip("\n")):
                kept.append(line)

    readers = [threading.Thread(target=lambda: out.append(proc.stdout.read()), daemon=True),
               threading.Thread(target=read_stderr, daemon=True)]
    for reader in readers:
        reader.start()
    proc.wait(timeout)
    for reader in readers:
        reader.join()
    return "".join(out), "".join(kept)


def exit_now(status: int) -> None:
    """End this process at once with ``status``, from a signal handler: the children of :func:`run_child`
    killed and reaped, then this process's temporary folders (:data:`TEMP_PREFIXES`) removed, and no
    exception raised into the code the signal interrupted (an exception raised there can land in a
    finaliser or a lock release, where Python prints and ignores it and the job does not unwind)."""
    for pid in list(_CHILDREN):
        try:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except (ProcessLookupError, ChildProcessError):  # it ended, or was reaped, meanwhile
            pass
    for prefix in TEMP_PREFIXES:
        for path in Path(tempfile.gettempdir()).glob(owned_prefix(prefix) + "*"):
            shutil.rmtree(path, ignore_errors=True)
    os._exit(status)
