"""Figures 1 and 6 of the study from its committed table: C_D/C_D^(1) and the scaled
velocity fluctuation dV_p/V_p against Phi, per method and box size, as seed means with
seed-to-seed errors; and the box-size collapse of the ratio (fpd_fv.collapse).

Runs nothing: it reads docs/data/drag_vs_phi.csv (one row per run, merged by the
``--data`` option of scripts/fig2_drag_vs_phi.py) and writes beside it the seed means
(drag_vs_phi_seed_means.csv; the seeds combine as in `fpd_fv fit`: a point with a stuck
seed is stuck and counted in n_stuck), the collapse across L per requested Phi
(collapse_by_L.csv, its per-size rows in collapse_by_L_points.csv), the fit of the
probe's mobility against the lone probe's across L (collapse_mobility.csv), and the
figures drag_vs_phi_all.png, collapse_by_L.png and collapse_mobility.png.  A point
with runs that did not travel 2 L after the transient is drawn open.  Where the force
table drag_vs_phi_forces.csv is there (merged beside the study table by the same
``--data`` option), its seed means go to drag_vs_phi_forces_seed_means.csv and the
figure force_decomposition.png: the fluid and solid force on the probe, <|F_x|>/F_eff,
against Phi per method and L.  Where the force-sweep table drag_vs_F.csv is there
(scripts/fig3_force_thinning.py --data), its seed means per (method, L, Phi, F) go to
drag_vs_F_seed_means.csv, the yield bracket of each sweep to drag_vs_F_yield.json and
the figure drag_vs_F_all.png (C_D/C_D^(1) and dV_p/V_p against F).  The collapse
moves each point to the requested Phi along the divergence law of fpd_fv.sweep.DRAG_GUESS (the L = 64 fits).

Run:   python scripts/plot_study.py [--data docs/data] [--docs docs/figures]
"""
from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

from fpd_fv.collapse import (COLLAPSE_COLUMNS, COLLAPSE_POINT_COLUMNS, MOBILITY_COLUMNS,
                             mobility_fit, size_collapse)
from fpd_fv.files import write_json_atomic
from fpd_fv.fit import combine_seeds, study_table_rows, yield_bracket
from fpd_fv.sweep import DRAG_GUESS, NEAR_JAMMING_PHIS, STUDY_PHIS, read_study_csv, seed_mean

COLUMNS = ("method", "L", "phi", "F", "n_runs", "n_stuck", "n_not_converged", "C_D_ratio",
           "C_D_ratio_err", "dV_over_V", "dV_over_V_err")


def seed_means(rows, F=0.5):
    """One row per (method, L, phi) at drive F (every F: one row per (method, L, phi, F)
    with ``F=None``): C_D/C_D^(1) and dV_p/V_p as the seed
    mean with the seed-to-seed standard error (:func:`fpd_fv.fit.combine_seeds`, the
    rule `fpd_fv fit` uses: a point with a stuck seed is stuck and has no mean); for a
    single run, its own statistical error of C_D/C_D^(1) (C_D_err / C_D1) and none for
    dV_p/V_p."""
    sel = [r for r in rows if r["F"] is not None and (F is None or math.isclose(r["F"], F))]
    out = []
    for r in combine_seeds(study_table_rows(sel)):
        one = "n_seeds" not in r
        stuck = bool(r.get("stuck"))
        row = {"method": r["method"], "L": int(r["L"]), "phi": float(r["phi_realised"]),
               "F": float(r["F"]), "n_runs": 1 if one else int(r["n_seeds"]),
               "n_stuck": int(stuck) if one else int(r["n_stuck"]),
               "n_not_converged": int(not r["converged"]) if one
               else int(r["n_not_converged"])}
        for k in ("C_D_ratio", "dV_over_V"):
            v = None if stuck else r.get(k)
            row[k] = None if v is None or not math.isfinite(float(v)) else float(v)
            e = r.get(k + "_err") if row[k] is not None else None
            row[k + "_err"] = None if e is None or not math.isfinite(float(e)) else float(e)
        out.append(row)
    return sorted(out, key=lambda r: (r["method"], r["L"], r["phi"], r["F"]))


