"""The bodies CSV of a case (``bodies_csv``): read row by row, each number kept as 8 bytes, and checked
column by column with numpy exactly as :mod:`edem._case` checks a ``[[bodies]]`` table; the first bad row is
read again through that table's reader, whose error names its line and field."""

from __future__ import annotations

import csv
import math
import operator
from array import array
from pathlib import Path

import numpy as np

from ._case import (
    _BODY,
    ANGLE,
    COORDINATE,
    CSV_COLUMNS,
    POSITIVE,
    SIZE,
    Body,
    _body,
    _not_a_file,
    _Reader,
    _shown,
)
from ._errors import CaseError
from ._shapes import CIRCLE, SHAPE_CODES, SHAPE_NAMES, Shape


def _csv_row(path: Path, line: int, row: dict) -> Body:
    """One CSV row (column: text) as a body, checked like a ``[[bodies]]`` table."""
    table: dict = {"shape": row["shape"].strip()}
    for col in CSV_COLUMNS[1:]:
        text = row[col].strip()
        if text == "":
            continue
        try:
            table[col] = float(text)
        except ValueError:
            raise CaseError(path, f"line {line}: {col}", f"not a number: {_shown(text)}") from None
    for src, y, dst in (("x", "y", "position"), ("vx", "vy", "velocity")):
        if src in table or y in table:
            table[dst] = [table.pop(src, math.nan), table.pop(y, math.nan)]
    return _body(_Reader(path, table, f"line {line}: ", _BODY))


def _csv_header(path: Path, header: list[str]) -> None:
    """A missing, unknown or repeated column (or no header at all) is a :class:`CaseError`."""
    if not header:
        raise CaseError(path, "header", f"empty file: no header (need {','.join(CSV_COLUMNS)}) and no rows")
    unknown = [h for h in header if h not in CSV_COLUMNS]
    if unknown:
        raise CaseError(path, "header", f"unknown column {unknown[0]!r} (known: {','.join(CSV_COLUMNS)})")
    if len(set(header)) < len(header):
        raise CaseError(path, "header", f"a column appears more than once: {','.join(header)}")
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise CaseError(path, "header", f"missing columns {missing} (need {','.join(CSV_COLUMNS)})")


def _stripped_numbers(cells) -> tuple[list[float], int]:
    """A row's number cells that Python's ``float`` did not all take: stripped, NaN where blank or not a
    number; with the count of blank ones."""
    stripped = [t.strip() for t in cells]
    numbers = []
    for text in stripped:
        try:
            numbers.append(float(text) if text else math.nan)
        except ValueError:
            numbers.append(math.nan)
    return numbers, stripped.count("")


def _csv_read(path: Path) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A bodies CSV read row by row, each number kept as 8 bytes whatever its cell's length (no text is
    kept, so memory is bounded by the number of rows): the header, the data rows' line numbers, shape codes
    (-1 for an unknown shape), numbers ((n, 9), the columns of ``CSV_COLUMNS[1:]``, NaN where blank or not
    a number) and count of blank cells. A UTF-8 byte-order mark is allowed and blank lines are skipped; a
    bad header, a header and no rows, or a row with another number of fields is a :class:`CaseError`."""
    lines, codes, blanks, numbers = array("q"), array("b"), array("b"), array("d")
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            header = [h.strip() for h in next(reader, [])]
            _csv_header(path, header)
            shape = header.index("shape")
            take = operator.itemgetter(*(header.index(c) for c in CSV_COLUMNS[1:]))
            for row in reader:
                if not row:
                    continue
                if len(row) != len(header):
                    raise CaseError(path, f"line {reader.line_num}",
                                    f"{len(row)} fields, the header has {len(header)}")
                lines.append(reader.line_num)
                codes.append(SHAPE_CODES.get(row[shape].strip(), -1))
                cells = take(row)
                try:  # the fast path: every cell a number or empty
                    numbers.extend([float(t) if t else math.nan for t in cells])
                    blanks.append(cells.count(""))
                except ValueError:
                    row_numbers, row_blanks = _stripped_numbers(cells)
                    numbers.extend(row_numbers)
                    blanks.append(row_blanks)
    except UnicodeDecodeError as exc:
        raise CaseError(path, "file", f"not UTF-8 text (byte {exc.start}): {exc.reason}") from None
    except (OSError, csv.Error) as exc:
        where = f"line {reader.line_num}: " if isinstance(exc, csv.Error) else ""
        why = getattr(exc, "strerror", None) or exc
        raise CaseError(path, "file", f"cannot be read: {where}{why}") from None
    if not lines:
        raise CaseError(path, "rows", "no rows: the file has a header and no bodies")
    return (header, np.frombuffer(lines, dtype=np.int64), np.frombuffer(codes, dtype=np.int8),
            np.frombuffer(numbers).reshape(-1, len(CSV_COLUMNS) - 1), np.frombuffer(blanks, dtype=np.int8))


def _csv_raise_first(path: Path, header: list[str], lines: np.ndarray) -> None:
    """Read the rows at ``lines`` again, as text, through :func:`_csv_row`, whose error names the first
    one's line and field."""
    wanted = set(lines.tolist())
    with open(path, newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(fh)
        next(reader)
        for row in reader:
            if row and reader.line_num in wanted:
                _csv_row(path, reader.line_num, dict(zip(header, row, strict=True)))


def csv_bodies(case_path: Path, name) -> list[Body]:
    """The bodies of a CSV, checked column by column with numpy exactly as :func:`_body` checks a table; the
    first bad row (in file order) is then read again by :func:`_csv_row`, whose error names its line and
    field."""
    path = (case_path.parent / name) if case_path is not None else Path(name)
    problem = _not_a_file(path)
    if problem is not None:
        raise CaseError(case_path, "bodies_csv", f"{str(path)!r}: {problem}")
    header, lines, code, values, blanks = _csv_read(path)
    a, b, density, x, y, angle, vx, vy, spin = values.T
    empty = np.isnan(values)
    circle = code == CIRCLE
    bad = (code < 0) | (empty.sum(axis=1) != blanks) | np.isinf(values).any(axis=1)  # not a number, ±inf, NaN
    bad |= ~SIZE.holds(a) | np.where(circle, ~empty[:, 1], ~SIZE.holds(b)) | ~POSITIVE.holds(density)
    bad |= ~COORDINATE.holds(x) | ~COORDINATE.holds(y) | (~empty[:, 5] & ~ANGLE.holds(angle))
    bad |= empty[:, 6] != empty[:, 7]
    if bad.any():
        _csv_raise_first(path, header, lines[bad])
    b = np.where(circle, a, b)
    angle, vx, vy, spin = (np.nan_to_num(v, nan=0.0) for v in (angle, vx, vy, spin))
    return [
        Body(Shape(SHAPE_NAMES[kind], ak, bk), dk, (xk, yk), math.radians(tk), (uk, wk), sk)
        for kind, ak, bk, dk, xk, yk, tk, uk, wk, sk in zip(
            code.tolist(), *(v.tolist() for v in (a, b, density, x, y, angle, vx, vy, spin)), strict=True)
    ]
