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
import logging
import json
import math
import os
import shutil
import zipfile
from zlib import error as zlib_error
from pathlib import Path

import numpy as np

from . import __version__
from .errors import CheckpointError
from .files import fsync_dir

NAME = "checkpoint.npz"
PREV = "checkpoint.prev.npz"
_FREE_KEYS = ("t_end", "progress_every", "log_every")
#: [drive] keys of the oscillatory drive only (a steady drive's fingerprint is the one
#: it had before they existed)
_OSCILLATORY_KEYS = ("F0", "F1", "omega", "V0", "V1")
#: [drive] keys of the oscillating velocity only (an oscillating force's fingerprint is
#: the one it had before they existed)
_OSCILLATING_VELOCITY_KEYS = ("V0", "V1")


#: keys added to the resolved case after checkpoints were first written, by section
#: (0.1.0.dev0, session 15: the step's kernels).  A checkpoint whose fingerprint is
#: that of the case without them was written by an earlier version for the same
#: case.toml: it resumes, with a warning that the rest of the run uses the current
#: kernels.
LATER_KEYS = {"solver": ("fft_precision", "profile", "position_update",
                         "pressure_predictor", "rotational_factor")}


def fingerprint(case, legacy: bool = False) -> str:
    """Hash of the resolved case less the keys free to change on resume and the keys of
    methods registered beside the shipped ones (other than the case's own)
    (``legacy``: less :data:`LATER_KEYS` too, as an earlier version resolved it)."""
    from .methods import specs

    d = json.loads(json.dumps(case.to_dict()))
    for spec in specs():  # a method registered later leaves other runs' hashes alone
        if spec.builtin or spec.name == case.method:
            continue
        for section in spec.sections:
            d.pop(section, None)
        for key in spec.options:
            d.get("method", {}).pop(key.name, None)
    for k in _FREE_KEYS:
        d.get("run", {}).pop(k, None)
    if d.get("drive", {}).get("mode") != "oscillatory":
        for k in _OSCILLATORY_KEYS:  # not part of a steady drive's case
            d["drive"].pop(k, None)
    elif d["drive"].get("V1") is None:
        for k in _OSCILLATING_VELOCITY_KEYS:  # not part of an oscillating force's case
            d["drive"].pop(k, None)
    if legacy:
        for section, keys in LATER_KEYS.items():
            for k in keys:
                d.get(section, {}).pop(k, None)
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
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, json.JSONDecodeError,
            RecursionError, MemoryError, zlib_error) as exc:
        raise CheckpointError(f"{path.name}: unreadable checkpoint ({type(exc).__name__}: {exc})") from None


def exists(outdir) -> bool:
    outdir = Path(outdir)
    return any(os.path.lexists(outdir / name) for name in (NAME, PREV))


#: JSON entries of the run loop's state: name -> what their values must be
_JSON_ENTRIES = ("loop.kinds", "loop.counts")


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def validate(meta, state: dict, case, template: dict | None = None) -> None:
    """Raise CheckpointError (the reason, without the file name) unless ``meta`` and
    ``state`` are a complete checkpoint of ``case``.

    ``template``: key -> array of a fresh run of the case (the method's state and the
    loop's scalars); every key of it must be present with the same shape, a numeric
    type and no NaN (the method's arrays finite).
    """
    if not isinstance(meta, dict):
        raise CheckpointError(f"meta is a JSON {type(meta).__name__}, not an object")
    step, t = meta.get("step"), meta.get("t")
    if not _is_int(step) or step < 0:
        raise CheckpointError(f"meta step = {step!r}: must be an integer >= 0")
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) \
            or t < 0:
        raise CheckpointError(f"meta t = {t!r}: must be a finite number >= 0")
    for key in ("m.t", "m.nstep"):
        if key not in state or np.ndim(state[key]) != 0:
            raise CheckpointError(f"{key} missing or not a scalar")
    if int(state["m.nstep"]) != step or float(state["m.t"]) != float(t):
        raise CheckpointError("the state's step and time disagree with its meta")
    for key in _JSON_ENTRIES:
        try:
            d = json.loads(str(state[key]))
        except KeyError:
            raise CheckpointError(f"{key} missing") from None
        except (ValueError, RecursionError):
            raise CheckpointError(f"{key} is not JSON") from None
        if not isinstance(d, dict) or not all(_is_int(v) and v >= 0 for v in d.values()):
            raise CheckpointError(f"{key} must map names to counts >= 0")
    for key, ref in (template or {}).items():
        if key not in state:
            raise CheckpointError(f"{key} missing")
        v, ref = np.asarray(state[key]), np.asarray(ref)
        if v.shape != ref.shape:
            raise CheckpointError(f"{key} has shape {v.shape}, the case needs {ref.shape}")
        if v.dtype.kind not in "biuf" or (ref.dtype.kind == "f" and v.dtype.kind != "f"):
            raise CheckpointError(f"{key} has type {v.dtype}, the case needs {ref.dtype}")
        if v.dtype.kind == "f":
            bad = ~np.isfinite(v) if key.startswith("m.") else np.isnan(v)
            if bad.any():
                raise CheckpointError(f"{key} holds non-finite values")


def load(outdir, case, template: dict | None = None, apply=None):
    """Return ``(meta, state)`` of the newest usable checkpoint in ``outdir``.

    Each generation is validated completely (:func:`validate` against ``template``)
    and, with ``apply(meta, state)``, used: a generation that fails either falls back
    to the previous one (the returned ``meta["fallback"]`` says why); a checkpoint of
    a different case is refused; none usable raises CheckpointError naming the files
    and suggesting --overwrite.
    """
    outdir = Path(outdir)
    errors = []
    for name in (NAME, PREV):
        path = outdir / name
        if not os.path.lexists(path):
            continue
        try:
            meta, state = _read(path)
            stored = meta.get("case_fingerprint") if isinstance(meta, dict) else None
            if stored is not None and stored != fingerprint(case):
                if stored != fingerprint(case, legacy=True):
                    raise CheckpointError(
                        f"output/{name} was written for a different case.toml (only [run] "
                        f"t_end, progress_every and log_every may change on resume); use "
                        f"--overwrite to start over")
                meta["legacy_schema"] = True
                logging.getLogger("fpd_fv").warning(
                    "output/%s was written by fpd_fv %s, before the [solver] keys %s; "
                    "the run resumes with their current values %s", name,
                    meta.get("version", "?"), ", ".join(LATER_KEYS["solver"]),
                    ", ".join(f"{k} = {getattr(case.solver, k)!r}"
                              for k in LATER_KEYS["solver"]))
            try:
                validate(meta, state, case, template)
                if meta.get("case_fingerprint") is None:
                    raise CheckpointError("meta has no case fingerprint")
                if apply is not None:
                    apply(meta, state)
            except CheckpointError as exc:
                raise CheckpointError(f"{name}: does not fit the case ({exc})") from None
            except Exception as exc:  # noqa: BLE001 - a state the method cannot take
                raise CheckpointError(f"{name}: does not fit the case ({type(exc).__name__}: "
                                      f"{exc})") from None
        except CheckpointError as exc:
            if "different case.toml" in str(exc):
                raise
            errors.append(str(exc))
            continue
        if errors:
            meta["fallback"] = errors
        return meta, state
    if errors:
        raise CheckpointError("; ".join(errors) + "; use --overwrite to start over")
    raise CheckpointError("no checkpoint in output/")
