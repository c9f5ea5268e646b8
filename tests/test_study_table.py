"""The study's data tables (docs/data/drag_vs_phi.csv, drag_vs_F.csv): exactly the
agreed columns, booleans as true/false, a missing C_D empty, and a rerun of a run
replacing its row rather than adding one."""
import numpy as np
import pytest

from fpd_fv.sweep import STUDY_COLUMNS, merge_study_csv, read_study_csv

HEADER = ("method,L,phi,seed,N,F,C_D,C_D_err,C_D1,C_D_ratio,travel_L,stuck,converged,"
          "dV_over_V,t_end,steps,dt_max,wall_s,C_D_rest,C_D_rest_err,C_D_ratio_stokes,"
          "V_rel_mean,V_rel_err,C_D_rel,C_D_rel_err,relative_travel,state,C_D_rel_source")


def row(method="fpd", L=64, phi=0.6509, seed=1, F=0.5, C_D=900.0, stuck=False, **kw):
    r = {"method": method, "L": L, "phi": phi, "seed": seed, "N": 14, "F": F, "C_D": C_D,
         "C_D_err": None if C_D is None else 40.0, "C_D1": 19.5,
         "C_D_ratio": None if C_D is None else C_D / 19.5, "travel_L": 2.3,
         "stuck": stuck, "converged": not stuck, "dV_over_V": None if stuck else 0.6,
         "t_end": 3e5, "steps": 18801, "dt_max": 16.0, "wall_s": 68.0}
    r.update(kw)
    return r


