"""Parameter sweeps on dask.distributed: ``fpd_fv sweep SWEEP_DIR/`` and ``fpd_fv collect``.

A sweep directory holds ``sweep.toml``: a base case (any ``case.toml`` content under
``[base]``) and the values to vary, as a full grid, as explicit points, or both (each
explicit point combined with every grid combination)::

    [base]                      # a case.toml, one level down
    method = "fpd"
    [base.system]
    L = 64
    [base.run]
    t_end = 3000.0

    [grid]                      # the full product of these lists
    phi = [0.5, 0.6, 0.65]
    F = [0.1, 1.0]

    [[points]]                  # optional explicit points (each x the grid)
    method = "fpd"
    [[points]]
    method = "rd"
    run.t_end = 6000.0          # dotted keys reach any case key

    [sweep]                     # optional
    dims = ["method", "phi", "F"]   # the dimensions (default: see below)

Keys are a case key's short name where it is unique (``method``, ``scheme``,
``solver``, ``L``, ``phi``, ``probe``, ``seed``, ``F``, ``t_end``, ``dt_max``, ...) or
``section.key`` (``system.phi``, ``run.t_end``).  The dims are, by default, the keys
that vary from point to point, except those of ``[run]``, ``[output]`` and
``[solver]`` (how a case is run, say a t_end that grows with L): those are recorded
per point but do not name it.  Two points with the same dims are refused.

Layout (everything a point needs lives in its own directory, so a point is the same
thing as a case run by hand)::

    SWEEP_DIR/sweep.toml
    SWEEP_DIR/method=fpd__phi=0.5__F=0.1/case.toml     one case per point, named from
    SWEEP_DIR/method=fpd__phi=0.5__F=0.1/output/        its dims; output/ as for any run
    SWEEP_DIR/<point>/failed.json                       the error of a point that failed
    SWEEP_DIR/sweep.log                                 the sweep's own log
    SWEEP_DIR/sweep.nc, sweep.csv, sweep.md             ``collect``: dataset and table

Running: each point is one dask task that runs its case through the CLI's own code
path (:func:`fpd_fv.cli.run_command`): a point whose ``output/summary.json`` exists is
finished and skipped, a point with a checkpoint resumes from it, a point that fails
records ``failed.json`` and the others go on.  Finished work lives on disk, so a worker
that dies loses nothing but the steps since its point's last checkpoint (``[output]
checkpoint_every``, wall seconds); dask reruns its task elsewhere, which resumes.
Before any point runs, every worker runs a tiny case of each kind in the sweep so that
the Numba kernels are compiled (or loaded from the cache) first; the first worker on a
machine type compiles while holding a file lock in ``SWEEP_DIR/.warmup/``, the others
only read the cache, so no two processes write the cache at once.

By default the sweep starts a ``distributed.LocalCluster`` with one single-threaded
worker process per core (``--workers N`` to change it); ``--scheduler ADDRESS`` uses a
running cluster instead.  On SLURM, start the workers with dask-jobqueue and pass the
client (or the scheduler address)::

    from dask_jobqueue import SLURMCluster
    from distributed import Client
    from fpd_fv.sweep import run_sweep

    cluster = SLURMCluster(cores=1, processes=1, memory="4GB", walltime="24:00:00",
                           job_extra_directives=["--cpus-per-task=1"])
    cluster.adapt(minimum_jobs=1, maximum_jobs=64)
    with Client(cluster) as client:
        run_sweep("my_sweep", client=client)

Workers must see SWEEP_DIR at the same path (a shared file system) and run the same
fpd_fv.  Interrupting the sweep (Ctrl-C, SIGTERM) stops the local workers; running
points keep their last checkpoint and the next ``fpd_fv sweep`` resumes them.  With an
external cluster a point already running on a worker runs on to its end (dask cannot
stop a running task); a rerun meanwhile reports that point as busy.
"""
from __future__ import annotations

import argparse
import contextlib
import copy
import csv
import datetime as _dt
import hashlib
import io
import itertools
import json
import logging
import math
import os
import shutil
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .config import CASE_FILE, Case, CaseError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["SWEEP_FILE", "SweepError", "Point", "Sweep", "load_sweep", "prepare",
           "run_point", "point_status", "run_sweep", "collect", "collect_rows",
           "sweep_main", "collect_main", "case_toml", "TABLE_COLUMNS", "sweep_toml",
           "write_sweep", "study_arguments", "study_out", "run_study_sweep"]

SWEEP_FILE = "sweep.toml"
LOG_FILE = "sweep.log"
FAILED_FILE = "failed.json"
WARMUP_DIR = ".warmup"
OUTPUT = "output"
SUMMARY = "summary.json"

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130

_log = logging.getLogger("fpd_fv.sweep")


