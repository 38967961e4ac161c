"""Tolerances (``validation/tolerances.toml``, the case tables') and the check of one value against its
expected value (a row of results.csv, whichever check made it).

An entry names a case glob, a metric glob and an engine glob, with ``rtol``, ``atol`` and a one-line
``reason``; optional ``bias`` is the relative difference the reason predicts (the check is then against
ref·(1 + bias)), optional ``status = "info"`` or ``"not comparable"`` reports the row without checking it
(for a baseline not expected to agree), optional ``reference`` ("analytic", "analytic-translational",
"analytic-circle": the analytic engine on the equal-area circles, "edem", "yade-levelset": the true-shape
level-set engine, same law as the core) names the reference whose value is expected instead of the metric's
default (:mod:`edem_validation.expected`). The most specific matching entry wins: an exact engine first,
then an exact case, then an exact metric, then more literal characters; a tie is an error, and so is a
checked (case, metric, engine) that no entry covers.

Another package's engine (registered in ``edem.engines`` by another distribution than edem) is checked
only where the file names it (an entry's engine glob other than ``*`` matches it): else its rows are
``info``, its values shown against the expected ones
(:func:`edem_validation.checks.case_tables.rows.checked`).

A value passes when |value − ref·(1 + bias)| ≤ scale·(atol + rtol·|ref|) (numpy.isclose, both tolerances
times ``--tolerance-scale``).
"""

from __future__ import annotations

import fnmatch
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from edem import CaseError

DEFAULT_PATH = Path(__file__).with_name("tolerances.toml")
INFO_STATUSES = ("info", "not comparable")
REFERENCES = ("analytic", "analytic-translational", "analytic-circle", "edem", "yade-levelset")
_FIELDS = {"cases", "metric", "engines", "rtol", "atol", "reason", "bias", "status", "reference"}


@dataclass(frozen=True)
class Tolerance:
    cases: str
    metric: str
    engines: str
    rtol: float
    atol: float
    reason: str
    bias: float = 0.0
    status: str | None = None
    reference: str | None = None
    index: int = 0

    def matches(self, case: str, metric: str, engine: str) -> bool:
        return (fnmatch.fnmatchcase(case, self.cases) and fnmatch.fnmatchcase(metric, self.metric)
                and fnmatch.fnmatchcase(engine, self.engines))

    @property
    def specificity(self) -> tuple[bool, bool, bool, int]:
        """Exact engine, then exact case, then exact metric, then the count of literal characters."""
        globs = (self.engines, self.cases, self.metric)
        exact = tuple(not any(ch in g for ch in "*?[") for g in globs)
        return *exact, sum(len(g.replace("*", "").replace("?", "")) for g in globs)

    def describe(self, scale: float = 1.0) -> str:
        """The tolerance as a short text: ``rtol … + atol …`` (scaled), with the bias if any."""
        if self.status:
            return self.status
        text = f"rtol {self.rtol * scale:.3g} + atol {self.atol * scale:.3g}"
        return f"{text}, expected bias {self.bias:+.0%}" if self.bias else text


def within(value: float, ref: float, rtol: float, atol: float, scale: float = 1.0, bias: float = 0.0) -> bool:
    """|value − ref·(1 + bias)| ≤ scale·(atol + rtol·|ref|); False when either is not finite."""
    if not (math.isfinite(value) and math.isfinite(ref)):
        return False
    return abs(value - ref * (1.0 + bias)) <= scale * (atol + rtol * abs(ref))


class ToleranceTable:
    """The entries of one tolerances file, looked up by (case, metric, engine)."""

    def __init__(self, entries: list[Tolerance], path: Path):
        self.entries, self.path = entries, path

    def lookup(self, case: str, metric: str, engine: str) -> Tolerance:
        """The most specific entry for the triple; CaseError naming the file when none or two tie."""
        hit = self.find(case, metric, engine)
        if hit is None:
            raise CaseError(self.path, "tolerance", f"no entry for case {case!r}, metric {metric!r}, "
                            f"engine {engine!r} (add one with a reason)")
        return hit

    def find(self, case: str, metric: str, engine: str) -> Tolerance | None:
        """The most specific entry for the triple, None when there is none; CaseError when two tie."""
        hits = [e for e in self.entries if e.matches(case, metric, engine)]
        if not hits:
            return None
        hits.sort(key=lambda e: e.specificity, reverse=True)
        if len(hits) > 1 and hits[0].specificity == hits[1].specificity:
            raise CaseError(self.path, f"tolerance[{hits[0].index}] and tolerance[{hits[1].index}]",
                            f"equally specific entries both match case {case!r}, metric {metric!r}, "
                            f"engine {engine!r}")
        return hits[0]

    def covers(self, engine: str) -> bool:
        """Whether an entry names ``engine`` (its label), by an engine glob other than ``*``."""
        return any(e.engines.strip("*") and fnmatch.fnmatchcase(engine, e.engines) for e in self.entries)

    def check_coverage(self, triples) -> None:
        """Look every (case, metric, engine) up once, so a gap in the file fails before anything runs."""
        for triple in triples:
            self.lookup(*triple)


