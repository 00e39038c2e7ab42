"""The case library: TOML files of the paper's Tables 2 and 3 and the Gao et al. (2018) experiment.

A case is named by its id (``S4``, ``N12``, ``gao2018``) or by a path to a TOML file.  A case file holds
physical inputs only; keys other than ``id``, ``table``, ``geometry``, ``title`` must be fields of
:class:`~cavitypde.params.Params`.  The dimensionless numbers are always computed.

Where cases are found, first match wins:

1. the folder named by the environment variable ``CAVITYPDE_CASES`` (a user's own cases; a file there
   shadows a library case of the same id);
2. the library shipped inside the package, :mod:`cavitypde.case_library` (the repository's ``cases/``
   folder, mapped into the package by ``pyproject.toml``), read with :mod:`importlib.resources`, so it
   works from a wheel as from a source checkout.

``geometry`` is ``symmetric`` (a disk of outer radius ``R_m0``: ``L = R_m0``) or ``buried`` (a charge at
depth ``D_b`` under a free surface: ``L = D_b``).  A file without ``geometry`` takes it from the length it
sets; one that sets both ``R_m0`` and ``D_b`` must say which it is.  :func:`default_model` maps the
geometry to the closed model ``cavitypde run`` uses when ``--model`` is not given.
"""

from __future__ import annotations

import importlib.resources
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
#: Closed model used for each geometry when the user gives no ``--model``.
DEFAULT_MODEL = {"symmetric": "symmetric", "buried": "asymmetric"}
#: Keys an experiment file must have.
EXPERIMENT_KEYS = ("case", "data")
_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}$")


def library_dirs() -> list:
    """Folders searched for case files, in order (see the module docstring)."""
    dirs = []
    env = os.environ.get("CAVITYPDE_CASES")
    if env:
        dirs.append(Path(env))
    try:
        dirs.append(importlib.resources.files("cavitypde.case_library"))
    except ModuleNotFoundError:  # a source tree on sys.path that was never installed
        dirs.append(Path(__file__).resolve().parents[2] / "cases")
    return dirs


def cases_dir():
    """The shipped case library (a :class:`importlib.resources.abc.Traversable`)."""
    return library_dirs()[-1]


@dataclass(frozen=True)
class Case:
    """A named case: its parameters and the metadata of its TOML file."""

    id: str
    params: Params
    table: str = ""
    geometry: str = "symmetric"
    path: Path | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)

    @property
    def default_model(self) -> str:
        """Closed model for this case's geometry (``symmetric`` or ``asymmetric``)."""
        return DEFAULT_MODEL[self.geometry]


def default_model(case: Case) -> str:
    """The closed model ``cavitypde run`` uses for ``case`` without ``--model``."""
    return case.default_model


