"""The study's divergence law of the drag, fitted per method: ``fpd_fv fit SWEEP_DIR``.

Model (docs/physics.md §5.11, "roughly as a power law")::

    C_D / C_D^(1) = [(Phi_J - Phi) / Phi_J]^(-alpha),   0 <= Phi < Phi_J,

with Phi the realised area fraction of a point.  The fit is weighted least squares on
y = ln(C_D/C_D^(1)) = -alpha ln(1 - Phi/Phi_J), with sigma_y = sigma_r / r the
propagated statistical error of the ratio r (``C_D_ratio_err``), so a point weighs
by its relative error and the steep end does not swamp the rest.  Two variants:

- ``free``: (Phi_J, alpha) per method (per group);
- ``shared``: one Phi_J for all groups, one alpha per group;
- ``fixed`` (``--phi-j``): Phi_J given (a published value), alpha per group alone, a
  linear weighted fit in x = -ln(1 - Phi/Phi_J); points at or above the given Phi_J
  cannot be fitted and are counted (``above_phi_J``).

Phi_J is bounded to (max Phi, 1); ``phi_J_at_bound`` flags a fit that ran into 1
(the data do not show the divergence: too few dense points, or unconverged ones).

Uncertainties: the square roots of the diagonal of (J^T J)^-1 of the weighted
residuals (``*_err``, the statistical errors taken at face value), and the same
scaled by sqrt(chi^2/dof) when that exceeds one (``*_err_scaled``, the Birge ratio:
honest when the model or the errors are off).  Stuck points (no C_D, by the one rule
of :mod:`fpd_fv.analysis.drag`) are never fitted, nor points without a ratio;
points whose probe travelled less than 2 L over the window are fitted but flagged
(``not_converged`` per group, and in the table).  Points that differ only in
``seed`` are first combined into their seed mean with the seed-to-seed error
(:func:`fpd_fv.sweep.collect.seed_means`); a group with a stuck seed is stuck.
``--phi-min`` leaves out the dilute end (docs/physics.md 6.5: RD below Phi ~ 0.5
is unphysical).

``fpd_fv fit SWEEP_DIR`` reads the points from the sweep (as ``fpd_fv collect``),
prints the table and writes ``SWEEP_DIR/fit.json`` and ``SWEEP_DIR/fit.md``.
"""
from __future__ import annotations

import argparse
import csv
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from .errors import EXIT_FAILED, EXIT_OK, EXIT_USAGE, error

__all__ = ["divergence_law", "GroupFit", "SharedFit", "fit_free", "fit_shared", "fit_fixed",
           "points_from_rows", "fit_rows", "fit_main", "yield_bracket", "MODEL"]

MODEL = "C_D/C_D1 = ((phi_J - phi)/phi_J)^(-alpha)"


def divergence_law(phi, phi_J, alpha):
    """[(phi_J - phi)/phi_J]^(-alpha) for phi < phi_J (scalars or arrays)."""
    phi = np.asarray(phi, dtype=float)
    return (1.0 - phi / phi_J) ** (-alpha)


@dataclass
class GroupFit:
    """Free fit of one group: Phi_J, alpha, their errors, chi^2, dof, n, Phi range."""

    group: str
    phi_J: float
    phi_J_err: float
    alpha: float
    alpha_err: float
    chi2: float
    dof: int
    n: int
    phi_min: float
    phi_max: float
    correlation: float
    phi_J_err_scaled: float = math.nan
    alpha_err_scaled: float = math.nan
    phi_J_at_bound: bool = False
    #: points left out because they lie at or above a given (fixed) Phi_J
    above_phi_J: int = 0

    def as_dict(self):
        return asdict(self)


@dataclass
class SharedFit:
    """Joint fit: one Phi_J, alpha per group."""

    phi_J: float
    phi_J_err: float
    alpha: dict[str, float]
    alpha_err: dict[str, float]
    chi2: float
    dof: int
    n: dict[str, int]
    phi_J_err_scaled: float = math.nan
    alpha_err_scaled: dict[str, float] = field(default_factory=dict)
    phi_J_at_bound: bool = False

    def as_dict(self):
        return asdict(self)


def _prep(phi, r, r_err):
    phi, r, r_err = (np.asarray(a, dtype=float) for a in (phi, r, r_err))
    ok = np.isfinite(phi) & np.isfinite(r) & (r > 0) & np.isfinite(r_err) & (r_err > 0)
    return phi[ok], np.log(r[ok]), r_err[ok] / r[ok]


