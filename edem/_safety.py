"""What edem promises about the user's files and processes.

* **Output folders.** Every folder edem writes (a run's output, the validate report, the bench report) carries
  a manifest, :data:`MARKER`: what wrote it (kind, command, edem version, time, details such as the case and
  engine), the absolute path of the folder it was written for, a random id, and every entry in it by exact
  relative path, each file with its size and SHA-256. A path may be replaced only if it does not exist, is an
  empty folder, or is an output folder of the same kind whose manifest is a regular file of this format,
  written for this very folder, and whose every entry is listed and unchanged (:func:`verdict`). Anything
  else (a user's note, a changed file, an unknown name, a link, a manifest copied from elsewhere or from an
  older edem that listed patterns) is refused with exit status 2 naming the first such entry; ``--force``
  moves a plain file or folder aside to ``NAME.edem-moved-<time>``, it never deletes it, and moves nothing
  else (a device, a FIFO, a mount point).
* **Temporary folders** are named ``PREFIX<pid>-<id>`` and hold :data:`TEMP_MARKER` with the same pid and id
  and their own path; the next start removes such a folder only when its marker says so and its process is
  dead (:func:`remove_stale`), never anything else; a job ended by a signal removes its own at once
  (:func:`remove_own_temporary`).

Child processes (that they die with their parent, and are killed first when a job is interrupted) are the
adapters' and the harness's: ``edem_reference.processes``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import secrets
import shlex
import shutil
import stat
import sys
import tempfile
import time
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

from . import __version__
from ._errors import EdemError

MARKER = ".edem-output.json"
"""The manifest in every output folder edem writes."""
TEMP_MARKER = ".edem-temporary.json"
"""The marker in every temporary folder edem makes: its pid, id and path."""
FORMAT = 2
"""The manifest's format: 2 lists every entry with its size and hash (1, before 2026-12-22, listed patterns,
which cannot tell a user's file from edem's: such a folder is refused)."""
SAFE_NAME = re.compile(r"[A-Za-z0-9._-]+")
"""What a case name may be to serve as a folder name."""
TEMP_PREFIXES = ("edem-yade-", "edem-bench-")
"""Temporary folders in the system's temporary directory, each ``PREFIX<pid>-<id>``."""
EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C (SIGINT), as a shell reports it: 128 + 2."""
ID_HEX = 16
"""Hex digits of a temporary folder's random id (64 bits)."""
STEM_BYTES = 160
"""A name longer than this (in UTF-8 bytes) is shortened, with a hash, in the temporary and moved-aside names
built from it, so that they stay within a file system's 255-byte limit."""
MANIFEST_BYTES = 64 << 20
"""A manifest (or marker) larger than this is not edem's: it lists a few hundred files at most, ~150 bytes
each."""


def is_safe_name(name: str) -> bool:
    """Whether ``name`` can be a folder name as it is: only ``[A-Za-z0-9._-]``, and not ``.`` or ``..``."""
    return bool(SAFE_NAME.fullmatch(name)) and name not in (".", "..")


# ----------------------------------------------------------------------------------------------------------
# Output folders

def place(path) -> Path:
    """``path`` made absolute with its parent's links resolved (not its own: a link is not followed): the
    name edem records for a folder and compares with."""
    path = Path(os.path.abspath(path))
    return Path(os.path.realpath(path.parent)) / path.name


def _walk(folder: Path, rel: str = ""):
    """Every entry below ``folder`` (links not followed), depth first in name order, as (POSIX path relative
    to it, kind): ``"dir"``, ``"file"`` (a regular file), ``"symbolic link"`` or what else it is (``"FIFO"``,
    ``"character device"``, ...). A generator: a refusal stops at the first entry it needs."""
    with os.scandir(folder) as listing:
        entries = sorted(listing, key=lambda e: e.name)
    for entry in entries:
        name = f"{rel}{entry.name}"
        mode = entry.stat(follow_symlinks=False).st_mode
        kind = ("symbolic link" if stat.S_ISLNK(mode) else "dir" if stat.S_ISDIR(mode)
                else "file" if stat.S_ISREG(mode) else _kind_name(mode))
        yield name, kind
        if kind == "dir":
            yield from _walk(Path(entry.path), name + "/")