def _read_toml(path) -> dict:
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise CavityInputError(f"cannot read case file {path}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CavityInputError(f"case file {path} is not UTF-8 text (byte {exc.start}): accepted a UTF-8 TOML file") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CavityInputError(f"malformed TOML in {path}: {str(exc).splitlines()[0]}") from None


def _natural_key(name: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def _library_files() -> dict:
    """id -> file of every ``*.toml`` in the search folders (first folder wins)."""
    found = {}
    for d in library_dirs():
        try:
            entries = list(d.iterdir())
        except (OSError, FileNotFoundError):
            continue
        for f in entries:
            if f.name.endswith(".toml") and f.is_file():
                found.setdefault(f.name[:-5], f)
    return found


def case_ids(kind: str = "model") -> list[str]:
    """Ids of the model cases (S1-S7, N1-N25) in natural order (``kind='experiment'``: experiments)."""
    ids = []
    for stem, f in _library_files().items():
        try:
            data = _read_toml(f)
        except CavityInputError:
            continue  # a broken user file is reported when it is asked for by name
        if data.get("kind", "model") == kind:
            ids.append(stem)
    return sorted(ids, key=lambda s: ({"S": 0, "N": 1}.get(s[0], 2), _natural_key(s)))


def resolve_path(name: str | os.PathLike):
    """The TOML file of a case id or path; a one-line error when there is none."""
    s = os.fspath(name)
    if s.endswith(".toml") or os.sep in s or "/" in s:
        p = Path(s)
        if not p.is_file():
            raise CavityInputError(f"case file {s!r} does not exist")
        return p
    files = _library_files()
    if not _ID_RE.match(s) or s not in files:
        known = ", ".join(case_ids() + case_ids("experiment"))
        raise CavityInputError(f"unknown case {s!r}: accepted {known} or a path to a .toml file")
    return files[s]


def _case_id(data: dict, path) -> str:
    cid = str(data.get("id", Path(str(path)).stem))
    if not _ID_RE.match(cid) or ".." in cid:
        raise CavityInputError(f"id = {cid!r} in {path}: accepted letters, digits and _ . + - "
                               "(no path separators or '..', at most 64 characters)")
    return cid


def _geometry(data: dict, path) -> str:
    geometry = data.get("geometry")
    if geometry is None:
        has_r, has_d = data.get("R_m0") is not None, data.get("D_b") is not None
        if has_r and has_d:
            raise CavityInputError(f"{path} sets both R_m0 and D_b but no geometry: accepted geometry = "
                                   "'symmetric' (L = R_m0) | 'buried' (L = D_b)")
        return "buried" if has_d else "symmetric"
    if geometry not in GEOMETRIES:
        raise CavityInputError(f"geometry = {geometry!r} in {path}: accepted {' | '.join(GEOMETRIES)}")
    return geometry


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
        raise CavityInputError(f"{Path(str(path)).stem!r} is an experiment, not a model case: use 'cavitypde compare'")
    known = set(field_names())
    unknown = [k for k in data if k not in known and k not in META_KEYS]
    if unknown:
        raise CavityInputError(f"unknown key {unknown[0]!r} in {path}: accepted {', '.join(META_KEYS)} or Params fields")
    cid = _case_id(data, path)
    geometry = _geometry(data, path)
    kw = {k: v for k, v in data.items() if k in known}
    for k, v in kw.items():
        if isinstance(v, int) and not isinstance(v, bool) and k not in ("n_dir", "n_out"):
            kw[k] = float(v)
    if "geometry" in known:  # Params knows its geometry: L follows it
        kw["geometry"] = geometry
    kw.update(overrides)
    try:
        params = Params(**kw)
    except TypeError as exc:
        raise CavityInputError(f"bad case file {path}: {str(exc).splitlines()[0]}") from None
    geometry = getattr(params, "geometry", None) or geometry
    if geometry not in GEOMETRIES:
        raise CavityInputError(f"geometry = {geometry!r}: accepted {' | '.join(GEOMETRIES)}")
    meta = {k: data[k] for k in META_KEYS if k in data}
    return Case(id=cid, params=params, table=str(data.get("table", "")), geometry=geometry,
                path=Path(str(path)), meta=meta)


def read_table(path) -> dict:
    """Columns of a numeric CSV file with one header row (lines starting with '#' are comments).

    ``path`` is a path or a :class:`importlib.resources.abc.Traversable`.  Raises ``ValueError``
    (``UnicodeDecodeError`` included) or ``IndexError`` on a malformed file.
    """
    import csv

    import numpy as np

    text = path.read_bytes().decode("utf-8") if hasattr(path, "read_bytes") else Path(path).read_bytes().decode("utf-8")
    lines = [ln for ln in text.splitlines() if not ln.startswith("#") and ln.strip()]
    rows = list(csv.reader(lines))
    header, body = rows[0], rows[1:]
    data = np.array(body, dtype=float).reshape(len(body), len(header))
    return {h: data[:, i] for i, h in enumerate(header)}


def load_experiment(name: str = "gao2018") -> dict[str, Any]:
    """Load an experiment description and its data (columns as float arrays, SI-named keys kept)."""
    path = resolve_path(name)
    data = _read_toml(path)
    if data.get("kind") != "experiment":
        raise CavityInputError(f"{name!r} is not an experiment (kind = 'experiment' missing)")
    missing = [k for k in EXPERIMENT_KEYS if not isinstance(data.get(k), str) or not data.get(k)]
    if missing:
        raise CavityInputError(f"experiment {path} has no {missing[0]!r} key: accepted case = 'ID' and "
                               "data = 'relative/path.csv'")
    exp_id = _case_id(data, path)
    rel = data["data"]
    if Path(rel).is_absolute() or ".." in Path(rel).parts:
        raise CavityInputError(f"data = {rel!r} in {path}: accepted a path relative to the experiment file, "
                               "without '..'")
    csv_path = path.parent.joinpath(*Path(rel).parts)
    if not csv_path.is_file():
        raise CavityInputError(f"data = {rel!r} in {path}: file not found")
    try:
        table = read_table(csv_path)
    except (ValueError, IndexError, UnicodeDecodeError) as exc:
        raise CavityInputError(f"cannot read data {rel!r} of {path}: {str(exc).splitlines()[0]}") from None
    out = dict(data)
    out["id"] = exp_id
    out["path"] = Path(str(path))
    out["table"] = table
    return out


# ----------------------------------------------------------------------------- --set keys
def _attribute_docs() -> dict[str, tuple[str, str]]:
    """name -> (type, description) from the numpydoc ``Attributes`` section of ``Params.__doc__``."""
    import inspect

    doc = inspect.cleandoc(Params.__doc__ or "")
    lines = doc.splitlines()
    try:
        start = next(i for i, ln in enumerate(lines) if ln.strip() == "Attributes") + 2
    except StopIteration:
        return {}
    out, names, typ, desc = {}, [], "", []

    def flush():
        for n in names:
            out[n] = (typ, " ".join(desc).strip())

    for ln in lines[start:]:
        if ln and not ln.startswith(" "):
            if re.match(r"^[A-Za-z_][\w, ]*:", ln):
                flush()
                head, _, typ = ln.partition(":")
                names, typ, desc = [n.strip() for n in head.split(",")], typ.strip(), []
                continue
            if set(ln.strip()) <= set("-=") and ln.strip():  # next section underline
                break
            flush()
            names = []
            break
        elif ln.strip():
            desc.append(ln.strip())
    else:
        flush()
    return out


def _unit(desc: str) -> str:
    m = re.findall(r"\[([^\]]+)\]", desc)
    return m[0] if m else "-"


def _accepted(base: Params, f) -> str:
    """The accepted range of field ``f`` as the validator itself states it (probed with bad values)."""
    t = str(f.type)
    probes = (["?"] if t.startswith("str") else [-1, 0, 10**15] if t.startswith("int")
              else [float("nan"), -1.0, 0.0, float("inf")])
    for v in probes:
        try:
            base.replace(**{f.name: v})
        except CavityInputError as exc:
            msg = str(exc)
            if f.name in msg and "accepted " in msg:
                return msg.split("accepted ", 1)[1].strip()
        except (TypeError, ValueError):
            continue
    return "any"


def parameter_table() -> list[dict[str, str]]:
    """Every ``--set`` key: name, type, default, unit, accepted range and meaning.

    Generated from :class:`~cavitypde.params.Params` itself (field types and defaults, the numpydoc
    ``Attributes`` section for meaning and unit, the validator's own messages for the range), so the
    list cannot drift from the code.
    """
    import dataclasses

    docs = _attribute_docs()
    base = load_case("S1").params
    rows = []
    for f in dataclasses.fields(Params):
        typ, desc = docs.get(f.name, (str(f.type), ""))
        if f.default is not dataclasses.MISSING:
            default = "unset" if f.default is None else repr(f.default) if isinstance(f.default, str) else f"{f.default:g}"
        else:
            default = "required"
        rows.append({"key": f.name, "type": typ or str(f.type), "default": default, "unit": _unit(desc),
                     "accepted": _accepted(base, f), "meaning": desc})
    return rows