class SweepError(CaseError):
    """A sweep that cannot be run; ``str(err)`` is one line for the user."""


# ----------------------------------------------------------------------------- keys


def _defaults() -> dict:
    return Case.from_dict({}).to_dict()


def _key_table() -> dict[str, tuple[str, str]]:
    """Every accepted spelling -> (section, key) of the case dict ("method" for the
    [method] table): ``section.key`` always, the bare key where it is unique."""
    d = _defaults()
    full: dict[str, tuple[str, str]] = {}
    count: dict[str, list[tuple[str, str]]] = {}
    for sec, keys in d.items():
        for k in keys:
            full[f"{sec}.{k}"] = (sec, k)
            count.setdefault(k, []).append((sec, k))
    for k, where in count.items():
        if len(where) == 1:
            full.setdefault(k, where[0])
    full["method"] = ("method", "name")
    full["method.name"] = ("method", "name")
    return full


def short_name(sec: str, key: str) -> str:
    """The shortest spelling of a case key (``phi`` for system.phi)."""
    if (sec, key) == ("method", "name"):
        return "method"
    return key if _key_table().get(key) == (sec, key) else f"{sec}.{key}"


def _flatten(table: dict, prefix: str = "") -> dict[str, Any]:
    """{"run": {"t_end": 1}} and {"run.t_end": 1} both -> {"run.t_end": 1}."""
    out = {}
    for k, v in table.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out


#: sections that say how a case is run, not what is simulated: by default their
#: varying keys (a t_end that grows with L) are recorded but are not sweep dims
_CONTROL = ("run", "output", "solver")


def _resolve(name: str, where: str) -> tuple[str, str]:
    table = _key_table()
    if name in table:
        return table[name]
    import difflib

    near = difflib.get_close_matches(name, list(table), n=2)
    hint = f"; did you mean {' or '.join(repr(n) for n in near)}?" if near else ""
    raise SweepError(f"{SWEEP_FILE}: {where}: unknown case key {name!r}{hint} (use a "
                     f"case key such as phi, F, L, seed, method, or section.key)")


def _fmt(v: Any) -> str:
    """A value as it appears in a point's name: shortest round-trip form."""
    if isinstance(v, float):
        s = repr(v)
    else:
        s = str(v)
    safe = "".join(c if (c.isalnum() or c in "._+-") else "-" for c in s)
    return safe


# ----------------------------------------------------------------------------- sweep


@dataclass
class Point:
    """One point of a sweep: ``name`` (its directory), ``coords`` (dim -> value, the
    resolved case values), ``extra`` (other varying keys -> value) and the resolved
    ``case`` (a :class:`fpd_fv.config.Case`) with the case.toml content ``data``."""

    name: str
    coords: dict[str, Any]
    extra: dict[str, Any]
    case: Case
    data: dict

    def dir(self, sweep_dir: Path) -> Path:
        return Path(sweep_dir) / self.name


@dataclass
class Sweep:
    """A parsed sweep: its directory, ``dims`` (short key names, in order),
    ``varying`` (every varying key), the points and the raw text of sweep.toml."""

    dir: Path
    dims: list[str]
    varying: list[str]
    points: list[Point]
    text: str = ""
    base: dict = field(default_factory=dict)

    def point_dirs(self) -> list[Path]:
        return [p.dir(self.dir) for p in self.points]


def load_sweep(sweep_dir) -> Sweep:
    """Read and validate ``SWEEP_DIR/sweep.toml``; every point's case is validated
    (raises :class:`SweepError`, nothing is written)."""
    sweep_dir = Path(sweep_dir)
    path = sweep_dir / SWEEP_FILE
    if not path.is_file():
        raise SweepError(f"{path}: not found; a sweep directory must hold a {SWEEP_FILE}")
    text = path.read_text(encoding="utf-8").removeprefix("\ufeff")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SweepError(f"{SWEEP_FILE}: invalid TOML ({err})") from None
    return parse_sweep(raw, sweep_dir, text)


