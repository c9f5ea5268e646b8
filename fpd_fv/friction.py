"""The single-particle drag table and its lookup: the RD friction zeta_i = C_D^(1)(L, a_i)
(docs/physics.md §4.2, §6.1).

RD gives every particle a constant Stokes friction zeta_i.  docs/physics.md §4.2 fixes it as the
drag coefficient that this project's own FPD gives for one particle of radius a_i alone
in a periodic L x L box at F = 0.5,

    C_D^(1)(L, a) = F_eff / V_mean,   F_eff = (Omega'/Omega) F,

so that a lone particle moves identically in both methods (terminal velocity F_eff/zeta).
The computed values live with their provenance in ``fpd_fv/data/calibration.json``
(written by ``python -m fpd_fv calibrate``, :mod:`fpd_fv.calibration`).  For a box that
is not in the table the value is extrapolated.  The Stokes law of a periodic array of
cylinders (Hasimoto / Sangani-Acrivos, docs/physics.md 6.1), c = pi a_h^2/L^2,

    C_hyd(L) = 4 pi eta_s / D_0(L),  D_0 = ln(L/a_h) - 1.3105 + c - 0.887 c^2 + 2.038 c^3,

does not describe the table: at F = 0.5 the Oseen length eta_s/(rho V) is about 44
at L = 64 and 15 at L = 256, so the box Reynolds number Re_L = rho V L / eta_s runs
from 1.5 to 20 and inertia stiffens the drag in the large boxes (a Stokes fit to
L = 64, 128, 256 leaves residuals of 3, -1, -8 % and reads 17 % below the computed
L = 512 value, which the inertial law fitted to the same three sizes predicted within
3.3 % (A) and 2.3 % (B)).  With three or
more computed sizes the extrapolation therefore uses the *inertial law*

    C_hyd(L) = 4 pi eta_s / [ D_0(L) - ln(1 + beta Re_L) ],   Re_L = rho F L / (eta_s C_hyd),

solved self-consistently (V = F / C_hyd), with a_h and beta fitted to the table.  It is
the Stokes law while Re_L << 1/beta and turns into an L-independent, Oseen-type drag
4 pi eta_s / [ln(eta_s / (beta rho V a_h)) - 1.3105] once the box is many Oseen
lengths wide; beta = 0 is the Stokes law.  With one or two sizes only a_h is fitted
(Stokes law).  The fitted form is a crossover interpolation, not a derived result:
other two-parameter forms fitted to the same three sizes as well (an inertial term
linear in Re_L, in the denominator or as a factor of the drag; residuals 0.4-1.3 %)
give values up to 6 % higher at L = 512 and 16 % higher at L = 1024 (they do not
saturate); that spread, not the fit residual, is the uncertainty of an extrapolated
value.

The laws are for the total force F over V, the *hydrodynamic* drag C_hyd = F / V =
C_D^(1) Omega/Omega'; the factor Omega'/Omega of the smooth profile does not depend on L,
so the fit is made on C_D^(1) Omega/Omega' and the result multiplied back:

    zeta(L) = C_hyd(L; a_h, beta) Omega'/Omega.

Table format (JSON)::

    {"description": ..., "entries": [
        {"L": 64, "species": "A", "radius": 8.96, "xi": 1.0, "eta_p": 50.0,
         "eta_s": 1.0, "rho": 1.0, "F": 0.5, "C_D1": ..., "C_D1_err": ...,
         "provenance": {"fpd_fv": version, "commit": ..., "scheme": ...,
                        "dt_policy": {...}, "t_end": ..., "transient": ..., "steps": ...,
                        "date": ..., "steady_drift": ...}}, ...]}

An entry applies to a case when L, the radius and the fluid parameters (xi, eta_p, eta_s,
rho) match.

The table is data: this module reads and merges it and looks values up, and runs
nothing (the runs that fill it are :mod:`fpd_fv.calibration`'s).  :class:`DragTable`
is the table a run hands its method (read once, on first use).
"""
from __future__ import annotations