def _digest(path: Path) -> str:
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def _repository(folder: Path) -> tuple[Path, str] | None:
    """The git work tree ``folder`` is in and its path there, or None (a ``.git`` above it marks one)."""
    for top in folder.parents:
        if (top / ".git").exists():
            return top, folder.relative_to(top).as_posix()
    return None


def write_marker(folder: Path, kind: str, *, target, ident: str, preserved: tuple[str, ...] = (),
                 **details) -> None:
    """Write the manifest of ``folder``, to be moved to ``target``: what wrote it, ``target``'s place, the id,
    and every entry in it now (the ``preserved`` sub-folders, other commands' outputs carried over, apart)."""
    folder, target = Path(folder), place(target)
    entries = {name: kind_ for name, kind_ in _walk(folder)
               if name != MARKER and name != TEMP_MARKER and not _below(name, preserved)}
    repository = _repository(target)
    manifest = {"written_by": "edem", "format": FORMAT, "kind": kind, **details,
                "command": shlex.join(sys.argv), "edem_version": __version__,
                "time": datetime.now(UTC).isoformat(timespec="seconds"), "pid": os.getpid(),
                "id": ident, "folder": str(target),
                "repository_folder": repository[1] if repository else None,
                "preserved": list(preserved),
                "dirs": [name for name, k in entries.items() if k == "dir"],
                "files": {name: {"size": (folder / name).stat().st_size, "sha256": _digest(folder / name)}
                          for name, k in entries.items() if k == "file"}}
    odd = [name for name, k in entries.items() if k not in ("dir", "file")]
    if odd:  # edem writes files and folders only
        raise EdemError(f"{folder}: {odd[0]} is a {entries[odd[0]]}: not written by edem")
    (folder / MARKER).write_text(json.dumps(manifest, indent=1) + "\n")


def _below(name: str, folders: tuple[str, ...]) -> bool:
    return any(name == f or name.startswith(f + "/") for f in folders)


def _manifest(folder: Path) -> tuple[dict | None, str]:
    """The manifest of ``folder`` and "", or None and why it is not one edem wrote for this folder."""
    path = folder / MARKER
    try:
        mode = path.lstat().st_mode
    except OSError:
        return None, f"has no edem manifest ({MARKER})"
    if not stat.S_ISREG(mode):
        return None, f"has a {MARKER} that is not a regular file (a link or another kind of entry)"
    try:
        if path.stat().st_size > MANIFEST_BYTES:
            return None, f"has a {MARKER} too large to be edem's"
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None, f"has a {MARKER} that is not edem's (not readable JSON)"
    if not isinstance(data, dict) or data.get("written_by") != "edem":
        return None, f"has a {MARKER} that is not edem's"
    if data.get("format") != FORMAT:
        return None, ("has a manifest of an older edem (it lists file patterns, not each file with its "
                      "hash), so edem cannot tell that it wrote every file in it")
    files, dirs, preserved = data.get("files"), data.get("dirs"), data.get("preserved", [])
    well_formed = (isinstance(files, dict) and isinstance(dirs, list) and isinstance(preserved, list)
                   and all(isinstance(v, dict) and isinstance(v.get("size"), int)
                           and isinstance(v.get("sha256"), str) for v in files.values())
                   and all(isinstance(d, str) for d in dirs + preserved)
                   and isinstance(data.get("id"), str) and isinstance(data.get("folder"), str))
    if not well_formed:
        return None, f"has a {MARKER} that is not edem's (its fields are not edem's)"
    return data, ""


def _written_here(manifest: dict, folder: Path) -> bool:
    """Whether ``manifest`` was written for ``folder``: its recorded place, or the same path in a clone of the
    git work tree it was written in (a committed report)."""
    if manifest["folder"] == str(place(folder)):
        return True
    recorded, here = manifest.get("repository_folder"), _repository(place(folder))
    return recorded is not None and here is not None and here[1] == recorded


def _kind_name(mode: int) -> str:
    for test, name in ((stat.S_ISCHR, "character device"), (stat.S_ISBLK, "block device"),
                       (stat.S_ISFIFO, "FIFO"), (stat.S_ISSOCK, "socket")):
        if test(mode):
            return name
    return "special file"


