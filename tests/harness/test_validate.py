"""``edem validate`` end to end: the quick run for real, failures named on stderr, --tolerance-scale, missing,
refused and failing engines, the mass models' rows and sanity checks, every class of bad input, the atomic
report, and serial = parallel = Dask."""

import math
from dataclasses import replace
from pathlib import Path

import pytest

from edem._case import load_case
from edem._errors import EngineMissing, EngineRefusal, SimulationBlowUp
from edem.cli import main as edem
from edem_validation import derived, metrics, report
from edem_validation.checks import convergence, mass_models
from edem_validation.runner import Job, run_jobs

CASES = Path(__file__).resolve().parents[2] / "validation" / "cases"
SMALL = ["--cases", "collide_headon", "--engines", "edem,analytic", "--workers", "1"]
"""A run of a few seconds: the head-on collision in the core, against two-body impact theory."""


def validate(tmp_path, *argv, out="report"):
    return edem(["validate", "--out", str(tmp_path / out), *argv])


@pytest.mark.slow
def test_quick_run_end_to_end(tmp_path, capsys):
    """The CI subset, every engine for real (YADE and pymunk included): exit 0 and a complete report."""
    status = validate(tmp_path, "--quick", "--workers", "2")
    out, err = capsys.readouterr()
    print(out, err)
    assert status == 0, err
    folder = tmp_path / "report"
    for name in ("index.md", "index.html", "results.csv", "claims.csv", "convergence.csv"):
        assert (folder / name).stat().st_size > 0, name
    plots = sorted(p.name for p in (folder / "plots").glob("*.png"))
    assert "drop_ar20_mu00_trajectory.png" in plots and "convergence_pymunk-N.png" in plots
    assert "gas_ellipses_snapshot.png" in plots
    html = (folder / "index.html").read_text()
    assert "data:image/png;base64," in html and "src='plots/" not in html   # self-contained
    text = (folder / "index.md").read_text()
    for word in ("Commit ", "Chipmunk", "YADE", "N/m per m", "## Claims", "## Convergence"):
        assert word in text, word
    assert "missing" not in (folder / "results.csv").read_text().split("\n", 1)[1]


def test_wrong_core_value_fails_and_names_the_check(tmp_path, capsys, monkeypatch):
    """A core value 5% off (injected in-process: --workers 1 runs in this process) fails the run."""
    real = metrics.extract

    def wrong(case, result, groups, closed_form_only=False):
        values = real(case, result, groups, closed_form_only)
        if result.engine == "edem" and "body0_vx" in values:
            values["body0_vx"] *= 1.05
        return values

    monkeypatch.setattr(metrics, "extract", wrong)
    assert validate(tmp_path, *SMALL) == 1
    err = capsys.readouterr().err
    print(err)
    assert "FAIL collide_headon body0_vx [edem]: value -0.84" in err   # -0.8 × 1.05
    assert "reference -0.8 (analytic" in err and "tolerance rtol 0.002" in err
    assert "body1_vx" not in err


def test_mass_model_rows_in_the_report(tmp_path, capsys):
    """The 300-ellipse gas in the core: its metrics as rows, their checks passed, its plots."""
    assert validate(tmp_path, "--cases", "gas_ellipses", "--workers", "1") == 0
    print(capsys.readouterr().out)
    folder = tmp_path / "report"
    rows = [r for r in (folder / "results.csv").read_text().splitlines() if r.startswith("gas_ellipses,")]
    assert [r.split(",")[1] for r in rows] == ["linear momentum drift", "angular momentum drift",
                                               "mechanical energy lost"]
    assert all(",edem,," in r and ",pass," in r for r in rows)
    text = (folder / "index.md").read_text()
    assert "## Mass models" in text and "| angular momentum drift | 1 |" in text
    assert "<= 1e-12 of Σ m\\|v\\| × the extent | pass | no walls and no gravity" in text
    for name in ("gas_ellipses_snapshot.png", "gas_ellipses_energy.png"):
        assert (folder / "plots" / name).stat().st_size > 0, name


