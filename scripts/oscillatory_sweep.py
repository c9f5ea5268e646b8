"""Beyond the study: the frequency-dependent drag C*(omega) = C' + i C'' of a probe
pushed back and forth, F(t) = F1 sin(omega t), through a dense packing, with (FPD) and
without (RD) hydrodynamics (docs/physics.md §5.14).

What it measures: for each method, box size L, area fraction Phi and amplitude F1, the
lock-in C' (the dissipative part) and C'' (e^{i omega t}: inertia C'' > 0, elasticity
C'' < 0) over omega, their crossover (C'' changing sign) where there is one, the 2nd and
3rd harmonics of the velocity (the nonlinearity), and beside each FPD point the lone
probe's C*^(1)(omega) of the same lattice (fpd_fv.impedance), so that C*/C*^(1) reads as
the packing's own response.  The amplitudes lie below and above the constant drive's
yield force at Phi = 0.65 (docs/results.md: creep at F = 0.02-0.05, flowing from 0.1 at
L = 256).  omega spans four decades from the probe's own time scales: RD's M/zeta
(about 13 tau) and FPD's viscous time a^2 rho/eta_s (80 tau) sit inside it, the box's
L^2 rho/eta_s (4096 tau at L = 64) near its low end.  Every run starts from a random
packing, lasts at least T_MIN (the packing's start relaxes) and at least PERIODS whole
periods after the 30 % transient the lock-in leaves out; one seed unless --seeds says
more (each seed its own curve in the table and the figure).

Units: lattice units (spacing 1, rho = eta_s = 1).

Run:   python scripts/oscillatory_sweep.py --quick   (L = 32, Phi = 0.5, 2 omegas, 1
                                                      amplitude, both methods: ~1 min)
       python scripts/oscillatory_sweep.py           (L = 64 and 128, Phi = 0.5 and
                                                      0.65, F1 = 0.02 and 0.5, 5
                                                      omegas, both methods: 80 points,
                                                      0.13 core-h of runs at L = 64
                                                      and 0.45 at L = 128, measured)
Writes RESULTS/oscillatory_sweep.{csv,png} (RESULTS: --out, default
results/oscillatory_sweep[-quick]); with --data, DATA/oscillatory_sweep.csv; with
--docs, DOCS/oscillatory_sweep[-quick].png.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys

import numpy as np

from fpd_fv.sweep import only_phis, only_sizes, run_study_sweep, study_arguments, study_out
from fpd_fv.sweep import write_sweep

NAME = "oscillatory_sweep"
OMEGA_FULL = [1e-4, 1e-3, 1e-2, 1e-1, 1.0]
OMEGA_QUICK = [1e-2, 1e-1]
L_FULL, L_QUICK = [64, 128], [32]
PHI_FULL, PHI_QUICK = [0.5, 0.65], [0.5]
F1_FULL, F1_QUICK = [0.02, 0.5], [0.5]
#: whole periods after the transient, and the shortest run [tau]
PERIODS, T_MIN = 4, 3000.0
TRANSIENT = 0.3
COLUMNS = ("method", "L", "phi", "phi_requested", "N", "F1", "omega", "seed", "n_periods",
           "C_D_real", "C_D_real_err", "C_D_imag", "C_D_imag_err", "phase_lag",
           "harmonic_2", "harmonic_3", "C1_real", "C1_imag", "t_end", "steps", "wall_s")


def run_length(omega, periods=PERIODS, t_min=T_MIN):
    """t_end holding ``periods`` whole periods after the transient, at least ``t_min``."""
    T = 2.0 * math.pi / omega
    return max(periods * T / (1.0 - TRANSIENT) + T, t_min)


def lone_reference(L, omegas):
    """{omega: C*^(1)} of FPD's lone probe A at L (fpd_fv.impedance)."""
    from fpd_fv.impedance import lone_probe_impedance

    C = lone_probe_impedance({"system": {"L": L}}, omegas)
    return dict(zip(omegas, C))


