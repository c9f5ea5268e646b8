"""Built at test time by tests/test_bad_cases.py."""
import os
from pathlib import Path

import pytest


def setup(case, ctx):
    """Both generations empty files (a disk that filled up)."""
    out = ctx.copy_tiny_output(case)
    for name in ("checkpoint.npz", "checkpoint.prev.npz"):
        (out / name).write_bytes(b"")