def run_plot_study(data):
    """Run scripts/plot_study.py on the tables in ``data``; it must succeed."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "plot_study.py"
    out = subprocess.run([sys.executable, str(script), "--data", str(data)],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


def test_header_is_exactly_the_agreed_columns(tmp_path):
    p = tmp_path / "drag_vs_phi.csv"
    merge_study_csv(p, [row()])
    assert p.read_text().splitlines()[0] == HEADER
    assert ",".join(STUDY_COLUMNS) == HEADER


def test_booleans_and_missing_values(tmp_path):
    p = tmp_path / "t.csv"
    merge_study_csv(p, [row(C_D=None, stuck=True, F=0.05)])
    line = p.read_text().splitlines()[1].split(",")
    cols = HEADER.split(",")
    cell = dict(zip(cols, line))
    assert cell["stuck"] == "true" and cell["converged"] == "false"
    assert cell["C_D"] == "" and cell["C_D_ratio"] == "" and cell["dV_over_V"] == ""
    back = read_study_csv(p)[0]
    assert back["stuck"] is True and back["C_D"] is None and back["L"] == 64


def test_a_rerun_replaces_its_row_and_others_are_kept(tmp_path):
    p = tmp_path / "t.csv"
    assert merge_study_csv(p, [row(seed=1), row(seed=2), row(method="rd", C_D=87.0)]) == 3
    assert merge_study_csv(p, [row(seed=2, C_D=1000.0), row(L=128, phi=0.6497)]) == 4
    rows = read_study_csv(p)
    assert [(r["method"], r["L"], r["seed"]) for r in rows] == [
        ("fpd", 64, 1), ("fpd", 64, 2), ("fpd", 128, 1), ("rd", 64, 1)]
    assert rows[1]["C_D"] == 1000.0
    # another script's run of a case the table has: kept out with replace=False, while
    # a case the table lacks is filled in
    assert merge_study_csv(p, [row(seed=2, C_D=1200.0), row(seed=3, C_D=800.0)],
                           replace=False) == 5
    rows = read_study_csv(p)
    assert [r["C_D"] for r in rows if r["method"] == "fpd" and r["L"] == 64] == [
        900.0, 1000.0, 800.0]
    # superseding_rows: what the table lacks, and runs of its cases that went further
    from fpd_fv.sweep import superseding_rows

    t = rows[1]["t_end"]
    new = [row(seed=2, C_D=1100.0, t_end=t), row(seed=1, C_D=950.0, t_end=2 * t),
           row(seed=3, C_D=700.0, t_end=t / 2), row(seed=4, C_D=600.0, t_end=t / 2)]
    assert [r["seed"] for r in superseding_rows(p, new)] == [1, 4]
    merge_study_csv(p, superseding_rows(p, new))
    rows = read_study_csv(p)
    assert [r["C_D"] for r in rows if r["method"] == "fpd" and r["L"] == 64] == [
        950.0, 1000.0, 800.0, 600.0]
    assert superseding_rows(tmp_path / "none.csv", new) == new


def test_phi_selection_runs_a_sweep_in_parts():
    import argparse

    import pytest

    from fpd_fv.sweep import only_phis, study_arguments

    ap = argparse.ArgumentParser()
    study_arguments(ap, "results/x", sizes=True, phis=True)
    phis = [0.1, 0.5, 0.65, 0.7]
    assert only_phis(phis, ap.parse_args([])) == phis
    assert only_phis(phis, ap.parse_args(["--phi", "0.7", "0.1"])) == [0.1, 0.7]
    with pytest.raises(SystemExit) as exc:
        only_phis(phis, ap.parse_args(["--phi", "0.66"]))
    assert exc.value.code == 2


def test_guessed_drag_grows_with_phi_and_stays_finite_beyond_the_guessed_jamming():
    from fpd_fv.sweep import DRAG_GUESS, guessed_ratio

    for method, (phi_J, alpha) in DRAG_GUESS.items():
        r = [guessed_ratio(method, p) for p in (0.0, 0.3, 0.6, 0.7, phi_J, 0.9)]
        assert r[0] == 1.0 and all(a < b for a, b in zip(r[:4], r[1:4]))
        assert r[4] == r[5] == (1 - 0.98) ** (-alpha)
        assert abs(guessed_ratio(method, 0.5) - (1 - 0.5 / phi_J) ** (-alpha)) < 1e-12


def test_one_seed_mean_rule():
    """fpd_fv.sweep.seed_mean, the rule every table and script uses: the mean and the
    seed-to-seed standard error with several seeds, a run's own error with one,
    nothing with none; a seed without a value makes the mean undefined, or with
    require_all=False is left out."""
    from fpd_fv.sweep import seed_mean

    m, e, n = seed_mean([1.0, 2.0, 4.0])
    assert n == 3 and m == pytest.approx(7 / 3)
    assert e == pytest.approx(np.std([1.0, 2.0, 4.0], ddof=1) / np.sqrt(3))
    assert seed_mean([5.0], [0.25]) == (5.0, 0.25, 1)
    assert seed_mean([5.0]) == (5.0, None, 1)
    assert seed_mean([None, float("nan"), 3.0, 5.0], [1, 1, 9, 9]) == (None, None, 4)
    assert seed_mean([None, float("nan"), 3.0, 5.0], [1, 1, 9, 9],
                     require_all=False) == (4.0, 1.0, 2)
    assert seed_mean([None, 5.0], [1, 0.5], require_all=False) == (5.0, 0.5, 1)
    assert seed_mean([]) == (None, None, 0) == seed_mean([None], require_all=False)
    assert seed_mean([None]) == (None, None, 1)


def test_one_run_length_rule():
    """travel_t_end: (1 L left out + travel) L / V, for a prescribed V or at the drag
    guessed from F; a method without a drag guess is sized at the lone probe's drag;
    the lone probe's rule counts viscous times."""
    from fpd_fv.calibration import viscous_t_end
    from fpd_fv.friction import friction
    from fpd_fv.profile import shape_factors
    from fpd_fv.sweep import guessed_ratio, travel_t_end

    assert travel_t_end(2.0, 128, V=0.01) == 3 * 128 / 0.01
    assert travel_t_end(2.0, 128, V=0.01, skip=0.0, t_max=1e4) == 1e4
    om, om2 = shape_factors(8.96, 1.0)
    V = om2 / om * 0.5 / (friction(128, 8.96, 1.0)[0] * 4.0)
    assert travel_t_end(1.0, 128, 0.5, 4.0, digits=6) == pytest.approx(2 * 128 / V, rel=1e-9)
    assert guessed_ratio("no such method", 0.6) == 1.0
    assert viscous_t_end(256, 12, 30000.0, digits=-3) == 30000.0  # 19 920 -> the floor
    assert viscous_t_end(512, 12, 30000.0, digits=-3) == 80000.0
    assert viscous_t_end(64, 7.2, 1500.0) == 1500.0


