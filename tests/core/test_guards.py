"""Wrong results and silent hangs, one test each: the default dt with a strong dashpot, its
caps, the accuracy note, the run-time checks, the run budget, the progress line and the recorder."""

import math
import time

import numpy as np
import pytest

from edem import _guards as guards
from edem._compiled import run_compiled
from edem._errors import SimulationBlowUp
from edem._output import TrajectoryRecorder
from edem._readable import run_readable
from edem._restitution import clipped_restitution, damping_ratio
from edem._timestep import (
    accuracy_limit,
    contact_time,
    default_dt,
    stability_limit,
    verlet_restitution,
    worst_damping_ratio,
)
from edem.cli import main
from tests.core.test_case_errors import GOOD


def _circle(**kw):
    from tests.conftest import one_body_case

    return one_body_case(**{"shape": "circle", "a": 0.01, "kt_ratio": 1e-6, **kw})


@pytest.mark.parametrize("e", [1e-3, 1e-4, 1e-8])
def test_default_dt_below_the_stability_limit_for_tiny_restitution(e):
    """T_c/50 crosses the limit 2(√(1+16ζ²) − 4ζ)/ω ≈ 1/(4ζω) at ζ ≈ 4; T_c/(50·max(1, 2ζ)) stays at
    π/25 ≈ 13 % of it whatever e."""
    case = _circle(restitution=e)
    ratio = default_dt(case) / stability_limit(case)
    print(f"e = {e:g}: zeta = {worst_damping_ratio(case):.4g}, default dt / limit = {ratio:.4f}, "
          f"T_c/50 / limit = {contact_time(case) / 50 / stability_limit(case):.3f}")
    assert ratio < 0.13


def test_near_plastic_drop_lands_once():
    """e = 1e-3 at the default dt: one impact, the body rests on the floor (it bounced 4 times)."""
    result = run_compiled(_circle(restitution=1e-3, duration=0.15))
    final = result.final[0]
    print(f"{len(result.impacts)} impacts, final y = {final['y']:.6f} m, vy = {final['vy']:.3g} m/s")
    assert len(result.impacts) == 1
    assert abs(final["vy"]) < 1e-3 and abs(final["y"] - 0.01) < 1e-4


def test_tiny_restitution_has_a_damping_ratio():
    """e = 1e-300 raised ZeroDivisionError (cancellation in the overdamped roots); ζ ≈ 1/(2√e) now."""
    for e in (1e-10, 1e-100, 1e-300, 5e-324):
        zeta = damping_ratio(e)
        print(f"e = {e:g}: zeta = {zeta:.6g}, 1/(2 sqrt e) = {0.5 / math.sqrt(e):.6g}, "
              f"e(zeta) = {clipped_restitution(zeta):.6g}")
        assert clipped_restitution(zeta) == pytest.approx(e, rel=1e-9)


