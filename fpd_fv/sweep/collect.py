"""``fpd_fv collect``: the finished points of a sweep as sweep.nc, sweep.csv and sweep.md.

Every drag number comes from the one rule of :mod:`fpd_fv.analysis.drag` (the run's
summary; a summary written before that rule existed is recomputed from the point's
``probe.nc`` with its case's ``[run] transient`` and ``stuck_travel``).  A point whose
probe travelled less than 2 L over the window is flagged ``converged = 0``.  Points
that differ only in ``seed`` are also combined (:func:`seed_means`): the seed mean with
the seed-to-seed standard error, in ``sweep_seeds.csv`` and a second table of
``sweep.md``.
"""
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
from ..analysis.drag import CONVERGED_TRAVEL
from ..analysis.stats import seed_mean
from ..analysis.summary import rest_frame_factor
from .points import FAILED_FILE, point_status
from .spec import SweepError, Sweep, load_sweep

__all__ = ["TABLE_COLUMNS", "SEED_COLUMNS", "collect_rows", "seed_means", "collect",
           "refresh_reference", "open_sweep", "NC_NAMES"]


#: the per-point quantities of sweep.csv / sweep.nc: name -> (long_name, units)
TABLE_COLUMNS = {
    "C_D": ("drag coefficient F_eff / V_mean", "1"),
    "C_D_err": ("statistical error of C_D (integrated autocorrelation time of the "
                "probe velocity)", "1"),
    "C_D1": ("single-particle drag C_D^(1)(L) of the probe species", "1"),
    "C_D_ratio": ("C_D / C_D^(1)(L)", "1"),
    "C_D_ratio_err": ("statistical error of C_D / C_D^(1) (C_D_err / C_D1)", "1"),
    "C_D_hydro": ("hydrodynamic drag F / V_mean", "1"),
    "dV_over_V": ("probe velocity fluctuation delta V_p / V_mean over the averaging window",
                  "1"),
    "probe_travel": ("probe travel over the averaging window, in box lengths", "1"),
    "stuck": ("probe stuck (no measurable motion): 1, moving: 0", "1"),
    "converged": ("probe travelled at least 2 L over the averaging window: 1, not: 0",
                  "1"),
    "error_reliable": ("averaging window longer than 50 velocity correlation times: 1",
                       "1"),
    "V_corr_time": ("integrated correlation time of the probe velocity", "1"),
    "V_mean": ("mean probe x velocity over the averaging window", "1"),
    "F_mean": ("mean drive force on the probe over the averaging window (prescribed "
               "velocity)", "1"),
    "F_err": ("statistical error of F_mean (integrated autocorrelation time of the "
              "drive force)", "1"),
    "dF_over_F": ("drive-force fluctuation delta F / F_mean over the averaging window "
                  "(prescribed velocity)", "1"),
    "V_err": ("statistical error of V_mean", "1"),
    "phi_realised": ("realised area fraction of the start", "1"),
    "N": ("number of particles", "1"),
    "steps": ("time steps", "1"),
    "t_end": ("simulated time", "1"),
    "fluid_force_x_mean": ("mean x fluid force on the probe / F_eff", "1"),
    "solid_force_x_mean": ("mean x solid (pair) force on the probe / F_eff", "1"),
    "total_force_x_mean": ("mean x total (fluid + solid) force on the probe / F_eff", "1"),
    "fluid_force_abs_x_mean": ("mean |x fluid force| on the probe / F_eff", "1"),
    "solid_force_abs_x_mean": ("mean |x solid force| on the probe / F_eff", "1"),
    "total_force_abs_x_mean": ("mean |x total force| on the probe / F_eff", "1"),
    "fluid_force_abs_mean": ("mean |fluid force| on the probe / F_eff", "1"),
    "solid_force_abs_mean": ("mean |solid force| on the probe / F_eff", "1"),
    "total_force_abs_mean": ("mean |total force| on the probe / F_eff", "1"),
    "steady_drift": ("relative change of V between the halves of the window", "1"),
    "C_D_rest": ("drag with the probe velocity relative to the mean velocity of the "
                 "rest of the system (the study's frame): C_D times rest_frame_factor",
                 "1"),
    "C_D_rest_err": ("statistical error of C_D_rest", "1"),
    "V_rel_mean": ("mean probe x velocity relative to the ring of hosts around it over "
                   "the averaging window", "1"),
    "V_rel_err": ("statistical error of V_rel_mean", "1"),
    "C_D_rel": ("drag relative to the packing F_eff / V_rel_mean (stuck: none)", "1"),
    "C_D_rel_err": ("statistical error of C_D_rel", "1"),
    "relative_travel": ("probe travel relative to the ring of hosts over the averaging "
                        "window, in probe radii", "1"),
    "state": ("motion of the probe relative to the packing", "1"),
    "V_hosts_mean": ("mean x velocity of all hosts over the averaging window", "1"),
    "C_D1_stokes": ("Stokes-limit single-particle drag C_D^(1)_0(L) of the probe", "1"),
    "C_D_ratio_stokes": ("C_D / C_D^(1)_0(L), the Stokes-limit normalisation", "1"),
    "wall_seconds": ("wall time of the run", "s"),
}


