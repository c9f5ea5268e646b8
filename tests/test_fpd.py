"""FPD coupling: exact spreading/averaging, momentum, and the two schemes on one probe."""
import numpy as np
import pytest

from fpd_fv.config import Case
from fpd_fv.methods.fpd import FPD
from fpd_fv.profile import Profiles, shape_factors


def case(L=64, F=0.5, **sections):
    d = {"method": {"name": "fpd", "scheme": sections.pop("scheme", "implicit")},
         "system": {"L": L}, "drive": {"F": F}}
    d.update(sections)
    return Case.from_dict(d)


def test_spreading_and_averaging_share_weights_exactly():
    L = 48
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, L, (5, 2))
    pos[0] = [0.2, L - 0.3]  # straddles both periodic edges
    radius = np.array([8.96, 6.4, 8.96, 6.4, 6.4])
    prof = Profiles(L, radius, 1.0, 1.0, 50.0)
    prof.update(pos)
    F = rng.standard_normal((5, 2))
    fx, fy = np.zeros((L, L)), np.zeros((L, L))
    prof.spread(F, fx, fy)
    assert fx.sum() == pytest.approx(F[:, 0].sum(), abs=1e-13)
    assert fy.sum() == pytest.approx(F[:, 1].sum(), abs=1e-13)
    # a uniform velocity is averaged to itself
    V = prof.average(np.full((L, L), 0.7), np.full((L, L), -0.2), np.zeros((5, 2)))
    assert np.allclose(V, [0.7, -0.2], rtol=0, atol=1e-14)
    # adjointness: the power of the spread forces equals sum_i F_i . V_i
    u, v = rng.standard_normal((2, L, L))
    V = prof.average(u, v, np.zeros((5, 2)))
    for k in range(5):
        fx[:], fy[:] = 0, 0
        one = np.zeros((5, 2))
        one[k] = F[k]
        prof.spread(one, fx, fy)
        assert (fx * u + fy * v).sum() == pytest.approx(F[k] @ V[k], rel=1e-12)


def test_profile_matches_its_definition_and_shape_factors():
    L = 40
    X = np.array([[13.37, 20.5]])
    prof = Profiles(L, np.array([8.96]), 1.0, 1.0, 50.0)
    prof.update(X)
    i = np.arange(L)
    xc, yc = np.meshgrid(i + 0.5, i + 0.5, indexing="ij")
    dx = (xc - X[0, 0] + L / 2) % L - L / 2  # minimum image
    dy = (yc - X[0, 1] + L / 2) % L - L / 2
    d = np.hypot(dx, dy)
    phi = 0.5 * (np.tanh(8.96 - d) + 1)
    phi[d > 8.96 + 8] = 0
    assert np.abs(prof.sumphi_c - phi).max() < 1e-15
    assert np.abs(prof.eta_c - (1 + 49 * phi)).max() < 1e-12
    om, om2 = shape_factors(8.96, 1.0)
    # the sum depends on the sub-lattice position only at the 2e-6 level
    assert prof.omx[0] == pytest.approx(om, rel=1e-5)
    # Sommerfeld expansion of the tanh (Fermi) profile: Omega = pi a^2 + pi^3 xi^2 / 12,
    # and Omega - Omega' ~ pi a xi for a >> xi
    assert om == pytest.approx(np.pi * 8.96 ** 2 + np.pi ** 3 / 12, rel=1e-6)
    assert (om - om2) / (np.pi * 8.96) == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("scheme,dt", [("implicit", 2.0), ("explicit", 0.004)])
def test_total_momentum_stays_zero(scheme, dt):
    m = FPD(case(L=32, scheme=scheme), [[11.3, 20.1]], [6.4])
    for _ in range(40):
        m.step(dt)
    px, py = m.momentum()
    assert m.vel[0, 0] > 0
    # drag F on the probe and -F/L^2 on every face: no net momentum input
    assert abs(px) < 1e-13 * m.F * m.t * 32 ** 2
    assert abs(py) < 1e-13 * m.F * m.t * 32 ** 2
    # the probe's share of the fluid is balanced by the back flow of the rest
    assert m.fluid.u.min() < 0


