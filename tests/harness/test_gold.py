"""The core against its gold metrics (validation/gold/core_metrics.json), and how gold is written."""

import json
import os

import pytest

from edem._case import load_case
from edem_validation.catalog import seed_case_paths
from edem_validation.checks.case_tables import gold


@pytest.mark.slow
def test_core_matches_gold():
    """Every metric of every seed case, recomputed now, within the gold file's tolerance (the core is
    deterministic); a failure lists metric, gold, current value and relative difference."""
    header, values = gold.read()
    cases = [load_case(p) for p in seed_case_paths()]
    current = gold.recompute(cases, workers=os.cpu_count() or 1)
    rows = gold.differences(current, values, header["rtol"], header["atol"])
    compared = sum(len(v) for v in values.values())
    print(f"gold from commit {header['commit']} ({header['date']}): {compared} values, "
          f"rtol {header['rtol']}, atol {header['atol']}")
    assert not rows, ("the core moved away from its gold values (review, then `edem validate "
                      "--update-gold`):\n" + gold.table(rows))


def _header(commit: str) -> dict:
    return {k: "x" for k in gold.HEADER_KEYS} | {"commit": commit}


def test_update_keeps_the_previous_values(tmp_path):
    path = tmp_path / "core_metrics.json"
    first = {"case_a": {"m1": 0.1, "m2": -1.0 / 3.0}, "case_b": {"m1": 1e-300}}
    gold.update(first, _header("one"), path)
    second = {"case_a": {"m1": 0.2, "m2": 2.0 / 3.0}, "case_b": {"m1": 0.0}}
    gold.update(second, _header("two"), path)
    header, values = gold.read(path)
    old_header, old_values = gold.read(tmp_path / "core_metrics.previous.json")
    assert (header["commit"], old_header["commit"]) == ("two", "one")
    assert values == second and old_values == first   # 17 significant digits round-trip exactly
    assert "0.66666666666666663" in path.read_text()
    assert header["rtol"] == gold.RTOL and header["atol"] == gold.ATOL
    json.loads(path.read_text())


def test_differences_table_names_metric_values_and_difference():
    rows = gold.differences({"c": {"m": 1.1, "new": 1.0}}, {"c": {"m": 1.0, "gone": 2.0}})
    text = gold.table(rows)
    print(text)
    assert [(r[0], r[1]) for r in rows] == [("c", "gone"), ("c", "m"), ("c", "new")]
    assert "1.1000000000000001" in text and "missing" in text and "0.1" in text
    assert not gold.differences({"c": {"m": 1.0 + 1e-12}}, {"c": {"m": 1.0}})
