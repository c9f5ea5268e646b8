"""Run loop: clock, adaptive time step, probe record, summary.

The loop drives any registered method (:mod:`fpd_fv.methods`) the same way.  Time
step policy (logged): a fixed ``[run] dt`` if given (the explicit scheme defaults to
the published 0.004); otherwise adaptive,

    dt_{n+1} = min(dt_max, dt_growth * dt_n, cfl / max|v|, max_disp / max|V_i|),

starting from ``dt_init`` when the drag is switched on.  The last step is shortened
to land on ``t_end``.
"""
from __future__ import annotations

import logging
import math
import time

import numpy as np

from . import __version__
from .analysis.drag import drag_coefficient
from .methods import get_method

log = logging.getLogger("fpd_fv")

EXPLICIT_DT = 0.004  # published explicit time step (SPEC section 3)


class BlowUp(RuntimeError):
    """Non-finite or runaway state; the message names the step, time and quantity."""


def check_supported(case):
    """Raise CaseError for a valid case that this version cannot run yet."""
    from .config import CaseError
    from .methods import METHODS, get_method

    try:
        get_method(case.method)
    except KeyError:
        raise CaseError(f'case.toml: method = "{case.method}": not available in fpd_fv '
                        f'{__version__} yet (allowed now: {", ".join(sorted(METHODS))})') from None
    if case.method == "rd":  # RD needs its friction: the [rd] overrides or the table
        from .calibration import case_friction

        try:
            case_friction(case)
        except LookupError as exc:
            raise CaseError(f'case.toml: method = "rd": {exc}') from None


def initial_state(case):
    """Start configuration: positions (N, 2), radii (N,), counts; the probe is particle 0.

    phi = 0: the probe alone at the box centre.  Otherwise N_A, N_B from the requested
    phi (:func:`fpd_fv.particles.choose_counts`) and a reproducible random packing from
    ``seed`` (:func:`fpd_fv.packing.random_packing`, overlaps 1 - R/sigma <= 0.02).
    """
    from .packing import random_packing
    from .particles import area_fraction, choose_counts, make_radii

    s = case.system
    L = s.L
    if s.phi == 0.0:
        radius = np.array([case.a_probe])
        pos = np.array([[0.5 * L, 0.5 * L]])
        info = None
    else:
        N_A, N_B, _ = choose_counts(L, s.phi, s.a_A, s.a_B, probe=s.probe)
        radius, _ = make_radii(N_A, N_B, probe=s.probe, a_A=s.a_A, a_B=s.a_B)
        pos, info = random_packing(L, radius, s.seed, return_info=True)
    N_A = int(np.sum(radius == s.a_A)) if s.a_A != s.a_B else int(s.probe == "A") * len(radius)
    counts = {"N_A": N_A, "N_B": int(len(radius) - N_A), "phi": area_fraction(radius, L)}
    if info is not None:
        log.info("random start (seed %d): N_A=%d N_B=%d phi=%.4f, max overlap %.4f after %d "
                 "FIRE iterations", s.seed, counts["N_A"], counts["N_B"], counts["phi"],
                 info.max_overlap, info.iterations)
    return pos, radius, counts


def interactions_for(case, radius):
    """Pair interactions of the case, or None for the lone probe."""
    if len(radius) == 1:
        return None
    from .neighbors import PairForces

    return PairForces(case.system.L, radius, case.potential.epsilon, case.potential.cutoff)


def fixed_dt(case):
    if case.run.dt is not None:
        return case.run.dt
    if case.scheme == "explicit":
        return EXPLICIT_DT
    return None


