"""The case-directory protocol: run, resume or extend ``CASE_DIR`` and say how it went.

``run_case_dir(CASE_DIR)`` reads ``CASE_DIR/case.toml``, runs it, and leaves in
``CASE_DIR/output/`` the run's own files, ``run.log`` and ``summary.json`` (written
last and atomically, so its presence means the run finished).  What is already there
decides what happens:

- nothing, or a checkpoint of the same case: the run starts, or resumes;
- a finished run (summary.json) whose case has a larger ``[run] t_end``: it is
  extended from its last checkpoint; the same case with the same t_end is done
  already ("nothing to do", exit 0); any other finished run is refused (or deleted
  first with ``overwrite``);
- a case directory that another live process runs: refused as busy.

It returns a :class:`RunResult` (an exit code of :mod:`fpd_fv.errors`, a status word,
the one-line message, the summary) and prints nothing itself: ``fpd_fv CASE_DIR``
(:mod:`fpd_fv.cli`) and the sweep's tasks (:mod:`fpd_fv.sweep.task`) both call it and
report the result their own way.
"""
from __future__ import annotations

import json
import logging
import math
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

from . import __version__
from .config import CaseError, load_case
from .errors import (EXIT_BLOWUP, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, PROG,
                     BlowUp, EnvironmentFault, Interrupted, OutputFailure, RunBusy)
from .files import RunLock, jsonable, write_json_atomic
from .progress import Progress

__all__ = ["OUTPUT_DIR", "SUMMARY_FILE", "LOG_FILE", "RunResult", "run_case_dir"]

OUTPUT_DIR = "output"
SUMMARY_FILE = "summary.json"
LOG_FILE = "run.log"

#: ``extra=`` for records that go to run.log only (stderr gets its own one line)
_FILE_ONLY = {"file_only": True}


@dataclass
class RunResult:
    """How one run of a case directory went.

    ``status``: "done"; "refused" (a bad case or usage, nothing was run); "busy"
    (another process runs the case directory); "interrupted" (Ctrl-C, SIGINT or
    SIGTERM: the partial run is kept); "blowup" (non-finite or runaway state);
    "failed" (the run failed: output, or a bug; traceback in run.log).
    ``exit_code``: the code of :mod:`fpd_fv.errors` for it.  ``message``: one line for
    the user (None when done, "nothing to do: ..." when the case had already been run
    to its t_end).  ``summary`` and ``summary_path`` of a finished run.
    """

    status: str
    exit_code: int
    message: str | None = None
    summary: dict | None = None
    summary_path: Path | None = None

    @property
    def ok(self) -> bool:
        return self.status == "done"


def _refused(message: str) -> RunResult:
    return RunResult("refused", EXIT_USAGE, message)