def test_fig3_run_lengths_follow_the_guessed_thinning_curve():
    """scripts/fig3_force_thinning.py sizes each run at the drag of its thinning guess:
    the guess passes through its table, is geometric between neighbours in log F, is
    held beyond the ends, and a run's length is proportional to the guessed drag over
    F."""
    import importlib.util
    import math
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("fig3", root / "scripts" / "fig3_force_thinning.py")
    fig3 = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fig3)
    for method, table in fig3.RATIO_GUESS.items():
        for (F0, r0), (F1, r1) in zip(table[:-1], table[1:]):
            assert fig3.guessed_thinning(method, F0) == pytest.approx(r0)
            mid = fig3.guessed_thinning(method, math.sqrt(F0 * F1))
            assert min(r0, r1) <= mid <= max(r0, r1)
            assert mid == pytest.approx(math.sqrt(r0 * r1))
        assert fig3.guessed_thinning(method, table[0][0] / 10) == pytest.approx(table[0][1])
        assert fig3.guessed_thinning(method, table[-1][0] * 10) == pytest.approx(table[-1][1])
    # a slower guess means a longer run, in proportion (below the cap)
    t1 = fig3.run_length("rd", 128, 1.0, 2.0, 0.0, math.inf)
    t2 = fig3.run_length("rd", 128, 2.0, 2.0, 0.0, math.inf)
    assert t1 / t2 == pytest.approx(2 * 4.8 / 4.2, rel=1e-2)  # t_end rounded to 100


def test_numpy_scalars_are_written_as_plain_numbers(tmp_path):
    import numpy as np

    p = tmp_path / "t.csv"
    merge_study_csv(p, [row(phi=np.float64(0.65), C_D=np.float64(900.0), seed=np.int64(2),
                            stuck=np.bool_(False))])
    r = read_study_csv(p)[0]
    assert (r["phi"], r["C_D"], r["seed"], r["stuck"]) == (0.65, 900.0, 2, False)
    assert "np." not in p.read_text()


def test_plot_study_seed_means_and_figure(tmp_path):
    """scripts/plot_study.py: seed means of the committed table with the rule of
    `fpd_fv fit` (a stuck seed makes the point stuck; the others average with the
    seed-to-seed error), the collapse table and the figures, from the table alone."""
    import csv
    import math

    rows = [row(seed=1, C_D=900.0, dV_over_V=0.5), row(seed=2, C_D=1100.0, dV_over_V=0.7),
            row(phi=0.6, seed=1, C_D=500.0), row(phi=0.6, seed=2, C_D=None, stuck=True),
            row(method="rd", seed=1, C_D=80.0, converged=False),
            row(L=128, seed=1, C_D=700.0)]
    merge_study_csv(tmp_path / "drag_vs_phi.csv", rows)
    run_plot_study(tmp_path)
    assert (tmp_path / "drag_vs_phi_all.png").stat().st_size > 10000
    assert (tmp_path / "collapse_by_L.png").stat().st_size > 10000

    means = list(csv.DictReader(open(tmp_path / "drag_vs_phi_seed_means.csv")))
    fpd = next(m for m in means if m["method"] == "fpd" and m["L"] == "64"
               and float(m["phi"]) > 0.65)
    assert (fpd["n_runs"], fpd["n_stuck"]) == ("2", "0")
    assert float(fpd["C_D_ratio"]) == pytest.approx(1000.0 / 19.5)
    assert float(fpd["C_D_ratio_err"]) == pytest.approx(100.0 * math.sqrt(2) / 19.5 / math.sqrt(2))
    assert float(fpd["dV_over_V"]) == pytest.approx(0.6)
    assert float(fpd["dV_over_V_err"]) == pytest.approx(0.1)
    stuck = next(m for m in means if m["method"] == "fpd" and float(m["phi"]) == 0.6)
    assert (stuck["n_runs"], stuck["n_stuck"], stuck["C_D_ratio"]) == ("2", "1", "")
    rd = next(m for m in means if m["method"] == "rd")
    # a single run: its own statistical error (row(): C_D_err = 40)
    assert float(rd["C_D_ratio_err"]) == pytest.approx(40.0 / 19.5)
    assert rd["dV_over_V_err"] == "" and rd["n_not_converged"] == "1"
    # the collapse: FPD at Phi = 0.65 from L = 64 (two seeds) and L = 128 (one)
    col = list(csv.DictReader(open(tmp_path / "collapse_by_L.csv")))
    assert [(c["method"], c["Ls"]) for c in col] == [("fpd", "64 128")]
    assert float(col[0]["max_over_min"]) == pytest.approx(1000.0 / 700.0, rel=1e-4)


