"""The divergence-law fit (fpd_fv.fit): recovery of known (Phi_J, alpha) from noisy
synthetic ratios within the quoted errors, the shared-Phi_J fit, the error scaling,
the selection of points, and ``fpd_fv fit`` on a sweep table."""
import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from fpd_fv.fit import (divergence_law, fit_fixed, fit_free, fit_rows, fit_shared,
                        format_fit, points_from_rows)

PHI = np.array([0.3, 0.4, 0.5, 0.55, 0.6, 0.63, 0.65, 0.67])


def synthetic(phi_J, alpha, rel_err, seed):
    rng = np.random.default_rng(seed)
    r = divergence_law(PHI, phi_J, alpha)
    return PHI, r * np.exp(rel_err * rng.standard_normal(len(PHI))), r * rel_err


def test_law():
    assert divergence_law(0.0, 0.8, 2.0) == 1.0
    assert divergence_law(0.4, 0.8, 2.0) == pytest.approx(4.0)


def test_exact_data_is_recovered_exactly():
    phi, r, e = synthetic(0.72, 2.5, 0.0, 0)
    f = fit_free(phi, r, 0.02 * r)
    assert f.phi_J == pytest.approx(0.72, rel=1e-8)
    assert f.alpha == pytest.approx(2.5, rel=1e-7)
    assert f.chi2 < 1e-12 and f.dof == len(PHI) - 2


def test_errors_cover_the_truth_over_seeds():
    # the quoted 1-sigma errors are right: the pull (fit - truth)/err scatters with
    # unit width over independent noisy data sets
    pulls = []
    for seed in range(40):
        f = fit_free(*synthetic(0.72, 2.5, 0.03, seed))
        pulls.append(((f.phi_J - 0.72) / f.phi_J_err, (f.alpha - 2.5) / f.alpha_err))
        assert f.phi_J > PHI.max()
    pulls = np.array(pulls)
    assert np.all(np.abs(pulls.mean(axis=0)) < 0.6)
    assert np.all((0.6 < pulls.std(axis=0)) & (pulls.std(axis=0) < 1.5))


def test_scaled_errors_grow_with_underestimated_errors():
    phi, r, e = synthetic(0.72, 2.5, 0.05, 3)
    f = fit_free(phi, r, e / 5)  # errors quoted 5x too small: chi2/dof ~ 25
    assert f.chi2 / f.dof > 5
    assert f.alpha_err_scaled == pytest.approx(f.alpha_err * math.sqrt(f.chi2 / f.dof))


def test_shared_phi_J():
    a = synthetic(0.75, 3.0, 0.01, 1)
    b = synthetic(0.75, 1.2, 0.01, 2)
    sh = fit_shared({"fpd": a, "rd": b})
    assert sh.phi_J == pytest.approx(0.75, abs=4 * sh.phi_J_err)
    assert sh.alpha["fpd"] == pytest.approx(3.0, abs=4 * sh.alpha_err["fpd"])
    assert sh.alpha["rd"] == pytest.approx(1.2, abs=4 * sh.alpha_err["rd"])
    assert sh.dof == 2 * len(PHI) - 3
    # a shared fit is at least as constrained on phi_J as either free fit
    assert sh.phi_J_err <= fit_free(*a).phi_J_err * 1.0001
    # a group of one point is left out: it would only set its own alpha
    one = tuple(np.asarray(x)[:1] for x in synthetic(0.75, 2.0, 0.01, 3))
    sh1 = fit_shared({"fpd": a, "rd": b, "one": one})
    assert "one" not in sh1.n and sh1.phi_J == sh.phi_J and sh1.dof == sh.dof


