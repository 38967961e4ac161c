"""The run-time guards in the adapters: the run budget counts pymunk's polygon vertices, the trajectory's
size is bounded in an engine without a time step, and pymunk prints the core's progress line (the core's own
guards: tests/core/test_guards.py)."""

import pytest

from edem import _guards as guards
from edem import load_engine, parse_engine
from edem._errors import CaseError, EdemError
from edem.cli import main
from tests.core.test_case_errors import GOOD
from tests.core.test_guards import _circle


def test_budget_counts_polygon_vertices():
    case = _circle()
    from tests.conftest import one_body_case

    ellipse = one_body_case(duration=0.12)
    with pytest.raises(CaseError, match="1060 per step") as exc:  # 1000 vertices, 60 for the step itself
        guards.preflight(ellipse, load_engine("pymunk"), 1000, limit=1e6)
    print(exc.value)
    assert "--engine: the run would take" in str(exc.value)
    guards.preflight(case, load_engine("pymunk"), 1000, limit=1e6)  # a circle is one body whatever N
    with pytest.raises(EdemError, match="exceeds the largest resolution, pymunk:1024"):
        parse_engine("pymunk:20000")


@pytest.mark.parametrize("engine", ["analytic", "edem"])
def test_trajectory_size_is_bounded_in_every_engine(engine, tmp_path, capsys):
    """output_interval = 1e-12 s over 0.3 s: the analytic engine (no dt to clamp to) tried to allocate
    1.2 TiB of sample times and crashed; a stepping engine at its own dt would be refused by the budget."""
    path = tmp_path / "case.toml"
    text = GOOD.replace("dt = 1.0e-6\n", "").replace("duration = 0.001", "duration = 0.3")
    path.write_text(text.replace("[contact]", "output_interval = 1.0e-12\n\n[contact]", 1))
    status = main(["run", str(path), "--engine", engine, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    print(status, err.strip())
    assert status == 2 and ": output_interval: the trajectory would hold 3e+11 rows" in err
    assert not (tmp_path / "out").exists()


def test_progress_line_in_pymunk(monkeypatch, capsys):
    """pymunk's own time loop prints the same progress line as the core's."""
    from edem_reference.pymunk_engine import run as run_pymunk

    monkeypatch.setattr(guards.Progress, "first", 0.0)
    monkeypatch.setattr(guards.Progress, "every", 0.0)
    run_pymunk(_circle(duration=0.002), 16)
    err = capsys.readouterr().err
    print(err.splitlines()[-1])
    assert "steps/s" in err and "ETA" in err and "of 0.002 s" in err
