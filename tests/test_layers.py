"""The layer order of docs/architecture.md, enforced on every import in src/ (lazy imports included).

A module may import modules of its own layer or of lower layers, never of a higher one; ``pic`` and
``porous`` share a layer and do not import each other.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "cavitypde"

#: (rank, group) of each top-level part of the package; same rank and different group = forbidden.
LAYERS = {
    "errors": (0, "base"), "checks": (0, "base"), "constants": (0, "base"), "result": (0, "base"), "progress": (0, "base"),
    "params": (1, "base"), "cases": (1, "base"), "io": (1, "base"),
    "model": (2, "model"),
    "porous": (3, "porous"), "pic": (3, "pic"),
    "verify": (4, "pipelines"), "drivers": (4, "pipelines"), "validate": (4, "pipelines"),
    "picrun": (4, "pipelines"),
    "compare": (4, "pipelines"),
    "plot": (5, "plot"),
    "cli": (6, "cli"),
}


def _part(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "cavitypde":
        return None
    if len(parts) == 1:
        return "__init__"
    return parts[1]


def _modules():
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC.parent).with_suffix("")
        name = ".".join(rel.parts)
        if name.endswith(".__init__"):
            name = name[: -len(".__init__")]
        yield path, name


def _imports(path: Path, name: str):
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            yield node.lineno, mod
            for a in node.names:  # `from cavitypde import plot` imports the part `plot`
                if mod == "cavitypde" and a.name in LAYERS:
                    yield node.lineno, f"cavitypde.{a.name}"


def test_every_part_has_a_layer():
    parts = {_part(n) for _, n in _modules()} - {"__init__", "__main__"}
    assert parts <= set(LAYERS), f"parts without a layer in LAYERS: {sorted(parts - set(LAYERS))}"


def test_no_import_against_the_layer_order():
    bad = []
    for path, name in _modules():
        here = _part(name)
        if here in ("__init__", "__main__"):
            continue
        rank, group = LAYERS[here]
        for line, mod in _imports(path, name):
            there = _part(mod)
            if there is None or there in ("__init__", here):
                continue
            r2, g2 = LAYERS.get(there, (99, there))
            if r2 > rank or (r2 == rank and g2 != group):
                bad.append(f"{path.relative_to(SRC.parent)}:{line}: {here} (layer {rank}) imports {mod} (layer {r2})")
    assert not bad, "imports against the layer order:\n" + "\n".join(bad)


def test_numerics_do_not_set_the_matplotlib_backend():
    bad = []
    for path, name in _modules():
        if _part(name) in ("model", "porous", "pic", "verify", "drivers", "validate", "params", "cases"):
            text = path.read_text(encoding="utf-8")
            if "matplotlib.use(" in text or "import matplotlib" in text:
                bad.append(str(path.relative_to(SRC.parent)))
    assert not bad, f"numerics modules touching matplotlib: {bad}"


@pytest.mark.parametrize("src,expected", [
    ("from cavitypde.cli.common import x\n", "cavitypde.cli.common"),
    ("def f():\n    from ..cli import common\n", "cavitypde.cli"),
])
def test_the_checker_sees_lazy_and_relative_imports(tmp_path, src, expected):
    f = tmp_path / "cavitypde" / "porous" / "leakmap.py"
    f.parent.mkdir(parents=True)
    f.write_text(src)
    assert expected in [m for _, m in _imports(f, "cavitypde.porous.leakmap")]
