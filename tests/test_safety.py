"""Nothing edem did not write is deleted or replaced, --out is checked before any run, a case name cannot
lead the output elsewhere, bad paths and engine specs are messages with exit status 2, and stale temporary
folders of dead runs are removed on the next start (issue 9, items 1, 5 and 6; the manifest's rules of issue
19 in tests/test_manifest.py)."""

import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from edem import engines, safety
from edem.cli import main as edem
from edem.errors import EdemError
from edem.safety import MARKER, check_out, run_child
from edem_validation import report

from .conftest import ROOT
from .test_case_errors import GOOD

CASE = GOOD.replace('name = "good"', 'name = "{name}"')
"""A one-circle case (tests/test_case_errors.py), its name to fill in."""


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
    (out / "notes.txt").unlink()
    with pytest.raises(EdemError, match="holds the output of edem run, not of edem validate"):
        check_out(out, "validate", preserved=report.PRESERVED)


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


def legacy_report(folder):
    """A report as an edem without manifests wrote it (the files ``edem validate`` writes)."""
    (folder / "plots").mkdir(parents=True)
    (folder / "bench").mkdir()
    for name in ("index.md", "index.html", "results.csv", "claims.csv", "convergence.csv", "plots/a.png",
                 "bench/bench.json"):
        (folder / name).write_text(name)


VALIDATE = ["validate", "--cases", "collide_headon", "--engines", "edem,analytic", "--workers", "1"]
"""A validate of one case, a few seconds."""


def test_validate_refuses_a_report_folder_with_a_foreign_file(tmp_path, capsys, monkeypatch):
    import edem_validation.command

    def no_jobs(*args, **kwargs):
        raise AssertionError("jobs started before --out was checked")

    monkeypatch.setattr(edem_validation.command, "run_jobs", no_jobs)
    rep = tmp_path / "rep"
    legacy_report(rep)
    (rep / "thesis.tex").write_text("mine")
    before = tree(rep)
    argv = ["validate", "--cases", "collide_headon", "--engines", "edem", "--workers", "1", "--out", str(rep)]
    assert edem(argv) == 2
    assert f"--out: {rep} has no edem manifest ({MARKER}); it holds bench/" in capsys.readouterr().err
    assert tree(rep) == before
    assert edem(["bench", "--sizes", "200", "--out", str(rep)]) == 2   # edem bench checks it too
    assert f"--out: {rep} has no edem manifest" in capsys.readouterr().err
    assert tree(rep) == before


def test_the_committed_report_may_be_replaced():
    """The README's main command replaces reports/ in a fresh clone: its manifest lists every file as it is
    committed, and was written for reports/ of this repository (the clone's path is another)."""
    check_out(ROOT / "reports", "validate", preserved=report.PRESERVED)


def test_validate_replaces_its_report_and_carries_the_bench_over(tmp_path, capsys):
    rep = tmp_path / "rep"
    assert edem([*VALIDATE, "--out", str(rep)]) == 0
    assert edem(["bench", "--sizes", "300", "--steps", "20", "--scenes", "pour", "--engines", "edem-circle",
                 "--threads", "1", "--out", str(rep / "bench")]) == 0
    bench = tree(rep / "bench")
    assert edem([*VALIDATE, "--out", str(rep)]) == 0
    manifest = json.loads((rep / MARKER).read_text())
    print(capsys.readouterr().out, manifest)
    assert manifest["kind"] == "validate" and "index.md" in manifest["files"]
    assert manifest["preserved"] == ["bench"] and not any(f.startswith("bench/") for f in manifest["files"])
    assert tree(rep / "bench") == bench   # carried over as it was
    check_out(rep / "bench", "bench")   # and still the bench's own output


@pytest.mark.parametrize("spec", ["pymunk:²", "pymunk:0", "pymunk:1", ":-1", ":abc", "pymunk:-3",
                                  "yade-clump:1", "yade-clump:2", "edem:4", "nope"])
def test_bad_engine_spec_names_the_option(spec, tmp_path, capsys):
    assert edem(["run", str(case_file(tmp_path)), "--engine", spec, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    print(err)
    assert err.startswith("edem: error: --engine: ") and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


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
from edem import safety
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


RELAYED = "import sys, time\nfor k in range(3):\n    print(f'tick {k}', file=sys.stderr, flush=True)\n" \
    "    time.sleep(0.2)\nprint('other', file=sys.stderr)\nprint('out')\n"


def test_a_child_s_stderr_is_relayed_line_by_line_as_it_comes():
    """``run_child(on_stderr_line=...)``: each stderr line reaches the callback when the child writes it (not
    at its end), the lines it takes are left out of the result, the rest and stdout kept."""
    seen = []

    def on_line(line):
        seen.append((line, time.monotonic()))
        return line.startswith("tick")

    start = time.monotonic()
    proc = run_child([sys.executable, "-c", RELAYED], 30, on_stderr_line=on_line)
    end = time.monotonic()
    print(f"lines {[(line, round(t - start, 2)) for line, t in seen]}, done at {end - start:.2f} s")
    assert [line for line, _ in seen] == ["tick 0", "tick 1", "tick 2", "other"]
    assert seen[0][1] < end - 0.3   # the first tick came 0.6 s before the end, not with it
    assert proc.returncode == 0 and proc.stderr == "other\n" and proc.stdout == "out\n"


def test_a_silent_child_past_its_timeout_is_killed():
    """A relayed child that writes nothing and runs past its timeout: TimeoutExpired after the timeout, the
    child killed (no silent hang waiting for a line that never comes)."""
    start = time.monotonic()
    with pytest.raises(subprocess.TimeoutExpired):
        run_child([sys.executable, "-c", "import time; time.sleep(60)"], 1.0,
                  on_stderr_line=lambda line: True)
    seconds = time.monotonic() - start
    print(f"TimeoutExpired after {seconds:.2f} s")
    assert 1.0 <= seconds < 5.0
