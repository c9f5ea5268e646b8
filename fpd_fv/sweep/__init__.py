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

Running: each point is one dask task that runs its case through the case-directory
protocol that ``fpd_fv CASE_DIR`` uses (:func:`fpd_fv.rundir.run_case_dir`): a point whose ``output/summary.json`` exists is
finished and skipped, a point with a checkpoint resumes from it, a point that fails
records ``failed.json`` and the others go on.  Raising ``[run] t_end`` in sweep.toml
(and nothing else but ``progress_every`` / ``log_every``) extends finished points from
their checkpoints, as ``fpd_fv CASE_DIR`` does; any other change to a point that has a
directory is refused as a conflict (move the directory away to rerun it).  Finished work lives on disk, so a worker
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

Modules, one job each: :mod:`~fpd_fv.sweep.spec` (sweep.toml, points, case.toml),
:mod:`~fpd_fv.sweep.points` (point directories, state, reuse),
:mod:`~fpd_fv.sweep.task` (one point as a task), :mod:`~fpd_fv.sweep.warmup` (Numba
warm-up), :mod:`~fpd_fv.sweep.execute` (dask execution and progress),
:mod:`~fpd_fv.sweep.collect` (sweep.nc, csv, md), :mod:`~fpd_fv.sweep.study` (what the
figure scripts share), :mod:`~fpd_fv.sweep.cli` (the two subcommands).
"""
from .collect import TABLE_COLUMNS, collect, collect_rows, open_sweep, seed_mean, seed_means
from .execute import SweepResult, run_sweep
from .points import point_status, prepare
from .spec import (SWEEP_FILE, Point, Sweep, SweepError, case_toml, load_sweep, parse_sweep,
                   sweep_toml, write_sweep)
from .study import (DRAG_GUESS, FORCE_COLUMNS, NEAR_JAMMING_PHIS, STUDY_PHIS, STUDY_COLUMNS, finished_points, guessed_ratio, merge_study_csv, only_forces, only_phis,
                    only_sizes, read_study_csv, run_study_sweep, study_arguments, study_out, study_rows,
                    superseding_rows, travel_t_end)
from .task import run_point
from .api import sweep_dataset

__all__ = ["sweep_dataset", "open_sweep", "SWEEP_FILE", "SweepError", "Point", "Sweep", "load_sweep", "parse_sweep",
           "prepare", "run_point", "point_status", "run_sweep", "SweepResult", "collect",
           "collect_rows", "seed_mean", "seed_means", "case_toml", "TABLE_COLUMNS", "sweep_toml", "write_sweep",
           "study_arguments", "only_sizes", "only_phis", "only_forces", "DRAG_GUESS", "STUDY_PHIS", "NEAR_JAMMING_PHIS", "guessed_ratio", "study_out", "run_study_sweep", "travel_t_end",
           "STUDY_COLUMNS", "FORCE_COLUMNS", "finished_points", "study_rows", "read_study_csv",
           "merge_study_csv", "superseding_rows"]
