"""Built at test time by tests/test_bad_cases.py."""
import os
from pathlib import Path

import pytest


def setup(case, ctx):
    """case.toml is a named pipe: reading it would block, so it must be refused unread."""
    os.mkfifo(case / "case.toml")