def test_fixed_phi_J_recovers_alpha_and_tells_a_wrong_phi_J():
    """With Phi_J given, alpha alone: exact data at the true Phi_J give alpha exactly
    and chi2 = 0; a wrong Phi_J gives a worse chi2; noisy data give alpha within its
    error over seeds (pulls of unit width); points at or above Phi_J are counted."""
    phi, r, _ = synthetic(0.73, 2.0, 0.0, 0)
    f = fit_fixed(phi, r, 0.02 * r, 0.73)
    assert f.alpha == pytest.approx(2.0, rel=1e-12) and f.chi2 < 1e-20
    assert f.phi_J == 0.73 and f.phi_J_err == 0.0 and f.dof == len(PHI) - 1
    wrong = fit_fixed(phi, r, 0.02 * r, 0.76)
    assert wrong.chi2 > 100 and wrong.alpha != pytest.approx(2.0, rel=0.05)
    pulls = [(fit_fixed(*synthetic(0.73, 2.0, 0.03, k), 0.73).alpha - 2.0)
             / fit_fixed(*synthetic(0.73, 2.0, 0.03, k), 0.73).alpha_err for k in range(40)]
    assert abs(np.mean(pulls)) < 0.5 and 0.6 < np.std(pulls) < 1.5
    g = fit_fixed(phi, r, 0.02 * r, 0.66)  # 0.67 lies above: left out and counted
    assert g.above_phi_J == 1 and g.n == len(PHI) - 1 and g.phi_max < 0.66
    with pytest.raises(ValueError, match="no usable point"):
        fit_fixed(phi, r, 0.02 * r, 0.2)
    with pytest.raises(ValueError, match="area fraction"):
        fit_fixed(phi, r, 0.02 * r, 1.2)


def rows_for(method, phi, r, e, **extra):
    return [{"method": method, "status": "finished", "phi": p, "phi_realised": p,
             "C_D_ratio": x, "C_D_ratio_err": y, "stuck": 0, **extra}
            for p, x, y in zip(phi, r, e)]


def test_selection_of_points():
    rows = rows_for("fpd", *synthetic(0.72, 2.5, 0.01, 0), L=64)
    rows += rows_for("rd", *synthetic(0.72, 1.0, 0.01, 1), L=64)
    rows += [{"method": "rd", "status": "finished", "phi": 0.7, "stuck": 1,
              "C_D_ratio": None, "C_D_ratio_err": None, "L": 64},
             {"method": "rd", "status": "partial", "phi": 0.69, "L": 64}]
    g = points_from_rows(rows, phi_min={"rd": 0.5})
    assert sorted(g) == ["fpd", "rd"]
    assert len(g["fpd"][0]) == len(PHI) and g["rd"][0].min() >= 0.5
    g = points_from_rows(rows, by=("method", "L"), where={"L": "64"})
    assert sorted(g) == ["fpd/L=64", "rd/L=64"]
    assert points_from_rows(rows, where={"L": "128"}) == {}
    more = rows + rows_for("fpd", *synthetic(0.72, 2.5, 0.01, 2), L=128)
    more += rows_for("fpd", *synthetic(0.72, 2.5, 0.01, 3), L=256)
    g = points_from_rows(more, by=("method", "L"), where={"L": "64, 128", "method": "fpd"})
    assert sorted(g) == ["fpd/L=128", "fpd/L=64"]  # either of the values given
    g = points_from_rows(rows, phi_max=0.6)
    assert g["fpd"][0].max() <= 0.6 < PHI.max()
    g = points_from_rows(rows, phi_max={"rd": 0.6})
    assert g["fpd"][0].max() == PHI.max() and g["rd"][0].max() <= 0.6
    res = fit_rows(rows, phi_max={"fpd": 0.65})
    assert res["selection"]["phi_max"] == {"fpd": 0.65}
    assert res["free"]["fpd"]["phi_max"] <= 0.65


def test_fit_rows_and_table():
    rows = rows_for("fpd", *synthetic(0.72, 2.5, 0.01, 0))
    rows += rows_for("rd", *synthetic(0.72, 1.0, 0.01, 1))[:2]  # too few for a free fit
    res = fit_rows(rows)
    assert "fpd" in res["free"] and "rd" in res["skipped"]
    assert res["shared"]["n"] == {"fpd": len(PHI), "rd": 2}
    text = format_fit(res)
    assert "| fpd | free |" in text and "| rd | shared Φ_J |" in text
    json.dumps(res, allow_nan=False)
    # a group of one point only sets its own alpha: it is left out of the shared fit
    # (noted), and the shared Phi_J and chi2 are those without it
    one = rows + rows_for("fpd", *synthetic(0.72, 2.5, 0.01, 4), L=512)[:1]
    for r in rows:
        r.setdefault("L", 64)
    split = fit_rows(one, by=("method", "L"))
    base = fit_rows(rows, by=("method", "L"))
    assert "fpd/L=512" not in split["shared"]["n"]
    assert "fpd/L=512 (shared)" in split["skipped"]
    assert split["shared"]["phi_J"] == base["shared"]["phi_J"]


