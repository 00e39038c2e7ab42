"""``--out`` never loses a user's file: refused targets, replacement only by a complete folder, cleanup.

Each test here failed before :mod:`cavitypde.io.output` was rewritten (``atomic_dir`` called ``rmtree``
on whatever ``--out`` named and replaced an existing folder silently).
"""

import json
import os
import stat

import pytest

from cavitypde.cli.main import main
from cavitypde.errors import CavityInputError
from cavitypde.io import output
from cavitypde.io.output import atomic_dir, check_out, merge_entries


def _one_line_error(capsys, needle):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("target, needle", [
    (".", "'.' or '..'"), ("..", "'.' or '..'"), ("", "empty"), ("./", "'.' or '..'"), ("sub/..", "'.' or '..'"),
    ("sub/.", "'.' or '..'"),
])
def test_dot_targets_refused_before_computing(work, capsys, target, needle):
    assert main(["run", "S1", "--out", target, "--overwrite"]) == 2
    _one_line_error(capsys, needle)
    assert (work / "mine.txt").read_text() == "user data"
    assert (work.parent / "sibling.txt").read_text() == "sibling data"
    assert sorted(p.name for p in work.iterdir()) == ["mine.txt"]


def test_ancestor_of_working_folder_refused(work, capsys):
    assert main(["run", "S1", "--out", str(work.parent), "--overwrite"]) == 2
    _one_line_error(capsys, "ancestor")
    assert main(["run", "S1", "--out", str(work), "--overwrite"]) == 2
    _one_line_error(capsys, "working folder")
    assert (work / "mine.txt").read_text() == "user data"


def test_existing_nonempty_folder_refused_without_overwrite(work, capsys):
    d = work / "res"
    d.mkdir()
    (d / "keep.txt").write_text("keep")
    assert main(["run", "S1", "--out", "res"]) == 2
    _one_line_error(capsys, "--overwrite")
    assert sorted(p.name for p in d.iterdir()) == ["keep.txt"]


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "two-renames"])
def test_overwrite_replaces_only_when_complete(work, capsys, monkeypatch, exchange, no_temp):
    d = work / "res"
    d.mkdir()
    (d / "keep.txt").write_text("old run")
    real, used = output._exchange, []
    monkeypatch.setattr(output, "_exchange", lambda a, b: used.append(1) or (real(a, b) if exchange else False))
    assert main(["-q", "run", "S1", "--out", "res", "--overwrite", "--t-end", "0.05"]) == 0
    assert sorted(p.name for p in d.iterdir()) == ["summary.json", "timeseries.csv"]
    assert used == [1]
    no_temp(work)


def test_empty_existing_folder_accepted(work):
    (work / "empty").mkdir()
    assert main(["run", "S1", "--out", "empty", "--t-end", "0.05"]) == 0
    assert (work / "empty" / "summary.json").is_file()


def test_existing_file_refused(work, capsys):
    assert main(["run", "S1", "--out", "mine.txt", "--overwrite"]) == 2
    _one_line_error(capsys, "existing file")
    assert (work / "mine.txt").read_text() == "user data"


def test_symlink_refused(work, capsys):
    (work / "real").mkdir()
    (work / "real" / "x.txt").write_text("x")
    (work / "link").symlink_to(work / "real")
    assert main(["run", "S1", "--out", "link", "--overwrite"]) == 2
    _one_line_error(capsys, "symbolic link")
    assert (work / "real" / "x.txt").read_text() == "x"


def test_parent_is_a_file_refused(work, capsys):
    assert main(["run", "S1", "--out", "mine.txt/sub"]) == 2
    _one_line_error(capsys, "is a file")


def test_unwritable_parent_refused(work, capsys, monkeypatch):
    # we may run as root (who can write anywhere), so the permission answer is simulated
    real = os.access
    monkeypatch.setattr(output.os, "access", lambda p, mode: False if str(p) == str(work) else real(p, mode))
    assert main(["run", "S1", "--out", "new/deeper"]) == 2
    _one_line_error(capsys, "not writable")
    assert not (work / "new").exists()


def test_nested_new_folder_gets_the_umask(work):
    old = os.umask(0o022)
    try:
        assert main(["run", "S1", "--out", "a/b/c", "--t-end", "0.05"]) == 0
    finally:
        os.umask(old)
    for d in ("a", "a/b", "a/b/c"):
        assert stat.S_IMODE((work / d).stat().st_mode) == 0o755, d


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "two-renames"])
def test_crash_mid_write_keeps_old_folder(work, capsys, monkeypatch, exchange, no_temp):
    """A writer that raises half-way (an internal error, exit 3): the old folder is intact, no temp left."""
    d = work / "res"
    d.mkdir()
    (d / "keep.txt").write_text("old run")
    import cavitypde.cli.run as run_mod

    real = run_mod.write_json

    def boom(path, data):
        real(path, data)
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(run_mod, "write_json", boom)
    if not exchange:
        monkeypatch.setattr(output, "_exchange", lambda a, b: False)
    assert main(["-q", "run", "S1", "--out", "res", "--overwrite", "--t-end", "0.05"]) == 3
    _one_line_error(capsys, "internal error: RuntimeError: disk on fire")
    assert sorted(p.name for p in d.iterdir()) == ["keep.txt"]
    no_temp(work)


