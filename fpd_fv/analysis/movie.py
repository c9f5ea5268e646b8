"""``fpd_fv movie CASE_DIR``: an animation of the particles with their force chains over
the vorticity or dissipation field (FPD), from particles.nc and fields.nc.

One frame per particle record (``--every`` thins them): the particles as circles (the
probe filled), each contact as a segment coloured by the pair force |F^ij| (the law of
docs/physics.md §2.2, :func:`fpd_fv.analysis.forces.pair_forces`), over the field
snapshot nearest in time (FPD; RD has no fluid).  Lengths in lattice spacings, x (the
drag) horizontal.

Encoding: MP4 (H.264) through matplotlib's ffmpeg writer with the ffmpeg binary of
**imageio-ffmpeg** where that package is installed (it ships a static ffmpeg for every
platform, so nothing needs a system ffmpeg; kept by the imageio maintainers), else an
``ffmpeg`` on PATH; otherwise an animated GIF through **Pillow** (already a matplotlib
dependency, so a GIF can always be written).  ``--format`` forces one.
"""
from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np

from .forces import pair_forces
from .io import open_run

__all__ = ["make_movie", "main", "ffmpeg_path"]

FIELDS = ("vorticity", "dissipation")


def ffmpeg_path() -> str | None:
    """The ffmpeg binary: imageio-ffmpeg's, else one on PATH, else None."""
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        return shutil.which("ffmpeg")


def _bar(k, n, stream, width=30):
    done = int(width * k / max(n, 1))
    stream.write(f"\rframe {k}/{n} [{'#' * done}{' ' * (width - done)}]")
    if k == n:
        stream.write("\n")
    stream.flush()