@pytest.mark.slow
def test_failed_sanity_check_fails_and_names_the_metric(tmp_path, capsys, monkeypatch):
    """A mass-model metric whose sanity check fails (injected in-process) fails the run, named on stderr (the
    core alone: the other engines' runs of 300 ellipses took minutes and are not what is checked here)."""
    real = mass_models.mass_model_metrics

    def failing(case, result):
        values = real(case, result)
        for m in values:
            if m["metric"] == "angular momentum drift":
                m["passed"] = False
        return values

    monkeypatch.setattr(mass_models, "mass_model_metrics", failing)
    assert validate(tmp_path, "--cases", "gas_ellipses", "--engines", "edem", "--workers", "1") == 1
    err = capsys.readouterr().err
    print(err)
    assert "FAIL gas_ellipses angular momentum drift [edem]: value " in err
    assert "sanity check <= 1e-12 of Σ m|v| × the extent: no walls and no gravity" in err
    assert "linear momentum drift" not in err


@pytest.mark.slow
def test_tolerance_scale_tightens_to_failure(tmp_path, capsys):
    assert validate(tmp_path, *SMALL) == 0
    assert validate(tmp_path, *SMALL, "--tolerance-scale", "1e-5") == 1   # the core is 2e-7 off there
    err = capsys.readouterr().err
    print(err)
    assert "FAIL collide_headon body0_vx [edem]" in err and "rtol 2e-08" in err


@pytest.mark.parametrize("argv, message", [
    (["--cases", "nothing*"], "--cases: 'nothing*' matches no validation case"),
    (["--quick", "--cases", "pour_*"], "--cases: 'pour_*' matches no validation case in the --quick subset"),
    (["--cases", "gas_*", "--engines", "pymunk"], "--cases: 'gas_*' matches only mass models"),
    (["--quick", "--cases", "launch_*"], "matches no validation case in the --quick subset"),
    (["--engines", "bullet"], "--engines: unknown engine 'bullet'"),
    (["--engines", "pymunk:many"], "--engines: the resolution in 'pymunk:many' must be a positive integer"),
    (["--engines", "analytic:3"], "--engines: analytic takes no resolution"),
    (["--engines", ","], "--engines: no engine given"),
    (["--workers", "0"], "--workers: must be at least 1, got 0"),
    (["--tolerance-scale", "0"], "--tolerance-scale: must be a number from 1e-06 to 1000, got 0.0"),
    (["--tolerance-scale", "-1"], "--tolerance-scale: must be a number from 1e-06 to 1000"),
    (["--tolerance-scale", "nan"], "--tolerance-scale: must be a number from 1e-06 to 1000, got nan"),
    (["--tolerance-scale", "1e-300"], "--tolerance-scale: must be a number from 1e-06 to 1000, got 1e-300"),
    (["--tolerance-scale", "1e4"], "--tolerance-scale: must be a number from 1e-06 to 1000, got 10000.0"),
    (["--update-gold", "--quick"], "--update-gold: needs a full run of the core"),
    (["--tolerances", "/nonexistent/t.toml"], "--tolerances: /nonexistent/t.toml: No such file or directory"),
])
def test_bad_input_exits_2(tmp_path, capsys, argv, message):
    assert validate(tmp_path, *argv) == 2
    err = capsys.readouterr().err
    print(err)
    assert message in err
    assert not (tmp_path / "report").exists()


def test_bad_tolerances_file_exits_2(tmp_path, capsys):
    path = tmp_path / "t.toml"
    path.write_text('[[tolerance]]\ncases = "*"\nmetric = "*"\nengines = "*"\nrtol = 0.1\nreason = "r"\n')
    assert validate(tmp_path, *SMALL, "--tolerances", str(path)) == 2
    assert f"{path}: tolerance[0].atol: missing field" in capsys.readouterr().err
    path.write_text('[[tolerance]]\ncases = "drop_*"\nmetric = "*"\nengines = "*"\nrtol = 0.1\natol = 0\n'
                    'reason = "r"\n')
    assert validate(tmp_path, *SMALL, "--tolerances", str(path)) == 2
    err = capsys.readouterr().err
    assert f"{path}: tolerance: no entry for case 'collide_headon', metric 'body0_vx'" in err


def test_bad_out_and_dask_exit_2(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert validate(tmp_path, *SMALL, out="file") == 2
    assert "--out: " in capsys.readouterr().err
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "mine.txt").write_text("keep")
    assert validate(tmp_path, *SMALL, out="notes") == 2
    assert "holds mine.txt, which edem did not write" in capsys.readouterr().err
    assert (tmp_path / "notes" / "mine.txt").read_text() == "keep"
    assert validate(tmp_path, *SMALL, "--dask-scheduler", "tcp://127.0.0.1:9") == 2
    assert "--dask-scheduler: cannot connect to 'tcp://127.0.0.1:9'" in capsys.readouterr().err


