"""`edem run` from the shell, in every engine: the installed command, its files and its summary."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import ROOT

EDEM = str(Path(sys.executable).with_name("edem"))
CASE = ROOT / "validation" / "cases" / "collide_headon.toml"


@pytest.mark.parametrize(
    "engine", ["edem", "edem-reference", "analytic", "pymunk:32", "yade-circle", "yade-clump:5"]
)
def test_edem_run_every_engine(engine, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run(
        [EDEM, "run", str(CASE), "--engine", engine, "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    print(proc.stdout, proc.stderr)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header == "t,body,x,y,angle,vx,vy,omega"
    assert summary["case"] == "collide_headon" and summary["engine"] == engine
    assert summary["engine_version"]
    assert {e["other"] for e in summary["impacts"]} == {"body:0", "body:1"}
    post = {e["body"]: e["post"] for e in summary["impacts"]}
    print(engine, post)
    assert post[0]["vx"] == pytest.approx(-0.8, abs=0.02) and post[1]["vx"] == pytest.approx(0.8, abs=0.02)
    assert [f["body"] for f in summary["final"]] == [0, 1]


def test_edem_run_default_out_folder(tmp_path):
    proc = subprocess.run([EDEM, "run", str(CASE)], capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "collide_headon" / "edem" / "summary.json").exists()
    assert (tmp_path / "out" / "collide_headon" / "edem" / "energy.csv").exists()


@pytest.mark.parametrize(("how", "value"), [("option", "0"), ("option", "two"), ("environment", "-1")])
def test_bad_thread_count_is_one_line_exit_2(how, value, tmp_path):
    """``--threads`` or ``EDEM_THREADS`` not a positive integer: exit 2, one line naming it, no output."""
    import os

    args = [EDEM, "run", str(CASE), "--out", str(tmp_path / "out")] + (["--threads", value] if how == "option"
                                                                       else [])
    env = dict(os.environ, EDEM_THREADS=value) if how == "environment" else None
    proc = subprocess.run(args, capture_output=True, text=True, timeout=600, env=env)
    print(proc.stderr)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert ("EDEM_THREADS" if how == "environment" else "--threads") in proc.stderr and value in proc.stderr
    assert not (tmp_path / "out").exists()
