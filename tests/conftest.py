"""Shared test configuration: headless plotting, and helpers."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")

import signal

import pytest

# A shell that starts a job in the background (`make test &`, nohup, some CI runners) starts it with
# SIGINT ignored, and Python then never turns Ctrl-C into KeyboardInterrupt.  The interrupt tests
# need the interactive behaviour, in this process and in the subprocesses it starts (an ignored
# signal is inherited across exec, a handler is not), so restore it here.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="session", autouse=True)
def _cavitypde_cache(tmp_path_factory):
    """Bed templates and gmsh meshes of the whole run go into one session folder (built once, shared
    by every test that needs them), never into the user's cache."""
    folder = tmp_path_factory.mktemp("cavitypde-cache")
    old = os.environ.get("CAVITYPDE_CACHE")
    os.environ["CAVITYPDE_CACHE"] = str(folder)
    yield folder
    if old is None:
        os.environ.pop("CAVITYPDE_CACHE", None)
    else:
        os.environ["CAVITYPDE_CACHE"] = old


@pytest.fixture
def bad_input(tmp_path, capsys):
    """Check a CLI call fails as bad input must: exit 2, one stderr line naming ``needle``, nothing written.

    Usage: ``bad_input(argv, needle)``; ``--out`` into a fresh folder under ``tmp_path`` is appended.
    """
    from cavitypde.cli.main import main

    def check(argv, needle):
        out = tmp_path / "bad"
        assert main(list(argv) + ["--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err, err
        assert not out.exists() and not any(tmp_path.iterdir())

    return check