def _solve(resid, x0, lower, upper):
    from scipy.optimize import least_squares

    sol = least_squares(resid, x0, bounds=(lower, upper), method="trf", x_scale="jac",
                        xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=20000)
    J = sol.jac
    try:
        cov = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((len(x0), len(x0)), np.nan)
    chi2 = float(np.sum(sol.fun ** 2))
    return sol.x, cov, chi2


def _phi_J_bounds(phi_max):
    # phi_J must exceed every fitted phi; an area fraction stays below 1
    return phi_max * (1 + 1e-9) + 1e-9, 1.0


#: usable points a group needs to enter the shared fit (:func:`fit_shared`)
SHARED_MIN_POINTS = 2


def fit_free(phi, r, r_err, group="") -> GroupFit:
    """Weighted fit of (Phi_J, alpha) to ratios ``r`` +- ``r_err`` at ``phi``."""
    p, y, s = _prep(phi, r, r_err)
    if len(p) < 3:
        raise ValueError(f"{group or 'group'}: {len(p)} usable points; a free fit needs 3")
    lo, hi = _phi_J_bounds(p.max())

    def resid(x):
        return (-x[1] * np.log1p(-p / x[0]) - y) / s

    best = None
    for j0 in np.linspace(lo + 0.02 * (hi - lo), lo + 0.6 * (hi - lo), 6):
        x, cov, chi2 = _solve(resid, [j0, 2.0], [lo, 0.0], [hi, 50.0])
        if best is None or chi2 < best[2]:
            best = (x, cov, chi2)
    x, cov, chi2 = best
    err = np.sqrt(np.diag(cov))
    dof = len(p) - 2
    scale = math.sqrt(max(1.0, chi2 / dof)) if dof > 0 else math.nan
    corr = float(cov[0, 1] / (err[0] * err[1])) if np.all(err > 0) else math.nan
    return GroupFit(group, float(x[0]), float(err[0]), float(x[1]), float(err[1]), chi2,
                    dof, len(p), float(p.min()), float(p.max()), corr,
                    float(err[0] * scale), float(err[1] * scale), bool(x[0] > hi - 1e-6))


def fit_fixed(phi, r, r_err, phi_J, group="") -> GroupFit:
    """Weighted fit of alpha alone with Phi_J given: y = alpha x, x = -ln(1 - Phi/Phi_J),
    solved in closed form (``phi_J_err`` is 0: not fitted).  Points at or above phi_J
    are left out and counted in ``above_phi_J``."""
    if not (math.isfinite(phi_J) and 0.0 < phi_J < 1.0):
        raise ValueError(f"phi_J must be an area fraction in (0, 1), got {phi_J!r}")
    p, y, s = _prep(phi, r, r_err)
    keep = p < phi_J
    above = int(np.sum(~keep))
    p, y, s = p[keep], y[keep], s[keep]
    if len(p) < 1:
        raise ValueError(f"{group or 'group'}: no usable point below phi_J = {phi_J:g}")
    x = -np.log1p(-p / phi_J)
    w = 1.0 / s ** 2
    sxx = float(np.sum(w * x * x))
    alpha = float(np.sum(w * x * y)) / sxx
    err = 1.0 / math.sqrt(sxx)
    chi2 = float(np.sum(w * (y - alpha * x) ** 2))
    dof = len(p) - 1
    scale = math.sqrt(max(1.0, chi2 / dof)) if dof > 0 else math.nan
    return GroupFit(group, float(phi_J), 0.0, alpha, err, chi2, dof, len(p),
                    float(p.min()), float(p.max()), math.nan, 0.0, err * scale, False,
                    above)


