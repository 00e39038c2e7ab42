"""Entry point of the ``cavitypde`` command.

Each subcommand lives in its own module of :mod:`cavitypde.cli` exposing

* ``COMMANDS``: a tuple of ``(name, help)`` pairs it serves,
* ``add_args(name, parser)``: fill the subparser of command ``name``,
* ``run(name, args) -> int``: execute it and return the exit status.

Exit status (every command):

===  =============================================================================================
0    success
1    a verification check failed (``verify``, ``demo``)
2    bad input: one line ``cavitypde CMD: error: ...`` (:class:`~cavitypde.errors.CavityInputError`,
     argparse usage errors, out of memory for the requested sizes)
3    solver failure (what was computed is kept and the message says where), numerical overflow, or an
     internal error (``cavitypde CMD: internal error: Type: message (please report)``; set
     ``CAVITYPDE_DEBUG=1`` for the traceback)
130  interrupted by Ctrl-C (SIGINT): one line ``cavitypde CMD: interrupted``
143  terminated by SIGTERM: one line ``cavitypde CMD: terminated``
===  =============================================================================================

Output folders are never left half-written on any of these paths (see :mod:`cavitypde.io.output`).
A closed stdout (``cavitypde cases | head``) is not an error: status 0.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import traceback
import warnings

from cavitypde.errors import CavityInputError, SolverFailure

#: Modules of cavitypde.cli that provide subcommands (add yours here).
MODULES = (
    "cases",
    "run",
    "demo",
    "verify",
    "experiment",
    "porous",
    "compare",
)

EXIT_OK, EXIT_FAILED_CHECK, EXIT_INPUT, EXIT_SOLVER = 0, 1, 2, 3
EXIT_SIGINT, EXIT_SIGTERM = 130, 143


class Terminated(BaseException):
    """Raised in the main thread by SIGTERM so that every ``finally``/cleanup runs (like Ctrl-C)."""


def _load_modules():
    return [importlib.import_module(f"cavitypde.cli.{m}") for m in MODULES]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit status 2), like every other input error here."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message.splitlines()[0]} (see {self.prog} --help)\n")


def build_parser() -> tuple[argparse.ArgumentParser, dict]:
    parser = _Parser(
        prog="cavitypde",
        description="Gas-driven cavity evolution in granular media (SI units throughout).",
        epilog="exit status: 0 ok, 1 a verification failed, 2 bad input, 3 solver failure (partial results "
               "kept), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM)",
    )
    from cavitypde import __version__

    parser.add_argument("--version", action="version", version=f"cavitypde {__version__}")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress reports on stderr")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    table = {}
    for mod in _load_modules():
        for name, help_ in mod.COMMANDS:
            p = sub.add_parser(name, help=help_, description=help_)
            p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                           help="no progress reports on stderr")
            mod.add_args(name, p)
            table[name] = mod
    return parser, table


#: Signals received while the command ran (a library may catch the exception a signal raises and fail
#: later with another one: the command then still ends as interrupted/terminated, not internal error).
_RECEIVED: list[int] = []


def _raise_terminated(signum, frame):
    _RECEIVED.append(signal.SIGTERM)
    raise Terminated()


def _raise_interrupt(signum, frame):
    _RECEIVED.append(signal.SIGINT)
    raise KeyboardInterrupt()


@contextlib.contextmanager
def _sigterm_raises():
    """SIGTERM -> :class:`Terminated` and SIGINT -> KeyboardInterrupt in the main thread while the
    command runs, both recorded in :data:`_RECEIVED` (handlers restored after)."""
    _RECEIVED.clear()
    try:
        old = signal.signal(signal.SIGTERM, _raise_terminated)
    except (ValueError, OSError):  # not the main thread: leave signals alone
        yield
        return
    old_int = signal.getsignal(signal.SIGINT)
    if old_int is signal.default_int_handler:
        signal.signal(signal.SIGINT, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
        if old_int is signal.default_int_handler:
            signal.signal(signal.SIGINT, old_int)


def _signal_exit(cmd: str, exc: BaseException) -> int | None:
    """Exit status of a command that failed after a signal arrived (one line said), else None: a
    library that swallowed the signal's exception and failed with another still ends as 130/143."""
    chain, e = [], exc
    while e is not None and len(chain) < 20:
        chain.append(e)
        e = e.__context__ or e.__cause__
    if signal.SIGTERM in _RECEIVED or any(isinstance(c, Terminated) for c in chain):
        _say(cmd, "terminated")
        return EXIT_SIGTERM
    if signal.SIGINT in _RECEIVED or any(isinstance(c, KeyboardInterrupt) for c in chain):
        _say(cmd, "interrupted")
        return EXIT_SIGINT
    return None


