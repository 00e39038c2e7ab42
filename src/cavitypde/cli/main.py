"""Entry point of the ``cavitypde`` command.

Each subcommand lives in its own module of :mod:`cavitypde.cli` exposing

* ``COMMANDS``: a tuple of ``(name, help)`` pairs it serves,
* ``add_args(name, parser)``: fill the subparser of command ``name``,
* ``run(name, args) -> int``: execute it and return the exit status.

Errors of type :class:`~cavitypde.errors.CavityInputError` become a one-line message on stderr and exit
status 2 (the argparse convention for usage errors), never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from cavitypde.errors import CavityInputError, SolverFailure

#: Modules of cavitypde.cli that provide subcommands (add yours here).
MODULES = (
    "cases",
    "run",
    "demo",
    "verify",
    "experiment",
    "porous",
)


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
    )
    from cavitypde import __version__

    parser.add_argument("--version", action="version", version=f"cavitypde {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    table = {}
    for mod in _load_modules():
        for name, help_ in mod.COMMANDS:
            p = sub.add_parser(name, help=help_, description=help_)
            mod.add_args(name, p)
            table[name] = mod
    return parser, table


def main(argv: list[str] | None = None) -> int:
    parser, table = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(table[args.command].run(args.command, args) or 0)
    except CavityInputError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"cavitypde {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head & co.
        sys.stderr.close()
        return 0
    except SolverFailure as exc:
        print(f"cavitypde {args.command}: solver failure: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
