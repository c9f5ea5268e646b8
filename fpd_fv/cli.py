"""Command line: ``fpd_fv CASE_DIR [--overwrite]`` and ``fpd_fv SUBCOMMAND ...``.

Running a case reads ``CASE_DIR/case.toml``, runs it, and leaves in
``CASE_DIR/output/`` the run's own files, ``run.log`` and ``summary.json`` (written
last and atomically, so its presence means the run finished).

Exit codes: 0 done; 1 the run failed (traceback in output/run.log); 2 bad usage or a
bad case (nothing is written); 130 interrupted (output/ keeps the partial run, without
summary.json).

Subcommands live in :data:`SUBCOMMANDS`, name -> ``handler(argv) -> int``; add one with
the :func:`subcommand` decorator.  A first argument that names a subcommand runs it,
unless it is also an existing case directory (one holding case.toml).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable, Sequence

from fpd_fv import __version__
from fpd_fv.config import CASE_FILE, CaseError, load_case
from fpd_fv.progress import Progress

__all__ = ["main", "run_command", "subcommand", "SUBCOMMANDS", "write_json_atomic",
           "OUTPUT_DIR", "SUMMARY_FILE", "LOG_FILE", "EXIT_OK", "EXIT_FAILED",
           "EXIT_USAGE", "EXIT_INTERRUPTED"]

PROG = "fpd_fv"
OUTPUT_DIR = "output"
SUMMARY_FILE = "summary.json"
LOG_FILE = "run.log"

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_BLOWUP = 3  # non-finite or runaway state; the last good checkpoint is kept

#: name -> handler(argv) -> exit code
SUBCOMMANDS: dict[str, Callable[[list[str]], int]] = {}


def subcommand(name: str):
    """Register ``handler(argv: list[str]) -> int`` as ``fpd_fv NAME ...``."""
    def register(handler: Callable[[list[str]], int]):
        SUBCOMMANDS[name] = handler
        return handler
    return register


def error(message: str) -> None:
    """One line on stderr, the way every fpd_fv error is reported."""
    print(f"{PROG}: error: {message}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fpd_fv`` and ``python -m fpd_fv``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in SUBCOMMANDS and not (Path(argv[0]) / CASE_FILE).is_file():
        return _call(SUBCOMMANDS[argv[0]], argv[1:])
    return _call(run_command, argv)


def _call(handler: Callable[[list[str]], int], argv: list[str]) -> int:
    try:
        return handler(argv)
    except SystemExit as exc:  # argparse: --help, or a usage error it printed
        code = exc.code
        return code if isinstance(code, int) else (EXIT_OK if code is None else EXIT_USAGE)


def _parser() -> argparse.ArgumentParser:
    subs = ", ".join(sorted(SUBCOMMANDS)) or "(none yet)"
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Run a case: a probe dragged through a 2D suspension, by fluid "
                    "particle dynamics (FPD) or relaxation dynamics (RD).",
        epilog=f"Also: {PROG} SUBCOMMAND ...  (subcommands: {subs}).  Exit codes: 0 "
               "done, 1 run failed, 2 bad usage or case, 130 interrupted.")
    parser.add_argument("case_dir", metavar="CASE_DIR",
                        help=f"directory holding {CASE_FILE}; results go to "
                             f"CASE_DIR/{OUTPUT_DIR}/")
    parser.add_argument("--overwrite", action="store_true",
                        help=f"delete CASE_DIR/{OUTPUT_DIR}/ and start over")
    parser.add_argument("--threads", type=_positive_int, default=None, metavar="N",
                        help="threads of the parallel kernels (default: $FPD_FV_THREADS, "
                             "else every core; results do not depend on it)")
    parser.add_argument("--version", action="version",
                        version=f"%(prog)s {__version__}")
    return parser


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{n} must be >= 1")
    return n


def run_command(argv: list[str]) -> int:
    """``fpd_fv CASE_DIR [--overwrite]``: run one case."""
    args = _parser().parse_args(argv)
    case_dir = Path(args.case_dir)
    try:
        case = load_case(case_dir)
    except CaseError as exc:
        error(str(exc))
        return EXIT_USAGE

    outdir = case_dir / OUTPUT_DIR
    if outdir.exists() and not outdir.is_dir():
        error(f"{outdir} exists and is not a directory; move it away")
        return EXIT_USAGE
    extend = False
    if (outdir / SUMMARY_FILE).exists() and not args.overwrite:
        # a finished run is extended (not clobbered) when t_end was raised
        extend = _can_extend(outdir, case)
        if not extend:
            error(f"{OUTPUT_DIR}/ already holds a finished run; raise [run] t_end to extend "
                  f"it or use --overwrite to start over")
            return EXIT_USAGE

    try:  # before touching output/, so a broken install writes nothing
        from fpd_fv.simulation import run_case
    except ImportError as exc:
        error(f"cannot load the solver ({exc})")
        return EXIT_FAILED
    try:
        from fpd_fv import threads

        n_threads = threads.set_threads(args.threads)
    except ValueError as exc:  # a bad FPD_FV_THREADS
        error(str(exc))
        return EXIT_USAGE
    try:  # what this version cannot run is refused before anything is written
        from fpd_fv.simulation import check_supported
    except ImportError:
        check_supported = None
    if check_supported is not None:
        try:
            # a running case, or a checkpoint that cannot be resumed, is refused here
            check_supported(case, None if args.overwrite else outdir)
        except CaseError as exc:
            error(str(exc))
            return EXIT_USAGE

    if args.overwrite and outdir.exists():
        shutil.rmtree(outdir)
    outdir.mkdir(exist_ok=True)
    if extend:  # the checkpoint carries the run on; the old summary is no longer true
        (outdir / SUMMARY_FILE).unlink()

    log, handlers = _setup_logging(outdir / LOG_FILE)
    progress = Progress(case.run.t_end, every=case.run.progress_every)
    try:
        log.info("fpd_fv %s: case %s", __version__, case_dir)
        log.info("resolved configuration: %s", json.dumps(case.to_dict(), sort_keys=True))
        log.info("threads: %d (Numba threading layer %s)", n_threads,
                 threads.info()["layer"])
        try:
            summary = run_case(case, outdir, progress=progress)
        finally:
            progress.close()
        path = write_json_atomic(outdir / SUMMARY_FILE, summary)
        log.info("summary: %s", json.dumps(_jsonable(summary), sort_keys=True))
    except KeyboardInterrupt:
        log.warning("interrupted", extra=_FILE_ONLY)
        print(f"{PROG}: interrupted; {outdir} keeps the partial run (no {SUMMARY_FILE})",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001
        sim = sys.modules.get("fpd_fv.simulation")
        BlowUp, Interrupted, OutputFailure = (getattr(sim, n, ()) for n in
                                              ("BlowUp", "Interrupted", "OutputFailure"))
        if isinstance(exc, Interrupted):
            log.warning("%s", exc, extra=_FILE_ONLY)
            error(str(exc))
            return 128 + exc.signum
        if isinstance(exc, BlowUp):
            log.error("%s", exc, extra=_FILE_ONLY)
            error(str(exc))
            return EXIT_BLOWUP
        if isinstance(exc, OutputFailure):
            log.error("%s", exc, exc_info=True, extra=_FILE_ONLY)
            error(str(exc))
            return EXIT_FAILED
        if isinstance(exc, CaseError):  # the solver found a problem with the case itself
            log.error("%s", exc, extra=_FILE_ONLY)
            error(str(exc))
            return EXIT_USAGE
        log.error("run failed", exc_info=True, extra=_FILE_ONLY)
        error(f"run failed: {type(exc).__name__}: {exc} (traceback in {outdir / LOG_FILE})")
        return EXIT_FAILED
    finally:
        for h in handlers:
            log.removeHandler(h)
            h.close()

    print(_result_line(summary, path))
    return EXIT_OK


#: ``extra=`` for records that go to run.log only (stderr gets its own one line)
_FILE_ONLY = {"file_only": True}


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
    return log, [to_file, to_console]


def _jsonable(obj: Any) -> Any:
    """Plain JSON types: numpy scalars and arrays unwrapped, paths as strings,
    NaN and infinities as null (JSON has no spelling for them)."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (bool, str, int)) or obj is None:
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if hasattr(obj, "tolist"):  # numpy scalar or array
        return _jsonable(obj.tolist())
    raise TypeError(f"summary value of type {type(obj).__name__} is not JSON: {obj!r}")


