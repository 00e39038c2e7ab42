"""Parameters, the case library and the paper's Tables 2 and 3."""

import csv
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cavitypde.cases import case_ids, load_case, load_experiment
from cavitypde.errors import CavityInputError
from cavitypde.params import Params

DATA = Path(__file__).resolve().parents[1] / "data" / "paper_tables.csv"


def paper_rows():
    with open(DATA) as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    return rows


def half_unit(text: str) -> float:
    """Half a unit in the last printed digit of ``text``."""
    dec = len(text.split(".")[1]) if "." in text else 0
    return 0.5 * 10.0 ** (-dec)


# N22's printed Pi4 (5216) is twice N13's printed 2608, not twice the exact 2607.73: the paper rounded
# before doubling.  Our value 5215.47 is within one unit of the last printed digit (docs/model.md).
DOCUMENTED_MISPRINTS = {("N22", "Pi4"): 1.0}


@pytest.mark.parametrize("row", paper_rows(), ids=lambda r: r["case"])
def test_pi_numbers_match_paper_tables(row):
    cid = row["case"]
    ids = [cid] + ([cid.replace("S", "N")] if cid.startswith("S") else [])  # N1-N7 share S1-S7's numbers
    for c in ids:
        pis = load_case(c).params.pis
        for k in ("Pi1", "Pi2", "Pi3", "Pi4"):
            tol = DOCUMENTED_MISPRINTS.get((c, k), half_unit(row[k]))
            assert abs(pis[k] - float(row[k])) <= tol + 1e-12, (c, k, pis[k], row[k])


def test_all_32_cases_present():
    ids = case_ids()
    assert ids == [f"S{i}" for i in range(1, 8)] + [f"N{i}" for i in range(1, 26)]


def test_S1_derived_constants():
    p = load_case("S1").params
    assert p.t_c == pytest.approx(0.1, rel=1e-15)
    assert p.C_R == pytest.approx(math.sqrt(2 * p.pis["Pi2"] / (7 * math.pi)), rel=1e-14)
    assert p.C_P == pytest.approx(1 / (8 * 651.0416666), rel=1e-8)
    assert p.t_cr_star == pytest.approx(0.139, abs=5e-4)
    assert load_case("S2").params.t_cr_star == pytest.approx(0.554, abs=5e-4)
    assert p.R0 == pytest.approx(2.257e-3, abs=1e-6)
    # K_KC = alpha^3 d^2 / (150 (1-alpha)^2)
    assert p.K_KC == pytest.approx(0.4**3 * 90e-6**2 / (150 * 0.36), rel=1e-14)


def test_table3_cases_run_to_four_t_c():
    assert load_case("N8").params.t_end_star == 4.0
    assert load_case("N7").params.t_end_star == 1.0


@pytest.mark.parametrize("kw, field", [
    ({"d_p": -1e-4}, "d_p"), ({"alpha_g": 1.0}, "alpha_g"), ({"alpha_g": 0.0}, "alpha_g"),
    ({"R_m0": 1e-3}, "R_m0"), ({"Q_E": 0.0}, "Q_E"), ({"leak": "magic"}, "leak"),
    ({"thermo": "polytropic"}, "thermo"), ({"re_density": "x"}, "re_density"), ({"gamma": 1.0}, "gamma"),
    ({"n_dir": 4}, "n_dir"), ({"delta": 0.0}, "delta"), ({"rtol": 0.0}, "rtol"), ({"t_inj": -1.0}, "t_inj"),
])
def test_bad_parameters_name_the_field(kw, field):
    base = dict(Q_E=5.6e4, d_p=9e-5, R_m0=0.032)
    base.update(kw)
    with pytest.raises(CavityInputError) as exc:
        Params(**base)
    msg = str(exc.value)
    assert field in msg and "accepted" in msg and "\n" not in msg


def test_params_are_frozen_and_replace_validates():
    p = load_case("S1").params
    with pytest.raises(Exception):
        p.Q_E = 1.0
    with pytest.raises(CavityInputError, match="unknown parameter"):
        p.replace(bogus=1.0)
    assert p.replace(d_p=4e-4).d_p == 4e-4


def test_unknown_case_and_malformed_toml(tmp_path):
    with pytest.raises(CavityInputError, match="unknown case"):
        load_case("S99")
    bad = tmp_path / "bad.toml"
    bad.write_text("Q_E = = 3\n")
    with pytest.raises(CavityInputError, match="malformed TOML"):
        load_case(str(bad))
    unk = tmp_path / "unk.toml"
    unk.write_text("Q_E = 5.6e4\nd_p = 9e-5\nR_m0 = 0.032\ncolour = 'red'\n")
    with pytest.raises(CavityInputError, match="colour"):
        load_case(str(unk))


def test_experiment_data():
    exp = load_experiment("gao2018")
    t, R = exp["table"]["t_ms"], exp["table"]["R_eff_mm"]
    assert len(t) == 24 and t[0] == 5 and t[-1] == 120
    assert R[0] == pytest.approx(1.4447) and R[-1] == pytest.approx(75.151)
    assert exp["case"] == "N1" and exp["paper_Q_E"] == 5.6e4


# ----------------------------------------------------------------------------- fuzz: refused or finite
_FLOAT_FIELDS = ["Q_E", "d_p", "R_m0", "E_T", "t_inj", "P0", "rho_s", "alpha_g", "rho_g0", "mu_g", "gamma", "R0",
                 "delta", "t_end_star", "rtol", "atol"]


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(_FLOAT_FIELDS), value=st.floats(allow_nan=True, allow_infinity=True))
def test_any_float_is_refused_in_one_line_or_gives_finite_derived_quantities(name, value):
    base = dict(Q_E=56000.0, d_p=9e-5, R_m0=0.032)
    try:
        p = Params(**{**base, name: value})
    except CavityInputError as exc:
        assert "\n" not in str(exc) and str(exc)
        return
    for k, v in p.derived().items():
        assert math.isfinite(v) and v > 0, (k, v)
