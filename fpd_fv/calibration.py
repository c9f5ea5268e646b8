"""Single-particle drag table: the RD friction zeta_i = C_D^(1)(L, a_i) (SPEC sections 4, 6).

RD gives every particle a constant Stokes friction zeta_i.  SPEC section 4 fixes it as the
drag coefficient that this project's own FPD gives for one particle of radius a_i alone
in a periodic L x L box at F = 0.5,

    C_D^(1)(L, a) = F_eff / V_mean,   F_eff = (Omega'/Omega) F,

so that a lone particle moves identically in both methods (terminal velocity F_eff/zeta).
The computed values live with their provenance in ``fpd_fv/data/calibration.json``
(written by ``python -m fpd_fv calibrate``).  For a box that is not in the table the value
is extrapolated with the Hasimoto / Sangani-Acrivos law (SPEC section 6), c = pi a_h^2/L^2,

    C_hyd(L) = 4 pi eta_s / (ln(L/a_h) - 1.3105 + c - 0.887 c^2 + 2.038 c^3),

with one effective hydrodynamic radius a_h fitted to the computed sizes of that radius.
The law is for the total force F over V, the *hydrodynamic* drag C_hyd = F / V =
C_D^(1) Omega/Omega'; the factor Omega'/Omega of the smooth profile does not depend on L,
so the fit is made on C_D^(1) Omega/Omega' and the result multiplied back:

    zeta(L) = C_hyd(L; a_h) Omega'/Omega.

Table format (JSON)::

    {"description": ..., "entries": [
        {"L": 64, "species": "A", "radius": 8.96, "xi": 1.0, "eta_p": 50.0,
         "eta_s": 1.0, "rho": 1.0, "F": 0.5, "C_D1": ..., "C_D1_err": ...,
         "provenance": {"fpd_fv": version, "commit": ..., "scheme": ...,
                        "dt_policy": {...}, "t_end": ..., "transient": ..., "steps": ...,
                        "date": ..., "steady_drift": ...}}, ...]}

An entry applies to a case when L, the radius and the fluid parameters (xi, eta_p, eta_s,
rho) match.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import subprocess
from pathlib import Path

from .cli import EXIT_FAILED, EXIT_OK, EXIT_USAGE, error, subcommand, write_json_atomic

#: the packaged table
TABLE_PATH = Path(__file__).resolve().parent / "data" / "calibration.json"

#: Hasimoto's constant (SPEC section 6) and the Sangani-Acrivos coefficients
HASIMOTO_LAMBDA = 1.3105
SA_C2, SA_C3 = -0.887, 2.038

#: the drag force of the calibration runs (SPEC section 4)
CALIBRATION_F = 0.5

_MATCH = 1e-9  # relative tolerance on radius and fluid parameters

_DESCRIPTION = ("Single-particle FPD drag C_D1 = F_eff/V_mean of one particle alone in a "
                "periodic L x L box at F = 0.5 (SPEC section 4): the RD friction. "
                "Written by `python -m fpd_fv calibrate`; see fpd_fv/calibration.py.")


# ----------------------------------------------------------------------------- the law


def hasimoto_drag(L, a_h, eta_s=1.0):
    """Hasimoto / Sangani-Acrivos drag per length of a cylinder of radius ``a_h`` in a
    periodic L x L box: 4 pi eta_s / (ln(L/a_h) - 1.3105 + c - 0.887 c^2 + 2.038 c^3),
    c = pi a_h^2 / L^2 (SPEC section 6).  Works on scalars or numpy arrays."""
    import numpy as np

    L = np.asarray(L, dtype=float)
    c = np.pi * a_h * a_h / (L * L)
    den = np.log(L / a_h) - HASIMOTO_LAMBDA + c + SA_C2 * c * c + SA_C3 * c ** 3
    out = 4.0 * np.pi * eta_s / den
    return float(out) if out.ndim == 0 else out


def fit_hydrodynamic_radius(Ls, C_hyd, a0, eta_s=1.0):
    """Effective radius a_h [lattice units] that fits hasimoto_drag(L, a_h) to the
    hydrodynamic drags ``C_hyd`` at box sizes ``Ls`` (least squares in relative terms;
    exact for one point).  ``a0`` is the starting guess (the nominal radius)."""
    import numpy as np
    from scipy.optimize import least_squares

    Ls = np.asarray(Ls, dtype=float)
    C = np.asarray(C_hyd, dtype=float)
    hi = 0.45 * float(Ls.min())  # keep c well inside the law's range

    def res(p):
        return hasimoto_drag(Ls, p[0], eta_s) / C - 1.0

    x0 = min(max(a0, 0.05 * a0), 0.99 * hi)
    sol = least_squares(res, [x0], bounds=([1e-3 * a0], [hi]), xtol=1e-15, ftol=1e-15,
                        gtol=1e-15)
    return float(sol.x[0])


# ----------------------------------------------------------------------------- the table


def load_table(path=None):
    """The table as a dict with key "entries" (a missing file is an empty table)."""
    path = TABLE_PATH if path is None else Path(path)
    if not path.exists():
        return {"description": _DESCRIPTION, "entries": []}
    with open(path, encoding="utf-8") as f:
        table = json.load(f)
    table.setdefault("entries", [])
    return table


def _same(x, y):
    return abs(float(x) - float(y)) <= _MATCH * max(1.0, abs(float(y)))


def _key(e):
    return (int(e["L"]), float(e["radius"]), float(e.get("xi", 1.0)),
            float(e.get("eta_p", 50.0)), float(e.get("eta_s", 1.0)), float(e.get("rho", 1.0)))


def _applies(e, radius, xi, eta_p, eta_s, rho):
    return (_same(e["radius"], radius) and _same(e.get("xi", 1.0), xi)
            and _same(e.get("eta_p", 50.0), eta_p) and _same(e.get("eta_s", 1.0), eta_s)
            and _same(e.get("rho", 1.0), rho))


def merge(table, entries):
    """Add ``entries`` to ``table`` (in place), replacing those with the same L, radius
    and fluid; entries sorted by radius (largest first), then L.  Returns the table."""
    new = {_key(e): e for e in table.get("entries", [])}
    for e in entries:
        new[_key(e)] = e
    table["entries"] = sorted(new.values(), key=lambda e: (-e["radius"], e["L"]))
    table.setdefault("description", _DESCRIPTION)
    return table


def save_table(table, path=None):
    path = TABLE_PATH if path is None else Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_json_atomic(path, table)


def friction(L, radius, xi=1.0, table=None, *, eta_p=50.0, eta_s=1.0, rho=1.0):
    """RD friction zeta = C_D^(1)(L, radius) and a line saying where it comes from.

    Parameters
    ----------
    L : box side [lattice units]
    radius : particle radius a [lattice units]
    xi, eta_p, eta_s, rho : fluid of the calibration (an entry must match them)
    table : a table dict, a path, or None for the packaged table

    Returns ``(zeta, info)``: ``info`` is "computed" for a table entry, or
    "extrapolated (fit to L = 64, 128; a_h = 8.123; largest fit residual 1.2%)" from the
    Hasimoto-Sangani-Acrivos law fitted to the entries of this radius (also between
    computed sizes).  At F = 0.5 inertia (Oseen length eta_s/(rho V) ~ 20 < L) bends
    the computed drags away from this Stokes law in large boxes; the residual shows it.  Raises LookupError when the table holds
    nothing for this radius and fluid.
    """
    from .profile import shape_factors

    if table is None or isinstance(table, (str, Path)):
        table = load_table(table)
    mine = [e for e in table.get("entries", []) if _applies(e, radius, xi, eta_p, eta_s, rho)]
    for e in mine:
        if int(e["L"]) == int(L):
            return float(e["C_D1"]), "computed"
    if not mine:
        raise LookupError(
            f"no single-particle calibration for radius {radius:g} (xi={xi:g}, "
            f"eta_p={eta_p:g}, eta_s={eta_s:g}, rho={rho:g}) in the table; run "
            f"`python -m fpd_fv calibrate --L {int(L)}` or set [rd] zeta_A / zeta_B")
    om, om2 = shape_factors(radius, xi)
    mine.sort(key=lambda e: e["L"])
    Ls = [float(e["L"]) for e in mine]
    C_hyd = [float(e["C_D1"]) * om / om2 for e in mine]
    a_h = fit_hydrodynamic_radius(Ls, C_hyd, radius, eta_s)
    zeta = float(hasimoto_drag(float(L), a_h, eta_s) * om2 / om)
    fit = ", ".join(str(int(x)) for x in Ls)
    worst = max(abs(hasimoto_drag(x, a_h, eta_s) / c - 1.0) for x, c in zip(Ls, C_hyd))
    return zeta, (f"extrapolated (fit to L = {fit}; a_h = {a_h:.4f}; "
                  f"largest fit residual {100 * worst:.2g}%)")


def case_friction(case, table=None):
    """(zeta_A, zeta_B, sources) for an RD case: the [rd] overrides where given,
    otherwise :func:`friction` at the case's L, radii and fluid.  ``sources`` maps
    "A", "B" to the info line ("case.toml [rd] zeta_A" for an override)."""
    s, fl = case.system, case.fluid
    out, src = {}, {}
    for sp, a in (("A", s.a_A), ("B", s.a_B)):
        z = getattr(case.rd, f"zeta_{sp}")
        if z is not None:
            out[sp], src[sp] = float(z), f"case.toml [rd] zeta_{sp}"
        else:
            out[sp], src[sp] = friction(s.L, a, fl.xi, table, eta_p=fl.eta_p,
                                        eta_s=fl.eta_s, rho=fl.rho)
    return out["A"], out["B"], src


def reference_fields(case, method, C_D):
    """Summary keys that put a run's C_D against the single-particle drag C_D^(1).

    RD (``method`` has ``zeta_A``): zeta_A, zeta_B, zeta_source, and C_D1 = the
    probe species' zeta (the drag of a lone RD probe).  FPD: C_D1 from the table
    (computed or extrapolated; None when the table has nothing for this radius/fluid).
    Both: C_D1_source and C_D_ratio = C_D / C_D1 (None for a stuck probe).
    """
    out = {}
    sp = case.system.probe
    if hasattr(method, "zeta_A"):
        out.update(zeta_A=method.zeta_A, zeta_B=method.zeta_B,
                   zeta_source=dict(method.zeta_source))
        C1, src = (method.zeta_A if sp == "A" else method.zeta_B), method.zeta_source[sp]
    else:
        fl = case.fluid
        try:
            C1, src = friction(case.system.L, case.a_probe, fl.xi, eta_p=fl.eta_p,
                               eta_s=fl.eta_s, rho=fl.rho)
        except (LookupError, OSError, ValueError) as exc:
            C1, src = None, f"unavailable: {exc}"
    out.update(C_D1=C1, C_D1_source=src,
               C_D_ratio=(C_D / C1) if (C_D is not None and C1) else None)
    return out


# ----------------------------------------------------------------------------- runs


def calibration_case(L, species, t_factor=7.2):
    """The lone-particle FPD case of the calibration (SPEC section 4): F = 0.5,
    t_end = max(1500, t_factor L^2 / (4 pi^2)), transient 0.6 for L > 64 else 0.4."""
    from .config import Case

    t_end = max(1500.0, t_factor * L * L / (4.0 * math.pi ** 2))
    return Case.from_dict({
        "method": {"name": "fpd"},
        "system": {"L": int(L), "phi": 0.0, "probe": species},
        "drive": {"F": CALIBRATION_F},
        "run": {"t_end": t_end, "transient": 0.6 if L > 64 else 0.4},
    })


def entry_from_summary(summary):
    """A table entry from a lone-particle FPD run: a run_case summary with the keys
    "case" (the resolved case as a dict), and optionally "date" and "commit"."""
    case = summary.get("case")
    if not isinstance(case, dict):
        raise ValueError("summary has no 'case' (the resolved configuration)")
    if summary.get("method") != "fpd" or int(summary.get("N", 0)) != 1:
        raise ValueError("not a lone-particle FPD run (method fpd, N = 1)")
    if summary.get("C_D") is None:
        raise ValueError("the run has no C_D (stuck probe?)")
    fl, run, sysd = case["fluid"], case["run"], case["system"]
    return {
        "L": int(summary["L"]),
        "species": sysd["probe"],
        "radius": float(summary["a_probe"]),
        "xi": float(fl["xi"]),
        "eta_p": float(fl["eta_p"]),
        "eta_s": float(fl["eta_s"]),
        "rho": float(fl["rho"]),
        "F": float(summary["F"]),
        "C_D1": float(summary["C_D"]),
        "C_D1_err": float(summary["C_D_err"]),
        "provenance": {
            "fpd_fv": summary.get("version"),
            "commit": summary.get("commit"),
            "scheme": summary.get("scheme"),
            "dt_policy": {"adaptive": run.get("dt") is None, "dt": run.get("dt"),
                          "dt_min": summary.get("dt_min"), "dt_max": summary.get("dt_max"),
                          "max_disp": run.get("max_disp"), "cfl": run.get("cfl")},
            "t_end": float(summary["t_end"]),
            "transient": float(run["transient"]),
            "steps": int(summary["steps"]),
            "date": summary.get("date"),
            "steady_drift": summary.get("steady_drift"),
        },
    }


def git_commit():
    """Short commit of the source tree (with "-dirty" for local changes), or None."""
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here,
                             capture_output=True, text=True, timeout=10)
        if rev.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=here, capture_output=True, text=True, timeout=10)
        return rev.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def _now():
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


@subcommand("calibrate")
def calibrate_command(argv):
    """``fpd_fv calibrate --L 64 128 [--species A B] [--t-factor 7.2] [--table PATH]
    [--workdir DIR]``: run the lone-particle FPD cases and merge them into the table."""
    from . import simulation

    p = argparse.ArgumentParser(
        prog="fpd_fv calibrate",
        description="Compute the single-particle FPD drag C_D1(L, a) (the RD friction, "
                    "SPEC section 4) and merge it with provenance into the table.")
    p.add_argument("--L", type=int, nargs="+", default=[], help="box sizes")
    p.add_argument("--species", nargs="+", choices=("A", "B"), default=["A", "B"])
    p.add_argument("--t-factor", type=float, default=7.2,
                   help="t_end = max(1500, T L^2/(4 pi^2)) (default 7.2)")
    p.add_argument("--table", type=Path, default=None,
                   help="table to merge into (default: the packaged one)")
    p.add_argument("--workdir", type=Path, default=Path("calibration_runs"),
                   help="runs go to WORKDIR/L{L}{species}/ (default ./calibration_runs)")
    p.add_argument("--from-summary", type=Path, nargs="+", default=[], metavar="JSON",
                   help="merge finished runs instead of running: summary.json files of "
                        "lone-particle FPD runs that carry 'case' (and 'date', 'commit')")
    args = p.parse_args(argv)
    if not args.L and not args.from_summary:
        p.error("give --L (runs) or --from-summary (finished runs)")
    if any(L < 16 for L in args.L) or args.t_factor <= 0:
        error("--L must be >= 16 and --t-factor > 0")
        return EXIT_USAGE
    table_path = TABLE_PATH if args.table is None else args.table
    if args.from_summary:
        try:
            entries = [entry_from_summary(json.loads(f.read_text(encoding="utf-8")))
                       for f in args.from_summary]
        except (OSError, ValueError, KeyError) as exc:
            error(f"--from-summary: {exc}")
            return EXIT_USAGE
        save_table(merge(load_table(table_path), entries), table_path)
        for e in entries:
            print(f"calibrate: L = {e['L']} {e['species']}: C_D1 = {e['C_D1']:.6g} "
                  f"+- {e['C_D1_err']:.2g} -> {table_path}")
    commit = git_commit()
    for L in args.L:
        for sp in args.species:
            case = calibration_case(L, sp, args.t_factor)
            outdir = args.workdir / f"L{L}{sp}"
            outdir.mkdir(parents=True, exist_ok=True)
            print(f"calibrate: L = {L} species {sp}: t_end = {case.run.t_end:g} -> {outdir}",
                  flush=True)
            try:
                summary = simulation.run_case(case, outdir)
            except Exception as exc:  # noqa: BLE001 - report and stop, table untouched
                error(f"calibration run L={L} {sp} failed: {type(exc).__name__}: {exc}")
                return EXIT_FAILED
            summary = dict(summary, case=case.to_dict(), date=_now(), commit=commit)
            write_json_atomic(outdir / "summary.json", summary)
            e = entry_from_summary(summary)
            table = merge(load_table(table_path), [e])  # re-read: merge what others wrote
            save_table(table, table_path)
            print(f"calibrate: L = {L} {sp}: C_D1 = {e['C_D1']:.6g} +- {e['C_D1_err']:.2g} "
                  f"(drift {e['provenance']['steady_drift']:.1e}) -> {table_path}", flush=True)
    return EXIT_OK