def _one_line(exc: BaseException) -> str:
    s = str(exc).strip()
    return s.splitlines()[0] if s else type(exc).__name__


def _say(cmd: str, text: str) -> None:
    with contextlib.suppress(Exception):
        print(f"cavitypde {cmd}: {text}" if cmd else f"cavitypde: {text}", file=sys.stderr, flush=True)


def _debug() -> bool:
    return os.environ.get("CAVITYPDE_DEBUG", "") not in ("", "0")


def _command_word(argv) -> str:
    """The command name as typed (for messages before the parser exists), or ''."""
    return next((a for a in (sys.argv[1:] if argv is None else argv) if not a.startswith("-")), "")


def main(argv: list[str] | None = None) -> int:
    with _sigterm_raises():
        try:
            parser, table = build_parser()
            args = parser.parse_args(argv)
        except KeyboardInterrupt:  # Ctrl-C while the modules load
            _say(_command_word(argv), "interrupted")
            return EXIT_SIGINT
        except Terminated:
            _say(_command_word(argv), "terminated")
            return EXIT_SIGTERM
        return _run(table, args)


def _run(table, args) -> int:
    cmd = args.command
    from cavitypde import progress

    was_quiet = progress.is_quiet()
    if getattr(args, "quiet", False):
        progress.set_quiet(True)
    try:
        with _numerical_warnings_counted() as numwarn:
            code = _dispatch(table, cmd, args)
        if numwarn and code == EXIT_OK:  # an error already said it in one line; a success says it once
            _say(cmd, f"note: {len(numwarn)} numerical warning(s) at the edge of the accepted range, first: "
                      f"{numwarn[0]} (CAVITYPDE_DEBUG=1 shows them all)")
        return code
    finally:
        progress.set_quiet(was_quiet)


@contextlib.contextmanager
def _numerical_warnings_counted():
    """numpy/FiPy ``RuntimeWarning`` s (overflow, invalid value) are counted, not printed: each would be
    two lines of source on stderr.  Other warnings pass.  ``CAVITYPDE_DEBUG=1`` prints them as usual."""
    seen: list[str] = []
    if _debug():
        yield seen
        return
    old = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, RuntimeWarning):
            seen.append(f"{os.path.basename(filename)}:{lineno}: {_one_line(message) if isinstance(message, BaseException) else str(message).splitlines()[0]}")
        else:
            old(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    try:
        yield seen
    finally:
        warnings.showwarning = old


def _dispatch(table, cmd, args) -> int:
    try:
        return int(table[cmd].run(cmd, args) or 0)
    except CavityInputError as exc:
        _say(cmd, f"error: {_one_line(exc)}")
        return EXIT_INPUT
    except SolverFailure as exc:
        _say(cmd, f"solver failure: {_one_line(exc)}")
        return EXIT_SOLVER
    except KeyboardInterrupt:
        _say(cmd, "interrupted")
        return EXIT_SIGINT
    except Terminated:
        _say(cmd, "terminated")
        return EXIT_SIGTERM
    except BrokenPipeError:  # output piped into head & co.
        with contextlib.suppress(Exception):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK
    except BaseException as exc:  # noqa: BLE001 - classified below; a signal comes first
        code = _signal_exit(cmd, exc)
        if code is not None:
            return code
        return _other_failure(cmd, exc)


def _other_failure(cmd, exc) -> int:
    """One line and the exit status of an exception that is not an input error, solver failure or signal."""
    try:
        raise exc
    except MemoryError:
        _say(cmd, "error: out of memory for the requested sizes (reduce n_out, n_dir, --cells or the grid)")
        return EXIT_INPUT
    except (FloatingPointError, OverflowError) as exc:
        if _debug():
            traceback.print_exc()
        _say(cmd, f"numerical failure: {type(exc).__name__}: {_one_line(exc)} (inputs at the edge of the "
                  "accepted range?)")
        return EXIT_SOLVER
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one line, never a traceback
        if _debug():
            traceback.print_exc()
        _say(cmd, f"internal error: {type(exc).__name__}: {_one_line(exc)} (please report; "
                  "CAVITYPDE_DEBUG=1 shows the traceback)")
        return EXIT_SOLVER


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
