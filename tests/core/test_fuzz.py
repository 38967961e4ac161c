"""Property-based fuzzing of the case loader and of ``edem run`` (issues 9 and 19): random mutations of the
seed cases (a field deleted, replaced, retyped or added; numbers NaN, ±inf, huge, tiny, negative; random
strings; random edits of the TOML text), of their bodies CSVs, and of their walls, sinks and numbers at the
edges (walls with huge, tiny or non-finite points and normals, copies of a wall, degenerate or huge
segments; sinks reinserting into each other's regions or with huge coordinates; integers beyond float64 or
beyond Python's 4300 digits, 1e-322, 5e-324, 1e308, the bounds of edem._case's ranges and just beyond).
Whatever the input: ``load_case`` raises nothing but :class:`CaseError`, and ``edem run`` exits 0 or 2, or 1
for a detected blow-up with its message, never with a traceback, and writes nothing outside its ``--out``.
Reproducible (derandomized), no example database; the mass models' bodies cut to their first 40 (CSV_ROWS).
"""

import csv
import io
import json
import math
import re
import tempfile
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from edem._case import load_case
from edem._errors import CaseError
from edem.cli import main

ROOT = Path(__file__).resolve().parents[2]
SEEDS = sorted((ROOT / "validation" / "cases").glob("*.toml"))
DURATION = 2e-4
"""Seed durations are replaced by this (s), so that a run that is accepted ends quickly."""
BUDGET = "1e6"
"""``--max-body-steps`` of the fuzzed runs: a mutation that makes a run long is refused (exit 2) instead."""
BLOW_UP = re.compile(r"^edem: error: (t = \S+ s: |the start state's energy overflows)", re.MULTILINE)

NUMBERS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324, 1e-300, 1e300, -1.0,
                     1.0, 2, 0, -3, 10**30]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
)


class Literal(str):
    """A number written into the TOML as it is: an integer of 5000 digits, which Python cannot make into
    text (its 4300-digit limit) nor read back."""


EDGES = st.sampled_from([10**400, -(10**400), Literal("9" * 5000), 1e-322, 5e-324, -5e-324, 1e308, -1e308,
                         1.7e308, 1e12, 1.0000001e12, -1e12, 1e-12, 9.9e-13, 1e100, 1.1e100, 1e-100, 9e-101,
                         1e6, -1.1e6, 0.0, -0.0, math.nan, math.inf, -math.inf])
"""Numbers at the edges: beyond float64 and Python's integer text, denormal, at edem._case's bounds and just
beyond them (edem._case.SIZE, COORDINATE, POSITIVE, ANGLE)."""
PLAIN = st.floats(-0.5, 0.5)
COORDINATES = st.one_of(PLAIN, PLAIN, PLAIN, PLAIN, EDGES)
TEXT = st.text(max_size=12)
SCALARS = st.one_of(NUMBERS, TEXT, st.booleans())
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=3), st.dictionaries(TEXT, SCALARS, max_size=2))


def _toml_value(value) -> str:
    if isinstance(value, Literal):
        return str(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # JSON's escapes are TOML's
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{_toml_value(str(k))} = {_toml_value(v)}" for k, v in value.items()) + "}"


def _toml(data: dict) -> str:
    """A case dict as TOML: scalars and inline tables first, then tables and arrays of tables."""
    head, tail = [], []
    for key, value in data.items():
        name = _toml_value(str(key))
        if isinstance(value, dict) and value:
            tail.append(f"[{name}]\n" + "".join(f"{_toml_value(str(k))} = {_toml_value(v)}\n"
                                                  for k, v in value.items()))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            tail += [f"[[{name}]]\n" + "".join(f"{_toml_value(str(k))} = {_toml_value(v)}\n"
                                               for k, v in item.items()) for item in value]
        else:
            head.append(f"{name} = {_toml_value(value)}\n")
    return "".join(head) + "\n" + "\n".join(tail)


def _seed(path: Path) -> dict:
    data = tomllib.loads(path.read_text())
    data["duration"] = DURATION
    data.pop("output_interval", None)
    return data