def parse_sweep(raw: dict, sweep_dir, text: str = "") -> Sweep:
    """The :class:`Sweep` of a sweep.toml-shaped mapping (see the module docstring)."""
    allowed = ("base", "grid", "points", "sweep")
    for k in raw:
        if k not in allowed:
            raise SweepError(f"{SWEEP_FILE}: unknown table [{k}] (allowed: "
                             f"{', '.join(allowed)})")
    base = raw.get("base", {})
    if not isinstance(base, dict):
        raise SweepError(f"{SWEEP_FILE}: [base] must be a table (a case.toml)")
    base = copy.deepcopy(base)
    if isinstance(base.get("method"), str):
        base["method"] = {"name": base["method"]}
    try:
        Case.from_dict(base, source=f"{SWEEP_FILE} [base]")
    except CaseError as exc:
        raise SweepError(str(exc)) from None

    grid_raw = _flatten(raw.get("grid", {}))
    grid: list[tuple[tuple[str, str], list]] = []
    for name, values in grid_raw.items():
        sk = _resolve(name, "[grid]")
        if not isinstance(values, list) or not values:
            raise SweepError(f"{SWEEP_FILE}: [grid] {name}: must be a non-empty list "
                             f"of values")
        if any(sk == g[0] for g in grid):
            raise SweepError(f"{SWEEP_FILE}: [grid] {name}: given twice")
        grid.append((sk, values))
    pts_raw = raw.get("points", [{}])
    if not isinstance(pts_raw, list) or not all(isinstance(p, dict) for p in pts_raw):
        raise SweepError(f"{SWEEP_FILE}: points must be an array of tables [[points]]")
    pts: list[dict[tuple[str, str], Any]] = []
    for i, p in enumerate(pts_raw or [{}]):
        q = {}
        for name, v in _flatten(p).items():
            sk = _resolve(name, f"[[points]] #{i + 1}")
            if any(sk == g[0] for g in grid):
                raise SweepError(f"{SWEEP_FILE}: [[points]] #{i + 1} {name}: also a "
                                 f"[grid] key")
            q[sk] = v
        pts.append(q)

    combos = []
    for p in pts:
        for values in itertools.product(*[v for _, v in grid]):
            over = dict(p)
            over.update({sk: v for (sk, _), v in zip(grid, values)})
            combos.append(over)
    order: list[tuple[str, str]] = []
    for p in pts:
        order += [sk for sk in p if sk not in order]
    order += [sk for sk, _ in grid if sk not in order]

    cases = []
    for over in combos:
        d = copy.deepcopy(base)
        for (sec, key), v in over.items():
            d.setdefault(sec, {})[key] = v
        cases.append(d)
    resolved = []
    for d, over in zip(cases, combos):
        label = ", ".join(f"{short_name(*sk)}={v!r}" for sk, v in over.items())
        try:
            c = Case.from_dict(d, source=f"{SWEEP_FILE} point ({label})")
        except CaseError as exc:
            raise SweepError(str(exc)) from None
        resolved.append(c)

    def value(c: Case, sk):
        return c.to_dict()[sk[0]][sk[1]]

    varying = [sk for sk in order
               if len({json.dumps(value(c, sk)) for c in resolved}) > 1]
    names = {short_name(*sk): sk for sk in order}
    dims_raw = (raw.get("sweep") or {}).get("dims")
    if dims_raw is None:
        dims = ([short_name(*sk) for sk in varying if sk[0] not in _CONTROL]
                or [short_name(*sk) for sk in varying] or [short_name(*sk) for sk in order])
    else:
        if not isinstance(dims_raw, list):
            raise SweepError(f"{SWEEP_FILE}: [sweep] dims must be a list of keys")
        dims = []
        for n in dims_raw:
            sk = _resolve(n, "[sweep] dims")
            if sk not in order:
                raise SweepError(f"{SWEEP_FILE}: [sweep] dims: {n!r} is not set by "
                                 f"[grid] or [[points]]")
            dims.append(short_name(*sk))
    extra = [short_name(*sk) for sk in varying if short_name(*sk) not in dims]

    points, seen = [], {}
    for c, d in zip(resolved, cases):
        coords = {n: value(c, names[n]) for n in dims}
        ex = {n: value(c, names[n]) for n in extra}
        name = "__".join(f"{n}={_fmt(v)}" for n, v in coords.items()) or "point"
        if name in seen:
            raise SweepError(f"{SWEEP_FILE}: two points have the same dims ({name}); "
                             f"add the key that tells them apart to [sweep] dims")
        seen[name] = True
        points.append(Point(name, coords, ex, c, d))
    return Sweep(Path(sweep_dir), dims, dims + extra, points, text, base)


# ----------------------------------------------------------------------------- case.toml


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write {v!r} to case.toml")
        s = repr(v)
        return s if any(c in s for c in ".en") else s + ".0"
    if isinstance(v, str):
        return json.dumps(v)
    raise TypeError(f"cannot write {type(v).__name__} to case.toml")


def case_toml(data: dict, header: str = "") -> str:
    """A case.toml for a case-shaped dict ({"method": {...}, "system": {...}, ...});
    None values (adaptive dt, table friction) are left out."""
    lines = [f"# {ln}" if ln else "#" for ln in header.splitlines()]
    known = list(_defaults())
    data = dict(sorted(data.items(), key=lambda kv: known.index(kv[0])
                       if kv[0] in known else len(known)))
    for sec, table in data.items():
        if not isinstance(table, dict):
            lines.append(f"{sec} = {_toml_value(table)}")
    for sec, table in data.items():
        if isinstance(table, dict):
            items = [(k, v) for k, v in table.items() if v is not None]
            if items:
                lines.append(f"\n[{sec}]")
                lines += [f"{k} = {_toml_value(v)}" for k, v in items]
    return "\n".join(lines).lstrip("\n") + "\n"


