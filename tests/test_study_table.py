"""The study's data tables (docs/data/drag_vs_phi.csv, drag_vs_F.csv): exactly the
agreed columns, booleans as true/false, a missing C_D empty, and a rerun of a run
replacing its row rather than adding one."""
from fpd_fv.sweep import STUDY_COLUMNS, merge_study_csv, read_study_csv

HEADER = ("method,L,phi,seed,N,F,C_D,C_D_err,C_D1,C_D_ratio,travel_L,stuck,converged,"
          "dV_over_V,t_end,steps,dt_max,wall_s")


def row(method="fpd", L=64, phi=0.6509, seed=1, F=0.5, C_D=900.0, stuck=False, **kw):
    r = {"method": method, "L": L, "phi": phi, "seed": seed, "N": 14, "F": F, "C_D": C_D,
         "C_D_err": None if C_D is None else 40.0, "C_D1": 19.5,
         "C_D_ratio": None if C_D is None else C_D / 19.5, "travel_L": 2.3,
         "stuck": stuck, "converged": not stuck, "dV_over_V": None if stuck else 0.6,
         "t_end": 3e5, "steps": 18801, "dt_max": 16.0, "wall_s": 68.0}
    r.update(kw)
    return r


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
