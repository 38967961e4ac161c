"""The core's public API is closed: the adapters (reference/) and the harness (validation/) import only the
names ``edem/__init__.py`` exports, every exported name resolves, and the installed packages are the
project's folders (``edem_reference`` is reference/, ``edem_validation`` is validation/), each listed in
pyproject.toml so that a non-editable install holds them all. Engine names renamed before still answer
with a message naming the new name."""

import ast
import importlib.util
import tomllib

import pytest

import edem
from edem import UsageError, parse_engine
from edem.cli import main
from tests.conftest import CASES, ROOT

FOLDERS = {"edem": "edem", "edem_reference": "reference", "edem_validation": "validation"}
"""Installed package → the folder it is."""
ABOVE_THE_CORE = sorted((ROOT / "reference").rglob("*.py")) + sorted((ROOT / "validation").rglob("*.py"))


def edem_imports(path):
    """(line, module, names) of every absolute import of ``edem`` or one of its modules in ``path``."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.partition(".")[0] == "edem":
                    yield node.lineno, alias.name, ()
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module.partition(".")[0] == "edem":
            yield node.lineno, node.module, tuple(alias.name for alias in node.names)


@pytest.mark.parametrize("path", ABOVE_THE_CORE, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_adapters_and_the_harness_import_only_the_public_api(path):
    wrong = [(line, module, names) for line, module, names in edem_imports(path)
             if module != "edem" or not set(names) <= set(edem.__all__)]
    print(path.relative_to(ROOT), wrong)
    assert not wrong, f"{path.relative_to(ROOT)} imports what edem/__init__.py does not export: {wrong}"


def test_every_public_name_resolves_and_nothing_else_does():
    for name in edem.__all__:
        assert getattr(edem, name) is not None, name
    assert edem.run.__name__ == "run_compiled"  # the core's run is its compiled path's
    with pytest.raises(AttributeError):
        edem.nothing_of_that_name  # noqa: B018
    assert sorted(dir(edem)) == sorted(edem.__all__)


def test_what_type_checkers_see_is_the_public_api():
    """The ``if TYPE_CHECKING:`` imports of edem/__init__.py (what an editor follows) name exactly the
    exported names."""
    tree = ast.parse((ROOT / "edem" / "__init__.py").read_text())
    (block,) = [n for n in tree.body
                if isinstance(n, ast.If) and getattr(n.test, "id", "") == "TYPE_CHECKING"]
    seen = {alias.asname or alias.name for node in block.body for alias in node.names}
    assert seen == set(edem.__all__) - {"__version__"}


@pytest.mark.parametrize("package", sorted(FOLDERS))
def test_an_installed_package_is_its_folder(package):
    """An import of ``edem_validation.checks.silo`` is validation/checks/silo/ (as docs/architecture.md
    says); found without importing it (the harness's dependencies need not be installed)."""
    origin = importlib.util.find_spec(package).origin
    print(package, origin)
    assert (ROOT / FOLDERS[package] / "__init__.py").samefile(origin)


def test_pyproject_lists_every_package():
    """``[tool.setuptools] packages`` holds every folder with an ``__init__.py`` under edem/, reference/
    and validation/ (a sub-package missing from it is missing from a wheel), and ``package-dir`` maps the
    installed names to the folders."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = set()
    for package, folder in FOLDERS.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            found.add(".".join((package, *init.parent.relative_to(ROOT / folder).parts)))
    assert set(config["packages"]) == found
    assert config["package-dir"] == {k: v for k, v in FOLDERS.items() if k != v}


def test_the_old_name_of_the_readable_engine_names_the_new_one(capsys, tmp_path):
    """``edem-reference`` is now ``edem-readable``: a spec naming it is a usage error (exit status 2) that
    says so."""
    renamed = "'edem-reference' was renamed: the engine is now called 'edem-readable'"
    with pytest.raises(UsageError, match=renamed):
        parse_engine("edem-reference:4")
    assert main(["run", str(CASES[0]), "--engine", "edem-reference", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    print(err)
    assert "edem-readable" in err and not (tmp_path / "out").exists()
