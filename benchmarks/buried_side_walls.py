"""Side-wall check of the buried default preset (docs/pic.md "Buried cases (N1-N7)").

Usage: python benchmarks/buried_side_walls.py CASE {default,narrow} OUT.csv   (~6 min for N3 here)

The side-wall effect with the packing around the cavity held fixed.

mode 'default': the default set-up of CASE (cached template).
mode 'narrow' : side walls at HW = 2 x the per-direction model's widest cavity extent + 4 cells
(half the default rule's factor), the bed cut from the default template: its parcels with
|x - x_I| + r <= lx_narrow/2, moved sideways; pairs inside kept, side-wall springs zeroed; the
default set-up's DEM constants.  Prints R_eff*(t*) and peak P*, writes CSV."""
import sys, json, time, dataclasses, math
import numpy as np
from cavitypde.cases import load_case
import cavitypde.pic.cavity as C
import cavitypde.pic.packing as P

case, mode, out = sys.argv[1], sys.argv[2], sys.argv[3]
p = load_case(case).params
wide = C.setup_case(p)
if mode == "narrow":
    cav_half = C.expected_ring(p)[5]
    hw = 2.0 * cav_half + C.MARGIN_CELLS * C.DEFAULT_CELL
    narrow = C.setup_case(p, half_width=hw)
    narrow = dataclasses.replace(narrow, dem=wide.dem)
    bed = P.prepare_bed(wide.packing)
    dx = wide.centre[0] - narrow.centre[0]
    lx = narrow.gas.lx
    keep = (bed.x[:, 0] - bed.r >= dx) & (bed.x[:, 0] + bed.r <= dx + lx)
    new = np.cumsum(keep) - 1
    pairs = np.asarray(bed.pairs).reshape(-1, 2)
    both = keep[pairs[:, 0]] & keep[pairs[:, 1]]
    xiw = bed.xi_wall[keep].copy()
    xiw[:, 0] = 0.0
    xiw[:, 1] = 0.0
    cut = dataclasses.replace(bed, x=bed.x[keep] - [dx, 0.0], r=bed.r[keep], V=bed.V[keep], width=lx,
                              pairs=new[pairs[both]], xi=np.asarray(bed.xi)[both], xi_wall=xiw)
    orig = P.prepare_bed
    P.prepare_bed = lambda pp, cache=True: cut if pp == narrow.packing else orig(pp, cache)
    setup = narrow
else:
    setup = wide
t0 = time.time()
run = C.CavityRun(setup)
res = run.run()
info = {"case": case, "mode": mode, "lx": setup.gas.lx, "nx": setup.gas.nx, "parcels": run.n_parcels0,
        "run_s": round(time.time() - t0, 1), "peak_P_star": res.peak_P_star, "status": res.status}
print(json.dumps(info))
with open(out, "w") as f:
    f.write("# " + json.dumps(info) + "\n")
    f.write("t_star,R_eff_star,P_star\n")
    for k, t in enumerate(res.t_star):
        f.write(f"{t:.4f},{res.R_star[k]:.6f},{res.P_star[k]:.6f}\n")
