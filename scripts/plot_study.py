"""Figures 1 and 6 of the study from its committed table: C_D/C_D^(1) and the scaled
velocity fluctuation dV_p/V_p against Phi, per method and box size, as seed means with
seed-to-seed errors.

Runs nothing: it reads docs/data/drag_vs_phi.csv (one row per run, merged by the
``--data`` option of scripts/fig2_drag_vs_phi.py) and writes the seed means beside it
(drag_vs_phi_seed_means.csv) and the figure.  Stuck runs are left out of a mean and
counted (n_stuck); a point with runs that did not travel 2 L after the transient is
drawn open.  (This differs from `fpd_fv fit`, where one stuck seed makes the point
stuck; the committed table has no stuck run.)

Run:   python scripts/plot_study.py [--data docs/data] [--docs docs/figures]
"""
from __future__ import annotations

import argparse
import csv
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from fpd_fv.sweep import read_study_csv

COLUMNS = ("method", "L", "phi", "F", "n_runs", "n_stuck", "n_not_converged", "C_D_ratio",
           "C_D_ratio_err", "dV_over_V", "dV_over_V_err")


def seed_means(rows, F=0.5):
    """One row per (method, L, phi) at drive F: the mean over the moving runs of
    C_D/C_D^(1) and dV_p/V_p, with the seed-to-seed standard error; for a single run,
    its own statistical error of C_D/C_D^(1) (C_D_err / C_D1) and none for dV_p/V_p."""
    groups = defaultdict(list)
    for r in rows:
        if r["F"] is not None and math.isclose(r["F"], F):
            groups[(r["method"], r["L"], round(r["phi"], 6))].append(r)
    out = []
    for (method, L, phi), rs in sorted(groups.items()):
        moving = [r for r in rs if not r["stuck"] and r["C_D_ratio"] is not None]
        row = {"method": method, "L": L, "phi": phi, "F": F, "n_runs": len(rs),
               "n_stuck": sum(bool(r["stuck"]) for r in rs),
               "n_not_converged": sum(not r["converged"] for r in rs)}
        for k in ("C_D_ratio", "dV_over_V"):
            v = np.array([r[k] for r in moving if r[k] is not None], dtype=float)
            row[k] = float(v.mean()) if v.size else None
            row[k + "_err"] = float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else None
        if len(moving) == 1 and moving[0]["C_D_err"] is not None and moving[0]["C_D1"]:
            row["C_D_ratio_err"] = moving[0]["C_D_err"] / moving[0]["C_D1"]
        out.append(row)
    return out


def write_csv(path, rows):
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: "" if r[k] is None else r[k] for k in COLUMNS})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=Path("docs/data"),
                    help="folder of drag_vs_phi.csv (the seed means are written there)")
    ap.add_argument("--docs", type=Path, default=None, metavar="DIR",
                    help="folder of the figure (default: the --data folder)")
    args = ap.parse_args(argv)
    means = seed_means(read_study_csv(args.data / "drag_vs_phi.csv"))
    write_csv(args.data / "drag_vs_phi_seed_means.csv", means)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    marker = {64: "o", 128: "s", 256: "^", 512: "D", 1024: "v"}
    color = {"fpd": "C0", "rd": "C3"}
    for (method, L) in sorted({(r["method"], r["L"]) for r in means}):
        sel = [r for r in means if r["method"] == method and r["L"] == L]
        for ax, k in zip(axes, ("C_D_ratio", "dV_over_V")):
            pts = [r for r in sel if r[k] is not None]
            if not pts:
                continue
            x = np.array([r["phi"] for r in pts])
            y = np.array([r[k] for r in pts])
            e = np.array([r[k + "_err"] or 0.0 for r in pts])
            done = np.array([r["n_not_converged"] == 0 for r in pts])
            lab = f"{method.upper()} L = {L}"
            for mask, face in ((done, color[method]), (~done, "none")):
                if mask.any():
                    ax.errorbar(x[mask], y[mask], e[mask], fmt=marker.get(L, "o"), ms=5,
                                color=color[method], mfc=face, capsize=2, label=lab)
                    lab = None
    axes[0].set_yscale("log")
    axes[0].set_ylabel(r"$C_D / C_D^{(1)}$")
    axes[1].set_ylabel(r"$\delta V_p / \bar V_p$")
    for ax in axes:
        ax.set_xlabel(r"area fraction $\Phi$")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("F = 0.5, probe A; seed means (open: some run travelled < 2 L)",
                 fontsize=10)
    fig.tight_layout()
    out = (args.docs or args.data) / "drag_vs_phi_all.png"
    fig.savefig(out, dpi=110)
    print(f"-> {args.data / 'drag_vs_phi_seed_means.csv'}, {out}")


if __name__ == "__main__":
    main()
