"""Output of particle-solver runs: VTK frames (meshio/pyvista round trip, ParaView collections),
checkpoint files, and the folder semantics of :func:`cavitypde.picrun.run_pic_case` (interrupt, failure,
resume byte-identical) on a small deterministic stand-in for ``CavityRun``.

The stand-in (:class:`ToyRun`) keeps the ``CavityRun`` contract that the pipeline relies on
(``advance(max_steps)`` stops at output times, chunking-independent, picklable, ``snapshot()``,
``result()``) with a few float operations per step, so these tests exercise every path of the pipeline
(including a failure inside a step and a solver failure, which the real solver does not produce on
demand) in well under a second each.  tests/cli/test_run_pic.py runs the real solver through the CLI.
"""

from __future__ import annotations

import json
import os
import signal
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pytest

from cavitypde.errors import CavityInputError
from cavitypde.io.checkpoint import MAGIC, read_checkpoint, read_meta, write_checkpoint
from cavitypde.io.vtk_pic import edges_from_centres, gas_mesh, parcel_mesh, pvd_entries, read_series, write_frame
from cavitypde.picrun import CHECKPOINT, RESUME, check_pic_out, run_pic_case
from cavitypde.result import SolverResult


# --------------------------------------------------------------------------- a synthetic snapshot
def _snapshot(nx=5, ny=3, n=7, seed=0, t=0.0):
    rng = np.random.default_rng(seed)
    x_c = 0.1 + 0.004 * (np.arange(nx) + 0.5)
    y_c = -0.02 + 0.004 * (np.arange(ny) + 0.5)
    shape = (nx, ny)
    return {"t": t, "x_c": x_c, "y_c": y_c, "rho": rng.uniform(1, 2, shape), "u": rng.normal(size=shape),
            "v": rng.normal(size=shape), "P": rng.uniform(1e5, 2e5, shape), "T": rng.uniform(290, 310, shape),
            "alpha_g": rng.uniform(0.4, 1, shape), "x_p": rng.uniform(0.1, 0.12, (n, 2)),
            "v_p": rng.normal(size=(n, 2)), "r_p": rng.uniform(1e-4, 2e-4, n), "id_p": rng.permutation(n) + 100}


def test_edges_from_centres():
    np.testing.assert_allclose(edges_from_centres([0.5, 1.5, 2.5]), [0, 1, 2, 3])
    with pytest.raises(ValueError, match="at least 2"):
        edges_from_centres([1.0])
    with pytest.raises(ValueError, match="uniform"):
        edges_from_centres([0.0, 1.0, 3.0])


def test_gas_frame_roundtrip_through_meshio(tmp_path):
    snap = _snapshot()
    write_frame(tmp_path, 0, snap, [0.0])
    (t, m), = read_series(tmp_path / "gas" / "series.pvd")
    assert t == 0.0
    nx, ny = snap["rho"].shape
    back = lambda a: np.asarray(a).reshape(ny, nx).T  # x-fastest numbering -> [i, j]
    cd = {k: v[0] for k, v in m.cell_data.items()}
    assert set(cd) == {"rho_kg_m3", "velocity_m_s", "P_Pa", "T_K", "alpha_g"}
    for name, key in (("rho_kg_m3", "rho"), ("P_Pa", "P"), ("T_K", "T"), ("alpha_g", "alpha_g")):
        np.testing.assert_array_equal(back(cd[name]), snap[key])
    np.testing.assert_array_equal(back(cd["velocity_m_s"][:, 0]), snap["u"])
    np.testing.assert_array_equal(back(cd["velocity_m_s"][:, 1]), snap["v"])
    np.testing.assert_array_equal(cd["velocity_m_s"][:, 2], 0.0)
    # cell (i, j) has the centre (x_c[i], y_c[j]): the mean of its four nodes
    quads = m.cells_dict["quad"]
    centres = m.points[quads].mean(axis=1)
    np.testing.assert_allclose(back(centres[:, 0]), np.repeat(snap["x_c"][:, None], ny, 1), rtol=1e-14)
    np.testing.assert_allclose(back(centres[:, 1]), np.repeat(snap["y_c"][None, :], nx, 0), rtol=1e-14)


