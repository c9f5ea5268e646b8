"""The response to an oscillating drive: the complex drag C*(omega) (docs/physics.md
§5.14).

With ``[drive] mode = "oscillatory"`` the probe feels F(t) = F0 + F1 sin(omega t), or
(with V1) moves at the prescribed V(t) = V0 + V1 sin(omega t) and the force that holds
it is recorded.
Over an integer number of periods after the transient, the first Fourier components
(convention e^{i omega t}: X(t) = Re[X^ e^{i omega t}] + ...)::

    X^_m = (2/T_w) int_window X(t) e^{-i m omega t} dt,     m = 1, 2, 3

of the probe's x velocity V and of the force give

    C* = (Omega'_0/Omega_0) F^_1 / V^_1 = C' + i C''

so that a mass M behind a friction zeta gives C* = zeta + i omega M (inertia: C'' > 0)
and a spring of stiffness k gives C'' = -k/omega < 0 (elasticity).  ``phase_lag`` is
arg C*, the angle by which the velocity lags the force; ``harmonic_2``, ``harmonic_3``
are the response's |X^_2|/|X^_1|, |X^_3|/|X^_1| (zero for a linear response to a
sine): X the velocity under an oscillating force, the force under an oscillating
velocity.  The errors
are the period-to-period scatter: C* of each period, std / sqrt(n_periods).

The integrals are trapezoidal over the recorded samples, the window's ends
interpolated linearly between records, so that the window spans whole periods
exactly (a partial period would leak the mean velocity into the first harmonic).
NumPy only.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["complex_drag", "oscillatory_entries", "record_entries", "OSCILLATORY_KEYS",
           "MIN_PERIODS"]

#: the fewest whole periods the window needs, and the fewest records a period (the
#: trapezoidal lock-in aliases below)
MIN_PERIODS = 2
MIN_RECORDS_PER_PERIOD = 16
#: the summary keys of an oscillatory run
OSCILLATORY_KEYS = ("omega", "n_periods", "C_D_real", "C_D_real_err", "C_D_imag",
                    "C_D_imag_err", "phase_lag", "harmonic_2", "harmonic_3",
                    "t_oscillation_start")


def _window(t, y, a, b):
    """Samples of (t, y) on [a, b] with the ends interpolated linearly."""
    i0, i1 = np.searchsorted(t, a, side="right"), np.searchsorted(t, b, side="left")
    tt = np.concatenate([[a], t[i0:i1], [b]])
    yy = np.concatenate([[np.interp(a, t, y)], y[i0:i1], [np.interp(b, t, y)]])
    return tt, yy


def _component(t, y, omega, m, a, b):
    """(2/(b - a)) int_a^b y e^{-i m omega t} dt, trapezoidal on the samples."""
    tt, yy = _window(t, y, a, b)
    f = yy * np.exp(-1j * m * omega * tt)
    return 2.0 / (b - a) * 0.5 * np.sum((f[1:] + f[:-1]) * np.diff(tt))


def complex_drag(t, vx, force, omega, ratio, transient=0.3, response="velocity"):
    """The oscillatory entries of a run: a dict of :data:`OSCILLATORY_KEYS`.

    ``t``, ``vx``: the probe record (time, x velocity); ``force``: the drive's force
    at the record times (F0 + F1 sin(omega t)); ``ratio``: Omega'_0/Omega_0 (the
    effective force is ratio F).  The window is the last whole number of periods after
    ``transient`` of the run; fewer than :data:`MIN_PERIODS`, or records further apart
    than 1/:data:`MIN_RECORDS_PER_PERIOD` of a period, give None values.
    ``response``: "velocity" (a driven force: the harmonics are the velocity's) or
    "force" (a prescribed velocity: the force's)."""
    if response not in ("velocity", "force"):
        raise ValueError(f"response must be 'velocity' or 'force', got {response!r}")
    t = np.asarray(t, dtype=float)
    vx = np.asarray(vx, dtype=float)
    force = np.asarray(force, dtype=float)
    out = dict.fromkeys(OSCILLATORY_KEYS)
    out["omega"] = float(omega)
    T = 2.0 * math.pi / omega
    t_end = float(t[-1])
    n = int(math.floor((t_end - transient * t_end) / T + 1e-9))
    out["n_periods"] = n
    if n < MIN_PERIODS:
        return out
    t0 = t_end - n * T
    out["t_oscillation_start"] = t0
    spacing = np.diff(t[t >= t0])
    if spacing.size == 0 or float(np.max(spacing)) > T / MIN_RECORDS_PER_PERIOD:
        return out  # too few records a period (probe_every too large): no C*
    F = [_component(t, force, omega, m, t0, t_end) for m in (1, 2, 3)]
    V = [_component(t, vx, omega, m, t0, t_end) for m in (1, 2, 3)]
    C = ratio * F[0] / V[0]
    X = V if response == "velocity" else F
    per = np.array([ratio * _component(t, force, omega, 1, t0 + k * T, t0 + (k + 1) * T)
                    / _component(t, vx, omega, 1, t0 + k * T, t0 + (k + 1) * T)
                    for k in range(n)])
    out.update(C_D_real=float(C.real), C_D_imag=float(C.imag),
               C_D_real_err=float(per.real.std(ddof=1) / math.sqrt(n)),
               C_D_imag_err=float(per.imag.std(ddof=1) / math.sqrt(n)),
               phase_lag=float(np.angle(C)),
               harmonic_2=float(abs(X[1]) / abs(X[0])),
               harmonic_3=float(abs(X[2]) / abs(X[0])))
    return out


def record_entries(t, vx, drive_fx, drive, ratio, transient):
    """The oscillatory summary keys from a probe record (``t``, ``vx``, ``drive_fx``:
    probe.nc's variables) and the case's :class:`fpd_fv.config.Drive`; {} for a steady
    drive.  What :func:`oscillatory_entries` gives the run, for ``analyze``."""
    if not drive.oscillatory:
        return {}
    if drive.oscillating_velocity:
        e = complex_drag(t, vx, drive_fx, drive.omega, ratio, transient=transient,
                         response="force")
        return {"V0": drive.V0, "V1": drive.V1, **e}
    force = drive.F0 + drive.F1 * np.sin(drive.omega * np.asarray(t, dtype=float))
    return {"F0": drive.F0, "F1": drive.F1, **complex_drag(t, vx, force, drive.omega, ratio,
                                                           transient=transient)}


def oscillatory_entries(out, drive, ratio, transient):
    """The summary's oscillatory keys of a run whose output ``out`` offers
    ``probe_arrays`` (the run loop's record), for the case's ``drive``; {} for a
    steady drive.  Adds F0 and F1 (an oscillating force: the force at the records is
    the drive's own, exact) or V0 and V1 (an oscillating velocity: the force is the
    recorded one that held it, ``drive_fx``)."""
    if not getattr(drive, "oscillatory", False):
        return {}
    a = out.probe_arrays(("t", "vx", "drive_fx"))
    return record_entries(a["t"], a["vx"], a["drive_fx"], drive, ratio, transient)