#: case keys stored under another name in sweep.nc: xarray's .sel takes "method" as its
#: own keyword (:func:`open_sweep` reads files of either spelling)
NC_NAMES = {"method": "method_name"}


def open_sweep(path):
    """A sweep.nc as an xarray Dataset (loaded), with the names of this version: a file
    written before the rename (a dimension ``method``) comes back with ``method_name``.
    ``path``: the file or its sweep directory."""
    import xarray as xr

    path = Path(path)
    if path.is_dir():
        path = path / "sweep.nc"
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    return ds.rename({k: v for k, v in NC_NAMES.items()
                      if (k in ds.variables or k in ds.dims) and v not in ds.variables})


#: the files collect writes into the sweep directory
OUTPUT_FILES = ("sweep.nc", "sweep.csv", "sweep.md", "sweep_seeds.csv")

_STATUS_CODES = {"new": 0, "partial": 1, "finished": 2, "failed": 3}


#: flags stored as 0/1 (-1: no value)
#: the motion states (fpd_fv.analysis.relative.STATES), stored as their index
_STATE_MEANINGS = "stuck creep flowing"
_FLAGS = {"stuck": "moving stuck", "converged": "not_converged converged",
          "error_reliable": "error_lower_bound error_reliable"}


def _drag_entries(outdir: Path, s: dict, case) -> dict:
    """The drag entries of a finished point: its summary's, or, for a summary written
    before the present rule (no ``state`` key: before the rest frame, the host
    records and the window by travel), recomputed from ``probe.nc`` with the case's
    window (the defaults, for a case of an earlier version)."""
    if "state" in s:
        return s
    import xarray as xr

    from ..analysis.summary import probe_summary, run_window

    try:
        with xr.open_dataset(outdir / "probe.nc") as ds:
            probe = {k: ds[k].values for k in ("t", "x", "dt", "fluid_fx", "fluid_fy",
                                               "solid_fx", "solid_fy", "drive_fx",
                                               "hosts_x", "ring_dx", "ring_n")
                     if k in ds.variables}
        dr = case.drive
        d, e = probe_summary(probe, float(s["F_eff"]), float(s["a_probe"]), int(s["L"]),
                             transient=case.run.transient,
                             stuck_travel=case.run.stuck_travel,
                             V=dr.V_steady or None,
                             ratio=float(s["Omega2_probe"]) / float(s["Omega_probe"]),
                             **run_window(case.run), rest_factor=rest_frame_factor(s),
                             steady=dr.has_steady_part)
    except (OSError, KeyError, ValueError):
        return s
    out = dict(s, **e)
    C1 = s.get("C_D1")
    ok = e["C_D"] is not None
    out["C_D_ratio"] = d.C_D / C1 if (ok and C1) else None
    if not case.drive.velocity:
        out["C_D_hydro"] = s["F"] / d.V_mean if ok and s.get("F") else None
    return out


def _base_method(sweep) -> str:
    from ..methods import DEFAULT_METHOD

    m = (getattr(sweep, "base", None) or {}).get("method", DEFAULT_METHOD)
    return str(m.get("name", DEFAULT_METHOD) if isinstance(m, dict) else m)