def force_row(seed=1, fluid=-0.3, solid=-0.68, **kw):
    r = {"method": "fpd", "L": 128, "phi": 0.6509, "seed": seed, "F": 0.5,
         "fluid_force_x_mean": fluid, "fluid_force_abs_x_mean": abs(fluid),
         "fluid_force_abs_mean": abs(fluid) + 0.02, "solid_force_x_mean": solid,
         "solid_force_abs_x_mean": abs(solid), "solid_force_abs_mean": abs(solid) + 0.01,
         "total_force_x_mean": fluid + solid, "total_force_abs_x_mean": abs(fluid + solid),
         "total_force_abs_mean": abs(fluid + solid), "steady_drift": 0.1}
    r.update(kw)
    return r


def test_force_table_has_its_columns_and_refuses_a_table_of_other_columns(tmp_path):
    from fpd_fv.sweep import FORCE_COLUMNS

    p = tmp_path / "drag_vs_phi_forces.csv"
    # a study row carries the force keys too: the force table keeps only its columns
    merge_study_csv(p, [{**row(), **force_row()}], FORCE_COLUMNS)
    assert p.read_text().splitlines()[0] == ",".join(FORCE_COLUMNS)
    back = read_study_csv(p)[0]
    assert back["solid_force_abs_x_mean"] == 0.68 and back["seed"] == 1
    with pytest.raises(ValueError, match="columns"):
        merge_study_csv(p, [row()])  # the study columns into the force table
    assert read_study_csv(p)[0] == back  # nothing written


def test_plot_study_force_means_and_figure(tmp_path):
    """scripts/plot_study.py with a force table beside the study table: seed means of
    the forces with the seed-to-seed error, and the force figure."""
    import csv

    from fpd_fv.sweep import FORCE_COLUMNS

    merge_study_csv(tmp_path / "drag_vs_phi.csv", [row(L=128, seed=1), row(L=128, seed=2)])
    merge_study_csv(tmp_path / "drag_vs_phi_forces.csv",
                    [force_row(seed=1, fluid=-0.25, solid=-0.73),
                     force_row(seed=2, fluid=-0.35, solid=-0.63),
                     force_row(phi=0.3, fluid=-0.9, solid=-0.08)], FORCE_COLUMNS)
    run_plot_study(tmp_path)
    assert (tmp_path / "force_decomposition.png").stat().st_size > 10000
    means = list(csv.DictReader(open(tmp_path / "drag_vs_phi_forces_seed_means.csv")))
    assert [(m["phi"], m["n_runs"]) for m in means] == [("0.3", "1"), ("0.6509", "2")]
    two = means[1]
    assert float(two["fluid_force_abs_x_mean"]) == pytest.approx(0.30)
    assert float(two["fluid_force_abs_x_mean_err"]) == pytest.approx(0.05)
    assert float(two["solid_force_x_mean"]) == pytest.approx(-0.68)
    assert means[0]["solid_force_abs_x_mean_err"] == ""


