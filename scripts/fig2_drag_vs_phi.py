"""Result 2: C_D / C_D^(1) against the area fraction Phi for FPD and RD, with the fit
of the divergence law C_D/C_D^(1) = [(Phi_J - Phi)/Phi_J]^(-alpha).

What it shows: the drag rises steeply towards a jamming fraction Phi_J; with
hydrodynamic interactions (FPD) far more steeply than without (RD), and for FPD the
ratio does not depend on L (docs/physics.md §6.1).  F = 0.5, probe A; L = 64 and 128 (full
mode: FPD also 256, RD 256, 512 and 1024).  RD below Phi ~ 0.5 is unphysical (the probe cuts a
tunnel) and is left out of its fit.  Each run lasts until the probe has travelled
about N_TRAVEL box lengths at the drag the law predicts (estimated; capped).

Units: lattice units (spacing 1, rho = eta_s = 1).

Run:   python scripts/fig2_drag_vs_phi.py --quick   (16 short runs, 60 s measured;
                                                     a demonstration, not converged)
       python scripts/fig2_drag_vs_phi.py --L 64    (22 runs: 51 min measured on two
                                                     workers, 108 core-minutes)
       python scripts/fig2_drag_vs_phi.py           (all sizes, 3 box lengths: about
                                                     50 core-hours estimated, FPD at
                                                     L = 256 dominates: use
                                                     --scheduler on a cluster)
Times: docs/campaign.md (2-core machine, two dask workers, Numba warm-up included).
Writes RESULTS/fig2_drag_vs_phi.{csv,nc,png}, RESULTS/fit.json (and fit.md); the
sweep in RESULTS/sweep/ (RESULTS: --out, default results/fig2_drag_vs_phi[-quick]).
"""
from __future__ import annotations

import argparse
import shutil
import sys

import numpy as np

from fpd_fv.files import write_json_atomic
from fpd_fv.fit import divergence_law, fit_rows, format_fit
from fpd_fv.sweep import (FORCE_COLUMNS, NEAR_JAMMING_PHIS, STUDY_PHIS, guessed_ratio, merge_study_csv, only_phis, only_sizes,
                          run_study_sweep, study_arguments, study_out, study_rows,
                          travel_t_end, write_sweep)

NAME = "fig2_drag_vs_phi"

# ---------------------------------------------------------------- parameters
F = 0.5
PHI_FULL = list(STUDY_PHIS)
PHI_QUICK = [0.3, 0.5, 0.6, 0.65]
SIZES_FULL = {"fpd": [64, 128, 256], "rd": [64, 128, 256, 512, 1024]}
SIZES_QUICK = {"fpd": [64, 128], "rd": [64, 128]}
#: sizes a full run takes when --L names them (FPD at L = 512 only when asked: about
#: 1.8 core-hours per 10^6 tau, docs/performance.md)
SIZES_ASKED = {"fpd": [64, 128, 256, 512], "rd": [64, 128, 256, 512, 1024]}
#: the cap of a full run's t_end (--t-max)
T_MAX = 1.5e6
RD_PHI_MIN = 0.5
#: box lengths of travel over the averaging window a run is sized for at the guessed
#: drag: 2.5 L, plus the 1 L the window leaves out (fpd_fv.sweep.travel_t_end), so that
#: a drag up to 20 % above the guess still averages over the 2 L that count as
#: converged (docs/physics.md §5.10)
N_TRAVEL = 2.5


