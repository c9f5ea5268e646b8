"""Probe-frame maps of finished study runs as small committed netCDF files: the mean
flow around the probe, its deviation, the host density and G_p (docs/physics.md
§5.3-5.5), and a figure of the mean flow per run.

Runs nothing new: every run of a study sweep (scripts/fig2_drag_vs_phi.py) already
accumulates these maps in its means.nc; this script analyses the chosen finished
points (``fpd_fv.analysis.analyze``, the same as ``python -m fpd_fv analyze``) and
keeps the maps only, float32 and compressed, with the analysis' CF attributes and
scalars (C_D, V_mean, window, samples), one file per run:
``DATA/maps/{method}_L{L}_phi{phi:.3f}_seed{seed}.nc``.

Run:   python scripts/study_maps.py SWEEP_DIR [--L 256] [--phi 0.3 0.65]
                                   [--methods fpd] [--data docs/data] [--docs docs/figures]
"""
from __future__ import annotations

import argparse
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

MAP_VARIABLES = ("flow_u", "flow_v", "flow_dv", "relative_density", "G_p", "dissipation")
#: significant digits kept (netCDF quantization; the maps' own statistical errors are
#: far larger than 1e-4 relative)
SIGNIFICANT_DIGITS = 4


def finished_points(sweep_dir: Path, Ls=None, phis=None, methods=None):
    """(point directory, case parameters) of the finished points of a sweep that match
    the filters (phi: the requested area fraction, within 1e-9)."""
    from fpd_fv.sweep import load_sweep, point_status

    sweep = load_sweep(sweep_dir)
    out = []
    for p in sweep.points:
        v = {**p.coords, **p.extra}
        if Ls and int(v.get("L", -1)) not in Ls:
            continue
        if methods and v.get("method") not in methods:
            continue
        if phis and not any(math.isclose(float(v.get("phi", -1)), x, abs_tol=1e-9)
                            for x in phis):
            continue
        if point_status(p.dir(sweep_dir)) != "finished":
            continue
        out.append((p.dir(sweep_dir), v))
    return out


def keep_maps(analysis_nc: Path, dest: Path) -> None:
    """Write the map variables (and the global attributes) of an analysis.nc as a
    compressed float32 netCDF at ``dest``."""
    import xarray as xr

    with xr.open_dataset(analysis_nc) as ds:
        keep = [v for v in MAP_VARIABLES if v in ds]
        out = ds[keep].astype("float32").load()
        out.attrs = dict(ds.attrs)
    out.attrs["comment"] = (out.attrs.get("comment", "") + "; maps of the run's "
                            "analysis (fpd_fv analyze), kept by scripts/study_maps.py, "
                            f"{SIGNIFICANT_DIGITS} significant digits").lstrip("; ")
    enc = {v: {"zlib": True, "complevel": 5, "dtype": "float32",
               "significant_digits": SIGNIFICANT_DIGITS} for v in keep}
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_suffix(".nc.tmp")
    out.to_netcdf(tmp, encoding=enc)
    tmp.replace(dest)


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
    for ax in axes:
        ax.add_patch(plt.Circle((0, 0), 1.0, fill=False, ls="--", color="w"))
        ax.set_aspect("equal")
        ax.set_xlabel(r"$x / a_p$  (drive along +x)")
        ax.set_ylabel(r"$y / a_p$")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=100)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path, help="a study sweep directory (.../sweep)")
    ap.add_argument("--L", type=int, nargs="+", default=None)
    ap.add_argument("--phi", type=float, nargs="+", default=None,
                    help="requested area fractions")
    ap.add_argument("--methods", nargs="+", default=None)
    ap.add_argument("--data", type=Path, default=Path("docs/data"),
                    help="the maps go to DATA/maps/ (default docs/data)")
    ap.add_argument("--docs", type=Path, default=None,
                    help="folder of the mean-flow figures (default: DATA/maps)")
    args = ap.parse_args(argv)
    from fpd_fv.analysis import analyze

    pts = finished_points(args.sweep, args.L, args.phi, args.methods)
    if not pts:
        print("no finished point matches")
        return 1
    for path, v in pts:
        name = (f"{v['method']}_L{int(v['L'])}_phi{float(v['phi']):.3f}_"
                f"seed{int(v.get('seed', 1))}")
        with tempfile.TemporaryDirectory() as tmp:
            # analyse a copy: the run's own folder stays as the sweep left it
            work = Path(tmp) / "run"
            shutil.copytree(path, work, ignore=shutil.ignore_patterns("checkpoint*"))
            analyze(work, figures=False)
            dest = args.data / "maps" / f"{name}.nc"
            keep_maps(work / "output" / "analysis.nc", dest)
        if v["method"] == "fpd":
            label = (f"FPD, L = {int(v['L'])}, Phi = {float(v['phi']):g} (requested), "
                     f"seed {int(v.get('seed', 1))}")
            flow_figure(dest, (args.docs or args.data / "maps") / f"mean_flow_{name}.png",
                        label=label)
        print(f"-> {dest} ({dest.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
