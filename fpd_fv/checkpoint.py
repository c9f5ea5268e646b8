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
from .errors import CheckpointError
from .files import fsync_dir

NAME = "checkpoint.npz"
PREV = "checkpoint.prev.npz"
_FREE_KEYS = ("t_end", "progress_every", "log_every")


def fingerprint(case) -> str:
    d = json.loads(json.dumps(case.to_dict()))
    for k in _FREE_KEYS:
        d.get("run", {}).pop(k, None)
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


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
