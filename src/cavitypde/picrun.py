"""A particle-solver cavity run into an output folder: frames, checkpoints, byte-identical resume.

:func:`run_pic_case` drives a :class:`cavitypde.pic.cavity.CavityRun` (``while not run.done:
run.advance(max_steps=...)``) and writes, into a temporary sibling of the output folder ``DIR``:

* at every output time a VTK frame of the gas and of the parcels (:mod:`cavitypde.io.vtk_pic`,
  ``gas/series.pvd``, ``parcels/series.pvd`` rewritten after each frame);
* every ``checkpoint_every`` coupled steps ``checkpoint.pkl`` (:mod:`cavitypde.io.checkpoint`: the
  pickled run and, in a JSON header, the arguments that determine the result and the frames so far);
* at the end ``timeseries.csv``, ``outline.csv``, ``summary.json``, ``setup.json`` (and figures from the
  ``plot`` callable); the checkpoint is then dropped and the folder installed as ``DIR`` atomically
  (:func:`cavitypde.io.output.atomic_dir`: a new or empty ``DIR`` is renamed into place, an existing one
  is exchanged only with ``overwrite``/``resume``).

**Interrupted or failed.**  SIGINT and SIGTERM are deferred while the loop runs: their handler only
records them, and the loop delivers them (calls the handler that was installed before, e.g. the CLI's,
which raises ``KeyboardInterrupt`` or its terminate exception) between two ``advance`` calls, when the
run, the frames and the checkpoint agree.  The run is then checkpointed and the folder, reduced to
``checkpoint.pkl``, the frames so far and ``RESUME.txt`` (the exact command to continue), is installed
as ``DIR``; the exception is re-raised.  Any other exception (raised inside a step or a writer, state
not trusted) installs the same partial state from the last checkpoint on disk (frames after it
removed: the resumed run writes them again).  A solver failure (``run.status == -1``) ends the same way
and the result (status -1) is returned: resuming a failed run writes the results computed so far.
After a hard kill (SIGKILL, power loss) ``DIR`` is as it was, and the newest checkpoint is in the hidden
sibling ``.DIR.tmp-*``.

**Resume.**  ``resume=True`` requires ``DIR`` to hold a checkpoint whose stored ``arguments`` equal the
new ones (:func:`check_pic_out` says so in one line before anything runs); the frames listed in the
checkpoint are linked (or copied) into a new temporary sibling, the run is unpickled and continues.  The
step sequence of a ``CavityRun`` does not depend on how ``advance`` is chunked and survives pickling, and
no file holds a wall time, so every file of the finished folder is byte-identical to an uninterrupted
run's.

Nothing here imports :mod:`cavitypde.plot` or :mod:`cavitypde.cli` (layers): figures come from a callable
``plot(folder, result)`` the caller passes, the resume command is a string the caller builds.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import threading
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from cavitypde import __version__
from cavitypde.errors import CavityInputError
from cavitypde.io.checkpoint import is_checkpoint, read_checkpoint, read_meta, write_checkpoint
from cavitypde.io.output import atomic_dir, check_out, finite_or_none as _f, jsonable, write_csv, write_json
from cavitypde.io.vtk_pic import GAS, PARCELS, frame_name, write_frame, write_pvd

__all__ = ["run_pic_case", "check_pic_out", "run_arguments", "CHECKPOINT", "RESUME", "KIND",
           "DEFAULT_CHECKPOINT_EVERY", "FINAL_FILES"]

CHECKPOINT = "checkpoint.pkl"
RESUME = "RESUME.txt"
SETUP = "setup.json"
SUMMARY = "summary.json"
KIND = "cavitypde pic cavity run"
#: Coupled steps between two checkpoints (the CLI's ``--checkpoint-every`` default).
DEFAULT_CHECKPOINT_EVERY = 2000
#: Files of a finished run besides the frame folders and figures.
FINAL_FILES = ("timeseries.csv", "outline.csv", SUMMARY, SETUP)
#: Entries an unfinished run's folder may hold.
PARTIAL_ENTRIES = (CHECKPOINT, RESUME, GAS[0], PARCELS[0])


# --------------------------------------------------------------------------- arguments
def _normal(obj):
    """JSON round trip: the form in which arguments are stored and compared."""
    return json.loads(json.dumps(jsonable(obj), sort_keys=True))


def run_arguments(setup, case=None, **cli) -> dict:
    """What determines a run's result: ``setup.to_dict()``, the case (id and every parameter), the
    CLI arguments that change results (``cli``, e.g. preset, cells, t_end_star, gravity, sets) and the
    program version (a checkpoint of another version is not resumed)."""
    args = {"cavitypde_version": __version__, "setup": setup.to_dict()}
    if case is not None:
        args["case"] = case.id
        args["parameters"] = case.params.to_dict()
    if cli:
        args["cli"] = dict(cli)
    return _normal(args)


def _first_difference(a, b, path="") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{path + k}: {'missing' if k not in a else repr(a[k])} there, " \
                       f"{'missing' if k not in b else repr(b[k])} here"
            d = _first_difference(a[k], b[k], f"{path}{k}.")
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            d = _first_difference(x, y, f"{path}{i}.")
            if d:
                return d
        return None
    return None if a == b else f"{path.rstrip('.')}: {a!r} there, {b!r} here"


def _short(s: str, n: int = 160) -> str:
    return s if len(s) <= n else s[: n - 3] + "..."


def check_pic_out(out, *, arguments: Mapping | None, overwrite: bool = False, resume: bool = False) -> str:
    """Check the output folder of a pic run before anything is computed.

    Returns ``"new"`` (a new or empty folder, or an existing one replaced with ``overwrite``),
    ``"resume"`` (``resume`` and ``out`` holds a checkpoint of a run with equal ``arguments``) or
    ``"complete"`` (``resume`` and ``out`` holds the finished run of equal arguments: nothing to do).
    Anything else is a one-line :class:`~cavitypde.errors.CavityInputError` (exit status 2).
    ``arguments=None`` checks everything but the stored arguments (a command calls it so before it
    builds the set-up, and again with the arguments).
    """
    if not resume:
        if not overwrite and is_checkpoint(Path(os.fspath(out)) / CHECKPOINT):
            raise CavityInputError(f"--out {os.fspath(out)!r} holds an unfinished run: continue it with --resume "
                                   f"(see its {RESUME}) or replace it with --overwrite")
        check_out(out, overwrite)
        return "new"
    s = os.fspath(out)
    p = Path(s)
    if not p.is_dir() or p.is_symlink():
        raise CavityInputError(f"--resume {s!r}: no such folder: accepted the folder of an unfinished run "
                               "(it holds checkpoint.pkl and RESUME.txt)")
    check_out(s, True, option="--resume")
    arguments = None if arguments is None else _normal(arguments)
    ck = p / CHECKPOINT
    if ck.is_file():
        meta = read_meta(ck)
        if meta.get("kind") != KIND:
            raise CavityInputError(f"--resume {s!r}: {CHECKPOINT} is not a checkpoint of a pic cavity run")
        _same_arguments(s, meta.get("arguments"), arguments, "the checkpoint")
        foreign = sorted(n for n in set(os.listdir(p)) - set(PARTIAL_ENTRIES) if not _part_file(n))
        for sub, prefix in (GAS, PARCELS):
            if (p / sub).is_dir():
                foreign += [f"{sub}/{n}" for n in sorted(os.listdir(p / sub))
                            if not (_frame_file(n, prefix) or _part_file(n))]
        if foreign:
            raise CavityInputError(f"--resume {s!r} holds files the run did not write ({', '.join(foreign[:3])}): "
                                   "move them away first")
        frames = meta.get("frames")
        if not isinstance(frames, list):
            raise CavityInputError(f"--resume {s!r}: the checkpoint lists no frames (damaged header)")
        for sub, prefix in (GAS, PARCELS):
            missing = [f"{sub}/{frame_name(prefix, k)}" for k in range(len(frames))
                       if not (p / sub / frame_name(prefix, k)).is_file()]
            if missing:
                raise CavityInputError(f"--resume {s!r}: {missing[0]} (listed in the checkpoint) is missing: "
                                       "the folder cannot be continued (start again with --overwrite)")
        return "resume"
    setup_json, summary_json = p / SETUP, p / SUMMARY
    if setup_json.is_file() and summary_json.is_file():
        try:
            stored = json.loads(setup_json.read_text(encoding="utf-8"))
            if stored.get("kind") != KIND:
                raise ValueError("kind")
        except (OSError, ValueError, AttributeError):
            raise CavityInputError(f"--resume {s!r} holds no checkpoint (and no finished pic run)") from None
        _same_arguments(s, stored.get("arguments"), arguments, "the finished run")
        return "complete"
    what = "is empty" if not os.listdir(p) else f"holds no {CHECKPOINT}"
    raise CavityInputError(f"--resume {s!r} {what}: accepted the folder of an unfinished pic run "
                           f"(with {CHECKPOINT} and {RESUME})")


def _part_file(name: str) -> bool:
    """A temporary file of ours (``.NAME.part``), left by a hard kill while it was written."""
    return name.startswith(".") and name.endswith(".part")


def _frame_file(name: str, prefix: str) -> bool:
    stem = name[len(prefix) + 1: -4]
    return name == "series.pvd" or (name.startswith(prefix + "_") and name.endswith(".vtu") and stem.isdigit())


def _same_arguments(s, stored, new, what) -> None:
    if new is not None and stored != new:
        diff = _first_difference(stored, new) if isinstance(stored, dict) else "no stored arguments"
        raise CavityInputError(_short(f"--resume {s!r}: {what} was made with other arguments ({diff}): "
                                      f"give the ones in {RESUME}", 300))


# --------------------------------------------------------------------------- signals
class _Deferred:
    """SIGINT/SIGTERM only recorded while active; :meth:`deliver` hands a recorded one to the handler
    that was installed before (which raises), at a point where the run is consistent."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.pending: list[int] = []
        self.old: dict = {}
        self.live = False  # True: deliver at once (while nothing resumable exists yet, e.g. the bed settles)

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in self.SIGNALS:
                h = signal.getsignal(s)
                if h == signal.SIG_IGN or h is None:  # ignored (nohup, a background job) or not ours: leave it
                    continue
                self.old[s] = h
                signal.signal(s, self._record)
        return self

    def _record(self, signum, frame):
        self.pending.append(signum)
        if self.live:
            self.deliver()

    def deliver(self) -> None:
        """Raise for the first recorded signal the way its previous handler does (no-op if none)."""
        if not self.pending:
            return
        s = self.pending.pop(0)
        h = self.old.get(s, signal.SIG_DFL)
        if callable(h):
            h(s, None)  # e.g. signal.default_int_handler or the CLI's: raises
        elif h == signal.SIG_IGN:
            return
        if s == signal.SIGINT:
            raise KeyboardInterrupt()
        raise SystemExit(128 + int(s))  # SIGTERM with the default action: exit after the checkpoint

    def __exit__(self, *exc):
        for s, h in self.old.items():
            signal.signal(s, h)
        self.old.clear()
        return False