def test_tiny_restitution_is_refused_by_the_budget(tmp_path, capsys):
    path = tmp_path / "case.toml"
    path.write_text(GOOD.replace("restitution = 0.8", "restitution = 1e-300").replace("dt = 1.0e-6\n", ""))
    status = main(["run", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    print(status, err)
    assert status == 2 and "contact.restitution" in err and "budget" in err


def test_default_dt_capped_by_duration_and_sampling():
    """a = 1 000 000 m: T_c/50 ≈ 625 s for a 0.3 s case; now duration/1000, or the output interval."""
    huge = _circle(a=1e6, duration=0.3, height=1.0)
    print(f"T_c/50 = {contact_time(huge) / 50:.4g} s, default dt = {default_dt(huge):.4g} s")
    assert default_dt(huge) == pytest.approx(0.3 / 1000)
    from dataclasses import replace

    sampled = replace(huge, output_interval=1e-5)
    assert default_dt(sampled) == pytest.approx(1e-5)


def test_accuracy_limit_and_expected_error():
    """The first-impact restitution of a gravity-free circle at dt against the 1-DOF prediction, which
    bounds it over the contact's phase in the step: at T_c/50, T_c/10 (the accuracy limit: a few per cent),
    T_c/5 and just below the stability limit (T_c/2.11 for e = 0.8, T_c/3.85 for e = 0.5)."""
    rows = []
    for e, steps in ((0.8, 50), (0.8, 10), (0.8, 5), (0.8, 2.2), (0.5, 50), (0.5, 10), (0.5, 5), (0.5, 4)):
        probe = _circle(restitution=e, gravity=(0.0, 0.0), velocity=(0.0, -1.0), height=0.001, duration=0.01)
        dt = contact_time(probe) / steps
        case = _circle(restitution=e, gravity=(0.0, 0.0), velocity=(0.0, -1.0), height=0.001, duration=0.01,
                       dt=dt)
        impact = run_compiled(case).impacts[0]
        got = -impact["post"]["vy"] / impact["pre"]["vy"]
        bound = guards.expected_error(case, dt)
        rows.append((e, steps, got / e - 1.0, bound))
        print(f"e = {e}, dt = T_c/{steps}: measured {got:.5f} ({got / e - 1:+.2%}), "
              f"predicted up to {bound:.2%}")
    assert all(abs(err) <= bound + 1e-3 for _, _, err, bound in rows)
    assert rows[1][3] < 0.05 and rows[5][3] < 0.05  # at the accuracy limit
    assert rows[3][3] > 0.4 and rows[7][3] > 0.4  # near the stability limit: 40 % and more


def test_verlet_restitution_converges_to_the_target():
    zeta = damping_ratio(0.5)
    values = [verlet_restitution(zeta, math.pi / n) for n in (10, 100, 1000)]
    print("e at T_c/10, /100, /1000:", values)
    assert abs(values[2] - 0.5) < abs(values[1] - 0.5) < abs(values[0] - 0.5) and abs(values[2] - 0.5) < 1e-3


def test_dt_above_accuracy_limit_gives_a_note(tmp_path, capsys):
    path = tmp_path / "case.toml"
    case_dt = GOOD.replace("dt = 1.0e-6", "dt = 1.0e-4")
    path.write_text(case_dt)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    print(err)
    assert "edem: note: dt = 0.0001 s is above the accuracy limit" in err and "off 0.8" in err


def test_no_note_at_the_default_dt(tmp_path, capsys):
    path = tmp_path / "case.toml"
    path.write_text(GOOD.replace("dt = 1.0e-6\n", ""))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    assert "note" not in capsys.readouterr().err


@pytest.mark.parametrize("runner", [run_readable, run_compiled], ids=["readable", "compiled"])
def test_tunnelling_speed_stops_the_run(runner):
    """1e5 m/s into a floor tunnelled 26 m and left at 83 km/s with exit 0."""
    with pytest.raises(SimulationBlowUp, match="per step") as exc:
        runner(_circle(velocity=(0.0, -1e5)))
    print(exc.value)


@pytest.mark.parametrize("runner", [run_readable, run_compiled], ids=["readable", "compiled"])
def test_infinite_energy_stops_the_run(runner):
    """v = 1e200 made the energy infinite and switched the growth check off."""
    with pytest.raises(SimulationBlowUp) as exc:
        runner(_circle(velocity=(0.0, -1e200)))
    print(exc.value)


@pytest.mark.parametrize("runner", [run_readable, run_compiled], ids=["readable", "compiled"])
def test_deep_overlap_stops_the_run(runner):
    """A contact far too soft for its load sinks a circle through the floor; stopped at 1/4 of its size."""
    with pytest.raises(SimulationBlowUp, match="overlaps a wall") as exc:
        runner(_circle(stiffness=1.0, duration=0.3))
    print(exc.value)


def test_overflowing_energy_stops_the_run():
    """A state whose energy is not finite is stopped, not compared as inf − inf (which is never > 0)."""
    from edem._state import State

    case = _circle()
    state = State.from_case(case)
    watch = guards.Watch(case, state, 1e-6, 10)
    with pytest.raises(SimulationBlowUp, match="overflows") as exc:
        watch.begin(state, math.inf, math.inf, case)
    print(exc.value)
    watch.begin(state, 1.0, 1.0, case)
    none = np.zeros(0, dtype=int)
    with pytest.raises(SimulationBlowUp, match="energy is inf") as exc:
        watch.check(state, 0.1, math.inf, none, none, np.zeros(0), 1)
    print(exc.value)


@pytest.mark.parametrize(
    "edit,field",
    [
        (("stiffness = 1.0e7", "stiffness = 1.0e30"), "contact.stiffness"),
        (("density = 2650.0", "density = 1.0e-30"), "bodies[0].density"),
        (("a = 0.01\n", "a = 1.0e-12\n"), "bodies[0].a"),
        (("duration = 0.001", "duration = 1.0e9"), "duration"),
        (("dt = 1.0e-6", "dt = 1.0e-30"), "dt"),
    ],
)
def test_budget_refuses_with_the_cause(edit, field, tmp_path, capsys):
    text = GOOD.replace(*edit)
    if field != "dt":
        text = text.replace("dt = 1.0e-6\n", "")
    if field == "bodies[0].a":
        text = text.replace("position = [0.0, 0.05]", "position = [0.0, 1.0e-11]")
    path = tmp_path / "case.toml"
    path.write_text(text)
    start = time.perf_counter()
    status = main(["run", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    print(f"{status} in {time.perf_counter() - start:.2f} s: {err.strip()}")
    assert status == 2 and f": {field}: the run would take" in err and "budget 1e+10" in err
    assert not (tmp_path / "out").exists()


def test_budget_option_and_variable(tmp_path, capsys, monkeypatch):
    path = tmp_path / "case.toml"
    path.write_text(GOOD)  # 1000 steps of one body, each step 1 + 11 (the core's fixed cost) body-steps
    assert main(["run", str(path), "--out", str(tmp_path / "a"), "--max-body-steps", "11999"]) == 2
    print(capsys.readouterr().err)
    monkeypatch.setenv("EDEM_MAX_BODY_STEPS", "11999")
    assert main(["run", str(path), "--out", str(tmp_path / "b")]) == 2
    assert main(["run", str(path), "--out", str(tmp_path / "c"), "--max-body-steps", "12001"]) == 0
    monkeypatch.setenv("EDEM_MAX_BODY_STEPS", "lots")
    assert main(["run", str(path), "--out", str(tmp_path / "d")]) == 2
    assert "EDEM_MAX_BODY_STEPS must be a positive number" in capsys.readouterr().err


def test_progress_line(monkeypatch, capsys):
    monkeypatch.setattr(guards.Progress, "first", 0.0)
    monkeypatch.setattr(guards.Progress, "every", 0.0)
    for runner in (run_readable, run_compiled):
        runner(_circle(duration=0.01))
        err = capsys.readouterr().err
        print(err.splitlines()[-1])
        assert "steps/s" in err and "body-steps/s" in err and "ETA" in err and "of 0.01 s" in err


def test_output_interval_below_dt(tmp_path, capsys):
    """output_interval = 1e-12 s at dt = 1e-6 s cost 1.7 s per step; now one sample per step and a note."""
    path = tmp_path / "case.toml"
    path.write_text(GOOD.replace("dt = 1.0e-6", "dt = 1.0e-6\noutput_interval = 1.0e-12"))
    start = time.perf_counter()
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    print(f"{time.perf_counter() - start:.2f} s: {err.strip()}")
    assert "output_interval = 1e-12 s is below dt" in err
    rows = np.loadtxt(tmp_path / "out" / "trajectory.csv", delimiter=",", skiprows=1)
    assert len(rows) == 1001


def test_recorder_next_sample_is_arithmetic():
    recorder = TrajectoryRecorder(1, 1e-12)
    recorder.record(0.5, np.zeros((1, 6)))
    print(f"next sample after t = 0.5 s: {recorder.next_t!r}")
    assert 0.5 < recorder.next_t <= 0.5 + 2e-12
    steady = TrajectoryRecorder(1, 0.1)
    times = [k * 0.01 for k in range(101)]
    sampled = [t for t in times if steady.due(t) and steady.record(t, np.zeros((1, 6))) is None]
    print("sampled:", [round(t, 3) for t in sampled])
    assert [round(t, 3) for t in sampled] == [round(0.1 * k, 3) for k in range(11)]


def test_accuracy_limit_is_tc_over_10_for_ordinary_e():
    case = _circle(restitution=0.8)
    assert accuracy_limit(case) == pytest.approx(contact_time(case) / 10)