def rows_of(sweep_dir):
    """One row per finished point: the COLUMNS from its summary.json and case.toml."""
    from fpd_fv.config import load_case
    from fpd_fv.sweep import load_sweep
    from fpd_fv.sweep.points import OUTPUT_DIR, SUMMARY_FILE

    sweep = load_sweep(sweep_dir)
    rows = []
    for p in sweep.points:
        f = p.dir(sweep.dir) / OUTPUT_DIR / SUMMARY_FILE
        if not f.is_file():
            continue
        s = json.loads(f.read_text(encoding="utf-8"))
        case = load_case(p.dir(sweep.dir))
        rows.append({"method": s["method"], "L": int(s["L"]), "phi": float(s["phi"]),
                     "phi_requested": float(s["phi_requested"]), "N": int(s["N"]),
                     "F1": float(s["F1"]), "omega": float(s["omega"]),
                     "seed": int(case.system.seed), "n_periods": s.get("n_periods"),
                     **{k: s.get(k) for k in COLUMNS[9:16]},
                     "C1_real": None, "C1_imag": None, "t_end": float(s["t_end"]),
                     "steps": int(s["steps"]), "wall_s": float(s["wall_seconds"])})
    return rows


#: the columns that name a point (a rerun replaces its row)
KEY = ("method", "L", "phi_requested", "F1", "omega", "seed")


def merge_csv(path, rows):
    """Write ``rows`` into the CSV at ``path``, keeping the rows already there of other
    points (a sweep run for one L leaves the other L's rows alone)."""
    def key(r):
        return tuple(str(float(r[k])) if k not in ("method",) else r[k] for k in KEY)

    old = {}
    if path.is_file():
        with open(path, newline="", encoding="utf-8") as fh:
            old = {key(r): r for r in csv.DictReader(fh)}
    for r in rows:
        old[key(r)] = {k: ("" if r[k] is None else r[k]) for k in COLUMNS}
    merged = sorted(old.values(), key=lambda r: (r["method"], int(float(r["L"])),
                                                 float(r["phi_requested"]), float(r["F1"]),
                                                 float(r["omega"])))
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows({k: r.get(k, "") for k in COLUMNS} for r in merged)


def read_csv(path):
    """The rows of a table written by :func:`merge_csv`, numbers as floats (L and seed
    as int), empty cells as None."""
    def num(k, v):
        if k == "method":
            return v
        if v == "":
            return None
        return int(float(v)) if k in ("L", "seed", "N", "steps") else float(v)

    with open(path, newline="", encoding="utf-8") as fh:
        return [{k: num(k, v) for k, v in r.items()} for r in csv.DictReader(fh)]


def crossover(rows):
    """omega where C'' changes sign between neighbouring omegas (log-interpolated), or
    None."""
    rows = sorted((r for r in rows if r["C_D_imag"] is not None), key=lambda r: r["omega"])
    for a, b in zip(rows, rows[1:]):
        if a["C_D_imag"] * b["C_D_imag"] < 0:
            la, lb = math.log(a["omega"]), math.log(b["omega"])
            f = a["C_D_imag"] / (a["C_D_imag"] - b["C_D_imag"])
            return math.exp(la + f * (lb - la))
    return None


def seed_mean(sel, key):
    """Mean over seeds of ``key`` and its error: the seed-to-seed standard error with
    two or more seeds, else the run's own error (``key + "_err"``)."""
    v = np.array([r[key] for r in sel], float)
    if len(v) >= 2:
        return float(v.mean()), float(v.std(ddof=1) / np.sqrt(len(v)))
    e = sel[0].get(key + "_err")
    return float(v[0]), float(e) if e is not None else 0.0


