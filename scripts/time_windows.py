"""The probe's motion over consecutive windows of time: a run's start transient where
the probe travels too little for windows of travel (scripts/travel_windows.py).

Runs nothing and reads only output/probe.nc of each CASE_DIR (a run still going may be
read from a copy of it): per window of WIDTH tau, the probe's lab-frame displacement
and the one relative to the ring of hosts (docs/physics.md 5.13), their velocities,
C_D = F_eff / V, C_D / C_D^(1) (the lone probe's drag in the same box, from the
calibration table) and C_D_rel = F_eff / V_rel.

Run:   python scripts/time_windows.py CASE_DIR [CASE_DIR ...] --width 1e5 --out FILE.csv
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import xarray as xr

from fpd_fv.files import write_csv_rows
from fpd_fv.friction import friction

COLUMNS = ("case", "method", "L", "phi", "seed", "t0", "t1", "dx", "rel_dx", "V", "V_rel",
           "C_D", "C_D_ratio", "C_D_rel", "travel_L")


def windows(case_dir: Path, width: float) -> list[dict]:
    with xr.open_dataset(case_dir / "output" / "probe.nc") as p:
        t, x = p.t.values, p.x.values
        ring = p.ring_dx.values if "ring_dx" in p else np.full_like(x, np.nan)
        attrs = dict(p.attrs)
    case = json.loads(attrs["case"])
    L, F_eff = int(attrs["L"]), float(attrs["F_eff"])
    C1 = float(friction(L, float(attrs["a_probe"]), case["fluid"]["xi"])[0])
    rows = []
    for a in np.arange(0.0, t[-1] - 0.5 * width, width):
        i, j = np.searchsorted(t, [a, min(a + width, t[-1])])
        j = min(j, len(t) - 1)
        dur = t[j] - t[i]
        dx = x[j] - x[i]
        rel = dx - (ring[j] - ring[i])
        V, Vr = dx / dur, rel / dur
        rows.append({"case": case_dir.name, "method": attrs["method"], "L": L,
                     "phi": case["system"]["phi"], "seed": case["system"]["seed"],
                     "t0": t[i], "t1": t[j], "dx": dx, "rel_dx": rel, "V": V, "V_rel": Vr,
                     "C_D": F_eff / V if V > 0 else None,
                     "C_D_ratio": F_eff / V / C1 if V > 0 else None,
                     "C_D_rel": F_eff / Vr if Vr > 0 else None, "travel_L": x[j] / L - x[0] / L})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case_dirs", type=Path, nargs="+")
    ap.add_argument("--width", type=float, required=True, help="window [tau]")
    ap.add_argument("--out", type=Path, required=True, help="the CSV to write")
    a = ap.parse_args(argv)
    rows = [r for d in a.case_dirs for r in windows(d, a.width)]
    write_csv_rows(a.out, COLUMNS, rows)
    for r in rows:
        print(f"{r['case'][:40]:40s} t {r['t0']:9.4g}-{r['t1']:9.4g}  V {r['V']:.3e}  "
              f"V_rel {r['V_rel']:.3e}  C_D/C_D1 {r['C_D_ratio'] or float('nan'):8.1f}  "
              f"travel {r['travel_L']:.3f} L")
    print(f"-> {a.out} ({len(rows)} rows)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
