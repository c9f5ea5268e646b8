"""FPD with host particles: momentum, force balance, and smoke runs through the CLI."""
import json

import numpy as np
import pytest

from fpd_fv.cli import main
from fpd_fv.config import Case
from fpd_fv.methods.fpd import FPD
from fpd_fv.simulation import initial_state, interactions_for


@pytest.mark.parametrize("phi", [0.3, 0.65])
def test_dense_fpd_keeps_total_momentum_zero(phi):
    c = Case.from_dict({"method": "fpd", "system": {"L": 64, "phi": phi, "seed": 2},
                        "drive": {"F": 0.5}})
    pos, radius, counts = initial_state(c)
    assert abs(counts["phi"] - phi) < 0.03
    m = FPD(c, pos, radius, interactions_for(c, radius))
    for _ in range(30):
        m.step(1.0)
    px, py = m.momentum()
    # overlapping starts push hard: pair forces are O(1) per contact, yet they cancel
    f = m.pair_force
    assert np.abs(f).max() > 0.1
    assert abs(f.sum(axis=0)).max() < 1e-12 * np.abs(f).max() * len(radius)
    scale = (m.F + np.abs(f).sum()) * m.t * 64 ** 2
    assert abs(px) < 1e-13 * scale and abs(py) < 1e-13 * scale


@pytest.mark.parametrize("method", ["fpd"])  # RD: tests/test_rd.py
@pytest.mark.parametrize("phi", [0.3, 0.65])
def test_smoke_dense_run_moves_probe_and_writes_summary(tmp_path, method, phi):
    d = tmp_path / f"{method}{phi}"
    d.mkdir()
    (d / "case.toml").write_text(
        f'method = "{method}"\n[system]\nL = 64\nphi = {phi}\n[run]\nt_end = 60.0\n')
    assert main([str(d)]) == 0
    s = json.loads((d / "output" / "summary.json").read_text())
    assert s["N"] > 5 and s["N_A"] + s["N_B"] == s["N"]
    import xarray as xr

    with xr.open_dataset(d / "output" / "probe.nc") as p:
        moved = np.hypot(p.x[-1] - p.x[0], p.y[-1] - p.y[0])
    assert float(moved) > 0.01


def _dense_start_up(dt_max, T=300.0):
    c = Case.from_dict({"method": "fpd", "system": {"L": 64, "phi": 0.5},
                        "run": {"dt_max": dt_max}})
    pos, radius, _ = initial_state(c)
    m = FPD(c, pos, radius, interactions_for(c, radius))
    x0 = m.pos[0].copy()
    dt = c.run.dt_init
    while m.t < T - 1e-9:
        dt = min(c.run.dt_max, dt, m.max_dt(c.run.cfl, c.run.max_disp))
        h = min(dt, T - m.t)
        m.step(h)
        dt = h * c.run.dt_growth
    return m.pos.copy(), np.hypot(*(m.pos[0] - x0))


def test_dense_fpd_converges_in_dt_and_the_default_is_accurate():
    # the start-up of a dense suspension (collisions, relaxing overlaps) against a run
    # at dt_max = 0.25 of the default scheme: measured max position errors 4.6e-4
    # (dt_max = 0.5), 1.4e-3 (1), 2.0e-2 (16) and 2.4e-2 at the default 64 (1.8 % of
    # the probe's travel of 1.29: the growing dt is large while the start-up is still
    # fast; the previous scheme gave 3.6e-3 at 1 and 3.4e-2 at 16).  The start-up lies
    # inside the discarded transient; the steady motion is accurate to 0.04 % at the
    # default (tests/test_fpd_dt.py, scripts/dt_accuracy.py).
    ref, travel = _dense_start_up(0.25)
    assert travel > 0.5
    e = {d: np.abs(_dense_start_up(d)[0] - ref).max() for d in (0.5, 1.0, 64.0)}
    assert e[1.0] / e[0.5] > 2.5  # converging at about second order
    default = Case.from_dict({"method": "fpd", "system": {"phi": 0.5}}).run.dt_max
    assert default == 64.0
    assert e[1.0] < 0.002 * travel
    assert e[64.0] < 0.025 * travel