def test_interrupt_mid_write_keeps_old_folder(work, capsys, monkeypatch, no_temp):
    d = work / "res"
    d.mkdir()
    (d / "keep.txt").write_text("old run")
    import cavitypde.cli.run as run_mod

    def interrupted(path, data):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_mod, "write_json", interrupted)
    assert main(["-q", "run", "S1", "--out", "res", "--overwrite", "--t-end", "0.05"]) == 130
    assert capsys.readouterr().err == "cavitypde run: interrupted\n"
    assert sorted(p.name for p in d.iterdir()) == ["keep.txt"]
    no_temp(work)


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "two-renames"])
def test_swap_failure_puts_old_back(tmp_path, monkeypatch, exchange):
    """The second rename of the swap fails: the old folder is back under its name, the temp removed."""
    d = tmp_path / "res"
    d.mkdir()
    (d / "keep.txt").write_text("old")
    real = os.rename
    calls = []

    def flaky(a, b):
        calls.append((str(a), str(b)))
        if len(calls) == 2:
            raise OSError(5, "I/O error")
        real(a, b)

    monkeypatch.setattr(output, "_exchange", (lambda a, b: (_ for _ in ()).throw(OSError(5, "I/O error")))
                        if exchange else (lambda a, b: False))
    monkeypatch.setattr(output.os, "rename", flaky)
    with pytest.raises(OSError):
        with atomic_dir(d, overwrite=True) as tmp:
            (tmp / "new.txt").write_text("new")
    assert sorted(p.name for p in d.iterdir()) == ["keep.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_someone_fills_the_folder_meanwhile(tmp_path):
    d = tmp_path / "res"
    with pytest.raises(CavityInputError, match="filled by someone else"):
        with atomic_dir(d) as tmp:
            (tmp / "ours.txt").write_text("ours")
            d.mkdir()
            (d / "theirs.txt").write_text("theirs")
    assert sorted(p.name for p in d.iterdir()) == ["theirs.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_check_out_returns_path_and_accepts_new(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert str(check_out("new/folder")) == "new/folder"
    assert not (tmp_path / "new").exists()  # checking creates nothing


def test_merge_replaces_only_own_entries(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("user")
    with merge_entries(out, ["a", "b.txt"]) as tmp:
        (tmp / "a").mkdir()
        (tmp / "a" / "one.txt").write_text("1")
        (tmp / "b.txt").write_text("b1")
    assert json.loads((out / ".cavitypde-demo.json").read_text())["entries"] == ["a", "b.txt"]
    with merge_entries(out, ["a", "b.txt"]) as tmp:  # second run: replaces its own, no flag
        (tmp / "a").mkdir()
        (tmp / "a" / "two.txt").write_text("2")
        (tmp / "b.txt").write_text("b2")
    assert sorted(p.name for p in (out / "a").iterdir()) == ["two.txt"]
    assert (out / "b.txt").read_text() == "b2" and (out / "notes.txt").read_text() == "user"
    assert sorted(p.name for p in out.iterdir()) == [".cavitypde-demo.json", "a", "b.txt", "notes.txt"]


def test_merge_refuses_foreign_entry_up_front(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a").mkdir()
    (out / "a" / "user.txt").write_text("user")
    ran = []
    with pytest.raises(CavityInputError, match="not written by this command"):
        with merge_entries(out, ["a"]):
            ran.append(1)
    assert not ran and (out / "a" / "user.txt").read_text() == "user"
    assert sorted(p.name for p in out.iterdir()) == ["a"]


def test_merge_interrupted_leaves_previous_output(tmp_path):
    out = tmp_path / "out"
    with merge_entries(out, ["a"]) as tmp:
        (tmp / "a").write_text("first")
    with pytest.raises(KeyboardInterrupt):
        with merge_entries(out, ["a"]) as tmp:
            (tmp / "a").write_text("second")
            raise KeyboardInterrupt
    assert (out / "a").read_text() == "first"
    assert sorted(p.name for p in out.iterdir()) == [".cavitypde-demo.json", "a"]


def test_unusable_and_uninspectable_paths(tmp_path, monkeypatch):
    with pytest.raises(CavityInputError, match="not a usable path"):
        check_out("a\x00b")
    import pathlib

    def denied(self):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(pathlib.Path, "is_symlink", denied)
    with pytest.raises(CavityInputError, match="cannot be inspected: Permission denied"):
        check_out(tmp_path / "x")
