"""``fpd_fv collect``: the finished points of a sweep as sweep.nc, sweep.csv and sweep.md."""
from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
from pathlib import Path

from ..files import utc_now, write_text_atomic
from ..rundir import OUTPUT_DIR, SUMMARY_FILE
from .points import FAILED_FILE, point_status
from .spec import SweepError, Sweep, load_sweep

__all__ = ["TABLE_COLUMNS", "collect_rows", "collect"]


#: the per-point quantities of sweep.csv / sweep.nc: name -> (long_name, units)
TABLE_COLUMNS = {
    "C_D": ("drag coefficient F_eff / V_mean", "1"),
    "C_D_err": ("statistical error of C_D (block averaging)", "1"),
    "C_D1": ("single-particle drag C_D^(1)(L) of the probe species", "1"),
    "C_D_ratio": ("C_D / C_D^(1)(L)", "1"),
    "C_D_ratio_err": ("statistical error of C_D / C_D^(1) (C_D_err / C_D1)", "1"),
    "C_D_hydro": ("hydrodynamic drag F / V_mean", "1"),
    "dV_over_V": ("probe velocity fluctuation delta V_p / V_mean over the averaging window",
                  "1"),
    "probe_travel": ("probe travel over the averaging window, in box lengths", "1"),
    "stuck": ("probe stuck (no measurable motion): 1, moving: 0", "1"),
    "V_mean": ("mean probe x velocity over the averaging window", "1"),
    "V_err": ("statistical error of V_mean", "1"),
    "phi_realised": ("realised area fraction of the start", "1"),
    "N": ("number of particles", "1"),
    "steps": ("time steps", "1"),
    "t_end": ("simulated time", "1"),
    "fluid_force_x_mean": ("mean x fluid force on the probe / F_eff", "1"),
    "solid_force_x_mean": ("mean x solid (pair) force on the probe / F_eff", "1"),
    "steady_drift": ("relative change of V between the halves of the window", "1"),
    "wall_seconds": ("wall time of the run", "s"),
}


_STATUS_CODES = {"new": 0, "partial": 1, "finished": 2, "failed": 3}


def _dv_over_v(outdir: Path, s: dict) -> float | None:
    """delta V_p / V_mean over the summary's averaging window, from probe.nc."""
    import numpy as np
    import xarray as xr

    from ..analysis.stats import uniform_velocity

    V = s.get("V_mean")
    if s.get("stuck") or not V:
        return None
    try:
        with xr.open_dataset(outdir / "probe.nc") as ds:
            t, x = ds["t"].values.astype(float), ds["x"].values.astype(float)
    except (OSError, KeyError, ValueError):
        return None
    t0 = float(s.get("t_average_start", t[0]))
    _, Vw, _ = uniform_velocity(t, x, t0, t[-1])
    return float(np.sqrt(np.mean((Vw - V) ** 2)) / V)


def collect_rows(sweep: Sweep) -> list[dict]:
    """One row per point: name, status, its dims and varying keys, the TABLE_COLUMNS
    of a finished point (None elsewhere) and the error of a failed one."""
    rows = []
    for p in sweep.points:
        d = p.dir(sweep.dir)
        row = {"name": p.name, "status": point_status(d), **p.coords, **p.extra}
        row.update({k: None for k in TABLE_COLUMNS})
        row["error"] = None
        sp = d / OUTPUT_DIR / SUMMARY_FILE
        if row["status"] == "finished":
            try:
                s = json.loads(sp.read_text(encoding="utf-8"))
                if not isinstance(s, dict):
                    raise ValueError(f"a JSON {type(s).__name__}, not an object")
            except (OSError, ValueError, RecursionError) as exc:
                raise SweepError(f"{sp}: not a readable summary ({exc}); run the point "
                                 f"again with --overwrite or remove its output/") from None
            for k in TABLE_COLUMNS:
                row[k] = s.get(k)
            row["phi_realised"] = s.get("phi")
            C1 = s.get("C_D1")
            if s.get("C_D_err") is not None and C1:
                row["C_D_ratio_err"] = s["C_D_err"] / C1
            row["stuck"] = int(bool(s.get("stuck")))
            row["dV_over_V"] = _dv_over_v(d / OUTPUT_DIR, s)
        elif row["status"] == "failed":
            with contextlib.suppress(OSError, ValueError):
                row["error"] = json.loads((d / FAILED_FILE).read_text())["error"]
        rows.append(row)
    return rows


def collect(sweep_or_dir) -> list[Path]:
    """Write ``sweep.nc`` (CF-1.11, one variable per TABLE_COLUMNS entry over the
    sweep dims; NaN where a point is missing or unfinished), ``sweep.csv`` and
    ``sweep.md``; returns their paths."""
    sweep = sweep_or_dir if isinstance(sweep_or_dir, Sweep) else load_sweep(sweep_or_dir)
    rows = collect_rows(sweep)
    paths = [_write_nc(sweep, rows), _write_csv(sweep, rows), _write_md(sweep, rows)]
    return paths


def _write_csv(sweep, rows) -> Path:
    path = sweep.dir / "sweep.csv"
    cols = ["name", "status", *sweep.varying, *TABLE_COLUMNS, "error"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else
                        repr(r[k]) if isinstance(r[k], float) else r[k]) for k in cols})
    write_text_atomic(path, buf.getvalue())
    return path


