"""Built at test time by tests/test_bad_cases.py."""
import numpy as np


def setup(case, ctx):
    """Both generations hold the fluid of a 16 x 16 box, the case is L = 32."""
    out = ctx.copy_tiny_output(case)
    for name in ("checkpoint.npz", "checkpoint.prev.npz"):
        z = dict(np.load(out / name))
        z["m.fluid.u"] = np.zeros((16, 16))
        with open(out / name, "wb") as f:
            np.savez(f, **z)