def test_parcel_frame_roundtrip_through_meshio(tmp_path):
    snap = _snapshot()
    write_frame(tmp_path, 0, snap, [0.0])
    (t, m), = read_series(tmp_path / "parcels" / "series.pvd")
    np.testing.assert_array_equal(m.points[:, :2], snap["x_p"])
    np.testing.assert_array_equal(m.points[:, 2], 0.0)
    assert m.cells_dict["vertex"].ravel().tolist() == list(range(7))
    pd = m.point_data
    np.testing.assert_array_equal(pd["velocity_m_s"][:, :2], snap["v_p"])
    np.testing.assert_array_equal(pd["radius_m"], snap["r_p"])
    np.testing.assert_array_equal(pd["id"], snap["id_p"])
    assert pd["id"].dtype.kind == "i"
    np.testing.assert_allclose(pd["speed_m_s"], np.linalg.norm(snap["v_p"], axis=1), rtol=1e-15)


def test_empty_parcel_set_is_a_valid_frame(tmp_path):
    import pyvista as pv  # meshio 5.3 cannot read an empty grid back (its own limitation); VTK can

    snap = _snapshot(n=0)
    write_frame(tmp_path, 0, snap, [0.0])
    m = pv.read(str(tmp_path / "parcels" / "parcels_0000.vtu"))
    assert m.n_points == 0 and "radius_m" in m.point_data


def test_pvd_is_paraview_xml_with_relative_paths_and_opens_in_pyvista(tmp_path):
    import pyvista as pv

    times = [0.0, 1.5e-3, 3e-3]
    for k, t in enumerate(times):
        write_frame(tmp_path, k, _snapshot(seed=k, t=t), times[: k + 1])
    for sub in ("gas", "parcels"):
        root = ET.parse(tmp_path / sub / "series.pvd").getroot()
        assert root.tag == "VTKFile" and root.get("type") == "Collection"
        sets = list(root.find("Collection"))
        assert [float(d.get("timestep")) for d in sets] == times
        assert [d.get("file") for d in sets] == [f"{sub}_{k:04d}.vtu" for k in range(3)]  # relative
        assert sorted(os.listdir(tmp_path / sub)) == sorted(["series.pvd"] + [d.get("file") for d in sets])
        reader = pv.get_reader(str(tmp_path / sub / "series.pvd"))
        assert np.allclose(reader.time_values, times)
        reader.set_active_time_value(times[1])
        mesh = reader.read()[0]
        if sub == "gas":
            assert mesh.n_cells == 15
            np.testing.assert_allclose(np.sort(mesh.cell_data["P_Pa"]), np.sort(_snapshot(seed=1)["P"].ravel()))
        else:
            assert mesh.n_points == 7
            np.testing.assert_array_equal(np.sort(mesh.point_data["id"]), np.sort(_snapshot(seed=1)["id_p"]))
    # the collection lists the file that is there, found from another working folder too
    assert all(f.is_file() for _, f in pvd_entries(tmp_path / "gas" / "series.pvd"))


def test_frame_needs_its_times(tmp_path):
    with pytest.raises(ValueError, match="needs 2 times"):
        write_frame(tmp_path, 1, _snapshot(), [0.0])


# --------------------------------------------------------------------------- checkpoint files
def test_checkpoint_roundtrip_and_header_without_unpickling(tmp_path):
    f = tmp_path / "c.pkl"
    state = {"a": np.arange(5.0), "b": [1, 2]}
    write_checkpoint(f, state, {"kind": "x", "t": np.float64(0.5)})
    assert f.read_bytes().startswith(MAGIC)
    assert read_meta(f) == {"kind": "x", "t": 0.5}
    meta, back = read_checkpoint(f)
    np.testing.assert_array_equal(back["a"], state["a"])
    assert back["b"] == [1, 2] and meta["kind"] == "x"
    assert not list(tmp_path.glob(".*part"))


@pytest.mark.parametrize("damage, needle", [
    (lambda b: b"hello world\n", "not a cavitypde checkpoint"),
    (lambda b: b[:-10], "truncated or damaged"),
    (lambda b: b[:-1] + bytes([b[-1] ^ 1]), "truncated or damaged"),
    (lambda b: MAGIC + b"{not json\n" + b, "header is damaged"),
    (lambda b: b"", "not a cavitypde checkpoint"),
])
def test_damaged_checkpoint_is_one_line_input_error(tmp_path, damage, needle):
    f = tmp_path / "c.pkl"
    write_checkpoint(f, list(range(100)), {"kind": "x"})
    f.write_bytes(damage(f.read_bytes()))
    with pytest.raises(CavityInputError, match=needle) as e:
        read_checkpoint(f)
    assert "\n" not in str(e.value)


