"""Engines and commands come in through entry points, so that another package's engine runs in `edem run`
and `edem validate` without an edit to this repository (the core's layering: tests/core/test_layers.py)."""

import csv
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from edem import engine_names, load_engine, parse_engine
from edem._errors import EdemError
from edem.cli import parser
from tests.conftest import ROOT

EDEM = str(Path(sys.executable).with_name("edem"))
CASE = ROOT / "validation" / "cases" / "drop_ar20_mu00.toml"

EXAMPLE = '''
"""A third party's engine: free flight under gravity, contacts ignored (in closed form)."""

import numpy as np

from edem import Engine, RunResult, TrajectoryRecorder, final_states


def run(case):
    state0 = np.array([[*b.position, b.angle, *b.velocity, b.spin] for b in case.bodies], dtype=float)
    g = np.array([*case.gravity, 0.0])

    def at(t):
        state = state0.copy()
        state[:, :3] += state0[:, 3:] * t + 0.5 * g * t * t
        state[:, 3:] += g * t
        return state

    recorder = TrajectoryRecorder(len(case.bodies), case.sample_interval)
    for t in np.arange(0.0, case.duration, case.sample_interval):
        recorder.record(float(t), at(t))
    final = at(case.duration)
    return RunResult(case=case.name, engine="example", engine_version="0.1", dt=0.0, steps=0,
                     wall_time_s=0.0, trajectory=recorder.finish(case.duration, final), impacts=[],
                     final=final_states(final))


ENGINE = Engine(run, steps=False)
'''
ENTRY_POINTS = """
[edem.engines]
example = edem_example:ENGINE
broken = edem_example_missing:ENGINE

[edem.commands]
oops = edem_example:no_such_command
"""


def install_example(site: Path) -> dict:
    """Install the example engine as pip does (its module and its dist-info with the entry points) into
    ``site``; the environment of a subprocess that sees it."""
    site.mkdir()
    (site / "edem_example.py").write_text(EXAMPLE)
    info = site / "edem_example-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: edem-example\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(textwrap.dedent(ENTRY_POINTS))
    return os.environ | {"PYTHONPATH": str(site)}


def edem(*argv, env, cwd):
    proc = subprocess.run([EDEM, *map(str, argv)], capture_output=True, text=True, env=env, cwd=cwd,
                          timeout=600)
    print(proc.stdout, proc.stderr)
    return proc


@pytest.mark.slow
def test_a_third_party_engine_runs_in_edem_run_and_edem_validate(tmp_path):
    env = install_example(tmp_path / "site")
    proc = edem("run", CASE, "--engine", "example", "--out", tmp_path / "run", env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert ("edem: warning: command 'oops' (entry point edem_example:no_such_command of edem-example)"
            in proc.stderr)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["engine"] == "example" and summary["impacts"] == []

    proc = edem("run", CASE, "--engine", "nope", env=env, cwd=tmp_path)
    registered = "analytic, broken, edem, edem-readable, example, pymunk,"
    assert proc.returncode == 2 and f"unknown engine 'nope' (registered: {registered}" in proc.stderr
    proc = edem("run", CASE, "--engine", "broken", env=env, cwd=tmp_path)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert ("engine 'broken' does not load (entry point broken = edem_example_missing:ENGINE of edem-example "
            "0.1): ModuleNotFoundError") in proc.stderr

    rep = tmp_path / "rep"
    proc = edem("validate", "--cases", "drop_ar20_mu00", "--engines", "analytic,example", "--workers", "1",
                "--out", rep, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    with open(rep / "results.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["engine"] == "example"]
    assert rows and {r["status"] for r in rows} == {"info"}
    assert all(r["message"] == "not checked: another package's engine, not in tolerances.toml" for r in rows)
    shown = {r["metric"]: (r["value"], r["reference"]) for r in rows}
    assert shown["impact1_vy"][1] and shown["rest_y"][0]  # the reference shown, and what the engine gave


def test_validate_without_the_validation_extra_names_it(tmp_path):
    code = ("import sys; sys.modules['tqdm'] = None; from edem.cli import main; "
            f"sys.exit(main(['validate', '--out', {str(tmp_path / 'rep')!r}]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    print(proc.stderr)
    assert proc.returncode == 1
    assert ("edem validate needs the validation extra (tqdm not installed): pip install 'edem[validation]'"
            in proc.stderr)
    assert not (tmp_path / "rep").exists()


def test_the_command_and_the_engines_this_project_registers():
    commands = parser()._subparsers._group_actions[0].choices
    assert {"run", "validate", "bench"} <= set(commands)
    assert {"edem", "edem-readable", "pymunk", "yade-circle", "yade-clump", "yade-levelset",
            "analytic"} <= set(engine_names())
    assert parse_engine("pymunk") == ("pymunk", 64) and parse_engine("yade-clump") == ("yade-clump", 9)
    assert load_engine("pymunk").ellipse_elements and not load_engine("analytic").steps
    with pytest.raises(EdemError, match="at least 4 \\(yade-levelset: below 4 grid steps"):
        parse_engine("yade-levelset:3")