def test_solver_window_continues_a_run_as_its_own_loop_does(tmp_path):
    """scripts/solver_window.py steps a run's checkpoint under the case's own settings
    exactly as the run loop does when the run is extended (the probe's x at the window's
    end agrees to 1e-9 a_p), so a tighter setting's difference over the same window is
    the scheme's; the tighter one here moves the probe differently but by little."""
    import importlib.util
    from pathlib import Path

    import xarray as xr

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("sw", root / "scripts" / "solver_window.py")
    sw = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sw)
    assert sw.changes_of("rtol1e-5") == {"solver.rtol": 1e-5}
    assert sw.changes_of("dt16") == {"run.dt_max": 16.0}
    assert sw.changes_of("solver.rtol=3e-4,run.dt_max=32") == {"solver.rtol": 3e-4,
                                                               "run.dt_max": 32.0}
    d = tmp_path / "run"
    d.mkdir()
    toml = 'method = "fpd"\n[system]\nL = 64\nphi = 0.5\nseed = 3\n[run]\nt_end = {}\n'
    (d / "case.toml").write_text(toml.format(600.0))
    assert main([str(d)]) == 0
    out = tmp_path / "w.csv"
    assert sw.main([str(d), "--T", "300", "--settings", "case", "dt4", "--out", str(out)]) == 0
    rows = list(__import__("csv").DictReader(out.open()))
    assert [r["setting"] for r in rows] == ["case", "dt4"]
    (d / "case.toml").write_text(toml.format(900.0))
    assert main([str(d)]) == 0
    with xr.open_dataset(d / "output" / "probe.nc") as p:
        x = p.x.values
        dx_run = float(x[-1] - p.x.sel(t=600.0, method="nearest").values)
    dx_case, dx_dt4 = float(rows[0]["dx"]), float(rows[1]["dx"])
    assert abs(dx_run) > 0.05
    assert abs(dx_case - dx_run) < 1e-9 * 8.96
    assert dx_dt4 != dx_case and abs(dx_dt4 - dx_case) < 0.05 * abs(dx_case)


def test_time_windows_split_a_runs_travel_without_loss(tmp_path):
    """scripts/time_windows.py: the windows tile the record, their displacements add up
    to the probe's whole travel, and per window C_D = F_eff / V and C_D_rel = F_eff /
    V_rel with the run's own F_eff and C_D/C_D^(1) with its own C_D^(1) (summary.json)."""
    import csv
    import importlib.util
    from pathlib import Path

    import xarray as xr

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("tw", root / "scripts" / "time_windows.py")
    tw = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tw)
    d = tmp_path / "run"
    d.mkdir()
    (d / "case.toml").write_text('method = "fpd"\n[system]\nL = 64\nphi = 0.4\nseed = 2\n'
                                 '[run]\nt_end = 800.0\n')
    assert main([str(d)]) == 0
    out = tmp_path / "w.csv"
    assert tw.main([str(d), "--width", "200", "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 4 and any(float(r["V"]) > 0 for r in rows)
    with xr.open_dataset(d / "output" / "probe.nc") as p:
        total = float(p.x.values[-1] - p.x.values[0])
    summary = json.loads((d / "output" / "summary.json").read_text())
    F_eff, C_D1 = summary["F_eff"], summary["C_D1"]
    assert abs(sum(float(r["dx"]) for r in rows) - total) < 1e-4 * abs(total)
    for a, b in zip(rows, rows[1:]):
        assert a["t1"] == b["t0"]
    for r in rows:
        if float(r["V"]) > 0:
            assert abs(float(r["C_D"]) * float(r["V"]) / F_eff - 1) < 1e-4
            assert abs(float(r["C_D"]) / float(r["C_D_ratio"]) / C_D1 - 1) < 1e-4
        if float(r["V_rel"]) > 0:
            assert abs(float(r["C_D_rel"]) * float(r["V_rel"]) / F_eff - 1) < 1e-4
