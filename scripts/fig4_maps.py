"""Result 4: probe-frame maps at Phi = 0.65 for FPD and RD: host density, mean flow
and its deviation (FPD), the stress correlation G_p and the displacement correlation
G_u at two lags (probe travel 0.625 and 15.6 a_p; docs/physics.md §5.6).

What it shows (docs/physics.md §6.5): FPD keeps the host density around the probe nearly
fore-aft symmetric (back flow), RD leaves a void behind the probe; the correlations
show how far the probe's push reaches.  Probe A, F = 0.5 (quick mode: F = 2, so that
the probe moves within a short run); L = 128 (quick: 64).  The maps are the run's
probe-frame accumulators (means.nc) and trajectories (particles.nc), analysed by
``fpd_fv.analysis.analyze``.

Units: lattice units (spacing 1, rho = eta_s = 1); distances in the maps in a_p.

Run:   python scripts/fig4_maps.py --quick   (L = 64, t = 3000: 16 s measured)
       python scripts/fig4_maps.py           (L = 128, probe travel ~5 L: ~1 core-day
                                              estimated for FPD, minutes for RD)
Times: docs/results.md (2-core machine, two dask workers, Numba warm-up included).
Writes RESULTS/fig4_maps_{fpd,rd}.nc (the analyses, CF), RESULTS/fig4_maps.csv (the
scalars) and RESULTS/fig4_maps.png; the runs in RESULTS/sweep/ (RESULTS: --out,
default results/fig4_maps[-quick]).
"""
from __future__ import annotations

import argparse
import csv
import shutil
import sys

import numpy as np

from fpd_fv.sweep import load_sweep, run_study_sweep, study_arguments, study_out, write_sweep, travel_t_end

NAME = "fig4_maps"

# ---------------------------------------------------------------- parameters
PHI = 0.65
LAGS = (0.625, 15.6)
QUICK = {"L": 64, "F": 2.0, "t_end": {"fpd": 3000.0, "rd": 3000.0}}
#: full: ~5 box lengths of travel at a guessed C_D/C_D1 = 36 (FPD), 3 (RD)
FULL = {"L": 128, "F": 0.5}


