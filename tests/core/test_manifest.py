"""An output folder's manifest is no licence to delete. A folder is replaced
only when its manifest is a regular file of this format, written for this folder, and lists every entry in it
by exact path with its size and hash; anything else is exit status 2 naming the first such entry, with
nothing touched. Stale temporary folders are removed only when edem's own marker says they are edem's.
``--out`` is checked before the run (mount points, /proc, names too long), a failed write or print is a
message, and an unexpected error is one line (a report folder's own cases: tests/harness/test_safety.py)."""

import json
import os
import resource
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from edem import _engines as engines
from edem import _safety as safety
from edem._safety import MARKER, TEMP_MARKER, check_out
from edem.cli import main as edem
from tests.core.test_run_output import case_file, dead_folders, no_simulation, tree, user_folder

EDEM = str(Path(sys.executable).with_name("edem"))


def run_output(tmp_path, name="out"):
    """A run's output folder, written by edem."""
    out = tmp_path / name
    assert edem(["run", str(case_file(tmp_path)), "--out", str(out)]) == 0
    return out


def refused(argv, capsys, words, *folders):
    """``edem argv`` exits 2 with ``words`` in its one line, and leaves ``folders`` byte-identical."""
    before = [tree(f) for f in folders]
    status = edem(argv)
    err = capsys.readouterr().err
    print(err)
    assert status == 2 and words in err and err.count("\n") == 1
    assert [tree(f) for f in folders] == before


def forge(where, manifest):
    (where / MARKER).write_text(json.dumps({"written_by": "edem", **manifest}))


HAND_WRITTEN = [
    {"kind": "run", "files": ["*"]},   # the forged pattern
    {"kind": "run", "files": ["thesis.tex", "data/run1.csv"]},   # an old-format list naming the user's files
    {"kind": "run", "format": 2, "id": "0" * 16, "folder": "X", "dirs": ["data"], "preserved": [],
     "files": {"thesis.tex": {"size": 1, "sha256": "0"}, "data/run1.csv": {"size": 1, "sha256": "0"}}},
]
"""Manifests a user might write or copy to get a folder replaced."""


@pytest.mark.parametrize("manifest", HAND_WRITTEN)
def test_a_hand_written_manifest_is_no_licence(manifest, tmp_path, capsys, monkeypatch):
    out = tmp_path / "mine"
    user_folder(out)
    manifest = json.loads(json.dumps(manifest).replace('"X"', json.dumps(str(out))))
    forge(out, manifest)
    no_simulation(monkeypatch)
    words = "changed since edem wrote it" if "format" in manifest else "manifest of an older edem"
    refused(["run", str(case_file(tmp_path)), "--out", str(out)], capsys, words, out)


def test_a_manifest_copied_or_linked_from_another_output_is_no_licence(tmp_path, capsys, monkeypatch):
    real = run_output(tmp_path, "real")
    mine = tmp_path / "mine"
    user_folder(mine)
    case = str(case_file(tmp_path))
    no_simulation(monkeypatch)
    (mine / MARKER).symlink_to(real / MARKER)
    refused(["run", case, "--out", str(mine)], capsys, f"has a {MARKER} that is not a regular file", mine)
    (mine / MARKER).unlink()
    shutil.copy(real / MARKER, mine / MARKER)
    refused(["run", case, "--out", str(mine)], capsys, f"written for another folder, {real}", mine)
    copy = tmp_path / "kept-copy"   # a whole output copied away to keep it: not replaced either
    shutil.copytree(real, copy)
    refused(["run", case, "--out", str(copy)], capsys, "copied or moved here", copy)


def test_a_link_or_special_file_inside_an_output_is_not_edem_s(tmp_path, capsys, monkeypatch):
    out = run_output(tmp_path)
    case = str(case_file(tmp_path))
    no_simulation(monkeypatch)
    (out / "link").symlink_to(tmp_path)
    refused(["run", case, "--out", str(out)], capsys, "holds link, a symbolic link edem did not write", out)
    (out / "link").unlink()
    os.mkfifo(out / "fifo")
    refused(["run", case, "--out", str(out)], capsys, "holds fifo, a FIFO edem did not write", out)