def _mutate(data: dict, draw) -> dict:
    """One to three random edits of the case dict: delete, replace (any type) or add a field, anywhere."""
    for _ in range(draw(st.integers(1, 3))):
        tables = [data] + [v for v in data.values() if isinstance(v, dict)]
        tables += [item for v in data.values() if isinstance(v, list) for item in v if isinstance(item, dict)]
        table = draw(st.sampled_from(tables))
        action = draw(st.sampled_from(["delete", "replace", "replace", "number", "add"]))
        keys = sorted(table)
        if action == "add" or not keys:
            key = draw(st.sampled_from(["colour", "dt", "name", "b", "spin", "friction", "walls"]))
            table[key] = draw(VALUES)
            continue
        key = draw(st.sampled_from(keys))
        if action == "delete":
            del table[key]
        elif action == "number":
            table[key] = draw(NUMBERS)
        else:
            table[key] = draw(VALUES)
    return data


CSV_ROWS = 40
"""Bodies kept of a mass model's bodies CSV (its first rows): the mutations are of a cell, a row, a column or
the header, of the case's fields, walls and sinks, which the loader and the run meet alike with 40 bodies or
600; runs of 600 bodies made the CSV fuzz the suite's slowest test (36 s for 70 examples)."""


def _first_rows(text: str) -> str:
    """The header and the first CSV_ROWS rows of a bodies CSV."""
    return "".join(text.splitlines(keepends=True)[:CSV_ROWS + 1])


def _mutate_csv(text: str, draw) -> str:
    rows = list(csv.reader(io.StringIO(_first_rows(text))))
    action = draw(st.sampled_from(["cell", "cell", "drop column", "rename column", "header only", "bom",
                                   "blank lines", "duplicate row", "extra column", "short row"]))
    if action == "cell":
        k = draw(st.integers(1, len(rows) - 1))
        c = draw(st.integers(0, len(rows[0]) - 1))
        rows[k][c] = draw(st.one_of(TEXT, NUMBERS.map(str)))
    elif action == "drop column":
        c = draw(st.integers(0, len(rows[0]) - 1))
        rows = [r[:c] + r[c + 1:] for r in rows]
    elif action == "rename column":
        rows[0][draw(st.integers(0, len(rows[0]) - 1))] = draw(TEXT)
    elif action == "header only":
        rows = rows[:1]
    elif action == "duplicate row":
        rows.append(list(rows[draw(st.integers(1, len(rows) - 1))]))
    elif action == "extra column":
        rows = [r + ["colour" if k == 0 else "1"] for k, r in enumerate(rows)]
    elif action == "short row":
        rows[draw(st.integers(1, len(rows) - 1))].pop()
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerows(rows)
    text = out.getvalue()
    if action == "bom":
        text = "\ufeff" + text
    if action == "blank lines":
        text = text.replace("\n", "\n\n", 3)
    return text


def _numbers_in(data: dict):
    """(container, key) of every number in the case dict, a list's items included."""
    tables = [data] + [v for v in data.values() if isinstance(v, dict)]
    tables += [item for v in data.values() if isinstance(v, list) for item in v if isinstance(item, dict)]
    for table in tables:
        for key, value in table.items():
            if isinstance(value, int | float) and not isinstance(value, bool):
                yield table, key
            elif isinstance(value, list):
                yield from ((value, k) for k, v in enumerate(value)
                            if isinstance(v, int | float) and not isinstance(v, bool))


def _region(draw, coordinates, near=None) -> list:
    """[xmin, ymin, xmax, ymax] of ``coordinates``, or around ``near`` (another region) if given."""
    if near is not None and all(type(v) is float for v in near) and draw(st.booleans()):
        return [v + draw(st.floats(-0.05, 0.05)) for v in near]
    x, y = [draw(coordinates), draw(coordinates)], [draw(coordinates), draw(coordinates)]
    for pair in (x, y):
        if not any(isinstance(v, Literal) for v in pair):
            pair.sort()
    return [x[0], y[0], x[1], y[1]]