def test_checkpoint_write_keeps_the_old_one_when_it_fails(tmp_path):
    f = tmp_path / "c.pkl"
    write_checkpoint(f, [1], {"kind": "x"})

    class Unpicklable:
        def __reduce__(self):
            raise RuntimeError("no")

    with pytest.raises(RuntimeError):
        write_checkpoint(f, Unpicklable(), {"kind": "y"})
    assert read_checkpoint(f) == ({"kind": "x"}, [1])


# --------------------------------------------------------------------------- a stand-in run
@dataclass(frozen=True)
class ToySetup:
    t_end: float = 1.0
    t_out: tuple = (0.0, 0.2, 0.45, 0.7, 1.0)
    dt: float = 0.037
    fail_at_step: int = -1  # the solver reports a failure (status -1) at this step

    def to_dict(self):
        return asdict(self)


@dataclass
class ToyResult(SolverResult):
    status: int
    message: str
    t: np.ndarray
    rows: list
    extrema: dict

    def columns(self):
        a = np.array(self.rows)
        return {"t_s": a[:, 0], "R_cavity_m": a[:, 1], "P_cavity_Pa": a[:, 2], "t_star": a[:, 0] / 2.0,
                "R_star": a[:, 1] / 0.1, "P_star": a[:, 2] / 1e5}

    def outline(self):
        a = np.array(self.rows)
        th = np.linspace(0, np.pi, 3)
        return {"t_s": np.repeat(a[:, 0], 3), "theta_rad": np.tile(th, len(a)),
                "R_cavity_m": np.repeat(a[:, 1], 3) * (1 + 0.1 * np.tile(np.cos(th), len(a)))}


class ToyRun:
    """Deterministic stand-in of CavityRun: parcels drift and damp, the gas pressure oscillates."""

    crash_at_step = -1  # class attribute (not in the pickled state): raise inside a step

    def __init__(self, setup):
        rng = np.random.default_rng(3)
        self.setup, self.t, self.n_steps, self.status, self.message = setup, 0.0, 0, 0, "running"
        self.x = rng.uniform(0, 0.04, (9, 2))
        self.v = rng.normal(size=(9, 2))
        self.P = rng.uniform(1e5, 1.2e5, (4, 3))
        self.k = 1  # next output
        self.rows = [self._row()]
        self.P_max = (float(self.P.max()), 0.0)

    @property
    def done(self):
        return self.status != 0 or self.t >= self.setup.t_end

    def _row(self):
        return (self.t, float(np.mean(np.hypot(*self.x.T))), float(self.P.mean()))

    def advance(self, max_steps=None):
        taken = 0
        while not self.done and (max_steps is None or taken < max_steps):
            if self.n_steps == type(self).crash_at_step:
                self.x[0] = np.nan  # half-done step, then an exception: the state is not to be trusted
                raise RuntimeError("toy crash inside a step")
            stop = self.setup.t_out[self.k]
            dt = min(self.setup.dt, stop - self.t)
            self.x = self.x + dt * self.v
            self.v = self.v * (1 - 0.3 * dt)
            self.P = 1e5 + (self.P - 1e5) * np.cos(3 * dt) + 50 * dt
            self.t = stop if dt == stop - self.t else self.t + dt
            self.n_steps += 1
            taken += 1
            if self.P.max() > self.P_max[0]:
                self.P_max = (float(self.P.max()), self.t)
            if self.n_steps == self.setup.fail_at_step:
                self.status, self.message = -1, f"toy failure at t = {self.t:.3g} s"
                return False
            if self.t == stop:
                self.rows.append(self._row())
                self.k += 1
                if self.t >= self.setup.t_end:
                    self.message = "reached t_end"
                return True
        return False

    def snapshot(self):
        return {"t": self.t, "x_c": np.array([0.005, 0.015, 0.025, 0.035]), "y_c": np.array([0.005, 0.015, 0.025]),
                "rho": self.P / 8.6e4, "u": self.P * 0 + 0.1, "v": self.P * 0 - 0.2, "P": self.P, "T": self.P / 345.0,
                "alpha_g": np.full(self.P.shape, 0.5), "x_p": self.x, "v_p": self.v, "r_p": np.full(9, 1e-3),
                "id_p": np.arange(9)}

    def result(self):
        return ToyResult(self.status, self.message, np.array([r[0] for r in self.rows]), list(self.rows),
                         {"P_max_Pa": self.P_max[0], "t_P_max_s": self.P_max[1]})


