"""Hostile-input audit of the merged command line (issue 8): each test here failed before its fix.

Found by trying every ``--out`` class and edge numbers against every subcommand:

* ``leakoff``, ``leakoff-map``, ``leakoff-audit``, ``leakoff2d`` and ``verify`` checked ``--out`` only
  after the computation (minutes of work thrown away on a typo) and had no ``--overwrite``;
* ``leakoff --out ''`` and ``leakoff2d --out ''`` were silently ignored (exit 0, nothing written), and
  ``compare``/``calibrate --out ''`` wrote to the default folder instead;
* an ``--out`` under a parent that cannot hold a folder although ``os.access`` says yes (``/proc``, a
  read-only mount, anything for root) ended in ``internal error: FileNotFoundError`` (exit 3) after the
  computation.
"""

import errno
import os

import pytest

from cavitypde.cli.main import main
from cavitypde.errors import CavityInputError
from cavitypde.io import output

LEAK = ["leakoff", "--R", "0.01", "--Rm", "0.05", "--P", "2e5", "--d-p", "1e-4", "--cells", "20"]
L2D = ["leakoff2d", "--circle", "0.01,0.05", "--P", "2e5", "--d-p", "1e-4", "--resolution", "8"]
MAP = ["leakoff-map", "--n-P", "2", "--n-ratio", "2", "--n-dp", "2", "--method", "exact", "--workers", "1"]
AUDIT = ["leakoff-audit", "S1"]
VERIFY = ["verify", "sod-x"]

#: command line -> (module, attribute) of the computation, replaced by a trap: reaching it is exit 3
COMPUTE = {
    "leakoff": (LEAK, "cavitypde.porous.report", "leakoff_report"),
    "leakoff2d": (L2D, "cavitypde.porous.leakoff2d", "raw"),
    "leakoff-map": (MAP, "cavitypde.porous.leakmap", "compute_map"),
    "leakoff-audit": (AUDIT, "cavitypde.porous.leakmap", "audit"),
    "verify": (VERIFY, "cavitypde.verify", "run"),
}


def _trap(*a, **kw):
    raise AssertionError("computed before --out was checked")


def _one_line(capsys, needle):
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "error" in ln or "Traceback" in ln]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("cmd", sorted(COMPUTE))
@pytest.mark.parametrize("kind, needle", [
    ("nonempty", "not empty"), ("file", "existing file"), ("dot", "'.' or '..'"), ("symlink", "symbolic link"),
])
def test_out_checked_before_computing(work, capsys, monkeypatch, cmd, kind, needle, no_temp):
    argv, mod, attr = COMPUTE[cmd]
    monkeypatch.setattr(__import__(mod, fromlist=[attr]), attr, _trap)
    (work / "res").mkdir()
    (work / "res" / "keep.txt").write_text("user result")
    target = {"nonempty": "res", "file": "mine.txt", "dot": ".", "symlink": "link"}[kind]
    if kind == "symlink":
        os.symlink(work / "res", work / "link")
    assert main(argv + ["--out", target]) == 2
    _one_line(capsys, needle)
    assert (work / "res" / "keep.txt").read_text() == "user result"
    assert (work / "mine.txt").read_text() == "user data"
    no_temp(work)


@pytest.mark.parametrize("cmd", ["leakoff", "leakoff2d", "compare", "calibrate", "leakoff-audit", "verify"])
def test_empty_out_refused_not_ignored(work, capsys, monkeypatch, cmd):
    if cmd in COMPUTE:
        argv, mod, attr = COMPUTE[cmd]
        monkeypatch.setattr(__import__(mod, fromlist=[attr]), attr, _trap)
    else:
        argv = [cmd]
    assert main(argv + ["--out", ""]) == 2
    _one_line(capsys, "empty")
    assert sorted(p.name for p in work.iterdir()) == ["mine.txt"]


@pytest.mark.parametrize("cmd", ["run", "leakoff", "leakoff-map"])
def test_parent_that_cannot_hold_a_folder(work, capsys, monkeypatch, cmd):
    """/proc accepts os.access(W_OK) for root but refuses mkdir: exit 2 before the work, not exit 3 after."""
    argv = {"run": ["run", "S1", "--t-end", "0.05"], "leakoff": LEAK, "leakoff-map": MAP}[cmd]
    assert main(argv + ["--out", "/proc/cavitypde-audit/x"]) == 2
    _one_line(capsys, "--out '/proc/cavitypde-audit/x'")


