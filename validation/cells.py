"""How the report shows numbers and rows: the formats, the columns of a table of rows, and a row as one
coloured cell of a metric × engine table."""

from __future__ import annotations

from .document import Cell


def g(v, digits: int = 6) -> str:
    return "—" if v is None else f"{v:.{digits}g}"


def pct(v) -> str:
    return "—" if v is None else f"{v:+.2%}"


ROW_HEAD = ["metric", "unit", "engine", "reference", "source", "value", "abs error", "rel error", "tolerance",
            "status", "reason / note"]
"""The columns of a table of rows (after the case's, where it has one)."""


def row_cells(r) -> list[str]:
    """A row's cells under :data:`ROW_HEAD`."""
    tol = r.tolerance.describe(r.scale) if r.tolerance else ""
    note = r.tolerance.reason if r.tolerance else ""
    if r.message:
        note = f"{r.message}; {note}"
    return [r.metric, r.unit, r.engine, g(r.expected), r.source, g(r.value), g(r.abs_error, 3),
            pct(r.rel_error), tol, r.status, note]


def value_cell(r) -> Cell:
    """A row as one cell of a metric × engine table: its value, coloured by its status, the whole check in
    the tooltip."""
    tol = r.tolerance.describe(r.scale) if r.tolerance else "none"
    note = "; ".join(x for x in (r.message, r.tolerance.reason if r.tolerance else "") if x)
    title = (f"{r.status}: value {g(r.value)} {r.unit}, reference {g(r.expected)} ({r.source}), error "
             f"{pct(r.rel_error)}, tolerance {tol}" + (f"; {note}" if note else ""))
    return Cell(g(r.value, 4) if r.value is not None else r.status, status=r.status, title=title)
