"""``edem bench`` runs end to end on small scenes and writes its files; a missing engine is reported as
missing. Nothing here asserts on speed."""

import json

import pytest

from edem import _compiled as compiled
from edem.cli import main as cli
from edem_validation import bench, bench_workers


def _report(out):
    report = json.loads((out / "bench.json").read_text())
    for row in report["results"]:
        print(row["scene"], row["engine"], row["threads"], row["status"], row.get("body_steps_per_s"),
              row.get("run_over_advance"), row.get("contacts_per_body"), row.get("moving_start"),
              row.get("moving_end"), row.get("kinetic_j_start"), row.get("message"))
    return report


@pytest.mark.slow
def test_bench_runs_and_writes_its_files(tmp_path):
    out = tmp_path / "bench"
    status = cli(["bench", "--quick", "--scenes", "bed", "--threads", "1", "--sizes", "200", "--steps", "50",
                  "--out", str(out)])
    report = _report(out)
    rows = {r["engine"]: r for r in report["results"]}
    assert status == 0
    assert set(rows) == set(bench.ENGINES) and all(r["n"] == 200 for r in rows.values())
    assert all(r["status"] in ("ok", "missing") and r["scene"] == "bed" for r in rows.values())
    assert rows["edem-ellipse"]["status"] == rows["edem-circle"]["status"] == "ok"
    for row in rows.values():
        if row["status"] == "ok":
            assert row["steps"] == 50 and row["body_steps_per_s"] > 0 and row["maxrss_mb"] > 0
            assert row["contacts_per_body"] > 0 and "ratio_core_ellipses" in row and row["walls"] == 3
    markdown = (out / "bench.md").read_text()
    assert "## Scene `bed`" in markdown and "| edem-ellipse | 200 | 1 | ok |" in markdown
    assert "## Targets" in markdown
    assert (out / "bench.png").stat().st_size > 0


@pytest.mark.slow
def test_pour_falls_at_each_thread_count(tmp_path):
    """The pour at 1 and 2 threads: every engine's rows ok (pymunk at 1 thread only), the core's grains
    moving (they start at rest) and its run_compiled reported beside CompiledSystem.advance."""
    assert 150 < compiled.PARALLEL_BODIES
    out = tmp_path / "bench"
    status = cli(["bench", "--scenes", "pour", "--threads", "1,2", "--sizes", "150", "--steps", "20", "--out",
                  str(out)])
    report = _report(out)
    rows = {(r["engine"], r["threads"]): r for r in report["results"]}
    assert status == 0 and report["threads"] == [1, 2]
    expected = {(e, t) for e in bench.ENGINES for t in (1, 2) if t == 1 or not e.startswith("pymunk")}
    assert set(rows) == expected and all(r["scene"] == "pour" for r in rows.values())
    assert all(r["status"] in ("ok", "missing") for r in rows.values())
    for (engine, threads), row in rows.items():
        if row["status"] == "ok":
            # the core steps 150 bodies on one thread whatever it is given (below PARALLEL_BODIES)
            used = 1 if engine.startswith("edem") else threads
            assert row["steps"] == 20 and row["walls"] == 3 and row["threads_used"] == used
            assert "speedup" in row and row["clock"] == ("cpu_s" if threads == 1 else "wall_s")
        if engine.startswith("edem"):
            assert row["status"] == "ok" and row["kinetic_energy_j"] > 0
            assert row["run_over_advance"] > 0 and row["advance_body_steps_per_s"] > 0
            assert row["samples"] == bench.RECORDS + 1
    assert "| pymunk-circle | 150 | 1 (single-threaded) | ok |" in (out / "bench.md").read_text()


