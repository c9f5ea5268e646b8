"""Probe-frame maps of finished study runs as small committed netCDF files: the mean
flow around the probe, its deviation, the host density and G_p (docs/physics.md
§5.3-5.5), with the probe-velocity trace of the run; a figure of the mean flow (FPD)
and of the density and G_p per run, and optionally one figure of the traces.

Runs nothing new: every run of a study sweep (scripts/fig2_drag_vs_phi.py) already
accumulates these maps in its means.nc; this script analyses the chosen finished
points (``fpd_fv.analysis.analyze``, the same as ``python -m fpd_fv analyze``) and
keeps the maps only, float32 and compressed, with the analysis' CF attributes and
scalars (C_D, V_mean, tau_p, window, samples), one file per run:
``DATA/maps/{method}_L{L}_phi{phi:.3f}_F{F}_seed{seed}.nc`` (fpd_fv.analysis.archive).  The trace is the analysis'
``V_series`` (the probe's x velocity over equal intervals of the whole run, over its
steady mean) against ``t_series``; with --traces NAME, DATA/maps/NAME.csv holds the
shape of each trace over its steady window (the skewness of its rate of change and
that rate's largest magnitude, ``fpd_fv.analysis.stats.trace_shape``).  Every call
that keeps a run also rewrites DATA/maps/maps_summary.csv
from all the files kept there: per run, its scalars and the host density and G_p in
the contact shell (SHELL, in probe radii) in front of, beside and behind the probe,
and the mean flow speed and delta v averaged over the rings RINGS (probe radii); and
DATA/maps/maps_seed_means.csv, the same over the seeds of each point with
seed-to-seed errors, drawn as DOCS/mean_flow_rings.png (the FPD ring speeds against
Phi at F = 0.5, one panel per ring).

Run:   python scripts/study_maps.py SWEEP_DIR [SWEEP_DIR ...] [--L 256] [--phi 0.3 0.65]
                                   [--methods fpd] [--data docs/data] [--docs docs/figures]
                                   [--traces NAME [--archived NC ... [--redraw]]]

``--archived`` takes runs kept earlier (files of DATA/maps/, named by
``archive_name``): they join the trace figure and table, so that one figure can hold
runs of several sweeps; with no SWEEP_DIR only those are drawn.  Their own figures
(mean flow, density) are left as they are unless ``--redraw`` asks for them again, so
that a trace figure does not touch the per-run PNGs already kept.
"""
from __future__ import annotations

import argparse
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

from fpd_fv.analysis.archive import (archive_name, keep_maps, parse_archive_name,
                                     write_summary)
from fpd_fv.sweep import finished_points


def _finish(fig, axes, title, png: Path, ring: str) -> None:
    """The probe's outline (dashed, colour ``ring``), equal axes in a_p, the title;
    save to ``png`` and close."""
    import matplotlib.pyplot as plt

    for ax in axes:
        ax.add_patch(plt.Circle((0, 0), 1.0, fill=False, ls="--", color=ring))
        ax.set_aspect("equal")
        ax.set_xlabel(r"$x / a_p$  (drive along +x)")
        ax.set_ylabel(r"$y / a_p$")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=100)
    plt.close(fig)