import json
from pathlib import Path

from .files import write_json_atomic
from .quality import BELOW_COMPUTED

__all__ = ["TABLE_PATH", "HASIMOTO_LAMBDA", "SA_C2", "SA_C3", "CALIBRATION_F",
           "hasimoto_drag", "fit_hydrodynamic_radius", "inertial_drag", "fit_inertial_law",
           "INERTIAL_MIN_SIZES", "BELOW_COMPUTED", "load_table", "merge", "save_table",
           "friction", "stokes_drag", "load_stokes_table", "STOKES_TABLE_PATH",
           "case_friction", "DragTable"]

#: the packaged table
TABLE_PATH = Path(__file__).resolve().parent / "data" / "calibration.json"
#: the packaged Stokes-limit table (lone probes at Re_L ~ 0.15; scripts/stokes_limit.py)
STOKES_TABLE_PATH = Path(__file__).resolve().parent / "data" / "stokes_limit.json"

#: Hasimoto's constant (docs/physics.md §6.1) and the Sangani-Acrivos coefficients
HASIMOTO_LAMBDA = 1.3105
SA_C2, SA_C3 = -0.887, 2.038

#: the drag force of the calibration runs (docs/physics.md §4.2)
CALIBRATION_F = 0.5

#: computed sizes needed to fit the inertial law (a_h and beta); fewer: Stokes law
INERTIAL_MIN_SIZES = 3

#: BELOW_COMPUTED (from :mod:`fpd_fv.quality`, whose flag reads it): what an
#: extrapolated value's source line says when its box is smaller than every computed
#: size, where the area fraction pi a_h^2/L^2 of the hydrodynamic disk leaves the
#: dilute-array expansion's range (at L = 32 it is 0.34, and the law gives 89.4 for
#: radius 8.96 where a lone-probe run measures 117.1)

_MATCH = 1e-9  # relative tolerance on radius and fluid parameters

_DESCRIPTION = ("Single-particle FPD drag C_D1 = F_eff/V_mean of one particle alone in a "
                "periodic L x L box at F = 0.5 (docs/physics.md §4.2): the RD friction. "
                "Written by `python -m fpd_fv calibrate`; see fpd_fv/calibration.py.")


# ----------------------------------------------------------------------------- the law


def hasimoto_drag(L, a_h, eta_s=1.0):
    """Hasimoto / Sangani-Acrivos drag per length of a cylinder of radius ``a_h`` in a
    periodic L x L box: 4 pi eta_s / (ln(L/a_h) - 1.3105 + c - 0.887 c^2 + 2.038 c^3),
    c = pi a_h^2 / L^2 (docs/physics.md §6.1).  Works on scalars or numpy arrays."""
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


def inertial_drag(L, a_h, beta, F=CALIBRATION_F, eta_s=1.0, rho=1.0):
    """Hydrodynamic drag C_hyd = F/V of the inertial law (module docstring) at box
    side ``L`` [lattice units] for the drive ``F``: the root of

        C [D_0(L; a_h) - ln(1 + beta rho F L / (eta_s C))] = 4 pi eta_s,

    whose left side increases monotonically with C.  beta = 0 gives
    :func:`hasimoto_drag`.  Scalar ``L`` only."""
    import math

    from scipy.optimize import brentq

    C0 = hasimoto_drag(float(L), a_h, eta_s)
    if beta <= 0.0:
        return C0
    D0 = 4.0 * math.pi * eta_s / C0

    def g(C):
        return C * (D0 - math.log1p(beta * rho * F * L / (eta_s * C))) - 4.0 * math.pi * eta_s

    hi = C0
    while g(hi) <= 0.0:
        hi *= 2.0
    return float(brentq(g, C0 * 1e-12 if g(C0 * 1e-12) < 0 else 0.5 * C0, hi,
                        xtol=1e-15 * hi, rtol=1e-15, maxiter=500))


