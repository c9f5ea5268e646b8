"""Built at test time by tests/test_bad_cases.py."""
import os
from pathlib import Path

import pytest


def setup(case, ctx):
    """chmod 000; as root (permission bits do not stop root) case.toml becomes a
    link to /proc/self/mem, a regular file whose read fails with EIO."""
    path = case / "case.toml"
    if os.geteuid() != 0:
        path.chmod(0)
        return
    mem = Path("/proc/self/mem")
    if not mem.exists():
        pytest.skip("running as root without /proc/self/mem: no way to make case.toml unreadable")
    path.unlink()
    path.symlink_to(mem)