# --------------------------------------------------------------------------- the run
def run_pic_case(setup, out, *, overwrite: bool = False, resume: bool = False,
                 checkpoint_every: int = DEFAULT_CHECKPOINT_EVERY, progress=None,
                 plot: Callable[[Path, Any], None] | None = None, label: str = "", case=None,
                 arguments: Mapping | None = None, resume_command: str | None = None, chunk_steps: int = 1,
                 run_factory: Callable | None = None):
    """Run (or continue) the particle-solver cavity run ``setup`` into folder ``out``.

    Parameters
    ----------
    setup : cavitypde.pic.cavity.PicSetup
        The set-up (:func:`cavitypde.pic.cavity.setup_case`).
    out : path
        Output folder ``DIR`` (see the module docstring for what it holds when).
    overwrite : bool
        Replace an existing non-empty ``DIR`` (only once the new folder is installed).
    resume : bool
        Continue the run checkpointed in ``DIR`` (stored arguments must equal ``arguments``).
    checkpoint_every : int
        Coupled steps between two checkpoints (>= 1); a checkpoint is also written at the start, on
        SIGINT/SIGTERM and at the end.
    progress : cavitypde.progress.Progress, optional
        Updated with the simulated time [s] (total: ``setup.t_end``).
    plot : callable or None/False, optional
        ``plot(folder, result)`` writes figures into the finished folder (frames and csv files already
        there), e.g. ``lambda f, r: cavitypde.plot.pic.run_figures(f, r, case=case, origin=setup.centre)``.
    label : str
        Name of the run in ``RESUME.txt`` (e.g. ``S4``).
    case : cavitypde.cases.Case, optional
        The case (for ``summary.json``: id, geometry, parameters, derived).
    arguments : mapping, optional
        What determines the result (:func:`run_arguments`); default ``run_arguments(setup, case)``.
    resume_command : str, optional
        The command that continues the run, written to ``RESUME.txt``.
    chunk_steps : int
        Steps per ``advance`` call: the latency of Ctrl-C and of the progress report (no effect on results).
    run_factory : callable, optional
        ``run_factory(setup)`` builds the run (default :class:`cavitypde.pic.cavity.CavityRun`).

    Returns
    -------
    PicCavityResult or None
        The run's result (``status`` -1 after a solver failure: ``DIR`` then holds the partial state);
        None if ``resume`` found the run already complete (nothing written).

    Raises
    ------
    CavityInputError
        A refused ``DIR`` or checkpoint (nothing written).
    KeyboardInterrupt, SystemExit, or the caller's SIGTERM exception
        After the partial state was installed as ``DIR``.
    """
    if plot is True or (plot and not callable(plot)):
        raise TypeError("plot: pass a callable plot(folder, result), e.g. a wrapper of "
                        "cavitypde.plot.pic.run_figures (this layer does not import cavitypde.plot), or None/False")
    if not (isinstance(checkpoint_every, (int, np.integer)) and 1 <= checkpoint_every <= 10**9):
        raise CavityInputError(f"--checkpoint-every = {checkpoint_every!r} is out of range: accepted an integer "
                               "in [1, 1e9] [coupled steps]")
    arguments = _normal(arguments if arguments is not None else run_arguments(setup, case))
    state = check_pic_out(out, arguments=arguments, overwrite=overwrite, resume=resume)
    if state == "complete":
        return None
    src = Path(os.path.abspath(out))
    job = _Job(setup, arguments, label, case, resume_command or f"run_pic_case(..., resume=True, out={str(out)!r})",
               max(int(chunk_steps), 1), int(checkpoint_every), progress)
    exc = None
    with _Deferred() as sig:
        with atomic_dir(out, overwrite=overwrite or resume) as work:
            job.work = work
            try:
                sig.live = True  # Ctrl-C while the bed is built or the checkpoint is loaded: stop at once
                if resume:
                    job.resume_from(src)
                else:
                    job.start(run_factory)
                sig.live = False
                result = job.loop(sig)
                if result.status >= 0 or job.resumed_done:  # a failed run resumed: its results so far
                    job.finish(result, plot, sig)
                    # from here to the installation the folder only changes, signals stay recorded
                    for name in (CHECKPOINT, RESUME):
                        (work / name).unlink()
                else:
                    job.partial(consistent=True, reason=f"solver failure: {result.message}")
            except BaseException as e:  # noqa: BLE001 - re-raised after the partial state is installed
                sig.live = False
                if job.run is None or not (work / CHECKPOINT).is_file():
                    raise  # nothing resumable yet: the temporary folder goes, DIR stays as it was
                exc = e
                job.partial(consistent=job.at_safe_point, reason=_reason(e))
    if exc is not None:
        raise exc
    return result


