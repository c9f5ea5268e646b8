"""The prescribed-velocity probe ([drive] mode = "velocity"): the constraint holds to
round-off, momentum stays zero, the force it takes is the force mode's drag at the
same speed (FPD, a slow twin) or the friction exactly (RD), and a resume after SIGKILL
repeats an uninterrupted run."""
import json
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from fpd_fv import simulation
from fpd_fv.calibration import calibration_case
from fpd_fv.config import Case
from fpd_fv.methods import get_method
from fpd_fv.simulation import initial_state, interactions_for

from test_kill_resume import assert_same_outputs, kill_at


def dense(method, V=0.01, transverse="free", scheme="implicit", L=64, phi=0.5):
    case = Case.from_dict({"method": {"name": method, "scheme": scheme},
                           "system": {"L": L, "phi": phi, "seed": 2},
                           "drive": {"mode": "velocity", "V": V, "transverse": transverse}})
    pos, rad, _ = initial_state(case)
    return get_method(method)(case, pos, rad, interactions_for(case, rad))


@pytest.mark.parametrize("transverse", ["free", "fixed"])
@pytest.mark.parametrize("scheme,dt", [("implicit", 2.0), ("explicit", 0.004)])
def test_fpd_constraint_holds_to_round_off_and_momentum_stays_zero(transverse, scheme, dt):
    m = dense("fpd", V=0.01, transverse=transverse, scheme=scheme)
    forces = []
    for _ in range(25):
        info = m.step(dt)
        forces.append(info.drive_fx)
        assert info.probe_vx == 0.01
        if transverse == "fixed":
            assert info.probe_vy == 0.0
        px, py = m.momentum()
        assert abs(px) < 1e-11 and abs(py) < 1e-11
    # the fluid's own profile average of v^{n+1} (before it is set to V) met V
    assert m.constraint_residual < 1e-14
    assert np.all(np.isfinite(forces)) and forces[-1] > 0
    if transverse == "free":
        assert info.drive_fy == 0.0
    else:
        assert info.drive_fy != 0.0  # the hosts push the probe sideways


def test_fpd_constraint_force_is_the_drive_that_gives_the_same_step():
    """The force the constraint found, applied in force mode from the same state,
    moves the probe at the prescribed V: velocity mode inverts force mode.

    At a constant dt (w = 1) force mode extrapolates its drive as 2 F^n - F^{n-1}, and
    the velocity-mode history holds no drive (F^{n-1} = 0), so F = lam / 2 gives the
    same right-hand side; tight solves make the two steps agree to 1e-9."""
    def tight(V=0.02):
        case = Case.from_dict({"system": {"L": 64, "phi": 0.5, "seed": 2},
                               "drive": {"mode": "velocity", "V": V},
                               "solver": {"rtol": 1e-12, "maxiter": 5000}})
        pos, rad, _ = initial_state(case)
        return get_method("fpd")(case, pos, rad, interactions_for(case, rad))

    m = tight()
    for _ in range(5):
        m.step(1.0)
    state = {k: np.array(v) for k, v in m.state_dict().items()}
    lam = m.step(1.0).drive_fx
    f = tight()
    f.load_state_dict(state)
    f._constraint = None
    f.F = lam / 2.0
    assert f.step(1.0).probe_vx == pytest.approx(0.02, rel=1e-9)
    g = tight()  # and a force other than lam does not
    g.load_state_dict(state)
    g._constraint = None
    g.F = 0.6 * lam
    assert abs(g.step(1.0).probe_vx / 0.02 - 1) > 1e-3


def test_rd_constraint_force_balances_friction_and_pair_forces():
    m = dense("rd", V=0.01, phi=0.65)
    ratio = m.Omega0p / m.Omega0
    for _ in range(400):
        info = m.step(0.5)
        assert info.probe_vx == 0.01
        # dV/dt = 0: (Omega'/Omega) F = zeta V - (Omega'/Omega) F^p
        assert ratio * info.drive_fx == pytest.approx(m.zeta_A * 0.01 - info.solid_fx,
                                                      rel=1e-12, abs=1e-15)
    assert info.probe_x == pytest.approx(m.pos[0, 0])


def test_rd_lone_probe_drag_is_its_friction(tmp_path):
    case = Case.from_dict({"method": "rd", "system": {"L": 64},
                           "drive": {"mode": "velocity", "V": 0.02},
                           "run": {"t_end": 500.0}})
    s = simulation.run_case(case, tmp_path / "out")
    assert s["C_D"] == pytest.approx(s["C_D1"], rel=1e-12)
    assert s["F_mean"] * s["Omega2_probe"] / s["Omega_probe"] == pytest.approx(
        s["C_D1"] * 0.02, rel=1e-12)
    assert s["stuck"] is False and s["drive_mode"] == "velocity"


def lone_twin(L, tmp_path):
    """(force-mode C_D^(1), velocity-mode C_D at the force mode's mean speed)."""
    force = calibration_case(L, "A")
    s = simulation.run_case(force, tmp_path / "force")
    d = force.to_dict()
    d["drive"] = {"mode": "velocity", "V": s["V_mean"]}
    sv = simulation.run_case(Case.from_dict(d), tmp_path / "velocity")
    assert sv["constraint_residual_max"] < 1e-14
    with xr.open_dataset(tmp_path / "velocity" / "probe.nc") as ds:
        assert ds["drive_fx"].attrs["units"] == "1"
        assert np.all(ds["vx"].values[1:] == s["V_mean"])
    return s["C_D"], sv["C_D"]


def test_fpd_lone_probe_at_its_force_mode_speed_gives_its_drag_L64(tmp_path):
    # measured: 19.4996 (force) against 19.4975 (velocity), -0.011 %
    C_force, C_vel = lone_twin(64, tmp_path)
    assert C_vel == pytest.approx(C_force, rel=5e-3)


@pytest.mark.slow
def test_fpd_lone_probe_at_its_force_mode_speed_gives_its_drag_L128(tmp_path):
    # measured: 9.4640 (force) against 9.4468 (velocity), -0.18 % (the two approach the
    # steady state from opposite sides within the calibration's t_end)
    C_force, C_vel = lone_twin(128, tmp_path)
    assert C_vel == pytest.approx(C_force, rel=5e-3)


CASE = """method = "{method}"
[system]
L = 64
phi = {phi}
seed = 3
[drive]
mode = "velocity"
V = 0.01
transverse = "{transverse}"
[run]
t_end = 120.0
[output]
particles_every = 5.0
fields_every = 20.0
means_every = 2.0
checkpoint_every = 0.05
"""


@pytest.mark.parametrize("method,phi,transverse", [("fpd", 0.4, "free"),
                                                   ("rd", 0.6, "fixed")])
def test_sigkill_then_resume_equals_uninterrupted(tmp_path, method, phi, transverse):
    text = CASE.format(method=method, phi=phi, transverse=transverse)
    dirs = []
    for name in ("ref", "killed"):
        d = tmp_path / name
        d.mkdir()
        (d / "case.toml").write_text(text)
        dirs.append(d)
    ref, case = dirs
    assert subprocess.run([sys.executable, "-m", "fpd_fv", str(ref)],
                          capture_output=True).returncode == 0
    n = json.loads((ref / "output" / "summary.json").read_text())["steps"]
    killed_at = [kill_at(case, int(n * f)) for f in (0.3, 0.6)]
    assert killed_at == sorted(killed_at) and killed_at[0] > 0
    p = subprocess.run([sys.executable, "-m", "fpd_fv", str(case)], capture_output=True)
    assert p.returncode == 0, p.stderr.decode()
    assert_same_outputs(ref, case)