def verdict(out, kind: str, preserved: tuple[str, ...] = ()) -> tuple[str | None, bool]:
    """Why ``out`` may not be replaced by a ``kind`` output folder (None when it may), and whether ``--force``
    may move it aside (a plain file, folder or link: not a device, FIFO, socket or mount point)."""
    out = Path(out)
    try:
        mode = out.lstat().st_mode
    except FileNotFoundError:
        return None, True
    if stat.S_ISLNK(mode):
        return "is a symbolic link", True
    if stat.S_ISREG(mode):
        return "is a file, not a folder", True
    if not stat.S_ISDIR(mode):
        return f"is a {_kind_name(mode)}, not a folder", False
    if os.path.ismount(out):
        return ("is a mount point (edem writes a new folder beside the target and renames it into place, "
                "which a mount point cannot take): name a folder inside it"), False
    first = next((entry for entry in _walk(out) if entry[0] != MARKER), None)
    if first is None and not os.path.lexists(out / MARKER):
        return None, True
    manifest, why = _manifest(out)
    if manifest is None:
        name, entry = first or (MARKER, "file")
        return f"{why}; it holds {name}{'/' if entry == 'dir' else ''}, which edem did not write", True
    if manifest.get("kind") != kind:
        return f"holds the output of edem {manifest.get('kind')}, not of edem {kind}", True
    if not _written_here(manifest, out):
        return (f"has a manifest written for another folder, {manifest['folder']} (copied or moved here), so "
                "edem cannot tell that it wrote this one"), True
    return _unlisted(out, manifest, preserved), True


def _unlisted(folder: Path, manifest: dict, preserved: tuple[str, ...]) -> str | None:
    """The first entry of ``folder`` that its ``manifest`` does not list as it is now, and why; None when
    every entry is edem's (the ``preserved`` sub-folders need hold only files and folders). Every name is
    checked before any file is read for its hash."""
    files, dirs = manifest["files"], set(manifest["dirs"])
    listed = []
    for name, entry in _walk(folder):
        if name == MARKER:
            continue
        if _below(name, preserved):
            if entry not in ("dir", "file"):
                return f"holds {name}, a {entry} edem did not write"
        elif entry == "dir":
            if name not in dirs:
                return f"holds {name}/, which edem did not write"
        elif entry != "file":
            return f"holds {name}, a {entry} edem did not write"
        elif name not in files:
            return f"holds {name}, which edem did not write"
        else:
            listed.append(name)
    for name in listed:
        if (folder / name).stat().st_size != files[name]["size"] or \
                _digest(folder / name) != files[name]["sha256"]:
            return f"holds {name}, changed since edem wrote it"
    return None