def thinning(rows):
    """The force sweeps of the table drag_vs_F.csv: the seed means of every (method, L,
    phi, F) (:func:`seed_means` over all F) and the yield bracket of each (method, L,
    phi) (:func:`fpd_fv.fit.yield_bracket` over its runs: F_stuck the largest F at which
    every seed is stuck, F_moving the smallest F above it at which every seed moves),
    by ``state`` where every run has one (stuck and flowing relative to the packing),
    else in the lab frame; both are kept."""
    means = seed_means(rows, F=None)
    brackets = {}
    for key in sorted({(r["method"], r["L"], round(r["phi"], 3)) for r in rows}):
        runs = [r for r in rows if (r["method"], r["L"], round(r["phi"], 3)) == key]
        lab = yield_bracket(runs)
        judged = [r for r in runs if r.get("state")]
        rel = yield_bracket(judged, state_key="state") if judged else (None, None)
        # the bracket is judged by the motion relative to the packing (physics.md
        # 5.13) where every run has a state, else (FPD rows without host records)
        # in the lab frame, and says which
        full = len(judged) == len(runs)
        F_stuck, F_moving = rel if full else lab
        brackets[f"{key[0]}_L{key[1]}_phi{key[2]:.3f}"] = {
            "F_stuck": F_stuck, "F_moving": F_moving,
            "rule": "state (relative to the packing)" if full else
                    "lab frame (runs without host records)",
            "lab": {"F_stuck": lab[0], "F_moving": lab[1]},
            "relative": {"F_stuck": rel[0], "F_moving": rel[1], "n_runs": len(judged),
                         "creep_forces": sorted({r["F"] for r in judged
                                                 if r["state"] == "creep"})},
            "n_runs": len(runs), "forces": sorted({r["F"] for r in runs}),
            "seeds": sorted({r["seed"] for r in runs})}
    return means, brackets


def thinning_figure(means, path):
    """C_D/C_D^(1) and dV_p/V_p against F per method and L (seed means; stuck points
    marked along the bottom), figure 7 of the study."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    marker = {64: "o", 128: "s", 256: "^", 512: "D", 1024: "v"}
    line = {64: "-", 128: ":", 256: "--"}
    color = {"fpd": "C0", "rd": "C3"}
    for (method, L, phi) in sorted({(r["method"], r["L"], round(r["phi"], 2)) for r in means}):
        sel = sorted((r for r in means if (r["method"], r["L"], round(r["phi"], 2))
                      == (method, L, phi)), key=lambda r: r["F"])
        lab = f"{method.upper()} L = {L}, $\\Phi$ = {phi:.2f}"
        for ax, k in zip(axes, ("C_D_ratio", "dV_over_V")):
            pts = [r for r in sel if r[k] is not None]
            if pts:
                ax.errorbar([r["F"] for r in pts], [r[k] for r in pts],
                            [r[k + "_err"] or 0.0 for r in pts],
                            fmt=marker.get(L, "o") + line.get(L, "-"), color=color[method],
                            ms=5, lw=0.8, capsize=2, label=lab)
        # a point with a stuck seed has no seed mean: x where every seed is stuck,
        # + where some are, with the count beside it
        every = [r["F"] for r in sel if r["n_stuck"] == r["n_runs"]]
        some = [r for r in sel if 0 < r["n_stuck"] < r["n_runs"]]
        if every:
            axes[0].plot(every, [0.03] * len(every), "x", color=color[method], ms=8,
                         transform=axes[0].get_xaxis_transform(),
                         label=f"{lab}: every seed stuck")
        if some:
            axes[0].plot([r["F"] for r in some], [0.03] * len(some), "+",
                         color=color[method], ms=9, transform=axes[0].get_xaxis_transform(),
                         label=f"{lab}: some seeds stuck")
            for r in some:
                axes[0].annotate(f"{r['n_stuck']}/{r['n_runs']}", (r["F"], 0.03),
                                 xycoords=axes[0].get_xaxis_transform(),
                                 xytext=(4, 4), textcoords="offset points",
                                 fontsize=7, color=color[method])
    for ax in axes:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("drag force F")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(r"$C_D / C_D^{(1)}$")
    axes[1].set_ylabel(r"$\delta V_p / \bar V_p$")
    axes[0].legend(fontsize=7)
    fig.suptitle("force sweeps, probe A; seed means (x: every seed stuck; +: k of n stuck, "
                 "no mean)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


#: the force columns averaged over seeds (fpd_fv.sweep.FORCE_COLUMNS)
FORCE_MEAN_KEYS = ("fluid_force_abs_x_mean", "solid_force_abs_x_mean", "fluid_force_x_mean",
                   "solid_force_x_mean", "total_force_x_mean")
FORCE_MEAN_COLUMNS = (("method", "L", "phi", "F", "n_runs")
                      + sum(((k, k + "_err") for k in FORCE_MEAN_KEYS), ()))


def force_means(rows, F=0.5):
    """One row per (method, L, phi) at drive F of the force table: each force of
    :data:`FORCE_MEAN_KEYS` as the seed mean with its seed-to-seed standard error (None
    for one run).  A stuck probe keeps its forces (they are defined without a drag)."""
    groups = {}
    for r in rows:
        if r["F"] is None or not math.isclose(r["F"], F):
            continue
        groups.setdefault((r["method"], r["L"], round(r["phi"], 6)), []).append(r)
    out = []
    for (method, L, phi), g in sorted(groups.items()):
        row = {"method": method, "L": int(L), "phi": float(phi), "F": F, "n_runs": len(g)}
        for k in FORCE_MEAN_KEYS:
            row[k], row[k + "_err"], _ = seed_mean([r.get(k) for r in g], require_all=False)
        out.append(row)
    return out


def force_figure(means, path):
    """Fluid and solid <|F_x|>/F_eff on the probe against Phi, per method and L (RD has
    no fluid force)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    marker = {64: "o", 128: "s", 256: "^", 512: "D", 1024: "v"}
    for (method, L) in sorted({(r["method"], r["L"]) for r in means}):
        sel = [r for r in means if r["method"] == method and r["L"] == L]
        parts = (("fluid", "C0", "-"), ("solid", "C1", "--")) if method == "fpd" \
            else (("solid", "C3", ":"),)
        for part, col, ls in parts:
            k = f"{part}_force_abs_x_mean"
            pts = [r for r in sel if r[k] is not None]
            if not pts:
                continue
            ax.errorbar([r["phi"] for r in pts], [r[k] for r in pts],
                        [r[k + "_err"] or 0.0 for r in pts], fmt=marker.get(L, "o") + ls,
                        color=col, ms=5, lw=0.8, capsize=2,
                        label=f"{method.upper()} {part}, L = {L}")
    ax.set_xlabel(r"area fraction $\Phi$")
    ax.set_ylabel(r"$\langle |F_x| \rangle / F_{\rm eff}$ on the probe")
    ax.set_title("force decomposition, F = 0.5, probe A (seed means)", fontsize=9)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_csv(path, rows, columns=COLUMNS):
    def cell(v):
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            return ""
        return f"{v:.6g}" if isinstance(v, float) else v

    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=columns, lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: cell(r[k]) for k in columns})


