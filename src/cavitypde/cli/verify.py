"""``cavitypde verify NAME [--cells N] [--cfl C] [--out DIR]``: run a verification problem of the
CMP-PIC solver (gas, parcels, DEM, coupling).

Writes ``DIR/result.json`` (measured error, tolerance, pass/fail and details), ``DIR/profile.csv``,
``DIR/figure.png`` and, for a 2-D gas problem, ``DIR/field.vtu`` (final gas state; field names carry
their units, e.g. ``P_Pa``, ``rho_kg_m3``); ``verify all`` runs every problem (``DIR/NAME/...``) and
prints a table: each row says what its number is (an error or an observed order) and, on failure,
why (e.g. "order 0.40 < 0.75").  Progress goes to stderr.  Exit status 0 when every check passes,
1 otherwise, 2 on bad input (``--cells`` outside the problem's range, ``--cfl`` outside
[0.05, 1]: bounded work).
"""

from __future__ import annotations

import time

from cavitypde.errors import CavityInputError

COMMANDS = (("verify", "run a verification problem of the CMP-PIC solver (or 'all')"),)


def add_args(name, parser):
    from cavitypde.verify import PROBLEMS

    parser.add_argument("problem", metavar="NAME",
                        help="one of: " + ", ".join(list(PROBLEMS) + ["all"]))
    parser.add_argument("--cells", type=int, default=None,
                        help="cells along the problem's main axis (default: the problem's own)")
    parser.add_argument("--cfl", type=float, default=None,
                        help="Courant number in [0.05, 1] (default: the problem's own)")
    from cavitypde.cli.common import add_out_args

    add_out_args(parser, help="output folder (default: out/verify/NAME, out/verify for 'all')")


def _row(res, seconds):
    kind = res.get("kind", "error")
    what = ("order" if kind == "order" else "error")
    line = (f"{res['name']:<16} {'PASS' if res['passed'] else 'FAIL':<5} {what:<5} {res['error']:>11.4g} "
            f"{('>=' if kind == 'order' else '<='):>3} {res['tolerance']:<11.4g} {seconds:>7.1f}  "
            f"{res['metric']}")
    if not res["passed"]:
        line += f"  -- FAILED: {res.get('reason') or 'see result.json'}"
    return line


def run(name, args):
    from cavitypde.io.output import atomic_dir, check_out
    from cavitypde.progress import Progress
    from cavitypde.plot.verify import write_outputs
    from cavitypde.verify import PROBLEMS, check_cells, check_cfl, get, run as run_problem

    if args.cells is not None and args.cells <= 0:
        raise CavityInputError(f"--cells = {args.cells} is out of range: accepted a positive integer")
    check_cfl(args.cfl)
    names = list(PROBLEMS) if args.problem == "all" else [args.problem]
    for n in names:
        get(n)                                   # unknown names and bad sizes fail before any output
        check_cells(n, args.cells, args.cfl)
    out = check_out(args.out if args.out is not None else
                    ("out/verify" if args.problem == "all" else f"out/verify/{args.problem}"), args.overwrite)
    results = []
    print(f"{'problem':<16} {'':<5} {'':<5} {'value':>11} {'':>3} {'bound':<11} {'time_s':>7}  metric")
    with atomic_dir(out, args.overwrite) as tmp, Progress(len(names), "verify", "problem", min_interval=0.0) as bar:
        for n in names:
            t0 = time.perf_counter()
            res = run_problem(n, args.cells, args.cfl)
            dt = time.perf_counter() - t0
            write_outputs(res, tmp / n if args.problem == "all" else tmp)
            results.append(res)
            print(_row(res, dt), flush=True)
            bar.step(n)
    failed = [r["name"] for r in results if not r["passed"]]
    print(f"{len(results) - len(failed)}/{len(results)} passed" + (f"; failed: {', '.join(failed)}"
                                                                   if failed else ""))
    return 1 if failed else 0
