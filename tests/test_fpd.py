"""FPD (fpd_fv.methods.fpd): momentum, the two schemes on one probe, the force identity, and
the state restored from a checkpoint continuing bit-identically."""
import numpy as np
import pytest

from fpd_fv.config import Case
from fpd_fv.methods.fpd import FPD


def case(L=64, F=0.5, **sections):
    d = {"method": {"name": "fpd", "scheme": sections.pop("scheme", "implicit")},
         "system": {"L": L}, "drive": {"F": F}}
    d.update(sections)
    return Case.from_dict(d)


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
    from fpd_fv.timestep import TimeStep

    m = FPD(c, [[L / 2, L / 2]], [c.a_probe])
    policy = TimeStep.of(c)  # the run loop's dt rule
    ts, vs = [], []
    dtc = policy.initial()
    while m.t < t_end - 1e-9:
        step, dtc = policy.choose(dtc, m, m.t, t_end)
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
    # docs/physics.md §3.4's identity with the counter force kept: at steady motion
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


def test_fpd_state_roundtrip_is_bit_identical():
    c = Case.from_dict({"method": "fpd", "system": {"L": 32}, "drive": {"F": 0.5}})
    dts = [0.05 * 1.15 ** k for k in range(30)]  # dt changes: SBDF2 history, AMG rebuilds

    def make():
        return FPD(c, [[11.3, 20.1]], [6.4])

    a = make()
    for h in dts[:15]:
        a.step(h)
    state = {k: np.array(v, copy=True) for k, v in a.state_dict().items()}
    for h in dts[15:]:
        a.step(h)
    b = make()
    b.load_state_dict(state)
    for h in dts[15:]:
        b.step(h)
    assert a.solver.n_builds == b.solver.n_builds
    assert np.array_equal(a.fluid.u, b.fluid.u) and np.array_equal(a.fluid.p, b.fluid.p)
    assert np.array_equal(a.pos, b.pos) and a.t == b.t and a.nstep == b.nstep
