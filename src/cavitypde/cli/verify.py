"""``cavitypde verify NAME [--cells N] [--cfl C] [--out DIR]``: run a verification problem of the gas solver.

Writes ``DIR/result.json`` (measured error, tolerance, pass/fail and details), ``DIR/profile.csv`` and
``DIR/figure.png``; ``verify all`` runs every problem (``DIR/NAME/...``) and prints a table.  Exit status
0 when every check passes, 1 otherwise, 2 on bad input.
"""

from __future__ import annotations

import time

from cavitypde.errors import CavityInputError

COMMANDS = (("verify", "run a verification problem of the CMP-PIC gas solver (or 'all')"),)


def add_args(name, parser):
    from cavitypde.verify import PROBLEMS

    parser.add_argument("problem", metavar="NAME",
                        help="one of: " + ", ".join(list(PROBLEMS) + ["all"]))
    parser.add_argument("--cells", type=int, default=None,
                        help="cells along the problem's main axis (default: the problem's own)")
    parser.add_argument("--cfl", type=float, default=None,
                        help="Courant number in (0, 1] (default: the problem's own)")
    parser.add_argument("--out", default=None, help="output folder (default: out/verify/NAME)")


def _row(res, seconds):
    return (f"{res['name']:<15} {'PASS' if res['passed'] else 'FAIL':<5} {res['error']:>11.4g} "
            f"{res['tolerance']:>11.4g} {seconds:>7.1f}  {res['metric']}")


def run(name, args):
    from cavitypde.io.output import atomic_dir
    from cavitypde.verify import PROBLEMS, check_cells, get, run as run_problem, write_outputs

    if args.cells is not None and args.cells <= 0:
        raise CavityInputError(f"--cells = {args.cells} is out of range: accepted a positive integer")
    if args.cfl is not None and not 0.0 < args.cfl <= 1.0:
        raise CavityInputError(f"--cfl = {args.cfl} is out of range: accepted 0 < cfl <= 1")
    names = list(PROBLEMS) if args.problem == "all" else [args.problem]
    for n in names:
        get(n)                                   # unknown names and bad sizes fail before any output
        check_cells(n, args.cells)
    out = args.out or ("out/verify" if args.problem == "all" else f"out/verify/{args.problem}")
    results = []
    print(f"{'problem':<15} {'':<5} {'error':>11} {'tolerance':>11} {'time_s':>7}  metric")
    with atomic_dir(out) as tmp:
        for n in names:
            t0 = time.perf_counter()
            res = run_problem(n, args.cells, args.cfl)
            dt = time.perf_counter() - t0
            write_outputs(res, tmp / n if args.problem == "all" else tmp)
            results.append(res)
            print(_row(res, dt), flush=True)
    failed = [r["name"] for r in results if not r["passed"]]
    print(f"{len(results) - len(failed)}/{len(results)} passed" + (f"; failed: {', '.join(failed)}"
                                                                   if failed else ""))
    return 1 if failed else 0