def flow_figure(nc: Path, png: Path, extent=8.0, label: str = "") -> None:
    """Mean flow (speed and streamlines) and its deviation around the probe, within
    +-extent a_p; x along the drive, y up (origin lower)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    with xr.open_dataset(nc) as ds:
        a = float(ds.attrs["a_probe"])
        x = ds["x_rel"].values / a
        y = ds["y_rel"].values / a
        u, v, dv = (ds[k].values for k in ("flow_u", "flow_v", "flow_dv"))
        title = (f"{label or ds.attrs.get('title', '')}: C_D = {float(ds.attrs['C_D']):.4g} ± "
                 f"{float(ds.attrs['C_D_err']):.2g}, window from t = "
                 f"{float(ds.attrs['t_average_start']):.3g}")
    sel_x, sel_y = np.abs(x) <= extent, np.abs(y) <= extent
    x, y = x[sel_x], y[sel_y]
    u, v, dv = (q[np.ix_(sel_y, sel_x)] for q in (u, v, dv))
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.6))
    im = axes[0].pcolormesh(x, y, np.hypot(u, v), shading="auto", cmap="viridis")
    axes[0].streamplot(x, y, u, v, color="w", linewidth=0.6, density=1.2, arrowsize=0.7)
    fig.colorbar(im, ax=axes[0], label=r"$|\langle v\rangle| / \bar V_p$")
    axes[0].set_title("mean flow, probe frame (lab velocities)", fontsize=10)
    im = axes[1].pcolormesh(x, y, dv, shading="auto", cmap="viridis")
    fig.colorbar(im, ax=axes[1], label=r"$\delta v / \bar V_p$")
    axes[1].set_title("flow fluctuation", fontsize=10)
    _finish(fig, axes, title, png, ring="w")


def _coarsen(x, y, q, k):
    """Block means of k x k bins (both are densities, so block means keep them)."""
    if k <= 1:
        return x, y, q
    ny, nx = (q.shape[0] // k) * k, (q.shape[1] // k) * k
    q = q[:ny, :nx].reshape(ny // k, k, nx // k, k).mean(axis=(1, 3))
    return (x[:nx].reshape(-1, k).mean(axis=1), y[:ny].reshape(-1, k).mean(axis=1), q)


def density_figure(nc: Path, png: Path, extent=8.0, label: str = "", bin_a=0.25) -> None:
    """Host density around the probe (relative to the mean) and G_p (the stress the
    hosts share with the probe, physics.md 5.5), within +-extent a_p, on bins of about
    ``bin_a`` a_p (block means of the analysis' bins); x along the drive, y up."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    with xr.open_dataset(nc) as ds:
        a = float(ds.attrs["a_probe"])
        x = ds["x_bin"].values / a
        y = ds["y_bin"].values / a
        rho, gp = ds["relative_density"].values, ds["G_p"].values
        title = (f"{label or ds.attrs.get('title', '')}: C_D = {float(ds.attrs['C_D']):.4g}"
                 f" ± {float(ds.attrs['C_D_err']):.2g}, {int(ds.attrs['map_samples'])} "
                 "samples")
    k = max(1, int(round(bin_a / abs(x[1] - x[0])))) if len(x) > 1 else 1
    sx, sy = np.abs(x) <= extent, np.abs(y) <= extent
    xs, ys = x[sx], y[sy]
    _, _, rho = _coarsen(xs, ys, rho[np.ix_(sy, sx)], k)
    x, y, gp = _coarsen(xs, ys, gp[np.ix_(sy, sx)], k)
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.6))
    # the colour scale of the density stops at its 99.5th percentile: a few bins of the
    # contact ring hold far more than the rest
    im = axes[0].pcolormesh(x, y, rho, shading="auto", cmap="viridis", vmin=0.0,
                            vmax=float(np.nanpercentile(rho, 99.5)) or None)
    fig.colorbar(im, ax=axes[0], label=r"$\rho(\mathbf{r}) / \bar\rho$ (clipped at the "
                 "99.5th percentile)")
    axes[0].set_title("host density, probe frame", fontsize=10)
    lim = np.nanmax(np.abs(gp)) or 1.0
    im = axes[1].pcolormesh(x, y, gp, shading="auto", cmap="RdBu_r", vmin=-lim, vmax=lim)
    fig.colorbar(im, ax=axes[1], label=r"$G_p$ (per unit area)")
    axes[1].set_title(r"$G_p$: stress shared with the probe", fontsize=10)
    _finish(fig, axes, title, png, ring="k")


