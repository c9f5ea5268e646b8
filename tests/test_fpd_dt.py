"""Time-step accuracy of dense FPD on correlated windows: from one developed state,
the probe's displacement over the same window at a large dt against a small one."""
import numpy as np
import pytest

from fpd_fv.config import Case, CaseError
from fpd_fv.methods import get_method
from fpd_fv.simulation import initial_state, interactions_for
from fpd_fv.timestep import TimeStep


def _model(projection, L=64, phi=0.5, predictor="constant"):
    case = Case.from_dict({"system": {"L": L, "phi": phi, "seed": 1},
                           "method": {"solver": "fft"},
                           "solver": {"projection": projection,
                                      "pressure_predictor": predictor}})
    pos, radius, _ = initial_state(case)
    return get_method("fpd")(case, pos, radius, interactions_for(case, radius))


def _advance(m, T, dt_max, dt=1.0):
    """The run loop's adaptive rule (growth 1.1, cfl 0.5, max_disp 0.1) over [t, t + T]."""
    policy = TimeStep(None, dt, dt_max, 0.5, 0.1, 1.1)
    t_end = m.t + T
    x0 = m.pos[0, 0]
    while m.t < t_end - 1e-9:
        h, dt = policy.choose(dt, m, m.t, t_end)
        m.step(h)
    return m.pos[0, 0] - x0


def _state(m):
    return {k: np.array(v, copy=True) for k, v in m.state_dict().items()}


@pytest.fixture(scope="module")
def developed():
    m = _model("rotational")
    _advance(m, 1500.0, 8.0)
    return _state(m)


def test_rotational_correction_removes_the_large_dt_bias(developed):
    # measured: over T = 1500 at dt_max = 8 the standard correction moves the probe
    # ~1 % too far, the rotational one ~0.05 % (dt = 1 is within 1e-4 of dt = 0.25)
    T = 1500.0
    disp = {}
    for projection, dt_max in (("rotational", 1.0), ("standard", 8.0), ("rotational", 8.0)):
        m = _model(projection)
        m.load_state_dict({k: v.copy() for k, v in developed.items()})
        disp[projection, dt_max] = _advance(m, T, dt_max)
    ref = disp["rotational", 1.0]
    err_std = abs(disp["standard", 8.0] / ref - 1)
    err_rot = abs(disp["rotational", 8.0] / ref - 1)
    assert err_rot < 2e-3, disp
    assert err_rot < err_std / 5, (err_std, err_rot)


def _bounded(state, chi, dt_max, steps=150, predictor="constant"):
    """Steps from ``state`` with the rotational factor ``chi``, dt growing by 1.1 from 1
    to dt_max (no cfl or max_disp bound); False at the first runaway velocity."""
    m = _model("rotational", phi=0.65, predictor=predictor)
    m.load_state_dict({k: v.copy() for k, v in state.items()})
    m.fluid.rotational = chi
    m.solver.maxiter = 200
    dt = 1.0
    with np.errstate(all="ignore"):
        for _ in range(steps):
            dt = min(dt_max, 1.1 * dt)
            m.step(dt)
            u = m.fluid.max_speed()
            if not np.isfinite(u) or u > 10.0:
                return False
    return True


def test_stability_bound_of_the_rotational_factor():
    # measured at L = 64, Phi = 0.65 (docs/performance.md): chi <= 2 stays bounded at
    # dt = 16 and 64, chi = 2.5 and 3 blow up within 100 steps at dt = 16; the default
    # chi = 1 sits at half the bound.  (Every chi, 0 included, blows up at dt = 256:
    # that is the explicit contact forces, which the max_disp rule keeps away from.)
    m = _model("rotational", phi=0.65)
    _advance(m, 1500.0, 8.0)
    state = _state(m)
    for dt_max in (16.0, 64.0):
        assert _bounded(state, 1.0, dt_max)
        assert _bounded(state, 2.0, dt_max)
    assert not _bounded(state, 3.0, 16.0)


