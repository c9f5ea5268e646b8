"""Running a sweep on dask.distributed: the points as tasks, longest first, with progress.

:func:`run_sweep` prepares the point directories (:mod:`fpd_fv.sweep.points`), warms
the workers up (:mod:`fpd_fv.sweep.warmup`), runs every unfinished point as a
:func:`fpd_fv.sweep.task.run_point` task, logs progress to ``SWEEP_DIR/sweep.log``
and collects the results (:mod:`fpd_fv.sweep.collect`).
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import logging
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .collect import collect
from .points import prepare
from .spec import Point, load_sweep
from .task import run_point
from .warmup import WARMUP_DIR, warmup_cases, warmup_plugin

__all__ = ["LOG_FILE", "SweepResult", "run_sweep", "point_cost", "status_line"]

LOG_FILE = "sweep.log"


class _SweepLog:
    """Appends timestamped lines to SWEEP_DIR/sweep.log and echoes them to ``stream``."""

    def __init__(self, path: Path, stream=None):
        self.path, self.stream = Path(path), stream

    def __call__(self, msg: str, echo: bool = True) -> None:
        stamp = _dt.datetime.now().strftime("%Y-%m-%d %H:%M:%S")
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(f"{stamp} {msg}\n")
        if echo and self.stream is not None:
            print(f"sweep: {msg}", file=self.stream, flush=True)


@dataclass
class SweepResult:
    """Outcome of :func:`run_sweep`: name -> task result dict, and the counts."""

    results: dict[str, dict]
    interrupted: bool = False

    def count(self, *status) -> int:
        return sum(r.get("status") in status for r in self.results.values())

    @property
    def ok(self) -> bool:
        return not self.interrupted and all(
            r.get("status") in ("done", "skipped") for r in self.results.values())


def _eta(seconds: float) -> str:
    from ..progress import format_duration

    return format_duration(seconds)


def run_sweep(sweep_dir, client=None, scheduler: str | None = None,
              n_workers: int | None = None, stream=sys.stderr,
              status_every: float = 30.0, collect_after: bool = True,
              reuse=None) -> SweepResult:
    """Prepare and run every unfinished point of ``SWEEP_DIR`` on dask.distributed.

    ``client``: a ``distributed.Client`` to use (kept open); else ``scheduler``, an
    address to connect to; else a LocalCluster of ``n_workers`` (default: one per
    core) single-threaded worker processes.  Progress (points done / running / failed /
    remaining, ETA) goes to ``stream`` and ``SWEEP_DIR/sweep.log``.  KeyboardInterrupt
    stops the local workers (points keep their checkpoints) and is re-raised.
    ``reuse``: other sweep directories whose finished points of the same case are
    copied instead of run (:func:`prepare`).
    """
    sweep = load_sweep(sweep_dir)
    log = _SweepLog(sweep.dir / LOG_FILE, stream)
    status = prepare(sweep, reuse, log)
    results: dict[str, dict] = {}
    todo = []
    for p in sweep.points:
        st = status[p.name]
        if st == "finished":
            results[p.name] = {"name": p.name, "status": "skipped"}
        elif st.startswith("conflict"):
            results[p.name] = {"name": p.name, "status": "failed", "error": st[10:]}
        else:
            todo.append(p)
    n_part = sum(status[p.name] in ("partial", "extend") for p in todo)
    log(f"{len(sweep.points)} points over ({', '.join(sweep.dims)}): "
        f"{len(sweep.points) - len(todo)} finished or refused, {len(todo)} to run "
        f"({n_part} resume or extend from a checkpoint)")
    for name, r in results.items():
        if r["status"] == "failed":
            log(f"{name}: refused: {r['error']}")
    res = SweepResult(results)
    if todo:
        try:
            _run_on_dask(sweep, todo, res, log, client, scheduler, n_workers, status_every)
        except KeyboardInterrupt:
            res.interrupted = True
            log(f"interrupted: {res.count('done')} points finished in this run; running "
                f"points keep their last checkpoint; run the sweep again to resume")
            raise
        finally:
            if collect_after:
                _collect_quietly(sweep, log)
    elif collect_after:
        _collect_quietly(sweep, log)
    failed = [n for n, r in results.items() if r.get("status") in ("failed", "busy")]
    log(f"end: {res.count('done')} run, {res.count('skipped')} skipped, "
        f"{len(failed)} failed or busy" + (f" ({', '.join(failed)})" if failed else ""))
    return res


def _collect_quietly(sweep, log):
    try:
        paths = collect(sweep)
        log(f"collected -> {', '.join(p.name for p in paths)}")
    except Exception as exc:  # noqa: BLE001 - the runs are safe; say why and go on
        log(f"collect failed: {type(exc).__name__}: {exc}")


def point_cost(p: Point) -> float:
    """A rough relative cost of a point, only to order the tasks: simulated time times
    lattice sites times the method's cost per site (``MethodSpec.cost_per_site``: FPD's
    lattice 1, RD a nominal per-particle cost)."""
    from ..methods import spec_of

    c = p.case
    L = float(c.system.L)
    return float(c.run.t_end) * L * L * spec_of(c.method).cost_per_site


def _start_client(client, scheduler, n_workers, log):
    from distributed import Client, LocalCluster

    if client is not None:
        return client, None, False
    if scheduler:
        log(f"connecting to the scheduler at {scheduler}")
        return Client(scheduler), None, True
    n = n_workers or _cores()
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    log(f"LocalCluster: {n} single-threaded worker processes")
    return Client(cluster), cluster, True


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        return os.cpu_count() or 1


def _run_on_dask(sweep, todo, res, log, client, scheduler, n_workers, status_every):
    from distributed import wait

    client, cluster, own = _start_client(client, scheduler, n_workers, log)
    pids = []
    try:
        cases = warmup_cases(sweep)
        t0 = time.perf_counter()
        info = client.run(os.getpid)
        pids = list(info.values())
        log(f"warming up {len(info)} workers on {len(cases)} tiny cases (Numba kernels)")
        client.register_plugin(warmup_plugin(cases, str(sweep.dir / WARMUP_DIR)))
        log(f"workers ready after {time.perf_counter() - t0:.1f} s")

        futures = {}
        costs = {p.name: point_cost(p) for p in todo}
        # longest first (LPT), so the long near-jamming points do not start last and
        # set the makespan.  On a cluster this function started, the points are fed
        # one per free worker thread: dask assigns submitted tasks to workers' local
        # queues at once (round robin), so submitting them all would not keep the
        # order.  On a given cluster (--scheduler, client=: it may scale adaptively
        # on its queue) all are submitted, ordered by dask priorities.
        queue = sorted(todo, key=point_cost, reverse=True)
        feed = cluster is not None
        pending = set()

        def top_up():
            slots = max(1, sum(client.nthreads().values())) if feed else len(queue)
            while queue and len(pending) < slots:
                p = queue.pop(0)
                f = client.submit(run_point, str(p.dir(sweep.dir)),
                                  key=f"fpd_fv-point-{p.name}", pure=False, retries=0,
                                  priority=int(point_cost(p)))
                futures[f] = p.name
                pending.add(f)

        top_up()
        start = time.perf_counter()
        last_status = start
        while pending:
            try:
                done, pending = wait(pending, timeout=min(status_every, 5.0),
                                     return_when="FIRST_COMPLETED")
            except TimeoutError:
                done = set()
            for f in done:
                name = futures[f]
                try:
                    r = f.result()
                except Exception as exc:  # noqa: BLE001 - KilledWorker and the like
                    r = {"name": name, "status": "failed",
                         "error": f"{type(exc).__name__}: {exc} (its checkpoints are kept; "
                                  f"run the sweep again to resume it)"}
                res.results[name] = r
                log(_point_line(r))
            top_up()
            now = time.perf_counter()
            if done or now - last_status >= status_every:
                log(status_line(res, futures, pending, client, start, len(sweep.points),
                                 costs, [p.name for p in queue]),
                    echo=True)
                last_status = now
    except KeyboardInterrupt:
        if cluster is not None:
            _kill(pids)
        raise
    finally:
        if own:
            with contextlib.suppress(Exception):
                client.close(timeout=10)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=10)


def _kill(pids):
    for pid in pids:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)


def _point_line(r: dict) -> str:
    name, st = r["name"], r.get("status")
    if st in ("done", "skipped"):
        if "C_D_real" in r:  # an oscillating drive: its complex drag
            what = (f"C* = {r['C_D_real']:.5g} + {r['C_D_imag']:.5g} i at omega = "
                    f"{r['omega']:.3g}" if r["C_D_real"] is not None
                    else "no C* (too few periods)")
        elif r.get("stuck"):
            what = "probe stuck"
        elif r.get("C_D") is not None:
            what = f"C_D = {r['C_D']:.5g} +- {r.get('C_D_err') or float('nan'):.2g}"
        else:
            what = "no C_D"
        extra = " (resumed)" if r.get("resumed") else ""
        return f"{name}: {st}{extra} in {r.get('wall', 0.0):.1f} s: {what}"
    return f"{name}: {st}: {r.get('error')}"


def status_line(res, futures, pending, client, start, total, costs=None,
                 queued=()) -> str:
    """The progress line.  ETA: the elapsed time times the estimated cost
    (:func:`point_cost`) of the points still pending or ``queued`` (not yet
    submitted; running ones at half) over the cost of those finished in this run;
    with the longest points first, counting points instead would overestimate it
    many times."""
    running, keys_running = 0, set()
    with contextlib.suppress(Exception):
        keys = {f.key for f in pending}
        keys_running = {k for ks in client.processing().values() for k in ks if k in keys}
        running = min(len(keys_running), sum(client.nthreads().values()))
    done = res.count("done", "skipped")
    failed = res.count("failed", "busy")
    remaining = total - done - failed
    el = time.perf_counter() - start
    if costs:
        ran_cost = sum(costs.get(futures[f], 0.0) for f in futures
                       if f not in pending and res.results.get(futures[f], {}).get(
                           "status") in ("done", "failed", "busy"))
        left = sum(costs.get(futures[f], 0.0) * (0.5 if f.key in keys_running else 1.0)
                   for f in pending) + sum(costs.get(n, 0.0) for n in queued)
        eta = el * left / ran_cost if ran_cost > 0 else float("nan")
    else:
        ran = res.count("done") + res.count("failed", "busy")
        eta = el / ran * (len(pending) + len(queued)) if ran else float("nan")
    return (f"{done}/{total} done, {running} running, {failed} failed, {remaining} "
            f"remaining, elapsed {_eta(el)}, ETA {_eta(eta)}")
