"""Layering: the core imports nothing above it (the adapters in reference/, the harness in validation/, the
tests), and the core's tests import nothing but the core and their own helpers, so that tests/core/ runs
where only `pip install -e .` (numpy, scipy, numba) and pytest with hypothesis are installed
(scripts/test-core.sh, in CI)."""

import ast
from pathlib import Path

import pytest

from tests.conftest import ROOT

ABOVE = {"reference", "validation", "edem_reference", "edem_validation"}
"""The adapters' and the harness's packages and folders."""
NOT_CORE = {"pymunk", "matplotlib", "tqdm", "dask", "yade"}
"""What the extras and Debian's packages bring, and the core does not depend on."""


def imported(path: Path):
    """(line, top-level module) of every absolute import in ``path``; a module imported with ``from tests``
    as its dotted name (``tests.core.oracle``)."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from ((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and not node.level:
            yield node.lineno, node.module


@pytest.mark.parametrize("path", sorted((ROOT / "edem").glob("*.py")), ids=lambda p: p.name)
def test_the_core_imports_nothing_above_it(path):
    found = [(line, m) for line, m in imported(path) if m.partition(".")[0] in ABOVE | NOT_CORE | {"tests"}]
    print(path.name, found)
    assert not found


CORE_TESTS = sorted((ROOT / "tests" / "core").glob("*.py")) + [ROOT / "tests" / "conftest.py"]


@pytest.mark.parametrize("path", CORE_TESTS, ids=lambda p: p.name)
def test_the_core_tests_import_only_the_core(path):
    """Including imports inside functions: a core test that needs an adapter or the harness belongs in
    tests/engines/ or tests/harness/."""
    found = [(line, m) for line, m in imported(path)
             if m.partition(".")[0] in ABOVE | NOT_CORE
             or (m.startswith("tests.") and not m.startswith(("tests.core", "tests.conftest")))]
    print(path.relative_to(ROOT), found)
    assert not found
