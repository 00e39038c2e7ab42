"""``cavitypde run CASE --model pic``: restart byte-identical, interrupted folder, bad --resume, --plot.

The case is a small symmetric disk (R_m0 = 16 mm, 8 x 8 cells, ~50 parcels, t* to 0.03): the particle
solver itself is tested in tests/pic; here the command's files and folder rules are.  Interrupts are real
signals (``os.kill`` of this process during a step), handled by the CLI's own handlers as Ctrl-C and
SIGTERM would be.
"""

from __future__ import annotations

import json
import os
import shlex
import signal
from pathlib import Path

import numpy as np
import pytest

from cavitypde.cli.main import main
from cavitypde.io.checkpoint import read_meta
from cavitypde.pic.cavity import CavityRun

CASE = """id = "tiny"
geometry = "symmetric"
Q_E = 560000          # S4's injection
R_m0 = 0.016          # a quarter of S4's disk: a template of ~200 parcels settles in seconds
d_p = 9e-05
t_end_star = 0.03
"""
ARGS = ["--model", "pic", "--cells", "8"]
PARTIAL = {"checkpoint.pkl", "RESUME.txt", "gas", "parcels"}
FINAL = {"timeseries.csv", "outline.csv", "summary.json", "setup.json", "gas", "parcels"}


@pytest.fixture(scope="module")
def case_file(tmp_path_factory):
    f = tmp_path_factory.mktemp("case") / "tiny.toml"
    f.write_text(CASE)
    return str(f)


@pytest.fixture(scope="module")
def finished(tmp_path_factory, case_file):
    """An uninterrupted run (with --plot): the reference every other run is compared with."""
    out = tmp_path_factory.mktemp("ref") / "A"
    assert main(["-q", "run", case_file, *ARGS, "--plot", "--out", str(out)]) == 0
    return out


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _signal_during_step(monkeypatch, n, sig):
    """Send ``sig`` to this process inside the CavityRun.advance call that takes coupled step ``n`` (or
    stops at an output time before it); returns a list that gets the step count at the signal."""
    real = CavityRun.advance
    sent = []

    def advance(self, max_steps=None):
        if not sent and self.n_steps <= n < self.n_steps + (max_steps or 10**9):
            out = real(self, max_steps=n + 1 - self.n_steps)
            sent.append(self.n_steps)
            os.kill(os.getpid(), sig)
            return out
        return real(self, max_steps)

    monkeypatch.setattr(CavityRun, "advance", advance)
    return sent


def _resume_command(folder: Path) -> list[str]:
    lines = [ln.strip() for ln in (folder / "RESUME.txt").read_text().splitlines()]
    cmd = [ln for ln in lines if ln.startswith("cavitypde run ")]
    assert len(cmd) == 1, lines
    words = shlex.split(cmd[0])
    assert words[-2:] == ["--resume", str(folder.resolve())]
    return words[1:]


def _no_temp(parent: Path):
    assert not [p.name for p in parent.iterdir() if ".tmp-" in p.name]


def test_finished_run(finished):
    names = set(os.listdir(finished))
    assert FINAL <= names and not names & {"checkpoint.pkl", "RESUME.txt"}
    pngs = sorted(n for n in names if n.endswith(".png"))
    assert {"radius.png", "overpressure.png", "parcels_panel_speed.png", "parcels_panel_pressure.png"} <= set(pngs)
    s = json.loads((finished / "summary.json").read_text())
    assert s["model"] == "pic" and s["solver"]["status"] == 0 and s["case"] == "tiny"
    assert s["setup"]["gas"]["nx"] == 8 and s["peak_P_star"] > 1
    ts = (finished / "timeseries.csv").read_text().splitlines()
    n_out = len(s["setup"]["t_out"])
    assert len(ts) == n_out + 1 and ts[0].startswith("t_s,R_cavity_m,")
    assert len(os.listdir(finished / "gas")) == n_out + 1  # a frame per output time, and series.pvd


def test_plots_are_not_blank(finished):
    from matplotlib.image import imread

    for name in ("parcels_speed_0000.png", "parcels_panel_speed.png", "parcels_panel_pressure.png", "radius.png"):
        img = imread(finished / name)[..., :3]
        assert img.std() > 0.02, name
        # more than the background and the text: the colour map shows up
        rgb = (img * 255).astype(np.int64).reshape(-1, 3) @ np.array([1 << 16, 1 << 8, 1])
        assert len(np.unique(rgb)) > 20, name


