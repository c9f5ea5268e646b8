"""The drag entries of a run's summary, from its probe record (docs/physics.md 5.1,
5.13): the drag by the one rule of :mod:`fpd_fv.analysis.drag`, the force
decomposition, the rest-frame drag and the motion relative to the packing; shared by
the run summary, ``analyze`` and ``collect``."""
from __future__ import annotations

from .drag import (STUCK_TRAVEL, TRANSIENT, WINDOW_TRAVEL, probe_forces, steady_drag,
                   steady_force)
from .relative import ARREST_TRAVEL, FLOW_TRAVEL, RELATIVE_KEYS, relative_motion

__all__ = ["probe_summary", "run_window", "rest_frame_factor"]


def probe_summary(probe, F_eff, a_probe, L, transient=TRANSIENT,
                  stuck_travel=STUCK_TRAVEL, V=None, ratio=None, *, window="time",
                  window_travel=WINDOW_TRAVEL, rest_factor=1.0,
                  flow_travel=FLOW_TRAVEL, arrest_travel=ARREST_TRAVEL, steady=True):
    """The drag entries of a run, from its probe record: ``(DragResult, entries)``.

    ``probe`` maps "t", "x" and (when recorded) "dt", "fluid_fx", "fluid_fy",
    "solid_fx", "solid_fy" to (n,) arrays (``probe.nc``).  ``entries`` holds the keys
    the run summary, ``analyze`` and ``collect`` share: C_D, C_D_err, V_mean, V_err,
    dV_over_V, V_corr_time, tau_int, n_independent, error_reliable, t_average_start,
    steady_drift, probe_travel (in L), converged, stuck, transient_rule, mser_t_start,
    transient_at_limit, the :data:`FORCE_KEYS`, C_D_rest and C_D_rest_err (C_D and
    its error times ``rest_factor``: the rest frame, see the module docstring) and,
    when the record holds the host motion, the :data:`RELATIVE_KEYS` (else they are
    None).  ``window``, ``window_travel``: where the window starts (see
    :func:`steady_drag`); ``flow_travel``, ``arrest_travel``: the state's thresholds.

    With a prescribed velocity ``V`` (and ``ratio`` = Omega'_0/Omega_0) the record
    must hold "dt" and "drive_fx"; returns ``(ForceResult, entries)`` with F_mean,
    F_err, dF_over_F, F_corr_time in place of the velocity's statistics, V_mean = V,
    dV_over_V None and stuck False; the force decomposition is then divided by the
    measured effective force ratio F_mean.

    ``steady=False``: a drive with no steady part (an oscillating force with F0 = 0 or
    velocity with V0 = 0): the drag, its frames, stuck, converged and the state are
    None (there is no steady drag to measure; the response is the complex drag).
    """
    d, e = _probe_summary(probe, F_eff, a_probe, L, transient, stuck_travel, V, ratio,
                          window, window_travel, rest_factor, flow_travel, arrest_travel)
    if not steady:
        for k in NO_STEADY_KEYS:
            if k in e:
                e[k] = None
    return d, e


#: the entries of :func:`probe_summary` that a drive with no steady part leaves None
NO_STEADY_KEYS = ("C_D", "C_D_err", "C_D_rest", "C_D_rest_err", "C_D_rel", "C_D_rel_err",
                  "dV_over_V", "stuck", "converged", "state")


def _probe_summary(probe, F_eff, a_probe, L, transient, stuck_travel, V, ratio, window,
                   window_travel, rest_factor, flow_travel, arrest_travel):
    if V is not None:
        d, e = _velocity_summary(probe, a_probe, L, transient, V, ratio, window,
                                 window_travel)
        return d, _frames(e, probe, d.t_start, ratio * d.F_mean, a_probe, rest_factor,
                          flow_travel, arrest_travel)
    d = steady_drag(probe["t"], probe["x"], F_eff, a_probe=a_probe, L=L,
                    transient=transient, stuck_travel=stuck_travel, window=window,
                    window_travel=window_travel)
    moving = not d.stuck
    e = {
        "C_D": d.C_D, "C_D_err": d.C_D_err, "V_mean": d.V_mean, "V_err": d.V_err,
        "dV_over_V": d.dV / d.V_mean if moving and d.V_mean else None,
        "V_corr_time": d.V_corr_time, "tau_int": d.tau_int,
        "n_independent": d.n_independent, "error_reliable": d.error_reliable,
        "t_average_start": d.t_start, "steady_drift": d.drift,
        "probe_travel": d.travel / L, "converged": d.converged, "stuck": d.stuck,
        "transient_rule": d.transient, "mser_t_start": d.mser_t_start,
        "transient_at_limit": d.transient_at_limit,
    }
    if all(k in probe for k in ("dt", "fluid_fx", "fluid_fy", "solid_fx", "solid_fy")):
        e.update(probe_forces(probe["t"], probe["dt"], probe["fluid_fx"], probe["fluid_fy"],
                              probe["solid_fx"], probe["solid_fy"], d.t_start, F_eff))
    return d, _frames(e, probe, d.t_start, F_eff, a_probe, rest_factor, flow_travel,
                      arrest_travel)