def fit_shared(groups: Mapping[str, tuple]) -> SharedFit:
    """One Phi_J for all groups: ``groups`` maps name -> (phi, r, r_err).  A group with
    fewer than :data:`SHARED_MIN_POINTS` usable points is left out (``n`` lists the
    groups fitted): one point only sets its own alpha, at zero residual, and says
    nothing on Phi_J."""
    data = {g: _prep(*v) for g, v in groups.items()}
    data = {g: v for g, v in data.items() if len(v[0]) >= SHARED_MIN_POINTS}
    names = list(data)
    n = sum(len(v[0]) for v in data.values())
    if n < len(names) + 2:
        raise ValueError(f"{n} usable points for {len(names) + 1} parameters")
    lo, hi = _phi_J_bounds(max(v[0].max() for v in data.values()))

    def resid(x):
        return np.concatenate([(-x[1 + i] * np.log1p(-data[g][0] / x[0]) - data[g][1])
                               / data[g][2] for i, g in enumerate(names)])

    best = None
    for j0 in np.linspace(lo + 0.02 * (hi - lo), lo + 0.6 * (hi - lo), 6):
        x0 = [j0] + [2.0] * len(names)
        x, cov, chi2 = _solve(resid, x0, [lo] + [0.0] * len(names),
                              [hi] + [50.0] * len(names))
        if best is None or chi2 < best[2]:
            best = (x, cov, chi2)
    x, cov, chi2 = best
    err = np.sqrt(np.diag(cov))
    dof = n - len(x)
    scale = math.sqrt(max(1.0, chi2 / dof)) if dof > 0 else math.nan
    return SharedFit(float(x[0]), float(err[0]),
                     {g: float(x[1 + i]) for i, g in enumerate(names)},
                     {g: float(err[1 + i]) for i, g in enumerate(names)},
                     chi2, dof, {g: len(data[g][0]) for g in names},
                     float(err[0] * scale),
                     {g: float(err[1 + i] * scale) for i, g in enumerate(names)},
                     bool(x[0] > hi - 1e-6))


# ----------------------------------------------------------------------------- tables


def _num(v):
    if v is None or v == "":
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def points_from_rows(rows: Iterable[Mapping], by: Sequence[str] = ("method",),
                     where: Mapping[str, str] | None = None,
                     phi_min: Mapping[str, float] | float = 0.0,
                     phi_max: Mapping[str, float] | float = math.inf,
                     with_flags: bool = False):
    """Group collect rows (sweep.csv rows or :func:`fpd_fv.sweep.collect_rows`) into
    name -> (phi, ratio, ratio_err) arrays.  ``by``: the keys naming a group
    ("method", or "method", "L"); ``where``: key -> value filters (compared as
    numbers where both read as numbers, else as text; "128,256" accepts either); ``phi_min``, ``phi_max``: a bound, or method -> bound ("*" for the rest;
    e.g. leave out RD's tunnelling below 0.5, or a box that jams).  Phi is the
    realised area fraction (the requested one where absent).  Stuck points are left
    out.  ``with_flags``: each group also carries a fourth array, converged (bool;
    False where the row says not converged)."""
    where = dict(where or {})
    groups: dict[str, list] = {}
    for r in rows:
        if str(r.get("status", "finished")) != "finished":
            continue
        if not all(_matches(r.get(k), v) for k, v in where.items()):
            continue
        if str(r.get("stuck", "0")) in ("1", "True", "true"):
            continue
        phi = _num(r.get("phi_realised"))
        if not math.isfinite(phi):
            phi = _num(r.get("phi"))
        method = str(r.get("method", ""))
        lo, hi = _bound(phi_min, method, 0.0), _bound(phi_max, method, math.inf)
        if not math.isfinite(phi) or phi < lo or phi > hi:
            continue
        name = "/".join(str(r.get(k)) if k == "method" else f"{k}={r.get(k)}" for k in by)
        conv = str(r.get("converged", "1")) not in ("0", "False", "false")
        groups.setdefault(name, []).append((phi, _num(r.get("C_D_ratio")),
                                            _num(r.get("C_D_ratio_err")), conv))
    n = 4 if with_flags else 3
    return {g: tuple(np.array(c) for c in list(zip(*v))[:n]) for g, v in sorted(groups.items())}


def combine_seeds(rows: Sequence[Mapping], seed_key: str = "seed") -> list[dict]:
    """The rows with every group of points that differ only in ``seed_key`` replaced
    by its seed mean (:func:`fpd_fv.sweep.collect.seed_means`; the error is the
    seed-to-seed standard error).  A group is named by the rows' parameters: every key
    but the measured ones (the sweep table's columns, ``quality_flags``, a study table's
    per-run columns), so two seeds of one point combine whatever their runs measured.
    Rows without ``seed_key`` pass unchanged."""
    rows = [dict(r) for r in rows]
    if not any(seed_key in r for r in rows):
        return rows
    from .sweep.collect import SEED_COLUMNS, TABLE_COLUMNS, seed_means
    from .sweep.study import RELATIVE_COLUMNS

    skip = {"name", "status", "error", "quality_flags", seed_key, *TABLE_COLUMNS,
            *SEED_COLUMNS, *STUDY_MEASURED, *RELATIVE_COLUMNS}
    keys = sorted({k for r in rows for k in r if k not in skip}) + [seed_key]
    fin = [r for r in rows if str(r.get("status", "finished")) == "finished"]
    combined = seed_means(fin, keys, seed_key)
    if not combined:
        return rows
    others = keys[:-1]
    done = {tuple(str(c.get(k)) for k in others) for c in combined}
    out = [r for r in rows if tuple(str(r.get(k)) for k in others) not in done]
    for c in combined:
        c = dict(c, status="finished")
        c["name"] = "seed mean"
        out.append(c)
    return out


