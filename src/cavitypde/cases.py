"""The case library: TOML files of the paper's Tables 2 and 3 and the Gao et al. (2018) experiment.

A case is named by its id (``S4``, ``N12``, ``gao2018``) or by a path to a TOML file.  A case file holds
physical inputs only; keys other than ``id``, ``table``, ``geometry``, ``title`` must be fields of
:class:`~cavitypde.params.Params`.  The dimensionless numbers are always computed.
"""

from __future__ import annotations

import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from cavitypde.errors import CavityInputError
from cavitypde.params import Params, field_names

META_KEYS = ("id", "table", "geometry", "title")
GEOMETRIES = ("symmetric", "buried")


def cases_dir() -> Path:
    """The case folder: ``$CAVITYPDE_CASES`` or the repository's ``cases/``."""
    env = os.environ.get("CAVITYPDE_CASES")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / "cases"


@dataclass(frozen=True)
class Case:
    """A named case: its parameters and the metadata of its TOML file."""

    id: str
    params: Params
    table: str = ""
    geometry: str = "symmetric"
    path: Path | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)


def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise CavityInputError(f"malformed TOML in {path}: {str(exc).splitlines()[0]}") from None
    except OSError as exc:
        raise CavityInputError(f"cannot read case file {path}: {exc.strerror}") from None


def _natural_key(name: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def case_ids(kind: str = "model") -> list[str]:
    """Ids of the model cases (S1-S7, N1-N25) in natural order (``kind='experiment'``: experiments)."""
    ids = []
    for p in cases_dir().glob("*.toml"):
        data = _read_toml(p)
        if data.get("kind", "model") == kind:
            ids.append(p.stem)
    return sorted(ids, key=lambda s: ({"S": 0, "N": 1}.get(s[0], 2), _natural_key(s)))


def resolve_path(name: str | os.PathLike) -> Path:
    """The TOML file of a case id or path; a one-line error when there is none."""
    s = str(name)
    if s.endswith(".toml") or os.sep in s:
        p = Path(s)
        if not p.is_file():
            raise CavityInputError(f"case file {s!r} does not exist")
        return p
    p = cases_dir() / f"{s}.toml"
    if not p.is_file():
        known = ", ".join(case_ids() + case_ids("experiment"))
        raise CavityInputError(f"unknown case {s!r}: accepted {known} or a path to a .toml file")
    return p


def load_case(name: str | os.PathLike, **overrides: Any) -> Case:
    """Load a model case by id or path, with field overrides (validated).

    Parameters
    ----------
    name : str or path
        Case id (``S1``) or a TOML path.
    **overrides
        Params fields to change (e.g. ``leak="darcy"``).
    """
    path = resolve_path(name)
    data = _read_toml(path)
    if data.get("kind", "model") != "model":
        raise CavityInputError(f"{path.stem!r} is an experiment, not a model case: use 'cavitypde compare'")
    known = set(field_names())
    unknown = [k for k in data if k not in known and k not in META_KEYS]
    if unknown:
        raise CavityInputError(f"unknown key {unknown[0]!r} in {path}: accepted {', '.join(META_KEYS)} or Params fields")
    geometry = data.get("geometry", "symmetric")
    if geometry not in GEOMETRIES:
        raise CavityInputError(f"geometry = {geometry!r} in {path}: accepted {' | '.join(GEOMETRIES)}")
    kw = {k: v for k, v in data.items() if k in known}
    for k, v in kw.items():
        if isinstance(v, int) and not isinstance(v, bool) and k not in ("n_dir", "n_out"):
            kw[k] = float(v)
    kw.update(overrides)
    try:
        params = Params(**kw)
    except TypeError as exc:
        raise CavityInputError(f"bad case file {path}: {exc}") from None
    meta = {k: data[k] for k in META_KEYS if k in data}
    return Case(id=str(data.get("id", path.stem)), params=params, table=str(data.get("table", "")),
                geometry=geometry, path=path, meta=meta)


def load_experiment(name: str = "gao2018") -> dict[str, Any]:
    """Load an experiment description and its data (columns as float arrays, SI-named keys kept)."""
    from cavitypde.io.output import read_csv

    path = resolve_path(name)
    data = _read_toml(path)
    if data.get("kind") != "experiment":
        raise CavityInputError(f"{name!r} is not an experiment")
    csv_path = path.parent / data["data"]
    out = dict(data)
    out["path"] = path
    out["table"] = read_csv(csv_path)
    return out