def collect_rows(sweep: Sweep) -> list[dict]:
    """One row per point: name, status, its dims and varying keys, the TABLE_COLUMNS
    of a finished point (None elsewhere) and the error of a failed one."""
    rows = []
    for p in sweep.points:
        d = p.dir(sweep.dir)
        row = {"name": p.name, "status": point_status(d), **p.coords, **p.extra}
        # the method of every point, varied or not (fit groups by it: never "None")
        row.setdefault("method", _base_method(sweep))
        row.update({k: None for k in TABLE_COLUMNS})
        row["error"] = None
        row["quality_flags"] = None
        sp = d / OUTPUT_DIR / SUMMARY_FILE
        if row["status"] == "finished":
            try:
                s = json.loads(sp.read_text(encoding="utf-8"))
                if not isinstance(s, dict):
                    raise ValueError(f"a JSON {type(s).__name__}, not an object")
            except (OSError, ValueError, RecursionError) as exc:
                raise SweepError(f"{sp}: not a readable summary ({exc}); run the point "
                                 f"again with --overwrite or remove its output/") from None
            s = _drag_entries(d / OUTPUT_DIR, s, p.case)
            for k in TABLE_COLUMNS:
                row[k] = s.get(k)
            row["phi_realised"] = s.get("phi")
            C1 = s.get("C_D1")
            if s.get("C_D_err") is not None and C1:
                row["C_D_ratio_err"] = s["C_D_err"] / C1
            if row["converged"] is None and s.get("probe_travel") is not None:
                row["converged"] = bool(s["probe_travel"] >= CONVERGED_TRAVEL)
            for k in _FLAGS:
                if row[k] is not None:
                    row[k] = int(bool(row[k]))
            row["quality_flags"] = " ".join(sorted(s.get("quality_flags") or {}))
        elif row["status"] == "failed":
            with contextlib.suppress(OSError, ValueError):
                row["error"] = json.loads((d / FAILED_FILE).read_text())["error"]
        rows.append(row)
    return rows


#: the columns of a seed-combined point
SEED_COLUMNS = ("n_seeds", "n_stuck", "n_not_converged", "phi_realised", "C_D", "C_D_err",
                "C_D_err_stat", "C_D_ratio", "C_D_ratio_err", "dV_over_V", "dV_over_V_err",
                "stuck", "converged", "C_D_rest", "C_D_rest_err", "C_D_ratio_stokes",
                "C_D_ratio_stokes_err")


def seed_means(rows, keys, seed_key="seed") -> list[dict]:
    """Combine the finished points that differ only in ``seed_key``.

    ``rows``: :func:`collect_rows` rows (or sweep.csv rows); ``keys``: the varying
    keys of the sweep.  One row per group of the other keys with at least two seeds:
    the keys, n_seeds, and, over the seeds, phi_realised (mean), C_D, C_D_ratio,
    C_D_rest and C_D_ratio_stokes (the seed mean, where every seed has it) with the
    seed-to-seed standard error std/sqrt(n) (``C_D_err``, ``C_D_ratio_err``, ...) and the combined statistical error sqrt(sum err^2)/n
    (``C_D_err_stat``); dV_over_V likewise (seed mean, seed-to-seed error
    ``dV_over_V_err``) where every seed has it.  A group with any stuck seed is stuck
    (no mean: the seeds do not agree that the probe moves); converged only when every
    seed is.  Returns []
    when the sweep does not vary ``seed_key``.
    """
    import numpy as np

    if seed_key not in keys:
        return []
    others = [k for k in keys if k != seed_key]
    groups: dict[tuple, list] = {}
    for r in rows:
        if str(r.get("status", "finished")) != "finished":
            continue
        groups.setdefault(tuple(str(r.get(k)) for k in others), []).append(r)
    out = []
    for key, rs in groups.items():
        if len(rs) < 2:
            continue
        f = lambda r, k: _num(r.get(k))  # noqa: E731
        stuck = [bool(f(r, "stuck") == 1) for r in rs]
        conv = [bool(f(r, "converged") == 1) for r in rs]
        row = {k: rs[0].get(k) for k in others}
        row.update(n_seeds=len(rs), n_stuck=sum(stuck),
                   n_not_converged=len(rs) - sum(conv),
                   phi_realised=float(np.mean([f(r, "phi_realised") for r in rs])),
                   stuck=int(any(stuck)), converged=int(all(conv)),
                   C_D=None, C_D_err=None, C_D_err_stat=None, C_D_ratio=None,
                   C_D_ratio_err=None, dV_over_V=None, dV_over_V_err=None,
                   C_D_rest=None, C_D_rest_err=None, C_D_ratio_stokes=None,
                   C_D_ratio_stokes_err=None)
        if not any(stuck):
            for k in ("C_D", "C_D_ratio", "dV_over_V", "C_D_rest", "C_D_ratio_stokes"):
                mean, err, _ = seed_mean([f(r, k) for r in rs])  # every seed has it
                if mean is not None:
                    row[k], row[k + "_err"] = mean, err
            e = np.array([f(r, "C_D_err") for r in rs])
            if np.all(np.isfinite(e)):
                row["C_D_err_stat"] = float(math.sqrt(np.sum(e * e)) / len(rs))
        out.append(row)
    return out