def mobility_figure(points, mobility, path):
    """1/C_D against the lone probe's 1/C_D^(1)(L), per requested Phi, with the fitted
    lines 1/C_D = m_local + (1/C_D^(1))/eta_inf (fpd_fv.collapse.mobility_fit), each
    scaled by its eta_inf: a line on the dotted diagonal is the collapse.  Only the Phi
    with three sizes or more are drawn."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = sorted({m["method"] for m in mobility if m["n_L"] >= 3})
    fig, axes = plt.subplots(1, max(len(methods), 1), figsize=(5 * max(len(methods), 1), 3.8),
                             squeeze=False)
    for ax, method in zip(axes[0], methods):
        # three sizes or more (two fix the line exactly); every other requested Phi
        fits = [m for m in mobility if m["method"] == method and m["n_L"] >= 3
                and m["phi_nominal"] not in (0.55, 0.625, 0.675)]
        for k, f in enumerate(fits):
            ps = [p for p in points if p["method"] == method
                  and p["phi_nominal"] == f["phi_nominal"]]
            x = np.array([1.0 / p["C_D1"] for p in ps])
            r = np.array([p["ratio_at_nominal"] for p in ps])
            y = x / r
            e = y * np.array([p["err_at_nominal"] for p in ps]) / r
            c = f"C{k % 10}"
            # scaled by the large-box ratio so that every Phi fits in one panel
            scale = f["ratio_inf"] if math.isfinite(f["ratio_inf"]) else 1.0
            ax.errorbar(x, y * scale, e * scale, fmt="o", ms=4, color=c, capsize=2,
                        label=rf"$\Phi$ = {f['phi_nominal']:g}")
            xx = np.linspace(0.0, x.max() * 1.05, 20)
            ax.plot(xx, (f["m_local"] + xx / scale) * scale, "-", lw=0.8, color=c)
        ax.plot([0, ax.get_xlim()[1]], [0, ax.get_xlim()[1]], "k:", lw=0.8)
        ax.set_xlim(left=0)
        ax.set_ylim(bottom=0)
        ax.set_xlabel(r"$1 / C_D^{(1)}(L)$")
        ax.set_ylabel(r"$\eta_\infty / C_D$")
        ax.set_title(f"{method.upper()}: mobility against the lone probe's "
                     "(dotted: collapse)", fontsize=9)
        ax.legend(fontsize=7, ncol=2)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def collapse_figure(points, summary, path):
    """Each size's ratio at the requested Phi over the weighted mean of all sizes there,
    per method, against Phi: a collapse is every marker on 1 within its error."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mean = {(s["method"], s["phi_nominal"]): s["mean"] for s in summary}
    methods = sorted({m for m, _ in mean})
    fig, axes = plt.subplots(1, max(len(methods), 1), figsize=(5 * max(len(methods), 1), 3.8),
                             squeeze=False)
    marker = {64: "o", 128: "s", 256: "^", 512: "D", 1024: "v"}
    for ax, method in zip(axes[0], methods):
        for L in sorted({p["L"] for p in points if p["method"] == method}):
            ps = [p for p in points if p["method"] == method and p["L"] == L
                  and (method, p["phi_nominal"]) in mean]
            if not ps:
                continue
            x = np.array([p["phi_nominal"] for p in ps]) + 0.002 * (math.log2(L) - 7)
            m = np.array([mean[(method, p["phi_nominal"])] for p in ps])
            y = np.array([p["ratio_at_nominal"] for p in ps]) / m
            e = np.array([p["err_at_nominal"] for p in ps]) / m
            ax.errorbar(x, y, e, fmt=marker.get(L, "o"), ms=5, capsize=2, label=f"L = {L}")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_title(f"{method.upper()}: ratio over its mean across L", fontsize=10)
        ax.set_xlabel(r"requested area fraction $\Phi$")
        ax.set_ylabel(r"$(C_D/C_D^{(1)})_L \,/\, \langle C_D/C_D^{(1)} \rangle_L$")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=Path("docs/data"),
                    help="folder of drag_vs_phi.csv (the seed means are written there)")
    ap.add_argument("--docs", type=Path, default=None, metavar="DIR",
                    help="folder of the figure (default: the --data folder)")
    args = ap.parse_args(argv)
    table = read_study_csv(args.data / "drag_vs_phi.csv")
    means = seed_means(table)
    write_csv(args.data / "drag_vs_phi_seed_means.csv", means)
    # the near-jamming values are nominal fractions of their own: a row at 0.71 is not
    # moved along the law to the study's 0.7
    nominal = STUDY_PHIS + NEAR_JAMMING_PHIS
    points, summary = size_collapse(table, DRAG_GUESS, nominal)
    write_csv(args.data / "collapse_by_L_points.csv", points, COLLAPSE_POINT_COLUMNS)
    write_csv(args.data / "collapse_by_L.csv", summary, COLLAPSE_COLUMNS)
    # the same collapse over the Stokes-limit reference (no fluid inertia divided out)
    if any(r.get("C_D_ratio_stokes") is not None for r in table):
        spoints, ssummary = size_collapse(table, DRAG_GUESS, nominal,
                                          ratio_key="C_D_ratio_stokes")
        write_csv(args.data / "collapse_by_L_points_stokes.csv", spoints,
                  COLLAPSE_POINT_COLUMNS)
        write_csv(args.data / "collapse_by_L_stokes.csv", ssummary, COLLAPSE_COLUMNS)
    mobility = mobility_fit(points)
    write_csv(args.data / "collapse_mobility.csv", mobility, MOBILITY_COLUMNS)
    forces = args.data / "drag_vs_phi_forces.csv"
    if forces.is_file():
        fmeans = force_means(read_study_csv(forces))
        write_csv(args.data / "drag_vs_phi_forces_seed_means.csv", fmeans,
                  FORCE_MEAN_COLUMNS)
        force_figure(fmeans, (args.docs or args.data) / "force_decomposition.png")
    sweeps = args.data / "drag_vs_F.csv"
    if sweeps.is_file():
        tmeans, brackets = thinning(read_study_csv(sweeps))
        write_csv(args.data / "drag_vs_F_seed_means.csv", tmeans)
        write_json_atomic(args.data / "drag_vs_F_yield.json", brackets)
        thinning_figure(tmeans, (args.docs or args.data) / "drag_vs_F_all.png")
    collapse_figure(points, summary, (args.docs or args.data) / "collapse_by_L.png")
    mobility_figure(points, mobility, (args.docs or args.data) / "collapse_mobility.png")
    for s in summary:
        print(f"{s['method']:4s} Phi {s['phi_nominal']:.3f}  L {s['Ls']:14s} mean "
              f"{s['mean']:9.3g} +- {s['mean_err']:.2g}  spread {100 * s['spread']:5.1f} %  "
              f"chi2/dof {s['chi2']:7.1f}/{s['dof']}  d ln r/d ln L "
              f"{s['slope_lnL']:+.3f} +- {s['slope_lnL_err']:.3f}")
    for m in mobility:
        print(f"{m['method']:4s} Phi {m['phi_nominal']:.3f}  L {m['Ls']:14s} large-box ratio "
              f"{m['ratio_inf']:9.3g} +- {m['ratio_inf_err']:.2g}  m_local {m['m_local']:.3g} "
              f"+- {m['m_local_err']:.2g} ({m['m_local_sigma']:+.1f} sigma)  chi2/dof "
              f"{m['chi2']:.1f}/{m['dof']}")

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
    print(f"-> {args.data / 'drag_vs_phi_seed_means.csv'}, {args.data / 'collapse_by_L.csv'}, "
          f"{out}")


if __name__ == "__main__":
    main()