def test_probe_sees_read_only_file_system(work, monkeypatch):
    def refuse(*a, **kw):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(output.tempfile, "mkdtemp", refuse)
    with pytest.raises(CavityInputError, match="Read-only file system") as info:
        output.check_out("new")
    assert "\n" not in str(info.value)
    assert not (work / "new").exists()


def test_tmp_creation_failure_is_input_error(work, monkeypatch, no_temp):
    """A parent that changes between the check and the install: one line, not an internal error."""
    calls = []
    real = output.tempfile.mkdtemp

    def second_refuses(*a, **kw):
        calls.append(1)
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(*a, **kw)

    monkeypatch.setattr(output.tempfile, "mkdtemp", second_refuses)
    with pytest.raises(CavityInputError, match="No space left"):
        with output.atomic_dir("new"):
            pass
    no_temp(work)


def test_leakoff_overwrite_replaces_only_when_complete(work, capsys, no_temp):
    (work / "res").mkdir()
    (work / "res" / "old.txt").write_text("old")
    assert main(LEAK + ["--out", "res", "--overwrite"]) == 0
    assert sorted(p.name for p in (work / "res").iterdir()) == ["leakoff.json", "ring.vtu"]
    no_temp(work)
    assert main(LEAK + ["--out", "res"]) == 2  # and without the flag a second run is refused
    _one_line(capsys, "not empty")


@pytest.mark.parametrize("cmd", ["leakoff-audit", "leakoff2d", "verify", "leakoff-map"])
def test_overwrite_flag_exists(cmd):
    """Before, ``--overwrite`` was an unrecognised argument of these commands (usage error)."""
    from cavitypde.cli.main import build_parser

    parser, _ = build_parser()
    argv = {"leakoff-audit": AUDIT, "leakoff2d": L2D, "verify": VERIFY, "leakoff-map": MAP}[cmd]
    assert parser.parse_args(argv + ["--out", "x", "--overwrite"]).overwrite is True


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_demo_merge_interrupted_leaves_no_new_folder(work, exc):
    """``demo --out NEW`` interrupted by Ctrl-C left an empty NEW folder behind."""
    with pytest.raises(exc):
        with output.merge_entries("new", ["a.txt"]) as tmp:
            (tmp / "a.txt").write_text("half")
            raise exc()
    assert sorted(p.name for p in work.iterdir()) == ["mine.txt"]


def test_demo_merge_interrupted_keeps_existing_folder(work):
    (work / "res").mkdir()
    (work / "res" / "keep.txt").write_text("user")
    with pytest.raises(KeyboardInterrupt):
        with output.merge_entries("res", ["a.txt"]) as tmp:
            raise KeyboardInterrupt()
    assert sorted(p.name for p in (work / "res").iterdir()) == ["keep.txt"]


LEAK_MEDIUM = ["leakoff", "--R", "0.01", "--Rm", "0.05", "--P", "2e5", "--d-p", "1e-4", "--cells", "20"]


@pytest.mark.parametrize("flag", ["--R", "--d-p", "--alpha-g", "--P0", "--rho-g0", "--mu", "--P"])
def test_leakoff_tiny_inputs_refused(work, capsys, monkeypatch, flag):
    """1e-300 for these passed the check and ended in ZeroDivisionError, 'Factor is exactly singular'
    or an overflow (exit 3, RuntimeWarning source lines on stderr)."""
    monkeypatch.setattr(__import__("cavitypde.porous.report", fromlist=["x"]), "leakoff_report", _trap)
    argv = list(LEAK_MEDIUM)
    if flag in argv:
        argv[argv.index(flag) + 1] = "1e-300"
    else:
        argv += [flag, "1e-300"]
    assert main(argv) == 2
    _one_line(capsys, f"{flag} = 1e-300 is out of range")