def _num(v):
    if v is None or v == "":
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


#: appended to the source line of a reference drag filled in after the run
REFRESHED = " (filled in after the run by fpd_fv collect --refresh-reference)"


def refresh_reference(point_dir, table=None) -> str | None:
    """Fill in the reference drag C_D^(1) of a finished FPD run whose summary has none
    (the drag table had no entry for its box when the run ended, or could not be read):
    look it up in the table now (``table``: a :class:`fpd_fv.friction.DragTable`, None:
    the packaged one), then write C_D1, its source, C_D_ratio and the quality flags
    into summary.json.  Returns the new source line, or None when nothing changed (the
    summary has a C_D1 already, the run is RD, whose friction the run itself needed,
    or the table still has nothing)."""
    from ..config import load_case
    from ..files import write_json_atomic
    from ..friction import DragTable
    from ..quality import quality_flags

    point_dir = Path(point_dir)
    path = point_dir / OUTPUT_DIR / SUMMARY_FILE
    if not path.is_file():
        return None
    summary = json.loads(path.read_text(encoding="utf-8"))
    from ..methods import find_spec

    spec = find_spec(summary.get("method"))
    if spec is None or not spec.reference_from_table or summary.get("C_D1") is not None:
        return None
    C1, src = (table or DragTable()).probe_drag(load_case(point_dir))
    if C1 is None:
        return None
    C_D = summary.get("C_D")
    summary.update({"C_D1": C1, "C_D1_source": src + REFRESHED,
                    "C_D_ratio": (C_D / C1) if C_D is not None else None})
    summary["quality_flags"] = quality_flags(summary)
    write_json_atomic(path, summary)
    return summary["C_D1_source"]


def collect(sweep_or_dir) -> list[Path]:
    """Write ``sweep.nc`` (CF-1.11, one variable per TABLE_COLUMNS entry over the
    sweep dims; NaN where a point is missing or unfinished), ``sweep.csv`` and
    ``sweep.md``; returns their paths."""
    sweep = sweep_or_dir if isinstance(sweep_or_dir, Sweep) else load_sweep(sweep_or_dir)
    for name in OUTPUT_FILES:  # refuse before writing any of them
        p = sweep.dir / name
        if (p.exists() or p.is_symlink()) and not p.is_file():
            raise SweepError(f"{p}: exists and is not a regular file; nothing was "
                             f"written (move it away and collect again)")
    rows = collect_rows(sweep)
    seeds = seed_means(rows, sweep.varying)
    paths = [_write_nc(sweep, rows), _write_csv(sweep, rows), _write_md(sweep, rows, seeds)]
    if seeds:
        paths.append(_write_seeds_csv(sweep, seeds))
    return paths


def _write_seeds_csv(sweep, seeds) -> Path:
    path = sweep.dir / "sweep_seeds.csv"
    cols = [k for k in sweep.varying if k != "seed"] + list(SEED_COLUMNS)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in seeds:
        w.writerow({k: ("" if r.get(k) is None else
                        repr(r[k]) if isinstance(r[k], float) else r[k]) for k in cols})
    write_text_atomic(path, buf.getvalue())
    return path


def _write_csv(sweep, rows) -> Path:
    path = sweep.dir / "sweep.csv"
    cols = ["name", "status", *sweep.varying, *TABLE_COLUMNS,
            *([] if "method" in sweep.varying else ["method"]), "quality_flags", "error"]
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


def _wall(v) -> str:
    """Wall seconds: two significant figures below 100 s (not "0" for short runs)."""
    if isinstance(v, (int, float)) and math.isfinite(v) and v < 100:
        return format(v, ".2g")
    return _g(v, ".0f")