def fit_inertial_law(Ls, C_hyd, a0, F=CALIBRATION_F, eta_s=1.0, rho=1.0):
    """(a_h, beta) that fit :func:`inertial_drag` to the hydrodynamic drags ``C_hyd``
    at box sizes ``Ls`` (least squares in relative terms, beta >= 0).  ``a0``: the
    starting guess of a_h (the nominal radius)."""
    import numpy as np
    from scipy.optimize import least_squares

    Ls = np.asarray(Ls, dtype=float)
    C = np.asarray(C_hyd, dtype=float)
    hi = 0.45 * float(Ls.min())

    def res(p):
        return np.array([inertial_drag(x, p[0], p[1], F, eta_s, rho) for x in Ls]) / C - 1.0

    best = None
    for b0 in (0.0, 0.003, 0.01, 0.03):
        a_start = min(max(a0, 1e-3 * a0), 0.99 * hi)
        sol = least_squares(res, [a_start, b0], bounds=([1e-3 * a0, 0.0], [hi, 10.0]),
                            xtol=1e-15, ftol=1e-15, gtol=1e-15)
        if best is None or sol.cost < best.cost:
            best = sol
    return float(best.x[0]), float(best.x[1])


# ----------------------------------------------------------------------------- the table


def load_table(path=None):
    """The table as a dict with key "entries" (a missing file is an empty table).
    A file that is not a JSON object with a list of entries raises ValueError naming
    the file and what is wrong."""
    path = TABLE_PATH if path is None else Path(path)
    if not path.exists():
        return {"description": _DESCRIPTION, "entries": []}
    with open(path, encoding="utf-8") as f:
        try:
            table = json.load(f)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{path}: not a JSON drag table ({exc})") from None
    if not isinstance(table, dict) or not isinstance(table.setdefault("entries", []), list):
        raise ValueError(f"{path}: not a drag table (a JSON object with a list "
                         f"\"entries\" is expected)")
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


def _table_dict(table) -> dict:
    """The table dict of a :class:`DragTable`, a path, a dict, or None (the packaged
    table)."""
    if isinstance(table, DragTable):
        return table.table
    if table is None or isinstance(table, (str, Path)):
        return load_table(table)
    return table


def friction(L, radius, xi=1.0, table=None, *, eta_p=50.0, eta_s=1.0, rho=1.0):
    """RD friction zeta = C_D^(1)(L, radius) and a line saying where it comes from.

    Parameters
    ----------
    L : box side [lattice units]
    radius : particle radius a [lattice units]
    xi, eta_p, eta_s, rho : fluid of the calibration (an entry must match them)
    table : a table dict, a :class:`DragTable`, a path, or None for the packaged table

    Returns ``(zeta, info)``: ``info`` is "computed" for a table entry, or
    "extrapolated (inertial law fitted to L = 64, 128, 256, 512; a_h = 10.2239,
    beta = 0.01365; largest fit residual 1.9%)" (module docstring; the Stokes law, beta = 0, when the
    table holds fewer than :data:`INERTIAL_MIN_SIZES` sizes of this radius).  The
    residual is that of the fit; the uncertainty of the form itself is larger (module
    docstring).  Raises LookupError when the table holds nothing for this radius and
    fluid.
    """
    from .profile import shape_factors

    table = _table_dict(table)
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
    Fs = {float(e.get("F", CALIBRATION_F)) for e in mine}
    if len(Fs) != 1:
        raise LookupError(f"calibration entries of radius {radius:g} at several drives "
                          f"{sorted(Fs)}: one drive per fit")
    F = Fs.pop()
    fit = ", ".join(str(int(x)) for x in Ls)
    if len(mine) >= INERTIAL_MIN_SIZES:
        a_h, beta = fit_inertial_law(Ls, C_hyd, radius, F, eta_s, rho)
        law = lambda x: inertial_drag(x, a_h, beta, F, eta_s, rho)  # noqa: E731
        what = f"inertial law fitted to L = {fit}; a_h = {a_h:.4f}, beta = {beta:.4g}"
    else:
        a_h = fit_hydrodynamic_radius(Ls, C_hyd, radius, eta_s)
        law = lambda x: hasimoto_drag(x, a_h, eta_s)  # noqa: E731
        what = (f"Stokes law fitted to L = {fit}; a_h = {a_h:.4f}; inertia not fitted "
                f"with fewer than {INERTIAL_MIN_SIZES} sizes")
    zeta = float(law(float(L)) * om2 / om)
    worst = max(abs(law(x) / c - 1.0) for x, c in zip(Ls, C_hyd))
    return zeta, (f"extrapolated ({what}; largest fit residual {100 * worst:.2g}%"
                  f"{_below(L, Ls)})")