def trace_figure(ncs, png: Path, span=200.0) -> None:
    """The probe velocity V_px / V_mean against t / tau_p over the first ``span`` tau_p
    of each run's steady window, one panel per run (a stuck run: V_px against t)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    ncs = list(ncs)
    fig, axes = plt.subplots(len(ncs), 1, figsize=(8, 1.7 * len(ncs) + 0.6),
                             squeeze=False, sharex=True)
    for ax, nc in zip(axes[:, 0], ncs):
        with xr.open_dataset(nc) as ds:
            if "V_series" not in ds:
                ax.text(0.02, 0.5, f"{nc.name}: no velocity series", transform=ax.transAxes)
                continue
            t = ds["t_series"].values
            V = ds["V_series"].values
            t0 = float(ds.attrs["t_average_start"])
            tau = float(ds.attrs.get("tau_p") or 1.0)
            stuck = bool(ds.attrs.get("stuck"))
            dv = float(ds.attrs.get("dV_over_V", math.nan))
        s = (t - t0) / tau
        w = (s >= 0) & (s <= span)
        ax.plot(s[w], V[w], lw=0.6, color="C3" if nc.name.startswith("rd") else "C0")
        ax.axhline(0.0 if stuck else 1.0, color="k", lw=0.4)
        ax.set_ylabel(r"$V_{px}/\bar V_p$", fontsize=8)
        ax.set_title(f"{nc.stem}: δV/V̄ = {dv:.3g}", fontsize=8, loc="left")
    axes[-1, 0].set_xlabel(r"$(t - t_{\rm window}) / \tau_p$,  $\tau_p = a_p / \bar V_p$")
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=100)
    plt.close(fig)


TRACE_COLUMNS = ("file", "dV_over_V", "tau_p", "window_tau_p", "dVdt_skewness",
                 "dVdt_max_over_dV")


def trace_table(ncs, csv_path: Path, step=0.02) -> list[dict]:
    """The shape of each run's velocity trace over its steady window
    (``fpd_fv.analysis.stats.trace_shape``: resampled every ``step`` tau_p, the
    skewness of d(V_px/V̄_p)/d(t/tau_p) and its largest magnitude over δV_p/V̄_p),
    one row per run, written to ``csv_path``; a stuck run or one without a series
    gets empty cells."""
    import xarray as xr

    from fpd_fv.analysis.stats import trace_shape
    from fpd_fv.files import write_csv_rows

    rows = []
    for nc in ncs:
        r = {"file": nc.name}
        with xr.open_dataset(nc) as ds:
            if "V_series" in ds and not ds.attrs.get("stuck"):
                t = ds["t_series"].values
                t0 = float(ds.attrs["t_average_start"])
                tau = float(ds.attrs["tau_p"])
                w = t >= t0
                sw = (t[w] - t0) / tau
                g, m = trace_shape(sw, ds["V_series"].values[w], step)
                r.update(dV_over_V=float(ds.attrs.get("dV_over_V", math.nan)), tau_p=tau,
                         window_tau_p=float(sw[-1]) if len(sw) else math.nan,
                         dVdt_skewness=g, dVdt_max_over_dV=m)
        rows.append(r)
    write_csv_rows(csv_path, TRACE_COLUMNS, rows, digits=4)
    return rows


def ring_figure(csv_path: Path, png: Path, F: float = 0.5) -> None:
    """The FPD mean-flow speed |<v>|/V̄_p of each ring of RINGS against the requested
    Phi, one panel per ring, one series per L, seed means with seed-to-seed errors
    (maps_seed_means.csv; a lone seed without a bar), and in a last panel the
    profile's shape, the outer ring's speed over the inner one's."""
    import csv

    import matplotlib.pyplot as plt

    from fpd_fv.analysis.archive import RINGS

    with open(csv_path, newline="") as fh:
        rows = [r for r in csv.DictReader(fh)
                if r["method"] == "fpd" and float(r["F"]) == F]
    fig, axes = plt.subplots(1, len(RINGS) + 1, figsize=(3.3 * (len(RINGS) + 1), 3.2))
    sizes = sorted({int(r["L"]) for r in rows})
    colour = {L: f"C{i}" for i, L in enumerate(sizes)}  # one colour per L in every panel
    keys = [f"speed_r{lo}_{hi}" for lo, hi in RINGS] + ["speed_far_over_near"]
    titles = ([f"{lo}-{hi} $a_p$ from the probe" for lo, hi in RINGS]
              + [f"shape: {RINGS[-1][0]}-{RINGS[-1][1]} over {RINGS[0][0]}-{RINGS[0][1]} $a_p$"])
    for ax, key, title in zip(axes, keys, titles):
        for L in sizes:
            pts = sorted((float(r["phi"]), float(r[key]),
                          float(r[key + "_err"]) if r[key + "_err"] else 0.0,
                          int(r["n_seeds"]))
                         for r in rows if int(r["L"]) == L and r[key])
            if pts:
                x, y, e, n = map(np.array, zip(*pts))
                ax.errorbar(x, y, yerr=e, marker="o", ms=4, capsize=2, color=colour[L],
                            label=f"L = {L} ({min(n)}-{max(n)} seeds)")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(r"$\Phi$ (requested)")
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
    top = max(ax.get_ylim()[1] for ax in axes[:len(RINGS)])
    for ax in axes[:len(RINGS)]:  # the ring speeds on one scale
        ax.set_ylim(0.0, top)
    axes[0].set_ylabel(r"ring mean of $|\langle v\rangle| / \bar V_p$")
    axes[-1].set_ylabel("ratio of the ring speeds")
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(f"FPD mean flow around the probe, F = {F:g} (probe frame)", fontsize=9)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=100)
    plt.close(fig)