def test_stability_of_the_extrapolated_pressure_predictor():
    # measured at L = 64, Phi = 0.65 (docs/performance.md): with the predictor
    # pressure p^n + (dt/dt_prev)(p^n - p^{n-1}) (the default), chi = 0, 0.5 and 1 stay
    # bounded at dt = 32-128 over 300 steps and chi = 1.5 blows up at every dt_max
    # (after 137-183 steps); the default chi = 1 sits at 2/3 of the bound or more.
    # The chained windows that ran 40 000 tau at dt = 64 with chi = 1 (L = 64, 128,
    # Phi = 0.5-0.7, scripts/dt_accuracy.py) stayed bounded throughout.
    # (Every setting blows up at dt = 256, as with the constant predictor.)
    m = _model("rotational", phi=0.65, predictor="extrapolated")
    _advance(m, 1500.0, 8.0)
    state = _state(m)
    for dt_max in (16.0, 64.0, 128.0):
        assert _bounded(state, 1.0, dt_max, steps=250, predictor="extrapolated")
    assert _bounded(state, 0.0, 128.0, steps=250, predictor="extrapolated")
    assert not _bounded(state, 1.5, 128.0, steps=250, predictor="extrapolated")


def _lone_probe_travel(position_update, dt, T=40.0, L=32, predictor="constant"):
    """Probe displacement of a lone probe pulled from rest (F = 0.5) over T."""
    case = Case.from_dict({"system": {"L": L}, "drive": {"F": 0.5},
                           "solver": {"position_update": position_update, "rtol": 1e-10,
                                      "pressure_predictor": predictor}})
    pos, radius, _ = initial_state(case)
    m = get_method("fpd")(case, pos, radius, interactions_for(case, radius))
    for _ in range(int(round(T / dt))):
        m.step(dt)
    return m.pos[0, 0] - pos[0, 0]


def test_trapezoidal_particle_update_is_second_order():
    """R^{n+1} = R^n + dt (V^n + V^{n+1})/2 integrates the particle velocity at
    second order, R^n + dt V^{n+1} at first: on a lone probe accelerating from rest
    (its velocity relaxes over ~rho a^2/eta, comparable to T = 40) the fitted slopes
    of the displacement error in dt are 2 and 1 (measured 2.09, 1.93 and 0.95, 0.91
    over dt = 0.5, 1, 2 against dt = 1/32), and at dt = 0.5 the trapezoid's error is
    33x smaller.  The constant predictor pressure isolates the particle update; with
    the default extrapolated one this start-up from rest converges at slopes 1.70 and
    1.67 (trapezoid) against 0.92 and 0.87 (Euler), 12x smaller at dt = 0.5."""
    ref = _lone_probe_travel("trapezoidal", 1.0 / 32.0)
    dts = np.array([0.5, 1.0, 2.0])
    err = {pu: np.array([abs(_lone_probe_travel(pu, dt) - ref) for dt in dts])
           for pu in ("trapezoidal", "euler")}
    slope = {pu: np.polyfit(np.log(dts), np.log(e), 1)[0] for pu, e in err.items()}
    assert slope["trapezoidal"] == pytest.approx(2.0, abs=0.15), slope
    assert slope["euler"] == pytest.approx(1.0, abs=0.15), slope
    assert err["trapezoidal"][0] < err["euler"][0] / 20


def test_position_update_defaults_per_scheme():
    assert Case.from_dict({}).solver.position_update == "trapezoidal"
    # the explicit scheme is the published one, Euler's update included
    assert Case.from_dict({"method": {"scheme": "explicit"}}).solver.position_update == "euler"
    c = Case.from_dict({"method": {"scheme": "explicit"},
                        "solver": {"position_update": "trapezoidal"}})
    assert c.solver.position_update == "trapezoidal"
    assert c.solver.pressure_predictor == "constant"
    with pytest.raises(CaseError, match=r'\[solver\] pressure_predictor = "extrapolated": '
                                        r'must be "constant" with scheme = "explicit"'):
        Case.from_dict({"method": {"scheme": "explicit"},
                        "solver": {"pressure_predictor": "extrapolated"}})