def _below(L, Ls):
    """The source line's note for a box smaller than every computed size ('' else)."""
    return (f"; {BELOW_COMPUTED} L = {int(min(Ls))}, where the dilute-array law does "
            f"not hold" if float(L) < min(Ls) else "")


def load_stokes_table(path=None):
    """The Stokes-limit table (:data:`STOKES_TABLE_PATH` unless ``path``): a dict with
    "entries", each as a calibration entry plus "Re_L" (no file: no entries)."""
    path = Path(path) if path is not None else STOKES_TABLE_PATH
    if not path.is_file():
        return {"entries": []}
    return json.loads(path.read_text(encoding="utf-8"))


def stokes_drag(L, radius, xi=1.0, table=None, *, eta_p=50.0, eta_s=1.0, rho=1.0,
                stokes_table=None):
    """The Stokes-limit single-particle drag C_D^(1)_0(L, radius) (F -> 0) and a line
    saying where it comes from (docs/physics.md 5.1).

    The calibration table's values at F = 0.5 carry fluid inertia (Re_L = rho V L /
    eta_s from 1.5 at L = 64 to 20 at L = 256), while dense probes move at Re_L < 1.
    The F -> 0 drag is measured by lone-probe runs at Re_L ~ 0.15 (the Stokes table,
    ``stokes_table``: a dict or path, None the packaged :data:`STOKES_TABLE_PATH`):

    * a measured entry at this L: its value ("computed");
    * else, with measured entries of this radius at other sizes: the Hasimoto /
      Sangani-Acrivos law (a Stokes law, physics.md 6.1) with a_h fitted to them,
      times Omega'/Omega ("extrapolated", with the fit's largest residual);
    * else (no Stokes entries for this radius): the F = 0.5 value (:func:`friction`,
      ``table``) times the inertial law's own F -> 0 over F = 0.5 ratio (a crossover
      interpolation, which at L = 64 and 128 overstates the inertia measured for
      radius 8.96 threefold: the line says so).

    Raises LookupError as :func:`friction` when nothing applies."""
    from .profile import shape_factors

    st = stokes_table if isinstance(stokes_table, dict) else load_stokes_table(stokes_table)
    mine = sorted((e for e in st.get("entries", [])
                   if _applies(e, radius, xi, eta_p, eta_s, rho)), key=lambda e: e["L"])
    om, om2 = shape_factors(radius, xi)
    for e in mine:
        if int(e["L"]) == int(L):
            return float(e["C_D1"]), (f"computed at F = {float(e['F']):g} "
                                      f"(Re_L = {float(e['Re_L']):.2g})")
    if mine:
        Ls = [float(e["L"]) for e in mine]
        C_hyd = [float(e["C_D1"]) * om / om2 for e in mine]
        a_h = fit_hydrodynamic_radius(Ls, C_hyd, radius, eta_s)
        worst = max(abs(hasimoto_drag(x, a_h, eta_s) / c - 1.0) for x, c in zip(Ls, C_hyd))
        fit = ", ".join(str(int(x)) for x in Ls)
        return (float(hasimoto_drag(float(L), a_h, eta_s) * om2 / om),
                f"extrapolated (Stokes law fitted to the F -> 0 values at L = {fit}; "
                f"a_h = {a_h:.4f}; largest fit residual {100 * worst:.2g}%"
                f"{_below(L, Ls)})")
    C1, how = friction(L, radius, xi, table, eta_p=eta_p, eta_s=eta_s, rho=rho)
    table = _table_dict(table)
    cal = sorted((e for e in table.get("entries", [])
                  if _applies(e, radius, xi, eta_p, eta_s, rho)), key=lambda e: e["L"])
    F = float(cal[0].get("F", CALIBRATION_F))
    if len(cal) < INERTIAL_MIN_SIZES:
        return C1, (f"the F = {F:g} value ({how}): no Stokes-limit entry and inertia not "
                    f"separable with fewer than {INERTIAL_MIN_SIZES} sizes")
    Ls = [float(e["L"]) for e in cal]
    a_h, beta = fit_inertial_law(Ls, [float(e["C_D1"]) * om / om2 for e in cal], radius,
                                 F, eta_s, rho)
    ratio = hasimoto_drag(float(L), a_h, eta_s) / inertial_drag(float(L), a_h, beta, F,
                                                                eta_s, rho)
    fit = ", ".join(str(int(x)) for x in Ls)
    return float(C1 * ratio), (f"F = {F:g} value ({how}) times the inertial law's "
                               f"F -> 0 / F = {F:g} ratio {ratio:.4f} (a_h = {a_h:.4f}, "
                               f"beta = {beta:.4g}, fitted to L = {fit}; no Stokes-limit "
                               f"entry: an interpolation that overstates the inertia at "
                               f"small L)")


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



