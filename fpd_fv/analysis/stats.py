"""Time-series statistics: uniform resampling, the integrated autocorrelation time and
the error of a correlated mean, blocking errors, MSER truncation, power spectra
(numpy/scipy only).

Conventions: a velocity series comes from positions.  The run records the probe
position after every (variable) step, and every step moves it by exactly ``dt V``,
so ``x(t)`` is piecewise linear between records and the mean velocity over any
interval is a difference of interpolated positions.  :func:`uniform_velocity` uses
that to turn a variable-step record into velocities averaged over equal intervals,
the input every estimator below assumes.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["uniform_velocity", "local_velocity", "pick_instants", "autocorrelation",
           "integrated_time", "AutocorrResult", "blocking", "BlockingResult", "mser",
           "power_spectrum", "ar1_standard_error", "ar1_integrated_time", "trace_shape",
           "seed_mean"]

#: Sokal's window constant: the sum of the autocorrelation stops at the first lag
#: M >= SOKAL_C tau(M) (Sokal 1989; emcee's ``autocorr.integrated_time`` uses 5 too)
SOKAL_C = 5.0
#: the estimate is trusted when the series is longer than this many tau
#: (emcee's ``tol``: the window error is then below ~ 15 %)
RELIABLE_TAUS = 50.0


def uniform_velocity(t, x, t0=None, t1=None, n=None):
    """Mean velocities over ``n`` equal intervals of [t0, t1].

    t (m,) strictly increasing record times, x (m,) positions (unwrapped) at them.
    ``n`` defaults to the smallest power of two >= the number of records inside the
    window (intervals no longer than the mean step).  Returns ``(tc, V, h)``: the
    interval midpoints (n,), mean velocities (n,) and the interval length h.
    """
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    t0 = t[0] if t0 is None else float(t0)
    t1 = t[-1] if t1 is None else float(t1)
    if n is None:
        m = int(np.count_nonzero((t >= t0) & (t <= t1)))
        n = 1 << max(1, math.ceil(math.log2(max(m - 1, 2))))
    edges = np.linspace(t0, t1, n + 1)
    xe = np.interp(edges, t, x)
    h = (t1 - t0) / n
    return 0.5 * (edges[1:] + edges[:-1]), np.diff(xe) / h, h


def local_velocity(t, x, times, width):
    """Mean velocity over [t_k - width/2, t_k + width/2] (clipped to the records) at each
    of ``times``, from the displacement (exact for any step sequence)."""
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    times = np.asarray(times, dtype=np.float64)
    a = np.clip(times - 0.5 * width, t[0], t[-1])
    b = np.clip(times + 0.5 * width, t[0], t[-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(b > a, (np.interp(b, t, x) - np.interp(a, t, x)) / (b - a), np.nan)


def pick_instants(t, x, times, width):
    """Indices into ``times`` of the slowest and the fastest instant: the probe's mean
    velocity over ``width`` around each (:func:`local_velocity`) is smallest and
    largest there.  Returns (k_slow, k_fast, V) with V the local velocities; (None,
    None, V) when no instant has one."""
    V = local_velocity(t, x, times, width)
    if not np.isfinite(V).any():
        return None, None, V
    return int(np.nanargmin(V)), int(np.nanargmax(V)), V


def autocorrelation(y):
    """Normalised autocorrelation rho(k), k = 0 .. n-1, of the series ``y`` (n,) by FFT
    (the biased estimator: sum_t (y_t - ybar)(y_{t+k} - ybar) / sum_t (y_t - ybar)^2,
    rho(0) = 1; all zeros for a constant series)."""
    y = np.asarray(y, dtype=np.float64)
    n = len(y)
    d = y - y.mean()
    m = 1 << int(math.ceil(math.log2(max(2 * n, 2))))
    f = np.fft.rfft(d, m)
    acf = np.fft.irfft(f * np.conj(f), m)[:n]
    if acf[0] <= 0.0:
        return np.zeros(n)
    return acf / acf[0]


@dataclass
class AutocorrResult:
    """The mean of a correlated stationary series and its error.

    ``tau``: integrated autocorrelation time in samples, tau = 1 + 2 sum_{k=1}^{M}
    rho(k) (the statistical inefficiency: the series holds n/tau independent samples);
    ``window`` M; ``n`` samples; ``var`` their variance; ``se`` = (var tau / n)^1/2
    the standard error of the mean; ``reliable``: n >= RELIABLE_TAUS tau (otherwise
    tau, hence se, is underestimated: the series is too short for its correlation)."""

    mean: float
    se: float
    tau: float
    window: int
    n: int
    var: float
    reliable: bool

    def as_dict(self):
        return asdict(self)


def integrated_time(y, c=SOKAL_C) -> AutocorrResult:
    """Integrated autocorrelation time and standard error of the mean of ``y`` (n,)
    with Sokal's automatic window (A. D. Sokal, "Monte Carlo methods in statistical
    mechanics", Cargese lectures 1996, section 3; the estimator of emcee's
    ``autocorr.integrated_time``).

    tau(M) = 1 + 2 sum_{k=1}^{M} rho(k), with M the smallest lag such that
    M >= c tau(M): long enough to hold the correlated part, short enough that the
    noise of rho(k) at large k does not swamp the sum.  The relative error of tau is
    about (2 (2M + 1) / n)^1/2.  se^2 = var(y) tau / n.  A tau below 1 (an
    anticorrelated series) is kept: it is what the sum says.
    """
    y = np.asarray(y, dtype=np.float64)
    n = len(y)
    if n < 2:
        return AutocorrResult(float(y.mean()) if n else math.nan, math.nan, math.nan, 0,
                              n, math.nan, False)
    var = float(y.var())
    rho = autocorrelation(y)
    taus = 2.0 * np.cumsum(rho) - 1.0  # taus[M] = 1 + 2 sum_{k=1}^{M} rho(k)
    ok = np.arange(n) >= c * taus
    M = int(np.argmax(ok)) if ok.any() else n - 1
    tau = float(taus[M]) if var > 0 else 1.0
    se = math.sqrt(max(var, 0.0) * max(tau, 0.0) / n)
    return AutocorrResult(float(y.mean()), se, tau, M, n, var,
                          bool(ok.any() and n >= RELIABLE_TAUS * max(tau, 1.0)))


@dataclass
class BlockingResult:
    """mean, its standard error ``se``, the blocking level chosen (block length
    ``2**level`` samples), ``n_blocks`` at that level and ``converged`` (False when
    even the coarsest level failed the test: the series is too short for its
    correlation time and ``se`` is a lower bound)."""

    mean: float
    se: float
    level: int
    n_blocks: int
    converged: bool

    def as_dict(self):
        return asdict(self)


def blocking(y) -> BlockingResult:
    """Standard error of the mean of a correlated stationary series by automated
    blocking (Jonsson, Phys. Rev. E 98, 043304 (2018)).

    The series is truncated to its last 2^d samples and repeatedly halved by
    averaging neighbours (Flyvbjerg & Petersen 1989).  At level k the statistic
    M_k = sum_{j >= k} n_j (gamma_j / s_j^2)^2 (gamma: lag-1 autocovariance, s^2:
    variance, n_j samples at level j) is chi^2 distributed with d - k degrees of
    freedom once the blocks are uncorrelated; the first level with M_k below the 99 %
    quantile gives se^2 = s_k^2 / n_k.
    """
    from scipy.stats import chi2

    y = np.asarray(y, dtype=np.float64)
    d = int(math.floor(math.log2(len(y)))) if len(y) >= 2 else 0
    if d < 1:
        return BlockingResult(float(np.mean(y)) if len(y) else math.nan, math.nan, 0, len(y), False)
    x = y[len(y) - (1 << d):]
    mu = float(x.mean())
    s2 = np.zeros(d)
    gam = np.zeros(d)
    ns = np.zeros(d, dtype=np.int64)
    for k in range(d):
        n = len(x)
        ns[k] = n
        s2[k] = x.var()
        gam[k] = np.sum((x[:-1] - mu) * (x[1:] - mu)) / n
        x = 0.5 * (x[0::2] + x[1::2])
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = ns * np.where(s2 > 0, gam / s2, 0.0) ** 2
    M = np.cumsum(terms[::-1])[::-1]
    q = chi2.ppf(0.99, np.arange(d, 0, -1))
    ok = np.nonzero(M < q)[0]
    # at least 8 blocks at the chosen level: with fewer, s_k^2 itself is too noisy
    k_max = max(0, d - 3)
    if len(ok) and ok[0] <= k_max:
        k, conv = int(ok[0]), True
    else:
        k, conv = k_max, False
    se = math.sqrt(s2[k] / ns[k]) if s2[k] > 0 else 0.0
    return BlockingResult(mu, se, k, int(ns[k]), conv)


def mser(y, batch=1, max_fraction=0.5):
    """Truncation point of the start transient by the MSER rule (White, Simulation
    69, 323 (1997)); ``batch = 5`` is MSER-5.

    Batch means z_b of ``batch`` samples; for each candidate d (in batches, at most
    ``max_fraction`` of them) MSER(d) = sum_{b >= d} (z_b - zbar_d)^2 / (n_b - d)^2,
    the squared standard error of the truncated mean neglecting correlations; the
    minimiser balances the bias of keeping the transient against the variance of
    discarding data.  Returns ``(i0, at_limit)``: the first sample to keep and whether
    the minimum sat at the ``max_fraction`` limit (no clear steady state).
    """
    y = np.asarray(y, dtype=np.float64)
    nb = len(y) // batch
    if nb < 4:
        return 0, False
    z = y[:nb * batch].reshape(nb, batch).mean(axis=1)
    # suffix sums give every truncated mean and variance in O(n)
    rs = np.cumsum(z[::-1])[::-1]
    rs2 = np.cumsum((z * z)[::-1])[::-1]
    cnt = nb - np.arange(nb)
    dmax = max(1, int(max_fraction * nb))
    m = rs[:dmax] / cnt[:dmax]
    ss = rs2[:dmax] - cnt[:dmax] * m * m
    stat = ss / cnt[:dmax] ** 2
    d = int(np.argmin(stat))
    return d * batch, d >= dmax - 1


def trace_shape(s, v, step=0.02):
    """The shape of a velocity trace ``v`` (V_px / V̄_p) against ``s`` (t / tau_p,
    increasing): resampled every ``step`` tau_p (linear between points), the rate of
    change dv/ds has skewness g (negative: slow rises and sudden falls, the saw-tooth
    of a probe that slips past obstacles one at a time; near 0: rises and falls
    alike) and a largest magnitude m in units of the rms of ``v`` about its mean.
    Returns ``(g, m)``; (nan, nan) when fewer than three resampled points."""
    s = np.asarray(s, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    grid = np.arange(s[0], s[-1], step) if len(s) > 1 else np.empty(0)
    if len(grid) < 4:
        return math.nan, math.nan
    d = np.diff(np.interp(grid, s, v)) / step
    dd = d - d.mean()
    var = np.mean(dd ** 2)
    if not var > 0:
        return math.nan, math.nan
    g = float(np.mean(dd ** 3) / var ** 1.5)
    return g, float(np.max(np.abs(d)) / np.std(v))


def power_spectrum(y, h, nperseg=None):
    """One-sided power spectral density of ``y`` (mean removed) sampled every ``h``,
    by Welch's method (Hann windows, 50 % overlap).  Returns ``(f, S)`` with f in
    cycles per unit time and sum(S) df = var(y)."""
    from scipy.signal import welch

    y = np.asarray(y, dtype=np.float64)
    if nperseg is None:
        nperseg = min(len(y), max(16, 1 << max(4, int(math.log2(max(len(y), 2))) - 3)))
    f, S = welch(y - y.mean(), fs=1.0 / h, nperseg=nperseg, detrend="constant")
    return f, S


def ar1_integrated_time(rho):
    """Integrated autocorrelation time (in samples) of an AR(1) series of lag-1
    correlation ``rho``: 1 + 2 sum_k rho^k = (1 + rho) / (1 - rho)."""
    return (1.0 + rho) / (1.0 - rho)


def ar1_standard_error(sigma, rho, n):
    """Exact-for-large-n standard error of the mean of an AR(1) series of marginal
    std ``sigma`` and lag-1 correlation ``rho``: sigma sqrt((1 + rho) / ((1 - rho) n))."""
    return sigma * math.sqrt((1.0 + rho) / ((1.0 - rho) * n))


def seed_mean(values, errors=None, require_all=True):
    """The project's one seed-mean rule: ``(mean, err, n)`` over the seeds' ``values``:
    with two or more, the mean and the seed-to-seed standard error std/sqrt(n) (ddof 1);
    with one, that value and its own error (``errors``, aligned with ``values``; None
    without); with none, (None, None, 0).  ``require_all``: a seed without a finite
    value (a failed or stuck run) makes the mean undefined, (None, None, n) (the rule
    of the drag tables: the seeds must agree that there is something to average);
    False: the seeds that have one are averaged (quantities defined for every run, such
    as the forces on a stuck probe, where a missing value is a missing record)."""
    v = np.asarray([np.nan if x is None else x for x in values], dtype=float)
    e = (None if errors is None
         else np.asarray([np.nan if x is None else x for x in errors], dtype=float))
    ok = np.isfinite(v)
    n = int(ok.sum())
    if require_all and n < len(v):
        return None, None, len(v)
    if n == 0:
        return None, None, 0
    if n == 1:
        own = None if e is None else float(e[ok][0])
        return float(v[ok][0]), (own if own is not None and math.isfinite(own) else None), 1
    return float(v[ok].mean()), float(v[ok].std(ddof=1) / math.sqrt(n)), n
