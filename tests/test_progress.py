"""Progress reports: plain lines off a terminal (no carriage returns), silenced by set_quiet."""

import io

from cavitypde import progress
from cavitypde.progress import Progress, steps


def test_plain_lines_off_a_terminal_with_eta_only_once_it_means_something(monkeypatch):
    clock = [0.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: clock[0])
    buf = io.StringIO()
    with Progress(100.0, "S4", "s", stream=buf, min_interval=0.0) as bar:
        clock[0] = 0.5
        bar.update(1e-6)   # at 0.5 s: no ETA from the first moments
        clock[0] = 10.0
        bar.update(50.0)   # at 10 s, half done: eta 10 s
        clock[0] = 20.0
        bar.update(100.0)
    lines = buf.getvalue().splitlines()
    assert "\r" not in buf.getvalue() and len(lines) == 3
    assert "eta" not in lines[0]
    assert lines[1].startswith("S4:  50% 50/100 s") and "eta 10 s" in lines[1]
    assert lines[2].startswith("S4: 100%") and "eta" not in lines[2]


def test_throttled_but_the_last_report_always_written():
    buf = io.StringIO()
    with Progress(10.0, "run", "s", stream=buf, min_interval=3600.0) as bar:
        for v in range(1, 11):
            bar.update(float(v))
    lines = buf.getvalue().splitlines()
    assert len(lines) == 2 and lines[-1].startswith("run: 100%")


def test_quiet_silences_and_steps_yields_every_item():
    buf = io.StringIO()
    progress.set_quiet(True)
    try:
        with Progress(2, "demo", "step", stream=buf) as bar:
            bar.step()
            bar.step()
    finally:
        progress.set_quiet(False)
    assert buf.getvalue() == "" and not progress.is_quiet()
    assert list(steps(["a", "b"], "x", enabled=False)) == ["a", "b"]


def test_resumed_work_eta_counts_only_this_process(monkeypatch):
    """A run continued from a checkpoint at 60 % that does 20 % more in 10 s has 10 s left (the old
    estimate credited this process with the earlier 60 % and said 2.5 s)."""
    clock = [0.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: clock[0])
    buf = io.StringIO()
    with Progress(100.0, "N1", "s", stream=buf, min_interval=0.0) as bar:
        bar.start_at(60.0)
        clock[0] = 10.0
        bar.update(80.0)
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("N1:  60% 60/100 s") and "eta" not in lines[0]
    assert lines[1].startswith("N1:  80% 80/100 s") and "eta 10 s" in lines[1], lines


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_terminal_bar_starts_where_resumed_work_starts():
    buf = _Terminal()
    with Progress(100.0, "N1", "s", stream=buf) as bar:
        bar.start_at(60.0)
        bar.update(70.0)
    out = buf.getvalue()
    assert "60/100 s" in out and "| 0/100 s" not in out        # (tqdm redraws at most every 0.1 s)