def _pymunk_raises(monkeypatch, exc):
    import edem_reference.pymunk_engine as engine

    def run(case, resolution=64, **kw):
        raise exc

    monkeypatch.setattr(engine, "run", run)


@pytest.mark.slow
def test_missing_engine_fails_unless_allowed(tmp_path, capsys, monkeypatch):
    _pymunk_raises(monkeypatch, EngineMissing("pymunk is not installed: pip install pymunk"))
    argv = ["--cases", "collide_headon", "--engines", "edem,analytic,pymunk", "--workers", "1"]
    assert validate(tmp_path, *argv) == 1
    captured = capsys.readouterr()
    assert "MISSING engine pymunk:64: pymunk is not installed" in captured.err
    assert "missing" in captured.out
    rows = (tmp_path / "report" / "results.csv").read_text().splitlines()
    assert all(",missing," in r for r in rows if ",pymunk:64," in r)
    assert validate(tmp_path, *argv, "--allow-missing") == 0
    assert "MISSING engine pymunk:64" in capsys.readouterr().err


def test_refused_engine_is_shown_not_failed(tmp_path, capsys, monkeypatch):
    _pymunk_raises(monkeypatch, EngineRefusal("pymunk: cannot model this"))
    assert validate(tmp_path, "--cases", "collide_headon", "--engines", "edem,analytic,pymunk",
                    "--workers", "1") == 0
    assert "refused" in capsys.readouterr().out
    text = (tmp_path / "report" / "index.md").read_text()
    assert "| refused |" in text and "pymunk: cannot model this" in text


def test_engine_error_fails(tmp_path, capsys, monkeypatch):
    _pymunk_raises(monkeypatch, SimulationBlowUp("pymunk: non-finite state"))
    assert validate(tmp_path, "--cases", "collide_headon", "--engines", "edem,analytic,pymunk",
                    "--workers", "1") == 1
    assert "ERROR collide_headon body0_vx [pymunk:64]" in capsys.readouterr().err


@pytest.mark.slow
def test_interrupted_report_leaves_the_previous_one(tmp_path, capsys, monkeypatch):
    assert validate(tmp_path, *SMALL) == 0
    folder = tmp_path / "report"
    (folder / "bench").mkdir()
    (folder / "bench" / "index.md").write_text("bench results")
    before = {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}

    def crash(*args):
        raise RuntimeError("disk full")

    monkeypatch.setattr(report, "_write_csvs", crash)   # after the plots and index files are written
    assert validate(tmp_path, *SMALL) == 1
    err = capsys.readouterr().err
    print(err)
    assert "unexpected RuntimeError while running edem validate at test_validate.py:" in err
    after = {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]   # no temporary folder left
    monkeypatch.undo()
    assert validate(tmp_path, *SMALL) == 0
    assert (folder / "bench" / "index.md").read_text() == "bench results"   # edem bench's output is kept


def _small_jobs():
    drop = load_case(CASES / "drop_ar20_mu00.toml")
    first = derived.first_impact(drop)
    collide = load_case(CASES / "collide_headon.toml")
    return [Job(collide, "edem", ("collide",)), Job(first, "pymunk:16", ("impact",)),
            Job(first, "edem", ("impact",)), Job(first, "analytic", ("impact",)),
            Job(replace(first, name="tiny_dt"), "edem", ("impact",))]


def _same(a, b):
    assert [o.job.key for o in a] == [o.job.key for o in b]
    for x, y in zip(a, b, strict=True):
        assert x.status == y.status == "ok", (x.message, y.message)
        mx = metrics.extract(x.job.case, x.result, x.job.groups)
        my = metrics.extract(y.job.case, y.result, y.job.groups)
        assert mx == my, x.job.key
        for col in ("t", "x", "y", "angle", "vx", "vy", "omega"):
            assert (x.result.trajectory[col] == y.result.trajectory[col]).all()


def test_serial_and_parallel_runs_agree():
    jobs = _small_jobs()
    _same(run_jobs(jobs, workers=1), run_jobs(jobs, workers=2))


