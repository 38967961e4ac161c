"""`edem run` from the shell, in every engine: the installed command, its files and its summary (the
command's own options: tests/core/test_command.py)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT

EDEM = str(Path(sys.executable).with_name("edem"))
CASE = ROOT / "validation" / "cases" / "collide_headon.toml"


@pytest.mark.parametrize(
    "engine", ["edem", "edem-readable", "analytic", "pymunk:32", "yade-circle", "yade-clump:5"]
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
