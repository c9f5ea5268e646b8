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

__all__ = ["study_arguments", "only_sizes", "only_phis", "only_forces", "DRAG_GUESS", "STUDY_PHIS",
           "NEAR_JAMMING_PHIS",
           "guessed_ratio",
           "travel_t_end", "study_out", "run_study_sweep", "finished_points",
           "STUDY_COLUMNS", "FORCE_COLUMNS", "study_rows", "read_study_csv",
           "merge_study_csv", "superseding_rows", "RELATIVE_COLUMNS", "write_study_csv"]


def drag_guesses() -> dict[str, tuple[float, float]]:
    """The divergence law (Phi_J, alpha) per method used only to size study runs: each
    method's ``MethodSpec.drag_guess`` (the seed-mean fits of the L = 64 sweep with
    three seeds, docs/data/fit_phi_L64_3seeds.json).  A better guess only changes run
    lengths."""
    from ..methods import specs

    return {s.name: s.drag_guess for s in specs() if s.drag_guess is not None}


def __getattr__(name):
    if name == "DRAG_GUESS":  # drag_guesses() of the methods registered now
        return drag_guesses()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

#: the area fractions the study requests (scripts/fig2_drag_vs_phi.py; the realised ones
#: differ by up to about 0.01 because N is an integer)
STUDY_PHIS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.55, 0.6, 0.625, 0.65, 0.675, 0.7)
#: area fractions beyond the study's, nearest jamming, that the Phi scan runs only when
#: asked (``--phi 0.71 0.72``): the shape of the divergence where it is steepest
NEAR_JAMMING_PHIS = (0.71, 0.72)


def guessed_ratio(method: str, phi: float) -> float:
    """C_D / C_D^(1) that the method's drag guess (:func:`drag_guesses`) predicts at area
    fraction ``phi`` (>= 1); at or beyond the guessed Phi_J, the value at 0.98 Phi_J
    (the run is capped anyway); 1 for a method without a guess."""
    guess = drag_guesses().get(method)
    if guess is None:
        return 1.0
    phi_J, alpha = guess
    return max(1.0, (1.0 - min(float(phi), 0.98 * phi_J) / phi_J) ** (-alpha))


def study_arguments(parser: argparse.ArgumentParser, default_out: str,
                    sizes: bool = False, phis: bool = False) -> None:
    """The options every study script shares: --quick, --out, --workers,
    --scheduler, --plot-only, --docs, --data, --reuse; --L where the script has a list of box
    sizes (``sizes``; see :func:`only_sizes`) and --phi where it has a list of area
    fractions (``phis``; see :func:`only_phis`)."""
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
    parser.add_argument("--data", type=Path, default=None, metavar="DIR",
                        help="also merge the script's data tables into DIR (docs/data "
                             "for docs/results.md: drag_vs_phi.csv, drag_vs_F.csv, "
                             "flow_curve.csv)")
    parser.add_argument("--reuse", action="append", default=[], metavar="SWEEP_DIR",
                        help="copy finished points of the same case from another sweep "
                             "(e.g. results/fig2_drag_vs_phi/sweep) instead of running "
                             "them")
    if sizes:
        parser.add_argument("--L", type=int, nargs="+", default=None, metavar="L",
                            help="run only these box sizes of the mode's list (the "
                                 "others are left as they are; rerun without --L to add "
                                 "them)")
    if phis:
        parser.add_argument("--phi", type=float, nargs="+", default=None, metavar="PHI",
                            help="run only these area fractions of the mode's list (the "
                                 "others are left as they are: a sweep in parts)")


def _only(values, want, flag: str, what: str) -> list[float]:
    """``values`` restricted to those close to one of ``want`` (all when it is empty);
    a wanted value that is not among them is an error (exit status 2) naming ``flag``
    and the mode's ``what``."""
    if not want:
        return list(values)
    bad = [x for x in want if not any(math.isclose(x, v, abs_tol=1e-9) for v in values)]
    if bad:
        print(f"error: {flag} {' '.join(f'{x:g}' for x in bad)}: not in this mode's "
              f"{what} {[float(v) for v in values]}", file=sys.stderr)
        raise SystemExit(2)
    return [v for v in values if any(math.isclose(x, v, abs_tol=1e-9) for x in want)]


def only_phis(phis: list[float], args) -> list[float]:
    """The mode's area fractions ``phis`` restricted to ``args.phi`` (all when it is
    None); a value that is not in the mode's list is an error (exit status 2)."""
    return _only(phis, getattr(args, "phi", None), "--phi", "area fractions")


def only_forces(forces: list[float], args) -> list[float]:
    """The mode's drive forces ``forces`` restricted to ``args.F`` (all when it is
    None); a value that is not in the mode's list is an error (exit status 2)."""
    return _only(forces, getattr(args, "F", None), "--F", "forces")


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