@pytest.mark.slow
def test_flow_has_no_right_wall_and_flows(tmp_path):
    """The flow's scene files have the floor and the left wall only and bodies that move (the core's
    pre-flowed state, velocities and spins); every engine ran with two walls and started moving, the core
    with far more kinetic energy than in the bed."""
    cache = bench.Cache.open()
    for shape in ("circle", "ellipse"):
        specs = {}
        for name in ("flow", "bed"):
            path = tmp_path / f"{name}_{shape}.json"
            bench.write_scene(path, name, 150, shape, bench.bench_dt(), 20, cache)
            specs[name] = json.loads(path.read_text())
        spec, bodies = specs["flow"], specs["flow"]["bodies"]
        assert [w["normal"] for w in spec["walls"]] == [[0.0, 1.0], [1.0, 0.0]]
        # YADE's clumps re-settle from the flowing positions: their own cached state, not the bed's
        assert spec["resettle"] == bench.RESETTLE and spec["resettle_cache"] != specs["bed"]["resettle_cache"]
        assert not any(specs["bed"]["bodies"]["vx"])
        assert len(bodies["vx"]) == len(bodies["vy"]) == len(bodies["omega"]) == 150
        assert any(bodies["omega"]) and any(bodies["vy"])
        moved = bench.motion(list(zip(bodies["vx"], bodies["vy"], strict=True)), bodies["omega"],
                             bodies["mass"], bodies["inertia"])
        print(shape, moved)
        assert moved["moving"] > 0.3 and moved["kinetic_j"] > 0
    out = tmp_path / "bench"
    status = cli(["bench", "--scenes", "flow", "--threads", "1", "--sizes", "150", "--steps", "20", "--out",
                  str(out)])
    report = _report(out)
    rows = {r["engine"]: r for r in report["results"]}
    assert status == 0 and set(rows) == set(bench.ENGINES)
    for engine, row in rows.items():
        assert row["status"] in ("ok", "missing") and row["scene"] == "flow"
        if row["status"] == "ok":
            assert row["walls"] == 2 and row["contacts_per_body"] > 0
            assert row["moving_start"] > 0.3 and row["mean_speed_end"] > 0.05
        if engine.startswith("edem"):
            assert row["status"] == "ok" and row["run_over_advance"] > 0
    assert "moving > 5 cm/s" in (out / "bench.md").read_text()
    bed = tmp_path / "bed"
    assert cli(["bench", "--scenes", "bed", "--threads", "1", "--sizes", "150", "--steps", "20", "--engines",
                "edem-ellipse,edem-circle", "--out", str(bed)]) == 0
    for row in _report(bed)["results"]:
        print(row["engine"], "bed", row["kinetic_j_start"], "flow", rows[row["engine"]]["kinetic_j_start"])
        assert row["status"] == "ok" and row["moving_start"] < 0.05
        assert rows[row["engine"]]["kinetic_j_start"] > 100 * max(row["kinetic_j_start"], 1e-9)


def test_missing_engine_is_reported(tmp_path, monkeypatch):
    monkeypatch.setattr(bench_workers, "_yade_python", lambda: None)
    out = tmp_path / "bench"
    status = cli(["bench", "--scenes", "bed", "--threads", "1", "--sizes", "200", "--steps", "5", "--engines",
                  "edem-circle,yade-circle", "--out", str(out)])
    report = json.loads((out / "bench.json").read_text())
    rows = {r["engine"]: r for r in report["results"]}
    assert status == 0
    assert rows["yade-circle"]["status"] == "missing" and "YADE" in rows["yade-circle"]["message"]
    assert "| yade-circle | 200 | 1 | **missing**" in (out / "bench.md").read_text()


def test_bad_options_are_exit_2_naming_the_option(tmp_path, capsys):
    """Bad --sizes, --engines, --scenes, --threads or --steps: one line naming the option, exit status 2,
    nothing written."""
    for option, value in (("--sizes", "10,abc"), ("--sizes", "1"), ("--engines", "edem-circle,nope"),
                          ("--scenes", "bed,nope"), ("--scenes", ","), ("--threads", "0"),
                          ("--threads", "1,x"), ("--steps", "0")):
        status = cli(["bench", option, value, "--out", str(tmp_path / "bench")])
        err = capsys.readouterr().err
        print(option, value, "->", status, err.strip())
        assert status == 2 and err.startswith(f"edem: error: {option}:") and len(err.splitlines()) == 1
    assert not (tmp_path / "bench").exists()
