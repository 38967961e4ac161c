"""Nothing edem did not write is deleted or replaced by `edem run`, --out is checked before any run, a case
name cannot lead the output elsewhere, bad case paths are messages with exit status 2, and stale temporary
folders of dead runs are removed on the next start (the manifest's rules: tests/core/test_manifest.py;
`edem validate`'s and `edem bench`'s folders: tests/harness/test_safety.py)."""

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from edem import _engines as engines
from edem import _safety as safety
from edem._errors import EdemError
from edem._safety import MARKER, check_out
from edem.cli import main as edem
from tests.core.test_case_errors import GOOD

CASE = GOOD.replace('name = "good"', 'name = "{name}"')
"""A one-circle case (tests/core/test_case_errors.py), its name to fill in."""


def case_file(folder, name="tiny"):
    path = folder / f"{name.strip('/.') or 'case'}.toml".replace("/", "_")
    path.write_text(CASE.format(name=name))
    return path


def tree(folder):
    """Every file below ``folder`` with its bytes."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def user_folder(path):
    (path / "data").mkdir(parents=True)
    (path / "thesis.tex").write_text("\\chapter{Years of work}\n")
    (path / "data" / "run1.csv").write_text("1,2,3\n")
    return tree(path)


def no_simulation(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a run started before --out was checked")

    monkeypatch.setattr(engines, "run_engine", refuse)


def test_run_refuses_a_folder_edem_did_not_write(tmp_path, capsys, monkeypatch):
    out = tmp_path / "mine"
    before = user_folder(out)
    no_simulation(monkeypatch)
    assert edem(["run", str(case_file(tmp_path)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    print(err)
    assert f"--out: {out} has no edem manifest ({MARKER}); it holds data/, which edem did not write" in err
    assert "--force" in err
    assert tree(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "tiny.toml"]   # no temporary folder


def test_force_moves_the_folder_aside_and_never_deletes(tmp_path, capsys):
    out = tmp_path / "mine"
    before = user_folder(out)
    assert edem(["run", str(case_file(tmp_path)), "--out", str(out), "--force"]) == 0
    err = capsys.readouterr().err
    print(err)
    moved = [p for p in tmp_path.iterdir() if p.name.startswith("mine.edem-moved-")]
    assert len(moved) == 1 and tree(moved[0]) == before
    assert f"moved it aside to {moved[0]}" in err
    manifest = json.loads((out / MARKER).read_text())
    assert manifest["kind"] == "run" and manifest["case"] == "tiny" and manifest["engine"] == "edem"
    assert sorted(manifest["files"]) == ["energy.csv", "summary.json", "trajectory.csv"]
    assert manifest["folder"] == str(out) and manifest["format"] == 2


def test_own_and_empty_run_outputs_are_replaced_and_unmarked_ones_refused(tmp_path, capsys):
    case = str(case_file(tmp_path))
    (tmp_path / "empty").mkdir()
    assert edem(["run", case, "--out", str(tmp_path / "empty")]) == 0
    assert edem(["run", case, "--out", str(tmp_path / "empty")]) == 0   # its own output, marked
    legacy = tmp_path / "legacy"   # an edem run output from before the manifest: nothing says edem wrote it
    shutil.copytree(tmp_path / "empty", legacy)
    (legacy / MARKER).unlink()
    before = tree(legacy)
    capsys.readouterr()
    assert edem(["run", case, "--out", str(legacy)]) == 2
    print(capsys.readouterr().err)
    assert tree(legacy) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "legacy", "tiny.toml"]


def test_a_file_added_to_an_output_folder_is_kept(tmp_path):
    out = tmp_path / "out"
    assert edem(["run", str(case_file(tmp_path)), "--out", str(out)]) == 0
    check_out(out, "run")
    (out / "notes.txt").write_text("mine")
    with pytest.raises(EdemError, match="holds notes.txt, which edem did not write"):
        check_out(out, "run")


@pytest.mark.parametrize("name", ["../../escape", "/abs/folder", "..", "two words", "a/b"])
def test_case_name_cannot_lead_the_output_out_of_its_root(name, tmp_path, capsys, monkeypatch):
    work = tmp_path / "deep" / "work"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    path = case_file(tmp_path, name)
    no_simulation(monkeypatch)
    assert edem(["run", str(path)]) == 2
    err = capsys.readouterr().err
    print(err)
    assert f"{path}: name: {name!r} cannot name the output folder" in err
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*")) == \
        sorted(["deep", "deep/work", path.name])


def test_out_that_is_a_file_or_below_a_file_is_refused_before_the_run(tmp_path, capsys, monkeypatch):
    no_simulation(monkeypatch)
    afile = tmp_path / "results.txt"
    afile.write_text("mine")
    case = str(case_file(tmp_path))
    assert edem(["run", case, "--out", str(afile)]) == 2
    assert f"--out: {afile} is a file, not a folder" in capsys.readouterr().err
    assert edem(["run", case, "--out", str(afile / "sub" / "out")]) == 2
    assert f"--out: {afile / 'sub' / 'out'}: {afile} is a file, not a folder" in capsys.readouterr().err
    link = tmp_path / "link"
    link.symlink_to(tmp_path)
    assert edem(["run", case, "--out", str(link)]) == 2
    assert f"--out: {link} is a symbolic link" in capsys.readouterr().err
    assert afile.read_text() == "mine" and link.is_symlink()
    monkeypatch.chdir(tmp_path)
    for here in (".", "..", "/", "sub/.."):
        assert edem(["run", case, "--out", here, "--force"]) == 2, here
        assert f"--out: {here} is the working folder, one above it or the root" in capsys.readouterr().err


def test_bad_case_paths_are_named(tmp_path, capsys):
    (tmp_path / "loop1").symlink_to(tmp_path / "loop2")
    (tmp_path / "loop2").symlink_to(tmp_path / "loop1")
    latin1 = tmp_path / "latin1.toml"
    latin1.write_bytes(CASE.format(name="café").encode("latin-1"))
    cases = {"": "'': file: empty path", str(tmp_path): f"{tmp_path}: file: is a folder",
             str(tmp_path / "loop1"): f"{tmp_path / 'loop1'}: file: cannot be read: Too many levels",
             str(tmp_path / "none.toml"): f"{tmp_path / 'none.toml'}: file: not found",
             str(latin1): f"{latin1}: file: not UTF-8 text"}
    for path, words in cases.items():
        assert edem(["run", path, "--out", str(tmp_path / "o")]) == 2, path
        err = capsys.readouterr().err
        print(err)
        assert words in err and err.count("\n") == 1


DIES = """
import sys
from pathlib import Path
from edem import _engines as engines
from edem import _safety as safety
for parent, prefix in zip(sys.argv[1::2], sys.argv[2::2]):
    folder = safety.make_temporary(parent, prefix)
    (folder / "case.json").write_text("{}")
    print(folder.name)
"""
"""A process that makes temporary folders as edem does and dies without removing them (as after SIGKILL)."""


def dead_folders(*where):
    """The temporary folders (parent, prefix) of a process that made them and died, as Paths."""
    names = subprocess.run([sys.executable, "-c", DIES, *map(str, where)], capture_output=True, text=True,
                           check=True).stdout.split()
    return [Path(parent) / name for parent, name in zip(where[::2], names, strict=True)]


def test_the_next_start_removes_stale_temporary_folders_of_dead_runs(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    tmp = str(tmp_path / "tmp")
    stale = dead_folders(tmp, "edem-yade-", tmp, "edem-bench-", tmp_path, ".out.tmp-", tmp_path, ".out.old-")
    alive = [safety.make_temporary(tmp, "edem-yade-"), safety.make_temporary(tmp_path, ".out.tmp-")]
    for folder in alive:
        (folder / "case.json").write_text("{}")
    assert edem(["run", str(case_file(tmp_path)), "--out", str(tmp_path / "out")]) == 0
    print("left:", sorted(p.name for p in tmp_path.rglob("*")))
    assert [p for p in stale if p.exists()] == []
    assert [p for p in alive if not (p / "case.json").exists()] == []
