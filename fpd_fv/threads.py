"""Threads of fpd_fv's Numba parallel loops.

Kernels with parallel loops (``prange``): the Jacobi-CG viscous solve
(:func:`fpd_fv.viscous.pcg_jacobi`, over lattice rows), the fused passes of the
FFT-preconditioned CG (:func:`fpd_fv.viscous.pcg_spectral_flexible`, over rows), the
stencils of the fluid step (:mod:`fpd_fv.operators`, the residual and increments of
:mod:`fpd_fv.fluid`, over rows), the profile sampling
(:func:`fpd_fv.profile.build_profile_table`, over particles) and the particle velocity
average (:func:`fpd_fv.profile.average_faces`); the FFTs of the preconditioner and the
projection run on as many ``scipy.fft`` workers as there are Numba threads
(:func:`fft_workers`); on large lattices the preconditioner instead transforms its two
velocity components side by side on two threads
(:data:`fpd_fv.viscous_spectral.SPLIT_MIN_L`).  Each parallel iteration writes only its own entries, every sum
is taken in a fixed order and pocketfft computes each 1D transform the same way on any
worker, so a run gives the same numbers, bit for bit, for any number of threads
(tests/test_threads.py).

Threading layer: ``NUMBA_THREADING_LAYER`` when it is set, else :data:`DEFAULT_LAYER`.
The OpenMP layer (GNU libgomp) is left at its own default wait policy unless
``OMP_WAIT_POLICY`` or ``GOMP_SPINCOUNT`` is set: a thread that runs out of work
spins for a bounded 300 000 iterations (about a millisecond), then sleeps; a run that
asks for two or more threads on a lattice of at least :data:`PASSIVE_MIN_L` sleeps at
once instead (``OMP_WAIT_POLICY=PASSIVE``, set before the pool starts), so that a
spinning thread does not take the core of the preconditioner's second FFT thread.  The CG's
parallel regions follow each other within microseconds, so they find the threads
awake, and an idle pool still uses no CPU.  ``OMP_WAIT_POLICY=PASSIVE`` (sleep at
once) made every region pay a futex wake-up: two threads were 2.7-3.2x *slower* than one
at L = 64; ``ACTIVE`` (spin for ever) burns a whole core while idle; Numba's
``workqueue`` layer has no thread pool to reuse and was slower still.  The
measurements are in docs/performance.md (``scripts/bench.py`` figure 5).

Thread count: ``fpd_fv CASE --threads N``, else the ``FPD_FV_THREADS`` environment
variable, else ``OMP_NUM_THREADS`` or ``NUMBA_NUM_THREADS`` (the first integer), else
**one thread**; never more than the cores in this process's CPU affinity mask (a batch
scheduler's allocation).  One is the default because a second OpenMP thread only pays
on an idle core: the dense FPD step at its default dt is dominated by FFTs and serial
stencils (the parallel loops are the profile sampling and the velocity average), so two
threads gain little on an idle machine, while beside a competing process a spinning
thread loses its core and the step runs several times slower (docs/performance.md,
``scripts/bench.py`` figure 5).  Sweep workers run one point each on one thread (one
worker process per core).
"""
from __future__ import annotations

import os

#: the threading layer unless NUMBA_THREADING_LAYER says otherwise
DEFAULT_LAYER = "omp"
#: environment variable with the default thread count
ENV_THREADS = "FPD_FV_THREADS"
#: the smallest lattice on which two or more threads sleep at once when out of work
#: (``OMP_WAIT_POLICY=PASSIVE``, unless the environment sets a policy): there a
#: parallel region lasts milliseconds, so a futex wake-up (~75 us) costs little, while
#: a spinning thread would take the core the second FFT thread of the viscous
#: preconditioner needs (:data:`fpd_fv.viscous_spectral.SPLIT_MIN_L`); below it the
#: bounded spin stays (docs/performance.md, "Threads", round 3)
PASSIVE_MIN_L = 512


def _configure_layer() -> None:
    import numba

    if "NUMBA_THREADING_LAYER" not in os.environ:
        numba.config.THREADING_LAYER = DEFAULT_LAYER


_configure_layer()


def fft_workers(workers: int | None = None) -> int:
    """Threads for a ``scipy.fft`` call: ``workers`` when given, else the Numba thread
    count of the moment (:func:`set_threads`), so that the FFTs of the preconditioner
    and the projection use the threads the parallel loops use.  pocketfft splits the
    independent 1D transforms between its threads and computes each the same way, so
    the result is the same bit for bit for any count (tests/test_threads.py)."""
    if workers is not None:
        return workers
    import numba

    return numba.get_num_threads()


