"""What the figure scripts under scripts/ share: their options, box sizes, run lengths,
and running and collecting their sweep."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .collect import collect, collect_rows
from .execute import run_sweep
from .spec import load_sweep

__all__ = ["study_arguments", "only_sizes", "travel_t_end", "study_out", "run_study_sweep"]


def study_arguments(parser: argparse.ArgumentParser, default_out: str,
                    sizes: bool = False) -> None:
    """The options every study script shares: --quick, --out, --workers,
    --scheduler, --plot-only, --docs; and --L where the script has a list of box
    sizes (``sizes``; see :func:`only_sizes`)."""
    parser.add_argument("--quick", action="store_true",
                        help="the quick mode (minutes): fewer, shorter runs")
    parser.add_argument("--out", type=Path, default=None,
                        help=f"results directory (default {default_out}[-quick])")
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None,
                   help="LocalCluster worker processes (default: one per core)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the points on the dask scheduler at ADDRESS")
    parser.add_argument("--plot-only", action="store_true",
                        help="run nothing: collect what is finished and plot it")
    parser.add_argument("--docs", type=Path, default=None, metavar="DIR",
                        help="also write a small PNG of the figure into DIR "
                             "(docs/figures for docs/results.md)")
    parser.add_argument("--reuse", action="append", default=[], metavar="SWEEP_DIR",
                        help="copy finished points of the same case from another sweep "
                             "(e.g. results/fig2_drag_vs_phi/sweep) instead of running "
                             "them")
    if sizes:
        parser.add_argument("--L", type=int, nargs="+", default=None, metavar="L",
                            help="run only these box sizes of the mode's list (the "
                                 "others are left as they are; rerun without --L to add "
                                 "them)")


def only_sizes(sizes: list[int], args) -> list[int]:
    """The mode's box sizes ``sizes`` restricted to ``args.L`` (all when it is None);
    a size that is not in the mode's list is an error (exit status 2)."""
    if not getattr(args, "L", None):
        return list(sizes)
    bad = sorted(set(args.L) - set(sizes))
    if bad:
        print(f"error: --L {' '.join(map(str, bad))}: not in this mode's box sizes "
              f"{sizes}", file=sys.stderr)
        raise SystemExit(2)
    return [L for L in sizes if L in args.L]


def travel_t_end(travel, L, F, ratio, t_min=0.0, t_max=math.inf, a_probe=8.96, xi=1.0,
                 digits=-2):
    """t_end [tau] for a probe travel of ``travel`` box lengths at a guessed drag.

    V = F_eff / (C_D^(1)(L) * ratio), with F_eff = (Omega'/Omega) F from the probe's
    shape factors and C_D^(1) from the calibration table; rounded to ``digits`` and
    clamped to [t_min, t_max].  Only used to size study runs.
    """
    from ..friction import friction
    from ..profile import shape_factors

    om, om2 = shape_factors(a_probe, xi)
    V = om2 / om * F / (friction(L, a_probe, xi)[0] * float(ratio))
    return float(min(t_max, max(t_min, round(travel * L / V, digits))))


def study_out(args, default_out: str) -> Path:
    return args.out or Path(default_out + ("-quick" if args.quick else ""))


def run_study_sweep(sweep_dir, args) -> list[dict]:
    """Run (unless --plot-only) and collect a study's sweep; returns collect_rows."""
    if not args.plot_only:
        run_sweep(sweep_dir, scheduler=args.scheduler, n_workers=args.workers,
                  reuse=getattr(args, "reuse", None))
    sweep = load_sweep(sweep_dir)
    collect(sweep)
    return collect_rows(sweep)