def test_fit_command_on_a_csv(tmp_path):
    rows = rows_for("fpd", *synthetic(0.72, 2.5, 0.01, 0))
    rows += rows_for("rd", *synthetic(0.70, 1.0, 0.01, 1))
    path = tmp_path / "sweep.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    out = subprocess.run([sys.executable, "-m", "fpd_fv", "fit", str(path), "--mode",
                          "free"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    res = json.loads((tmp_path / "fit.json").read_text())
    assert res["free"]["fpd"]["phi_J"] == pytest.approx(0.72, abs=0.01)
    assert res["free"]["rd"]["alpha"] == pytest.approx(1.0, abs=0.1)
    assert (tmp_path / "fit.md").read_text().startswith("Model:")
    assert "| fpd | free |" in out.stdout
    # a published Phi_J: alpha alone per method, beside the free fits
    out = subprocess.run([sys.executable, "-m", "fpd_fv", "fit", str(path), "--phi-j",
                          "0.72"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    res = json.loads((tmp_path / "fit.json").read_text())
    assert res["selection"]["phi_J_fixed"] == 0.72
    assert res["fixed"]["fpd"]["alpha"] == pytest.approx(2.5, abs=0.05)
    assert "| fpd | Φ_J fixed | 0.7200 (given) |" in out.stdout
    # rd's points reach 0.67 < 0.7 but its data follow Phi_J = 0.70: worse chi2
    assert res["fixed"]["rd"]["chi2"] > res["free"]["rd"]["chi2"]
    bad = subprocess.run([sys.executable, "-m", "fpd_fv", "fit", str(path), "--phi-j",
                          "1.5"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--phi-j" in bad.stderr


def test_stuck_points_are_never_fitted_and_unconverged_ones_are_flagged():
    rows = rows_for("fpd", *synthetic(0.72, 2.5, 0.01, 0))
    rows[-2]["converged"] = 0
    # a creeping probe reported stuck keeps no C_D by the rule, but even a table row
    # that carries a (meaningless) ratio must not enter the fit and pin phi_J
    rows.append({"method": "fpd", "status": "finished", "phi": 0.713, "phi_realised": 0.713,
                 "C_D_ratio": 1e4, "C_D_ratio_err": 1.0, "stuck": 1})
    res = fit_rows(rows, mode="free")
    assert res["free"]["fpd"]["n"] == len(PHI)
    assert res["free"]["fpd"]["phi_max"] == PHI.max()
    assert res["free"]["fpd"]["phi_J"] == pytest.approx(0.72, abs=0.01)
    assert res["not_converged"] == {"fpd": 1}
    assert res["groups"]["fpd"]["converged"].count(False) == 1
    assert "| fpd | free |" in format_fit(res) and "| 1 |" in format_fit(res)


def test_seeds_are_combined_into_their_mean_with_the_seed_to_seed_error():
    phi, r, e = synthetic(0.72, 2.5, 0.0, 0)
    rows = []
    for seed, f in ((1, 0.9), (2, 1.1), (3, 1.0)):
        rows += rows_for("fpd", phi, f * r, 0.001 * r, seed=seed, converged=1)
    rows[0]["converged"] = 0  # one seed of the first point did not converge
    res = fit_rows(rows, mode="free")
    g = res["groups"]["fpd"]
    assert len(g["phi"]) == len(PHI)  # one point per phi, not three
    np.testing.assert_allclose(g["ratio"], r, rtol=1e-12)
    # std of (0.9, 1.1, 1.0) r with ddof 1 is 0.1 r; over sqrt(3) seeds
    np.testing.assert_allclose(g["ratio_err"], 0.1 * r / math.sqrt(3), rtol=1e-12)
    assert g["converged"] == [False] + [True] * (len(PHI) - 1)
    # a stuck seed makes the combined point stuck: left out
    rows[1]["stuck"] = 1
    assert len(fit_rows(rows, mode="free")["groups"]["fpd"]["phi"]) == len(PHI) - 1


def test_seeds_combine_whatever_their_runs_measured_and_flagged():
    """Seeds of one point whose runs raised different quality flags (or ran for
    different times) are still one point: the flags and per-run columns are
    measurements, not parameters.  (They once split a point into a seed mean and a
    lone seed, fitted twice.)"""
    phi, r, e = synthetic(0.72, 2.5, 0.0, 0)
    rows = []
    for seed, f in ((1, 0.9), (2, 1.1), (3, 1.0)):
        rows += rows_for("fpd", phi, f * r, 0.001 * r, seed=seed, converged=1)
    for i, row in enumerate(rows):
        row["quality_flags"] = "short_travel" if i % 3 == 0 else ""
        row["steps"] = 1000 + i
    g = fit_rows(rows, mode="free")["groups"]["fpd"]
    assert len(g["phi"]) == len(PHI)
    np.testing.assert_allclose(g["ratio"], r, rtol=1e-12)


def test_fit_command_reads_a_study_table(tmp_path):
    """`fpd_fv fit docs/data/drag_vs_phi.csv`: one row per run (phi realised, booleans
    true/false, C_D_err in C_D units), combined into seed means; a stuck run's point
    is left out."""
    from fpd_fv.sweep import merge_study_csv

    phi, r, _ = synthetic(0.72, 2.5, 0.0, 0)
    C1 = 19.5
    rows = []
    for seed, f in ((1, 0.95), (2, 1.05)):
        for p, x in zip(phi, r):
            rows.append({"method": "fpd", "L": 64, "phi": p, "seed": seed, "N": 10,
                         "F": 0.5, "C_D": f * x * C1, "C_D_err": 0.01 * x * C1, "C_D1": C1,
                         "C_D_ratio": f * x, "travel_L": 2.0 + seed, "stuck": False,
                         "converged": seed == 1, "dV_over_V": 0.3,
                         "t_end": 1e4 * seed, "steps": 100 * seed, "dt_max": 16.0,
                         "wall_s": 1.0 * seed})
    rows[0].update(stuck=True, C_D=None, C_D_err=None, C_D_ratio=None)
    path = tmp_path / "drag_vs_phi.csv"
    merge_study_csv(path, rows)
    out = subprocess.run([sys.executable, "-m", "fpd_fv", "fit", str(path), "--mode",
                          "free", "--where", "L=64"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    res = json.loads((tmp_path / "fit.json").read_text())
    g = res["groups"]["fpd"]
    np.testing.assert_allclose(g["phi"], phi[1:])
    np.testing.assert_allclose(g["ratio"], r[1:], rtol=1e-12)
    # seed-to-seed error of (0.95, 1.05) x: std 0.0707 x over sqrt(2) = 0.05 x
    np.testing.assert_allclose(g["ratio_err"], 0.05 * r[1:], rtol=1e-9)
    assert g["converged"] == [False] * (len(PHI) - 1)
    assert res["free"]["fpd"]["phi_J"] == pytest.approx(0.72, abs=1e-6)


def test_yield_bracket_of_a_force_scan():
    from fpd_fv.fit import yield_bracket

    def scan(*pairs):
        return [{"F": F, "stuck": st} for F, st in pairs]

    # arrested below, flowing above; a point with one stuck seed in three is neither
    rows = scan((0.01, True), (0.05, True), (0.1, True), (0.1, False), (0.2, False),
                (0.5, False))
    assert yield_bracket(rows) == (0.05, 0.2)
    # the committed FPD L = 64 scan: creep at 0.02-0.1, arrest at 0.2, flow from 0.5:
    # bracketed above the arrest, never inverted
    rows = scan((0.02, "false"), (0.05, "false"), (0.1, "false"), (0.2, "true"),
                (0.5, "false"), (1.0, "false"))
    assert yield_bracket(rows) == (0.2, 0.5)
    assert yield_bracket(scan((0.02, False), (1.0, False))) == (None, 0.02)
    assert yield_bracket(scan((0.02, True), (1.0, True))) == (1.0, None)
    assert yield_bracket([]) == (None, None)
