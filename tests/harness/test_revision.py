"""The revision a report records: the commit, and whether inputs (not ``reports/``) have changed."""

import shutil
import subprocess

import pytest

from edem_validation import revision


@pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")
def test_changes_under_reports_do_not_mark_the_tree_dirty(tmp_path, monkeypatch):
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q", str(tmp_path)], check=True)
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / "results.csv").write_text("a\n")
    (tmp_path / "case.toml").write_text("x = 1\n")
    subprocess.run([*git, "add", "."], cwd=tmp_path, check=True)
    subprocess.run([*git, "commit", "-q", "-m", "m"], cwd=tmp_path, check=True)
    monkeypatch.setattr(revision, "ROOT", tmp_path)
    assert revision.revision()["uncommitted_changes"] is False
    (tmp_path / "reports" / "results.csv").write_text("b\n")
    (tmp_path / "reports" / "new.md").write_text("n\n")
    print(revision.revision())
    assert revision.revision()["uncommitted_changes"] is False
    (tmp_path / "case.toml").write_text("x = 2\n")
    print(revision.revision())
    assert revision.revision()["uncommitted_changes"] is True