def travel_t_end(travel, L, F=None, ratio=None, t_min=0.0, t_max=math.inf, a_probe=8.96,
                 xi=1.0, digits=-2, skip=None, V=None):
    """t_end [tau] for a probe travel of ``travel`` box lengths over the averaging
    window: the run lasts for ``skip`` + ``travel`` box lengths at the probe speed V,
    ``skip`` the travel the window leaves out (default
    :data:`fpd_fv.analysis.drag.WINDOW_TRAVEL`, the ``[run] window_travel`` default).
    The one run-length rule of the study scripts.

    V: the prescribed probe velocity (``[drive] mode = "velocity"``), or, given the
    force ``F`` and a guessed ``ratio`` C_D / C_D^(1), V = F_eff / (C_D^(1)(L) ratio)
    with F_eff = (Omega'/Omega) F from the probe's shape factors and C_D^(1) from the
    calibration table; rounded to ``digits`` and clamped to [t_min, t_max].  Only used
    to size study runs.
    """
    from ..analysis.drag import WINDOW_TRAVEL

    skip = WINDOW_TRAVEL if skip is None else float(skip)
    if V is None:
        from ..friction import friction
        from ..profile import shape_factors

        om, om2 = shape_factors(a_probe, xi)
        V = om2 / om * F / (friction(L, a_probe, xi)[0] * float(ratio))
    return float(min(t_max, max(t_min, round((skip + travel) * L / V, digits))))


def finished_points(sweep_dir, Ls=None, phis=None, methods=None) -> list:
    """(point directory, its sweep parameters) of the finished points of the sweep in
    ``sweep_dir`` that match the filters (box sizes, requested area fractions within
    1e-9, methods; None: all), for tools that read finished runs."""
    from .points import point_status

    sweep_dir = Path(sweep_dir)
    sweep = load_sweep(sweep_dir)
    out = []
    for p in sweep.points:
        c = p.case
        if Ls and int(c.system.L) not in Ls:
            continue
        if methods and c.method not in methods:
            continue
        if phis and not any(math.isclose(float(c.system.phi), x, abs_tol=1e-9)
                            for x in phis):
            continue
        if point_status(p.dir(sweep_dir)) != "finished":
            continue
        out.append((p.dir(sweep_dir), {**p.coords, **p.extra}))
    return out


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


#: the frame and relative-motion columns of the study tables (docs/physics.md 5.1,
#: 5.13): C_D_rest, C_D_rest_err (the study's frame), C_D_ratio_stokes (C_D over the
#: Stokes-limit C_D^(1)), V_rel_mean, V_rel_err, C_D_rel, C_D_rel_err, relative_travel
#: [a_p], state, and C_D_rel_source: "host records" (probe.nc) or "friction balance"
#: (RD rows of earlier runs, V_rel/V_p = (C_blk - C_D)/(C_blk - zeta_0))
RELATIVE_COLUMNS = ("C_D_rest", "C_D_rest_err", "C_D_ratio_stokes", "V_rel_mean",
                    "V_rel_err", "C_D_rel", "C_D_rel_err", "relative_travel", "state",
                    "C_D_rel_source")
#: the columns of the study's data tables (docs/data/drag_vs_phi.csv, drag_vs_F.csv):
#: one row per run; phi is the realised area fraction, travel_L the probe travel over
#: the averaging window in box lengths, dt_max the case's largest time step, booleans
#: written true/false, a missing value (a stuck probe's C_D) empty
STUDY_COLUMNS = ("method", "L", "phi", "seed", "N", "F", "C_D", "C_D_err", "C_D1",
                 "C_D_ratio", "travel_L", "stuck", "converged", "dV_over_V", "t_end",
                 "steps", "dt_max", "wall_s", *RELATIVE_COLUMNS)
#: the columns that name a run in a study table (a rerun replaces its row; the
#: realised phi is a function of L and the requested phi)
STUDY_KEY = ("method", "L", "phi", "seed", "F")
#: the columns of the study's force tables (docs/data/drag_vs_phi_forces.csv,
#: drag_vs_F_forces.csv), one row per run of the table of the same name without
#: ``_forces``: the run's key, the force decomposition on the probe over the averaging
#: window divided by F_eff (fluid, solid and total = fluid + solid: <F_x>, <|F_x|>,
#: <|F|>; docs/physics.md 5.8) and the relative change of the drag between the window's
#: halves (``steady_drift``)
FORCE_COLUMNS = STUDY_KEY + tuple(f"{part}_force_{what}"
                                  for part in ("fluid", "solid", "total")
                                  for what in ("x_mean", "abs_x_mean", "abs_mean")
                                  ) + ("steady_drift",)