def trajectory(scheme, t_end, dt=None, L=64):
    run = {"t_end": t_end}
    if dt is not None:
        run["dt"] = dt
    c = case(L=L, scheme=scheme, run=run)
    from fpd_fv.simulation import fixed_dt

    m = FPD(c, [[L / 2, L / 2]], [c.a_probe])
    h = fixed_dt(c)
    ts, vs = [], []
    dtc = c.run.dt_init
    while m.t < t_end - 1e-9:
        if h is None:
            dtc = min(c.run.dt_max, dtc, m.max_dt(c.run.cfl, c.run.max_disp))
            step = min(dtc, t_end - m.t)
            dtc *= c.run.dt_growth
        else:
            step = min(h, t_end - m.t)
        info = m.step(step)
        ts.append(m.t)
        vs.append(info.probe_vx)
    return np.array(ts), np.array(vs)


def test_default_scheme_follows_explicit_published_scheme():
    # same transient from rest, within 1 %, the explicit scheme at dt = 0.004
    # (75 000 steps) against the adaptive implicit default (about 90 steps)
    te, ve = trajectory("explicit", 300.0)
    ti, vi = trajectory("implicit", 300.0)
    assert len(ti) < len(te) / 500
    for t in (100.0, 200.0, 300.0):
        a = np.interp(t, te, ve)
        b = np.interp(t, ti, vi)
        assert b == pytest.approx(a, rel=0.01), t


def test_steady_power_balance_drag_work_equals_viscous_dissipation(tmp_path):
    # energy conservation of the discrete scheme: the spread drag does work F V on the
    # fluid (exactly, by the adjointness of spreading and averaging), the counter force
    # none (total momentum is zero), advection none (skew-symmetric); in the steady
    # state all of it is dissipated, sum 1/2 eta Gamma:Gamma = F V
    import xarray as xr

    from fpd_fv.simulation import run_case

    c = Case.from_dict({"method": "fpd", "system": {"L": 64}, "drive": {"F": 0.5},
                        "run": {"t_end": 1500.0}, "output": {"fields_every": 500.0}})
    run_case(c, tmp_path)
    with xr.open_dataset(tmp_path / "fields.nc") as f, xr.open_dataset(tmp_path / "probe.nc") as p:
        diss = float(f.dissipation.isel(t=-1).astype("f8").sum())
        power = c.drive.F * float(p.vx.isel(t=-1))
        assert float(f.t[-1]) == float(p.t[-1]) == 1500.0
    # measured 1.0036 at the default dt (dt = 4, the profile moves 0.09 a step)
    assert diss / power == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("F,dt", [(5e-4, 200.0), (0.5, 4.0)])
def test_steady_force_identity_of_a_lone_probe(F, dt):
    # SPEC section 3's identity with the counter force kept: at steady motion
    # (M dV/dt = 0) the fluid force on the probe balances the spread drag,
    #   fluid_x = -(Omega'_0/Omega_0) F + (Omega_0/L^2) F
    # (the second term, 0.15 F here, is the uniform -F/L^2 counter force integrated
    # over phi_0); the inertial term rho sum phi_0 (du/dt + u.grad u) is negligible
    # at Re = V a / nu = 0.07.  Checks the sign and size of the decomposition's fluid
    # term (force_x_mean in summary.json).  Measured deviations: 3.8e-6 F (Stokes,
    # dt = 200) and 4.1e-5 F (F = 0.5, dt = 4, the lattice ripple of a moving probe).
    # Not at dt = 200 for F = 0.5: the profile then jumps 2 cells a step, and the
    # identity is off by 9 % (a time-step error the run's max_disp rule excludes).
    L = 32
    m = FPD(case(L=L, F=F), [[11.3, 20.1]], [6.4])
    for h in [20.0] * 10 + [dt] * int(1200 / dt):
        info = m.step(h)
    prof = m.prof
    expect = -prof.om2x[0] / prof.omx[0] * F + prof.omx[0] / L ** 2 * F
    assert info.solid_fx == 0.0 and prof.omx[0] / L ** 2 > 0.1
    assert info.fluid_fx == pytest.approx(expect, abs=2e-4 * F)
    assert abs(info.fluid_fy) < 2e-4 * F