def _name_limit(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def check_out(out, kind: str, *, force: bool = False, preserved: tuple[str, ...] = ()) -> Path:
    """``out`` as a Path if edem may write a ``kind`` output folder there (see the module's docstring);
    else an EdemError starting with ``--out:``, naming the path and the reason. Checked before any run: also
    that a folder can be made beside it (a probe, removed at once: a read-only or pseudo file system such
    as /proc, no permission) and that its name fits the file system."""
    out = Path(out)
    if not str(out).strip():
        raise EdemError("--out: empty path")
    if "\0" in str(out):
        raise EdemError("--out: the path contains a NUL character")
    try:
        absolute = Path(os.path.abspath(out))
    except OSError as exc:  # the working folder was removed
        raise EdemError(f"--out: {out}: {exc.strerror}") from None
    if out.name in ("", "..") or absolute in (Path.cwd(), *Path.cwd().parents):
        raise EdemError(f"--out: {out} is the working folder, one above it or the root: name a folder below")
    above = next((p for p in absolute.parents if os.path.lexists(p)), Path("/"))
    if not above.is_dir():
        raise EdemError(f"--out: {out}: {above} is a file, not a folder")
    limit = _name_limit(above)
    long = next((part for part in absolute.relative_to(above).parts if len(os.fsencode(part)) > limit), None)
    if long is not None:
        raise EdemError(f"--out: {out}: the name {long[:40]}... is {len(os.fsencode(long))} bytes long; this "
                        f"file system takes at most {limit}")
    if len(os.fsencode(str(absolute))) > 4000:
        raise EdemError(f"--out: {out}: the path is {len(os.fsencode(str(absolute)))} bytes long (at most "
                        "4000)")
    reason, movable = verdict(out, kind, preserved)
    if reason and not (force and movable):
        raise _refused(out, reason, movable)
    try:
        probe = make_temporary(above, f".{stem(out.name)}.probe-")
    except OSError as exc:
        raise EdemError(f"--out: {out}: cannot make a folder in {above}: {exc.strerror}") from None
    shutil.rmtree(probe, ignore_errors=True)
    return out


def _refused(out: Path, reason: str, movable: bool) -> EdemError:
    remedy = "choose another folder, or --force to move it aside" if movable else \
        "choose another folder (--force moves aside only a plain file, folder or link)"
    return EdemError(f"--out: {out} {reason}; refusing to replace it ({remedy})")


def stem(name: str) -> str:
    """``name``, or if longer than :data:`STEM_BYTES` its start and a hash of it: what temporary and
    moved-aside names are built from."""
    raw = os.fsencode(name)
    if len(raw) <= STEM_BYTES:
        return name
    return os.fsdecode(raw[:STEM_BYTES - 17]).rstrip("\udcff") + "~" + hashlib.sha256(raw).hexdigest()[:16]


def _move_aside(source: Path, target: Path, reason: str) -> Path:
    """Rename ``source`` (``target``, or where it was moved) to ``TARGET.edem-moved-<time>`` beside it,
    saying so on stderr."""
    aside = target.with_name(f"{stem(target.name)}.edem-moved-{time.strftime('%Y%m%d-%H%M%S')}")
    while os.path.lexists(aside):
        aside = aside.with_name(aside.name + "-1")
    source.rename(aside)
    print(f"edem: {target} {reason}: moved it aside to {aside}", file=sys.stderr)
    return aside


def replace_dir(new: Path, target: Path, *, force: bool = False, preserved: tuple[str, ...] = ()) -> None:
    """Move the finished folder ``new`` (with its manifest) to ``target``: an edem output there of the same
    kind is replaced, anything else refused (see :func:`check_out`) or, with ``force``, moved aside. The old
    output is checked again after it was moved out of the way, and kept (moved aside) if something was added
    to it or changed meanwhile."""
    new, target = Path(new), Path(target)
    kind = json.loads((new / MARKER).read_text())["kind"]
    reason, movable = verdict(target, kind, preserved)
    if reason and not (force and movable):
        raise _refused(target, reason, movable)
    old = None
    if reason:
        _move_aside(target, target, reason)
    elif os.path.lexists(target):
        old = make_temporary(target.parent, f".{stem(target.name)}.old-")
        target.rename(old / "folder")
    new.rename(target)
    if old is not None:
        manifest, why = _manifest(old / "folder")
        late = _unlisted(old / "folder", manifest, preserved) if manifest is not None else \
            why if next(_walk(old / "folder"), None) is not None else None  # an empty folder is no one's
        if late:  # changed between the check and the move: kept
            _move_aside(old / "folder", target, f"(the previous output) {late} while this one was written")
        shutil.rmtree(old, ignore_errors=True)


@contextmanager
def staged(out, kind: str, *, force: bool = False, preserved: tuple[str, ...] = (), **details):
    """A temporary folder beside ``out`` to write a ``kind`` output into. When the block completes, the
    folder gets its manifest (with ``details``) and replaces ``out`` (:func:`replace_dir`); on any error or
    interrupt it is removed and ``out`` is left as it was. A file system error while writing (disk full, file
    too large) is an EdemError saying so."""
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        for prefix in (f".{stem(out.name)}.tmp-", f".{stem(out.name)}.old-"):
            remove_stale(out.parent, prefix)
        tmp = make_temporary(out.parent, f".{stem(out.name)}.tmp-")
    except OSError as exc:
        raise EdemError(f"--out: {out}: cannot make a folder beside it: {exc.strerror}") from None
    try:
        tmp.chmod(0o755)  # the temporary folder's 0700 would become the output folder's
        yield tmp
        ident = json.loads((tmp / TEMP_MARKER).read_text())["id"]
        write_marker(tmp, kind, target=out, ident=ident, preserved=preserved, **details)
        (tmp / TEMP_MARKER).unlink()  # the manifest, with the same pid and id, marks it from here on
        replace_dir(tmp, out, force=force, preserved=preserved)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        where = f" ({exc.filename})" if exc.filename else ""
        raise EdemError(f"writing {out} failed: {exc.strerror or exc}{where}; nothing was replaced, the "
                        "previous output is as it was") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


# ----------------------------------------------------------------------------------------------------------
# Temporary folders

def owned_prefix(prefix: str) -> str:
    """``prefix`` with this process's id: the start of the name of a temporary folder this process owns."""
    return f"{prefix}{os.getpid()}-"


def make_temporary(parent, prefix: str) -> Path:
    """A new folder ``PREFIX<pid>-<id>`` in ``parent`` (mode 0700), holding :data:`TEMP_MARKER` with that pid,
    id and its path: what lets a later start (:func:`remove_stale`) tell it is edem's."""
    parent = Path(parent)
    while True:
        ident = secrets.token_hex(ID_HEX // 2)
        path = parent / f"{owned_prefix(prefix)}{ident}"
        try:
            path.mkdir(mode=0o700)
            break
        except FileExistsError:
            continue
    try:
        (path / TEMP_MARKER).write_text(json.dumps({"written_by": "edem", "pid": os.getpid(), "id": ident,
                                                    "folder": str(place(path))}) + "\n")
    except BaseException:
        shutil.rmtree(path, ignore_errors=True)
        raise
    return path


@contextmanager
def temporary(prefix: str, parent=None):
    """A temporary folder of :func:`make_temporary` in ``parent`` (default: the system's temporary directory),
    removed when the block ends."""
    path = make_temporary(parent if parent is not None else tempfile.gettempdir(), prefix)
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):  # another user's process; a number no pid can be
        return True
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:  # no /proc (not Linux: os.kill's answer stands), or it ended meanwhile
        return sys.platform != "linux"
    return state != "Z"


def _owned(path: Path, pid: int, ident: str) -> bool:
    """Whether ``path`` is a folder edem made as ``PREFIX<pid>-<ident>``: its marker (or, once finished, its
    manifest), a regular file, names that pid and id, and the marker its own path."""
    for name in (TEMP_MARKER, MARKER):
        marker = path / name
        try:
            if not stat.S_ISREG(marker.lstat().st_mode) or marker.stat().st_size > MANIFEST_BYTES:
                continue
            data = json.loads(marker.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if not (isinstance(data, dict) and data.get("written_by") == "edem" and data.get("pid") == pid
                and data.get("id") == ident):
            continue
        if name == MARKER or data.get("folder") == str(place(path)):
            return True
    return False


def remove_stale(folder, prefix: str) -> list[Path]:
    """Remove the folders ``PREFIX<pid>-<id>`` in ``folder`` that edem made (:func:`_owned`) and whose process
    is dead; the ones removed. Nothing else is touched, whatever its name."""
    pattern = re.compile(re.escape(prefix) + rf"(\d{{1,10}})-([0-9a-f]{{{ID_HEX}}})")
    removed = []
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return removed
    for path in entries:
        match = pattern.fullmatch(path.name)
        if not match or path.is_symlink() or not path.is_dir():
            continue
        pid, ident = int(match.group(1)), match.group(2)
        if not _alive(pid) and _owned(path, pid, ident):
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def remove_stale_temp() -> None:
    """Remove the temporary folders of edem processes that died (SIGKILL) before removing them."""
    for prefix in TEMP_PREFIXES:
        remove_stale(tempfile.gettempdir(), prefix)


def remove_own_temporary() -> None:
    """Remove this process's own temporary folders (:data:`TEMP_PREFIXES`, each checked by its marker): what
    a job ended at once by a signal leaves (``edem_reference.processes.exit_now``)."""
    for prefix in TEMP_PREFIXES:
        for path in Path(tempfile.gettempdir()).glob(owned_prefix(prefix) + "*"):
            match = re.fullmatch(r"\d+-([0-9a-f]+)", path.name[len(prefix):])
            if match and _owned(path, os.getpid(), match.group(1)):
                shutil.rmtree(path, ignore_errors=True)
