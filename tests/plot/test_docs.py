"""The newcomer docs cannot drift from the code: every Params field and case key documented with its
true default, the examples in docs/cases.md load, the license matches pyproject, no references to
anything outside the repository."""

import dataclasses
import math
import re
import sys
from pathlib import Path

import pytest

from cavitypde.cases import META_KEYS, load_case
from cavitypde.params import Params

ROOT = Path(__file__).resolve().parents[2]
CASES_MD = ROOT / "docs" / "cases.md"

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def _key_table():
    """``key -> (meaning, unit, default, accepted)`` from the "Every key" table of docs/cases.md."""
    rows = {}
    for line in CASES_MD.read_text().splitlines():
        m = re.match(r"\|\s*`(\w+)`\s*\|(.*)\|\s*$", line)
        if m:
            cells = [c.strip() for c in m.group(2).split("|")]
            rows[m.group(1)] = tuple(cells)
    return rows


def test_every_params_field_and_meta_key_is_documented():
    rows = _key_table()
    fields = {f.name for f in dataclasses.fields(Params)}
    assert fields | set(META_KEYS) == set(rows), (set(rows) ^ (fields | set(META_KEYS)))


def test_documented_defaults_are_the_code_defaults():
    rows = _key_table()
    for f in dataclasses.fields(Params):
        doc = rows[f.name][2]
        if f.default is dataclasses.MISSING:
            assert doc == "required", f.name
        elif f.default is None:
            assert doc in ("unset", "t_c = E_T/Q_E"), f.name
        elif isinstance(f.default, str):
            assert doc == f"`{f.default}`", (f.name, doc)
        else:
            assert float(doc) == pytest.approx(f.default, rel=1e-3), (f.name, doc, f.default)


def test_documented_choices_are_the_accepted_ones():
    from cavitypde import params as P

    rows = _key_table()
    for key, options in (("thermo", P.THERMO_OPTIONS), ("leak", P.LEAK_OPTIONS), ("re_density", P.RE_DENSITY_OPTIONS),
                         ("leak_dir", P.LEAK_DIR_OPTIONS), ("method", P.METHOD_OPTIONS)):
        documented = re.findall(r"`(\w+)`", rows[key][3])
        assert documented == list(options), key


def test_every_key_used_by_the_case_library_is_documented():
    from cavitypde.cases import cases_dir

    rows = _key_table()
    files = sorted(cases_dir().glob("*.toml"))
    assert len(files) >= 33  # S1-S7, N1-N25, gao2018
    experiment_keys = {"kind", "case", "data", "columns", "paper_Q_E"}
    text = CASES_MD.read_text()
    for f in files:
        for key in tomllib.loads(f.read_text()):
            assert key in rows or (key in experiment_keys and f"{key} =" in text), (f.name, key)


def test_examples_in_cases_md_are_valid_cases(tmp_path):
    blocks = re.findall(r"```toml\n(.*?)```", CASES_MD.read_text(), flags=re.S)
    models = [b for b in blocks if 'kind = "experiment"' not in b]
    assert len(models) == 2
    for i, block in enumerate(models):
        path = tmp_path / f"example{i}.toml"
        path.write_text(block)
        case = load_case(path)
        assert case.id in ("my_bed", "my_buried") and case.params.Q_E > 0
    bed = load_case(tmp_path / "example0.toml")
    assert (bed.geometry, bed.params.R_m0, bed.params.d_p, bed.params.t_end_star) == ("symmetric", 0.064, 4e-4, 2.0)
    buried = load_case(tmp_path / "example1.toml")
    assert buried.geometry == "buried" and buried.params.D_b == 0.032 and buried.params.R_m0 is None
    # what the page says the example gives
    assert math.isclose(bed.params.t_c, 5.6e3 / 5.6e5)


def test_license_matches_pyproject():
    lic = (ROOT / "LICENSE").read_text()
    assert lic.startswith("MIT License") and "2026 the cavitypde developers" in lic
    assert re.search(r'^license = "MIT"', (ROOT / "pyproject.toml").read_text(), flags=re.M)
    readme = (ROOT / "README.md").read_text()
    assert "(LICENSE)" in readme and "(docs/cases.md)" in readme and "(docs/outputs.md)" in readme


@pytest.mark.parametrize("page", ["README.md", "docs/leakoff.md", "docs/pic_gas.md", "docs/cases.md",
                                  "docs/architecture.md"])
def test_docs_speak_of_the_project_only(page):
    text = (ROOT / page).read_text()
    bad = re.findall(r".{0,30}(?:\bissues?\b|\.\./|/work/|SPEC\.md|shared/).{0,30}", text, flags=re.I)
    assert not bad, bad


def test_readme_citation_uses_the_papers_own_reference_list():
    readme = (ROOT / "README.md").read_text()
    assert "Closed equation model for cavity evolution in granular media" in readme
    # the CMP-PIC reference exactly as the paper's reference list gives it
    assert "Tian, B., Zeng, J., Meng, B., Chen, Q., Guo, X. & Xue, K. 2020" in readme
    assert "418, 109602" in readme and "doi" not in readme.lower()