def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _run(out, setup=ToySetup(), **kw):
    kw.setdefault("checkpoint_every", 4)
    kw.setdefault("chunk_steps", 1)
    return run_pic_case(setup, out, run_factory=ToyRun, label="toy", resume_command="RESUME-ME", **kw)


def _interrupt_after(monkeypatch, n, sig=signal.SIGINT):
    """A real signal to this process during step ``n`` (inside ``advance``), as Ctrl-C or kill would send."""
    real = ToyRun.advance

    def advance(self, max_steps=None):
        if self.n_steps <= n < self.n_steps + (max_steps or 10**9):
            out = real(self, max_steps=n + 1 - self.n_steps)
            os.kill(os.getpid(), sig)
            return out
        return real(self, max_steps)

    monkeypatch.setattr(ToyRun, "advance", advance)


def _no_temp(parent):
    assert not [p.name for p in parent.iterdir() if ".tmp-" in p.name or ".old-" in p.name]


FINAL = {"timeseries.csv", "outline.csv", "summary.json", "setup.json", "gas", "parcels"}


def test_finished_run_files(tmp_path):
    res = _run(tmp_path / "A")
    a = tmp_path / "A"
    assert res.success and set(os.listdir(a)) == FINAL
    n_frames = len(ToySetup().t_out)
    assert sorted(os.listdir(a / "gas")) == [f"gas_{k:04d}.vtu" for k in range(n_frames)] + ["series.pvd"]
    assert [t for t, _ in pvd_entries(a / "parcels" / "series.pvd")] == list(ToySetup().t_out)
    s = json.loads((a / "summary.json").read_text())
    assert s["model"] == "pic" and s["solver"]["status"] == 0 and s["setup"]["t_out"] == list(ToySetup().t_out)
    assert s["final"]["t_s"] == 1.0 and s["extrema"]["P_max_Pa"] == res.extrema["P_max_Pa"]
    assert s["solver"]["n_steps"] == 29  # the toy's steps: ceil(0.2/dt) + ceil(0.25/dt) + ceil(.25/dt) + ceil(.3/dt)
    _no_temp(tmp_path)


def test_interrupt_then_resume_is_byte_identical(tmp_path, monkeypatch):
    _run(tmp_path / "A")
    with monkeypatch.context() as m:
        _interrupt_after(m, 10)
        with pytest.raises(KeyboardInterrupt):
            _run(tmp_path / "B")
    b = tmp_path / "B"
    assert set(os.listdir(b)) == {CHECKPOINT, RESUME, "gas", "parcels"}
    meta = read_meta(b / CHECKPOINT)
    assert meta["n_steps"] == 11 and not meta["done"]  # checkpointed where the signal was delivered
    assert len(meta["frames"]) == 2  # t = 0 and 0.2 (step 6); 0.45 is step 13
    assert sorted(os.listdir(b / "gas")) == ["gas_0000.vtu", "gas_0001.vtu", "series.pvd"]
    assert "RESUME-ME" in (b / RESUME).read_text() and "interrupted" in (b / RESUME).read_text()
    _no_temp(tmp_path)
    res = _run(b, resume=True, checkpoint_every=7, chunk_steps=3)  # other chunking: same bytes
    assert res.success and _files(tmp_path / "A") == _files(b)
    _no_temp(tmp_path)
    assert _run(b, resume=True) is None  # already complete: nothing rewritten
    assert _files(tmp_path / "A") == _files(b)


def test_sigterm_with_default_action_checkpoints_and_exits_143(tmp_path, monkeypatch):
    _run(tmp_path / "A")
    old = signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        with monkeypatch.context() as m:
            _interrupt_after(m, 3, signal.SIGTERM)
            with pytest.raises(SystemExit) as e:
                _run(tmp_path / "B")
    finally:
        signal.signal(signal.SIGTERM, old)
    assert e.value.code == 143
    assert "terminated" in (tmp_path / "B" / RESUME).read_text()
    assert read_meta(tmp_path / "B" / CHECKPOINT)["n_steps"] == 4
    _run(tmp_path / "B", resume=True)
    assert _files(tmp_path / "A") == _files(tmp_path / "B")


