"""Time-step accuracy of dense FPD on correlated windows: from one developed state,
the probe's displacement over the same window at a large dt against a small one."""
import numpy as np
import pytest

from fpd_fv.config import Case
from fpd_fv.methods import get_method
from fpd_fv.simulation import initial_state, interactions_for


def _model(projection, L=64, phi=0.5):
    case = Case.from_dict({"system": {"L": L, "phi": phi, "seed": 1},
                           "method": {"solver": "fft"},
                           "solver": {"projection": projection}})
    pos, radius, _ = initial_state(case)
    return get_method("fpd")(case, pos, radius, interactions_for(case, radius))


def _advance(m, T, dt_max, dt=1.0):
    """The run loop's adaptive rule (growth 1.1, cfl 0.5, max_disp 0.1) over [t, t + T]."""
    t_end = m.t + T
    x0 = m.pos[0, 0]
    while m.t < t_end - 1e-9:
        dt = min(dt_max, 1.1 * dt, m.max_dt(0.5, 0.1), t_end - m.t)
        m.step(dt)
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