def available_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def max_threads() -> int:
    """The most threads Numba can use in this process (NUMBA_NUM_THREADS)."""
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)


def _env_count(name: str) -> int | None:
    """The integer in environment variable ``name`` (OMP_NUM_THREADS may be a list:
    its first entry), None when unset or empty; ValueError when not an integer >= 1."""
    raw = os.environ.get(name, "").strip()
    if not raw:
        return None
    first = raw.split(",")[0].strip()
    try:
        n = int(first)
    except ValueError:
        raise ValueError(f"{name}={raw!r}: must be an integer >= 1") from None
    if n < 1:
        raise ValueError(f"{name}={raw!r}: must be an integer >= 1")
    return n


def default_threads() -> int:
    """FPD_FV_THREADS, else OMP_NUM_THREADS, else NUMBA_NUM_THREADS (each an integer
    >= 1), else 1; at most the cores of the affinity mask."""
    for name in (ENV_THREADS, "OMP_NUM_THREADS", "NUMBA_NUM_THREADS"):
        n = _env_count(name)
        if n is not None:
            return min(n, available_cores())
    return 1


_configured = None  # the count set_threads last set in this process (None: never)


def _pool_started() -> bool:
    """Whether Numba has started its thread pool (after which the OpenMP wait policy is
    fixed for the process)."""
    try:
        from numba.np.ufunc import parallel
    except ImportError:  # pragma: no cover - a Numba without this module
        return True
    return bool(getattr(parallel, "_is_initialized", True))


_policy_set = False  # whether set_threads chose the wait policy (PASSIVE_MIN_L)


def wait_policy() -> str:
    """How idle OpenMP threads wait, as asked of libgomp when its pool started: the
    environment's ``OMP_WAIT_POLICY`` (or ``GOMP_SPINCOUNT=N``), else "default"
    (libgomp's bounded spin); "PASSIVE (set by fpd_fv)" when :func:`set_threads`
    chose it."""
    if _policy_set:
        return "PASSIVE (set by fpd_fv)"
    if os.environ.get("OMP_WAIT_POLICY"):
        return os.environ["OMP_WAIT_POLICY"].upper()
    if os.environ.get("GOMP_SPINCOUNT"):
        return f"GOMP_SPINCOUNT={os.environ['GOMP_SPINCOUNT']}"
    return "default"


def set_threads(n: int | None = None, lattice: int | None = None) -> int:
    """Use ``n`` threads (None: :func:`default_threads`), at most :func:`max_threads`;
    returns the number set.  ``lattice``: the L of the run, when known; with two or
    more threads on a lattice of at least :data:`PASSIVE_MIN_L`, before the first
    parallel kernel and with no policy in the environment, idle threads are set to
    sleep at once (``OMP_WAIT_POLICY=PASSIVE``)."""
    global _configured
    import numba

    n = default_threads() if n is None else int(n)
    if n < 1:
        raise ValueError(f"threads = {n}: must be >= 1")
    n = min(n, max_threads(), available_cores())
    if (n >= 2 and lattice is not None and lattice >= PASSIVE_MIN_L
            and wait_policy() == "default" and os.environ.get("NUMBA_THREADING_LAYER",
                                                              DEFAULT_LAYER) == "omp"
            and not _pool_started()):
        os.environ["OMP_WAIT_POLICY"] = "PASSIVE"  # inherited by child processes too
        global _policy_set
        _policy_set = True
    numba.set_num_threads(n)
    _configured = n
    return n


def configure(n: int | None = None, lattice: int | None = None) -> int:
    """The thread count of a run from Python: ``n`` when given, else the count already
    set in this process (by :func:`set_threads`, the command line's ``--threads``),
    else :func:`default_threads` (one unless the environment says otherwise), rather
    than Numba's own default of every core.  Numba's count is per thread: it is set
    again in the calling thread every time.  ``lattice``: as in :func:`set_threads`."""
    import numba

    if n is not None or _configured is None:
        return set_threads(n, lattice)
    numba.set_num_threads(_configured)
    return _configured


def info() -> dict:
    """{"threads": current count, "layer": the layer in use (or configured)}."""
    import numba

    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet
        layer = os.environ.get("NUMBA_THREADING_LAYER") or numba.config.THREADING_LAYER
    return {"threads": int(numba.get_num_threads()), "layer": str(layer),
            "wait_policy": wait_policy()}
