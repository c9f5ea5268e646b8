"""PNG figures of one analysed run (matplotlib, Agg backend).

Perceptually uniform colour maps: viridis / magma / cividis for magnitudes and
Crameri's diverging "vanimo" for signed correlations.  Lengths in units of the probe
radius a_p, the probe at the origin, drag along +x (horizontal).  Maps arrive in the
files' (Y, X) order (rows y, columns x), as ``pcolormesh`` wants them.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["make_figures"]

SEQ, HOT = "viridis", "magma"


def _diverging() -> str:
    import matplotlib

    # vanimo (matplotlib >= 3.10) is perceptually uniform; coolwarm is the fallback
    return "vanimo" if "vanimo" in matplotlib.colormaps else "coolwarm"


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _probe_circle(ax):
    from matplotlib.patches import Circle

    ax.add_patch(Circle((0, 0), 1.0, fill=False, ec="w", lw=1.0, ls="--"))


def _map(ax, fig, x, y, a, label, cmap=SEQ, vmin=None, vmax=None, sym=False, norm=None):
    a = np.asarray(a, dtype=float)
    if sym:
        m = np.nanmax(np.abs(a)) if np.isfinite(a).any() else 1.0
        vmin, vmax = -m, m
    im = ax.pcolormesh(x, y, a, cmap=cmap, vmin=vmin if norm is None else None,
                       vmax=vmax if norm is None else None, norm=norm, shading="nearest")
    ax.set_aspect("equal")
    ax.set_xlabel(r"$x / a_p$  (drag along $+x$)")
    ax.set_ylabel(r"$y / a_p$")
    fig.colorbar(im, ax=ax, label=label, shrink=0.85)
    _probe_circle(ax)
    return im


#: relative velocity fluctuation below which a probe counts as steady (no spectrum)
STEADY_DV = 1e-6


def case_title(run, res) -> str:
    """One line naming the case and its result: method, L, Phi, F, C_D."""
    s = run.case.get("system", {}) if isinstance(run.case, dict) else {}
    parts = [run.method.upper(), f"L = {run.L}"]
    phi = run.summary.get("phi", s.get("phi"))
    if phi is not None:
        parts.append(f"Φ = {float(phi):.3g}")
    if math.isfinite(run.F):
        parts.append(f"F = {run.F:.3g}")
    if res.get("stuck"):
        parts.append("probe stuck (no C_D)")
    elif res.get("C_D") is not None:
        err = res.get("C_D_err")
        parts.append(f"C_D = {res['C_D']:.4g}" + (f" ± {err:.2g}" if err else ""))
    return ",  ".join(parts)


def _has_data(a) -> bool:
    a = np.asarray(a, dtype=float)
    return bool(np.isfinite(a).any())


def make_figures(outdir, ds, run, res, chain=None, snapshots=None) -> list[Path]:
    """Write the figures into ``outdir`` from the analysis dataset ``ds``; returns the
    paths.  ``chain``: optional (pos, radius, PairSet, flow) force-chain snapshot;
    ``snapshots``: optional {"slow": ..., "fast": ...} instants of the window
    (``snapshot_slow.png``, ``snapshot_fast.png``).

    A figure without data (a lone probe has no host density and no G_p) is not
    written: ``res["figures_skipped"]`` says why.  Every figure is titled with
    :func:`case_title`."""
    plt = _plt()
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    ap = res["a_probe"]
    paths = []
    skipped = res.setdefault("figures_skipped", {})
    title = case_title(run, res)
    n_hosts = int(run.attrs.get("N", run.summary.get("N", 1))) - 1

    def save(fig, name):
        p = outdir / name
        fig.suptitle(title, fontsize=9)
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    series = "F_series" if "F_series" in ds else "V_series"
    if series in ds:
        fig, ax = plt.subplots(layout="constrained", figsize=(7, 3.2))
        ax.plot(ds["t_series"] / res["tau_p"] if res.get("tau_p") else ds["t_series"],
                ds[series], lw=0.6)
        if res.get("tau_p"):
            ax.axhline(1.0, color="k", lw=0.6, ls=":")
        if res.get("tau_p"):
            ax.axvline(res["t_average_start"] / res["tau_p"], color="C3", lw=0.8,
                       label="steady window starts (MSER)")
            ax.legend(loc="best", fontsize=8)
        if res.get("tau_p"):
            ax.set_xlabel(r"$t / \tau_p$,  $\tau_p = a_p / \bar V_p$")
            ax.set_ylabel(r"$F / \bar F$  (velocity held)" if series == "F_series"
                          else r"$V_{px} / \bar V_p$")
        else:  # a stuck probe: no V_p to scale by
            ax.set_xlabel(r"$t$  [$\tau = \rho l^2/\eta_s$]")
            ax.set_ylabel(r"$V_{px}$  [$l/\tau$]")
        save(fig, "force.png" if series == "F_series" else "velocity.png")
    dv = res.get("dV_over_V", res.get("dF_over_F"))
    if dv is None:
        dv = res.get("dF_over_F")
    if "psd" in ds and dv is not None and dv < STEADY_DV:
        skipped["spectrum.png"] = (f"steady probe: dV/V = {dv:.1e}, the spectrum would "
                                   "be round-off noise")
    elif "psd" in ds:
        from matplotlib.ticker import NullFormatter

        fig, ax = plt.subplots(layout="constrained", figsize=(5, 3.6))
        f = ds["frequency_tau_p"].values
        ok = f > 0
        ax.loglog(f[ok], ds["psd"].values[ok])
        ax.xaxis.set_minor_formatter(NullFormatter())  # minor labels overlap
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(r"frequency $f\,\tau_p$")
        ax.set_ylabel((r"PSD of $F/\bar F$" if series == "F_series" else
                       r"PSD of $V_{px}/\bar V_p$") + r"  [$\tau_p$]")
        save(fig, "spectrum.png")
    if n_hosts < 1:
        for name in ("density.png", "G_p.png"):
            skipped[name] = "no host particles (a lone probe): no density, no G_p"
    if "relative_density" in ds and n_hosts >= 1:
        xb, yb = ds["x_bin"] / ap, ds["y_bin"] / ap
        fig, ax = plt.subplots(layout="constrained", figsize=(5.4, 4.6))
        _map(ax, fig, xb, yb, ds["relative_density"], r"host density $n(r)/n_0$")
        ax.set_title("host density around the probe")
        save(fig, "density.png")
    if "G_p" in ds and n_hosts >= 1 and not _has_data(ds["G_p"]):
        skipped["G_p.png"] = "no sample with a nonzero probe stress (no contacts)"
    elif "G_p" in ds and n_hosts >= 1:
        fig, ax = plt.subplots(layout="constrained", figsize=(5.4, 4.6))
        _map(ax, fig, ds["x_bin"] / ap, ds["y_bin"] / ap, ds["G_p"], r"$G_p(r)$",
             cmap=_diverging(), sym=True)
        ax.set_title("stress correlation")
        save(fig, "G_p.png")
    if "G_u" in ds and np.isfinite(ds["G_u"].values).any():
        nl = ds.sizes["lag"]
        fig, axs = plt.subplots(1, nl, figsize=(5.2 * nl, 4.4), squeeze=False,
                                layout="constrained")
        travel = res.get("probe_travel_over_L")
        for k in range(nl):
            ax = axs[0, k]
            lag = float(ds["lag"][k])
            ax.set_title(rf"$\Delta l_p/a_p = {lag:.3g}$")
            g = ds["G_u"].isel(lag=k)
            if not _has_data(g):  # say why the panel is empty
                why = "run too short for this lag"
                if travel is not None:
                    why += (f":\nthe probe travelled {travel * run.L / ap:.3g} a_p "
                            f"in the window,\nthe lag needs {lag:.3g} a_p per origin")
                ax.text(0.5, 0.5, why, ha="center", va="center", transform=ax.transAxes,
                        fontsize=9)
                ax.set_xticks([]); ax.set_yticks([])
                continue
            _map(ax, fig, ds["x_bin"] / ap, ds["y_bin"] / ap, g,
                 r"$G_u(r)$", cmap=_diverging(), sym=True)
        save(fig, "G_u.png")
    if "flow_u" in ds:
        xr_, yr_ = ds["x_rel"].values / ap, ds["y_rel"].values / ap
        u, v = ds["flow_u"].values, ds["flow_v"].values
        fig, axs = plt.subplots(1, 2, figsize=(11, 4.6), layout="constrained")
        _map(axs[0], fig, xr_, yr_, np.hypot(u, v), r"$|\langle v\rangle| / \bar V_p$")
        s = max(1, len(xr_) // 128)
        axs[0].streamplot(xr_[::s], yr_[::s], u[::s, ::s], v[::s, ::s], color="w",
                          density=1.2, linewidth=0.5, arrowsize=0.6)
        axs[0].set_xlim(xr_[0], xr_[-1]); axs[0].set_ylim(yr_[0], yr_[-1])
        # the lab-frame velocity, averaged at positions relative to the probe
        axs[0].set_title("mean lab-frame flow around the probe")
        _map(axs[1], fig, xr_, yr_, ds["flow_dv"], r"$\delta v / \bar V_p$", cmap=SEQ)
        axs[1].set_title("lab-frame flow fluctuations")
        save(fig, "flow.png")
    if "dissipation" in ds:
        from matplotlib.colors import LogNorm

        d = ds["dissipation"].values
        pos = d[d > 0]
        norm = LogNorm(vmin=max(pos.min(), pos.max() * 1e-6), vmax=pos.max()) if pos.size else None
        fig, ax = plt.subplots(layout="constrained", figsize=(5.4, 4.6))
        _map(ax, fig, ds["x_rel"] / ap, ds["y_rel"] / ap, np.where(d > 0, d, np.nan),
             r"$\langle \dot E_{diss} \rangle$ [lattice units]", cmap=HOT, norm=norm)
        ax.set_title("mean solvent dissipation density")
        save(fig, "dissipation.png")
    if chain is not None:
        save(_chain_figure(plt, run, res, *chain), "force_chains.png")
    for which, snap in (snapshots or {}).items():
        save(_snapshot_figure(plt, run, res, which, snap), f"snapshot_{which}.png")
    return paths


def _chain_figure(plt, run, res, pos, radius, pairs, flow, t):
    ap = res["a_probe"]
    fig, ax = plt.subplots(layout="constrained", figsize=(6.2, 5.4))
    if flow is not None:
        xc, yc, uc, vc = flow
        s = max(1, len(xc) // 32)
        ax.quiver(xc[::s] / ap, yc[::s] / ap, uc[::s, ::s].T, vc[::s, ::s].T,
                  color="0.6", width=0.002, zorder=1)
    _draw_chains(ax, fig, pos, radius, pairs, ap, run.L)
    ax.set_title(f"force chains at t = {t:.4g}" + (" over the flow" if flow is not None else ""))
    return fig


def _draw_chains(ax, fig, pos, radius, pairs, ap, L, lw=1.8):
    """Particle outlines (the probe filled) and the pair forces as segments coloured by
    magnitude, in the lab frame, axes in a_p."""
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle

    circ = [Circle((p[0] / ap, p[1] / ap), r / ap) for p, r in zip(pos, radius)]
    ax.add_collection(PatchCollection(circ, facecolor="none", edgecolor="0.35", lw=0.5,
                                      zorder=2))
    ax.add_patch(Circle((pos[0, 0] / ap, pos[0, 1] / ap), radius[0] / ap, fc="C3",
                        alpha=0.4, zorder=2))
    if len(pairs):
        a = pos[pairs.j]
        b = a + pairs.d  # from j towards i along the minimum image
        segs = np.stack([a, b], axis=1) / ap
        a2 = pos[pairs.i]
        segs2 = np.stack([a2, a2 - pairs.d], axis=1) / ap  # the other end across a boundary
        wrapped = np.any(np.abs(pos[pairs.i] - b) > 1e-6, axis=1)
        segs = np.concatenate([segs, segs2[wrapped]])
        mag = np.concatenate([pairs.magnitude, pairs.magnitude[wrapped]])
        from matplotlib.colors import LogNorm, Normalize

        lo, hi = float(mag.min()), float(mag.max())
        norm = LogNorm(lo, hi) if lo > 0 and hi > 100 * lo else Normalize(lo, hi)
        lc = LineCollection(segs, array=mag, cmap="plasma", norm=norm, linewidths=lw,
                            zorder=3)
        ax.add_collection(lc)
        fig.colorbar(lc, ax=ax, label=r"pair force $|F^{ij}|$ [lattice units]", shrink=0.85)
    _box_axes(ax, L, ap)


def _box_axes(ax, L, ap):
    """The whole periodic box, lab frame, axes in a_p."""
    ax.set_xlim(0, L / ap)
    ax.set_ylim(0, L / ap)
    ax.set_aspect("equal")
    ax.set_xlabel(r"$x / a_p$")
    ax.set_ylabel(r"$y / a_p$")


def _snapshot_figure(plt, run, res, which, snap):
    """The slowest or fastest instant of the window: the solvent dissipation density of
    the field frame (FPD, log scale) with the particles, and the force chains."""
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Circle

    ap = res["a_probe"]
    L = run.L
    diss = snap.get("dissipation")
    ncol = 2 if diss is not None else 1
    fig, axes = plt.subplots(1, ncol, layout="constrained", figsize=(5.6 * ncol, 5.0),
                             squeeze=False)
    axes = axes[0]
    if diss is not None:
        xc, yc, d = diss
        pos_ = d[d > 0]
        norm = (LogNorm(vmin=max(pos_.min(), pos_.max() * 1e-5), vmax=pos_.max())
                if pos_.size else None)
        im = axes[0].pcolormesh(xc / ap, yc / ap, np.where(d > 0, d, np.nan).T, cmap=HOT,
                                norm=norm, shading="nearest")
        fig.colorbar(im, ax=axes[0], label=r"$\dot E_{diss}$ [lattice units]", shrink=0.85)
        for p_, r in zip(snap["pos"], snap["radius"]):
            axes[0].add_patch(Circle((p_[0] / ap, p_[1] / ap), r / ap, fill=False,
                                     ec="0.8", lw=0.4))
        _box_axes(axes[0], L, ap)
        axes[0].set_title(f"dissipation at t = {snap['t']:.4g}", fontsize=9)
    _draw_chains(axes[-1], fig, snap["pos"], snap["radius"], snap["pairs"], ap, L, lw=1.2)
    axes[-1].set_title(f"{which}est instant of the window (V_px over tau_p/4 = "
                       f"{snap['V_rel']:.2f} x its mean):\nforce chains at t = "
                       f"{snap['t_particles']:.4g}", fontsize=9)
    return fig