def test_exception_inside_a_step_falls_back_to_the_last_checkpoint(tmp_path, monkeypatch):
    _run(tmp_path / "A")
    monkeypatch.setattr(ToyRun, "crash_at_step", 14)
    with pytest.raises(RuntimeError, match="toy crash"):
        _run(tmp_path / "B", checkpoint_every=5)
    b = tmp_path / "B"
    meta = read_meta(b / CHECKPOINT)
    assert meta["n_steps"] == 10 and len(meta["frames"]) == 2  # not the half-done step 14 (frame 2 was at 13)
    assert sorted(os.listdir(b / "gas")) == ["gas_0000.vtu", "gas_0001.vtu", "series.pvd"]
    assert [t for t, _ in pvd_entries(b / "gas" / "series.pvd")] == [0.0, 0.2]
    assert "RuntimeError" in (b / RESUME).read_text()
    monkeypatch.setattr(ToyRun, "crash_at_step", -1)
    _run(b, resume=True)
    assert _files(tmp_path / "A") == _files(b)


def test_solver_failure_keeps_a_resumable_partial_state(tmp_path):
    setup = ToySetup(fail_at_step=17)
    res = _run(tmp_path / "F", setup)
    f = tmp_path / "F"
    assert res.status == -1 and "toy failure" in res.message
    assert set(os.listdir(f)) == {CHECKPOINT, RESUME, "gas", "parcels"}
    text = (f / RESUME).read_text()
    assert "toy failure" in text and "RESUME-ME" in text
    assert [t for t, _ in pvd_entries(f / "gas" / "series.pvd")][-1] == pytest.approx(0.45 + 4 * 0.037, rel=1e-12)
    res2 = _run(f, setup, resume=True)  # writes what was computed, still a failure
    assert res2.status == -1 and set(os.listdir(f)) == FINAL
    assert json.loads((f / "summary.json").read_text())["solver"]["status"] == -1


def test_interrupt_before_the_first_checkpoint_leaves_nothing(tmp_path, monkeypatch):
    def boom(setup):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_pic_case(ToySetup(), tmp_path / "B", run_factory=boom)
    assert not (tmp_path / "B").exists()
    _no_temp(tmp_path)


def test_overwrite_replaces_and_new_refuses_nonempty(tmp_path):
    d = tmp_path / "D"
    d.mkdir()
    (d / "mine.txt").write_text("user")
    with pytest.raises(CavityInputError, match="--overwrite"):
        _run(d)
    assert os.listdir(d) == ["mine.txt"]
    _run(d, overwrite=True)
    assert set(os.listdir(d)) == FINAL


def test_bad_resume_targets_are_refused_before_anything_runs(tmp_path, monkeypatch):
    args = {"setup": ToySetup().to_dict()}
    with pytest.raises(CavityInputError, match="no such folder"):
        check_pic_out(tmp_path / "nope", arguments=args, resume=True)
    (tmp_path / "empty").mkdir()
    with pytest.raises(CavityInputError, match="is empty"):
        check_pic_out(tmp_path / "empty", arguments=args, resume=True)
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / CHECKPOINT).write_text("not one")
    with pytest.raises(CavityInputError, match="not a cavitypde checkpoint"):
        check_pic_out(tmp_path / "junk", arguments=args, resume=True)
    with monkeypatch.context() as m:
        _interrupt_after(m, 5)
        with pytest.raises(KeyboardInterrupt):
            _run(tmp_path / "B")
    other = ToySetup(dt=0.05)
    with pytest.raises(CavityInputError, match=r"other arguments \(setup.dt: 0.037 there, 0.05 here\)"):
        _run(tmp_path / "B", other, resume=True)
    (tmp_path / "B" / "notes.txt").write_text("mine")
    with pytest.raises(CavityInputError, match="files the run did not write"):
        _run(tmp_path / "B", resume=True)
    assert (tmp_path / "B" / "notes.txt").read_text() == "mine"
    os.remove(tmp_path / "B" / "notes.txt")
    _run(tmp_path / "B", resume=True)
    with pytest.raises(CavityInputError, match="finished run was made with other arguments"):
        _run(tmp_path / "B", other, resume=True)


def test_checkpoint_every_out_of_range(tmp_path):
    with pytest.raises(CavityInputError, match="--checkpoint-every"):
        _run(tmp_path / "A", checkpoint_every=0)
    assert not (tmp_path / "A").exists()