def full_t_end(method, L, F):
    return travel_t_end(5, L, F, {"fpd": 36.0, "rd": 3.0}[method], digits=-3)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    study_arguments(ap, f"results/{NAME}")
    args = ap.parse_args(argv)
    out = study_out(args, f"results/{NAME}")
    p = QUICK if args.quick else FULL
    L, F = p["L"], p["F"]
    t_end = {m: (p["t_end"][m] if args.quick else full_t_end(m, L, F)) for m in ("fpd", "rd")}

    # ------------------------------------------------------------ the runs
    base = {"system": {"L": L, "phi": PHI, "probe": "A"}, "drive": {"F": F},
            "output": {"fields_every": 0.0}}
    points = [{"method": m, "run.t_end": t_end[m]} for m in ("fpd", "rd")]
    write_sweep(out / "sweep", base, points=points, dims=["method"],
                header=__doc__.split("\n\n")[0])
    rows = run_study_sweep(out / "sweep", args)

    # ------------------------------------------------------------ analysis
    import xarray as xr

    from fpd_fv.analysis import analyze

    sweep = load_sweep(out / "sweep")
    ds, scalars = {}, []
    for pt, r in zip(sweep.points, rows):
        m = pt.coords["method"]
        if r["status"] != "finished":
            print(f"{m}: not finished ({r['status']}); no maps", file=sys.stderr)
            continue
        res = analyze(pt.dir(sweep.dir), lags=LAGS, figures=False)
        src = pt.dir(sweep.dir) / "output" / "analysis.nc"
        shutil.copyfile(src, out / f"{NAME}_{m}.nc")
        ds[m] = xr.open_dataset(out / f"{NAME}_{m}.nc")
        scalars.append({"method": m, "L": L, "F": F, "phi": r["phi_realised"],
                        **{k: res.get(k) for k in ("C_D", "C_D_err", "C_D_ratio",
                                                   "dV_over_V", "stuck",
                                                   "probe_travel_over_L", "map_samples",
                                                   "fluid_force_x_over_F_eff",
                                                   "solid_force_x_over_F_eff")},
                        "G_u_lags_travel": res.get("G_u_lags_travel")})
    with open(out / f"{NAME}.csv", "w", newline="") as f:
        if scalars:
            w = csv.DictWriter(f, fieldnames=list(scalars[0]), lineterminator="\n")
            w.writeheader()
            w.writerows(scalars)

    # ------------------------------------------------------------ figure
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = ["density", "flow", "flow_dv", "G_p", "G_u0", "G_u1"]
    titles = [r"$n(r)/n_0$", r"$\langle v\rangle/\bar V_p$", r"$\delta v/\bar V_p$",
              r"$G_p$", rf"$G_u$, $\Delta l_p$ = {LAGS[0]} $a_p$",
              rf"$G_u$, $\Delta l_p$ = {LAGS[1]} $a_p$"]
    fig, axs = plt.subplots(2, len(cols), figsize=(2.2 * len(cols), 4.6), squeeze=False)
    for i, m in enumerate(("fpd", "rd")):
        for j, c in enumerate(cols):
            ax = axs[i, j]
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title(titles[j], fontsize=8)
            if j == 0:
                ax.set_ylabel(m.upper())
            d = ds.get(m)
            if d is None:
                continue
            ap_ = float(d.attrs.get("a_probe", 8.96))
            if c in ("density", "G_p", "G_u0", "G_u1"):
                x, y = d["x_bin"].values / ap_, d["y_bin"].values / ap_
                if c == "density":
                    a, kw = d.get("relative_density"), {"cmap": "viridis"}
                elif c == "G_p":
                    a, kw = d.get("G_p"), {"cmap": "RdBu_r"}
                else:
                    a = d["G_u"].isel(lag=int(c[-1])) if "G_u" in d else None
                    kw = {"cmap": "RdBu_r"}
                if a is None:
                    continue
                v = a.transpose("y_bin", "x_bin").values  # rows y, columns x
                if c == "density" and np.isfinite(v).any():
                    kw.update(vmin=0.0, vmax=max(2.0, float(np.nanpercentile(v, 99))))
                if kw["cmap"] == "RdBu_r":
                    lim = np.nanmax(np.abs(v)) if np.isfinite(v).any() else 1.0
                    kw.update(vmin=-lim, vmax=lim)
                im = ax.pcolormesh(x, y, v, shading="auto", **kw)
            else:
                if "flow_u" not in d:
                    ax.text(0.5, 0.5, "no fluid (RD)" if m == "rd" else "probe stuck",
                            ha="center", va="center", fontsize=7, transform=ax.transAxes)
                    continue
                x, y = d["x_rel"].values / ap_, d["y_rel"].values / ap_
                yx = ("y_rel", "x_rel")  # rows y, columns x, whatever the file's order
                u, v_ = d["flow_u"].transpose(*yx).values, d["flow_v"].transpose(*yx).values
                if c == "flow":
                    im = ax.pcolormesh(x, y, np.hypot(u, v_), shading="auto", cmap="magma")
                    ax.streamplot(x, y, u, v_, density=0.8, linewidth=0.4, color="w",
                                  arrowsize=0.5)
                else:
                    im = ax.pcolormesh(x, y, d["flow_dv"].transpose(*yx).values, shading="auto",
                                       cmap="magma")
            ax.add_patch(plt.Circle((0, 0), 1.0, fill=False, color="k", lw=0.6))
            ax.set_aspect("equal")
            cb = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02)
            cb.ax.tick_params(labelsize=6)
    fig.suptitle(rf"$\Phi$ = {PHI}, L = {L}, F = {F:g} (probe frame, drag along +x, "
                 r"axes in $a_p$)" + (" — quick mode" if args.quick else ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(out / f"{NAME}.png", dpi=150)
    if args.docs:
        args.docs.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.docs / f"{NAME}{'-quick' if args.quick else ''}.png", dpi=60)
    for d in ds.values():
        d.close()
    for s in scalars:
        print(s)
    print(f"-> {out / NAME}.{{csv,png}}, {out / NAME}_{{fpd,rd}}.nc")
    return 0


if __name__ == "__main__":
    sys.exit(main())