def yield_bracket(rows, F_key: str = "F", stuck_key: str = "stuck",
                  state_key: str | None = None):
    """The yield force bracket of a force scan at fixed Phi (physics.md 5.10):
    (F_stuck, F_moving), F_stuck the largest F at which every run (seed) is stuck and
    F_moving the smallest F above it at which every run moves; F_moving is the smallest
    all-moving F where no F is stuck.  None where there is no such F.  A scan in which
    the probe moves below the largest stuck F (a creeping packing, physics.md 5.10) is
    bracketed above the arrest: the bracket is never inverted.

    ``state_key`` (e.g. "state"): judge by the motion relative to the packing
    (physics.md 5.13) instead of the lab-frame ``stuck_key``: stuck is state "stuck",
    moving is state "flowing" (a creeping run is neither); runs without a state are
    left out."""
    by_F = {}
    for r in rows:
        if state_key is not None:
            st = r.get(state_key)
            if st not in ("stuck", "creep", "flowing"):
                continue
            by_F.setdefault(float(r[F_key]), []).append(st)
            continue
        st = r[stuck_key]
        st = str(st).strip().lower() in ("true", "1") if not isinstance(st, bool) else st
        by_F.setdefault(float(r[F_key]), []).append("stuck" if st else "flowing")
    stuck = [F for F, st in by_F.items() if all(x == "stuck" for x in st)]
    low = max(stuck) if stuck else None
    moving = [F for F, st in by_F.items() if all(x == "flowing" for x in st)
              and (low is None or F > low)]
    return low, (min(moving) if moving else None)


#: the per-run columns of a study table (docs/data/drag_vs_phi.csv): measured, so they do
#: not name a point (t_end too: the seeds of one point may have run for different times)
STUDY_MEASURED = ("N", "travel_L", "dV_over_V", "t_end", "steps", "dt_max", "wall_s")


def study_table_rows(rows: Iterable[Mapping]) -> list[dict]:
    """Rows of a study table (:data:`fpd_fv.sweep.STUDY_COLUMNS`; phi is the realised
    area fraction, booleans true/false) as fit rows: phi_realised, C_D_ratio_err =
    C_D_err / C_D1, stuck and converged as 1/0, status finished."""
    out = []
    for r in rows:
        r = dict(r)
        for k in ("stuck", "converged"):
            v = str(r.get(k, "")).strip().lower()
            r[k] = 1 if v in ("true", "1") else 0 if v in ("false", "0") else None
        r["phi_realised"] = r.get("phi")
        err, c1 = _num(r.get("C_D_err")), _num(r.get("C_D1"))
        r["C_D_ratio_err"] = err / c1 if math.isfinite(err) and c1 > 0 else None
        r.setdefault("status", "finished")
        out.append(r)
    return out


def _bound(b, method, default):
    if isinstance(b, (int, float)):
        return float(b)
    return float(b.get(method, b.get("*", default)))


def _matches(a, want) -> bool:
    """Whether the row value ``a`` equals one of the comma-separated values of
    ``want`` (a --where filter: ``L=128,256``)."""
    return any(_same_text(a, w.strip()) for w in str(want).split(","))


def _same_text(a, b):
    if a is None:
        return False
    try:
        return math.isclose(float(a), float(b), rel_tol=1e-12)
    except (TypeError, ValueError):
        return str(a) == str(b)


