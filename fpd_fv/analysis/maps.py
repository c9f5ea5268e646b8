"""Probe-frame maps from the run files (docs/physics.md §5.3-5.7); numpy/xarray only.

All maps are centred on the probe (host positions relative to R_0, minimum image)
with the drag along +x.  ``means.nc`` holds sums and counts
(:class:`fpd_fv.output.ProbeFrameMeans`); the functions here normalise them:

* number density n(r) = count / (n_samples b^2) and relative density n(r)/n_0
  with n_0 = (N - 1)/L^2; area density = sum pi a_i^2 / (n_samples b^2);
* mean flow <v/V_p>, and delta v(r) = [<|v/V_p - <v/V_p>|^2>]^1/2 (both components);
* G_p(r) (physics.md 5.5), the delta-sum: sum over samples and over the hosts in the
  bin of sigma^0 sigma^i/|sigma^0|^2, divided by the bin area b^2 and the number of
  samples with sigma^0 != 0.  A density: it is n(r) times the mean ratio of the hosts
  found at r, and that mean ratio (the sum over the number of terms, NaN where no
  host came) is kept separately as ``G_p_conditional``;
* G_u(r; dt) (physics.md 5.6), computed here from ``particles.nc`` the same way: the
  sum of u_0.u_i/|u_0|^2 over the hosts in the bin at the origin, divided by b^2 and
  the number of origins with u_0 != 0 (a rigid translation of every particle gives
  n(r)); the conditional mean again separately.  The lag is given as a probe travel
  dl_p = V_p dt in units of a_p and realised as the nearest record spacing.
"""
from __future__ import annotations

import math

import numpy as np
import xarray as xr

from ..particles import minimum_image

__all__ = ["minimum_image", "density_maps", "flow_maps", "gp_maps", "coarsen",
           "displacement_correlation", "dissipation_summary", "bin_index"]


def bin_index(rel, L, n_bins):
    """(ix, iy) bin indices of relative positions ``rel`` (..., 2) in [-L/2, L/2)."""
    b = L / n_bins
    k = np.floor((np.asarray(rel) + 0.5 * L) / b).astype(np.int64) % n_bins
    return k[..., 0], k[..., 1]


def coarsen(a, factor):
    """Sum ``a`` (..., n, n) over ``factor`` x ``factor`` blocks (n divisible)."""
    a = np.asarray(a)
    n = a.shape[-1]
    if n % factor:
        raise ValueError(f"{n} bins do not split into blocks of {factor}")
    m = n // factor
    return a.reshape(a.shape[:-2] + (m, factor, m, factor)).sum(axis=(-3, -1))


def density_maps(means: xr.Dataset, L: int, n_hosts: int) -> xr.Dataset:
    """Host number density, density relative to the mean and area density."""
    n = int(means["n_samples"])
    b = float(means.attrs.get("bin_width", L / means.sizes["x_bin"]))
    cnt = means["host_count"].sum("species")
    area = b * b * max(n, 1)
    nd = cnt / area
    n0 = n_hosts / float(L * L)
    out = xr.Dataset({
        "number_density": nd.assign_attrs(long_name="host number density", units="1",
                                          lattice_units="1/l^2",
                                          comment="hosts per area around the probe"),
        "relative_density": (nd / n0 if n0 > 0 else nd * np.nan).assign_attrs(
            long_name="n / n_0", units="1",
            comment="host number density relative to its mean n_0 = (N-1)/L^2"),
        "area_density": (means["host_area"] / area).assign_attrs(
            long_name="host area fraction", units="1",
            comment="host area density: sum pi a_i^2 per area"),
        "number_density_A": (means["host_count"].isel(species=0, drop=True) / area).assign_attrs(
            long_name="A host number density", units="1", lattice_units="1/l^2"),
        "number_density_B": (means["host_count"].isel(species=1, drop=True) / area).assign_attrs(
            long_name="B host number density", units="1", lattice_units="1/l^2"),
    })
    return out


def flow_maps(means: xr.Dataset, V_p: float) -> xr.Dataset | None:
    """<u/V_p>, <v/V_p> and delta v/V_p at cell centres relative to the probe."""
    n = int(means["n_flow"]) if "n_flow" in means else 0
    if n == 0:
        return None
    mu = means["flow_u_sum"] / n
    mv = means["flow_v_sum"] / n
    var = (means["flow_uu_sum"] / n - mu * mu) + (means["flow_vv_sum"] / n - mv * mv)
    dv = np.sqrt(var.clip(min=0.0))
    return xr.Dataset({
        "flow_u": (mu / V_p).assign_attrs(long_name="<u> / V_p", units="1",
                                          comment="mean x velocity over V_p, probe frame"),
        "flow_v": (mv / V_p).assign_attrs(long_name="<v> / V_p", units="1",
                                          comment="mean y velocity over V_p, probe frame"),
        "flow_dv": (dv / V_p).assign_attrs(
            long_name="delta v / V_p", units="1",
            comment="rms deviation of the velocity / V_p from its mean, both components"),
    })