def run_case_dir(case_dir, overwrite: bool = False, threads: int | None = None) -> RunResult:
    """Run (or resume, or extend) the case in ``case_dir``; see the module docstring.

    ``overwrite``: delete ``output/`` and start over.  ``threads``: threads of the
    parallel kernels (None: ``$FPD_FV_THREADS``, ``$OMP_NUM_THREADS`` or
    ``$NUMBA_NUM_THREADS``, else 1: :func:`fpd_fv.threads.default_threads`).  Never raises for a
    failed run: the result says what happened.
    """
    case_dir = Path(case_dir)
    try:
        case = load_case(case_dir)
    except CaseError as exc:
        return _refused(str(exc))

    outdir = case_dir / OUTPUT_DIR
    try:
        _check_outdir(case_dir, outdir)
    except EnvironmentFault as exc:
        return RunResult("failed", EXIT_FAILED, str(exc))
    except CaseError as exc:
        return _refused(str(exc))
    extend = False
    if (outdir / SUMMARY_FILE).exists() and not overwrite:
        # a finished run is extended (not clobbered) when t_end was raised
        extend = _can_extend(outdir, case)
        if not extend and (done := _already_done(outdir, case)) is not None:
            # the same case, run to its t_end: not an error (a shell loop goes on)
            return RunResult("done", EXIT_OK, f"nothing to do: {OUTPUT_DIR}/ already holds "
                             "this case run to its t_end", done, outdir / SUMMARY_FILE)
        if not extend:
            return _refused(_finished_message(outdir, case))

    try:  # before touching output/, so a broken install writes nothing
        from . import threads as threads_mod
        from .simulation import check_supported, run_case
    except ImportError as exc:
        return RunResult("failed", EXIT_FAILED, f"cannot load the solver ({exc})")
    try:
        n_threads = threads_mod.set_threads(threads, lattice=case.system.L)
    except ValueError as exc:  # a bad FPD_FV_THREADS
        return _refused(str(exc))
    try:
        # what this version cannot run, a running case, or a checkpoint that cannot be
        # resumed is refused here, before anything is written; a live lock holds
        # against --overwrite too
        check_supported(case, None if overwrite else outdir)
        if overwrite and outdir.is_dir():
            RunLock(outdir).check()
    except RunBusy as exc:
        return RunResult("busy", EXIT_USAGE, str(exc))
    except EnvironmentFault as exc:
        return RunResult("failed", EXIT_FAILED, str(exc))
    except CaseError as exc:
        return _refused(str(exc))

    try:
        if overwrite and outdir.is_dir():
            _clear(outdir)
        outdir.mkdir(exist_ok=True)
        if extend:  # the checkpoint carries the run on; the old summary is no longer true
            (outdir / SUMMARY_FILE).unlink()
        log, handlers = _setup_logging(outdir / LOG_FILE)
    except RunBusy as exc:  # a run started between the check and the clearing
        return RunResult("busy", EXIT_USAGE, str(exc))
    except (OSError, EnvironmentFault) as exc:
        return RunResult("failed", EXIT_FAILED, _os_message(exc, outdir))
    progress = Progress(case.run.t_end, every=case.run.progress_every)
    try:
        log.info("fpd_fv %s: case %s", __version__, case_dir)
        log.info("resolved configuration: %s", json.dumps(case.to_dict(), sort_keys=True))
        info = threads_mod.info()
        log.info("threads: %d (Numba threading layer %s, OpenMP wait policy %s)", n_threads,
                 info["layer"], info["wait_policy"])
        try:
            summary = run_case(case, outdir, progress=progress)
        finally:
            progress.close()
        path = write_json_atomic(outdir / SUMMARY_FILE, summary)
        log.info("summary: %s", json.dumps(jsonable(summary), sort_keys=True))
    except KeyboardInterrupt:
        log.warning("interrupted", extra=_FILE_ONLY)
        return RunResult("interrupted", EXIT_INTERRUPTED,
                         f"interrupted; {outdir} keeps the partial run (no {SUMMARY_FILE})")
    except Interrupted as exc:
        log.warning("%s", exc, extra=_FILE_ONLY)
        return RunResult("interrupted", 128 + exc.signum, str(exc))
    except BlowUp as exc:
        log.error("%s", exc, extra=_FILE_ONLY)
        return RunResult("blowup", EXIT_BLOWUP, str(exc))
    except OutputFailure as exc:
        log.error("%s", exc, exc_info=True, extra=_FILE_ONLY)
        return RunResult("failed", EXIT_FAILED, str(exc))
    except RunBusy as exc:  # another process took the lock after the check
        log.error("%s", exc, extra=_FILE_ONLY)
        return RunResult("busy", EXIT_USAGE, str(exc))
    except CaseError as exc:  # the solver found a problem with the case itself
        log.error("%s", exc, extra=_FILE_ONLY)
        return _refused(str(exc))
    except Exception as exc:  # noqa: BLE001
        log.error("run failed", exc_info=True, extra=_FILE_ONLY)
        return RunResult("failed", EXIT_FAILED,
                         f"run failed: {type(exc).__name__}: {exc} (traceback in "
                         f"{outdir / LOG_FILE})")
    finally:
        for h in handlers:
            if isinstance(h, _WarningsToLog):
                h.restore()
                continue
            log.removeHandler(h)
            h.close()
    return RunResult("done", EXIT_OK, None, summary, path)


def _os_message(exc: BaseException, path: Path) -> str:
    if isinstance(exc, OSError):
        where = exc.filename if exc.filename else path
        return f"{where}: cannot write ({exc.strerror or exc}); nothing was changed"
    return str(exc)


def _check_outdir(case_dir: Path, outdir: Path) -> None:
    """Raise CaseError (a file in the way: bad input) or EnvironmentFault (a link that
    leads nowhere or loops, a directory that cannot be written) before anything is
    written."""
    import os
    import stat

    try:
        st = os.lstat(outdir)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise EnvironmentFault(f"{outdir}: cannot inspect ({exc.strerror or exc})") from None
    if st is not None and stat.S_ISLNK(st.st_mode):
        try:
            os.stat(outdir)
        except FileNotFoundError:
            raise EnvironmentFault(f"{outdir} is a symbolic link to {os.readlink(outdir)!r}, "
                                   f"which does not exist; create the target or remove the "
                                   f"link") from None
        except OSError as exc:
            raise EnvironmentFault(f"{outdir} is a symbolic link that cannot be followed "
                                   f"({exc.strerror or exc}); remove the link") from None
    if outdir.exists() and not outdir.is_dir():
        raise CaseError(f"{outdir} exists and is not a directory; move it away")
    target = outdir if outdir.is_dir() else case_dir
    if not os.access(target, os.W_OK | os.X_OK):
        raise EnvironmentFault(f"{target}: cannot write (permission denied); nothing was "
                               f"changed")


def _clear(outdir: Path) -> None:
    """--overwrite: empty ``outdir`` while holding its run.lock, so that a run
    starting meanwhile is refused rather than deleted under it."""
    lock = RunLock(outdir).acquire()
    try:
        for entry in outdir.iterdir():
            if entry == lock.path:
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
    finally:
        lock.release()