def study_rows(sweep_dir) -> list[dict]:
    """One row per finished force-driven point of the sweep in ``sweep_dir``, from each
    point's summary.json and case.toml (points at prescribed velocity belong to the
    flow curve, scripts/flow_curve.py): the :data:`STUDY_COLUMNS` and the
    :data:`FORCE_COLUMNS` (a summary without a force key gives None)."""
    import json

    from ..config import load_case
    from .points import OUTPUT_DIR, SUMMARY_FILE

    sweep = load_sweep(sweep_dir)
    rows = []
    for p in sweep.points:
        d = p.dir(sweep.dir)
        f = d / OUTPUT_DIR / SUMMARY_FILE
        if not f.is_file():
            continue
        s = json.loads(f.read_text(encoding="utf-8"))
        if s.get("drive_mode", "force") != "force":
            continue
        case = load_case(d)
        rows.append({
            "method": s["method"], "L": int(s["L"]), "phi": float(s["phi"]),
            "seed": int(case.system.seed), "N": int(s["N"]), "F": float(s["F"]),
            "C_D": s.get("C_D"), "C_D_err": s.get("C_D_err"), "C_D1": s.get("C_D1"),
            "C_D_ratio": s.get("C_D_ratio"), "travel_L": s.get("probe_travel"),
            "stuck": bool(s.get("stuck")), "converged": bool(s.get("converged")),
            "dV_over_V": s.get("dV_over_V"), "t_end": float(s["t_end"]),
            "steps": int(s["steps"]), "dt_max": float(case.run.dt_max),
            "wall_s": float(s["wall_seconds"]),
            **{c: s.get(c) for c in RELATIVE_COLUMNS},
            "C_D_rel_source": "host records" if s.get("state") else None,
            **{c: s.get(c) for c in FORCE_COLUMNS if c not in STUDY_KEY}})
    return rows


def _cell(v):
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):  # a numpy scalar
        v = v.item()
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _parse(col, text):
    if text == "":
        return None
    if col in ("stuck", "converged"):
        return text == "true"
    if col in ("method", "state", "C_D_rel_source"):
        return text
    if col in ("L", "seed", "N", "steps"):
        return int(text)
    return float(text)


def read_study_csv(path) -> list[dict]:
    """The rows of a study table (typed; missing values None)."""
    import csv

    with open(path, newline="", encoding="utf-8") as fh:
        r = csv.DictReader(fh)
        return [{c: _parse(c, row.get(c, "")) for c in r.fieldnames} for row in r]


def _study_key(r):
    return (r["method"], r["L"], round(r["phi"], 6), r["seed"], round(r["F"], 9))


def superseding_rows(path, rows) -> list[dict]:
    """The rows of ``rows`` that the study table at ``path`` (with a t_end column)
    lacks, or whose run of the same case and seed went further in time than the
    table's: another script's runs of a case fill in what the table lacks and supersede
    a shorter run (such as their own earlier, shorter rows), never a longer one.  Merge
    them with ``replace=True`` into the table and its force table alike."""
    path = Path(path)
    old = {_study_key(r): r for r in (read_study_csv(path) if path.is_file() else [])}
    return [r for r in rows if _study_key(r) not in old
            or (r.get("t_end") or 0.0) > (old[_study_key(r)].get("t_end") or 0.0)]


def _sorted_rows(rows):
    return sorted(rows, key=lambda r: (r["method"], r["L"], r["F"], r["phi"], r["seed"]))


def write_study_csv(path, rows, columns=STUDY_COLUMNS) -> int:
    """Write ``rows`` as the study table at ``path`` with exactly ``columns`` (a
    column a row lacks is empty), sorted as :func:`merge_study_csv` sorts; atomic.
    For rewriting a table whose columns change (scripts/reread_study_tables.py).
    Returns the number of rows."""
    from ..files import write_text_atomic

    out = _sorted_rows(rows)
    lines = [",".join(columns)] + [",".join(_cell(r.get(c)) for c in columns) for r in out]
    write_text_atomic(Path(path), "\n".join(lines) + "\n")
    return len(out)


def merge_study_csv(path, rows, columns=STUDY_COLUMNS, replace: bool = True) -> int:
    """Merge ``rows`` (:func:`study_rows`) into the study table at ``path`` with the
    given ``columns`` (:data:`STUDY_COLUMNS`, or :data:`FORCE_COLUMNS` for the force
    table): a row of the same run (:data:`STUDY_KEY`) is replaced (``replace``) or kept
    (``replace=False``: the rows only fill in runs the table lacks; see also
    :func:`superseding_rows`), others are kept; sorted by method, L, F, phi, seed;
    written atomically.  Returns the number of rows in the table."""
    from ..files import write_text_atomic

    path = Path(path)
    old = read_study_csv(path) if path.is_file() else []
    merged = {_study_key(r): r for r in old}
    merged.update({_study_key(r): r for r in rows if replace or _study_key(r) not in merged})
    out = _sorted_rows(merged.values())
    if old and set(old[0]) != set(columns):
        raise ValueError(f"{path}: its columns are not the ones given "
                         f"({', '.join(columns[:6])}, ...)")
    lines = [",".join(columns)]
    lines += [",".join(_cell(r.get(c)) for c in columns) for r in out]
    write_text_atomic(path, "\n".join(lines) + "\n")
    return len(out)
