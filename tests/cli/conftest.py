"""Shared fixtures of the command-line tests: a working folder holding a user's files, and the check
that a command left no temporary folder behind."""

import pytest


def _no_temp(folder):
    """Assert that no hidden temporary (``.*tmp-*``), probe (``.*probe-*``) or set-aside (``.*old-*``)
    folder of :mod:`cavitypde.io.output` is left anywhere under ``folder``."""
    left = [p.name for pat in (".*tmp-*", ".*probe-*", ".*old-*") for p in folder.rglob(pat)]
    assert not left, left


@pytest.fixture
def no_temp():
    """The check :func:`_no_temp` (``no_temp(folder)``)."""
    return _no_temp


@pytest.fixture
def work(tmp_path, monkeypatch):
    """Work inside tmp_path/work with a user file beside it (``sibling.txt``) and in it (``mine.txt``)."""
    w = tmp_path / "work"
    w.mkdir()
    (w / "mine.txt").write_text("user data")
    (tmp_path / "sibling.txt").write_text("sibling data")
    monkeypatch.chdir(w)
    return w