class _QuietFileHandler(logging.FileHandler):
    """run.log that fails silently: on a full disk logging's default would print a
    traceback to stderr for every record, burying the one error line."""

    def handleError(self, record):  # noqa: N802 - logging's name
        pass


def _setup_logging(logfile: Path) -> tuple[logging.Logger, list[logging.Handler]]:
    """Logger "fpd_fv": everything from INFO to run.log, warnings also to stderr."""
    log = logging.getLogger(PROG)
    log.setLevel(logging.INFO)
    log.propagate = False
    to_file = _QuietFileHandler(logfile, encoding="utf-8")
    to_file.setFormatter(logging.Formatter(
        "%(asctime)s %(levelname)-7s %(name)s: %(message)s"))
    to_file.setLevel(logging.INFO)
    to_console = logging.StreamHandler(sys.stderr)
    to_console.setFormatter(logging.Formatter(f"{PROG}: %(levelname)s: %(message)s"))
    to_console.setLevel(logging.WARNING)
    to_console.addFilter(lambda record: not getattr(record, "file_only", False))
    for h in (to_file, to_console):
        log.addHandler(h)
    return log, [to_file, to_console, _WarningsToLog(log)]


class _WarningsToLog:
    """While a run lasts, Python warnings (numpy's RuntimeWarnings of a degenerate
    case) go to run.log as one line each, not to the terminal with source lines."""

    def __init__(self, log: logging.Logger):
        import warnings

        self._warnings = warnings
        self._old = warnings.showwarning
        self._log = log

        def show(message, category, filename, lineno, file=None, line=None):
            log.warning("%s: %s (%s:%d)", category.__name__, message, Path(filename).name,
                        lineno, extra=_FILE_ONLY)

        warnings.showwarning = show

    def restore(self):
        self._warnings.showwarning = self._old


def _changed_keys(outdir: Path, case) -> list[str] | None:
    """The keys in which ``case`` differs from the case the finished run in ``outdir``
    was made with (as ``[section] key: old -> new``), from probe.nc's ``case``
    attribute; None when that cannot be read."""
    try:
        import netCDF4

        with netCDF4.Dataset(outdir / "probe.nc", "r") as ds:
            old = json.loads(ds.getncattr("case"))
    except Exception:  # noqa: BLE001 - an unreadable record: say nothing specific
        return None
    new = json.loads(json.dumps(case.to_dict(), sort_keys=True, default=str))
    out = []
    for sec in sorted(set(old) | set(new)):
        a, b = old.get(sec) or {}, new.get(sec) or {}
        for key in sorted(set(a) | set(b)):
            if key not in a and sec in old and b.get(key) == _default(sec, key):
                continue  # a key the older version did not have, at its default
            if a.get(key) != b.get(key):
                out.append(f"[{sec}] {key}: {json.dumps(a.get(key))} -> "
                           f"{json.dumps(b.get(key))}")
    return out


def _default(section: str, key: str):
    """The schema's default of ``[section] key`` (a sentinel where there is none)."""
    from .config import sections

    for k in sections().get(section, (None, ()))[1]:
        if k.name == key:
            return k.default
    return _default


def _finished_message(outdir: Path, case) -> str:
    """Why a finished run in ``outdir`` is neither this case's nor extendable to it, and
    what to do."""
    changed = _changed_keys(outdir, case)
    other = [c for c in (changed or []) if not c.startswith("[run] t_end:")]
    if other:
        return (f"{OUTPUT_DIR}/ holds a finished run of another case (changed since: "
                f"{'; '.join(other)}); run the changed case in a new case directory, or "
                f"use --overwrite to replace the finished run")
    if changed:  # only t_end, and lower than the run's
        return (f"{OUTPUT_DIR}/ already holds this case run further "
                f"({changed[0].split(': ', 1)[1]}); its results stand, or use --overwrite "
                f"to run it again to the shorter t_end")
    return (f"{OUTPUT_DIR}/ already holds a finished run; raise [run] t_end to extend it "
            f"or use --overwrite to start over")


def _already_done(outdir: Path, case) -> dict | None:
    """The summary of a finished run of this very case (its checkpoint's fingerprint)
    to this t_end, else None."""
    try:
        summary = json.loads((outdir / SUMMARY_FILE).read_text())
        from . import checkpoint

        checkpoint.load(outdir, case)
        t_end = float(summary["t_end"])
    except Exception:  # noqa: BLE001 - anything unusable means: not this run
        return None
    return summary if abs(case.run.t_end - t_end) <= 1e-12 * max(1.0, t_end) else None


def _can_extend(outdir: Path, case) -> bool:
    """True when a finished run in ``outdir`` can be extended to the case's t_end."""
    try:
        summary = json.loads((outdir / SUMMARY_FILE).read_text())
        from . import checkpoint

        meta, _ = checkpoint.load(outdir, case)
    except Exception:  # noqa: BLE001 - anything unusable means: not extendable
        return False
    return case.run.t_end > float(summary.get("t_end", math.inf)) * (1 + 1e-12) \
        and abs(meta["t"] - float(summary["t_end"])) <= 1e-9 * max(1.0, meta["t"])