def _g(v, spec=".4g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return format(v, spec) if isinstance(v, (int, float)) else str(v)


def _write_md(sweep, rows) -> Path:
    path = sweep.dir / "sweep.md"
    head = [*sweep.varying, "C_D", "C_D/C_D^(1)", "δV_p/V̄_p", "travel (L)", "stuck",
            "wall (s)", "status"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cd = (f"{_g(r['C_D'])} ± {_g(r['C_D_err'], '.2g')}" if r["C_D"] is not None
              else "–")
        ra = (f"{_g(r['C_D_ratio'])} ± {_g(r['C_D_ratio_err'], '.2g')}"
              if r["C_D_ratio"] is not None else "–")
        st = r["status"] + (f": {r['error']}" if r.get("error") else "")
        stuck = "–" if r["stuck"] is None else ("yes" if r["stuck"] else "no")
        cells = [_g(r[k]) for k in sweep.varying] + [
            cd, ra, _g(r["dV_over_V"], ".3g"), _g(r["probe_travel"], ".3g"), stuck,
            _g(r["wall_seconds"], ".0f"), st.replace("|", "/")]
        lines.append("| " + " | ".join(cells) + " |")
    write_text_atomic(path, "\n".join(lines) + "\n")
    return path


def _coord_values(rows, key):
    vals = []
    for r in rows:
        if r[key] not in vals:
            vals.append(r[key])
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        vals.sort()
    return vals


def _write_nc(sweep, rows) -> Path:
    import numpy as np
    import xarray as xr

    from .. import __version__

    dims = sweep.dims
    coords = {k: _coord_values(rows, k) for k in dims}
    size = math.prod(len(v) for v in coords.values()) if dims else 1
    dense = size <= max(100_000, len(rows))
    if dense and dims:
        shape = tuple(len(coords[k]) for k in dims)
        index = [tuple(coords[k].index(r[k]) for k in dims) for r in rows]
        vdims = tuple(dims)
    else:  # a very sparse point set: one 'point' dimension
        shape = (len(rows),)
        index = [(i,) for i in range(len(rows))]
        vdims = ("point",)
    def put(values, dtype, fill):
        a = np.full(shape, fill, dtype=dtype)
        for ix, v in zip(index, values):
            if v is not None:
                a[ix] = v
        return a

    data = {}
    for k, (long_name, units) in TABLE_COLUMNS.items():
        if k == "stuck":
            data[k] = (vdims, put([r[k] for r in rows], np.int8, -1), {
                "long_name": long_name, "flag_values": np.array([0, 1], np.int8),
                "flag_meanings": "moving stuck"})
        else:
            data[k] = (vdims, put([r[k] for r in rows], float, np.nan),
                       {"long_name": long_name, "units": units})
    data["status"] = (vdims, put([_STATUS_CODES[r["status"]] for r in rows], np.int8, -1), {
        "long_name": "state of the point's run",
        "flag_values": np.array(list(_STATUS_CODES.values()), np.int8),
        "flag_meanings": " ".join(_STATUS_CODES)})
    data["point_name"] = (vdims, put([r["name"] for r in rows], object, ""),
                          {"long_name": "directory of the point in the sweep"})
    # varying keys that are not dims (and, for a point list, the dims too)
    per_point = [k for k in sweep.varying if k not in dims or vdims == ("point",)]
    ds_coords = {}
    for k in per_point:
        vals = [r[k] for r in rows]
        text = any(isinstance(v, str) for v in vals)
        var = (vdims, put(vals, object if text else float, "" if text else np.nan),
               {"long_name": f"case key {k} of the point"})
        if k in dims:
            ds_coords[k] = var
        else:
            data[k] = var
    if vdims != ("point",):
        for k in dims:
            v = coords[k]
            text = any(isinstance(x, str) for x in v)
            arr = np.array(v, dtype=object if text else None)
            ds_coords[k] = ((k,), arr, {"long_name": f"case key {k}",
                                        **({} if text else {"units": "1"})})
    ds = xr.Dataset({k: xr.Variable(*v) for k, v in data.items()},
                    coords={k: xr.Variable(*v) for k, v in ds_coords.items()})
    ds.attrs = {
        "Conventions": "CF-1.11",
        "title": f"fpd_fv sweep {sweep.dir.name}",
        "institution": "fpd_fv simulation",
        "source": f"fpd_fv {__version__} (fpd_fv collect)",
        "history": f"{utc_now()} fpd_fv collect",
        "references": "Tanaka & Araki, Phys. Rev. Lett. 85, 1338 (2000)",
        "comment": "lattice units (spacing 1, time rho l^2/eta_s); NaN: point not "
                   "finished (see status) or no value (a stuck probe has no C_D)",
        "sweep_dims": " ".join(dims),
        "sweep_toml": sweep.text,
    }
    path = sweep.dir / "sweep.nc"
    tmp = path.with_name(f".sweep.nc.{os.getpid()}.tmp")
    enc = {}
    for k, var in ds.variables.items():
        if var.dtype == object:
            enc[k] = {"dtype": str}
        elif var.dtype.kind == "f":
            enc[k] = {"_FillValue": np.nan}
        elif var.dtype == np.int8:
            enc[k] = {"_FillValue": np.int8(-1)}
    ds.to_netcdf(tmp, engine="netcdf4", encoding=enc)
    os.replace(tmp, path)
    return path
