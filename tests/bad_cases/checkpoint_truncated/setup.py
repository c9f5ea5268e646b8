"""Built at test time by tests/test_bad_cases.py."""
import os
from pathlib import Path

import pytest


def setup(case, ctx):
    """The only checkpoint cut to half its length (a crash while writing it by hand)."""
    out = ctx.copy_tiny_output(case)
    (out / "checkpoint.prev.npz").unlink()
    data = (out / "checkpoint.npz").read_bytes()
    (out / "checkpoint.npz").write_bytes(data[:len(data) // 2])