def _reason(exc: BaseException) -> str:
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted (SIGINT)"
    if isinstance(exc, SystemExit) or type(exc).__name__ == "Terminated":
        return "terminated (SIGTERM)"
    text = str(exc).strip().splitlines()
    return f"stopped by {type(exc).__name__}: {text[0] if text else ''}".rstrip(": ")


class _Job:
    """The state of one :func:`run_pic_case` call (the run, its frames, the working folder)."""

    def __init__(self, setup, arguments, label, case, resume_command, chunk, every, progress):
        self.setup, self.arguments, self.label, self.case = setup, arguments, label, case
        self.resume_command, self.chunk, self.every, self.progress = resume_command, chunk, every, progress
        self.run = None
        self.frames: list[float] = []
        self.work: Path | None = None
        self.last_ck = 0
        self.at_safe_point = False
        self.resumed_done = False

    # -- start ---------------------------------------------------------------------------------
    def start(self, factory) -> None:
        if factory is None:
            from cavitypde.pic.cavity import CavityRun as factory
        self.run = factory(self.setup)
        self.frame()  # the initial state
        self.checkpoint()

    def resume_from(self, src: Path) -> None:
        meta, run = read_checkpoint(src / CHECKPOINT)
        if _normal(meta.get("arguments")) != self.arguments:  # changed since check_pic_out
            raise CavityInputError(f"--resume {str(src)!r}: the checkpoint changed while the command started")
        self.frames = [float(t) for t in meta["frames"]]
        for sub, prefix in (GAS, PARCELS):
            (self.work / sub).mkdir()
            for k in range(len(self.frames)):
                _link_or_copy(src / sub / frame_name(prefix, k), self.work / sub / frame_name(prefix, k))
            write_pvd(self.work / sub, [(t, frame_name(prefix, k)) for k, t in enumerate(self.frames)])
        self.run = run
        self.resumed_done = bool(run.done)
        self.last_ck = run.n_steps
        self.checkpoint()

    # -- loop ----------------------------------------------------------------------------------
    def loop(self, sig: _Deferred):
        run = self.run
        if self.progress is not None:
            self.progress.start_at(run.t)         # a resumed run: the ETA from this process's rate
        while not run.done:
            self.at_safe_point = True
            sig.deliver()
            self.at_safe_point = False
            left = self.every - (run.n_steps - self.last_ck)
            at = run.advance(max_steps=max(1, min(self.chunk, left)))
            if at:
                self.frame()
            if run.n_steps - self.last_ck >= self.every:
                self.checkpoint()
            if self.progress is not None:
                self.progress.update(run.t, f"step {run.n_steps}")
        self.at_safe_point = True
        sig.deliver()
        if not self.frames or self.frames[-1] != run.t:  # t_end that is no output time, or a failure
            self.frame()
        self.checkpoint()
        return run.result()

    def frame(self) -> None:
        times = self.frames + [float(self.run.t)]
        write_frame(self.work, len(self.frames), self.run.snapshot(), times)
        self.frames = times

    def meta(self) -> dict:
        run = self.run
        return {"kind": KIND, "arguments": self.arguments, "frames": self.frames, "t_s": float(run.t),
                "n_steps": int(run.n_steps), "done": bool(run.done), "status": int(run.status),
                "message": str(run.message)}

    def checkpoint(self) -> None:
        write_checkpoint(self.work / CHECKPOINT, self.run, self.meta())
        self.last_ck = self.run.n_steps
        self.resume_text("running")

    # -- the end -------------------------------------------------------------------------------
    def finish(self, result, plot, sig: _Deferred) -> None:
        work = self.work
        steps = [lambda: write_csv(work / "timeseries.csv", result.columns()),
                 lambda: write_csv(work / "outline.csv", result.outline()),
                 lambda: write_json(work / SUMMARY, summary(result, self.setup, self.case, self.run)),
                 lambda: write_json(work / SETUP, {"kind": KIND, "arguments": self.arguments})]
        if plot:
            steps.append(lambda: plot(work, result))
        for step in steps:
            step()
            sig.deliver()  # the done checkpoint is on disk: an interrupt here is resumable

    def partial(self, consistent: bool, reason: str) -> None:
        """Reduce the working folder to checkpoint + frames + RESUME.txt."""
        work = self.work
        if consistent and self.run is not None:
            write_checkpoint(work / CHECKPOINT, self.run, self.meta())
        meta = read_meta(work / CHECKPOINT)
        self.frames = [float(t) for t in meta["frames"]]
        for name in os.listdir(work):
            if name not in PARTIAL_ENTRIES:
                _remove(work / name)
        for sub, prefix in (GAS, PARCELS):
            keep = {frame_name(prefix, k) for k in range(len(self.frames))} | {"series.pvd"}
            (work / sub).mkdir(exist_ok=True)
            for name in os.listdir(work / sub):
                if name not in keep:
                    _remove(work / sub / name)
            write_pvd(work / sub, [(t, frame_name(prefix, k)) for k, t in enumerate(self.frames)])
        self.resume_text(reason, meta)

    def resume_text(self, reason: str, meta: Mapping | None = None) -> None:
        meta = meta or self.meta()
        t = meta["t_s"]
        tc = self.case.params.t_c if self.case is not None else None
        when = f"t = {t:.6g} s" + (f" (t* = {t / tc:.4g})" if tc else "") + f", after {meta['n_steps']} coupled steps"
        lines = [f"This folder holds an UNFINISHED cavitypde particle-solver run{' of ' + self.label if self.label else ''}.",
                 f"State: {reason}; checkpoint at {when}, end at t = {self.setup.t_end:.6g} s; "
                 f"{len(meta['frames'])} VTK frame(s) so far in gas/ and parcels/ (series.pvd opens in ParaView).",
                 "",
                 "Continue it (with the same arguments; the files are then byte-identical to an uninterrupted run):",
                 "",
                 f"    {self.resume_command}",
                 ""]
        if meta.get("done") and meta.get("status", 0) < 0:
            lines[1:1] = [f"The solver failed: {meta.get('message', '')}",
                          "Continuing writes the results computed up to the failure (exit status 3 again)."]
        lines += ["checkpoint.pkl is the pickled solver state: resume only from a checkpoint this program wrote."]
        tmp = self.work / f".{RESUME}.part"
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
        os.replace(tmp, self.work / RESUME)