def test_plot_study_force_sweeps_seed_means_yield_and_figure(tmp_path):
    """scripts/plot_study.py with a force-sweep table drag_vs_F.csv: seed means per F,
    the yield bracket of each sweep (every seed stuck at 0.1; one stuck seed at 0.5
    makes that point stuck, not moving; both move at 1) and figure 7."""
    import csv
    import json

    merge_study_csv(tmp_path / "drag_vs_phi.csv", [row(seed=1), row(seed=2, C_D=1100.0)])
    sweep = [row(method="rd", F=0.1, seed=1, C_D=None, stuck=True),
             row(method="rd", F=0.1, seed=2, C_D=None, stuck=True),
             row(method="rd", F=0.5, seed=1, C_D=None, stuck=True),
             row(method="rd", F=0.5, seed=2, C_D=120.0, dV_over_V=0.5),
             row(method="rd", F=1.0, seed=1, C_D=80.0, dV_over_V=0.4),
             row(method="rd", F=1.0, seed=2, C_D=100.0, dV_over_V=0.6)]
    merge_study_csv(tmp_path / "drag_vs_F.csv", sweep)
    run_plot_study(tmp_path)
    assert (tmp_path / "drag_vs_F_all.png").stat().st_size > 10000
    means = {float(m["F"]): m for m in csv.DictReader(open(tmp_path / "drag_vs_F_seed_means.csv"))}
    assert sorted(means) == [0.1, 0.5, 1.0]
    assert (means[0.5]["n_stuck"], means[0.5]["C_D_ratio"]) == ("1", "")
    assert float(means[1.0]["C_D_ratio"]) == pytest.approx(90.0 / 19.5)
    assert float(means[1.0]["C_D_ratio_err"]) == pytest.approx(10.0 / 19.5)
    assert float(means[1.0]["dV_over_V"]) == pytest.approx(0.5)
    y = json.loads((tmp_path / "drag_vs_F_yield.json").read_text())
    b = y["rd_L64_phi0.651"]
    assert (b["F_stuck"], b["F_moving"]) == (0.1, 1.0)  # rows without a state: lab frame
    assert b["rule"].startswith("lab frame") and b["lab"] == {"F_stuck": 0.1,
                                                              "F_moving": 1.0}
    assert (b["n_runs"], b["forces"], b["seeds"]) == (6, [0.1, 0.5, 1.0], [1, 2])
    assert b["relative"]["n_runs"] == 0


def test_yield_bracket_by_state_tells_block_motion_from_flow(tmp_path):
    """RD rows whose lab-frame probe moves at every F (the jammed block slides) but
    whose state is stuck at small F: the bracket is judged by the state, creep is
    neither stuck nor flowing, and the lab-frame bracket is kept beside it."""
    import json

    merge_study_csv(tmp_path / "drag_vs_phi.csv", [row(seed=1), row(seed=2, C_D=1100.0)])
    st = {0.02: ("stuck", "stuck"), 0.05: ("stuck", "creep"), 0.1: ("creep", "flowing"),
          0.2: ("flowing", "flowing")}
    merge_study_csv(tmp_path / "drag_vs_F.csv", [
        row(method="rd", F=F, seed=k + 1, C_D=232.0, state=st[F][k],
            C_D_rel_source="friction balance") for F in st for k in (0, 1)])
    run_plot_study(tmp_path)
    b = json.loads((tmp_path / "drag_vs_F_yield.json").read_text())["rd_L64_phi0.651"]
    assert b["rule"].startswith("state")
    assert (b["F_stuck"], b["F_moving"]) == (0.02, 0.2)
    assert b["relative"]["creep_forces"] == [0.05, 0.1]
    assert b["lab"] == {"F_stuck": None, "F_moving": 0.02}


