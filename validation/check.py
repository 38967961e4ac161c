"""A check: one family of ``edem validate``'s checks (the case tables, the convergence families, the Chung &
Ooi suite, ...). Each lives in its own module (or sub-package) of ``validation/checks/``, holding its cases,
its tolerances with their reasons, its gold values, its theory and its plots, and is listed once in
:data:`edem_validation.checks.NAMES`. ``edem validate`` (:mod:`edem_validation.command`) and its report
(:mod:`edem_validation.report`) are loops over that list and know no check by name.

A check takes three steps, each called once per run:

* :meth:`Check.plan`: from the run's :class:`Context` (its options, checked, and the case files they select),
  the runs it needs (``Job``\\s, shared with the other checks: one run per case and engine) and what it will
  check, before anything runs: a bad input (a gap in a tolerances file) is refused then;
* :meth:`Check.evaluate`: from every run's outcome (:class:`Results`), its rows (the checks of
  ``results.csv``) and its findings (:class:`Found`); every closed form, theory curve and reference integral
  is computed here;
* :meth:`Check.section`: its section of the report and its plots (:class:`Page`), from what it found; it
  computes nothing new.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from edem import parse_engine

from .cells import g
from .compare import FAILING, Row, ToleranceTable
from .document import Doc


@dataclass(frozen=True)
class Context:
    """A run's options, checked: ``--quick``, ``--cases`` (``pattern``), the engines' labels in --engines
    order, the tolerances file's table, and the case files selected: the seed cases (``seed``, name -> case,
    in file order) and the mass models (``mass``; none unless the core runs)."""

    quick: bool
    pattern: str
    engines: list[str]
    tolerances: ToleranceTable
    seed: dict
    mass: list

    @property
    def names(self) -> dict[str, str]:
        """Engine name (without its resolution) -> its label, for the engines of the run."""
        return {parse_engine(e)[0]: e for e in self.engines}

    @property
    def levelset(self) -> str | None:
        """The label of the yade-levelset engine when it runs."""
        return self.names.get("yade-levelset")

    @property
    def every_case(self) -> bool:
        """Whether ``--cases`` selects every case (``*``, the default)."""
        return self.pattern == "*"


@dataclass
class Planned:
    """What a check will run (``jobs``) and check in a run; ``data``: the check's own plan, given back to its
    :meth:`Check.evaluate`; ``summary``: how much it runs, for the run's first line ("5 mass models")."""

    jobs: list = field(default_factory=list)
    data: object = None
    summary: str = ""


@dataclass
class Results:
    """What every check evaluates: the runs' outcomes ((case name, engine label) -> Outcome), the validation
    metrics measured on each run that has metric groups (same keys -> {metric: value}), the expected values
    (:class:`edem_validation.expected.Expected`) and ``--tolerance-scale``."""

    context: Context
    outcomes: dict
    measured: dict
    expected: object
    scale: float

    def case_results(self, name: str) -> dict:
        """Engine label -> RunResult of each run of case ``name`` that succeeded, in the run's engines."""
        return {e: o.result for (c, e), o in self.outcomes.items()
                if c == name and o.status == "ok" and e in self.context.engines}


@dataclass(frozen=True)
class Failure:
    """A failed check: its line on stderr and in the verdict, and the heading of the section it links to."""

    line: str
    heading: str


@dataclass
class Found:
    """What a check found in a run: its ``rows`` (every one in results.csv, in this order; their statuses in
    the verdict's counts), the statuses of its checks that are not rows (``verdicts``: a convergence family's,
    a claim's), its ``failures``, its lines of the report's case × engine matrix (``matrix``: the heading of
    the section a line links to -> its rows), and ``data``, its own findings for its section."""

    rows: list = field(default_factory=list)
    verdicts: list = field(default_factory=list)
    failures: list = field(default_factory=list)
    matrix: dict = field(default_factory=dict)
    data: object = None

    @property
    def statuses(self) -> list[str]:
        return [r.status for r in self.rows] + self.verdicts


@dataclass
class Page:
    """Where a check writes its section: the report's document, the folder of its plots, the run's context,
    results, pool size and status counts, and what every check found ((check, Found) in the list's order)."""

    doc: Doc
    plots: Path
    context: Context
    results: Results
    workers: int
    counts: dict
    found: list


def row_failure(r: Row) -> str:
    """A failed row's line: what failed, its value against the expected value, by how much, the tolerance."""
    tol = r.tolerance.describe(r.scale) if r.tolerance else ""
    note = f": {r.message}" if r.message else ""
    return (f"{r.status.upper()} {r.case} {r.metric} [{r.engine}]: value {g(r.value)} {r.unit}, reference "
            f"{g(r.expected)} ({r.source}), |error| {g(r.abs_error)}, tolerance {tol}{note}")


def message_failure(kind: str):
    """The line of a failed row whose message says it all: ``FAIL kind case metric [engine]: message``."""
    return lambda r: f"{r.status.upper()} {kind} {r.case} {r.metric} [{r.engine}]: {r.message}"


def failures(rows: list, heading, line=row_failure) -> list[Failure]:
    """The failures among ``rows``: each ``line(row)``, linked to ``heading(row)`` (or to ``heading``, a
    text)."""
    return [Failure(line(r), heading(r) if callable(heading) else heading)
            for r in rows if r.status in FAILING]


class Check:
    """A family of checks (see the module's docstring). ``name``: its module's name; ``priority``: its runs
    enter the pool before those of checks of a lower priority (the longest runs first; the list's order
    otherwise); ``listed``: whether its rows are in the report's table of every check (else only in its
    section and results.csv)."""

    name = ""
    priority = 0
    listed = True

    def makes(self, pattern: str, quick: bool) -> bool:
        """Whether a case this check makes itself (not a case file) matches ``--cases``: then that pattern
        selects something though no case file matches it."""
        return False

    def plan(self, context: Context) -> Planned:
        raise NotImplementedError

    def evaluate(self, planned: Planned, results: Results) -> Found:
        raise NotImplementedError

    def note(self, found: Found, page: Page) -> None:
        """Paragraphs below the verdict (after the case × engine matrix), if any."""

    def section(self, found: Found, page: Page) -> None:
        """Its section of the report, with its plots in ``page.plots``."""

    def tables(self, found: Found) -> dict[str, tuple[list, list]]:
        """Its own CSV files in the report's folder: name -> (head, rows)."""
        return {}

    def update_gold(self, found: Found, header: dict) -> Path | None:
        """With ``--update-gold``: rewrite its gold values from this run; the file written, or None."""
        return None
