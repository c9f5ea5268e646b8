"""Built at test time by tests/test_bad_cases.py."""
import os
from pathlib import Path

import pytest


def setup(case, ctx):
    """Both checkpoint generations corrupted in the middle (CRC errors)."""
    out = ctx.copy_tiny_output(case)
    for name in ("checkpoint.npz", "checkpoint.prev.npz"):
        data = bytearray((out / name).read_bytes())
        mid = len(data) // 2
        data[mid:mid + 64] = bytes(64)
        (out / name).write_bytes(bytes(data))
