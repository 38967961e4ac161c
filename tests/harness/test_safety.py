"""`edem validate`'s and `edem bench`'s output folders: a report folder with a file edem did not write is
refused, the committed report may be replaced and carries the bench over; bad engine specs are messages with
exit status 2; a child process's stderr is relayed as it comes, and a silent child is killed at its timeout
(`edem run`'s folders: tests/core/test_run_output.py; the manifest's rules: tests/core/test_manifest.py)."""

import json
import subprocess
import sys
import time

import pytest

from edem._errors import EdemError
from edem._safety import MARKER, check_out
from edem.cli import main as edem
from edem_reference.processes import run_child
from edem_validation import report
from tests.conftest import ROOT
from tests.core.test_manifest import HAND_WRITTEN, forge, refused
from tests.core.test_run_output import case_file, no_simulation, tree, user_folder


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


def test_a_run_output_is_not_a_report(tmp_path):
    out = tmp_path / "out"
    assert edem(["run", str(case_file(tmp_path)), "--out", str(out)]) == 0
    with pytest.raises(EdemError, match="holds the output of edem run, not of edem validate"):
        check_out(out, "validate", preserved=report.PRESERVED)



def test_the_committed_report_may_be_replaced():
    """The README's main command replaces reports/ in a fresh clone: its manifest lists every file as it is
    committed, and was written for reports/ of this repository (the clone's path is another)."""
    check_out(ROOT / "reports", "validate", preserved=report.PRESERVED)


@pytest.mark.slow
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


@pytest.mark.parametrize("manifest", HAND_WRITTEN)
def test_a_hand_written_manifest_is_no_licence_to_validate(manifest, tmp_path, capsys, monkeypatch):
    out = tmp_path / "mine"
    user_folder(out)
    manifest = json.loads(json.dumps(manifest).replace('"X"', json.dumps(str(out))))
    forge(out, manifest)
    no_simulation(monkeypatch)
    words = "changed since edem wrote it" if "format" in manifest else "manifest of an older edem"
    refused([*VALIDATE, "--out", str(out)], capsys, "holds the output of edem run" if "format" in manifest
            else words, out)
    forge(out, dict(manifest, kind="validate"))
    refused([*VALIDATE, "--out", str(out)], capsys, words, out)


def test_a_web_folder_is_not_a_report(tmp_path, capsys, monkeypatch):
    """The old rule matched 'plots/*.png' with fnmatch, whose '*' crosses '/': a user's web folder was taken
    for a report and deleted."""
    web = tmp_path / "web"
    (web / "plots" / "2023").mkdir(parents=True)
    for name in ("index.html", "plots/holiday.png", "plots/2023/trip.png", "index.md"):
        (web / name).write_text(name)
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "index.md").write_text("my notes")
    other = tmp_path / "other-tool"
    other.mkdir()
    for name in ("summary.json", "trajectory.csv"):
        (other / name).write_text("another tool's")
    import edem_validation.command

    monkeypatch.setattr(edem_validation.command, "run_jobs", lambda *a, **k: pytest.fail("jobs started"))
    no_simulation(monkeypatch)
    for folder in (web, notes):
        refused([*VALIDATE, "--out", str(folder)], capsys, "has no edem manifest", folder)
    refused(["run", str(case_file(tmp_path)), "--out", str(other)], capsys, "has no edem manifest", other)


@pytest.mark.slow
def test_a_file_added_to_a_report_stops_the_next_validate(tmp_path, capsys):
    rep = tmp_path / "rep"
    assert edem([*VALIDATE, "--out", str(rep)]) == 0
    plot = next((rep / "plots").iterdir())
    (rep / "plots" / "my_figure.png").write_bytes(b"mine")
    refused([*VALIDATE, "--out", str(rep)], capsys, "holds plots/my_figure.png, which edem did not", rep)
    (rep / "plots" / "my_figure.png").unlink()
    (rep / "plots" / "2023").mkdir()
    refused([*VALIDATE, "--out", str(rep)], capsys, "holds plots/2023/, which edem did not write", rep)
    (rep / "plots" / "2023").rmdir()
    plot.write_bytes(plot.read_bytes() + b" edited")
    refused([*VALIDATE, "--out", str(rep)], capsys, f"holds plots/{plot.name}, changed since edem wrote", rep)
    plot.unlink()   # a file of edem's removed: nothing of the user's is at stake
    assert edem([*VALIDATE, "--out", str(rep)]) == 0
