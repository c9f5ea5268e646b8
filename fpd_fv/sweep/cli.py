"""``fpd_fv sweep SWEEP_DIR`` and ``fpd_fv collect SWEEP_DIR``: arguments and exit codes."""
from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from ..errors import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, CaseError,
                      error)
from .collect import collect, collect_rows
from .execute import run_sweep
from .points import finished_cases, prepare
from .spec import load_sweep

__all__ = ["sweep_main", "collect_main"]


def sweep_main(argv: list[str]) -> int:
    """``fpd_fv sweep SWEEP_DIR [--workers N | --scheduler ADDRESS] [--list]``."""
    ap = argparse.ArgumentParser(
        prog="fpd_fv sweep",
        description="Run every point of SWEEP_DIR/sweep.toml as a dask.distributed task "
                    "(finished points are skipped, interrupted ones resume), then collect "
                    "the results into SWEEP_DIR/sweep.nc, sweep.csv and sweep.md.",
        epilog="Exit codes: 0 all points finished, 1 some failed, 2 bad sweep, "
               "130 interrupted.")
    ap.add_argument("sweep_dir", metavar="SWEEP_DIR")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None,
                   help="LocalCluster worker processes (default: one per core)")
    g.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="use the dask scheduler at ADDRESS (e.g. tcp://host:8786)")
    ap.add_argument("--status-every", type=float, default=30.0, metavar="SECONDS",
                    help="progress line cadence (default 30 s; also at every finished "
                         "point)")
    ap.add_argument("--list", action="store_true",
                    help="write the point directories, list them with their state, "
                         "run nothing")
    ap.add_argument("--reuse", action="append", default=[], metavar="OTHER_SWEEP_DIR",
                    help="copy the output of finished points of the same case from "
                         "another sweep instead of running them (repeatable)")
    args = ap.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        error(f"--workers {args.workers}: must be an integer >= 1")
        return EXIT_USAGE
    if not (math.isfinite(args.status_every) and args.status_every > 0):
        error(f"--status-every {args.status_every}: must be a finite number > 0 (seconds)")
        return EXIT_USAGE
    if args.scheduler is not None:
        try:
            _check_scheduler(args.scheduler)
        except CaseError as exc:
            error(str(exc))
            return EXIT_USAGE
        except OSError as exc:
            error(f"--scheduler {args.scheduler}: cannot connect ({exc.strerror or exc}); "
                  f"start the scheduler or fix the address; nothing was written")
            return EXIT_FAILED
    try:
        sweep = load_sweep(args.sweep_dir)
    except CaseError as exc:
        error(str(exc))
        return EXIT_USAGE
    try:
        finished_cases(args.reuse)  # a bad --reuse is refused before anything is written
    except CaseError as exc:
        error(str(exc))
        return EXIT_USAGE
    if args.list:
        status = prepare(sweep)
        for p in sweep.points:
            print(f"{status[p.name]:9s} {p.name}")
        return EXIT_OK

    def on_term(signum, frame):
        raise KeyboardInterrupt

    # both installed explicitly, as a single run does: a sweep started from a
    # background shell job inherits SIGINT ignored, and Ctrl-C / kill -INT must
    # still stop it the same way
    old = {sig: signal.signal(sig, on_term) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        res = run_sweep(args.sweep_dir, scheduler=args.scheduler, n_workers=args.workers,
                        status_every=args.status_every, reuse=args.reuse)
    except KeyboardInterrupt:
        print("fpd_fv: sweep interrupted; run it again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    except CaseError as exc:
        error(str(exc))
        return EXIT_USAGE
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
    return EXIT_OK if res.ok else EXIT_FAILED


#: seconds to wait for the scheduler's port before giving up
SCHEDULER_TIMEOUT = 5.0


def _check_scheduler(address: str) -> None:
    """Raise CaseError for an address that is not ``[tcp://]HOST:PORT`` and OSError
    when nothing listens there, before any point directory is written."""
    import socket
    from urllib.parse import urlsplit

    text = address if "://" in address else f"tcp://{address}"
    try:
        parts = urlsplit(text)
        host, port, scheme = parts.hostname, parts.port, parts.scheme
    except ValueError:
        host = port = scheme = None
    if not host or port is None or scheme not in ("tcp", "tls"):
        raise CaseError(f"--scheduler {address}: must be an address tcp://HOST:PORT "
                        f"(e.g. tcp://127.0.0.1:8786)")
    with socket.create_connection((host, port), timeout=SCHEDULER_TIMEOUT):
        pass


def collect_main(argv: list[str]) -> int:
    """``fpd_fv collect SWEEP_DIR``: write sweep.nc, sweep.csv, sweep.md."""
    ap = argparse.ArgumentParser(
        prog="fpd_fv collect",
        description="Gather the finished points of a sweep into SWEEP_DIR/sweep.nc "
                    "(CF netCDF over the sweep dims), sweep.csv and sweep.md.")
    ap.add_argument("sweep_dir", metavar="SWEEP_DIR")
    ap.add_argument("--refresh-reference", action="store_true",
                    help="first fill in C_D1 (and C_D/C_D1) of finished FPD runs whose "
                         "summary has none, from the drag table as it is now (after "
                         "`fpd_fv calibrate` added their box size)")
    args = ap.parse_args(argv)
    try:
        sweep = load_sweep(args.sweep_dir)
        if args.refresh_reference:
            from .collect import refresh_reference

            for p in sweep.points:
                src = refresh_reference(p.dir(sweep.dir))
                if src is not None:
                    print(f"collect: {p.name}: C_D1 from {src}")
        paths = collect(sweep)
    except CaseError as exc:
        error(str(exc))
        return EXIT_USAGE
    rows = collect_rows(sweep)
    n = sum(r["status"] == "finished" for r in rows)
    print(Path(paths[2]).read_text(encoding="utf-8"), end="")
    print(f"collect: {n}/{len(rows)} points finished -> "
          + ", ".join(str(p) for p in paths))
    return EXIT_OK