def run_window(run) -> dict:
    """The keyword arguments of :func:`probe_summary` that a case's ``[run]`` table
    sets beyond ``transient`` and ``stuck_travel`` (a :class:`fpd_fv.config.Run` or
    its dict; missing keys, from cases of earlier versions, take the defaults)."""
    get = (run.get if isinstance(run, dict) else
           (lambda k, default: getattr(run, k, default)))
    return {"window": get("window", "travel"),
            "window_travel": float(get("window_travel", WINDOW_TRAVEL)),
            "flow_travel": float(get("flow_travel", FLOW_TRAVEL)),
            "arrest_travel": float(get("arrest_travel", ARREST_TRAVEL))}


def rest_frame_factor(s) -> float:
    """C_D_rest / C_D of a run from its summary: the stored factor, or for a summary
    of an earlier version the method's ``MethodSpec.legacy_rest_frame`` (FPD:
    1 - Omega_0/L^2), else 1 (docs/physics.md 5.1)."""
    from ..methods import find_spec

    if s.get("rest_frame_factor") is not None:
        return float(s["rest_frame_factor"])
    spec = find_spec(s.get("method"))
    if spec is not None and spec.legacy_rest_frame is not None:
        return float(spec.legacy_rest_frame(s))
    return 1.0


def _frames(e, probe, t0, F_eff, a_probe, rest_factor, flow_travel, arrest_travel):
    """``e`` with the rest-frame drag and the motion relative to the packing."""
    C, Ce = e["C_D"], e["C_D_err"]
    e["rest_frame_factor"] = float(rest_factor)
    e["C_D_rest"] = None if C is None else C * rest_factor
    e["C_D_rest_err"] = None if Ce is None else Ce * rest_factor
    rel = relative_motion(probe, t0, F_eff, a_probe, flow_travel, arrest_travel)
    e.update({k: rel.get(k) for k in RELATIVE_KEYS})
    return e


def _velocity_summary(probe, a_probe, L, transient, V, ratio, window, window_travel):
    if ratio is None:
        raise ValueError("a prescribed velocity needs ratio = Omega'_0/Omega_0")
    missing = [k for k in ("dt", "drive_fx") if k not in probe]
    if missing:
        raise ValueError(f"probe record without {', '.join(missing)}: not a "
                         f"prescribed-velocity run of this version")
    d = steady_force(probe["t"], probe["drive_fx"], probe["x"], V, ratio,
                     L=L, transient=transient, window=window, window_travel=window_travel)
    e = {
        "C_D": d.C_D, "C_D_err": d.C_D_err, "V_mean": d.travel / (d.t_end - d.t_start),
        "V_err": 0.0, "dV_over_V": None, "F_mean": d.F_mean, "F_err": d.F_err,
        "dF_over_F": d.dF / d.F_mean if d.F_mean else None,
        "F_corr_time": d.F_corr_time, "V_corr_time": None, "tau_int": d.tau_int,
        "n_independent": d.n_independent, "error_reliable": d.error_reliable,
        "t_average_start": d.t_start, "steady_drift": d.drift,
        "probe_travel": d.travel / L, "converged": d.converged, "stuck": False,
        "transient_rule": d.transient, "mser_t_start": d.mser_t_start,
        "transient_at_limit": d.transient_at_limit,
    }
    if all(k in probe for k in ("fluid_fx", "fluid_fy", "solid_fx", "solid_fy")):
        e.update(probe_forces(probe["t"], probe["dt"], probe["fluid_fx"], probe["fluid_fy"],
                              probe["solid_fx"], probe["solid_fy"], d.t_start,
                              ratio * d.F_mean))
    return d, e
