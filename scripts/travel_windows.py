"""C_D over consecutive windows of probe travel for finished study runs: the start
transient of each run, as a table (docs/physics.md §5.10, ``C_D_travel``).

Runs nothing: for every finished force-driven point of the given sweeps (filtered by
--L, --phi, --methods), reads probe.nc and summary.json and writes one row per window
of WIDTH box lengths of travel (fpd_fv.analysis.drag.travel_windows):
method, L, phi (requested), seed, t_end, the run's own C_D (after its [run] transient
cut), the window's middle in box lengths of travel and its C_D and C_D/C_D^(1).

Run:   python scripts/travel_windows.py SWEEP_DIR [SWEEP_DIR ...] [--L 256] [--phi 0.1]
                                        [--width 0.5] --out docs/data/long_travel/X.csv
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

COLUMNS = ("method", "L", "phi", "seed", "t_end", "C_D_run", "travel_mid_L", "C_D",
           "C_D_ratio")


def window_rows(sweep_dirs, Ls=None, phis=None, methods=None, width=0.5):
    import xarray as xr

    from fpd_fv.analysis.drag import travel_windows
    from fpd_fv.config import load_case

    from fpd_fv.sweep import finished_points

    rows = []
    for sd in sweep_dirs:
        for path, _ in finished_points(sd, Ls, phis, methods):
            case = load_case(path)
            s = json.loads((path / "output" / "summary.json").read_text(encoding="utf-8"))
            if s.get("drive_mode", "force") != "force":
                continue
            with xr.open_dataset(path / "output" / "probe.nc") as pr:
                t, x = pr["t"].values, pr["x"].values
                F_eff = float(pr.attrs["F_eff"])
            L = case.system.L
            s0, s1, _, _, cd = travel_windows(t, x, F_eff, L, width)
            C1 = s.get("C_D1")
            for a, b, c in zip(s0, s1, cd):
                rows.append({"method": case.method, "L": L, "phi": case.system.phi,
                             "seed": case.system.seed, "t_end": float(s["t_end"]),
                             "C_D_run": s.get("C_D"), "travel_mid_L": 0.5 * (a + b),
                             "C_D": float(c), "C_D_ratio": float(c) / C1 if C1 else None})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path, nargs="+", help="study sweep directories")
    ap.add_argument("--L", type=int, nargs="+", default=None)
    ap.add_argument("--phi", type=float, nargs="+", default=None,
                    help="requested area fractions")
    ap.add_argument("--methods", nargs="+", default=None)
    ap.add_argument("--width", type=float, default=0.5, help="window, box lengths")
    ap.add_argument("--out", type=Path, required=True, help="the CSV to write")
    args = ap.parse_args(argv)
    rows = window_rows(args.sweep, args.L, args.phi, args.methods, args.width)
    if not rows:
        print("no finished point matches", file=sys.stderr)
        return 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    runs = {(r["method"], r["L"], r["phi"], r["seed"]) for r in rows}
    print(f"-> {args.out} ({len(rows)} windows of {len(runs)} runs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