def test_the_old_folder_is_kept_when_a_file_appears_during_the_run(tmp_path, monkeypatch, capsys):
    """A file added to the old output between the start's check and the swap is not deleted with it: the
    old folder is checked again after it was moved away, and moved aside whole."""
    out = run_output(tmp_path)
    real = engines.run_engine

    def add_a_note(*args, **kwargs):
        result = real(*args, **kwargs)
        (out / "late-note.txt").write_text("mine")
        return result

    monkeypatch.setattr(engines, "run_engine", add_a_note)
    assert edem(["run", str(case_file(tmp_path)), "--out", str(out)]) == 2   # refused at the swap
    print(capsys.readouterr().err)
    assert (out / "late-note.txt").read_text() == "mine"
    monkeypatch.setattr(safety, "verdict", lambda *a, **k: (None, True))   # the race: the check passed
    assert edem(["run", str(case_file(tmp_path)), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    print(err)
    aside = [p for p in tmp_path.iterdir() if p.name.startswith("out.edem-moved-")]
    assert len(aside) == 1 and (aside[0] / "late-note.txt").read_text() == "mine"
    assert "late-note.txt, which edem did not write while this one was written" in err


def test_the_stale_sweep_touches_only_edem_s_own_folders(tmp_path, monkeypatch):
    """A user's folders named like edem's temporary ones (``.res.old-<N>-05-01``, ``edem-yade-2024-notes``, a
    dead pid with an id but no marker, a marker naming another pid or copied from elsewhere) are kept; a dead
    edem's marked folders are removed."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    tmp = str(tmp_path / "tmp")
    stale = dead_folders(tmp, "edem-yade-", tmp_path, ".res.old-")
    dead = int(stale[0].name.split("-")[2])
    users = [tmp_path / ".res.old-2024-05-01", tmp_path / "tmp" / "edem-yade-2024-notes",
             tmp_path / f".res.old-{dead}-{'a' * 16}", tmp_path / "tmp" / f"edem-bench-{dead}-{'b' * 16}"]
    for folder in users:
        folder.mkdir()
        (folder / "thesis.tex").write_text("mine")
    copied = tmp_path / f".res.tmp-{dead}-{stale[1].name[-16:]}"   # another folder's marker, copied in
    shutil.copytree(stale[1], copied)
    users.append(copied)
    assert edem(["run", str(case_file(tmp_path)), "--out", str(tmp_path / "res")]) == 0
    print("left:", sorted(p.name for p in tmp_path.iterdir()), os.listdir(tmp))
    assert [p for p in stale if p.exists()] == []
    assert [p for p in users if not p.is_dir()] == []


def test_force_moves_only_plain_files_and_folders(tmp_path, capsys, monkeypatch):
    no_simulation(monkeypatch)
    case = str(case_file(tmp_path))
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    nodes = [(fifo, "is a FIFO, not a folder")]
    try:
        os.mknod(tmp_path / "mynull", 0o666 | stat.S_IFCHR, os.makedev(1, 3))
        nodes.append((tmp_path / "mynull", "is a character device, not a folder"))
    except PermissionError:
        print("not root: the character device is not made (the FIFO takes the same path)")
    for node, words in nodes:
        for force in ([], ["--force"]):
            assert edem(["run", case, "--out", str(node), *force]) == 2
            err = capsys.readouterr().err
            print(err)
            assert words in err and "--force moves aside only a plain file, folder or link" in err
            assert not stat.S_ISDIR(node.lstat().st_mode) and not stat.S_ISREG(node.lstat().st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["tiny.toml", *(n.name for n, _ in nodes)])


def mounted(path, size="256k"):
    path.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({done.stderr.strip()}): the mount-point rule is also "
                    "checked by test_a_mount_point_is_refused_as_the_code_sees_it")
    return path


def test_a_mount_point_and_proc_are_refused_before_the_run(tmp_path, capsys, monkeypatch):
    no_simulation(monkeypatch)
    case = str(case_file(tmp_path))
    mnt = mounted(tmp_path / "mnt")
    try:
        for force in ([], ["--force"]):
            refused(["run", case, "--out", str(mnt), *force], capsys, "is a mount point", mnt)
    finally:
        subprocess.run(["umount", str(mnt)], check=True)
    refused(["run", case, "--out", "/proc/edem-hostile3"], capsys,
            "--out: /proc/edem-hostile3: cannot make a folder in /proc")


def test_a_mount_point_is_refused_as_the_code_sees_it(tmp_path, monkeypatch):
    (tmp_path / "mnt").mkdir()
    monkeypatch.setattr(os.path, "ismount", lambda p: Path(p) == tmp_path / "mnt")
    with pytest.raises(safety.EdemError, match="is a mount point"):
        check_out(tmp_path / "mnt", "run", force=True)


def test_disk_full_while_writing_is_a_message_and_keeps_the_previous_output(tmp_path, capsys):
    disk = mounted(tmp_path / "disk", size="512k")
    try:
        out = disk / "out"
        case = case_file(tmp_path)
        case.write_text(case.read_text().replace("duration = 0.001",
                                                 "duration = 0.01\noutput_interval = 1e-4"))
        assert edem(["run", str(case), "--out", str(out)]) == 0
        before = tree(out)
        capsys.readouterr()
        case.write_text(case.read_text().replace("output_interval = 1e-4", "output_interval = 1e-6"))
        assert edem(["run", str(case), "--out", str(out)]) == 1
        err = capsys.readouterr().err
        print(err, os.listdir(disk))
        assert f"edem: error: writing {out} failed: No space left on device" in err and err.count("\n") == 1
        assert tree(out) == before and os.listdir(disk) == ["out"]
    finally:
        subprocess.run(["umount", str(disk)], check=True)


def test_a_file_too_large_is_a_message(tmp_path):
    case = case_file(tmp_path)
    case.write_text(case.read_text().replace("duration = 0.001", "duration = 0.001\noutput_interval = 1e-6"))

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    done = subprocess.run([EDEM, "run", str(case), "--out", str(tmp_path / "out")], capture_output=True,
                          text=True, preexec_fn=limit, timeout=120)
    print(done.returncode, done.stderr)
    assert done.returncode == 1 and "failed: File too large" in done.stderr and "Traceback" not in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.toml"]


def test_names_too_long_are_refused_before_the_run_and_long_ones_work(tmp_path, capsys, monkeypatch):
    case = str(case_file(tmp_path))
    long = tmp_path / ("x" * 240)   # a valid name whose old temporary name '.NAME.tmp-PID-xxxx' was not
    assert edem(["run", case, "--out", str(long)]) == 0
    assert edem(["run", case, "--out", str(long)]) == 0   # and replaced
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["tiny.toml", long.name])
    no_simulation(monkeypatch)
    capsys.readouterr()
    refused(["run", case, "--out", str(tmp_path / ("y" * 300))], capsys, "is 300 bytes long; this file "
            "system takes at most 255")
    named = tmp_path / "long-name.toml"
    named.write_text(case_file(tmp_path).read_text().replace('name = "tiny"', f'name = "{"n" * 300}"'))
    monkeypatch.chdir(tmp_path)
    refused(["run", str(named)], capsys, "300 characters, too long to name the output folder")


def cli(args, **kwargs):
    streams = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE}
    return subprocess.run([EDEM, *args], text=True, timeout=120, **{**streams, **kwargs})


@pytest.mark.slow
def test_a_print_that_fails_loses_no_output(tmp_path):
    """The output is written before the final lines are printed: a locale without the case name's characters,
    a full disk behind stdout and a pipe closed early leave exit 0, the output complete and one note."""
    case = case_file(tmp_path, "snowman")
    case.write_text(case.read_text().replace('name = "snowman"', 'name = "snow\u2603man"'))
    ascii_env = dict(os.environ, PYTHONIOENCODING="ascii")
    done = cli(["run", str(case), "--out", str(tmp_path / "a")], env=ascii_env)
    print(done.returncode, done.stdout, done.stderr)
    assert done.returncode == 0 and "snow\\u2603man" in done.stdout and done.stderr == ""
    with open("/dev/full", "w") as full:
        done = cli(["run", str(case), "--out", str(tmp_path / "b")], stdout=full, stderr=subprocess.PIPE)
    print(done.returncode, done.stderr)
    assert done.returncode == 0 and done.stderr.count("\n") == 1
    assert "standard output failed (No space left on device)" in done.stderr
    read, write = os.pipe()
    os.close(read)   # the reader is gone before edem writes: every write is EPIPE
    done = cli(["run", str(case), "--out", str(tmp_path / "c")], stdout=write, stderr=subprocess.PIPE)
    os.close(write)
    print(done.returncode, done.stderr)
    assert done.returncode == 0 and "standard output failed (Broken pipe)" in done.stderr
    for name in "abc":
        assert sorted(os.listdir(tmp_path / name)) == [MARKER, "energy.csv", "summary.json", "trajectory.csv"]


def test_a_removed_working_folder_is_a_message(tmp_path):
    gone = tmp_path / "gone"
    gone.mkdir()
    done = cli(["run", str(case_file(tmp_path))], cwd=gone, preexec_fn=lambda: os.rmdir(gone))
    print(done.returncode, done.stderr)
    assert done.returncode == 2 and "the working folder no longer exists" in done.stderr
    assert "Traceback" not in done.stderr


def test_an_unexpected_error_is_one_line_and_the_traceback_is_under_debug(tmp_path, capsys, monkeypatch):
    def broken(*args, **kwargs):
        return 1 / 0

    monkeypatch.setattr(engines, "run_engine", broken)
    case = str(case_file(tmp_path))
    assert edem(["run", case, "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    print(err)
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"unexpected ZeroDivisionError while running tiny ({case}) in edem at test_manifest.py:" in err
    assert "--debug prints the traceback" in err
    assert edem(["run", case, "--out", str(tmp_path / "o"), "--debug"]) == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "1 / 0" in err
    assert not (tmp_path / "o").exists()


def test_a_temporary_folder_carries_edem_s_marker(tmp_path):
    with safety.temporary("edem-yade-", tmp_path) as folder:
        marker = json.loads((folder / TEMP_MARKER).read_text())
        print(folder.name, marker)
        assert folder.name == f"edem-yade-{os.getpid()}-{marker['id']}" and len(marker["id"]) == 16
        assert marker["folder"] == str(folder) and marker["pid"] == os.getpid()
    assert not folder.exists()


MANGLED = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.text(max_size=20),
                    st.lists(st.text(max_size=12), max_size=3),
                    st.dictionaries(st.text(max_size=12), st.text(max_size=8), max_size=2))
USER_ENTRY = st.fixed_dictionaries({"size": st.one_of(st.just(len(b"my thesis\n")), st.integers(0, 99)),
                                    "sha256": st.one_of(st.text("0123456789abcdef", min_size=64, max_size=64),
                                                        st.text(max_size=8))})


@st.composite
def forgeries(draw):
    """A run output's real manifest with a user's file ``thesis.tex`` (and a folder ``data/``) added beside
    it, then mutated: fields deleted, retyped or replaced; the user's file and folder listed with a made-up
    size and hash; the format, kind, folder and id changed; or the manifest made a link or a folder."""
    edits = draw(st.lists(st.one_of(
        st.tuples(st.just("delete"), st.sampled_from(["format", "kind", "folder", "id", "files", "dirs",
                                                      "written_by", "repository_folder"])),
        st.tuples(st.just("set"), st.sampled_from(["format", "kind", "folder", "id", "files", "dirs",
                                                   "written_by", "preserved", "repository_folder"]), MANGLED),
        st.tuples(st.just("list user file"), USER_ENTRY),
        st.tuples(st.just("list user folder"), st.none()),
        st.tuples(st.just("format 1"), st.none()),
        st.tuples(st.just("patterns"), st.sampled_from([["*"], ["**"], ["*.tex", "data/*"], ["thesis.tex"]])),
    ), min_size=1, max_size=4))
    return edits, draw(st.sampled_from(["file", "file", "file", "link", "folder"]))


@settings(max_examples=80, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(forgery=forgeries())
def test_no_forged_manifest_lets_a_user_file_be_replaced(forgery, tmp_path_factory):
    """Whatever the mutation, a folder holding a file edem did not write is refused, for every kind, and the
    check leaves the folder as it was."""
    edits, form = forgery
    base = tmp_path_factory.mktemp("forged")
    out = base / "out"
    out.mkdir()
    (out / "summary.json").write_text("{}\n")
    staged_here(out)
    assert safety.verdict(out, "run") == (None, True)   # edem's own folder may be replaced, until:
    (out / "thesis.tex").write_text("my thesis\n")
    (out / "data").mkdir()
    manifest = json.loads((out / MARKER).read_text())
    for edit in edits:
        if edit[0] == "delete":
            manifest.pop(edit[1], None)
        elif edit[0] == "set":
            manifest[edit[1]] = edit[2]
        elif edit[0] == "list user file" and isinstance(manifest.get("files"), dict):
            manifest["files"]["thesis.tex"] = edit[1]
        elif edit[0] == "list user folder" and isinstance(manifest.get("dirs"), list):
            manifest["dirs"].append("data")
        elif edit[0] == "format 1":
            manifest["format"] = 1
        elif edit[0] == "patterns":
            manifest["files"] = edit[1]
    (out / MARKER).unlink()
    if form == "file":
        (out / MARKER).write_text(json.dumps(manifest))
    elif form == "link":
        (base / "elsewhere.json").write_text(json.dumps(manifest))
        (out / MARKER).symlink_to(base / "elsewhere.json")
    else:
        (out / MARKER).mkdir()
    before = tree(out)
    for kind in ("run", "validate", "bench"):
        reason, _ = safety.verdict(out, kind)
        assert reason is not None, (edits, form, kind)
        with pytest.raises(safety.EdemError, match="^--out: "):
            check_out(out, kind)
    assert tree(out) == before
    shutil.rmtree(base)


def staged_here(out):
    """Give ``out`` (holding edem's files) the manifest edem writes for it."""
    ident = "f" * safety.ID_HEX
    safety.write_marker(out, "run", target=out, ident=ident)