@pytest.mark.parametrize("flag, lo", [("--R", "1e-9"), ("--alpha-g", "1e-6"), ("--P0", "1e-3"), ("--rho-g0", "1e-9")])
def test_leakoff_lower_bounds_run(work, capsys, flag, lo):
    """The smallest accepted value computes (exit 0), so the bound is not tighter than it needs to be
    for the solver to survive; leak-off flux finite and positive for P > P0."""
    import json

    argv = list(LEAK_MEDIUM)
    if flag in argv:
        argv[argv.index(flag) + 1] = lo
    else:
        argv += [flag, lo]
    assert main(argv + ["--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["status"] == 0 and rep["u_resolved_m_s"] is not None and rep["u_resolved_m_s"] > 0


def test_numerical_warnings_are_one_line(work, capsys):
    """``run --set P0=1e300`` printed numpy RuntimeWarning source lines before its error line."""
    assert main(["-q", "run", "S1", "--t-end", "0.05", "--set", "P0=1e300", "--out", "w"]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "RuntimeWarning" not in err and "solver failure" in err, err


def test_numerical_warning_note_on_success(work, capsys, monkeypatch):
    import warnings

    import cavitypde.cli.cases as cases_cmd

    def noisy(name, args):
        warnings.warn("overflow encountered in multiply", RuntimeWarning)
        warnings.warn("overflow encountered in multiply", RuntimeWarning)
        return 0

    monkeypatch.delenv("CAVITYPDE_DEBUG", raising=False)
    monkeypatch.setattr(cases_cmd, "run", noisy)
    assert main(["cases"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "note: " in err and "overflow encountered" in err, err


@pytest.mark.parametrize("workers", ["0", "-1", "65", "100000000"])
def test_leakoff_map_workers_bounded(work, capsys, monkeypatch, workers):
    """``--workers 100000000`` started processes until the time-out (a fork bomb)."""
    monkeypatch.setattr(__import__("cavitypde.porous.leakmap", fromlist=["x"]), "compute_map", _trap)
    assert main(MAP[:-2] + ["--workers", workers, "--out", "m"]) == 2
    _one_line(capsys, "workers")


@pytest.mark.parametrize("rm", ["1e-300", "0", "nan", "1e300"])
def test_leakoff_map_rm_bounded(work, capsys, monkeypatch, rm):
    """``leakoff-map --Rm 1e-300`` passed and ended in a NaN Newton failure (exit 3)."""
    monkeypatch.setattr(__import__("cavitypde.porous.leakmap", fromlist=["x"]), "compute_map", _trap)
    assert main(MAP + ["--Rm", rm, "--out", "m"]) == 2
    _one_line(capsys, "--Rm")


@pytest.fixture(scope="module")
def ring_vtu(tmp_path_factory):
    from cavitypde.io.vtk_porous import write_ring_vtu
    from cavitypde.porous.problem import default_solver
    from cavitypde.porous.report import leakoff_report

    _, sol = leakoff_report(0.01, 0.05, 2e5, 1e-4, law="darcy", cells=10, solver=default_solver())
    f = tmp_path_factory.mktemp("vtu") / "ring.vtu"
    write_ring_vtu(f, sol)
    return f


@pytest.mark.parametrize("kind, needle", [
    ("proc", "cannot hold"), ("folder", "is a folder"), ("symlink", "symbolic link"), ("exists", "exists"),
    ("empty", "empty"), ("suffix", "accepted a .png path"),
])
def test_show_out_refused_before_render(work, capsys, ring_vtu, kind, needle):
    """``show --out /proc/x/p.png`` and ``--out FOLDER.png --overwrite`` were internal errors (exit 3)
    after rendering; ``--out LINK.png --overwrite`` replaced the link."""
    (work / "d.png").mkdir()
    (work / "p.png").write_text("user png")
    os.symlink(work / "d.png", work / "l.png")
    target = {"proc": "/proc/cavitypde-audit/p.png", "folder": "d.png", "symlink": "l.png", "exists": "p.png",
              "empty": "", "suffix": "p.txt"}[kind]
    extra = [] if kind == "exists" else ["--overwrite"]
    assert main(["show", str(ring_vtu), "--out", target] + extra) == 2
    line = _one_line(capsys, needle)
    assert "not a usable path" not in line
    assert (work / "p.png").read_text() == "user png" and (work / "l.png").is_symlink()
    assert sorted(p.name for p in work.iterdir()) == ["d.png", "l.png", "mine.txt", "p.png"]