def single_threaded_blas():
    """Context manager limiting BLAS to one thread (threadpoolctl).

    The CG iterations do many small dot products; a multi-threaded OpenBLAS pool
    spin-waits between them and, on a 2-core machine, slows the viscous solve by 4x
    (measured at L = 128: 400 ms against 90 ms a step).
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def run_case(case, outdir, progress=None):
    """Run ``case`` to ``t_end``; write ``probe.nc`` into ``outdir``; return the summary."""
    with single_threaded_blas():
        return _run_case(case, outdir, progress)


def _run_case(case, outdir, progress=None):
    wall0 = time.perf_counter()
    check_supported(case)
    pos, radius, counts = initial_state(case)
    Method = get_method(case.method)
    m = Method(case, pos, radius, interactions_for(case, radius))
    r = case.run
    dt_fixed = fixed_dt(case)
    log.info("fpd_fv %s: method=%s scheme=%s L=%d N=%d phi=%.4f F=%g t_end=%g",
             __version__, case.method, case.scheme, case.system.L, len(radius),
             counts["phi"], case.drive.F, r.t_end)
    log.info("shape factors of the probe: Omega=%.6f Omega'=%.6f  F_eff=%.6f",
             m.Omega0, m.Omega0p, m.F_eff)
    if dt_fixed is not None:
        log.info("time step: fixed dt=%g", dt_fixed)
    else:
        log.info("time step: adaptive, dt_init=%g dt_max=%g cfl=%g max_disp=%g growth=%g",
                 r.dt_init, r.dt_max, r.cfl, r.max_disp, r.dt_growth)
    rec = {k: [] for k in ("t", "dt", "x", "y", "vx", "vy", "fluid_fx", "fluid_fy",
                           "solid_fx", "solid_fy")}
    rec["t"].append(0.0); rec["dt"].append(0.0)
    rec["x"].append(m.pos[0, 0]); rec["y"].append(m.pos[0, 1])
    for k in ("vx", "vy", "fluid_fx", "fluid_fy", "solid_fx", "solid_fy"):
        rec[k].append(0.0)
    dt = dt_fixed if dt_fixed is not None else r.dt_init
    dt_min, dt_max_used = math.inf, 0.0
    kinds = {}
    t_end = r.t_end
    while m.t < t_end * (1 - 1e-12):
        if dt_fixed is None:
            dt = min(r.dt_max, dt, m.max_dt(r.cfl, r.max_disp))
        h = min(dt, t_end - m.t)
        info = m.step(h)
        dt_min = min(dt_min, h)
        dt_max_used = max(dt_max_used, h)
        kinds[info.solver_kind] = kinds.get(info.solver_kind, 0) + 1
        if not (math.isfinite(info.probe_vx) and math.isfinite(info.probe_vy)):
            raise BlowUp(f"step {m.nstep}, t = {m.t:.6g}: probe velocity is not finite")
        rec["t"].append(info.t); rec["dt"].append(h)
        rec["x"].append(info.probe_x); rec["y"].append(info.probe_y)
        rec["vx"].append(info.probe_vx); rec["vy"].append(info.probe_vy)
        rec["fluid_fx"].append(info.fluid_fx); rec["fluid_fy"].append(info.fluid_fy)
        rec["solid_fx"].append(info.solid_fx); rec["solid_fy"].append(info.solid_fy)
        C_run = m.F_eff / info.probe_vx if info.probe_vx > 0 else float("nan")
        if m.nstep % r.log_every == 0:
            log.info("step %d t=%.4f dt=%.4g Vx=%.6e C_D(inst)=%.5g solver=%s its=%d",
                     m.nstep, m.t, h, info.probe_vx, C_run, info.solver_kind, info.solver_iters)
        if progress is not None:
            progress.update(m.nstep, m.t, h, info.probe_vx, C_run)
        if dt_fixed is None:
            dt = h * r.dt_growth if h == dt else dt
    if progress is not None:
        progress.close()
    wall = time.perf_counter() - wall0
    arr = {k: np.asarray(v) for k, v in rec.items()}
    drag = drag_coefficient(arr["t"], arr["x"], m.F_eff, transient=r.transient,
                            a_probe=case.a_probe, stuck_travel=r.stuck_travel)
    solver = getattr(m, "solver", None)
    summary = {
        "method": case.method,
        "scheme": case.scheme,
        "version": __version__,
        "L": case.system.L,
        "phi": counts["phi"],
        "phi_requested": case.system.phi,
        "N": int(len(radius)),
        "N_A": counts["N_A"],
        "N_B": counts["N_B"],
        "F": case.drive.F,
        "F_eff": m.F_eff,
        "a_probe": case.a_probe,
        "Omega_probe": m.Omega0,
        "Omega2_probe": m.Omega0p,
        "steps": m.nstep,
        "t_end": m.t,
        "dt_min": dt_min,
        "dt_max": dt_max_used,
        "C_D": drag.C_D,
        "C_D_err": drag.C_D_err,
        "C_D_hydro": (case.drive.F / drag.V_mean) if drag.C_D is not None else None,
        "C_D_hydro_err": (drag.C_D_err * m.Omega0 / m.Omega0p) if drag.C_D is not None else None,
        "V_mean": drag.V_mean,
        "V_err": drag.V_err,
        "t_average_start": drag.t_start,
        "steady_drift": drag.drift,
        "probe_travel": drag.travel / case.system.L,
        "stuck": drag.stuck,
        "fluid_force_x_mean": _window_mean(arr, "fluid_fx", drag.t_start) / m.F_eff,
        "solid_force_x_mean": _window_mean(arr, "solid_fx", drag.t_start) / m.F_eff,
        "solver_steps": kinds,
        "wall_seconds": wall,
    }
    if solver is not None:
        summary.update(amg_builds=solver.n_builds,
                       solver_mean_iters=solver.total_iters / max(solver.n_solves, 1))
        log.info("viscous solves: %d (%s), AMG builds: %d, mean CG iterations %.2f",
                 solver.n_solves, kinds, solver.n_builds, summary["solver_mean_iters"])
    from .calibration import reference_fields  # C_D1, C_D_ratio (and RD's zeta)

    summary.update(reference_fields(case, m, drag.C_D))
    log.info("C_D = %s +- %s over t in [%.1f, %.1f], drift %.2e, wall %.1f s",
             drag.C_D, drag.C_D_err, drag.t_start, drag.t_end, drag.drift, wall)
    write_probe(outdir / "probe.nc", arr, case, summary)
    return summary


def _window_mean(arr, key, t0):
    t, dt, y = arr["t"], arr["dt"], arr[key]
    w = np.where(t > t0, dt, 0.0)
    return float((w * y).sum() / w.sum()) if w.sum() > 0 else float("nan")


def write_probe(path, arr, case, summary):
    """Probe time series as a CF netCDF file (one record per step)."""
    import json

    import xarray as xr

    lat = "lattice units"

    def var(key, long_name, units="1"):
        return (("t",), arr[key], {"long_name": long_name, "units": units,
                                     "comment": f"in {lat}"})

    ds = xr.Dataset(
        {
            "dt": var("dt", "time step that ended at t"),
            "x": var("x", "probe x position (unwrapped)"),
            "y": var("y", "probe y position (unwrapped)"),
            "vx": var("vx", "probe x velocity"),
            "vy": var("vy", "probe y velocity"),
            "fluid_fx": var("fluid_fx", "fluid force on the probe, x"),
            "fluid_fy": var("fluid_fy", "fluid force on the probe, y"),
            "solid_fx": var("solid_fx", "solid (potential) force on the probe, x"),
            "solid_fy": var("solid_fy", "solid (potential) force on the probe, y"),
        },
        coords={"t": ("t", arr["t"], {"long_name": "simulation time", "units": "1",
                                      "comment": "in units of rho l^2 / eta_s",
                                      "axis": "T"})},
        attrs={
            "Conventions": "CF-1.11",
            "title": f"fpd_fv probe time series ({case.method}, L={case.system.L})",
            "source": f"fpd_fv {__version__}",
            "history": f"created by fpd_fv {__version__}",
            "references": "Tanaka & Araki, Phys. Rev. Lett. 85, 1338 (2000)",
            "case": json.dumps(case.to_dict()),
            "F_eff": summary["F_eff"],
        },
    )
    ds.to_netcdf(path, engine="netcdf4")