def _can_extend(outdir: Path, case) -> bool:
    """True when a finished run in ``outdir`` can be extended to the case's t_end."""
    try:
        summary = json.loads((outdir / SUMMARY_FILE).read_text())
        from fpd_fv import checkpoint

        meta, _ = checkpoint.load(outdir, case)
    except Exception:  # noqa: BLE001 - anything unusable means: not extendable
        return False
    return case.run.t_end > float(summary.get("t_end", math.inf)) * (1 + 1e-12) \
        and abs(meta["t"] - float(summary["t_end"])) <= 1e-9 * max(1.0, meta["t"])


def write_json_atomic(path: Path, data: Any) -> Path:
    """Write ``data`` as JSON (indent 2, sorted keys) so that ``path`` is either the
    old file or the complete new one, never a torn write."""
    path = Path(path)
    text = json.dumps(_jsonable(data), indent=2, sort_keys=True, allow_nan=False) + "\n"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; summaries are for all
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def _result_line(summary: dict, path: Path) -> str:
    def num(key: str, spec: str) -> str:
        v = summary.get(key)
        if isinstance(v, bool) or v is None:
            return "n/a"
        try:
            v = float(v)
        except (TypeError, ValueError):
            return str(v)
        return format(v, spec) if math.isfinite(v) else "n/a"

    wall = next((k for k in ("wall_seconds", "wall_s", "wall") if k in summary), "wall_seconds")
    pm = "±"
    try:
        pm.encode(sys.stdout.encoding or "ascii")
    except (UnicodeEncodeError, LookupError):
        pm = "+/-"
    head = f"C_D = {num('C_D', '.4g')} {pm} {num('C_D_err', '.2g')}"
    if summary.get("stuck"):
        head = "probe stuck (no C_D)"
    return (f"{head}  (V_mean = {num('V_mean', '.4g')}, F_eff = {num('F_eff', '.4g')}, "
            f"steps = {summary.get('steps', 'n/a')}, "
            f"wall = {num(wall, '.1f')}s)  -> {path}")


# subcommands defined in other modules register themselves on import
import fpd_fv.calibration  # noqa: E402,F401  (calibrate)


@subcommand("analyze")
def analyze_command(argv: list[str]) -> int:
    """``fpd_fv analyze CASE_DIR ...``: see :mod:`fpd_fv.analysis.report`."""
    from fpd_fv.analysis.report import main as analyze_main

    return analyze_main(argv)


@subcommand("sweep")
def sweep_command(argv: list[str]) -> int:
    """``fpd_fv sweep SWEEP_DIR ...``: see :mod:`fpd_fv.sweep`."""
    from fpd_fv.sweep import sweep_main

    return sweep_main(argv)


@subcommand("collect")
def collect_command(argv: list[str]) -> int:
    """``fpd_fv collect SWEEP_DIR``: see :mod:`fpd_fv.sweep`."""
    from fpd_fv.sweep import collect_main

    return collect_main(argv)


@subcommand("fit")
def fit_command(argv: list[str]) -> int:
    """``fpd_fv fit SWEEP_DIR ...``: see :mod:`fpd_fv.fit`."""
    from fpd_fv.fit import fit_main

    return fit_main(argv)


if __name__ == "__main__":
    sys.exit(main())