def test_study_scripts_refuse_a_force_or_travel_they_cannot_run(tmp_path, capsys):
    """fig3 and fig4 --F outside the mode's forces exit 2 naming it; --travel and --t-max out of
    range are usage errors (2) in fig3, and --travel in fig4; nothing is written."""
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]

    def load(name):
        spec = importlib.util.spec_from_file_location(name, root / "scripts" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod

    fig3, fig4 = load("fig3_force_thinning"), load("fig4_maps")
    out = tmp_path / "out"
    for fig in (fig3, fig4):
        with pytest.raises(SystemExit) as exc:
            fig.main(["--F", "0.03", "--out", str(out)])
        assert exc.value.code == 2
        assert "--F 0.03: not in this mode's forces" in capsys.readouterr().err
    for bad in (["--travel", "0"], ["--t-max", "100"]):
        with pytest.raises(SystemExit) as exc:
            fig3.main([*bad, "--out", str(out)])
        assert exc.value.code == 2
    assert fig4.main(["--travel", "-1", "--out", str(out)]) == 2
    assert "--travel -1: a number of box lengths > 0" in capsys.readouterr().err
    assert not out.exists()


def test_fig2_box_sizes_are_those_of_the_chosen_methods(tmp_path):
    """fig2 --L is checked against the sizes of the methods it runs: RD alone runs
    L = 1024 and FPD refuses it with exit status 2; FPD runs L = 512 when asked (not by
    default), its t_end capped by --t-max."""
    import importlib.util
    from pathlib import Path

    from fpd_fv.config import tomllib

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("fig2", root / "scripts" / "fig2_drag_vs_phi.py")
    fig2 = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fig2)
    with pytest.raises(SystemExit) as exc:
        fig2.main(["--L", "1024", "--methods", "fpd", "--out", str(tmp_path / "a")])
    assert exc.value.code == 2
    assert fig2.main(["--L", "512", "--methods", "rd", "--phi", "0.65", "--plot-only",
                      "--out", str(tmp_path / "b")]) == 0
    sweep = tomllib.loads((tmp_path / "b" / "sweep" / "sweep.toml").read_text())
    assert [(p["method"], p["L"], p["phi"]) for p in sweep["points"]] == [("rd", 512, 0.65)]
    t_end = {}
    for t_max in (1.5e6, 4e6):  # 9 L of travel at the guessed drag: beyond the default cap
        out = tmp_path / f"c{t_max:g}"
        assert fig2.main(["--L", "512", "--methods", "fpd", "--phi", "0.65", "--plot-only",
                          "--travel", "8", "--t-max", str(t_max), "--out", str(out)]) == 0
        p, = tomllib.loads((out / "sweep" / "sweep.toml").read_text())["points"]
        assert (p["method"], p["L"]) == ("fpd", 512)
        t_end[t_max] = p["run"]["t_end"]
    assert t_end[1.5e6] == 1.5e6 < t_end[4e6] <= 4e6


def test_fig2_runs_the_near_jamming_fractions_only_when_asked(tmp_path):
    """--phi 0.71 0.72 (NEAR_JAMMING_PHIS) is accepted and sized longer than 0.7 along
    the guessed law; the full scan without --phi stays the study's list; the
    collapse keeps a 0.71 row at its own nominal fraction instead of moving it to 0.7."""
    import importlib.util
    from pathlib import Path

    from fpd_fv.collapse import size_collapse
    from fpd_fv.config import tomllib
    from fpd_fv.sweep import DRAG_GUESS, NEAR_JAMMING_PHIS, STUDY_PHIS

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("fig2", root / "scripts" / "fig2_drag_vs_phi.py")
    fig2 = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fig2)
    assert fig2.main(["--L", "128", "--methods", "fpd", "--phi", "0.7", "0.71", "0.72",
                      "--plot-only", "--travel", "4", "--t-max", "1e8",
                      "--out", str(tmp_path / "a")]) == 0
    pts = tomllib.loads((tmp_path / "a" / "sweep" / "sweep.toml").read_text())["points"]
    assert [p["phi"] for p in pts] == [0.7, 0.71, 0.72]
    t = [p["run"]["t_end"] for p in pts]
    assert t[0] < t[1] < t[2]
    assert fig2.main(["--L", "128", "--methods", "fpd", "--plot-only",
                      "--out", str(tmp_path / "b")]) == 0
    pts = tomllib.loads((tmp_path / "b" / "sweep" / "sweep.toml").read_text())["points"]
    assert sorted({p["phi"] for p in pts}) == list(STUDY_PHIS)
    rows = [{"method": "fpd", "L": L, "F": 0.5, "phi": phi, "seed": 1, "C_D_ratio": 200.0,
             "C_D_err": 100.0, "C_D": 2000.0, "C_D1": 10.0, "stuck": False}
            for L, phi in ((128, 0.7093), (256, 0.7105))]
    points, summary = size_collapse(rows, DRAG_GUESS, STUDY_PHIS + NEAR_JAMMING_PHIS)
    assert {p["phi_nominal"] for p in points} == {0.71}
    assert [s["phi_nominal"] for s in summary] == [0.71]
