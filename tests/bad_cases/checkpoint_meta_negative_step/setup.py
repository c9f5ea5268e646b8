"""Built at test time by tests/test_bad_cases.py."""
import json

import numpy as np


def setup(case, ctx):
    out = ctx.copy_tiny_output(case)
    for name in ("checkpoint.npz", "checkpoint.prev.npz"):
        z = dict(np.load(out / name))
        meta = json.loads(str(z["__meta__"]))
        meta["step"] = -4
        z["__meta__"] = np.array(json.dumps(meta))
        with open(out / name, "wb") as f:
            np.savez(f, **z)
