"""Built at test time by tests/test_bad_cases.py."""
import os
from pathlib import Path

import pytest


def setup(case, ctx):
    """A well-formed .npz that is not an fpd_fv checkpoint (no __meta__)."""
    import numpy as np
    out = ctx.copy_tiny_output(case)
    (out / "checkpoint.prev.npz").unlink()
    with open(out / "checkpoint.npz", "wb") as f:
        np.savez(f, x=np.arange(3))