def _number(path, field: str, entry: dict, key: str, default=None) -> float:
    if key not in entry:
        if default is None:
            raise CaseError(path, field + key, "missing field")
        return default
    value = entry[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise CaseError(path, field + key, f"must be a finite number, got {value!r}")
    return float(value)


def _entry(path, k: int, entry) -> Tolerance:
    field = f"tolerance[{k}]."
    if not isinstance(entry, dict):
        raise CaseError(path, field.rstrip("."), "must be a table [[tolerance]]")
    unknown = sorted(set(entry) - _FIELDS)
    if unknown:
        raise CaseError(path, field + unknown[0], f"unknown field (allowed: {', '.join(sorted(_FIELDS))})")
    texts = {}
    for key in ("cases", "metric", "engines", "reason"):
        if not isinstance(entry.get(key), str) or not entry[key].strip():
            raise CaseError(path, field + key, "missing or not a non-empty string")
        texts[key] = entry[key].strip()
    status = entry.get("status")
    if status is not None and status not in INFO_STATUSES:
        raise CaseError(path, field + "status", f"must be one of {INFO_STATUSES}, got {status!r}")
    reference = entry.get("reference")
    if reference is not None and reference not in REFERENCES:
        raise CaseError(path, field + "reference", f"must be one of {REFERENCES}, got {reference!r}")
    default = 0.0 if status else None
    rtol, atol = _number(path, field, entry, "rtol", default), _number(path, field, entry, "atol", default)
    if rtol < 0 or atol < 0:
        raise CaseError(path, field + ("rtol" if rtol < 0 else "atol"), "must not be negative")
    return Tolerance(rtol=rtol, atol=atol, bias=_number(path, field, entry, "bias", 0.0), status=status,
                     reference=reference, index=k, **texts)


def load_tolerances(path=DEFAULT_PATH) -> ToleranceTable:
    """Read and check a tolerances file; CaseError naming the file and the field on any problem."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CaseError(path, "file", "not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(path, "file", f"not valid TOML: {exc}") from None
    unknown = sorted(set(data) - {"tolerance"})
    if unknown:
        raise CaseError(path, unknown[0], "unknown table (the file holds [[tolerance]] entries only)")
    raw = data.get("tolerance")
    if not isinstance(raw, list) or not raw:
        raise CaseError(path, "tolerance", "no [[tolerance]] entries")
    return ToleranceTable([_entry(path, k, e) for k, e in enumerate(raw)], path)


FAILING = ("fail", "error")
"""Row statuses that fail the run."""


@dataclass
class Row:
    """One check: ``engine``'s ``value`` of ``metric`` on ``case`` against the ``expected`` value from
    ``source`` (results.csv's column "reference")."""

    case: str
    metric: str
    unit: str
    engine: str
    value: float | None
    expected: float | None
    source: str
    tolerance: Tolerance | None
    status: str
    message: str = ""
    scale: float = 1.0

    @property
    def abs_error(self) -> float | None:
        if self.value is None or self.expected is None:
            return None
        return abs(self.value - self.expected)

    @property
    def rel_error(self) -> float | None:
        """value/expected − 1, the relative offset a bias is stated in; None at a zero expected value."""
        if self.abs_error is None or self.expected == 0.0:
            return None
        return self.value / self.expected - 1.0


def judge(value: float, expected: float, tolerance: Tolerance, scale: float = 1.0) -> str:
    """"pass", "explained" (within the tolerance around a predicted bias), "fail", or the entry's own
    status for a row that is only reported."""
    if tolerance.status:
        return tolerance.status
    if not within(value, expected, tolerance.rtol, tolerance.atol, scale, tolerance.bias):
        return "fail"
    return "explained" if tolerance.bias else "pass"
