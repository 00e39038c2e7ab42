"""Property-based fuzz of ``cavitypde run``: random ``--set`` values over every float field (including 0,
nan, inf, 1e300, 1e-300 and negatives) and random ``--out`` targets.  Whatever happens: exit status in
{0, 2, 3}, no traceback, exactly one stderr line for bad input, and a user's file is never touched.

Bounded: 40 examples, each a short run (``--t-end 0.05``); about 20-40 s on 2 shared cores.
"""

import dataclasses
import hashlib
import os

from hypothesis import HealthCheck, event, given, settings, strategies as st

from cavitypde.cli.main import main
from cavitypde.params import Params

FLOAT_FIELDS = [f.name for f in dataclasses.fields(Params) if str(f.type).startswith("float")]
SPECIAL = ["0", "nan", "inf", "-inf", "1e300", "1e-300", "-1", "-1e-300", "1", "0.5"]

values = st.one_of(st.sampled_from(SPECIAL),
                   st.floats(allow_nan=True, allow_infinity=True, width=64).map(repr))
#: plausible values: a field's S1 value (or default) times a factor in [0.5, 2]
_S1 = {"Q_E": 5.6e4, "d_p": 9e-5, "R_m0": 0.032, "D_b": 0.032, "t_inj": 0.1}
_BASE = {f.name: _S1.get(f.name, f.default) for f in dataclasses.fields(Params) if f.name in FLOAT_FIELDS}
plausible = st.tuples(st.sampled_from(FLOAT_FIELDS), st.floats(0.5, 2.0)).map(
    lambda kf: (kf[0], repr(_BASE[kf[0]] * kf[1])))
targets = st.sampled_from([".", "..", "", "user.txt", "full", "new/nested/deeper", "new2", "full/inner"])


def _digest(root):
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in root.rglob("*") if p.is_file()}


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(sets=st.lists(st.one_of(st.tuples(st.sampled_from(FLOAT_FIELDS), values), plausible), max_size=3),
       target=targets, overwrite=st.booleans())
def test_run_fuzz(tmp_path_factory, capsys, sets, target, overwrite):
    root = tmp_path_factory.mktemp("fuzz")
    work = root / "work"
    (work / "full").mkdir(parents=True)
    (work / "full" / "keep.txt").write_text("user data in a folder")
    (work / "user.txt").write_text("user file")
    (root / "sibling.txt").write_text("beside the working folder")
    before = _digest(root)
    argv = ["-q", "run", "S1", "--t-end", "0.05", "--out", target] + (["--overwrite"] if overwrite else [])
    for k, v in sets:
        argv += ["--set", f"{k}={v}"]
    old = os.getcwd()
    os.chdir(work)
    try:
        code = main(argv)
    finally:
        os.chdir(old)
    err = capsys.readouterr().err
    event(f"exit {code}")
    if code == 3:
        event(err.strip())
    assert code in (0, 2, 3), (argv, code, err)
    assert "Traceback" not in err, err
    if code == 2:
        assert err.count("\n") == 1, err
    after = _digest(root)
    for name, h in before.items():
        if overwrite and target == "full" and name.startswith("work/full/") and code == 0:
            continue  # --overwrite on the user's own folder: replaced by request, and only after success
        assert after.get(name) == h, (argv, name, err)
    assert not [p for p in root.rglob(".*tmp-*")], argv