def _write_md(sweep, rows, seeds=()) -> Path:
    path = sweep.dir / "sweep.md"
    head = [*sweep.varying, "C_D", "C_D/C_D^(1)", "δV_p/V̄_p", "travel (L)", "stuck",
            "state", "converged", "wall (s)", "flags", "status"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cd = (f"{_g(r['C_D'])} ± {_g(r['C_D_err'], '.2g')}" if r["C_D"] is not None
              else "–")
        ra = (f"{_g(r['C_D_ratio'])} ± {_g(r['C_D_ratio_err'], '.2g')}"
              if r["C_D_ratio"] is not None else "–")
        st = r["status"] + (f": {r['error']}" if r.get("error") else "")
        stuck = "–" if r["stuck"] is None else ("yes" if r["stuck"] else "no")
        conv = "–" if r["converged"] is None else ("yes" if r["converged"] else
                                                   "**no** (< 2 L)")
        cells = [_g(r[k]) for k in sweep.varying] + [
            cd, ra, _g(r["dV_over_V"], ".3g"), _g(r["probe_travel"], ".3g"), stuck,
            r.get("state") or "–", conv,
            _wall(r["wall_seconds"]), r.get("quality_flags") or "–", st.replace("|", "/")]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "C_D errors: integrated autocorrelation time of the probe velocity; "
              "converged: the probe travelled at least 2 L over the averaging window; "
              "stuck: no measurable motion in the lab frame; state: the motion relative "
              "to the packing (stuck, creep, flowing; docs/physics.md 5.13)."]
    if seeds:
        keys = [k for k in sweep.varying if k != "seed"]
        head = [*keys, "seeds", "Φ", "C_D (seed mean ± seed-to-seed)", "C_D/C_D^(1)",
                "stuck seeds", "not converged"]
        lines += ["", "Seed means (the error is the seed-to-seed standard error):", "",
                  "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in seeds:
            cd = (f"{_g(r['C_D'])} ± {_g(r['C_D_err'], '.2g')}" if r["C_D"] is not None
                  else "stuck")
            ra = (f"{_g(r['C_D_ratio'])} ± {_g(r['C_D_ratio_err'], '.2g')}"
                  if r["C_D_ratio"] is not None else "–")
            cells = [_g(r[k]) for k in keys] + [
                str(r["n_seeds"]), _g(r["phi_realised"]), cd, ra, str(r["n_stuck"]),
                str(r["n_not_converged"])]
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
        if k == "state":
            states = _STATE_MEANINGS.split()
            data[k] = (vdims, put([None if r[k] is None else states.index(r[k])
                                   for r in rows], np.int8, -1), {
                "long_name": long_name, "flag_values": np.array([-1, 0, 1, 2], np.int8),
                "flag_meanings": "unknown " + _STATE_MEANINGS,
                "comment": "relative to the ring of hosts around the probe "
                           "(docs/physics.md 5.13); unknown: no host records"})
        elif k in _FLAGS:
            data[k] = (vdims, put([r[k] for r in rows], np.int8, -1), {
                "long_name": long_name, "flag_values": np.array([0, 1], np.int8),
                "flag_meanings": _FLAGS[k]})
        else:
            data[k] = (vdims, put([r[k] for r in rows], float, np.nan),
                       {"long_name": long_name, "units": units})
    # no _FillValue (see the encoding below): "absent" (-1, a grid cell without a
    # point) is a flag like the others, so xarray keeps status an integer
    data["status"] = (vdims, put([_STATUS_CODES[r["status"]] for r in rows], np.int8, -1), {
        "long_name": "state of the point's run",
        "flag_values": np.array([-1, *_STATUS_CODES.values()], np.int8),
        "flag_meanings": "absent " + " ".join(_STATUS_CODES)})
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
            # a key that some points leave unset (None: V of force-mode points) is NaN
            arr = (np.array(v, dtype=object) if text else
                   np.array([np.nan if x is None else x for x in v], dtype=float))
            ds_coords[k] = ((k,), arr, {"long_name": f"case key {k}",
                                        **({} if text else {"units": "1"})})
    ds = xr.Dataset({k: xr.Variable(*v) for k, v in data.items()},
                    coords={k: xr.Variable(*v) for k, v in ds_coords.items()})
    # a dimension may not be called like a keyword of xarray's .sel: the case key
    # "method" is the dimension "method_name" (ds.C_D.sel(method_name="fpd"))
    ds = ds.rename({k: v for k, v in NC_NAMES.items() if k in ds.variables or k in ds.dims})
    ds.attrs = {
        "Conventions": "CF-1.11",
        "title": f"fpd_fv sweep {sweep.dir.name}",
        "institution": "fpd_fv simulation",
        "source": f"fpd_fv {__version__} (fpd_fv collect)",
        "history": f"{utc_now()} fpd_fv collect",
        "references": "Tanaka & Araki, Phys. Rev. Lett. 85, 1338 (2000)",
        "comment": "lattice units (spacing 1, time rho l^2/eta_s); NaN: point not "
                   "finished (see status) or no value (a stuck probe has no C_D)",
        "sweep_dims": " ".join(NC_NAMES.get(d, d) for d in dims),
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
        elif k == "status":
            enc[k] = {"_FillValue": None}
        elif var.dtype == np.int8:
            enc[k] = {"_FillValue": np.int8(-1)}
    try:
        ds.to_netcdf(tmp, engine="netcdf4", encoding=enc)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path