def _write_text_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def finished_cases(sweep_dirs) -> list[tuple[Case, Path]]:
    """(case, point directory) of every finished point of the sweeps ``sweep_dirs``."""
    from .config import load_case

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

    tmp = dst / (OUTPUT + ".reuse-tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    shutil.copytree(src / OUTPUT, tmp, copy_function=link_or_copy,
                    ignore=shutil.ignore_patterns("run.lock"))
    os.replace(tmp, dst / OUTPUT)


def prepare(sweep: Sweep, reuse=None, log=None) -> dict[str, str]:
    """Create each point's directory and case.toml (existing ones are kept when they
    describe the same case); returns name -> status (:func:`point_status`), with
    "conflict: ..." for a directory whose case.toml no longer matches sweep.toml.

    ``reuse``: other sweep directories; a point that has not started and whose case
    equals a finished point there gets a copy of that point's output (it is then
    finished, not run again)."""
    from .config import load_case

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
            if old != p.case:
                status[p.name] = (f"conflict: {p.name}/{CASE_FILE} differs from "
                                  f"{SWEEP_FILE}; move the directory away to rerun it")
                continue
        else:
            d.mkdir(parents=True, exist_ok=True)
            head = (f"sweep point {p.name} of {SWEEP_FILE} (written by fpd_fv sweep; "
                    f"edit {SWEEP_FILE}, not this file)")
            _write_text_atomic(f, case_toml(p.data, head))
        st = point_status(d)
        if st == "new" and not (d / OUTPUT).exists():
            src = next((sd for c, sd in pool if c == p.case), None)
            if src is not None:
                _reuse_output(src, d)
                st = point_status(d)
                if log is not None:
                    log(f"{p.name}: reused the finished run of the same case in "
                        f"{src.parent.name}/{src.name}")
        status[p.name] = st
    return status


def point_status(point_dir) -> str:
    """"finished" (output/summary.json), "failed" (failed.json), "partial" (a
    checkpoint to resume), or "new"."""
    d = Path(point_dir)
    if (d / OUTPUT / SUMMARY).exists():
        return "finished"
    if (d / FAILED_FILE).exists():
        return "failed"
    if any((d / OUTPUT).glob("checkpoint*.npz")):
        return "partial"
    return "new"


# ----------------------------------------------------------------------------- task


