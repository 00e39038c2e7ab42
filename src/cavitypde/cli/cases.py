"""``cavitypde cases`` and ``cavitypde pis CASE``."""

from __future__ import annotations

import json

from cavitypde.cases import case_ids, load_case
from cavitypde.cli.common import add_set_arg, case_with_overrides
from cavitypde.io.output import jsonable as _jsonable

COMMANDS = (
    ("cases", "list the case library with the dimensionless numbers Pi1-Pi4"),
    ("pis", "print Pi1-Pi4, t_c, C_R, C_P and t_cr* of a case"),
    ("keys", "every --set key of run/pis/compare: meaning, unit, default, accepted range (from Params)"),
)


def add_args(name, p):
    if name == "pis":
        p.add_argument("case", help="case id (S1-S7, N1-N25) or path to a TOML file")
        p.add_argument("--json", action="store_true", help="print JSON")
        add_set_arg(p)
    elif name == "keys":
        p.add_argument("--json", action="store_true", help="print JSON")


def run(name, args):
    if name == "keys":
        if args.json:
            from cavitypde.cases import parameter_table

            print(json.dumps(parameter_table(), indent=2))
        else:
            from cavitypde.cli.run import print_keys

            print_keys()
        return 0
    if name == "cases":
        print(f"{'case':<6}{'table':<9}{'geometry':<10}{'Q_E [J/m/s]':>12}{'L [mm]':>8}{'d_p [um]':>9}"
              f"{'Pi1':>10}{'Pi2':>8}{'Pi3':>9}{'Pi4':>8}")
        for cid in case_ids():
            c = load_case(cid)
            p = c.params
            pi = p.pis
            print(f"{cid:<6}{c.table:<9}{c.geometry:<10}{p.Q_E:>12.3g}{p.L * 1e3:>8.1f}{p.d_p * 1e6:>9.0f}"
                  f"{pi['Pi1']:>10.4g}{pi['Pi2']:>8.4g}{pi['Pi3']:>9.4g}{pi['Pi4']:>8.4g}")
        return 0
    c = case_with_overrides(args.case, args.sets)
    d = {"case": c.id, "L_m": c.params.L}
    d.update(c.params.derived())
    if args.json:
        print(json.dumps(_jsonable(d), indent=2))
    else:
        units = {"t_c_s": "s", "t_inj_s": "s", "K_KC_m2": "m^2", "L_m": "m"}
        for k, v in d.items():
            if k == "case":
                print(f"case       {v}")
            else:
                print(f"{k:<10} {v:.6g}" + (f" {units[k]}" if k in units else ""))
    return 0