def run_figures(nc: Path, params, figs: Path) -> None:
    """The figures of one kept run: its mean flow (FPD) and its density and G_p;
    ``params`` = (method, L, phi requested, F, seed)."""
    method, L, phi, F, seed = params
    label = (f"{method.upper()}, L = {L}, Phi = {phi:g} (requested), F = {F:g}, "
             f"seed {seed}")
    if method == "fpd":
        flow_figure(nc, figs / f"mean_flow_{nc.stem}.png", label=label)
    density_figure(nc, figs / f"density_{nc.stem}.png", label=label)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path, nargs="*",
                    help="study sweep directories (.../sweep)")
    ap.add_argument("--L", type=int, nargs="+", default=None)
    ap.add_argument("--phi", type=float, nargs="+", default=None,
                    help="requested area fractions")
    ap.add_argument("--methods", nargs="+", default=None)
    ap.add_argument("--data", type=Path, default=Path("docs/data"),
                    help="the maps go to DATA/maps/ (default docs/data)")
    ap.add_argument("--docs", type=Path, default=None,
                    help="folder of the figures (default: DATA/maps)")
    ap.add_argument("--traces", default=None, metavar="NAME",
                    help="also draw the velocity traces of these runs as DOCS/NAME.png")
    ap.add_argument("--archived", type=Path, nargs="+", default=[], metavar="NC",
                    help="runs kept earlier (DATA/maps/*.nc): they join the trace "
                         "figure and table")
    ap.add_argument("--redraw", action="store_true",
                    help="also draw the per-run figures of the --archived runs again")
    args = ap.parse_args(argv)
    if not args.sweep and not args.archived:
        ap.error("give SWEEP_DIR, or --archived NC ...")
    if args.archived and not (args.traces or args.redraw):
        ap.error("--archived: nothing to draw from these runs; add --traces NAME "
                 "(the trace figure) or --redraw (their own figures)")
    if args.redraw and not args.archived:
        ap.error("--redraw: it redraws the --archived runs; give --archived NC ...")
    missing = [nc for nc in args.archived if not nc.is_file()]
    if missing:
        ap.error(f"--archived: no such file: {', '.join(map(str, missing))}")
    archived = {nc: parse_archive_name(nc.stem) for nc in args.archived}
    for nc, params in archived.items():
        if params is None:
            ap.error(f"--archived {nc}: not a name of archive_name "
                     "(METHOD_L256_phi0.650_F0.5_seed1.nc)")
    from fpd_fv.analysis import analyze
    from fpd_fv.config import load_case

    pts = [p for sd in args.sweep
           for p in finished_points(sd, args.L, args.phi, args.methods)]
    if args.sweep and not pts:
        print("no finished point matches")
        return 1
    figs = args.docs or args.data / "maps"
    kept = []
    for path, _ in pts:
        case = load_case(path)
        name = archive_name(case.method, case.system.L, case.system.phi, case.drive.F,
                            case.system.seed)
        with tempfile.TemporaryDirectory() as tmp:
            # analyse a copy: the run's own folder stays as the sweep left it
            work = Path(tmp) / "run"
            shutil.copytree(path, work, ignore=shutil.ignore_patterns("checkpoint*"))
            analyze(work, figures=False)
            dest = args.data / "maps" / f"{name}.nc"
            keep_maps(work / "output" / "analysis.nc", dest)
        run_figures(dest, (case.method, case.system.L, case.system.phi, case.drive.F,
                           case.system.seed), figs)
        kept.append(dest)
        print(f"-> {dest} ({dest.stat().st_size / 1e3:.0f} kB)")
    if args.redraw:
        for nc, params in archived.items():
            run_figures(nc, params, figs)
    if args.traces:
        runs = kept + [nc for nc in args.archived if nc not in kept]
        trace_figure(runs, figs / f"{args.traces}.png")
        trace_table(runs, args.data / "maps" / f"{args.traces}.csv")
        print(f"-> {figs / args.traces}.png, {args.data / 'maps' / args.traces}.csv")
    if kept:
        print(f"-> {write_summary(args.data / 'maps')} and maps_seed_means.csv")
        ring_figure(args.data / "maps" / "maps_seed_means.csv", figs / "mean_flow_rings.png")
        print(f"-> {figs / 'mean_flow_rings.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
