"""Checkpoints: the whole run state in one file, written atomically, two generations.

A checkpoint is an uncompressed ``.npz`` (numpy arrays and scalars of the method, the
run loop and the output record counts) plus a JSON ``meta`` entry: code version, the
step and time, and a fingerprint of the case.  Writing goes to a temporary file that is
fsync'ed and then moved over ``checkpoint.npz`` with ``os.replace`` (atomic on POSIX);
the previous generation is kept as ``checkpoint.prev.npz``.  A crash at any moment
therefore leaves at least one complete checkpoint.

The case fingerprint covers everything that changes the physics or the numerics: a
checkpoint is refused for a case that differs, except in ``[run] t_end`` (a run may be
extended), ``progress_every`` and ``log_every``.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import zipfile
from pathlib import Path

import numpy as np

from . import __version__

NAME = "checkpoint.npz"
PREV = "checkpoint.prev.npz"
_FREE_KEYS = ("t_end", "progress_every", "log_every")


class CheckpointError(Exception):
    """A checkpoint that cannot be used; the message says which file and why."""


def fingerprint(case) -> str:
    d = json.loads(json.dumps(case.to_dict()))
    for k in _FREE_KEYS:
        d.get("run", {}).pop(k, None)
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def fsync_dir(path: Path):
    """fsync a directory so that a rename in it is durable (best effort)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def save(outdir, state: dict, case, step: int, t: float) -> Path:
    """Write ``state`` (flat dict of arrays/scalars) as the newest checkpoint."""
    outdir = Path(outdir)
    meta = {"version": __version__, "step": int(step), "t": float(t),
            "case_fingerprint": fingerprint(case)}
    tmp = outdir / (NAME + ".tmp")
    try:
        with open(tmp, "wb") as f:
            np.savez(f, __meta__=np.array(json.dumps(meta)), **state)
            f.flush()
            os.fsync(f.fileno())
    except BaseException:
        tmp.unlink(missing_ok=True)  # a full disk: give the partial file's room back
        raise
    cur = outdir / NAME
    if cur.exists():
        # keep the current generation as PREV without ever leaving NAME missing: a kill
        # between "NAME -> PREV" and "tmp -> NAME" would leave only PREV, and the next
        # save (finding no NAME) would not rotate, so PREV would fall two generations
        # behind the output files
        link = outdir / (PREV + ".tmp")
        link.unlink(missing_ok=True)
        try:
            os.link(cur, link)
        except OSError:  # a file system without hard links
            shutil.copyfile(cur, link)
        os.replace(link, outdir / PREV)
    os.replace(tmp, cur)
    fsync_dir(outdir)
    return cur


def _read(path: Path):
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        meta = json.loads(str(data.pop("__meta__")))
        return meta, data
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{path.name}: unreadable checkpoint ({type(exc).__name__}: {exc})") from None


def exists(outdir) -> bool:
    outdir = Path(outdir)
    return (outdir / NAME).exists() or (outdir / PREV).exists()


def load(outdir, case):
    """Return ``(meta, state)`` of the newest usable checkpoint in ``outdir``.

    A corrupt newest generation falls back to the previous one (and says so in the
    returned ``meta["fallback"]``); a checkpoint of a different case is refused.
    """
    outdir = Path(outdir)
    errors = []
    for name in (NAME, PREV):
        path = outdir / name
        if not path.exists():
            continue
        try:
            meta, state = _read(path)
        except CheckpointError as exc:
            errors.append(str(exc))
            continue
        if meta.get("case_fingerprint") != fingerprint(case):
            raise CheckpointError(
                f"output/{name} was written for a different case.toml (only [run] t_end, "
                f"progress_every and log_every may change on resume); use --overwrite "
                f"to start over")
        if errors:
            meta["fallback"] = errors
        return meta, state
    if errors:
        raise CheckpointError("; ".join(errors) + "; use --overwrite to start over")
    raise CheckpointError("no checkpoint in output/")


class RunLock:
    """``output/run.lock`` holding the pid and host of the running process.

    A second run on the same case directory is refused with the holder named; a lock
    left by a dead process on this host is recognised as stale and taken over.
    """

    def __init__(self, outdir):
        self.path = Path(outdir) / "run.lock"
        self.held = False
        self.stale = None

    def check(self):
        """Raise CheckpointError if a live process holds the lock (creates nothing)."""
        import socket

        if not self.path.exists():
            return
        holder = self._holder()
        if self._is_stale(holder, socket.gethostname()):
            return  # acquire() will take it over
        raise CheckpointError(self._held_message(holder))

    def acquire(self):
        import socket

        me = {"pid": os.getpid(), "host": socket.gethostname()}
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = self._holder()
                if self._is_stale(holder, me["host"]):
                    self.stale = holder or {"pid": "unknown", "host": "unknown"}
                    self.path.unlink(missing_ok=True)
                    continue
                raise CheckpointError(self._held_message(holder)) from None
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
            self.held = True
            return self
        raise CheckpointError("could not take output/run.lock")

    #: an unreadable lock file older than this [s] is stale (its writer died between
    #: creating and filling it); a younger one may be being written right now
    UNREADABLE_STALE_AFTER = 10.0

    def _is_stale(self, holder, host) -> bool:
        """A lock of a dead process on this host, or an old unreadable lock file.  A
        live pid, or any lock of another host (whose pids cannot be checked), holds."""
        if holder is None:
            import time

            try:
                age = time.time() - self.path.stat().st_mtime
            except FileNotFoundError:
                return True
            return age > self.UNREADABLE_STALE_AFTER
        return holder.get("host") == host and not _alive(holder.get("pid"))

    def _held_message(self, holder) -> str:
        who = (f"pid {holder.get('pid')} on host {holder.get('host')}" if holder
               else "an unknown process (output/run.lock is being written)")
        return (f"{self.path.parent.parent.name}/ is already being run by {who} (lock file "
                f"output/run.lock; remove it only if that process is gone)")

    def _holder(self):
        try:
            holder = json.loads(self.path.read_text())
        except (OSError, ValueError):
            return None
        return holder if isinstance(holder, dict) and "pid" in holder else None

    def release(self):
        if self.held:
            self.path.unlink(missing_ok=True)
            self.held = False

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


def _alive(pid) -> bool:
    try:
        os.kill(int(pid), 0)
    except (TypeError, ValueError, ProcessLookupError):
        return False
    except PermissionError:
        return True
    return True
