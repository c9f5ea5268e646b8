"""Numba warm-up of the sweep's workers: a tiny case of each kind before any point runs.

The first worker on a machine type compiles (or loads the cache) while holding a file
lock in ``SWEEP_DIR/.warmup/``; the others only read the cache, so no two processes
write the cache at once.
"""
from __future__ import annotations

import copy
import hashlib
import json
import logging
import math
import os
import sys
import time
from pathlib import Path

from ..config import Case
from ..files import file_lock, utc_now
from .spec import Sweep

__all__ = ["WARMUP_DIR", "warmup_cases", "warm_up", "warmup_plugin"]

WARMUP_DIR = ".warmup"

_log = logging.getLogger("fpd_fv.sweep")


def warmup_cases(sweep: Sweep) -> list[dict]:
    """Tiny cases with the kinds of the sweep's points (method, scheme, solver, time
    step policy, with/without hosts): a few steps in a small box compile every kernel
    a point will use."""
    seen, out = set(), []
    for p in sweep.points:
        d = p.case.to_dict()
        s, fl, r = d["system"], d["fluid"], d["run"]
        a = max(s["a_A"], s["a_B"])
        hosts = s["phi"] > 0
        # hosts need a box that holds a few of them at phi = 0.3
        L = max(64 if hosts else 32, int(math.ceil(2 * (a + 4 * fl["xi"]))) + 4)
        w = copy.deepcopy(d)
        w["system"].update(L=L, phi=0.3 if hosts else 0.0, seed=1)
        step = r["dt"] if r["dt"] is not None else r["dt_init"]
        w["run"].update(t_end=3 * step, progress_every=1e9, log_every=10 ** 6)
        w["output"].update(checkpoint_every=1e9)
        key = json.dumps([d["method"], s["phi"] > 0, r["dt"] is None, r["dt_init"] >= 1],
                         sort_keys=True)
        if key not in seen:
            seen.add(key)
            out.append(w)
    return out


def _warmup_key(cases: list[dict]) -> str:
    """Identifies a Numba cache state: CPU, Python, numba and the solver sources."""
    import platform

    h = hashlib.sha256()
    try:
        import llvmlite.binding as llvm
        import numba

        h.update(f"{llvm.get_host_cpu_name()} {numba.__version__}".encode())
    except Exception:  # noqa: BLE001
        h.update(platform.processor().encode())
    h.update(f"{sys.version} {platform.machine()}".encode())
    pkg = Path(__file__).resolve().parent.parent  # the fpd_fv package
    for f in sorted(pkg.rglob("*.py")):
        st = f.stat()
        h.update(f"{f.relative_to(pkg)} {st.st_mtime_ns} {st.st_size}".encode())
    h.update(json.dumps(cases, sort_keys=True).encode())
    return h.hexdigest()[:16]


def warm_up(cases: list[dict], lock_dir: str) -> dict:
    """Run the warm-up ``cases`` in this process (a worker) so that its Numba kernels
    are compiled before any point runs.  The first process for a given cache state
    (:func:`_warmup_key`) compiles holding ``lock_dir/warmup.lock`` and leaves a marker;
    later ones load the cache without writing it.  Returns {"seconds", "compiled"}."""
    import tempfile

    t0 = time.perf_counter()
    lock_dir = Path(lock_dir)
    lock_dir.mkdir(parents=True, exist_ok=True)
    marker = lock_dir / f"{_warmup_key(cases)}.done"
    compiled = False
    if marker.exists():
        _run_warm(cases, tempfile)
    else:
        with file_lock(lock_dir / "warmup.lock"):
            if not marker.exists():
                _run_warm(cases, tempfile)
                marker.write_text(utc_now() + "\n")
                compiled = True
        if not compiled:
            _run_warm(cases, tempfile)
    return {"seconds": time.perf_counter() - t0, "compiled": compiled, "pid": os.getpid()}


def _run_warm(cases, tempfile):
    from ..simulation import run_case

    logger = logging.getLogger("fpd_fv")
    old = logger.disabled
    logger.disabled = True
    try:
        for d in cases:
            with tempfile.TemporaryDirectory(prefix="fpd_fv_warmup_") as tmp:
                try:
                    run_case(Case.from_dict(d), Path(tmp) / "output")
                except Exception:  # noqa: BLE001 - the point itself will report it
                    _log.warning("warm-up case failed", exc_info=True)
    finally:
        logger.disabled = old


def warmup_plugin(cases, lock_dir):
    from distributed.diagnostics.plugin import WorkerPlugin

    class WarmUp(WorkerPlugin):
        """Compile the kernels on every worker (also on workers that join later)."""

        name = "fpd_fv-warmup"

        def __init__(self, cases, lock_dir):
            self.cases, self.lock_dir = cases, lock_dir

        async def setup(self, worker):
            import asyncio

            loop = asyncio.get_running_loop()
            await loop.run_in_executor(None, warm_up, self.cases, self.lock_dir)

    return WarmUp(cases, lock_dir)
