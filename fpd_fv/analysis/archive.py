"""Small committed archives of a run's analysis: the probe-frame maps, G_u and the
velocity trace of ``analysis.nc`` as compressed float32 netCDF (4 significant digits,
the analysis' CF attributes and scalars), and a table of what they hold.

Used by scripts/study_maps.py (maps of finished study runs) and scripts/fig4_maps.py
(``--data``): one file per run, named by :func:`archive_name`, under ``docs/data/maps/``
with ``maps_summary.csv`` beside them (:func:`write_summary`).
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

__all__ = ["MAP_VARIABLES", "TRACE_VARIABLES", "SIGNIFICANT_DIGITS", "SHELL", "RINGS",
           "SUMMARY_COLUMNS", "SEED_MEAN_QUANTITIES", "archive_name", "keep_maps",
           "shell_summary", "seed_means", "write_summary"]

MAP_VARIABLES = ("flow_u", "flow_v", "flow_dv", "relative_density", "G_p", "G_u",
                 "dissipation")
#: the probe's velocity (force drive) or drive-force (velocity drive) series
TRACE_VARIABLES = ("V_series", "F_series")
#: significant digits kept (netCDF quantization; the maps' own statistical errors are
#: far larger than 1e-4 relative)
SIGNIFICANT_DIGITS = 4
#: the contact shell of the summary, r / a_p: hosts touching the probe have their
#: centres at r = a_p + a_host (1.8-2.2 a_p for the two species)
SHELL = (1.6, 2.4)
#: rings of the flow profile, r / a_p (each twice the radius of the last): the mean
#: flow speed |<v>| / V_p and the fluctuation delta v / V_p averaged over the map bins
#: in each, to read how far the probe's wake reaches and how it changes with F or Phi
RINGS = ((2, 4), (4, 8), (8, 16))
#: the rings whose speed ratio is the profile's shape (``speed_far_over_near``): any
#: normalisation of the flow by one velocity (V̄_p, or the probe's velocity relative to
#: the rest of the box) cancels from it
_NEAR, _FAR = (f"speed_r{lo}_{hi}" for lo, hi in (RINGS[0], RINGS[-1]))
#: the scalars of the summary (the analysis' attributes)
SUMMARY_SCALARS = ("C_D", "C_D_err", "C_D_ratio", "dV_over_V", "tau_p", "probe_travel_over_L",
                   "spectrum_peak_f_tau_p", "fluid_force_abs_x_mean",
                   "solid_force_abs_x_mean", "map_samples")


def archive_name(method: str, L: int, phi: float, F: float, seed: int) -> str:
    """``{method}_L{L}_phi{phi:.3f}_F{F:g}_seed{seed}`` (phi: the requested fraction)."""
    return f"{method}_L{int(L)}_phi{float(phi):.3f}_F{float(F):g}_seed{int(seed)}"


_ARCHIVE_NAME = re.compile(r"(?P<method>[a-z]+)_L(?P<L>\d+)_phi(?P<phi>[0-9.]+)"
                           r"_F(?P<F>[0-9.e+-]+)_seed(?P<seed>\d+)")


def parse_archive_name(stem: str):
    """The parameters of an :func:`archive_name` (method, L, phi, F, seed), or None
    for a name it does not make."""
    m = _ARCHIVE_NAME.fullmatch(stem)
    if m is None:
        return None
    return (m["method"], int(m["L"]), float(m["phi"]), float(m["F"]), int(m["seed"]))


def keep_maps(analysis_nc, dest) -> None:
    """Write the map and trace variables (and the global attributes) of an analysis.nc
    as a compressed float32 netCDF at ``dest``."""
    import xarray as xr

    with xr.open_dataset(analysis_nc) as ds:
        keep = [v for v in MAP_VARIABLES + TRACE_VARIABLES if v in ds]
        out = ds[keep].astype("float32").load()
        out.attrs = dict(ds.attrs)
    out.attrs["comment"] = (out.attrs.get("comment", "") + "; maps of the run's "
                            "analysis (fpd_fv analyze), kept by fpd_fv.analysis.archive, "
                            f"{SIGNIFICANT_DIGITS} significant digits").lstrip("; ")
    enc = {v: {"zlib": True, "complevel": 5, "dtype": "float32",
               "significant_digits": SIGNIFICANT_DIGITS} for v in keep}
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_suffix(".nc.tmp")
    out.to_netcdf(tmp, encoding=enc)
    tmp.replace(dest)


def shell_summary(nc: Path) -> dict:
    """The run's scalars and, in the contact shell SHELL around the probe, the mean
    relative host density and the summed G_p (its integral over the bins, i.e. times
    the bin area) in front (x > a_p/2), beside (|x| < a_p/2) and behind (x < -a_p/2);
    and in each ring of RINGS the mean flow speed and delta v, and the speed of the
    outer ring over the inner one (``speed_far_over_near``, the profile's shape).  A
    ring the map's edge cuts is averaged over its bins inside the map; a ring that
    starts at or beyond the edge (or a map without the flow) reads None."""
    import xarray as xr

    nc = Path(nc)
    with xr.open_dataset(nc) as ds:
        a = float(ds.attrs["a_probe"])
        out = {"file": nc.name}
        out.update({k: float(ds.attrs[k]) if k in ds.attrs else None
                    for k in SUMMARY_SCALARS})
        x = ds["x_bin"].values / a
        y = ds["y_bin"].values / a
        area = abs(ds["x_bin"].values[1] - ds["x_bin"].values[0]) * abs(
            ds["y_bin"].values[1] - ds["y_bin"].values[0])
        X, Y = np.meshgrid(x, y)
        shell = (np.hypot(X, Y) > SHELL[0]) & (np.hypot(X, Y) < SHELL[1])
        rho, gp = ds["relative_density"].values, ds["G_p"].values
        for side, sel in (("front", X > 0.5), ("side", np.abs(X) <= 0.5),
                          ("back", X < -0.5)):
            m = shell & sel
            out[f"density_{side}"] = float(np.nanmean(rho[m]))
            out[f"G_p_{side}"] = float(np.nansum(gp[m]) * area)
        out.update(_ring_profile(ds, a))
    return out


def _ring_profile(ds, a: float) -> dict:
    """speed_rLO_HI and dv_rLO_HI of :func:`shell_summary`."""
    out = {f"{q}_r{lo}_{hi}": None for lo, hi in RINGS for q in ("speed", "dv")}
    out["speed_far_over_near"] = None
    if not all(v in ds for v in ("flow_u", "flow_v", "flow_dv")):
        return out
    X, Y = np.meshgrid(ds["x_rel"].values / a, ds["y_rel"].values / a)
    r = np.hypot(X, Y)
    edge = min(np.abs(X).max(), np.abs(Y).max())
    speed = np.hypot(ds["flow_u"].values, ds["flow_v"].values)
    dv = ds["flow_dv"].values
    for lo, hi in RINGS:
        sel = (r >= lo) & (r < hi)
        if lo < edge and np.any(sel & np.isfinite(speed)):
            out[f"speed_r{lo}_{hi}"] = float(np.nanmean(speed[sel]))
            out[f"dv_r{lo}_{hi}"] = float(np.nanmean(dv[sel]))
    near, far = out[_NEAR], out[_FAR]
    out["speed_far_over_near"] = None if near is None or far is None else far / near
    return out



SUMMARY_COLUMNS = (("file",) + SUMMARY_SCALARS
                   + tuple(f"density_{s}" for s in ("front", "side", "back"))
                   + tuple(f"G_p_{s}" for s in ("front", "side", "back"))
                   + tuple(f"{q}_r{lo}_{hi}" for lo, hi in RINGS for q in ("speed", "dv"))
                   + ("speed_far_over_near",))


#: the quantities of maps_seed_means.csv (each with a seed-to-seed error ``_err``)
SEED_MEAN_QUANTITIES = (("C_D_ratio", "dV_over_V")
                        + tuple(f"density_{s}" for s in ("front", "back"))
                        + tuple(f"G_p_{s}" for s in ("front", "back"))
                        + tuple(f"{q}_r{lo}_{hi}" for lo, hi in RINGS
                                for q in ("speed", "dv")) + ("speed_far_over_near",))
SEED_MEAN_COLUMNS = (("method", "L", "phi", "F", "n_seeds", "seeds")
                     + tuple(c for q in SEED_MEAN_QUANTITIES for c in (q, q + "_err")))


def seed_means(rows) -> list[dict]:
    """One row per (method, L, requested phi, F) of :func:`shell_summary` rows whose
    files are named by :func:`archive_name`: the seeds kept and, per quantity of
    SEED_MEAN_QUANTITIES, the mean over the seeds that have it with the seed-to-seed
    standard error std/sqrt(n) (the project's rule, :func:`.stats.seed_mean`; one seed:
    its value and no error, since a map's own error is not recorded).  Rows of other
    names are left out."""
    from fpd_fv.analysis.stats import seed_mean

    groups: dict[tuple, list] = {}
    for r in rows:
        params = parse_archive_name(Path(r["file"]).stem)
        if params is not None:
            groups.setdefault(params[:4], []).append((params[4], r))
    out = []
    for (method, L, phi, F), members in sorted(groups.items()):
        members.sort(key=lambda m: m[0])
        row = {"method": method, "L": L, "phi": phi, "F": F, "n_seeds": len(members),
               "seeds": " ".join(str(seed) for seed, _ in members)}
        for q in SEED_MEAN_QUANTITIES:
            mean, err, _ = seed_mean([r.get(q) for _, r in members], require_all=False)
            row[q], row[q + "_err"] = mean, (err if len(members) > 1 else None)
        out.append(row)
    return out


def write_summary(maps_dir) -> Path:
    """maps_summary.csv of every kept map file in ``maps_dir`` (:func:`shell_summary`;
    floats to 6 significant digits, None as an empty cell), and beside it
    maps_seed_means.csv (:func:`seed_means`).  Returns the summary's path."""
    from fpd_fv.files import write_csv_rows

    maps_dir = Path(maps_dir)
    rows = [shell_summary(f) for f in sorted(maps_dir.glob("*.nc"))]
    write_csv_rows(maps_dir / "maps_seed_means.csv", SEED_MEAN_COLUMNS, seed_means(rows))
    return write_csv_rows(maps_dir / "maps_summary.csv", SUMMARY_COLUMNS, rows)
