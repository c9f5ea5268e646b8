"""The bad-input corpus (tests/bad_cases/, see its README): every entry is refused by
``python -m fpd_fv`` with exit status 2 (1 for an environment fault) and one stderr line naming the file, the key
and what is allowed, no traceback, and leaves the case directory byte-for-byte (bytes,
modes, mtimes, listing) as it was."""
import importlib
import importlib.util
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORPUS = Path(__file__).resolve().parent / "bad_cases"
META = ("expect.txt", "args.txt", "setup.py", "status.txt", "README.md")
ENTRIES = sorted(p.name for p in CORPUS.iterdir() if (p / "expect.txt").is_file())

#: the case of ctx.tiny_output (the checkpoint entries carry the same case.toml)
TINY_CASE = "[system]\nL = 32\n[run]\nt_end = 2.0\n[output]\ncheckpoint_every = 0.001\n"


def fpd_fv(*args, cwd=None, timeout=120):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "fpd_fv", *map(str, args)], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def snapshot(root: Path) -> dict:
    """Every entry under ``root`` (and root itself), not following links: its type, mode
    and mtime; the bytes of regular files (size when unreadable), link targets."""
    snap = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in ["."] + sorted(dirnames + filenames):
            p = Path(dirpath) / name
            st = os.lstat(p)
            kind = stat.S_IFMT(st.st_mode)
            content = None
            if stat.S_ISREG(st.st_mode):
                try:
                    content = p.read_bytes()
                except PermissionError:
                    content = ("unreadable", st.st_size)
            elif stat.S_ISLNK(st.st_mode):
                content = os.readlink(p)
            snap[str(p.relative_to(root))] = (kind, stat.S_IMODE(st.st_mode), st.st_mtime_ns,
                                              content)
    return snap


class Context:
    """What setup.py functions get: ``tiny_output`` (output/ of a real run of
    TINY_CASE, both checkpoint generations present) and ``copy_tiny_output``."""

    TINY_CASE = TINY_CASE

    def __init__(self, tiny_output: Path):
        self.tiny_output = tiny_output

    def copy_tiny_output(self, case: Path) -> Path:
        """``case/output``: the tiny run's files without summary.json (an unfinished run)."""
        out = case / "output"
        shutil.copytree(self.tiny_output, out)
        (out / "summary.json").unlink()
        return out


@pytest.fixture(scope="module")
def ctx(tmp_path_factory):
    case = tmp_path_factory.mktemp("tiny") / "tiny"
    case.mkdir()
    (case / "case.toml").write_text(TINY_CASE)
    proc = fpd_fv(case)
    assert proc.returncode == 0, proc.stderr
    out = case / "output"
    assert (out / "checkpoint.npz").is_file() and (out / "checkpoint.prev.npz").is_file()
    return Context(out)


def test_corpus_is_complete():
    assert len(ENTRIES) >= 30
    for name in ENTRIES:
        lines = [s for s in (CORPUS / name / "expect.txt").read_text().splitlines()
                 if s.strip() and not s.startswith("#")]
        assert len(lines) >= 2, f"{name}/expect.txt: name the file and what is allowed"


@pytest.mark.parametrize("name", ENTRIES)
def test_bad_input_is_refused_cleanly(name, tmp_path, ctx):
    entry = CORPUS / name
    case = tmp_path / name
    shutil.copytree(entry, case, ignore=lambda d, names: [n for n in names if
                                                           Path(d) == entry and n in META])
    if (entry / "setup.py").exists():
        spec = importlib.util.spec_from_file_location(f"bad_case_{name}", entry / "setup.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        module.setup(case, ctx)
    args = ["{case}"]
    if (entry / "args.txt").exists():
        args = (entry / "args.txt").read_text().split()
    args = [a.replace("{case}", str(case)) for a in args]
    expect = [s for s in (entry / "expect.txt").read_text().splitlines()
              if s.strip() and not s.startswith("#")]

    status = 2
    if (entry / "status.txt").exists():  # 1: an environment fault rather than bad input
        status = int((entry / "status.txt").read_text().strip())
    before = snapshot(case)
    proc = fpd_fv(*args, cwd=tmp_path)
    after = snapshot(case)

    assert proc.returncode == status, (proc.returncode, proc.stderr)
    assert proc.stdout == ""
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    line = lines[0]
    assert line.startswith("fpd_fv: error: "), line
    missing = [s for s in expect if s not in line]
    assert not missing, f"{line!r} lacks {missing}"
    assert after == before, f"{name}: the case directory changed"