def fit_rows(rows, by=("method",), where=None, phi_min=0.0, mode="both",
             phi_max=math.inf, phi_J=None) -> dict:
    """Both fits (``mode`` "free", "shared" or "both") of the grouped rows; returns a
    JSON-ready dict with the model, the selection, the free fits per group and the
    shared fit, and a "skipped" note for each group that could not be fitted.  With
    ``phi_J`` given, also the fit of alpha alone at that Phi_J per group ("fixed")."""
    rows = combine_seeds(rows)
    flagged = points_from_rows(rows, by, where, phi_min, phi_max, with_flags=True)
    groups = {g: v[:3] for g, v in flagged.items()}
    out = {"model": MODEL, "fit_of": "ln(C_D/C_D1), weights 1/(C_D_ratio_err/C_D_ratio)^2",
           "groups": {g: {"phi": v[0].tolist(), "ratio": v[1].tolist(),
                          "ratio_err": v[2].tolist(), "converged": v[3].tolist()}
                      for g, v in flagged.items()},
           "not_converged": {g: int(np.sum(~v[3])) for g, v in flagged.items()},
           "selection": {"by": list(by), "where": dict(where or {}),
                         "phi_min": phi_min,
                         "phi_max": None if phi_max == math.inf else phi_max,
                         "phi_J_fixed": phi_J},
           "free": {}, "skipped": {}}
    if phi_J is not None:
        out["fixed"] = {}
        for g, v in groups.items():
            try:
                out["fixed"][g] = fit_fixed(*v, phi_J, group=g).as_dict()
            except ValueError as exc:
                out["skipped"][f"{g} (fixed)"] = str(exc)
    if mode in ("free", "both"):
        for g, v in groups.items():
            try:
                out["free"][g] = fit_free(*v, group=g).as_dict()
            except ValueError as exc:
                out["skipped"][g] = str(exc)
    if mode in ("shared", "both") and len(groups) >= 1:
        try:
            out["shared"] = fit_shared(groups).as_dict()
            for g in groups:
                if g not in out["shared"]["n"]:
                    out["skipped"][f"{g} (shared)"] = (
                        f"fewer than {SHARED_MIN_POINTS} usable points: a group needs "
                        f"{SHARED_MIN_POINTS} to bear on the shared Phi_J")
        except ValueError as exc:
            out["skipped"]["shared"] = str(exc)
    return out


def format_fit(res: dict) -> str:
    """A markdown table of :func:`fit_rows`' result."""
    lines = [f"Model: {res['model']} (weighted fit of {res['fit_of']}).", "",
             "| group | fit | Φ_J | α | χ²/dof | points | not converged | Φ range |",
             "|---|---|---|---|---|---|---|---|"]
    nc = res.get("not_converged", {})
    for g, f in res.get("free", {}).items():
        flag = " (at bound)" if f.get("phi_J_at_bound") else ""
        lines.append(f"| {g} | free | {f['phi_J']:.4f} ± {f['phi_J_err_scaled']:.2g}{flag} | "
                     f"{f['alpha']:.3f} ± {f['alpha_err_scaled']:.2g} | "
                     f"{f['chi2']:.3g}/{f['dof']} | {f['n']} | {nc.get(g, 0)} | "
                     f"{f['phi_min']:.3f}–{f['phi_max']:.3f} |")
    sh = res.get("shared")
    if sh:
        for g in sh["alpha"]:
            flag = " (at bound)" if sh.get("phi_J_at_bound") else ""
            lines.append(f"| {g} | shared Φ_J | {sh['phi_J']:.4f} ± "
                         f"{sh['phi_J_err_scaled']:.2g}{flag} | {sh['alpha'][g]:.3f} ± "
                         f"{sh['alpha_err_scaled'][g]:.2g} | {sh['chi2']:.3g}/{sh['dof']} "
                         f"| {sh['n'][g]} | {nc.get(g, 0)} | |")
    for g, f in res.get("fixed", {}).items():
        above = f" ({f['above_phi_J']} above Φ_J left out)" if f.get("above_phi_J") else ""
        lines.append(f"| {g} | Φ_J fixed | {f['phi_J']:.4f} (given) | "
                     f"{f['alpha']:.3f} ± {f['alpha_err_scaled']:.2g} | "
                     f"{f['chi2']:.3g}/{f['dof']} | {f['n']}{above} | {nc.get(g, 0)} | "
                     f"{f['phi_min']:.3f}–{f['phi_max']:.3f} |")
    for g, why in res.get("skipped", {}).items():
        lines.append(f"| {g} | not fitted: {why} | | | | | | |")
    lines += ["", "Errors: statistical, scaled by sqrt(χ²/dof) where that exceeds 1.  "
              "Stuck points are not fitted; not converged: points whose probe travelled "
              "less than 2 L over the window (fitted, but read them with care)."]
    return "\n".join(lines) + "\n"