def gp_maps(means: xr.Dataset) -> tuple[xr.DataArray, xr.DataArray]:
    """(G_p, G_p_conditional) from the accumulator sums (physics.md 5.5).

    G_p = gp_sum / (n_stress b^2), the delta-sum density (0 where no host came: the
    sum there is empty); G_p_conditional = gp_sum / gp_count, the mean of
    sigma^0 sigma^i/|sigma^0|^2 over the hosts found in the bin (NaN where none).
    """
    ns = int(means["n_stress"])
    nb = means.sizes["x_bin"]
    b = float(means.attrs.get("bin_width", float(means["x_bin"][1] - means["x_bin"][0])
                              if nb > 1 else math.nan))
    s = means["gp_sum"]
    g = s / (ns * b * b) if ns > 0 else s * np.nan
    c = means["gp_count"]
    gc = s / c.where(c > 0)
    return (g.assign_attrs(long_name="stress correlation G_p: sum over hosts in the bin of "
                           "sigma^0_aa sigma^i_aa / (sigma^0_aa)^2 per bin area and sample",
                           units="1"),
            gc.assign_attrs(long_name="mean of sigma^0_aa sigma^i_aa / (sigma^0_aa)^2 over "
                            "the hosts found in the bin (G_p / host number density)",
                            units="1"))


def dissipation_summary(means: xr.Dataset):
    """(mean map, mean total, its sample std, mean local-viscosity total) or None."""
    n = int(means["n_dissipation"]) if "n_dissipation" in means else 0
    if n == 0:
        return None
    tot = float(means["dissipation_total_sum"]) / n
    sq = float(means["dissipation_total_sqsum"]) / n
    visc = float(means["viscous_dissipation_total_sum"]) / n
    return (means["dissipation_sum"] / n, tot, math.sqrt(max(sq - tot * tot, 0.0)), visc)


def displacement_correlation(t, xu, yu, xw, yw, L, lags, n_bins, t_start=None,
                             chunk=256):
    """G_u(r; dt) for each lag in ``lags`` (simulation time).

    t (K,) record times; xu, yu (K, N) unwrapped and xw, yw (K, N) wrapped
    positions (particle 0 the probe).  Origins are the records at t >= t_start; the
    end of each lag is the record nearest t_k + dt (accepted within half the median
    record spacing).  Returns ``(G, G_cond, count, used)``, maps (n_lags, n_bins,
    n_bins): G the delta-sum of physics.md 5.6, sum of u_0.u_i/|u_0|^2 over the hosts
    in the bin at the origin / (b^2 n_origins), n_origins the origins with u_0 != 0
    (NaN for a lag without origins); G_cond the mean of u_0.u_i/|u_0|^2 over the hosts
    found in the bin (NaN where none); count the number of those terms; used (n_lags,)
    the mean realised lag (NaN when the window is too short for that lag).
    """
    t = np.asarray(t, dtype=np.float64)
    K = len(t)
    nl = len(lags)
    G = np.zeros((nl, n_bins * n_bins))
    C = np.zeros((nl, n_bins * n_bins))
    used = np.full(nl, np.nan)
    n_orig = np.zeros(nl, dtype=np.int64)
    b = L / n_bins
    if K < 2:
        nan = G.reshape(nl, n_bins, n_bins) * np.nan
        return nan, nan.copy(), C.reshape(nl, n_bins, n_bins), used
    spacing = float(np.median(np.diff(t)))
    k0 = 0 if t_start is None else int(np.searchsorted(t, t_start))
    for il, lag in enumerate(lags):
        target = t[k0:] + lag
        j = np.clip(np.searchsorted(t, target), 1, K - 1)
        j = np.where(np.abs(t[j - 1] - target) < np.abs(t[j] - target), j - 1, j)
        k = np.arange(k0, K)
        ok = (np.abs(t[j] - target) <= 0.5 * spacing + 1e-12 * abs(lag)) & (j > k)
        k, j = k[ok], j[ok]
        if len(k) == 0:
            continue
        used[il] = float(np.mean(t[j] - t[k]))
        for s in range(0, len(k), chunk):
            kk, jj = k[s:s + chunk], j[s:s + chunk]
            ux = np.asarray(xu[jj], dtype=np.float64) - np.asarray(xu[kk], dtype=np.float64)
            uy = np.asarray(yu[jj], dtype=np.float64) - np.asarray(yu[kk], dtype=np.float64)
            n0 = ux[:, 0] ** 2 + uy[:, 0] ** 2
            good = n0 > 0
            if not np.any(good):
                continue
            ux, uy, n0 = ux[good], uy[good], n0[good]
            n_orig[il] += int(good.sum())
            w = (ux[:, :1] * ux[:, 1:] + uy[:, :1] * uy[:, 1:]) / n0[:, None]
            wx = np.asarray(xw[kk], dtype=np.float64)[good]
            wy = np.asarray(yw[kk], dtype=np.float64)[good]
            rel = np.stack([minimum_image(wx[:, 1:] - wx[:, :1], L),
                            minimum_image(wy[:, 1:] - wy[:, :1], L)], axis=-1)
            ix, iy = bin_index(rel, L, n_bins)
            flat = (ix * n_bins + iy).ravel()
            G[il] += np.bincount(flat, weights=w.ravel(), minlength=n_bins * n_bins)
            C[il] += np.bincount(flat, minlength=n_bins * n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        Gm = np.where(C > 0, G / np.where(C > 0, C, 1), np.nan)
    no = n_orig[:, None].astype(np.float64)
    Gd = np.where(no > 0, G / (np.where(no > 0, no, 1.0) * b * b), np.nan)
    shape = (nl, n_bins, n_bins)
    return Gd.reshape(shape), Gm.reshape(shape), C.reshape(shape), used
