"""Command line: ``fpd_fv CASE_DIR [--overwrite]`` and ``fpd_fv SUBCOMMAND ...``.

The top layer: it imports what it runs, and nothing imports it.  Running a case is
the case-directory protocol of :mod:`fpd_fv.rundir` (run, resume or extend); this
module parses the arguments, prints the result line or the one error line, and
returns the exit code (:mod:`fpd_fv.errors`): 0 done; 1 the run failed (traceback in
output/run.log); 2 bad usage or a bad case (nothing is written); 3 blow-up; 130
interrupted (output/ keeps the partial run, without summary.json).

Subcommands live in :data:`SUBCOMMANDS`, name -> ``handler(argv) -> int``; add one with
the :func:`subcommand` decorator here.  A first argument that names a subcommand runs
it, unless it is also an existing case directory (one holding case.toml).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Callable, Sequence

from fpd_fv import __version__
from fpd_fv.config import CASE_FILE
from fpd_fv.errors import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, PROG,
                           CaseError, EnvironmentFault, error, exit_code)
from fpd_fv.rundir import OUTPUT_DIR, RunResult, run_case_dir

__all__ = ["main", "run_command", "subcommand", "SUBCOMMANDS"]

#: name -> handler(argv) -> exit code
SUBCOMMANDS: dict[str, Callable[[list[str]], int]] = {}
#: name -> (usage, what it does), for the top-level --help
SUBCOMMAND_HELP: dict[str, tuple[str, str]] = {}


def subcommand(name: str, usage: str = "", summary: str = ""):
    """Register ``handler(argv: list[str]) -> int`` as ``fpd_fv NAME ...``; ``usage``
    and ``summary`` are its line in ``fpd_fv --help``."""
    def register(handler: Callable[[list[str]], int]):
        SUBCOMMANDS[name] = handler
        SUBCOMMAND_HELP[name] = (usage or f"{name} ...", summary)
        return handler
    return register


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``fpd_fv`` and ``python -m fpd_fv``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in SUBCOMMANDS and not (Path(argv[0]) / CASE_FILE).is_file():
        return _call(SUBCOMMANDS[argv[0]], argv[1:])
    return _call(run_command, argv)


def _call(handler: Callable[[list[str]], int], argv: list[str]) -> int:
    """Run ``handler``; whatever escapes it is one error line, never a traceback:
    CaseError exit 2 (bad input), an environment fault or OSError exit 1."""
    import warnings

    old_show = warnings.showwarning
    warnings.showwarning = _one_line_warning
    try:
        return handler(argv)
    except SystemExit as exc:  # argparse: --help, or a usage error it printed
        code = exc.code
        return code if isinstance(code, int) else (EXIT_OK if code is None else EXIT_USAGE)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (CaseError, EnvironmentFault) as exc:
        error(str(exc))
        return exit_code(exc)
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        error(f"{where}{exc.strerror or exc}; nothing more was written")
        return EXIT_FAILED
    except MemoryError:
        error("out of memory")
        return EXIT_FAILED
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one line
        error(f"internal error: {type(exc).__name__}: {exc}")
        return EXIT_FAILED
    finally:
        warnings.showwarning = old_show


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    """A Python warning as one line, without the source line it came from."""
    print(f"{PROG}: warning: {message}", file=sys.stderr)


def _parser() -> argparse.ArgumentParser:
    width = max((len(u) for u, _ in SUBCOMMAND_HELP.values()), default=0)
    subs = "\n".join(f"  {PROG} {u:<{width}}  {what}"
                     for u, what in SUBCOMMAND_HELP.values()) or "  (none yet)"
    parser = argparse.ArgumentParser(
        prog=PROG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run a case: a probe dragged through a 2D suspension, by fluid "
                    "particle dynamics (FPD)\nor relaxation dynamics (RD).",
        epilog=f"subcommands ({PROG} SUBCOMMAND --help for each):\n{subs}\n\n"
               "exit codes: 0 done (also: nothing to do), 1 run failed, 2 bad usage or "
               "case, 3 blow-up,\n130 interrupted.  The model and every quantity: "
               "docs/physics.md.")
    parser.add_argument("case_dir", metavar="CASE_DIR",
                        help=f"directory holding {CASE_FILE}; results go to "
                             f"CASE_DIR/{OUTPUT_DIR}/")
    parser.add_argument("--overwrite", action="store_true",
                        help=f"delete CASE_DIR/{OUTPUT_DIR}/ and start over")
    parser.add_argument("--threads", type=_positive_int, default=None, metavar="N",
                        help="threads of the parallel kernels (default: $FPD_FV_THREADS, "
                             "$OMP_NUM_THREADS or $NUMBA_NUM_THREADS, else 1; at most "
                             "the cores of the affinity mask; results do not depend on it)")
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
    """``fpd_fv CASE_DIR [--overwrite] [--threads N]``: run one case."""
    args = _parser().parse_args(argv)
    result = run_case_dir(args.case_dir, overwrite=args.overwrite, threads=args.threads)
    report(result)
    return result.exit_code


def report(result: RunResult) -> None:
    """The result line of a finished run on stdout, or its one error line on stderr."""
    if result.ok:
        if result.message:  # "nothing to do: ..."
            print(f"{PROG}: {result.message}")
        print(_result_line(result.summary, result.summary_path))
    elif result.status == "interrupted" and result.exit_code == 130:
        print(f"{PROG}: {result.message}", file=sys.stderr)
    else:
        error(result.message)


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
    elif summary.get("C_D") is None and "too_few_records" in (summary.get("quality_flags")
                                                             or {}):
        head = "no C_D (too few probe records)"
    if summary.get("drive_mode") == "oscillatory":
        head = (f"C* = {num('C_D_real', '.4g')} {pm} {num('C_D_real_err', '.2g')} "
                f"+ i ({num('C_D_imag', '.4g')} {pm} {num('C_D_imag_err', '.2g')}) at omega = "
                f"{num('omega', '.4g')} over {summary.get('n_periods')} periods")
    flags = sorted(summary.get("quality_flags") or {})
    if summary.get("drive_mode") == "oscillatory":
        flags = [f for f in flags if f == "too_few_periods"]
    if flags and (summary.get("C_D") is not None
                  or summary.get("drive_mode") == "oscillatory"):
        head += f" ({', '.join(flags)}: see the warnings above)"
    drive = (f"V = {num('V', '.4g')} held, F_mean = {num('F_mean', '.4g')} {pm} "
             f"{num('F_err', '.2g')}" if summary.get("V") is not None else
             f"V_mean = {num('V_mean', '.4g')}, F_eff = {num('F_eff', '.4g')}")
    return (f"{head}  ({drive}, "
            f"steps = {summary.get('steps', 'n/a')}, "
            f"wall = {num(wall, '.1f')}s)  -> {path}")


@subcommand("calibrate", "calibrate --L 64 128 ...",
            "FPD single-particle drag table C_D1(L, a): the RD friction")
def calibrate_command(argv: list[str]) -> int:
    """``fpd_fv calibrate ...``: see :mod:`fpd_fv.calibration`."""
    from fpd_fv.calibration import main as calibrate_main

    return calibrate_main(argv)


@subcommand("analyze", "analyze CASE_DIR",
            "C_D with errors, maps, G_p, G_u, figures: output/analysis.nc, figures/")
def analyze_command(argv: list[str]) -> int:
    """``fpd_fv analyze CASE_DIR ...``: see :mod:`fpd_fv.analysis.report`."""
    from fpd_fv.analysis.report import main as analyze_main

    return analyze_main(argv)


@subcommand("movie", "movie CASE_DIR",
            "animation of particles and force chains over the flow: MP4, else GIF")
def movie_command(argv: list[str]) -> int:
    """``fpd_fv movie CASE_DIR ...``: see :mod:`fpd_fv.analysis.movie`."""
    from fpd_fv.analysis.movie import main as movie_main

    return movie_main(argv)


@subcommand("sweep", "sweep SWEEP_DIR",
            "run a parameter sweep (sweep.toml) on dask.distributed")
def sweep_command(argv: list[str]) -> int:
    """``fpd_fv sweep SWEEP_DIR ...``: see :mod:`fpd_fv.sweep`."""
    from fpd_fv.sweep.cli import sweep_main

    return sweep_main(argv)


@subcommand("collect", "collect SWEEP_DIR",
            "tabulate a sweep: sweep.nc, sweep.csv, sweep.md")
def collect_command(argv: list[str]) -> int:
    """``fpd_fv collect SWEEP_DIR``: see :mod:`fpd_fv.sweep.collect`."""
    from fpd_fv.sweep.cli import collect_main

    return collect_main(argv)


@subcommand("fit", "fit SWEEP_DIR",
            "fit the divergence law C_D/C_D1 = (1 - Phi/Phi_J)^-alpha per method")
def fit_command(argv: list[str]) -> int:
    """``fpd_fv fit SWEEP_DIR ...``: see :mod:`fpd_fv.fit`."""
    from fpd_fv.fit import fit_main

    return fit_main(argv)


if __name__ == "__main__":
    sys.exit(main())
