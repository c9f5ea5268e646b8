"""Every shipped case directory (cases/*) is a valid case with a README that says what
it shows, what it takes and what to expect."""
from pathlib import Path

import pytest

from fpd_fv.config import load_case
from fpd_fv.simulation import check_supported

CASES = sorted(p for p in (Path(__file__).resolve().parents[1] / "cases").iterdir()
               if (p / "case.toml").is_file())


def test_there_are_shipped_cases():
    assert {"quickstart", "dense_fpd", "dense_rd", "velocity_probe"} <= {p.name for p in CASES}


@pytest.mark.parametrize("case_dir", CASES, ids=lambda p: p.name)
def test_shipped_case_is_valid_and_documented(case_dir):
    case = load_case(case_dir)
    check_supported(case)
    text = (case_dir / "README.md").read_text(encoding="utf-8")
    for part in ("**Shows:**", "**Takes:**", "**Expect:**"):
        assert part in text, (case_dir.name, part)