def test_dask_runs_agree_with_serial():
    distributed = pytest.importorskip("dask.distributed")
    jobs = _small_jobs()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = run_jobs(jobs, scheduler=cluster.scheduler_address)
    _same(run_jobs(jobs, workers=1), remote)


def test_progress_bar_only_on_a_terminal():
    from edem_validation.runner import _LogProgress, _progress

    bar = _progress(3)
    assert isinstance(bar, _LogProgress)   # pytest captures stderr: not a TTY, so plain lines, no bar
    bar.close()


def test_progress_line_in_validate_logs(monkeypatch, capsys):
    """`edem validate` with stderr not a terminal (a CI log) prints a plain line every LOG_EVERY seconds
    instead of a redrawn bar."""
    from edem_validation import runner

    monkeypatch.setattr(runner, "LOG_EVERY", 0.0)
    bar = runner._progress(3)
    for _ in range(3):
        bar.update()
    bar.close()
    lines = capsys.readouterr().err.splitlines()
    print(lines)
    assert lines == [line for line in lines if line.startswith("edem validate: ")]
    assert lines[0].startswith("edem validate: 1 of 3 runs done") and len(lines) == 2


def test_first_impact_case_keeps_the_impact_speed():
    drop = load_case(CASES / "drop_ar20_mu00.toml")
    first = derived.first_impact(drop)
    v0 = math.sqrt(2 * 9.81 * derived.height(drop))
    gap = derived.height(first)
    speed = math.sqrt(first.bodies[0].velocity[1] ** 2 + 2 * 9.81 * gap)
    print(f"v0 {v0:.9f} m/s, gap {gap:.3g} m, speed at contact {speed:.9f} m/s, "
          f"duration {first.duration:.4g} s")
    assert speed == pytest.approx(v0, rel=1e-12)
    assert first.duration < 0.1 * drop.duration


def test_core_checked_against_yade_levelset_where_it_had_no_reference():
    """bounce2, durations, the circle's and the ellipse's roll: the core's rows take yade-levelset as their
    reference (its row is shown as the reference); the chaotic rest poses keep the core; without yade-levelset
    among the engines the core is its own reference again."""
    from edem_validation.checks.case_tables.rows import own_reference
    from edem_validation.compare import load_tolerances

    tol = load_tolerances()
    label = "yade-levelset:40"
    for case, metric in (("drop_ar20_mu00", "bounce2_height"), ("drop_ar15_mu05", "impact1_duration"),
                         ("launch_circle", "travel_x"), ("launch_ellipse", "rotation")):
        assert own_reference(tol, label, case, metric) == label, (case, metric)
        assert own_reference(tol, None, case, metric) in ("edem", None)
    for case, metric in (("drop_ar20_mu00", "rest_y"), ("launch_rectangle", "rotation")):
        assert own_reference(tol, label, case, metric) == "edem"
    assert own_reference(tol, label, "collide_headon", "body0_vx") is None


def test_family_extrapolates_to_zero_spacing():
    """Richardson's extrapolation of the two finest members with the fitted order: exact for v = v∞ + C h."""
    fam = next(f for f in convergence.FAMILIES if f.name == "yade-levelset-n")
    got = {n: ("ok", [0.25 + 1.6 / n]) for n in fam.values}
    res = convergence.evaluate_family(fam, got, 0.25, "test")
    assert res.status == "pass" and res.order == pytest.approx(1.0)
    assert res.extrapolated == pytest.approx(0.25)


def test_placed_family_fits_the_worst_placement():
    """A placed family's error is the worst over each member's placements, its metric the member's own: a
    second-order bound hidden by one placement that happens to cancel still fits order 2."""
    fam = next(f for f in convergence.FAMILIES if f.name == "edem-dt-turning")
    got = {s: ("ok", [0.5 + 0.01 / s**2 * c for c in (0.1 if s == 50 else 1.0, -2.0, 0.5)])
           for s in fam.values}
    res = convergence.evaluate_family(fam, got, 0.5, "test")
    assert [r["error"] for r in res.rows] == pytest.approx([0.02 / s**2 for s in fam.values])
    assert [r["metric"] for r in res.rows][2] == pytest.approx(0.5 + 0.001 / 50**2)
    assert res.order == pytest.approx(2.0) and res.status == "pass"
    got[50] = ("ok", [0.5, None, 0.5])
    assert convergence.evaluate_family(fam, got, 0.5, "test").status == "error"