def run_length(method, L, phi, travel, t_min, t_max):
    """t_end for a probe travel of ``travel`` box lengths at the guessed drag
    (fpd_fv.sweep.DRAG_GUESS, the L = 64 fit)."""
    return travel_t_end(travel, L, F, guessed_ratio(method, phi), t_min, t_max)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    study_arguments(ap, f"results/{NAME}", sizes=True, phis=True)
    ap.add_argument("--seeds", type=int, default=1, help="random starts per point")
    ap.add_argument("--first-seed", type=int, default=1, metavar="K",
                    help="run only seeds K..SEEDS (a fresh checkout adds seeds 2-3 to "
                         "committed seed-1 rows with --first-seed 2 --seeds 3)")
    ap.add_argument("--travel", type=float, default=N_TRAVEL, metavar="N",
                    help=f"box lengths of travel over the averaging window a run is sized for "
                         f"at the guessed drag (plus the 1 L the window leaves out) "
                         f"(default {N_TRAVEL:g}; more where the drag exceeds the L = 64 "
                         f"guess, e.g. FPD at L = 256)")
    ap.add_argument("--methods", nargs="+", choices=("fpd", "rd"), default=["fpd", "rd"],
                    help="run only these methods (the others are left as they are)")
    ap.add_argument("--t-max", type=float, default=T_MAX, metavar="T",
                    help=f"cap of a run's t_end (default {T_MAX:g}); raised, it extends the "
                         f"capped runs of the same sweep from their checkpoints (L >= 256 "
                         f"near jamming needs 2e6-3.5e6 for 3 L of travel)")
    args = ap.parse_args(argv)
    if not args.t_max >= 3000.0:
        ap.error(f"--t-max {args.t_max:g}: at least 3000 (the shortest full run)")
    if not 1 <= args.first_seed <= args.seeds:
        ap.error(f"--first-seed {args.first_seed}: must lie in 1..--seeds ({args.seeds})")
    out = study_out(args, f"results/{NAME}")
    quick = args.quick
    # the full scan is the study's list; --phi may also name the near-jamming values
    if quick:
        phis = only_phis(PHI_QUICK, args)
    elif args.phi:
        phis = only_phis(PHI_FULL + list(NEAR_JAMMING_PHIS), args)
    else:
        phis = list(PHI_FULL)
    # --L is checked against the sizes of the chosen methods together (RD alone runs
    # 512 and 1024); each method runs those of its own sizes that --L names
    table = SIZES_QUICK if quick else (SIZES_ASKED if args.L else SIZES_FULL)
    chosen = {m: Ls for m, Ls in table.items() if m in args.methods}
    wanted = only_sizes(sorted(set().union(*chosen.values())), args)
    sizes = {m: [L for L in Ls if L in wanted] for m, Ls in chosen.items()}
    sizes = {m: Ls for m, Ls in sizes.items() if Ls}
    travel, t_min, t_max = (0.5, 1500.0, 3000.0) if quick else (args.travel, 3000.0,
                                                                 args.t_max)

    # ------------------------------------------------------------ the sweep
    base = {"system": {"probe": "A"}, "drive": {"F": F},
            "output": {"particles_every": 0.0, "fields_every": 0.0}}
    points = []
    for method, Ls in sizes.items():
        for L in Ls:
            for phi in phis:
                for seed in range(args.first_seed, args.seeds + 1):
                    tq = t_max if L == 64 else t_max / 2 if quick else t_max
                    points.append({"method": method, "L": L, "phi": phi, "seed": seed,
                                   "run.t_end": run_length(method, L, phi, travel, t_min, tq)})
    write_sweep(out / "sweep", base, points=points, dims=["method", "L", "phi", "seed"],
                header=__doc__.split("\n\n")[0])
    rows = run_study_sweep(out / "sweep", args)

    # ------------------------------------------------------------ data and fit
    shutil.copyfile(out / "sweep" / "sweep.csv", out / f"{NAME}.csv")
    if args.data is not None:  # the study's table: one row per run, merged
        args.data.mkdir(parents=True, exist_ok=True)
        table = study_rows(out / "sweep")
        n = merge_study_csv(args.data / "drag_vs_phi.csv", table)
        merge_study_csv(args.data / "drag_vs_phi_forces.csv", table, FORCE_COLUMNS)
        print(f"-> {args.data / 'drag_vs_phi.csv'} and drag_vs_phi_forces.csv ({n} rows)")
    shutil.copyfile(out / "sweep" / "sweep.nc", out / f"{NAME}.nc")
    res = fit_rows(rows, by=("method",), phi_min={"rd": RD_PHI_MIN})
    res["by_L"] = fit_rows(rows, by=("method", "L"), phi_min={"rd": RD_PHI_MIN},
                           mode="free")["free"]
    write_json_atomic(out / "fit.json", res)
    (out / "fit.md").write_text(format_fit(res), encoding="utf-8")

    # ------------------------------------------------------------ figure
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    marker = {64: "o", 128: "s", 256: "^", 512: "D", 1024: "v"}
    color = {"fpd": "C0", "rd": "C3"}
    for method, Ls in sizes.items():
        for L in Ls:
            sel = [r for r in rows if r["method"] == method and r["L"] == L
                   and r["status"] == "finished"]
            mv = [r for r in sel if r["C_D_ratio"] is not None]
            st = [r for r in sel if r["stuck"]]
            if mv:
                phi = np.array([r["phi_realised"] for r in mv])
                y = np.array([r["C_D_ratio"] for r in mv])
                e = np.array([r["C_D_ratio_err"] or 0 for r in mv])
                unphys = (method == "rd") & (phi < RD_PHI_MIN)
                ax.errorbar(phi[~unphys], y[~unphys], e[~unphys], fmt=marker[L],
                            color=color[method], ms=5, capsize=2,
                            label=f"{method.upper()} L = {L}")
                if unphys.any():
                    ax.plot(phi[unphys], y[unphys], marker[L], mfc="none",
                            color=color[method], ms=5)
            if st:
                ax.plot([r["phi_realised"] for r in st], [1.0] * len(st), "x",
                        color=color[method], ms=7)
    for method in sizes:
        f = res["free"].get(method)
        if f:
            x = np.linspace(0.0, f["phi_max"], 200)
            ax.plot(x, divergence_law(x, f["phi_J"], f["alpha"]), "-", lw=1,
                    color=color[method],
                    label=rf"fit: $\Phi_J$ = {f['phi_J']:.3f}, $\alpha$ = {f['alpha']:.2f}")
    ax.set_yscale("log")
    ax.set_xlabel(r"$\Phi$")
    ax.set_ylabel(r"$C_D / C_D^{(1)}$")
    ax.set_title(f"drag against area fraction (F = {F:g})"
                 + (" — quick mode, not converged" if quick else ""), fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / f"{NAME}.png", dpi=150)
    if args.docs:
        args.docs.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.docs / f"{NAME}{'-quick' if quick else ''}.png", dpi=70)
    print(format_fit(res), end="")
    print(f"-> {out / NAME}.{{csv,nc,png}}, {out / 'fit.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