def _link_or_copy(a: Path, b: Path) -> None:
    try:
        os.link(a, b)  # every later write goes to a new name or os.replace: the link is never written through
    except OSError:
        shutil.copy2(a, b)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)


# --------------------------------------------------------------------------- summary.json


def _critical_time(cols, case) -> dict:
    """t_cr* measured on the output samples: the first output time from which on |P* - 1| stays below
    CRITICAL_OVERPRESSURE (None if the last sample is still above it), beside the model's estimate."""
    from cavitypde.params import CRITICAL_OVERPRESSURE

    t, P = np.asarray(cols.get("t_star", ()), float), np.asarray(cols.get("P_star", ()), float)
    above = np.flatnonzero(~(np.abs(P - 1.0) < CRITICAL_OVERPRESSURE))
    measured = None
    if t.size and not above.size:
        measured = float(t[0])
    elif t.size and above[-1] + 1 < t.size:
        measured = float(t[above[-1] + 1])
    return {"t_cr_star_measured": measured, "t_cr_star_estimate": case.params.t_cr_star if case is not None else None,
            "threshold_abs_P_star_minus_1": CRITICAL_OVERPRESSURE, "source": "output samples"}


def summary(result, setup, case=None, run=None) -> dict:
    """The ``summary.json`` content of a pic run: like the ODE run's (docs/outputs.md), from the solver's
    result; no wall time (the file of a resumed run is byte-identical)."""
    cols = result.columns()
    n = len(cols.get("t_s", ()))
    buried = "R_eff_m" in cols
    r, rs = ("R_eff_m", "R_eff_star") if buried else ("R_cavity_m", "R_star")
    final = None
    if n:
        final = {k: _f(cols[k][-1]) for k in ("t_s", "t_star", r, rs, "Rdot_cavity_m_s", "P_cavity_Pa", "P_star",
                                               "R_outer_m") if k in cols}
    ex = {k: _f(v) if not isinstance(v, str) else v for k, v in dict(getattr(result, "extrema", None) or {}).items()}
    if case is not None:
        p = case.params
        for k in ("P_max", "P_min"):
            if ex.get(f"{k}_Pa") is not None and f"{k}_star" not in ex:
                ex[f"{k}_star"] = ex[f"{k}_Pa"] / p.P0
        if ex.get("R_max_m") is not None and "R_max_star" not in ex:
            ex["R_max_star"] = ex["R_max_m"] / p.L
    if ex:
        ex.setdefault("source", "solver (every coupled step)")
    out = {"cavitypde_version": __version__}
    if case is not None:
        out.update({"case": case.id, "geometry": case.geometry})
    out["model"] = "pic"
    if case is not None:
        out.update({"parameters": case.params.to_dict(), "derived": case.params.derived()})
    out["setup"] = setup.to_dict()
    out["solver"] = {"status": int(result.status), "success": bool(result.success), "message": str(result.message),
                     "n_steps": int(run.n_steps) if run is not None else None, "n_output_points": int(n)}
    out["critical_time"] = _critical_time(cols, case)
    out["final"] = final
    out["extrema"] = ex or {"source": "none: the solver reports no extrema"}
    out["peak_P_star"] = ex.get("P_max_star")
    return out
