"""The checks as plugins (validation/checks/): ``edem validate`` and its report name no check, every
registered check has the interface, and a check registered from outside (the worked example of
docs/architecture.md, run as that page writes it) gets its rows into results.csv, its section, its matrix line
and its plot into the report, and fails the run when its check fails."""

from __future__ import annotations

import ast
import csv
import re
import types
from pathlib import Path

import pytest

from edem.cli import main as edem
from edem_validation import checks
from edem_validation.check import Check

ROOT = Path(__file__).resolve().parents[2]
GENERIC = ("command.py", "report.py")
"""The loops over the checks, which name none of them."""


def _names_in(path: Path) -> set[str]:
    """Every identifier, attribute, string and imported module or name in ``path``'s code."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Name):
            out.add(node.id)
        elif isinstance(node, ast.Attribute):
            out.add(node.attr)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            out |= set(re.findall(r"\w+", node.value))
        elif isinstance(node, ast.ImportFrom):
            out |= {node.module or ""} | {a.name for a in node.names}
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
    return out


@pytest.mark.parametrize("module", GENERIC)
def test_the_command_and_the_report_name_no_check(module):
    used = _names_in(ROOT / "validation" / module)
    named = {check.name for check in checks.CHECKS} & used
    from_checks = {n for n in used if n.startswith("checks.")}
    print(module, sorted(used & {"checks", "CHECKS"}), named, from_checks)
    assert not named and not from_checks


def test_every_registered_check_has_the_interface():
    """One check per name in NAMES, named as its module, planning and evaluating."""
    assert [c.name for c in checks.CHECKS] == list(checks.NAMES)
    for check in checks.CHECKS:
        assert isinstance(check, Check)
        assert type(check).plan is not Check.plan and type(check).evaluate is not Check.evaluate, check.name


def _example() -> types.ModuleType:
    """The worked example of docs/architecture.md, as a module of its own; and its registration line there
    must be today's NAMES with its name added after the case tables'."""
    page = (ROOT / "docs" / "architecture.md").read_text()
    code = re.search(r"<!-- the example check: validation/checks/energy.py -->\n```python\n(.*?)```", page,
                     re.S).group(1)
    module = types.ModuleType("edem_validation.checks.energy")
    exec(compile(code, "docs/architecture.md", "exec"), module.__dict__)
    line = re.search(r"```python\n(NAMES = .*?)\n```", page, re.S).group(1)
    names = list(checks.NAMES)
    names.insert(names.index("case_tables") + 1, module.CHECK.name)
    assert ast.literal_eval(line.split("=", 1)[1].strip()) == tuple(names)
    return module


def _registered(monkeypatch, module):
    registry = list(checks.CHECKS)
    registry.insert(list(checks.NAMES).index("case_tables") + 1, module.CHECK)
    monkeypatch.setattr(checks, "CHECKS", tuple(registry))


ARGS = ["validate", "--cases", "collide_headon", "--engines", "edem,analytic", "--workers", "1"]


def test_a_registered_check_gets_its_rows_section_and_plot(tmp_path, monkeypatch, capsys):
    example = _example()
    _registered(monkeypatch, example)
    out = tmp_path / "report"
    assert edem([*ARGS, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    print(printed)
    assert "1 energy balances" in printed
    with open(out / "results.csv") as fh:
        rows = [r for r in csv.DictReader(fh) if r["source"].startswith("loss ≥")]
    print(rows)
    assert {(r["case"], r["metric"], r["engine"], r["status"]) for r in rows} == {
        ("collide_headon", "collision_energy_loss", e, "pass") for e in ("edem", "analytic")}
    text = (out / "index.md").read_text()
    heading = example.HEADING
    assert f"## {heading}" in text  # its section
    assert f"[{heading}](#energy-no-contact-creates-it)" in text.split("## Contents")[0]  # its matrix line
    assert text.index("## Cases") < text.index(f"## {heading}") < text.index("## Accuracy–cost frontier")
    assert "![first-contact energy loss](plots/energy.png)" in text
    assert (out / "plots" / "energy.png").stat().st_size > 0
    assert "| collide_headon | collision_energy_loss | 1 | edem |" in text.split("## All results")[1]


def test_a_registered_check_that_fails_fails_the_run(tmp_path, monkeypatch, capsys):
    example = _example()
    example.SLACK = -1.0  # a loss of at least 1: no collision of this case takes all its energy
    _registered(monkeypatch, example)
    assert edem([*ARGS, "--out", str(tmp_path / "report")]) == 1
    err = capsys.readouterr().err
    print(err)
    assert "FAIL collide_headon collision_energy_loss [edem]: value " in err
    text = (tmp_path / "report" / "index.md").read_text()
    assert "FAILS" in text and "(#energy-no-contact-creates-it)" in text.split("## Contents")[0]