def _mutate_edges(data: dict, draw) -> dict:
    """One to three edits at the edges: a wall added (infinite or a segment, any coordinates), a copy of
    a wall (exact, its normal scaled, its point moved along its line, a segment reversed), a sink added
    (possibly reinserting into another's region), two sinks reinserting into each other's regions, or a
    number anywhere (a list's items too) replaced by an edge value."""
    for _ in range(draw(st.integers(1, 3))):
        walls, sinks = data.setdefault("walls", []), data.setdefault("sinks", [])
        action = draw(st.sampled_from(["wall", "copy wall", "sink", "ping-pong", "number", "number"]))
        if action == "wall":
            keys = draw(st.sampled_from([("point", "normal"), ("start", "end")]))
            walls.append({k: [draw(COORDINATES), draw(COORDINATES)] for k in keys})
        elif action == "copy wall" and walls:
            wall = dict(draw(st.sampled_from(walls)))
            if "normal" in wall and draw(st.booleans()):
                factor = draw(st.sampled_from([2.0, 1e-300, 1e300, 1.0 + 1e-12]))
                wall["normal"] = [v * factor if isinstance(v, float) else v for v in wall["normal"]]
            if "point" in wall and all(type(v) is float for v in wall["point"] + wall.get("normal", [])):
                (px, py), (nx, ny), t = wall["point"], wall["normal"], draw(st.floats(-1.0, 1.0))
                wall["point"] = [px + t * ny, py - t * nx]  # another point of its line
            if "start" in wall and draw(st.booleans()):
                wall["start"], wall["end"] = wall["end"], wall["start"]
            walls.insert(draw(st.integers(0, len(walls))), wall)
        elif action == "sink":
            sink = {"region": _region(draw, COORDINATES)}
            if draw(st.booleans()):
                sink["reinsert_region"] = _region(draw, COORDINATES, sinks[0]["region"] if sinks else None)
            sinks.append(sink)
        elif action == "ping-pong":
            a, b = _region(draw, PLAIN), _region(draw, PLAIN)
            sinks += [{"region": a, "reinsert_region": b}, {"region": b, "reinsert_region": a}]
        else:
            places = list(_numbers_in(data))
            if places:
                table, key = draw(st.sampled_from(places))
                table[key] = draw(EDGES)
    return data


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def _check(folder: Path, case: Path, capsys) -> None:
    """Load ``case`` and run it through the CLI; the properties of the module's docstring."""
    try:
        load_case(case)
    except CaseError:
        pass
    before = _files(folder)
    capsys.readouterr()
    status = main(["run", str(case), "--out", str(folder / "out"), "--max-body-steps", BUDGET])
    err = capsys.readouterr().err
    print(status, err.strip().splitlines()[-1:])
    assert status in (0, 1, 2), (status, err)
    assert "Traceback" not in err, err
    if status == 1:
        assert BLOW_UP.search(err), err
    if status != 0:
        assert err.strip().splitlines()[-1].startswith("edem: error: "), err
    written = {p for p in _files(folder) - before if not (p == "out" or p.startswith("out/"))}
    assert not written, written


FUZZ = settings(max_examples=70, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _check_mutated(seed: Path, case: dict, capsys) -> None:
    """:func:`_check` the mutated ``case``, written with its seed's bodies CSV into a folder of its own."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for csv_file in seed.parent.glob(f"{seed.stem}.csv"):
            (folder / csv_file.name).write_text(_first_rows(csv_file.read_text()))
        (folder / "case.toml").write_text(_toml(case))
        _check(folder, folder / "case.toml", capsys)


@FUZZ
@given(data=st.data())
def test_fuzz_case_fields(data, capsys):
    seed = data.draw(st.sampled_from(SEEDS))
    _check_mutated(seed, _mutate(_seed(seed), data.draw), capsys)


@FUZZ
@given(data=st.data())
def test_fuzz_case_text(data, capsys):
    """Random edits of the TOML text itself: characters replaced, inserted or cut."""
    seed = data.draw(st.sampled_from(SEEDS))
    text = _toml(_seed(seed))
    for _ in range(data.draw(st.integers(1, 3))):
        k = data.draw(st.integers(0, len(text)))
        cut = data.draw(st.integers(0, 3))
        text = text[:k] + data.draw(st.text(max_size=3)) + text[k + cut:]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "case.toml").write_text(text)
        _check(folder, folder / "case.toml", capsys)


@pytest.mark.slow
@FUZZ
@given(data=st.data())
def test_fuzz_bodies_csv(data, capsys):
    seed = data.draw(st.sampled_from([s for s in SEEDS if s.with_suffix(".csv").exists()]))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / seed.with_suffix(".csv").name).write_text(
            _mutate_csv(seed.with_suffix(".csv").read_text(), data.draw))
        (folder / "case.toml").write_text(_toml(_seed(seed)))
        _check(folder, folder / "case.toml", capsys)


@FUZZ
@given(data=st.data())
def test_fuzz_walls_sinks_and_edge_numbers(data, capsys):
    seed = data.draw(st.sampled_from(SEEDS))
    _check_mutated(seed, _mutate_edges(_seed(seed), data.draw), capsys)