def make_movie(case_dir, out=None, field="vorticity", fmt="auto", fps=10, every=1,
               max_frames=None, progress=sys.stderr) -> Path:
    """Write the animation of ``case_dir`` and return its path.

    out: file (default ``CASE_DIR/output/movie.mp4`` or ``.gif``); field: background
    of an FPD run ("vorticity" or "dissipation"); fmt: "auto", "mp4" or "gif";
    every: use every n-th particle record; max_frames: at most that many frames
    (evenly spread); progress: a stream for the progress bar (None: quiet).
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from matplotlib import animation
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle

    if field not in FIELDS:
        raise ValueError(f"field must be one of {FIELDS}, got {field!r}")
    ff = ffmpeg_path() if fmt in ("auto", "mp4") else None
    if fmt == "mp4" and ff is None:
        raise RuntimeError("no ffmpeg: pip install imageio-ffmpeg, or use --format gif")
    kind = "mp4" if ff is not None else "gif"
    with open_run(case_dir) as run:
        pt = run.particles
        if pt is None or pt.sizes.get("t", 0) == 0:
            raise FileNotFoundError(f"no particle records in {run.outdir}")
        L = run.L
        frames = np.arange(0, pt.sizes["t"], max(1, int(every)))
        if max_frames and len(frames) > max_frames:
            frames = frames[np.linspace(0, len(frames) - 1, int(max_frames)).astype(int)]
        t = pt["t"].values
        xs, ys = pt["x"].values, pt["y"].values
        radius = pt["radius"].values
        pot = run.case.get("potential", {})
        fl = run.fields if run.fields is not None and run.fields.sizes.get("t", 0) else None
        out = Path(out) if out is not None else run.outdir / f"movie.{kind}"
        if out.suffix.lower() not in (".mp4", ".gif"):
            out = out.with_suffix(f".{kind}")
        kind = out.suffix.lower()[1:]

        fig, ax = plt.subplots(figsize=(6.4, 5.6), layout="constrained")
        ax.set_xlim(0, L); ax.set_ylim(0, L); ax.set_aspect("equal")
        ax.set_xlabel("x [l]  (drag along +x)"); ax.set_ylabel("y [l]")
        im = None
        if fl is not None:
            name = "vorticity" if field == "vorticity" else "dissipation"
            f0 = fl[name].isel(t=0)
            ydim, xdim = [d for d in f0.dims]
            a = fl[name].transpose("t", ydim, xdim).values
            if field == "vorticity":
                m = float(np.nanpercentile(np.abs(a), 99)) or 1.0
                kw = dict(cmap="RdBu_r", vmin=-m, vmax=m)
            else:
                kw = dict(cmap="magma", vmin=0.0, vmax=float(np.nanpercentile(a, 99)) or 1.0)
            im = ax.pcolormesh(fl[xdim].values, fl[ydim].values, a[0], shading="nearest",
                               zorder=0, **kw)
            fig.colorbar(im, ax=ax, shrink=0.8,
                         label=f"{fl[name].attrs.get('long_name', name)} "
                               f"[{fl[name].attrs.get('units', '1')}]")
        circles = [None]  # the particles of the current frame
        probe = Circle((0, 0), radius[0], fc="C3", alpha=0.5, zorder=2)
        ax.add_patch(probe)
        chains = LineCollection([], cmap="plasma", linewidths=1.6, zorder=3)
        ax.add_collection(chains)
        title = ax.set_title("")
        fmax = [1e-30]

        def draw(k):
            pos = np.stack([xs[k], ys[k]], axis=-1).astype(float)
            if circles[0] is not None:
                circles[0].remove()
            circles[0] = ax.add_collection(PatchCollection(
                [Circle(p, r) for p, r in zip(pos, radius)], facecolor="none",
                edgecolor="0.2", lw=0.6, zorder=2))
            probe.center = tuple(pos[0])
            segs, mags = [], []
            if len(radius) > 1:
                pairs = pair_forces(pos, radius, L, pot.get("epsilon", 1.0),
                                    pot.get("cutoff", 1.5))
                if len(pairs):
                    a_ = pos[pairs.j]
                    segs = np.stack([a_, a_ + pairs.d], axis=1)
                    mags = pairs.magnitude
                    fmax[0] = max(fmax[0], float(np.max(mags)))
            chains.set_segments(list(segs))
            chains.set_array(np.asarray(mags, dtype=float))
            chains.set_clim(0.0, fmax[0])
            if im is not None:
                j = int(np.argmin(np.abs(fl["t"].values - t[k])))
                im.set_array(a[j].ravel())
            title.set_text(f"{run.method.upper()}  L = {L}  t = {t[k]:.4g}")

        if kind == "mp4":
            matplotlib.rcParams["animation.ffmpeg_path"] = ff
            writer = animation.FFMpegWriter(fps=fps, codec="libx264",
                                            extra_args=["-pix_fmt", "yuv420p"])
        else:
            writer = animation.PillowWriter(fps=fps)
        out.parent.mkdir(parents=True, exist_ok=True)
        with writer.saving(fig, str(out), dpi=100):
            for n, k in enumerate(frames, 1):
                draw(int(k))
                writer.grab_frame()
                if progress is not None:
                    _bar(n, len(frames), progress)
        plt.close(fig)
    return out


def main(argv=None) -> int:
    """``fpd_fv movie CASE_DIR [--out FILE] [--field vorticity|dissipation] [--format
    auto|mp4|gif] [--fps N] [--every N] [--max-frames N]``; exit 0 done, 1 failed, 2
    bad usage / no run."""
    ap = argparse.ArgumentParser(
        prog="fpd_fv movie",
        description="Animate a run: particles and force chains over the vorticity or "
                    "dissipation field (FPD), from particles.nc and fields.nc.  MP4 "
                    "where ffmpeg is available (pip install imageio-ffmpeg), else GIF.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("case_dir", metavar="CASE_DIR", help="case directory (or its output/)")
    ap.add_argument("--out", type=Path, default=None,
                    help="output file (None: CASE_DIR/output/movie.mp4 or .gif)")
    ap.add_argument("--field", choices=FIELDS, default="vorticity",
                    help="background field of an FPD run")
    ap.add_argument("--format", choices=("auto", "mp4", "gif"), default="auto",
                    help="auto: MP4 where ffmpeg is available, else GIF")
    ap.add_argument("--fps", type=int, default=10, help="frames per second")
    ap.add_argument("--every", type=int, default=1, help="use every n-th particle record")
    ap.add_argument("--max-frames", type=int, default=600, help="at most this many frames")
    args = ap.parse_args(argv)
    try:
        path = make_movie(args.case_dir, args.out, args.field, args.format, args.fps,
                          args.every, args.max_frames)
    except FileNotFoundError as exc:
        print(f"fpd_fv: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - one line for the user
        print(f"fpd_fv: error: movie failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    print(f"-> {path}")
    return 0
