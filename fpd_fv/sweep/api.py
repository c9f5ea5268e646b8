"""A sweep from Python: cases in, an xarray Dataset out (docs/api.md).

:func:`sweep_dataset` writes the sweep's ``sweep.toml`` into a directory (the same file
``fpd_fv sweep`` reads, so the command line can resume or extend it), runs its
unfinished points on dask (a client given, a scheduler address, or a LocalCluster of
single-threaded workers), collects it and returns ``sweep.nc`` loaded: one variable per
measured quantity over the sweep's dimensions, NaN where a point did not finish.
"""
from __future__ import annotations

import os
from pathlib import Path

from ..config.case import thaw
from .collect import collect, open_sweep
from .execute import run_sweep
from .spec import SweepError, write_sweep

__all__ = ["sweep_dataset"]


def sweep_dataset(base, grid=None, points=None, *, directory, dims=None, client=None,
                  scheduler=None, n_workers=1, quiet=True):
    """Run the sweep ``base`` x ``grid`` (or ``points``) in ``directory``; return its
    table as an xarray Dataset.

    ``base``: a case-shaped dict (or a :class:`fpd_fv.Case`: its own settings);
    ``grid``: sweep key -> list of values ("phi", "F", "seed", "run.t_end", ...);
    ``points``: a list of key -> value dicts instead of (or beside) the grid;
    ``dims``: the dimensions of the table (default: the grid's keys).  ``client``,
    ``scheduler``, ``n_workers``: where the points run (:func:`run_sweep`).  Finished
    points are not run again; a failed point is NaN in the table and its error is in
    ``point_name`` / ``sweep.csv``.  Raises :class:`SweepError` (a ValueError) for a
    sweep that cannot be built, with the command line's one-line message.
    """
    if hasattr(base, "source_dict"):  # a Case: what its author wrote
        base = thaw(base.source_dict) if base.source_dict else base.to_dict()
    if not grid and not points:
        raise SweepError("sweep_dataset: give a grid or points to sweep over")
    directory = Path(directory)
    write_sweep(directory, dict(base), grid, points, dims)
    stream = open(os.devnull, "w") if quiet else None  # noqa: SIM115
    try:
        kw = {"stream": stream} if quiet else {}
        run_sweep(directory, client=client, scheduler=scheduler, n_workers=n_workers,
                  collect_after=False, **kw)
    finally:
        if stream is not None:
            stream.close()
    collect(directory)
    return open_sweep(directory)