class DragTable:
    """The single-particle drag table of a run, read once on first use.

    ``source``: a table dict, a path, or None for the packaged table
    (:data:`TABLE_PATH`).  A run builds one and hands it to its method, which asks it
    for the friction (:meth:`case_friction`) or for the reference drag of its probe
    (:meth:`probe_drag`); the method itself reads no file.
    """

    def __init__(self, source=None):
        self._source = source
        self._table = source if isinstance(source, dict) else None

    @property
    def table(self) -> dict:
        """The table dict (read from its file the first time)."""
        if self._table is None:
            self._table = load_table(self._source)
        return self._table

    def friction(self, L, radius, xi=1.0, *, eta_p=50.0, eta_s=1.0, rho=1.0):
        """:func:`friction` on this table."""
        return friction(L, radius, xi, self.table, eta_p=eta_p, eta_s=eta_s, rho=rho)

    def case_friction(self, case):
        """:func:`case_friction` on this table."""
        return case_friction(case, self)

    def probe_drag(self, case):
        """(C_D^(1) of the case's probe alone, its source line): the table value at the
        case's L, probe radius and fluid, or (None, "unavailable: why") when the table
        has nothing for them or cannot be read."""
        fl = case.fluid
        try:
            return self.friction(case.system.L, case.a_probe, fl.xi, eta_p=fl.eta_p,
                                 eta_s=fl.eta_s, rho=fl.rho)
        except (LookupError, OSError, ValueError) as exc:
            return None, f"unavailable: {exc}"

    def probe_stokes_drag(self, case):
        """(Stokes-limit C_D^(1) of the case's probe, its source line)
        (:func:`stokes_drag`), or (None, "unavailable: why")."""
        fl = case.fluid
        try:
            return stokes_drag(case.system.L, case.a_probe, fl.xi, self.table,
                               eta_p=fl.eta_p, eta_s=fl.eta_s, rho=fl.rho)
        except (LookupError, OSError, ValueError) as exc:
            return None, f"unavailable: {exc}"
