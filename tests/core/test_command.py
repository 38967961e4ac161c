"""`edem run` from the shell: the installed command writes its output under out/ by default, and a bad
thread count is one line with exit status 2 (in every engine: tests/engines/test_cli.py)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT

EDEM = str(Path(sys.executable).with_name("edem"))
CASE = ROOT / "validation" / "cases" / "collide_headon.toml"


def test_edem_run_default_out_folder(tmp_path):
    proc = subprocess.run([EDEM, "run", str(CASE)], capture_output=True, text=True, cwd=tmp_path, timeout=600)
    print(proc.stderr)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "collide_headon" / "edem" / "summary.json").exists()
    assert (tmp_path / "out" / "collide_headon" / "edem" / "energy.csv").exists()


@pytest.mark.parametrize(("how", "value"), [("option", "0"), ("option", "two"), ("environment", "-1")])
def test_bad_thread_count_is_one_line_exit_2(how, value, tmp_path):
    """``--threads`` or ``EDEM_THREADS`` not a positive integer: exit 2, one line naming it, no output."""
    args = [EDEM, "run", str(CASE), "--out", str(tmp_path / "out")] + (["--threads", value] if how == "option"
                                                                       else [])
    env = dict(os.environ, EDEM_THREADS=value) if how == "environment" else None
    proc = subprocess.run(args, capture_output=True, text=True, timeout=600, env=env)
    print(proc.stderr)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert ("EDEM_THREADS" if how == "environment" else "--threads") in proc.stderr and value in proc.stderr
    assert not (tmp_path / "out").exists()
