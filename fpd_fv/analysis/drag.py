"""Drag coefficient of the probe with a block-averaging error (SPEC section 5.1).

C_D = F_eff / Vbar_px, with Vbar_px the time average of the probe's x velocity over
the steady part of the run.  Because every step moves the probe by exactly
``dt * V^{n+1}``, the time average of V over any interval is the displacement over
that interval divided by its duration: the estimator below uses displacements, so it
is exact for any (adaptive) step sequence.

Error: the averaging window is split into ``n_blocks`` equal-time blocks; the
standard error of the block means, propagated to C_D (first order).  ``drift`` compares
the means of the two halves of the window, a check that the start transient is gone.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass
class DragResult:
    C_D: float | None
    C_D_err: float | None
    V_mean: float
    V_err: float
    t_start: float
    t_end: float
    travel: float
    drift: float
    n_blocks: int
    stuck: bool

    def as_dict(self):
        return asdict(self)


def block_means(t, x, t0, t1, n_blocks):
    """Mean velocities (dx/dt) over ``n_blocks`` equal-time blocks of [t0, t1].

    ``t`` (n,) increasing sample times, ``x`` (n,) positions at those times; block
    edges snap to the nearest samples.
    """
    edges = np.linspace(t0, t1, n_blocks + 1)
    idx = np.searchsorted(t, edges)
    idx = np.clip(idx, 0, len(t) - 1)
    idx = np.maximum.accumulate(idx)
    dt = t[idx[1:]] - t[idx[:-1]]
    dx = x[idx[1:]] - x[idx[:-1]]
    ok = dt > 0
    return dx[ok] / dt[ok]


def drag_coefficient(t, x, F_eff, transient=0.3, n_blocks=8, a_probe=1.0,
                     stuck_travel=0.01):
    """Steady drag coefficient from the probe trajectory.

    Parameters
    ----------
    t : (n,) simulation times [rho/eta_s units], starting at the drag switch-on
    x : (n,) unwrapped probe x position [lattice units] at those times
    F_eff : effective drag force (Omega'_0/Omega_0) F
    transient : fraction of the run discarded at the start
    a_probe : probe radius; the probe is *stuck* if it travels less than
        ``stuck_travel * a_probe`` over the averaging window, or if its mean velocity
        is not above three block standard errors (then C_D is None).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    t0 = t[0] + transient * (t[-1] - t[0])
    i0 = int(np.searchsorted(t, t0))
    i0 = min(i0, len(t) - 2)
    t0 = t[i0]
    T = t[-1] - t0
    travel = x[-1] - x[i0]
    V = travel / T
    b = block_means(t, x, t0, t[-1], n_blocks)
    nb = len(b)
    V_err = float(np.std(b, ddof=1) / np.sqrt(nb)) if nb > 1 else float("nan")
    h = block_means(t, x, t0, t[-1], 2)
    drift = float((h[1] - h[0]) / V) if (len(h) == 2 and V != 0) else float("nan")
    stuck = abs(travel) < stuck_travel * a_probe or not (V > 3.0 * V_err if nb > 1 else V > 0)
    if stuck or V <= 0:
        C = C_err = None
    else:
        C = F_eff / V
        C_err = C * V_err / V
    return DragResult(C, C_err, float(V), V_err, float(t0), float(t[-1]), float(travel),
                      drift, nb, bool(stuck))


@dataclass
class SteadyDrag:
    """Steady drag with an automatic start-transient cut (see :func:`steady_drag`).

    C_D, C_D_err: None when the probe is stuck.  V_mean, V_err: mean probe x
    velocity over [t_start, t_end] and its blocking standard error.  dV: the rms
    fluctuation delta V_p = <(V - V_mean)^2>^1/2 of the velocity averaged over
    intervals of length ``h``.  transient_at_limit: MSER found no steady state within
    the first half of the run (the estimate is unreliable).  blocking_converged:
    the window is long against the velocity correlation time.
    """

    C_D: float | None
    C_D_err: float | None
    V_mean: float
    V_err: float
    dV: float
    t_start: float
    t_end: float
    travel: float
    h: float
    transient_at_limit: bool
    blocking_converged: bool
    blocking_level: int
    stuck: bool

    def as_dict(self):
        return asdict(self)


def steady_drag(t, x, F_eff, a_probe=1.0, transient="auto", stuck_travel=0.1,
                mser_batch=5):
    """C_D = F_eff / V_mean over the steady part of the run (SPEC 5.1, 5.2, 5.10).

    Parameters
    ----------
    t, x : (n,) record times and unwrapped probe x positions (variable steps)
    F_eff : (Omega'_0/Omega_0) F
    a_probe : probe radius [lattice units]
    transient : "auto": the start is cut by MSER-5 (:func:`fpd_fv.analysis.stats.mser`)
        on the probe velocity averaged over 2^k equal intervals of the whole run
        (at most half of the run is cut); a number in [0, 1): that fraction of the run.
    stuck_travel : the probe is *stuck* (no C_D is given) when it travels less than
        ``stuck_travel * a_probe`` over the window, or when V_mean does not exceed
        twice its standard error (no measurable motion).

    The error: automated blocking (:func:`fpd_fv.analysis.stats.blocking`) of the
    equal-interval velocities in the window, propagated to first order,
    C_D_err = C_D V_err / V_mean.
    """
    from .stats import blocking, mser, uniform_velocity

    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    tc, V, h = uniform_velocity(t, x)
    at_limit = False
    if transient == "auto":
        i0, at_limit = mser(V, batch=mser_batch)
        t0 = float(t[0] + i0 * h)
    else:
        t0 = float(t[0] + float(transient) * (t[-1] - t[0]))
    tcw, Vw, hw = uniform_velocity(t, x, t0, t[-1])
    b = blocking(Vw)
    travel = float(np.interp(t[-1], t, x) - np.interp(t0, t, x))
    Vm = travel / (t[-1] - t0)
    dV = float(np.sqrt(np.mean((Vw - Vm) ** 2)))
    stuck = bool(abs(travel) < stuck_travel * a_probe or not Vm > 2.0 * b.se)
    if stuck:
        C = C_err = None
    else:
        C = F_eff / Vm
        C_err = C * b.se / Vm
    return SteadyDrag(C, C_err, float(Vm), float(b.se), dV, t0, float(t[-1]), travel, hw,
                      bool(at_limit), b.converged, b.level, stuck)