def plot(rows, phis, quick=False):
    """C'(omega) above and C''(omega) below (signed: C'' < 0 is elastic), one column per
    area fraction; a curve per method, box and amplitude, seed means with their
    seed-to-seed errors; the lone FPD probe's C*^(1)(omega) of each box as a thin black
    line (the drag without hosts)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(phis), figsize=(4.2 * len(phis) + 1.6, 6.0),
                             squeeze=False, sharex=True)
    color = {"fpd": "C0", "rd": "C3"}
    Ls = sorted({r["L"] for r in rows})
    marker = {L: m for L, m in zip(Ls, "os^")}
    F1s = sorted({r["F1"] for r in rows})
    curves = sorted({(r["method"], r["L"], r["F1"]) for r in rows})
    for col, phi in enumerate(phis):
        top, bot = axes[0, col], axes[1, col]
        for m, L, F1 in curves:
            sel = [r for r in rows if (r["method"], r["L"], r["F1"]) == (m, L, F1)
                   and r["phi_requested"] == phi and r["C_D_real"] is not None]
            ws = sorted({r["omega"] for r in sel})
            if not ws:
                continue
            pts = [[r for r in sel if r["omega"] == w] for w in ws]
            cp = np.array([seed_mean(p, "C_D_real") for p in pts])
            cpp = np.array([seed_mean(p, "C_D_imag") for p in pts])
            nseed = max(len(p) for p in pts)
            kw = dict(color=color[m], marker=marker[L], ms=4, capsize=2, lw=1,
                      ls="-" if F1 == max(F1s) else "--",
                      mfc=color[m] if F1 == max(F1s) else "none")
            lab = f"{m.upper()} L={L} F1={F1:g}" + (f" ({nseed} seeds)" if nseed > 1 else "")
            top.errorbar(ws, cp[:, 0], cp[:, 1], label=lab, **kw)
            bot.errorbar(ws, cpp[:, 0], cpp[:, 1], **kw)
        for L in Ls:  # the lone probe, drawn once per box
            lone = sorted({(r["omega"], r["C1_real"], r["C1_imag"]) for r in rows
                           if r["method"] == "fpd" and r["L"] == L
                           and r.get("C1_real") is not None})
            if lone:
                w, c1, c2 = zip(*lone)
                top.plot(w, c1, "k-", lw=0.8, marker=marker[L], ms=2.5,
                         label=f"lone FPD probe L={L}")
                bot.plot(w, c2, "k-", lw=0.8, marker=marker[L], ms=2.5)
        top.set_yscale("log")
        bot.set_yscale("symlog", linthresh=1.0)
        bot.axhline(0.0, color="0.6", lw=0.6)
        for ax in (top, bot):
            ax.set_xscale("log")
        bot.set_xlabel(r"$\omega\ [\tau^{-1}]$")
        top.set_title(rf"$\Phi$ = {phi}" + (" (quick)" if quick else ""), fontsize=9)
    axes[0, 0].set_ylabel(r"$C'$ (in phase, dissipative)")
    axes[1, 0].set_ylabel(r"$C''$ ($<0$: elastic)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=6.5, frameon=False)
    fig.tight_layout(rect=(0, 0, 1 - 1.6 / (4.2 * len(phis) + 1.6), 1))
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    study_arguments(ap, f"results/{NAME}", sizes=True, phis=True)
    ap.add_argument("--methods", nargs="+", choices=("fpd", "rd"), default=["fpd", "rd"],
                    help="run only these methods")
    ap.add_argument("--F1", type=float, nargs="+", default=None,
                    help="run only these amplitudes of the mode's list")
    ap.add_argument("--seeds", type=int, default=1, help="random starts per point")
    ap.add_argument("--first-seed", type=int, default=1, metavar="K",
                    help="run only seeds K..SEEDS")
    args = ap.parse_args(argv)
    if not 1 <= args.first_seed <= args.seeds:
        ap.error(f"--first-seed {args.first_seed}: must lie in 1..--seeds ({args.seeds})")
    out = study_out(args, f"results/{NAME}")
    quick = args.quick
    omegas = OMEGA_QUICK if quick else OMEGA_FULL
    Ls = only_sizes(L_QUICK if quick else L_FULL, args)
    phis = only_phis(PHI_QUICK if quick else PHI_FULL, args)
    F1s = F1_QUICK if quick else F1_FULL
    if args.F1:
        bad = [f for f in args.F1 if f not in F1s]
        if bad:
            ap.error(f"--F1 {bad}: not in this mode's amplitudes {F1s}")
        F1s = args.F1
    t_min = 600.0 if quick else T_MIN

    base = {"system": {"probe": "A"},
            "drive": {"mode": "oscillatory", "F1": F1s[0], "omega": omegas[0]},
            "output": {"particles_every": 0.0, "fields_every": 0.0}}
    points = [{"method": m, "L": L, "phi": phi, "F1": F1, "omega": w, "seed": seed,
               "run.t_end": run_length(w, 2 if quick else PERIODS, t_min)}
              for m in args.methods for L in Ls for phi in phis for F1 in F1s
              for w in omegas for seed in range(args.first_seed, args.seeds + 1)]
    write_sweep(out / "sweep", base, points=points,
                dims=["method", "L", "phi", "F1", "omega", "seed"],
                header=__doc__.split("\n\n")[0])
    rows = rows_of(out / "sweep") if args.plot_only else None
    if rows is None:
        run_study_sweep(out / "sweep", args)
        rows = rows_of(out / "sweep")
    # the lone probe of the same lattice beside each finished FPD point (a sparse LU
    # an omega: seconds at L = 64, about 90 s at L = 128)
    known = {}  # C*^(1) already in the tables: not solved again
    for path in (out / f"{NAME}.csv", args.data and args.data / f"{NAME}.csv"):
        if path and path.is_file():
            for r in read_csv(path):
                if r["C1_real"] is not None:
                    known[(r["L"], r["omega"])] = complex(r["C1_real"], r["C1_imag"])
    if "fpd" in args.methods:
        for L in sorted({r["L"] for r in rows if r["method"] == "fpd"}):
            missing = [w for w in omegas if (L, w) not in known]
            ref = {w: known[(L, w)] for w in omegas if (L, w) in known}
            if missing:
                ref.update(lone_reference(L, missing))
            for r in rows:
                if r["method"] == "fpd" and r["L"] == L and r["omega"] in ref:
                    r["C1_real"], r["C1_imag"] = float(ref[r["omega"]].real), float(
                        ref[r["omega"]].imag)
    rows.sort(key=lambda r: tuple(r[k] for k in ("method", "L", "phi_requested", "F1",
                                                  "omega")))
    out.mkdir(parents=True, exist_ok=True)
    targets = [out / f"{NAME}.csv"]
    if args.data is not None:
        args.data.mkdir(parents=True, exist_ok=True)
        targets.append(args.data / f"{NAME}{'-quick' if quick else ''}.csv")
    for path in targets:
        merge_csv(path, rows)

    # ------------------------------------------------------------ table and figure
    def group(r):  # one curve C*(omega): a method, box, area fraction, amplitude, seed
        return r["method"], r["L"], r["phi_requested"], r["F1"], r["seed"]

    groups = sorted({group(r) for r in rows})
    print(f"{'method':>6} {'L':>4} {'phi':>5} {'F1':>5} {'seed':>4} {'omega':>8} {'Cp':>10} "
          f"{'err':>8} {'Cpp':>10} {'err':>8} {'h2':>7} {'h3':>7} {'C1p':>8} {'C1pp':>8}")
    for g in groups:
        sel = sorted((r for r in rows if group(r) == g), key=lambda r: r["omega"])
        for r in sel:
            def f(x, fmt="10.4g"):
                return format(x, fmt) if x is not None else " " * int(fmt.split(".")[0])
            print(f"{g[0]:>6} {g[1]:>4} {g[2]:>5} {g[3]:>5} {g[4]:>4} {r['omega']:>8.0e} "
                  f"{f(r['C_D_real'])} {f(r['C_D_real_err'], '8.2g')} {f(r['C_D_imag'])} "
                  f"{f(r['C_D_imag_err'], '8.2g')} {f(r['harmonic_2'], '7.2g')} "
                  f"{f(r['harmonic_3'], '7.2g')} {f(r['C1_real'], '8.4g')} "
                  f"{f(r['C1_imag'], '8.3g')}")
        wc = crossover(sel)
        print(f"{'':>6} crossover of C'': {'none in range' if wc is None else f'{wc:.3g}'}")

    # the figure: every seed of the merged table (a run of seeds 2-3 draws 1-3)
    shown = read_csv(targets[-1]) if args.data is not None else rows
    fig = plot(shown, phis, quick)
    fig.savefig(out / f"{NAME}.png", dpi=150)
    if args.docs:
        args.docs.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.docs / f"{NAME}{'-quick' if quick else ''}.png", dpi=80)
    print(f"-> {out / NAME}.{{csv,png}}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
