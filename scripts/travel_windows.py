"""C_D over consecutive windows of probe travel for finished study runs: the start
transient of each run, as a table (docs/physics.md §5.10, ``C_D_travel``).

Runs nothing: for every finished force-driven point of the given sweeps (filtered by
--L, --phi, --methods), reads probe.nc and summary.json and writes one row per window
of WIDTH box lengths of travel (fpd_fv.analysis.drag.travel_windows):
method, L, phi (requested), seed, t_end, the run's own C_D (after its [run] transient
cut), the window's middle in box lengths of travel and its C_D, C_D/C_D^(1) and
δV_p/V̄_p (fpd_fv.analysis.drag.window_dV_over_V).

With --after X [X ...], also one row per run and X in --after-out: the run's drag and
fluctuation measured as the run's own (fpd_fv.analysis.drag.steady_drag) but over the
window that starts where the probe has travelled X box lengths instead of after the
[run] transient fraction (and the drive F beside the case): C_D, its error, C_D/C_D^(1), δV_p/V̄_p, the travel in the
window, the drift between its halves and the run's own C_D and δV_p/V̄_p beside them.

Run:   python scripts/travel_windows.py SWEEP_DIR [SWEEP_DIR ...] [--L 256] [--phi 0.1]
                                        [--width 0.5] --out docs/data/long_travel/X.csv
                                        [--after 1.5 --after-out docs/data/long_travel/Y.csv]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from fpd_fv.files import write_csv_rows

COLUMNS = ("method", "L", "phi", "seed", "t_end", "C_D_run", "travel_mid_L", "C_D",
           "C_D_ratio", "dV_over_V")
AFTER_COLUMNS = ("method", "L", "phi", "F", "seed", "t_end", "after_L", "travel_L", "C_D",
                 "C_D_err", "C_D_ratio", "dV_over_V", "drift", "C_D_run", "C_D_ratio_run",
                 "dV_over_V_run")


def _runs(sweep_dirs, Ls, phis, methods):
    """(case, summary, t, x, F_eff) of every finished force-driven point."""
    import xarray as xr

    from fpd_fv.config import load_case
    from fpd_fv.sweep import finished_points

    for sd in sweep_dirs:
        for path, _ in finished_points(sd, Ls, phis, methods):
            case = load_case(path)
            s = json.loads((path / "output" / "summary.json").read_text(encoding="utf-8"))
            if s.get("drive_mode", "force") != "force":
                continue
            with xr.open_dataset(path / "output" / "probe.nc") as pr:
                t, x = pr["t"].values, pr["x"].values
                F_eff = float(pr.attrs["F_eff"])
            yield case, s, t, x, F_eff


def after_rows(sweep_dirs, afters, Ls=None, phis=None, methods=None):
    """One row per run and travel X of ``afters`` (AFTER_COLUMNS); a run that never
    travelled X box lengths, or whose window after X is too short, has none."""
    from fpd_fv.analysis.drag import steady_drag, time_at_travel

    rows = []
    for case, s, t, x, F_eff in _runs(sweep_dirs, Ls, phis, methods):
        L, C1 = case.system.L, s.get("C_D1")
        for after in afters:
            t_cut = time_at_travel(t, x, L, after)
            if t_cut is None or np.count_nonzero(t > t_cut) < 3:
                continue
            frac = (t_cut - float(t[0])) / (float(t[-1]) - float(t[0]))
            d = steady_drag(t, x, F_eff, float(s["a_probe"]), L, transient=frac)
            rows.append({"method": case.method, "L": L, "phi": case.system.phi,
                         "F": case.drive.F, "seed": case.system.seed,
                         "t_end": float(s["t_end"]), "after_L": float(after), "travel_L": d.travel / L,
                         "C_D": d.C_D, "C_D_err": d.C_D_err,
                         "C_D_ratio": d.C_D / C1 if C1 and d.C_D else None,
                         "dV_over_V": d.dV / d.V_mean if not d.stuck else None,
                         "drift": d.drift, "C_D_run": s.get("C_D"),
                         "C_D_ratio_run": s.get("C_D_ratio"),
                         "dV_over_V_run": s.get("dV_over_V")})
    return rows


def window_rows(sweep_dirs, Ls=None, phis=None, methods=None, width=0.5):
    from fpd_fv.analysis.drag import travel_windows, window_dV_over_V

    rows = []
    for case, s, t, x, F_eff in _runs(sweep_dirs, Ls, phis, methods):
        L = case.system.L
        s0, s1, w0, w1, cd = travel_windows(t, x, F_eff, L, width)
        C1 = s.get("C_D1")
        for a, b, ta, tb, c in zip(s0, s1, w0, w1, cd):
            rows.append({"method": case.method, "L": L, "phi": case.system.phi,
                         "seed": case.system.seed, "t_end": float(s["t_end"]),
                         "C_D_run": s.get("C_D"), "travel_mid_L": 0.5 * (a + b),
                         "C_D": float(c), "C_D_ratio": float(c) / C1 if C1 else None,
                         "dV_over_V": window_dV_over_V(t, x, ta, tb)})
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
    ap.add_argument("--after", type=float, nargs="+", default=None, metavar="X",
                    help="also measure each run after X box lengths of travel")
    ap.add_argument("--after-out", type=Path, default=None,
                    help="the CSV of the --after table")
    args = ap.parse_args(argv)
    if (args.after is None) != (args.after_out is None):
        ap.error("--after and --after-out go together")
    if args.after is not None and not all(x >= 0 for x in args.after):
        ap.error(f"--after {' '.join(map(str, args.after))}: box lengths >= 0")
    rows = window_rows(args.sweep, args.L, args.phi, args.methods, args.width)
    if not rows:
        print("no finished point matches", file=sys.stderr)
        return 1
    write_csv_rows(args.out, COLUMNS, rows)
    runs = {(r["method"], r["L"], r["phi"], r["seed"]) for r in rows}
    print(f"-> {args.out} ({len(rows)} windows of {len(runs)} runs)")
    if args.after is not None:
        arows = after_rows(args.sweep, args.after, args.L, args.phi, args.methods)
        write_csv_rows(args.after_out, AFTER_COLUMNS, arows)
        print(f"-> {args.after_out} ({len(arows)} rows: runs measured after "
              f"{', '.join(f'{x:g}' for x in args.after)} L of travel)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
