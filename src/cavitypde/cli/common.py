"""Helpers shared by the CLI modules: ``--set`` parsing, case loading with overrides, ``--out``."""

from __future__ import annotations

import argparse
from pathlib import Path

from cavitypde.cases import load_case
from cavitypde.errors import CavityInputError
from cavitypde.params import coerce


def add_set_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                        help="override a parameter by its field name (SI), e.g. --set d_p=4e-4 --set leak=darcy "
                             "(every key: cavitypde keys)")


def add_out_args(parser: argparse.ArgumentParser, default: str | None = None, help: str | None = None) -> None:
    """``--out DIR`` and ``--overwrite`` (see :func:`cavitypde.io.output.check_out` for the rules)."""
    text = help or ("output folder" + (f" (default {default})" if default else ""))
    parser.add_argument("--out", default=default, metavar="DIR",
                        help=text + "; an existing non-empty folder is refused unless --overwrite")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing --out folder (only once the new one is complete)")


def out_dir(args: argparse.Namespace, default: str) -> Path:
    """The checked ``--out`` folder of ``args`` (``default`` when unset); call it before computing."""
    from cavitypde.io.output import check_out

    value = default if args.out is None else args.out
    return check_out(value, getattr(args, "overwrite", False))


def parse_sets(items: list[str]) -> dict:
    """``["d_p=4e-4", "leak=darcy"]`` -> ``{"d_p": 4e-4, "leak": "darcy"}`` (types from Params)."""
    out = {}
    for item in items:
        if "=" not in item:
            raise CavityInputError(f"--set {item!r}: expected KEY=VALUE")
        key, val = item.split("=", 1)
        out[key.strip()] = coerce(key.strip(), val)
    return out


def case_with_overrides(name: str, sets: list[str], **more):
    """Load case ``name`` with ``--set`` overrides and further keyword overrides applied."""
    kw = parse_sets(sets)
    kw.update({k: v for k, v in more.items() if v is not None})
    return load_case(name, **kw)
