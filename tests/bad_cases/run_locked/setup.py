"""Built at test time by tests/test_bad_cases.py."""
import os
from pathlib import Path

import pytest


def setup(case, ctx):
    """output/run.lock held by a live process on this host (the test process)."""
    import json, socket
    out = ctx.copy_tiny_output(case)
    (out / "run.lock").write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname()}))
