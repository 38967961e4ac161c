"""How many threads the core's kernels run on: ``--threads``, else ``EDEM_THREADS``, else every core, at
most the cores and numba's ``NUMBA_NUM_THREADS``; read without importing numba.

numba reads ``NUMBA_NUM_THREADS`` once, when it is imported: a value below 1 makes that import fail (a
``ValueError`` traceback from ``numba/np/ufunc/parallel.py``, whatever edem was about to do), one that is not
an integer is ignored with a warning. :func:`numba_threads` checks it first, so that a bad value is one line
naming it (exit status 2) before anything imports numba.
"""

from __future__ import annotations

import functools
import os
import re

from ._errors import UsageError

NUMBA_VARIABLE, EDEM_VARIABLE = "NUMBA_NUM_THREADS", "EDEM_THREADS"


def cores() -> int:
    """The cores this process may run on (its CPU affinity, as numba counts them; else every core)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # no affinity on this platform
        return max(1, os.cpu_count() or 1)


def numba_threads() -> int:
    """The most threads numba runs: ``NUMBA_NUM_THREADS`` when set, else :func:`cores`; UsageError naming the
    variable (exit status 2) when numba cannot use it."""
    text = os.environ.get(NUMBA_VARIABLE)
    if text is None:
        return cores()
    try:
        count = int(text)  # numba's own reading of it
    except ValueError:
        count = None
    if count is None or count < 1:
        what = "numba's import fails on it" if count is not None else "numba would ignore it"
        raise UsageError(f"{NUMBA_VARIABLE} = {text!r} is not a positive integer ({what}): set it to a "
                         "thread count or unset it")
    return count


def thread_count(requested: str | int | None = None) -> int:
    """The kernels' thread count: ``requested`` (``--threads``), else ``EDEM_THREADS``, else every core; at
    most :func:`cores` and :func:`numba_threads`, with a note when a request is above them. EdemError naming
    the option or the variable (UsageError) when it is not a positive integer (ASCII digits, at most 9)."""
    limit = min(cores(), numba_threads())
    if numba_threads() > cores():
        _note_once(f"{NUMBA_VARIABLE} {numba_threads()} is more than the {cores()} cores this process may "
                   f"run on: the kernels run on at most {cores()}")
    source, text = ("--threads", requested) if requested is not None else (
        EDEM_VARIABLE, os.environ.get(EDEM_VARIABLE))
    if text is None:
        return limit
    text = str(text).strip()
    if not re.fullmatch(r"[0-9]{1,9}", text) or int(text) < 1:
        what = f"--threads: got {text!r}" if source == "--threads" else f"{EDEM_VARIABLE} = {text!r}"
        raise UsageError(f"{what}: takes a positive integer (ASCII digits, at most 9)")
    count = int(text)
    if count > limit:
        _note_once(f"{source} {count} is more than the {limit} thread{'s' * (limit > 1)} this process may "
                   f"run ({cores()} cores, {NUMBA_VARIABLE} {numba_threads()}): running {limit}")
    return min(count, limit)


@functools.cache
def _note_once(text: str) -> None:
    """A note, once per process (the core's every run asks again)."""
    from ._guards import note  # numba may be imported now: NUMBA_NUM_THREADS was checked

    note(text)
