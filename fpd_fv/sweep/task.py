"""One sweep point as a dask task: the case-directory protocol, reported as a dict."""
from __future__ import annotations

import contextlib
import io
import json
import os
import time
from pathlib import Path

from ..errors import EXIT_FAILED
from ..files import utc_now, write_text_atomic
from ..rundir import OUTPUT_DIR, SUMMARY_FILE, run_case_dir
from .points import FAILED_FILE, point_status

__all__ = ["run_point"]


def run_point(point_dir: str) -> dict:
    """Run one point (a dask task; never raises): skip it when finished, else run its
    case through :func:`fpd_fv.rundir.run_case_dir` (which resumes a checkpoint), the
    case-directory protocol of ``fpd_fv CASE_DIR``.

    Returns {"name", "status": "skipped"|"done"|"failed"|"busy", "error", "exit_code",
    "wall", "resumed", "C_D", "C_D_err", "stuck", "host", "pid"}.  A failed point gets
    ``failed.json`` with the error, the exit code and what the run wrote on stderr.
    """
    import socket

    d = Path(point_dir)
    res = {"name": d.name, "status": None, "error": None, "exit_code": None,
           "wall": 0.0, "resumed": False, "host": socket.gethostname(), "pid": os.getpid()}
    summary = d / OUTPUT_DIR / SUMMARY_FILE
    if point_status(d) == "finished":
        return _with_summary(res, summary, "skipped")
    res["resumed"] = any((d / OUTPUT_DIR).glob("checkpoint*.npz"))
    t0 = time.perf_counter()
    out, err = io.StringIO(), io.StringIO()  # the run's warnings: into failed.json
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            # one single-threaded worker process per core: one thread a point
            run = run_case_dir(d, threads=1)
        code, status, msg = run.exit_code, run.status, run.message
    except BaseException as exc:  # noqa: BLE001 - a task reports, it does not raise
        code, status, msg = EXIT_FAILED, "failed", f"{type(exc).__name__}: {exc}"
    res["wall"] = time.perf_counter() - t0
    res["exit_code"] = code
    if status == "done" and summary.exists():
        (d / FAILED_FILE).unlink(missing_ok=True)
        return _with_summary(res, summary, "done")
    msg = msg or f"exit status {code}"
    if status == "busy":
        res.update(status="busy", error=msg)
        return res
    res.update(status="failed", error=msg)
    try:
        write_text_atomic(d / FAILED_FILE, json.dumps(
            {"error": msg, "exit_code": code, "host": res["host"], "date": utc_now(),
             "stderr": err.getvalue()[-4000:]}, indent=2) + "\n")
    except OSError:
        pass
    return res


def _with_summary(res: dict, path: Path, status: str) -> dict:
    try:
        s = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        res.update(status="failed", error=f"unreadable {path.name}: {exc}")
        return res
    res.update(status=status, C_D=s.get("C_D"), C_D_err=s.get("C_D_err"),
               stuck=s.get("stuck"), run_wall=s.get("wall_seconds"))
    if s.get("drive_mode") == "oscillatory":  # its response is C*, not the steady C_D
        res.update(C_D_real=s.get("C_D_real"), C_D_imag=s.get("C_D_imag"),
                   omega=s.get("omega"))
    return res
