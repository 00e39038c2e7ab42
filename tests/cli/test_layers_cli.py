"""The modules of this part respect the layers: cases below model; drivers and validate below io, plot
and cli (imports inside functions count too)."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "cavitypde"
ABOVE = {
    "cases.py": ("model", "porous", "pic", "verify", "drivers", "validate", "io", "plot", "cli"),
    "drivers.py": ("validate", "io", "plot", "cli", "verify", "pic"),
    "validate.py": ("io", "plot", "cli"),
    "io/output.py": ("plot", "cli"),
}


def _imports(path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


@pytest.mark.parametrize("module", sorted(ABOVE))
def test_no_import_from_a_higher_layer(module):
    bad = [m for m in _imports(SRC / module)
           if any(m == f"cavitypde.{h}" or m.startswith(f"cavitypde.{h}.") for h in ABOVE[module])]
    assert not bad, f"{module} imports {bad}"
