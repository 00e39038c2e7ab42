"""Exit status and stderr of every failure class: one line, never a traceback (``cavitypde.cli.main``)."""

import os
import signal
import subprocess
import sys

import pytest

import cavitypde.cli.cases as cases_cmd
from cavitypde import progress
from cavitypde.cli.main import main
import cavitypde.cli.main as main_module
from cavitypde.errors import SolverFailure


def _raise(exc):
    def run(name, args):
        raise exc
    return run


@pytest.mark.parametrize("exc, code, needle", [
    (ZeroDivisionError("float division by zero"), 3, "internal error: ZeroDivisionError: float division by zero (please report"),
    (KeyError("x"), 3, "internal error: KeyError"),
    (SolverFailure("ring failed at t = 1 s"), 3, "solver failure: ring failed at t = 1 s"),
    (OverflowError("(34, 'Numerical result out of range')"), 3, "numerical failure: OverflowError"),
    (FloatingPointError("overflow encountered"), 3, "numerical failure: FloatingPointError"),
    (MemoryError(), 2, "out of memory"),
    (KeyboardInterrupt(), 130, "interrupted"),
])
def test_exception_classes(monkeypatch, capsys, exc, code, needle):
    monkeypatch.delenv("CAVITYPDE_DEBUG", raising=False)
    monkeypatch.setattr(cases_cmd, "run", _raise(exc))
    assert main(["cases"]) == code
    err = capsys.readouterr().err
    assert err.startswith("cavitypde cases: ") and needle in err and err.count("\n") == 1, err


def test_debug_env_shows_traceback(monkeypatch, capsys):
    monkeypatch.setenv("CAVITYPDE_DEBUG", "1")
    monkeypatch.setattr(cases_cmd, "run", _raise(ValueError("bad thing")))
    assert main(["cases"]) == 3
    err = capsys.readouterr().err
    assert "Traceback" in err and err.rstrip().endswith("CAVITYPDE_DEBUG=1 shows the traceback)")


def test_broken_pipe_is_success(tmp_path):
    """``cavitypde keys | head -1``: stdout closed early, status 0, nothing on stderr."""
    proc = subprocess.Popen([sys.executable, "-m", "cavitypde.cli.main", "keys"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=tmp_path)
    proc.stdout.readline()
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 0 and err == "", err


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_signal_while_loading(monkeypatch, capsys, sig, code, word):
    """A signal before the parser exists still names the command and gives one line."""
    import cavitypde.cli.main as m

    def slow_build():
        signal.raise_signal(sig)
        raise AssertionError("not reached")

    monkeypatch.setattr(m, "build_parser", slow_build)
    assert m.main(["run", "S1"]) == code
    assert capsys.readouterr().err == f"cavitypde run: {word}\n"


def test_quiet_silences_progress_and_is_restored(monkeypatch, capsys):
    seen = []
    monkeypatch.setattr(cases_cmd, "run", lambda name, args: seen.append(progress.is_quiet()) or 0)
    assert main(["--quiet", "cases"]) == 0
    assert main(["cases", "-q"]) == 0
    assert main(["cases"]) == 0
    assert seen == [True, True, False] and not progress.is_quiet()


def _start_long_run(tmp_path, out):
    """A long run (the transient FiPy coupling) whose progress lines go to stderr (not a terminal)."""
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("CAVITYPDE_DEBUG", None)
    return subprocess.Popen([sys.executable, "-m", "cavitypde.cli.main", "run", "S1", "--set", "leak=transient",
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=tmp_path, env=env)


def test_signals_during_run(tmp_path):
    """Ctrl-C (SIGINT) and SIGTERM during a long run (the transient FiPy coupling, about a minute; both
    runs at once to share the wait): one line, status 130 / 143, no traceback, no temporary folder,
    the user's files intact."""
    runs = {}
    for sig, code, word in ((signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")):
        d = tmp_path / word
        d.mkdir()
        (d / "mine.txt").write_text("user data")
        runs[sig] = (d, code, word, _start_long_run(d, d / "res"))
    first = {}
    for sig, (d, code, word, proc) in runs.items():
        first[sig] = proc.stderr.readline()  # the first progress line: imports done, the solver is running
        assert first[sig].startswith("S1 "), first[sig]
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(sig)
    for sig, (d, code, word, proc) in runs.items():
        stdout, stderr = proc.communicate(timeout=60)
        stderr = first[sig] + stderr
        assert proc.returncode == code, stderr
        assert "Traceback" not in stderr, stderr
        lines = stderr.splitlines()
        assert lines[-1] == f"cavitypde run: {word}", stderr
        assert all(ln.startswith("S1 ") for ln in lines[:-1]), stderr  # progress lines, then one error line
        assert sorted(p.name for p in d.iterdir()) == ["mine.txt"]
        assert (d / "mine.txt").read_text() == "user data"


@pytest.mark.parametrize("sig, code, word", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")])
def test_signal_swallowed_by_a_library_still_ends_as_the_signal(monkeypatch, capsys, sig, code, word):
    """FiPy catches the exception a signal raises in its lazy evaluation and fails later with an
    IndexError (seen once in 20 SIGTERMs of a transient run): the command still ends as the signal."""
    def library_that_swallows(name, args):
        try:
            os.kill(os.getpid(), sig)
            for _ in range(10**6):  # the handler raises at the next bytecode
                pass
        except BaseException:  # noqa: BLE001 - what the library does
            pass
        raise IndexError("too many indices for array: array is 0-dimensional, but 1 were indexed")

    monkeypatch.setattr(cases_cmd, "run", library_that_swallows)
    assert main(["cases"]) == code
    err = capsys.readouterr().err
    assert err == f"cavitypde cases: {word}\n", err
    assert signal.getsignal(signal.SIGTERM) is not main_module._raise_terminated
