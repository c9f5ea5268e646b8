"""Utilities of the run loop: signals as a flag, BLAS held to one thread, what counts
as an output error, and the record schedules in simulated time."""
from __future__ import annotations

import math
import signal

__all__ = ["StopFlag", "single_threaded_blas", "RunningDrag"]


def single_threaded_blas():
    """Context manager limiting BLAS to one thread (threadpoolctl).

    The CG iterations do many small dot products; a multi-threaded OpenBLAS pool
    spin-waits between them and, on a 2-core machine, slows the viscous solve by 4x
    (measured at L = 128: 400 ms against 90 ms a step).
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def _is_output_error(exc) -> bool:
    """An OSError, or the RuntimeError netCDF4 raises for a failed write (a full disk
    shows up as "NetCDF: HDF error")."""
    return isinstance(exc, OSError) or (isinstance(exc, RuntimeError)
                                        and str(exc).startswith("NetCDF:"))


def _disk_note(outdir) -> str:
    """'; the disk is full' when the file system of ``outdir`` has (almost) no room."""
    import shutil

    try:
        free = shutil.disk_usage(outdir).free
    except OSError:
        return ""
    return f"; the disk is full ({free} bytes free)" if free < 1 << 20 else ""


class StopFlag:
    """SIGINT/SIGTERM handlers that only raise a flag the run loop polls each step."""

    def __init__(self):
        self.signum = None
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not the main thread: leave the handlers alone
                pass
        return self

    def _handle(self, signum, frame):
        self.signum = signum

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)


class _NoStop:
    """The stop flag of a simulation that watches no signal."""

    signum = None


def _instant_drag(m, info):
    """The instantaneous C_D of the log and progress line: F_eff / V_x, or with a
    prescribed velocity (Omega'_0/Omega_0) F(t) / V."""
    held = getattr(m, "held", None)
    if held is not None:
        if m.drive.oscillating_velocity:  # F(t)/V(t) blows up at V's zero crossings
            return float("nan")
        return m.Omega0p / m.Omega0 * info.drive_fx / held[0]
    return m.F_eff / info.probe_vx if info.probe_vx > 0 else float("nan")


#: relative rounding that still counts as "on time" for a record schedule: the exact
#: clock is k * dt (half an ulp off), a schedule time s + k * every likewise
_ROUNDING = 1e-12


def _due(t, scheduled):
    """Whether a record scheduled at ``scheduled`` is due at the clock time ``t``."""
    return t >= scheduled - _ROUNDING * abs(scheduled)


def _next(scheduled, every, t):
    """The next time on the schedule ``scheduled + k * every`` that lies beyond ``t``
    (a time within rounding of ``t`` counts as ``t``, so it is not repeated)."""
    k = math.floor((t - scheduled) / every + _ROUNDING) + 1
    return scheduled + k * every


class RunningDrag:
    """The running mean drag of a run, for the progress line: batch means of the rate
    of a running integral (the probe's displacement, or with a prescribed velocity the
    drive's impulse) over batches of equal duration, the first ``transient`` fraction
    of the batches so far left out; the batches double in length when there are
    ``n_max`` of them, so the cost is O(1) a step.  :meth:`value` gives (C_D, error)
    or (None, None) while fewer than 8 batches count.  An estimate to watch a run by;
    the run's C_D is the summary's (physics.md 5.1)."""

    def __init__(self, scale, velocity=None, transient=0.3, n_max=64):
        #: C_D = scale / mean rate (force mode: F_eff / V) or scale * rate / velocity
        self.scale, self.velocity = float(scale), velocity
        self.transient, self.n_max = float(transient), int(n_max)
        self.batches = []  # [duration, increment]
        self.length = None
        self._cur = [0.0, 0.0]

    def add(self, dt, increment):
        if not dt > 0:
            return
        if self.length is None:
            self.length = 4.0 * dt
        c = self._cur
        c[0] += dt
        c[1] += increment
        if c[0] >= self.length:
            self.batches.append(c)
            self._cur = [0.0, 0.0]
            if len(self.batches) >= self.n_max:
                b = self.batches
                self.batches = [[b[i][0] + b[i + 1][0], b[i][1] + b[i + 1][1]]
                                for i in range(0, len(b) - 1, 2)]
                self.length *= 2.0

    def value(self):
        kept = self.batches[int(self.transient * len(self.batches)):]
        if len(kept) < 8:
            return None, None
        T = sum(b[0] for b in kept)
        rate = sum(b[1] for b in kept) / T
        rates = [b[1] / b[0] for b in kept]
        n = len(rates)
        mean = sum(rates) / n
        err = math.sqrt(sum((r - mean) ** 2 for r in rates) / (n - 1) / n)
        if self.velocity is not None:
            if not self.velocity:  # an oscillating velocity with no steady part
                return None, None
            C = self.scale * rate / self.velocity
            return C, abs(self.scale * err / self.velocity)
        if not rate > 0:
            return None, None
        C = self.scale / rate
        return C, C * err / rate
