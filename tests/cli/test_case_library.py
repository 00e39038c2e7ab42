"""The case library: every case runs with no flag, the model follows the geometry, bad case files give
one line, ``CAVITYPDE_CASES`` adds a user folder searched first."""

import json

import pytest

from cavitypde.cases import case_ids, load_case, load_experiment
from cavitypde.cli.main import main


def test_every_library_case_runs_with_no_flag(tmp_path, capsys):
    """``cavitypde run ID --out DIR`` and nothing else, for all 32 cases as they are (about 40 s on
    2 shared cores; N1 used to exit 2 with "R_m0 is unset")."""
    ids = case_ids()
    assert len(ids) == 32
    for cid in ids:
        out = tmp_path / cid
        assert main(["--quiet", "run", cid, "--out", str(out)]) == 0, capsys.readouterr().err
        s = json.loads((out / "summary.json").read_text())
        assert s["model"] == ("asymmetric" if cid.startswith("N") else "symmetric"), cid
        assert s["geometry"] == ("buried" if cid.startswith("N") else "symmetric")
        assert s["solver"]["success"], (cid, s["solver"])
        assert s["final"]["t_star"] > 0
    err = capsys.readouterr().err
    assert "Traceback" not in err and "error" not in err


@pytest.mark.parametrize("model", ["symmetric", "equivalent"])
def test_model_option_overrides_geometry(tmp_path, model, capsys):
    out = tmp_path / "o"
    argv = ["run", "N3", "--model", model, "--out", str(out), "--t-end", "0.2"]
    code = main(argv)
    if model == "symmetric":  # a buried case has no R_m0: the symmetric model refuses, one line
        assert code == 2
        err = capsys.readouterr().err
        assert "R_m0" in err and err.count("\n") == 1
    else:
        assert code == 0
        assert json.loads((out / "summary.json").read_text())["model"] == "equivalent"


def _case(tmp_path, text, name="mine.toml", binary=False):
    f = tmp_path / name
    f.write_bytes(text) if binary else f.write_text(text)
    return f


@pytest.mark.parametrize("text, needle", [
    (b'id = "x"\nQ_E = 5.6e4\nR_m0 = 0.032\nd_p = 9e-5\ntitle = "caf\xe9"\n', "not UTF-8"),
    ('id = "../../etc/evil"\nQ_E = 5.6e4\nR_m0 = 0.032\nd_p = 9e-5\n', "no path separators"),
    ('id = "a/b"\nQ_E = 5.6e4\nR_m0 = 0.032\nd_p = 9e-5\n', "no path separators"),
    ('id = ".."\nQ_E = 5.6e4\nR_m0 = 0.032\nd_p = 9e-5\n', "id = '..'"),
    ('Q_E = 5.6e4\nR_m0 = 0.032\nD_b = 0.032\nd_p = 9e-5\n', "sets both R_m0 and D_b but no geometry"),
    ('Q_E = 5.6e4\nR_m0 = 0.032\nd_p = 9e-5\ngeometry = "round"\n', "geometry = 'round'"),
])
def test_bad_case_file_one_line(tmp_path, capsys, text, needle):
    f = _case(tmp_path, text, binary=isinstance(text, bytes))
    out = tmp_path / "o"
    assert main(["run", str(f), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1, err
    assert not out.exists()


@pytest.mark.parametrize("text, needle", [
    ('kind = "experiment"\nid = "e"\ncase = "N1"\n', "no 'data' key"),
    ('kind = "experiment"\nid = "e"\ndata = "x.csv"\n', "no 'case' key"),
    ('kind = "experiment"\nid = "e"\ncase = "N1"\ndata = "../x.csv"\n', "without '..'"),
    ('kind = "experiment"\nid = "e"\ncase = "N1"\ndata = "missing.csv"\n', "file not found"),
])
def test_bad_experiment_file_one_line(tmp_path, capsys, text, needle):
    f = _case(tmp_path, text, name="exp.toml")
    assert main(["compare", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1, err


def test_user_folder_searched_first(tmp_path, monkeypatch):
    (tmp_path / "S1.toml").write_text('id = "S1"\nQ_E = 1.12e5\nR_m0 = 0.032\nd_p = 9e-5\n')
    (tmp_path / "X9.toml").write_text('id = "X9"\nQ_E = 5.6e4\nD_b = 0.05\nd_p = 9e-5\n')
    monkeypatch.setenv("CAVITYPDE_CASES", str(tmp_path))
    assert load_case("S1").params.Q_E == 1.12e5  # the user's S1 shadows the library's 5.6e4
    s2 = load_case("S2")                          # the library is still there
    assert s2.path.parent != tmp_path and s2.params.Q_E == 2.24e5  # Table 2: S2 has 4 x the Q_E of S1
    assert "X9" in case_ids() and load_case("X9").geometry == "buried"
    assert load_experiment("gao2018")["table"]["t_ms"].size == 24


def test_library_read_through_importlib_resources():
    import importlib.resources

    lib = importlib.resources.files("cavitypde.case_library")
    assert lib.joinpath("S1.toml").is_file() and lib.joinpath("data", "gao2018_table1.csv").is_file()
    assert load_case("N12").path.name == "N12.toml"
