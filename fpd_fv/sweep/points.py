"""Point directories: their state on disk, their case.toml, and reuse of finished runs.

Everything a point needs lives in its own directory, so a point is the same thing as a
case run by hand: :func:`prepare` writes each point's case.toml (keeping an existing
one that describes the same case), :func:`point_status` reads a point's state from
its files, and a point whose case equals a finished point of another sweep gets a copy
of that output (``--reuse``) instead of a run.
"""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from ..config import CASE_FILE, Case, CaseError, load_case, tomllib
from ..files import write_text_atomic
from ..rundir import OUTPUT_DIR, SUMMARY_FILE
from .spec import SWEEP_FILE, Sweep, SweepError, case_toml

__all__ = ["FAILED_FILE", "point_status", "prepare", "finished_cases"]

FAILED_FILE = "failed.json"


def point_status(point_dir) -> str:
    """"finished" (output/summary.json, run to the case's t_end), "extend" (finished to
    an earlier t_end than case.toml's: the checkpoint carries it on), "failed"
    (failed.json), "partial" (a checkpoint to resume), or "new"."""
    d = Path(point_dir)
    if (d / OUTPUT_DIR / SUMMARY_FILE).exists():
        return "extend" if _t_end_raised(d) else "finished"
    if (d / FAILED_FILE).exists():
        return "failed"
    if any((d / OUTPUT_DIR).glob("checkpoint*.npz")):
        return "partial"
    return "new"


def _t_end_raised(d: Path) -> bool:
    """True when case.toml's [run] t_end lies beyond the finished run's t_end."""
    try:
        done = float(json.loads((d / OUTPUT_DIR / SUMMARY_FILE).read_text())["t_end"])
        with open(d / CASE_FILE, "rb") as f:
            want = float(tomllib.load(f)["run"]["t_end"])
    except (OSError, ValueError, KeyError, TypeError, tomllib.TOMLDecodeError):
        return False  # unreadable: as before, the summary says finished
    return want > done * (1 + 1e-12)


def _only_extended(old: Case, new: Case) -> bool:
    """True when ``new`` is ``old`` with [run] t_end raised (or kept), and at most
    progress_every / log_every changed: the keys a checkpoint may resume across."""
    from ..checkpoint import fingerprint

    return fingerprint(old) == fingerprint(new) and new.run.t_end >= old.run.t_end


def finished_cases(sweep_dirs) -> list[tuple[Case, Path]]:
    """(case, point directory) of every finished point of the sweeps ``sweep_dirs``."""
    found = []
    for sd in sweep_dirs or ():
        sd = Path(sd)
        if not (sd / SWEEP_FILE).is_file():
            raise SweepError(f"--reuse {sd}: not a sweep directory (no {SWEEP_FILE})")
        for d in sorted(x for x in sd.iterdir() if x.is_dir()):
            if (d / CASE_FILE).is_file() and point_status(d) == "finished":
                try:
                    found.append((load_case(d), d))
                except CaseError:
                    continue
    return found


def _reuse_output(src: Path, dst: Path) -> None:
    """Copy a finished point's output/ into ``dst``: netCDF files and checkpoints as
    hard links where the file system allows (they are never modified in place: an
    extension writes new files and renames them), the rest (run.log, which is
    appended to) as copies."""
    def link_or_copy(a, b):
        if str(a).endswith((".nc", ".npz")):
            try:
                os.link(a, b)
                return b
            except OSError:
                pass
        return shutil.copy2(a, b)

    tmp = dst / (OUTPUT_DIR + ".reuse-tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    shutil.copytree(src / OUTPUT_DIR, tmp, copy_function=link_or_copy,
                    ignore=shutil.ignore_patterns("run.lock"))
    os.replace(tmp, dst / OUTPUT_DIR)


def _head(p) -> str:
    return (f"sweep point {p.name} of {SWEEP_FILE} (written by fpd_fv sweep; "
            f"edit {SWEEP_FILE}, not this file)")


def prepare(sweep: Sweep, reuse=None, log=None) -> dict[str, str]:
    """Create each point's directory and case.toml (existing ones are kept when they
    describe the same case, and rewritten when sweep.toml only raised [run] t_end: a
    finished point is then "extend"); returns name -> status (:func:`point_status`),
    with "conflict: ..." for a directory whose case.toml no longer matches sweep.toml.

    ``reuse``: other sweep directories; a point that has not started and whose case
    equals a finished point there gets a copy of that point's output (it is then
    finished, not run again)."""
    pool = finished_cases(reuse)
    status = {}
    for p in sweep.points:
        d = p.dir(sweep.dir)
        f = d / CASE_FILE
        if f.exists():
            try:
                old = load_case(d)
            except CaseError as exc:
                status[p.name] = f"conflict: {exc}"
                continue
            if old != p.case and _only_extended(old, p.case):
                # t_end raised in sweep.toml: the run goes on from its checkpoint
                write_text_atomic(f, case_toml(p.data, _head(p)))
                if log is not None:
                    log(f"{p.name}: [run] t_end raised from {old.run.t_end:g} to "
                        f"{p.case.run.t_end:g}; the run is extended from its checkpoint")
            elif old != p.case:
                lowered = (" ([run] t_end lowered: a run is extended, never cut back)"
                           if p.case.run.t_end < old.run.t_end else "")
                status[p.name] = (f"conflict: {p.name}/{CASE_FILE} differs from "
                                  f"{SWEEP_FILE}{lowered}; move the directory away to rerun it")
                continue
        else:
            d.mkdir(parents=True, exist_ok=True)
            write_text_atomic(f, case_toml(p.data, _head(p)))
        st = point_status(d)
        if st == "new" and not (d / OUTPUT_DIR).exists():
            src = next((sd for c, sd in pool if c == p.case), None)
            if src is not None:
                _reuse_output(src, d)
                st = point_status(d)
                if log is not None:
                    log(f"{p.name}: reused the finished run of the same case in "
                        f"{src.parent.name}/{src.name}")
        status[p.name] = st
    return status
