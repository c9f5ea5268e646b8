"""Built at test time by tests/test_bad_cases.py."""
import os
from pathlib import Path

import pytest


def setup(case, ctx):
    """The checkpoint of ctx.TINY_CASE under a case.toml with another F."""
    ctx.copy_tiny_output(case)
