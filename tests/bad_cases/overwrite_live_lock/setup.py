"""Built at test time by tests/test_bad_cases.py."""
import json
import os
import socket


def setup(case, ctx):
    """A finished-looking output/ whose run.lock names a live process (the test's)."""
    out = ctx.copy_tiny_output(case)
    (out / "run.lock").write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname()}))
