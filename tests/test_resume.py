"""A method restored from its state_dict continues bit-identically."""
import numpy as np

from fpd_fv.config import Case
from fpd_fv.methods.fpd import FPD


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