def run_point(point_dir: str) -> dict:
    """Run one point (a dask task; never raises): skip it when finished, else run its
    case through :func:`fpd_fv.cli.run_command` (which resumes a checkpoint).

    Returns {"name", "status": "skipped"|"done"|"failed"|"busy", "error", "exit_code",
    "wall", "resumed", "C_D", "C_D_err", "stuck", "host", "pid"}.
    """
    import socket

    d = Path(point_dir)
    res = {"name": d.name, "status": None, "error": None, "exit_code": None,
           "wall": 0.0, "resumed": False, "host": socket.gethostname(), "pid": os.getpid()}
    summary = d / OUTPUT / SUMMARY
    if summary.exists():
        return _with_summary(res, summary, "skipped")
    res["resumed"] = any((d / OUTPUT).glob("checkpoint*.npz"))
    t0 = time.perf_counter()
    out, err = io.StringIO(), io.StringIO()
    from . import cli

    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            # one single-threaded worker process per core: one thread a point
            code = cli.run_command([str(d), "--threads", "1"])
    except BaseException as exc:  # noqa: BLE001 - a task reports, it does not raise
        code = cli.EXIT_FAILED
        err.write(f"fpd_fv: error: {type(exc).__name__}: {exc}\n")
    res["wall"] = time.perf_counter() - t0
    res["exit_code"] = code
    if code == 0 and summary.exists():
        (d / FAILED_FILE).unlink(missing_ok=True)
        return _with_summary(res, summary, "done")
    lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
    msg = lines[-1] if lines else f"exit status {code}"
    msg = msg.removeprefix("fpd_fv: error: ")
    if "is already being run by" in msg:
        res.update(status="busy", error=msg)
        return res
    res.update(status="failed", error=msg)
    try:
        _write_text_atomic(d / FAILED_FILE, json.dumps(
            {"error": msg, "exit_code": code, "host": res["host"], "date": _now(),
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
    return res


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


# ----------------------------------------------------------------------------- warm-up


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
    pkg = Path(__file__).resolve().parent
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
        with _file_lock(lock_dir / "warmup.lock"):
            if not marker.exists():
                _run_warm(cases, tempfile)
                marker.write_text(_now() + "\n")
                compiled = True
        if not compiled:
            _run_warm(cases, tempfile)
    return {"seconds": time.perf_counter() - t0, "compiled": compiled, "pid": os.getpid()}


def _run_warm(cases, tempfile):
    from .simulation import run_case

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


@contextlib.contextmanager
def _file_lock(path: Path):
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock
        yield
        return
    with open(path, "a+") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def _warmup_plugin(cases, lock_dir):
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


# ----------------------------------------------------------------------------- run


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
    from .progress import format_duration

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
    n_part = sum(status[p.name] == "partial" for p in todo)
    log(f"{len(sweep.points)} points over ({', '.join(sweep.dims)}): "
        f"{len(sweep.points) - len(todo)} finished or refused, {len(todo)} to run "
        f"({n_part} resume from a checkpoint)")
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
    """A rough relative cost of a point, only to order the tasks: simulated time
    times grid cells (FPD) or times a nominal per-particle cost (RD)."""
    c = p.case
    L = float(c.system.L)
    per_tau = L * L if c.method == "fpd" else 0.05 * L * L
    return float(c.run.t_end) * per_tau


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
        client.register_plugin(_warmup_plugin(cases, str(sweep.dir / WARMUP_DIR)))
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
                log(_status_line(res, futures, pending, client, start, len(sweep.points),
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
        if r.get("stuck"):
            what = "probe stuck"
        elif r.get("C_D") is not None:
            what = f"C_D = {r['C_D']:.5g} +- {r.get('C_D_err') or float('nan'):.2g}"
        else:
            what = "no C_D"
        extra = " (resumed)" if r.get("resumed") else ""
        return f"{name}: {st}{extra} in {r.get('wall', 0.0):.1f} s: {what}"
    return f"{name}: {st}: {r.get('error')}"


def _status_line(res, futures, pending, client, start, total, costs=None,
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


# ----------------------------------------------------------------------------- collect

#: the per-point quantities of sweep.csv / sweep.nc: name -> (long_name, units)
TABLE_COLUMNS = {
    "C_D": ("drag coefficient F_eff / V_mean", "1"),
    "C_D_err": ("statistical error of C_D (block averaging)", "1"),
    "C_D1": ("single-particle drag C_D^(1)(L) of the probe species", "1"),
    "C_D_ratio": ("C_D / C_D^(1)(L)", "1"),
    "C_D_ratio_err": ("statistical error of C_D / C_D^(1) (C_D_err / C_D1)", "1"),
    "C_D_hydro": ("hydrodynamic drag F / V_mean", "1"),
    "dV_over_V": ("probe velocity fluctuation delta V_p / V_mean over the averaging window",
                  "1"),
    "probe_travel": ("probe travel over the averaging window, in box lengths", "1"),
    "stuck": ("probe stuck (no measurable motion): 1, moving: 0", "1"),
    "V_mean": ("mean probe x velocity over the averaging window", "1"),
    "V_err": ("statistical error of V_mean", "1"),
    "phi_realised": ("realised area fraction of the start", "1"),
    "N": ("number of particles", "1"),
    "steps": ("time steps", "1"),
    "t_end": ("simulated time", "1"),
    "fluid_force_x_mean": ("mean x fluid force on the probe / F_eff", "1"),
    "solid_force_x_mean": ("mean x solid (pair) force on the probe / F_eff", "1"),
    "steady_drift": ("relative change of V between the halves of the window", "1"),
    "wall_seconds": ("wall time of the run", "s"),
}
_STATUS_CODES = {"new": 0, "partial": 1, "finished": 2, "failed": 3}


def _dv_over_v(outdir: Path, s: dict) -> float | None:
    """delta V_p / V_mean over the summary's averaging window, from probe.nc."""
    import numpy as np
    import xarray as xr

    from .analysis.stats import uniform_velocity

    V = s.get("V_mean")
    if s.get("stuck") or not V:
        return None
    try:
        with xr.open_dataset(outdir / "probe.nc") as ds:
            t, x = ds["t"].values.astype(float), ds["x"].values.astype(float)
    except (OSError, KeyError, ValueError):
        return None
    t0 = float(s.get("t_average_start", t[0]))
    _, Vw, _ = uniform_velocity(t, x, t0, t[-1])
    return float(np.sqrt(np.mean((Vw - V) ** 2)) / V)


def collect_rows(sweep: Sweep) -> list[dict]:
    """One row per point: name, status, its dims and varying keys, the TABLE_COLUMNS
    of a finished point (None elsewhere) and the error of a failed one."""
    rows = []
    for p in sweep.points:
        d = p.dir(sweep.dir)
        row = {"name": p.name, "status": point_status(d), **p.coords, **p.extra}
        row.update({k: None for k in TABLE_COLUMNS})
        row["error"] = None
        sp = d / OUTPUT / SUMMARY
        if row["status"] == "finished":
            s = json.loads(sp.read_text(encoding="utf-8"))
            for k in TABLE_COLUMNS:
                row[k] = s.get(k)
            row["phi_realised"] = s.get("phi")
            C1 = s.get("C_D1")
            if s.get("C_D_err") is not None and C1:
                row["C_D_ratio_err"] = s["C_D_err"] / C1
            row["stuck"] = int(bool(s.get("stuck")))
            row["dV_over_V"] = _dv_over_v(d / OUTPUT, s)
        elif row["status"] == "failed":
            with contextlib.suppress(OSError, ValueError):
                row["error"] = json.loads((d / FAILED_FILE).read_text())["error"]
        rows.append(row)
    return rows


def collect(sweep_or_dir) -> list[Path]:
    """Write ``sweep.nc`` (CF-1.11, one variable per TABLE_COLUMNS entry over the
    sweep dims; NaN where a point is missing or unfinished), ``sweep.csv`` and
    ``sweep.md``; returns their paths."""
    sweep = sweep_or_dir if isinstance(sweep_or_dir, Sweep) else load_sweep(sweep_or_dir)
    rows = collect_rows(sweep)
    paths = [_write_nc(sweep, rows), _write_csv(sweep, rows), _write_md(sweep, rows)]
    return paths


def _write_csv(sweep, rows) -> Path:
    path = sweep.dir / "sweep.csv"
    cols = ["name", "status", *sweep.varying, *TABLE_COLUMNS, "error"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else
                        repr(r[k]) if isinstance(r[k], float) else r[k]) for k in cols})
    _write_text_atomic(path, buf.getvalue())
    return path


def _g(v, spec=".4g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return format(v, spec) if isinstance(v, (int, float)) else str(v)


def _write_md(sweep, rows) -> Path:
    path = sweep.dir / "sweep.md"
    head = [*sweep.varying, "C_D", "C_D/C_D^(1)", "δV_p/V̄_p", "travel (L)", "stuck",
            "wall (s)", "status"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cd = (f"{_g(r['C_D'])} ± {_g(r['C_D_err'], '.2g')}" if r["C_D"] is not None
              else "–")
        ra = (f"{_g(r['C_D_ratio'])} ± {_g(r['C_D_ratio_err'], '.2g')}"
              if r["C_D_ratio"] is not None else "–")
        st = r["status"] + (f": {r['error']}" if r.get("error") else "")
        stuck = "–" if r["stuck"] is None else ("yes" if r["stuck"] else "no")
        cells = [_g(r[k]) for k in sweep.varying] + [
            cd, ra, _g(r["dV_over_V"], ".3g"), _g(r["probe_travel"], ".3g"), stuck,
            _g(r["wall_seconds"], ".0f"), st.replace("|", "/")]
        lines.append("| " + " | ".join(cells) + " |")
    _write_text_atomic(path, "\n".join(lines) + "\n")
    return path


def _coord_values(rows, key):
    vals = []
    for r in rows:
        if r[key] not in vals:
            vals.append(r[key])
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        vals.sort()
    return vals


def _write_nc(sweep, rows) -> Path:
    import numpy as np
    import xarray as xr

    from . import __version__

    dims = sweep.dims
    coords = {k: _coord_values(rows, k) for k in dims}
    size = math.prod(len(v) for v in coords.values()) if dims else 1
    dense = size <= max(100_000, len(rows))
    if dense and dims:
        shape = tuple(len(coords[k]) for k in dims)
        index = [tuple(coords[k].index(r[k]) for k in dims) for r in rows]
        vdims = tuple(dims)
    else:  # a very sparse point set: one 'point' dimension
        shape = (len(rows),)
        index = [(i,) for i in range(len(rows))]
        vdims = ("point",)
    def put(values, dtype, fill):
        a = np.full(shape, fill, dtype=dtype)
        for ix, v in zip(index, values):
            if v is not None:
                a[ix] = v
        return a

    data = {}
    for k, (long_name, units) in TABLE_COLUMNS.items():
        if k == "stuck":
            data[k] = (vdims, put([r[k] for r in rows], np.int8, -1), {
                "long_name": long_name, "flag_values": np.array([0, 1], np.int8),
                "flag_meanings": "moving stuck"})
        else:
            data[k] = (vdims, put([r[k] for r in rows], float, np.nan),
                       {"long_name": long_name, "units": units})
    data["status"] = (vdims, put([_STATUS_CODES[r["status"]] for r in rows], np.int8, -1), {
        "long_name": "state of the point's run",
        "flag_values": np.array(list(_STATUS_CODES.values()), np.int8),
        "flag_meanings": " ".join(_STATUS_CODES)})
    data["point_name"] = (vdims, put([r["name"] for r in rows], object, ""),
                          {"long_name": "directory of the point in the sweep"})
    # varying keys that are not dims (and, for a point list, the dims too)
    per_point = [k for k in sweep.varying if k not in dims or vdims == ("point",)]
    ds_coords = {}
    for k in per_point:
        vals = [r[k] for r in rows]
        text = any(isinstance(v, str) for v in vals)
        var = (vdims, put(vals, object if text else float, "" if text else np.nan),
               {"long_name": f"case key {k} of the point"})
        if k in dims:
            ds_coords[k] = var
        else:
            data[k] = var
    if vdims != ("point",):
        for k in dims:
            v = coords[k]
            text = any(isinstance(x, str) for x in v)
            arr = np.array(v, dtype=object if text else None)
            ds_coords[k] = ((k,), arr, {"long_name": f"case key {k}",
                                        **({} if text else {"units": "1"})})
    ds = xr.Dataset({k: xr.Variable(*v) for k, v in data.items()},
                    coords={k: xr.Variable(*v) for k, v in ds_coords.items()})
    ds.attrs = {
        "Conventions": "CF-1.11",
        "title": f"fpd_fv sweep {sweep.dir.name}",
        "institution": "fpd_fv simulation",
        "source": f"fpd_fv {__version__} (fpd_fv collect)",
        "history": f"{_now()} fpd_fv collect",
        "references": "Tanaka & Araki, Phys. Rev. Lett. 85, 1338 (2000)",
        "comment": "lattice units (spacing 1, time rho l^2/eta_s); NaN: point not "
                   "finished (see status) or no value (a stuck probe has no C_D)",
        "sweep_dims": " ".join(dims),
        "sweep_toml": sweep.text,
    }
    path = sweep.dir / "sweep.nc"
    tmp = path.with_name(f".sweep.nc.{os.getpid()}.tmp")
    enc = {}
    for k, var in ds.variables.items():
        if var.dtype == object:
            enc[k] = {"dtype": str}
        elif var.dtype.kind == "f":
            enc[k] = {"_FillValue": np.nan}
        elif var.dtype == np.int8:
            enc[k] = {"_FillValue": np.int8(-1)}
    ds.to_netcdf(tmp, engine="netcdf4", encoding=enc)
    os.replace(tmp, path)
    return path


# ----------------------------------------------------------------------------- scripts


def sweep_toml(base: dict, grid: dict | None = None, points: list[dict] | None = None,
               dims: list[str] | None = None, header: str = "") -> str:
    """The text of a sweep.toml: ``base`` a case-shaped dict, ``grid`` key -> list,
    ``points`` a list of key -> value dicts (keys as in sweep.toml: ``phi``,
    ``run.t_end``), ``dims`` the optional [sweep] dims."""
    def key(k):  # a dotted bare key (run.t_end) is a TOML dotted key
        return k

    lines = [f"# {ln}" for ln in header.splitlines()]
    if dims:
        lines += ["[sweep]", "dims = [" + ", ".join(json.dumps(d) for d in dims) + "]", ""]
    lines.append("[base]")
    known = list(_defaults())
    order = sorted(base, key=lambda k: known.index(k) if k in known else len(known))
    lines += [f"{k} = {_toml_value(base[k])}" for k in order if not isinstance(base[k], dict)]
    for sec in order:
        table = base[sec]
        if isinstance(table, dict) and any(v is not None for v in table.values()):
            lines += [f"[base.{sec}]"] + [f"{k} = {_toml_value(v)}"
                                          for k, v in table.items() if v is not None]
    if grid:
        lines += ["", "[grid]"] + [f"{key(k)} = [{', '.join(_toml_value(v) for v in vals)}]"
                                   for k, vals in grid.items()]
    for p in points or []:
        lines += ["", "[[points]]"] + [f"{key(k)} = {_toml_value(v)}" for k, v in p.items()]
    return "\n".join(lines) + "\n"


def write_sweep(sweep_dir, base: dict, grid=None, points=None, dims=None,
                header: str = "") -> Path:
    """Write ``SWEEP_DIR/sweep.toml`` (see :func:`sweep_toml`), validated first; an
    identical existing file is left untouched."""
    sweep_dir = Path(sweep_dir)
    text = sweep_toml(base, grid, points, dims, header)
    parse_sweep(tomllib.loads(text), sweep_dir, text)  # refuse a bad sweep early
    sweep_dir.mkdir(parents=True, exist_ok=True)
    path = sweep_dir / SWEEP_FILE
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        _write_text_atomic(path, text)
    return path


def study_arguments(parser: argparse.ArgumentParser, default_out: str,
                    sizes: bool = False) -> None:
    """The options every study script shares: --quick, --out, --workers,
    --scheduler, --plot-only, --docs; and --L where the script has a list of box
    sizes (``sizes``; see :func:`only_sizes`)."""
    parser.add_argument("--quick", action="store_true",
                        help="the quick mode (minutes): fewer, shorter runs")
    parser.add_argument("--out", type=Path, default=None,
                        help=f"results directory (default {default_out}[-quick])")
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None,
                   help="LocalCluster worker processes (default: one per core)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the points on the dask scheduler at ADDRESS")
    parser.add_argument("--plot-only", action="store_true",
                        help="run nothing: collect what is finished and plot it")
    parser.add_argument("--docs", type=Path, default=None, metavar="DIR",
                        help="also write a small PNG of the figure into DIR "
                             "(docs/figures for docs/results.md)")
    parser.add_argument("--reuse", action="append", default=[], metavar="SWEEP_DIR",
                        help="copy finished points of the same case from another sweep "
                             "(e.g. results/fig2_drag_vs_phi/sweep) instead of running "
                             "them")
    if sizes:
        parser.add_argument("--L", type=int, nargs="+", default=None, metavar="L",
                            help="run only these box sizes of the mode's list (the "
                                 "others are left as they are; rerun without --L to add "
                                 "them)")


def only_sizes(sizes: list[int], args) -> list[int]:
    """The mode's box sizes ``sizes`` restricted to ``args.L`` (all when it is None);
    a size that is not in the mode's list is an error (exit status 2)."""
    if not getattr(args, "L", None):
        return list(sizes)
    bad = sorted(set(args.L) - set(sizes))
    if bad:
        print(f"error: --L {' '.join(map(str, bad))}: not in this mode's box sizes "
              f"{sizes}", file=sys.stderr)
        raise SystemExit(2)
    return [L for L in sizes if L in args.L]


def travel_t_end(travel, L, F, ratio, t_min=0.0, t_max=math.inf, a_probe=8.96, xi=1.0,
                 digits=-2):
    """t_end [tau] for a probe travel of ``travel`` box lengths at a guessed drag.

    V = F_eff / (C_D^(1)(L) * ratio), with F_eff = (Omega'/Omega) F from the probe's
    shape factors and C_D^(1) from the calibration table; rounded to ``digits`` and
    clamped to [t_min, t_max].  Only used to size study runs.
    """
    from .calibration import friction
    from .profile import shape_factors

    om, om2 = shape_factors(a_probe, xi)
    V = om2 / om * F / (friction(L, a_probe, xi)[0] * float(ratio))
    return float(min(t_max, max(t_min, round(travel * L / V, digits))))


def study_out(args, default_out: str) -> Path:
    return args.out or Path(default_out + ("-quick" if args.quick else ""))


def run_study_sweep(sweep_dir, args) -> list[dict]:
    """Run (unless --plot-only) and collect a study's sweep; returns collect_rows."""
    if not args.plot_only:
        run_sweep(sweep_dir, scheduler=args.scheduler, n_workers=args.workers,
                  reuse=getattr(args, "reuse", None))
    sweep = load_sweep(sweep_dir)
    collect(sweep)
    return collect_rows(sweep)


# ----------------------------------------------------------------------------- CLI


def _error(msg: str) -> None:
    print(f"fpd_fv: error: {msg}", file=sys.stderr)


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
        _error("--workers must be >= 1")
        return EXIT_USAGE
    try:
        sweep = load_sweep(args.sweep_dir)
    except CaseError as exc:
        _error(str(exc))
        return EXIT_USAGE
    try:
        finished_cases(args.reuse)  # a bad --reuse is refused before anything is written
    except CaseError as exc:
        _error(str(exc))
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
        _error(str(exc))
        return EXIT_USAGE
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
    return EXIT_OK if res.ok else EXIT_FAILED


def collect_main(argv: list[str]) -> int:
    """``fpd_fv collect SWEEP_DIR``: write sweep.nc, sweep.csv, sweep.md."""
    ap = argparse.ArgumentParser(
        prog="fpd_fv collect",
        description="Gather the finished points of a sweep into SWEEP_DIR/sweep.nc "
                    "(CF netCDF over the sweep dims), sweep.csv and sweep.md.")
    ap.add_argument("sweep_dir", metavar="SWEEP_DIR")
    args = ap.parse_args(argv)
    try:
        sweep = load_sweep(args.sweep_dir)
        paths = collect(sweep)
    except CaseError as exc:
        _error(str(exc))
        return EXIT_USAGE
    rows = collect_rows(sweep)
    n = sum(r["status"] == "finished" for r in rows)
    print(Path(paths[2]).read_text(encoding="utf-8"), end="")
    print(f"collect: {n}/{len(rows)} points finished -> "
          + ", ".join(str(p) for p in paths))
    return EXIT_OK
