"""The built wheel holds the whole package and the case library, and ``cavitypde run S1`` works from it
(``pip install .`` used to give "unknown case 'S1': accepted  or a path": cases/ was not package data)."""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """Build from a clean copy of the project files (no stale build/ of the repository in the wheel)."""
    d = tmp_path_factory.mktemp("wheel")
    tree = d / "tree"
    skip = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    for name in ("src", "cases"):
        shutil.copytree(ROOT / name, tree / name, ignore=skip)
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        if (ROOT / name).exists():
            shutil.copy2(ROOT / name, tree / name)
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                           "-w", str(d), str(tree)], capture_output=True, text=True, cwd=d)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (whl,) = d.glob("cavitypde-*.whl")
    return whl


def test_wheel_holds_every_case_file_and_module(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    cases = [p.relative_to(ROOT / "cases").as_posix() for p in (ROOT / "cases").rglob("*")
             if p.is_file() and "__pycache__" not in p.parts]
    assert len([c for c in cases if c.endswith(".toml")]) == 33
    missing = [c for c in cases if f"cavitypde/case_library/{c}" not in names]
    assert not missing, missing
    src = ROOT / "src" / "cavitypde"
    modules = [p.relative_to(src.parent).as_posix() for p in src.rglob("*.py")]
    missing = [m for m in modules if m not in names]
    assert not missing, f"modules not in the wheel (add their package to pyproject.toml): {missing}"


def test_run_s1_from_installed_wheel(wheel, tmp_path):
    target = tmp_path / "site"
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
                           str(wheel)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = dict(os.environ, PYTHONPATH=str(target), MPLBACKEND="Agg")
    env.pop("CAVITYPDE_CASES", None)
    where = subprocess.run([sys.executable, "-c", "import cavitypde, cavitypde.cases as c; "
                            "print(cavitypde.__file__); print(c.cases_dir())"],
                           capture_output=True, text=True, cwd=elsewhere, env=env)
    pkg, lib = where.stdout.split()
    assert Path(pkg).is_relative_to(target) and Path(lib).is_relative_to(target), where.stdout
    out = elsewhere / "s1"
    proc = subprocess.run([sys.executable, "-m", "cavitypde.cli.main", "-q", "run", "S1", "--out", str(out)], capture_output=True, text=True, cwd=elsewhere, env=env)
    assert proc.returncode == 0, proc.stderr
    assert (out / "summary.json").is_file() and (out / "timeseries.csv").is_file()
    proc = subprocess.run([sys.executable, "-m", "cavitypde.cli.main", "compare", "--help"],
                          capture_output=True, text=True, cwd=elsewhere, env=env)
    assert proc.returncode == 0
