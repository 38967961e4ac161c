"""``edem bench`` runs end to end on a small bed and writes its files; a missing engine is reported as
missing. Nothing here asserts on speed."""

import json

from edem.cli import main as cli
from edem_validation import bench


def test_bench_runs_and_writes_its_files(tmp_path):
    out = tmp_path / "bench"
    status = cli(["bench", "--quick", "--sizes", "200", "--steps", "50", "--out", str(out)])
    report = json.loads((out / "bench.json").read_text())
    rows = {r["engine"]: r for r in report["results"]}
    for engine, row in rows.items():
        print(engine, row["status"], row.get("body_steps_per_s"), row.get("contacts_per_body"),
              row.get("message"))
    assert status == 0
    assert set(rows) == set(bench.ENGINES) and all(r["n"] == 200 for r in rows.values())
    assert all(r["status"] in ("ok", "missing") for r in rows.values())
    assert rows["edem-ellipse"]["status"] == rows["edem-circle"]["status"] == "ok"
    for row in rows.values():
        if row["status"] == "ok":
            assert row["steps"] == 50 and row["body_steps_per_s"] > 0 and row["maxrss_mb"] > 0
            assert row["contacts_per_body"] > 0 and "ratio_core_ellipses" in row
    markdown = (out / "bench.md").read_text()
    assert "| edem-ellipse | 200 | ok |" in markdown and "## Targets" in markdown
    assert (out / "bench.png").stat().st_size > 0


def test_missing_engine_is_reported(tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "_yade_python", lambda: None)
    out = tmp_path / "bench"
    status = cli(["bench", "--sizes", "200", "--steps", "5", "--engines", "edem-circle,yade-circle", "--out",
                  str(out)])
    report = json.loads((out / "bench.json").read_text())
    rows = {r["engine"]: r for r in report["results"]}
    assert status == 0
    assert rows["yade-circle"]["status"] == "missing" and "YADE" in rows["yade-circle"]["message"]
    assert "| yade-circle | 200 | **missing**" in (out / "bench.md").read_text()


def test_bad_options_are_exit_2_naming_the_option(tmp_path, capsys):
    """Bad --sizes, --engines or --steps: one line naming the option, exit status 2, nothing written."""
    for option, value in (("--sizes", "10,abc"), ("--sizes", "1"), ("--engines", "edem-circle,nope"),
                          ("--steps", "0")):
        status = cli(["bench", option, value, "--out", str(tmp_path / "bench")])
        err = capsys.readouterr().err
        print(option, value, "->", status, err.strip())
        assert status == 2 and err.startswith(f"edem: error: {option}:") and len(err.splitlines()) == 1
    assert not (tmp_path / "bench").exists()
