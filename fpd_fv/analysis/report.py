"""``fpd_fv analyze CASE_DIR``: every quantity of docs/physics.md §5 for one run.

Reads only the run's files (:func:`fpd_fv.analysis.open_run`); writes
``output/analysis.nc`` (CF-1.11), PNG figures in ``output/figures/`` and adds an
``"analysis"`` entry to ``output/summary.json`` (when the run finished and wrote one;
the run's own keys are left alone).

Steady state: the window, C_D, its error, stuck and converged are those of the run's
own summary (:func:`fpd_fv.analysis.summary.probe_summary`, with the case's ``[run]
transient`` and ``stuck_travel``), so ``analyze`` and ``summary.json`` give the same
numbers; ``--transient auto`` (MSER-5) or a fraction overrides the window.  Every time
average below (velocity statistics, force decomposition, G_u origins) uses that
window.  The probe-frame maps come from ``means.nc``, sampled by the run after the
same ``transient`` fraction of its t_end (they carry t_first/t_last).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr

from .. import __version__
from ..files import write_json_atomic
from .drag import STUCK_TRAVEL, TRANSIENT, impulse, travel_windows
from .oscillatory import record_entries
from .summary import probe_summary, rest_frame_factor, run_window
from .io import open_run
from .maps import (density_maps, displacement_correlation, dissipation_summary,
                   flow_maps, gp_maps)
from .stats import power_spectrum, uniform_velocity

__all__ = ["analyze", "main", "DEFAULT_LAGS"]

#: probe travel dl_p / a_p of the displacement correlations (the study's values)
DEFAULT_LAGS = (0.625, 15.6)
MAX_SERIES = 1 << 16
#: width of the travel windows of C_D_travel, in box lengths
TRAVEL_WINDOW = 0.5
LAT = "lattice units (spacing l = 1, time tau = rho l^2/eta_s)"


def _cf(attrs) -> dict:
    """Attributes for the file: the CF ``units`` back where open_run showed the
    lattice unit (:func:`fpd_fv.analysis.io.show_lattice_units`)."""
    d = dict(attrs)
    if "units_cf" in d:
        d["units"] = d.pop("units_cf")
    return d


def analyze(case_dir, lags=DEFAULT_LAGS, transient=None, figures=True) -> dict:
    """Analyse one run; returns the scalar results (also stored in summary.json).

    ``transient``: None (the case's ``[run] window``: the run summary's window),
    "auto" (MSER-5) or a fraction in [0, 1) (a cut in time, whatever the case's
    window)."""
    run = open_run(case_dir)
    try:
        return _analyze(run, tuple(lags), transient, figures)
    finally:
        run.close()


def _drive_of(table: dict):
    """The :class:`fpd_fv.config.Drive` of a run's resolved ``[drive]`` table (keys a
    case of an earlier version lacks take their defaults)."""
    import dataclasses

    from ..config.sections import Drive

    names = {f.name for f in dataclasses.fields(Drive)}
    return Drive(**{k: v for k, v in table.items() if k in names})


def _analyze(run, lags, transient, figures):
    out = run.outdir
    p = run.probe
    t = p["t"].values.astype(np.float64)
    x = p["x"].values.astype(np.float64)
    L, ap, F_eff = run.L, run.a_probe, run.F_eff
    rcase = run.case.get("run") or {}
    win = run_window(rcase)
    if transient is None:
        transient = float(rcase.get("transient", TRANSIENT))
    else:  # a cut asked for on the command line is a cut in time
        win["window"] = "time"
    probe = {k: p[k].values for k in ("t", "x", "dt", "fluid_fx", "fluid_fy", "solid_fx",
                                      "solid_fy", "drive_fx", "hosts_x", "ring_dx",
                                      "ring_n") if k in p.variables}
    drive = _drive_of(run.case.get("drive") or {})
    # a prescribed velocity, steady or the offset V0 > 0 of an oscillating one
    V_held = drive.V_steady or None
    held = V_held is not None
    steady = drive.has_steady_part  # an oscillating drive without offset: no steady drag
    s = run.summary
    ratio = float(s.get("Omega2_probe", math.nan)) / float(s.get("Omega_probe", math.nan))
    drag, entries = probe_summary(probe, F_eff, ap, L, transient=transient,
                                  stuck_travel=float(rcase.get("stuck_travel", STUCK_TRAVEL)),
                                  V=float(V_held) if held else None,
                                  ratio=ratio if held else None,
                                  **win,
                                  rest_factor=rest_frame_factor(run.summary)
                                  if "Omega_probe" in run.summary else 1.0, steady=steady)
    V = drag.V_mean
    if held:
        # the series and spectrum below are those of the drive force, F(t)/F_mean
        x = impulse(t, probe["drive_fx"])
    moving = not drag.stuck and steady
    tau_p = ap / V if moving else None
    if drive.oscillatory and "vx" in p.variables:
        # the complex drag over the last whole periods after the transient fraction
        entries.update(record_entries(t, p["vx"].values, p["drive_fx"].values
                                      if "drive_fx" in p.variables else np.zeros_like(t),
                                      drive, ratio, transient if isinstance(
                                          transient, (int, float)) else drag.t_start / t[-1]))
    res = {
        "version": __version__,
        "a_probe": ap,
        "F_eff": F_eff,
        **entries,
        "t_end": drag.t_end,
        "probe_travel_over_L": drag.travel / L,
        "tau_p": tau_p,
    }
    C1 = run.summary.get("C_D1")
    if C1 and entries["C_D"] is not None:
        res["C_D_ratio"] = entries["C_D"] / float(C1)
        res["C_D_ratio_err"] = drag.C_D_err / float(C1)

    data = {}
    coords = {}
    # velocity series over the whole run and spectrum over the steady window
    tc, Vs, h = uniform_velocity(t, x, n=min(MAX_SERIES, 1 << max(1, math.ceil(
        math.log2(max(len(t) - 1, 2))))))
    Vref = (drag.F_mean if held else V) if moving else 1.0
    coords["t_series"] = ("t_series", tc, {"long_name": "time", "units": "1",
                          "lattice_units": "tau",
                          "comment": "interval midpoints; " + LAT})
    if held:
        data["F_series"] = (("t_series",), Vs / Vref, {
            "long_name": "F / F_mean", "units": "1",
            "comment": "drive force that holds the prescribed probe velocity, averaged "
                       "over equal intervals, over its steady mean"})
    else:
        data["V_series"] = (("t_series",), Vs / Vref, {
            "long_name": "V_px / V_mean" if moving else "V_px", "units": "1",
            "comment": "probe x velocity averaged over equal intervals"
                       + (", over its steady mean" if moving else ""),
            **({} if moving else {"lattice_units": "l/tau"})})
    if moving:
        tw, Vw, hw = uniform_velocity(t, x, drag.t_start, t[-1])
        f, S = power_spectrum(Vw / Vref, hw)
        coords["frequency"] = ("frequency", f, {"long_name": "frequency", "units": "1",
                                                "lattice_units": "1/tau",
                                                "comment": "cycles per unit time, " + LAT})
        coords["frequency_tau_p"] = ("frequency", f * tau_p,
                                     {"long_name": "f tau_p", "units": "1",
                                      "comment": "frequency times tau_p = a_p/V_mean"})
        what = "F/F_mean" if held else "V_px/V_mean"
        data["psd"] = (("frequency",), S / tau_p, {
            "long_name": f"PSD of {what}", "units": "1",
            "comment": f"one-sided power spectral density of {what}, in units of "
                       "tau_p (integrates over f tau_p to the variance)"})
        k = int(np.argmax(S[1:]) + 1) if len(S) > 1 else 0
        res["spectrum_peak_f_tau_p"] = float(f[k] * tau_p)

    # C_D over windows of half a box length of travel: the start transient at a glance
    if moving and not held:
        s0, s1, w0, w1, cw = travel_windows(t, x, F_eff, L, TRAVEL_WINDOW)
        if len(cw):
            coords["travel_window"] = ("travel_window", 0.5 * (s0 + s1), {
                "long_name": "probe travel at the window's middle", "units": "1",
                "comment": f"in box lengths L from the start of the run; windows of "
                           f"{TRAVEL_WINDOW:g} L"})
            data["C_D_travel"] = (("travel_window",), cw, {
                "long_name": "C_D over the window", "units": "1",
                "comment": "F_eff times the time the probe took to travel the window, "
                           "over its length: a transient shows as a trend"})
            data["t_travel_window_start"] = (("travel_window",), w0, {
                "long_name": "time the window starts", "units": "1",
                "lattice_units": "tau"})

    # probe-frame maps
    N = int(run.attrs.get("N", run.summary.get("N", 1)))
    m = run.means
    if m is not None and int(m["n_samples"]) > 0:
        res["map_samples"] = int(m["n_samples"])
        coords["x_bin"] = ("x_bin", m["x_bin"].values, _cf(m["x_bin"].attrs))
        coords["y_bin"] = ("y_bin", m["y_bin"].values, _cf(m["y_bin"].attrs))
        dm = density_maps(m, L, N - 1)
        yx = ("y_bin", "x_bin")  # CF order (Y, X): .plot() puts the drag direction x across
        for name in dm.data_vars:
            data[name] = (yx, dm[name].transpose(*yx).values, dict(dm[name].attrs))
        g, gc = gp_maps(m)
        # short labels for plots; the definitions (maps.gp_maps' long_names) as comments
        data["G_p"] = (yx, g.transpose(*yx).values,
                       {**g.attrs, "long_name": "G_p", "comment": g.attrs.get("long_name", "")})
        data["G_p_conditional"] = (yx, gc.transpose(*yx).values,
                                   {**gc.attrs, "long_name": "G_p given a host",
                                    "comment": gc.attrs.get("long_name", "")})
        if moving:
            fm = flow_maps(m, V)
            if fm is not None:
                coords["x_rel"] = ("x_rel", m["x_rel"].values, _cf(m["x_rel"].attrs))
                coords["y_rel"] = ("y_rel", m["y_rel"].values, _cf(m["y_rel"].attrs))
                for name in fm.data_vars:
                    data[name] = (("y_rel", "x_rel"),
                                  fm[name].transpose("y_rel", "x_rel").values,
                                  dict(fm[name].attrs))
        ds_ = dissipation_summary(m)
        if ds_ is not None:
            dmap, tot, std, visc = ds_
            coords.setdefault("x_rel", ("x_rel", m["x_rel"].values, _cf(m["x_rel"].attrs)))
            coords.setdefault("y_rel", ("y_rel", m["y_rel"].values, _cf(m["y_rel"].attrs)))
            data["dissipation"] = (("y_rel", "x_rel"), dmap.transpose("y_rel", "x_rel").values, {
                "long_name": "solvent dissipation", "units": "1",
                "lattice_units": "eta_s/tau^2",
                "comment": "mean solvent dissipation density 1/2 eta_s Gamma:Gamma in "
                           "the fluid, probe frame (docs/physics.md §5.7); " + LAT})
            res["dissipation_total"] = tot
            res["dissipation_total_std"] = std
            res["viscous_dissipation_total"] = visc
            F_drive = drag.F_mean if held else run.F
            if moving and math.isfinite(F_drive) and F_drive > 0:
                # steady power balance: the drag's work F V_p is dissipated viscously
                res["dissipation_power_ratio"] = visc / (F_drive * V)

    # displacement correlations from the trajectories
    pt = run.particles
    if pt is not None and moving and pt.sizes.get("t", 0) > 1 and N > 1:
        nb = int(m.attrs["n_bins"]) if m is not None else int(min(L, 256))
        if "x_bin" not in coords:
            b = -0.5 * L + (np.arange(nb) + 0.5) * L / nb
            coords["x_bin"] = ("x_bin", b, {"long_name": "x from the probe", "units": "1",
                               "lattice_units": "l", "comment": "x of the bin centre "
                               "relative to the probe (drag along +x); " + LAT})
            coords["y_bin"] = ("y_bin", b, {"long_name": "y from the probe", "units": "1",
                               "lattice_units": "l", "comment": "y of the bin centre "
                               "relative to the probe; " + LAT})
        lag_t = [lg * ap / V for lg in lags]
        G, Gc, C, used = displacement_correlation(
            pt["t"].values, pt["x_unwrapped"].values, pt["y_unwrapped"].values,
            pt["x"].values, pt["y"].values, L, lag_t, nb, t_start=drag.t_start)
        coords["lag"] = ("lag", np.asarray(lags, dtype=float),
                         {"long_name": "lag as probe travel / a_p", "units": "1",
                          "comment": "the lag given as the probe travel dl_p/a_p"})
        data["lag_time"] = (("lag",), used, {"long_name": "realised lag", "units": "1",
                            "lattice_units": "tau",
                            "comment": "mean over origins; NaN: the run is too short for "
                                       "that lag; " + LAT})
        data["G_u"] = (("lag", "y_bin", "x_bin"), np.swapaxes(G, -1, -2), {
            "long_name": "G_u", "units": "1",
            "comment": "displacement correlation (docs/physics.md §5.6): sum over hosts in "
                       "the bin of u_0.u_i/|u_0|^2 per bin area and time origin"})
        data["G_u_conditional"] = (("lag", "y_bin", "x_bin"), np.swapaxes(Gc, -1, -2), {
            "long_name": "G_u given a host", "units": "1",
            "comment": "mean of u_0.u_i/|u_0|^2 over the hosts found in the bin "
                       "(G_u / host number density at the origins)"})
        res["G_u_lags_travel"] = [float(u * V / ap) if np.isfinite(u) else None for u in used]

    # force-chain snapshot (last particle record; flow from the nearest field snapshot)
    chain = None
    if pt is not None and pt.sizes.get("t", 0) > 0 and N > 1:
        pos, radius, pairs = _configuration(run, pt, -1, L)
        tsnap = float(pt["t"].values[-1])
        flow = None
        fl = run.fields
        if fl is not None and fl.sizes.get("t", 0) > 0:
            k = int(np.argmin(np.abs(fl["t"].values - tsnap)))
            # by dimension name: (x, y) arrays whatever the order on disk
            u = fl["u"].isel(t=k).transpose("x_node", "y_center").values.astype(float)
            v = fl["v"].isel(t=k).transpose("x_center", "y_node").values.astype(float)
            uc = 0.5 * (u + np.roll(u, -1, axis=0))
            vc = 0.5 * (v + np.roll(v, -1, axis=1))
            flow = (fl["x_center"].values, fl["y_center"].values, uc, vc)
        chain = (pos, radius, pairs, flow, tsnap)
        res["force_chain_time"] = tsnap
        res["force_chain_pairs"] = len(pairs)
        res["force_chain_max"] = float(pairs.magnitude.max()) if len(pairs) else 0.0

    # snapshots at the slowest and the fastest instant of the window (physics.md 5.9)
    snapshots = {}
    if pt is not None and moving and not held and pt.sizes.get("t", 0) > 0 and N > 1:
        snapshots = _snapshots(run, pt, t, x, drag.t_start, tau_p, V, L)
        for which, snap in snapshots.items():
            res[f"snapshot_{which}_t"] = snap["t"]
            res[f"snapshot_{which}_V_over_V_mean"] = snap["V_rel"]

    ds = xr.Dataset({k: xr.Variable(*v) for k, v in data.items()},
                    coords={k: xr.Variable(*v) for k, v in coords.items()})
    ds.attrs = {
        "Conventions": "CF-1.11",
        "title": f"fpd_fv analysis ({run.method}, L={L})",
        "institution": "fpd_fv simulation",
        "source": f"fpd_fv {__version__} (fpd_fv.analysis)",
        "history": f"{time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())} fpd_fv analyze",
        "references": "Tanaka & Araki, Phys. Rev. Lett. 85, 1338 (2000)",
        "comment": "probe frame: positions relative to the probe (minimum image), drag "
                   "along +x; " + LAT,
        "case": json.dumps(run.case, sort_keys=True),
    }
    for k, v in res.items():
        if v is None or isinstance(v, (list, dict)):
            continue
        ds.attrs[k] = int(v) if isinstance(v, bool) else v
    enc = {name: {"zlib": True, "complevel": 4, "_FillValue": None}
           for name in list(ds.data_vars) + list(ds.coords)}
    for name in ds.data_vars:
        if ds[name].dtype == np.float64 and ds[name].ndim >= 2:
            enc[name]["dtype"] = "float32"
    for name in ds.data_vars:  # NaN marks "no data" in maps
        if np.issubdtype(ds[name].dtype, np.floating):
            enc[name]["_FillValue"] = np.float32(np.nan) if enc[name].get("dtype") == "float32" else np.nan
    ds.to_netcdf(out / "analysis.nc", engine="netcdf4", encoding=enc)

    if figures:
        from .plots import make_figures

        paths = make_figures(out / "figures", ds, run, res, chain, snapshots)
        res["figures"] = [os.path.relpath(q, out) for q in paths]
    s_path = out / "summary.json"
    if s_path.exists():
        summary = json.loads(s_path.read_text(encoding="utf-8"))
        summary["analysis"] = res
        write_json_atomic(s_path, summary)
    return res


def _damaged_input(case_dir: Path) -> str | None:
    """One line naming the first damaged input of ``analyze`` (a netCDF file that does
    not open or lacks a variable, a summary.json that is not a JSON object), or None."""
    import xarray as xr

    out = case_dir if (case_dir / "probe.nc").exists() else case_dir / "output"
    need = {"probe.nc": ("t", "x"), "means.nc": (), "particles.nc": ()}
    for name, variables in need.items():
        path = out / name
        if not path.exists():
            continue
        try:
            with xr.open_dataset(path) as ds:
                missing = [v for v in variables if v not in ds.variables]
        except Exception as exc:  # noqa: BLE001 - any backend's complaint
            return (f"{path}: not a readable netCDF file ({type(exc).__name__}); must be "
                    f"the output of a run")
        if missing:
            return f"{path}: lacks the variable {missing[0]}; must be the output of a run"
    path = out / "summary.json"
    if path.exists():
        try:
            summary = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError) as exc:
            return f"{path}: not a readable JSON summary ({type(exc).__name__})"
        if not isinstance(summary, dict):
            return f"{path}: a JSON {type(summary).__name__}, must be an object"
    return None


#: the probe velocity of a snapshot is its mean over this fraction of tau_p around it
SNAPSHOT_WIDTH = 0.25


def _configuration(run, pt, j, L):
    """(positions, radii, pair forces) of particle record ``j``."""
    from .forces import pair_forces

    pos = np.stack([pt["x"].values[j], pt["y"].values[j]], axis=-1).astype(float)
    radius = pt["radius"].values
    pot = run.case.get("potential", {})
    return pos, radius, pair_forces(pos, radius, L, pot.get("epsilon", 1.0),
                                    pot.get("cutoff", 1.5))


def _snapshots(run, pt, t, x, t_start, tau_p, V_mean, L) -> dict:
    """{"slow": ..., "fast": ...}: the instants of the window at which the probe is
    slowest and fastest (its mean velocity over SNAPSHOT_WIDTH tau_p, among the FPD
    field snapshots, or the particle records without fields), each with the particle
    record nearest to it, its pair forces and (FPD) the dissipation field of the frame."""
    from .stats import pick_instants

    fl = run.fields
    use_fields = fl is not None and fl.sizes.get("t", 0) > 0 and "dissipation" in fl
    frames = (fl["t"].values if use_fields else pt["t"].values).astype(float)
    inside = np.flatnonzero(frames >= t_start)
    if len(inside) < 2:
        return {}
    k_slow, k_fast, Vk = pick_instants(t, x, frames[inside], SNAPSHOT_WIDTH * tau_p)
    if k_slow is None:
        return {}
    tp = pt["t"].values.astype(float)
    out = {}
    for which, k in (("slow", k_slow), ("fast", k_fast)):
        tk = float(frames[inside[k]])
        j = int(np.argmin(np.abs(tp - tk)))
        pos, radius, pairs = _configuration(run, pt, j, L)
        snap = {"t": tk, "t_particles": float(tp[j]), "V_rel": float(Vk[k] / V_mean),
                "pos": pos, "radius": radius, "pairs": pairs}
        if use_fields:
            d = fl["dissipation"].isel(t=inside[k]).transpose("x_center", "y_center")
            snap["dissipation"] = (fl["x_center"].values, fl["y_center"].values,
                                   d.values.astype(float))
        out[which] = snap
    return out


def main(argv=None) -> int:
    """``fpd_fv analyze CASE_DIR [--lags L1 L2 ...] [--transient auto|FRACTION]
    [--no-figures]``; exit 0 done, 1 analysis failed, 2 bad usage / no run."""
    ap = argparse.ArgumentParser(
        prog="fpd_fv analyze",
        description="Analyse a finished (or partial) run: C_D with errors, velocity "
                    "fluctuations, probe-frame maps, G_p, G_u, dissipation, force chains.")
    ap.add_argument("case_dir", metavar="CASE_DIR", help="case directory (or its output/)")
    ap.add_argument("--lags", type=float, nargs="+", default=list(DEFAULT_LAGS),
                    help="G_u lags as probe travel dl_p/a_p (default: 0.625 15.6)")
    ap.add_argument("--transient", default=None,
                    help="the fraction of the run to discard (default: the case's "
                         '[run] transient, the window of summary.json) or "auto" (MSER-5)')
    ap.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    args = ap.parse_args(argv)
    transient = args.transient
    if transient not in (None, "auto"):
        try:
            transient = float(transient)
            if not 0.0 <= transient < 1.0:
                raise ValueError
        except ValueError:
            print(f'fpd_fv: error: --transient {args.transient}: must be "auto" or a '
                  "fraction in [0, 1)", file=sys.stderr)
            return 2
    if not all(math.isfinite(x) and x > 0 for x in args.lags):
        print(f"fpd_fv: error: --lags {' '.join(map(str, args.lags))}: must be finite "
              f"numbers > 0 (probe travel in probe radii)", file=sys.stderr)
        return 2
    bad = _damaged_input(Path(args.case_dir))
    if bad:
        print(f"fpd_fv: error: {bad}", file=sys.stderr)
        return 2
    try:
        res = analyze(args.case_dir, lags=args.lags, transient=transient,
                      figures=not args.no_figures)
    except FileNotFoundError as exc:
        print(f"fpd_fv: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - one line for the user
        msg = " ".join(str(exc).split())
        print(f"fpd_fv: error: analysis failed: {type(exc).__name__}: {msg}", file=sys.stderr)
        return 1
    if res["stuck"]:
        head = "probe stuck (no C_D)"
    else:
        head = f"C_D = {res['C_D']:.5g} +/- {res['C_D_err']:.2g}"
        if "C_D_ratio" in res:
            head += f"  (C_D/C_D1 = {res['C_D_ratio']:.4g})"
    from .io import output_dir

    out = output_dir(args.case_dir)
    print(f"{head}  window t >= {res['t_average_start']:.4g}  -> {out / 'analysis.nc'}")
    figs = res.get("figures") or []
    if figs:
        print(f"figures ({len(figs)}) in {out / 'figures'}: "
              + ", ".join(Path(f).name for f in figs))
    for name, why in (res.get("figures_skipped") or {}).items():
        print(f"  no {name}: {why}")
    return 0