def _read_rows(path: Path) -> list[dict]:
    """Rows of a sweep directory, a sweep.csv or a study table (drag_vs_phi.csv)."""
    if path.is_dir():
        from .sweep import collect_rows, load_sweep

        return collect_rows(load_sweep(path))
    from .sweep.study import STUDY_COLUMNS

    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    if tuple(reader.fieldnames or ()) == STUDY_COLUMNS:
        return study_table_rows(rows)
    return rows


def fit_main(argv: list[str]) -> int:
    """``fpd_fv fit SWEEP_DIR|sweep.csv|drag_vs_phi.csv [--by KEY ...] [--where KEY=VALUE ...]
    [--phi-min [METHOD=]PHI ...] [--phi-max [METHOD=]PHI ...]
    [--mode free|shared|both] [--phi-j PHI_J] [--out PATH]``."""
    from .files import write_json_atomic

    ap = argparse.ArgumentParser(
        prog="fpd_fv fit",
        description=f"Fit {MODEL} per method (Phi_J free per method, and shared), "
                    "weighted by the statistical errors; writes fit.json and fit.md.")
    ap.add_argument("source", metavar="SWEEP_DIR",
                    help="a sweep directory, its sweep.csv, or a study table "
                         "(docs/data/drag_vs_phi.csv: one row per run)")
    ap.add_argument("--by", nargs="+", default=["method"],
                    help="keys that name a group (default: method)")
    ap.add_argument("--where", nargs="+", default=[], metavar="KEY=VALUE",
                    help="use only the points with these values (e.g. F=0.5 L=64; "
                         "L=128,256 takes either)")
    ap.add_argument("--phi-min", nargs="+", default=[], metavar="[METHOD=]PHI",
                    help="leave out points below PHI (for METHOD only, e.g. rd=0.5)")
    ap.add_argument("--phi-max", nargs="+", default=[], metavar="[METHOD=]PHI",
                    help="leave out points above PHI (e.g. 0.7: a box that jams)")
    ap.add_argument("--mode", choices=("free", "shared", "both"), default="both",
                    help="free: Phi_J and alpha fitted per group; shared: one Phi_J for "
                         "all groups, alpha per group; both: the two fits (default both)")
    ap.add_argument("--phi-j", type=float, default=None, metavar="PHI_J",
                    help="also fit alpha alone per group with Phi_J fixed to PHI_J "
                         "(a published value, e.g. 0.73)")
    ap.add_argument("--out", type=Path, default=None,
                    help="result file (default SWEEP_DIR/fit.json)")
    args = ap.parse_args(argv)
    src = Path(args.source)
    try:
        where = dict(w.split("=", 1) for w in args.where)
        pm: dict[str, float] = {}
        px: dict[str, float] = {}
        for bounds, given in ((pm, args.phi_min), (px, args.phi_max)):
            for s in given:
                m, _, v = s.rpartition("=")
                bounds[m or "*"] = float(v)
    except ValueError:
        error("--where takes KEY=VALUE, --phi-min and --phi-max [METHOD=]PHI")
        return EXIT_USAGE
    if not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in (*pm.values(), *px.values())):
        error("--phi-min, --phi-max: PHI must be a finite area fraction in [0, 1]")
        return EXIT_USAGE
    if args.phi_j is not None and not (math.isfinite(args.phi_j) and 0.0 < args.phi_j < 1.0):
        error(f"--phi-j {args.phi_j:g}: Phi_J must be an area fraction in (0, 1)")
        return EXIT_USAGE
    if args.out is not None and not args.out.parent.is_dir():
        error(f"--out {args.out}: the folder {args.out.parent} does not exist")
        return EXIT_USAGE
    if not src.exists():
        error(f"{src}: no such sweep directory or file")
        return EXIT_USAGE
    try:
        rows = _read_rows(src)
    except Exception as exc:  # noqa: BLE001 - SweepError, a bad CSV
        error(" ".join(str(exc).split()) or type(exc).__name__)
        return EXIT_USAGE
    res = fit_rows(rows, args.by, where, pm or 0.0, args.mode, phi_max=px or math.inf,
                   phi_J=args.phi_j)
    base = src if src.is_dir() else src.parent
    out = args.out or base / "fit.json"
    write_json_atomic(out, res)
    text = format_fit(res)
    (out.with_suffix(".md")).write_text(text, encoding="utf-8")
    print(text, end="")
    print(f"fit -> {out}")
    return EXIT_OK if res["free"] or res.get("shared") else EXIT_FAILED
