"""Child processes of the adapters and the harness: they die with their parent, and an interrupted job ends
at once.

The YADE engines run YADE in a child process, the bench runs each engine in its own, and the validation
pool's workers are children of ``edem validate``. Each asks Linux to signal it when its parent dies
(:func:`die_with_parent`), so a killed edem leaves no YADE or pool process behind; :func:`run_child` runs a
command as such a child, and :func:`exit_now` (from a signal handler) kills the children it runs, removes
this process's temporary folders (:func:`edem.remove_own_temporary`) and ends the process.
Installed as ``edem_reference.processes``.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading

from edem import remove_own_temporary

PR_SET_PDEATHSIG = 1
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
    killed and reaped, then this process's temporary folders removed
    (:func:`edem.remove_own_temporary`), and no exception raised into the code the signal
    interrupted (an exception raised there can land in a finaliser or a lock release, where Python prints
    and ignores it and the job does not unwind)."""
    for pid in list(_CHILDREN):
        try:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except (ProcessLookupError, ChildProcessError):  # it ended, or was reaped, meanwhile
            pass
    remove_own_temporary()
    os._exit(status)
