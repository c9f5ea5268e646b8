"""Built at test time by tests/test_bad_cases.py."""
import os
from pathlib import Path

import pytest


def setup(case, ctx):
    """output/run.lock of another host: its pid cannot be checked, so the lock holds."""
    import json
    out = ctx.copy_tiny_output(case)
    (out / "run.lock").write_text(json.dumps({"pid": 12345, "host": "elsewhere.example"}))