def test_interrupt_terminate_resume_byte_identical(tmp_path, finished, case_file, monkeypatch, capsys):
    b = tmp_path / "B"
    with monkeypatch.context() as m:  # Ctrl-C during step 5
        sent = _signal_during_step(m, 5, signal.SIGINT)
        assert main(["-q", "run", case_file, *ARGS, "--plot", "--checkpoint-every", "3", "--out", str(b)]) == 130
    err = capsys.readouterr().err
    assert err.endswith("cavitypde run: interrupted\n") and "RESUME.txt" in err and "Traceback" not in err
    assert set(os.listdir(b)) == PARTIAL
    meta = read_meta(b / "checkpoint.pkl")
    assert meta["n_steps"] == sent[0] > 3 and not meta["done"]  # the state at the signal, not the periodic one
    assert sorted(os.listdir(b / "gas")) == [f"gas_{k:04d}.vtu" for k in range(len(meta["frames"]))] + ["series.pvd"]
    _no_temp(tmp_path)
    cmd = _resume_command(b)
    assert "--plot" in cmd and "--cells" in cmd
    with monkeypatch.context() as m:  # resumed, then SIGTERM during step 20
        sent = _signal_during_step(m, 20, signal.SIGTERM)
        assert main(["-q", *cmd]) == 143
    assert capsys.readouterr().err.endswith("cavitypde run: terminated\n")
    assert set(os.listdir(b)) == PARTIAL and read_meta(b / "checkpoint.pkl")["n_steps"] == sent[0] >= 20
    assert main(["-q", *_resume_command(b)]) == 0
    assert _files(b) == _files(finished)  # every file, frames and figures included
    _no_temp(tmp_path)
    assert main(["run", case_file, *ARGS, "--resume", str(b)]) == 0
    assert "already complete" in capsys.readouterr().out
    assert _files(b) == _files(finished)


def _one_line(capsys, needle):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err, err


def test_bad_resume_is_one_line_exit_2(tmp_path, case_file, monkeypatch, capsys):
    assert main(["run", case_file, *ARGS, "--resume", str(tmp_path / "nope")]) == 2
    _one_line(capsys, "no such folder")
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "checkpoint.pkl").write_text("hello")
    assert main(["run", case_file, *ARGS, "--resume", str(junk)]) == 2
    _one_line(capsys, "not a cavitypde checkpoint")
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    assert main(["run", case_file, *ARGS, "--resume", str(other)]) == 2
    _one_line(capsys, "holds no checkpoint.pkl")
    b = tmp_path / "B"
    with monkeypatch.context() as m:
        _signal_during_step(m, 2, signal.SIGINT)
        assert main(["-q", "run", case_file, *ARGS, "--out", str(b)]) == 130
    capsys.readouterr()
    before = _files(b)
    assert main(["run", case_file, "--model", "pic", "--cells", "9", "--resume", str(b)]) == 2
    _one_line(capsys, "other arguments (setup.")
    assert main(["run", case_file, *ARGS, "--set", "d_p=1e-4", "--resume", str(b)]) == 2
    _one_line(capsys, "other arguments")
    assert main(["run", case_file, *ARGS, "--resume", str(b), "--out", str(tmp_path / "x")]) == 2
    _one_line(capsys, "without --out")
    assert _files(b) == before
    assert main(["run", case_file, *ARGS, "--out", str(b)]) == 2  # a new run into it needs --overwrite
    _one_line(capsys, "--overwrite")


@pytest.mark.parametrize("opt", [["--cells", "8"], ["--preset", "paper"], ["--gravity"], ["--checkpoint-every", "5"],
                                 ["--resume", "x"]])
def test_pic_options_need_model_pic(opt, bad_input):
    bad_input(["run", "S1", *opt], f"{opt[0]} applies to the particle solver only")


def test_bad_pic_values(bad_input):
    bad_input(["run", "S1", "--model", "pic", "--cells", "3"], "cells")
    bad_input(["run", "S1", "--model", "pic", "--preset", "huge"], "preset")
    bad_input(["run", "S1", "--model", "pic", "--checkpoint-every", "0"], "--checkpoint-every")
