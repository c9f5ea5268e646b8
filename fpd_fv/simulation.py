"""Run loop: start or resume, the time step, output, checkpoints, summary.

The loop (:class:`Simulation`) drives any registered method (:mod:`fpd_fv.methods`)
through the :class:`~fpd_fv.methods.base.Method` interface alone; it writes the CF
files of :mod:`fpd_fv.output` on schedules in simulated time, checkpoints
(:mod:`fpd_fv.checkpoint`) every ``checkpoint_every`` wall seconds and on
SIGINT/SIGTERM, stops on non-finite or runaway values (:class:`~fpd_fv.errors.BlowUp`),
and computes the summary from ``probe.nc`` and the method's own entries.  The time
step policy (logged) is :class:`fpd_fv.timestep.TimeStep`; a :class:`fpd_fv.timing.Timers`
given to the simulation times the loop's sections.  :class:`Simulation` is the public
interface (``fpd_fv.Simulation``, docs/api.md): ``run(until=..)`` / ``run(steps=..)``,
callbacks on schedules, records in memory or in a case's output directory.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from pathlib import Path

import numpy as np

from . import __version__, checkpoint
from .analysis.oscillatory import oscillatory_entries
from .analysis.summary import probe_summary, run_window
from .errors import BlowUp, CaseError, CheckpointError, Interrupted, OutputFailure
from .files import RunLock
from .friction import DragTable
from .hosts import HostMotion
from .start import LOOP_KEYS, build_method, check_supported, initial_state, interactions_for
from .quality import quality_flags
from .threads import info as threads_info
from .runtime import (RunningDrag, StopFlag, _NoStop, _disk_note, _due, _instant_drag, _is_output_error,
                      _next, single_threaded_blas)
from .timestep import TimeStep

__all__ = ["run_case", "Simulation", "StopFlag", "check_supported", "initial_state",
           "interactions_for", "single_threaded_blas", "BlowUp", "Interrupted",
           "OutputFailure"]

log = logging.getLogger("fpd_fv")


def run_case(case, outdir, progress=None):
    """Run ``case`` to ``t_end`` in ``outdir`` (resuming its checkpoint if there is one).

    Writes probe.nc, particles.nc, fields.nc (a method with fields), means.nc and
    checkpoints; returns the summary dict.  Raises Interrupted (SIGINT/SIGTERM, after a
    checkpoint), BlowUp (non-finite or runaway state; the last good checkpoint is
    kept), OutputFailure, RunBusy (another process runs ``outdir``).
    """
    with single_threaded_blas(), StopFlag() as stop:
        sim = Simulation(case, Path(outdir), progress=progress, stop=stop)
        sim.run()
        return sim.close(write_summary=False)


class Simulation:
    """One run of a case: the model (the method) advanced by the loop that owns time,
    the step, the records, the checkpoints, the guards and the callbacks.

    ``case``: a :class:`fpd_fv.config.Case` (or a case.toml-shaped dict, validated as
    case.toml is).  ``output``: None keeps every record in memory
    (:class:`fpd_fv.output.MemoryOutput`; no file, no checkpoint, no lock), a path is
    the output directory, written exactly as ``python -m fpd_fv CASE_DIR`` writes
    ``CASE_DIR/output`` (probe.nc, particles.nc, fields.nc, means.nc, checkpoints; the
    run lock held while it is open; a checkpoint in it is resumed).

    :meth:`run` advances it (``until`` a time, or by ``steps``, or to the case's
    ``t_end``) and can be called again; :meth:`add_callback` runs a function of the
    simulation on a schedule; :meth:`summary` gives the numbers of summary.json;
    :meth:`close` (or the ``with`` block) ends it: a last checkpoint, the files
    closed and, with an output directory, summary.json written.

    ``progress``: a :class:`fpd_fv.progress.Progress` or None; ``stop``: a
    :class:`StopFlag` polled every step (None: signals are not watched).  For
    benchmarks and profiling: ``timers``, a :class:`fpd_fv.timing.Timers` that gets the
    sections "loop", "step" and "output"; ``on_loop_start(sim)``, called when the
    step loop first starts (after a resume), e.g. to read counters.  ``threads``: the
    Numba threads of its kernels (None: the count already set in this process, else
    one unless FPD_FV_THREADS says otherwise; :func:`fpd_fv.threads.configure`).
    """

    def __init__(self, case, output=None, *, progress=None, stop=None, timers=None,
                 on_loop_start=None, threads=None):
        from . import threads as threads_mod
        from .config import Case

        if isinstance(case, dict):
            case = Case.from_dict(case)
        self._threads = threads_mod.configure(threads, lattice=case.system.L)
        self.case, self.progress = case, progress
        self.stop = stop if stop is not None else _NoStop()
        self.outdir = None if output is None else Path(output)
        self.timers, self.on_loop_start = timers, on_loop_start
        table = DragTable()
        check_supported(case, table=table)
        self.m, radius, self.counts = build_method(case, table)
        self.radius = radius
        self.species = np.where(radius == case.system.a_A, 0, 1).astype(np.int8)
        self.hosts = HostMotion(case.system.L, radius)
        r = case.run
        self.dt = TimeStep.of(case)
        self.loop = {"dt": self.dt.initial(),
                     "dt_min": math.inf, "dt_max": 0.0, "next_particles": 0.0,
                     "next_fields": 0.0,
                     # probe-frame maps start after the start transient of this run
                     "next_means": r.transient * r.t_end, "wall": 0.0,
                     # compensation of the adaptive clock's sum (_clock); optional in
                     # a checkpoint (those of earlier versions lack it)
                     "t_comp": 0.0,
                     # the ring's running displacement (fpd_fv.hosts); optional too
                     "ring_dx": 0.0, "ring_dy": 0.0}
        self.kinds = {}
        self.last_good = None  # (step, t) of the newest checkpoint on disk
        self._in_loop = False
        self._callbacks = []
        self._lock = None
        self.out = None
        self._closed = False
        self._t_stop = r.t_end
        # the progress line's running drag (runtime.RunningDrag)
        v = getattr(self.m, "V", None)
        self._running = None if progress is None else (
            RunningDrag(self.m.F_eff) if v is None
            else RunningDrag(self.m.Omega0p / self.m.Omega0, velocity=v))

    # -- the public face -----------------------------------------------------------
    @property
    def method(self):
        """The model: the :class:`~fpd_fv.methods.base.Method` being advanced."""
        return self.m

    @property
    def t(self) -> float:
        """The simulated time [tau]."""
        return self.m.t

    @property
    def step(self) -> int:
        """Steps taken."""
        return self.m.nstep

    @property
    def probe(self) -> dict:
        """The probe now: unwrapped position ``x, y`` and velocity ``vx, vy``."""
        m = self.m
        return {"x": float(m.pos[0, 0]), "y": float(m.pos[0, 1]),
                "vx": float(m.vel[0, 0]), "vy": float(m.vel[0, 1])}

    def add_callback(self, fn, *, every_steps=None, every_t=None, every_wall=None):
        """Call ``fn(sim)`` after the records of a step, every ``every_steps`` steps,
        every ``every_t`` of simulated time (the first at the current time) or every
        ``every_wall`` wall seconds: exactly one of them, > 0.  Returns ``fn``."""
        given = [(k, v) for k, v in (("steps", every_steps), ("t", every_t),
                                      ("wall", every_wall)) if v is not None]
        if len(given) != 1 or not (isinstance(given[0][1], (int, float))
                                   and math.isfinite(given[0][1]) and given[0][1] > 0):
            raise ValueError("add_callback: give one of every_steps, every_t, every_wall, "
                             "a number > 0")
        kind, every = given[0]
        if kind == "steps" and int(every) != every:
            raise ValueError(f"add_callback: every_steps = {every!r}: a whole number")
        nxt = {"steps": None, "t": self.m.t, "wall": time.perf_counter() + every}[kind]
        self._callbacks.append([fn, kind, every, nxt])
        return fn

    def run(self, until=None, steps=None):
        """Advance to the time ``until`` [tau], or by ``steps`` steps, or (neither) to
        the case's ``t_end``; returns the simulation.  Opens the output (resuming a
        checkpoint in the output directory) on the first call."""
        if self._closed:
            raise RuntimeError("run(): the simulation is closed")
        if until is not None and steps is not None:
            raise ValueError("run(): give until or steps, not both")
        if steps is not None and not (int(steps) == steps and steps >= 0):
            raise ValueError(f"run(): steps = {steps!r}: a whole number >= 0")
        if until is not None and not (math.isfinite(until) and until >= 0):
            raise ValueError(f"run(): until = {until!r}: a finite time >= 0")
        import numba

        numba.set_num_threads(self._threads)  # Numba's count is per calling thread
        if self.out is None:
            self._open()
        t_stop = self.case.run.t_end if until is None and steps is None else (
            math.inf if until is None else float(until))
        n = math.inf if steps is None else int(steps)
        self._t_stop = t_stop
        try:
            if self.timers is not None:
                with self.timers.section("loop"):
                    self._loop(t_stop, n)
            else:
                self._loop(t_stop, n)
        except BaseException:
            self._abort()
            raise
        return self

    def close(self, write_summary=True):
        """End the simulation: a last checkpoint, the files closed, the lock released
        and, with an output directory and ``write_summary``, summary.json written
        (atomically).  Idempotent; returns the summary dict."""
        if self._closed:
            return self._summary
        if self.out is None:
            self._open()
        try:
            self.checkpoint()
        except BaseException:
            self._abort()
            raise
        try:
            self.out.close()
        except Exception as exc:  # noqa: BLE001
            self._release()
            if not _is_output_error(exc):
                raise
            raise self._output_failure("write output", exc) from exc
        self._closed = True
        try:
            self._summary = self.summary()
            if self.outdir is not None and write_summary:
                from .files import write_json_atomic

                write_json_atomic(self.outdir / "summary.json", self._summary)
        finally:
            self._release()
        return self._summary

    def records(self):
        """The probe record so far as an xarray Dataset (probe.nc's variables)."""
        if self.out is None:
            self._open()
        if self.outdir is None:
            return self.out.probe_dataset()
        import xarray as xr

        if not self._closed:
            self.out.flush()
        with xr.open_dataset(self.outdir / "probe.nc") as ds:
            return ds.load()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        if exc_type is None:
            self.close()
        else:
            self._abort()

    # -- opening and ending -----------------------------------------------------------
    def _open(self):
        from .output import MemoryOutput, RunOutput

        case, m = self.case, self.m
        self.wall0 = time.perf_counter()
        start = None
        if self.outdir is not None:
            self.outdir.mkdir(parents=True, exist_ok=True)
            self._lock = RunLock(self.outdir).acquire()
            if self._lock.stale:
                log.warning("took over output/run.lock from pid %s on %s, which is no "
                            "longer running", self._lock.stale.get("pid"),
                            self._lock.stale.get("host"))
            try:
                start = self._resume() if checkpoint.exists(self.outdir) else None
            except BaseException:
                self._release()
                raise
        if start is not None:
            self.last_good = (m.nstep, m.t)
        self.wall_before = self.loop["wall"]
        self._log_header(start is not None)
        try:
            if self.outdir is None:
                self.out = MemoryOutput(case, case.method, case.system.L, self.radius,
                                        self.species, m.F_eff)
            else:
                self.out = RunOutput(self.outdir, case, case.method, case.system.L,
                                     self.radius, self.species, m.F_eff,
                                     extra_attrs={"fpd_fv_version": __version__,
                                                  "drive_mode": case.drive.mode,
                                                  "V_prescribed": case.drive.V_steady,
                                                  "ring_r_in": self.hosts.r_in,
                                                  "ring_r_out": self.hosts.r_out},
                                     start=start,
                                     fields=m.has_fields and case.output.fields_every > 0)
        except Exception as exc:  # noqa: BLE001
            self._release()
            if not _is_output_error(exc):
                raise
            raise self._output_failure("open the output files", exc) from exc
        try:
            if start is None:
                self.out.probe(0.0, 0.0, m.pos[0, 0], m.pos[0, 1], m.vel[0, 0], m.vel[0, 1],
                               0.0, 0.0, 0.0, 0.0, m.F, 0.0,
                               hosts=self.hosts.record(m.pos, m.vel))
                self._records(None)
                self.checkpoint()
            self.last_checkpoint = time.perf_counter()
        except BaseException:
            self._abort()
            raise
        if self.on_loop_start is not None:
            self.on_loop_start(self)

    def _abort(self):
        """The run failed: close the files (a close that fails too, a full disk, must
        not hide why) and release the lock."""
        if self.out is not None and not self._closed:
            try:
                self.out.close()
            except Exception as exc:  # noqa: BLE001
                log.warning("closing the output files failed too (%s)", exc,
                            extra={"file_only": True})
        self._closed = True
        self._summary = None
        self._release()

    def _release(self):
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    # -- state -----------------------------------------------------------------
    def _state(self):
        self.loop["ring_dx"], self.loop["ring_dy"] = self.hosts.ring_dx, self.hosts.ring_dy
        d = {f"m.{k}": v for k, v in self.m.state_dict().items()}
        d.update({f"loop.{k}": v for k, v in self.loop.items()})
        d["loop.kinds"] = np.array(json.dumps(self.kinds))
        d["loop.counts"] = np.array(json.dumps(self.out.counts()))
        return d

    def checkpoint(self):
        if self.timers is not None and self._in_loop:
            with self.timers.section("output"):
                return self._checkpoint()
        return self._checkpoint()

    def _checkpoint(self):
        self.loop["wall"] = self.wall_before + (time.perf_counter() - self.wall0)
        if self.outdir is None:  # in memory: nothing to resume from
            self.last_checkpoint = time.perf_counter()
            return
        try:
            self.out.flush()
            checkpoint.save(self.outdir, self._state(), self.case, self.m.nstep, self.m.t)
        except Exception as exc:  # noqa: BLE001 - only output errors are translated
            if not _is_output_error(exc):
                raise
            raise self._output_failure("write output or checkpoint", exc) from exc
        self.last_good = (self.m.nstep, self.m.t)
        self.last_checkpoint = time.perf_counter()

    def _output_failure(self, what, exc):
        if self.last_good is not None:
            kept = (f"the last complete checkpoint (step {self.last_good[0]}, "
                    f"t = {self.last_good[1]:.6g}) is kept; run the case again to resume")
        else:
            kept = "the last complete checkpoint is kept"
        return OutputFailure(f"cannot {what} in {self.outdir} ({exc}{_disk_note(self.outdir)}); "
                             f"{kept}")

    def _resume(self):
        template = {f"m.{k}": np.asarray(v) for k, v in self.m.state_dict().items()}
        template.update({f"loop.{k}": np.asarray(0.0) for k in LOOP_KEYS})

        def apply(meta, st):
            self.m.load_state_dict({k[2:]: v for k, v in st.items() if k.startswith("m.")})

        try:
            meta, st = checkpoint.load(self.outdir, self.case, template=template, apply=apply)
        except CheckpointError as exc:
            raise CaseError(f"{self.outdir.parent.name}/output: {exc}") from None
        for msg in meta.get("fallback", []):
            log.warning("newest checkpoint unusable (%s); resuming from the previous one", msg)
        for k in self.loop:
            if f"loop.{k}" in st or k in LOOP_KEYS:
                self.loop[k] = float(st[f"loop.{k}"])
        self.kinds = json.loads(str(st["loop.kinds"]))
        self.hosts.ring_dx, self.hosts.ring_dy = self.loop["ring_dx"], self.loop["ring_dy"]
        log.info("resumed from checkpoint at step %d, t = %.6g", meta["step"], meta["t"])
        return json.loads(str(st["loop.counts"]))

    # -- records -----------------------------------------------------------------
    def _trace(self):
        it = self.m.interactions
        if it is None:
            return np.zeros(len(self.radius))
        return it.stress[:, 0, 0] + it.stress[:, 1, 1]

    def _trace_due(self, t):
        """Whether the records after a step ending at ``t`` read the pair stress."""
        o, loop = self.case.output, self.loop
        return (o.particles_every > 0 and _due(t, loop["next_particles"])) \
            or _due(t, loop["next_means"])

    def _records(self, info):
        m, o, out, loop = self.m, self.case.output, self.out, self.loop
        if info is not None and (m.nstep % o.probe_every == 0 or m.t >= self._t_stop):
            out.probe(info.t, info.dt, info.probe_x, info.probe_y, info.probe_vx,
                      info.probe_vy, info.fluid_fx, info.fluid_fy, info.solid_fx, info.solid_fy,
                      info.drive_fx, info.drive_fy, hosts=self.hosts.record(m.pos, m.vel))
        t = m.t
        if o.particles_every > 0 and _due(t, loop["next_particles"]):
            out.particles(t, m.pos, m.vel, self._trace())
            loop["next_particles"] = _next(loop["next_particles"], o.particles_every, t)
        if m.has_fields and o.fields_every > 0 and _due(t, loop["next_fields"]):
            out.fields(t, **m.fields())
            loop["next_fields"] = _next(loop["next_fields"], o.fields_every, t)
        if info is not None and _due(t, loop["next_means"]):
            out.means.add(t, np.mod(m.pos, self.case.system.L), self._trace(),
                          **m.mean_fields())
            loop["next_means"] = _next(loop["next_means"], o.means_every, t)

    def _guard(self, info, h):
        m = self.m
        bad = None
        if not (math.isfinite(info.probe_vx) and math.isfinite(info.probe_vy)):
            bad = (f"the probe velocity is not finite (V = ({info.probe_vx:.6g}, "
                   f"{info.probe_vy:.6g}))")
        else:
            speed = np.hypot(m.vel[:, 0], m.vel[:, 1])
            i = int(np.argmax(np.where(np.isfinite(speed), speed, np.inf)))
            vmax = float(speed[i])
            who = "the probe (particle 0)" if i == 0 else f"particle {i}"
            if not math.isfinite(vmax):
                bad = f"the velocity of {who} is not finite"
            elif vmax * h > 1.0:
                bad = (f"runaway velocity: {who} moved {vmax * h:.3g} lattice units in one "
                       f"step of dt = {h:.4g} (|V| = {vmax:.4g}; at most 1 is allowed)")
            elif m.nstep % 10 == 0 and not m.fields_finite():
                bad = "the fluid velocity is not finite"
        if bad:
            kept = ("the last good checkpoint" if self.last_good is None else
                    f"the last good checkpoint (step {self.last_good[0]}, "
                    f"t = {self.last_good[1]:.6g})")
            raise BlowUp(f"step {m.nstep}, t = {m.t:.6g}: {bad}; stopped, {kept} is kept")

    # -- main loop ---------------------------------------------------------------
    def _loop(self, t_stop, n_steps):
        m = self.m
        every = self.case.output.checkpoint_every
        timers = self.timers
        self._in_loop = True
        done = 0
        try:
            while m.t < t_stop * (1 - 1e-12) and done < n_steps:
                self._one_step(t_stop, every, timers)
                done += 1
        finally:
            self._in_loop = False

    def _one_step(self, t_stop, every, timers):
        """One step toward ``t_stop``: dt, the method's step, the guard, the records,
        the log and progress line, the callbacks, a checkpoint when due."""
        m, r, loop = self.m, self.case.run, self.loop
        if self.stop.signum is not None:
            self.checkpoint()
            raise Interrupted(self.stop.signum, m.nstep, m.t)
        h, dt_next = self.dt.choose(loop["dt"], m, m.t, t_stop)
        t_next = self._clock(m.t, h, t_stop)
        if m.interactions is not None:  # the pair stress only where a record reads it
            m.interactions.want_stress = self._trace_due(t_next)
        x0 = m.pos[0, 0]
        self.hosts.before(m.pos)
        if timers is None:
            info = m.step(h)
        else:
            with timers.section("step"):
                info = m.step(h)
        self.hosts.after(m.pos)
        # the clock is the loop's, not the method's running sum (see _clock)
        m.t = t_next
        info = dataclasses.replace(info, t=t_next)
        self._guard(info, h)
        loop["dt_min"] = min(loop["dt_min"], h)
        loop["dt_max"] = max(loop["dt_max"], h)
        self.kinds[info.solver_kind] = self.kinds.get(info.solver_kind, 0) + 1
        try:
            if timers is None:
                self._records(info)
            else:
                with timers.section("output"):
                    self._records(info)
        except Exception as exc:  # noqa: BLE001
            if not _is_output_error(exc):
                raise
            raise self._output_failure("write output", exc) from exc
        C_run = _instant_drag(m, info)
        if m.nstep % r.log_every == 0:
            log.info("step %d t=%.4f dt=%.4g Vx=%.6e C_D(inst)=%.5g solver=%s its=%d",
                     m.nstep, m.t, h, info.probe_vx, C_run, info.solver_kind,
                     info.solver_iters)
        if self.progress is not None:
            rd = self._running
            rd.add(h, info.drive_fx * h if rd.velocity is not None else info.probe_x - x0)
            self.progress.update(m.nstep, m.t, h, info.probe_vx, C_run, rd.value)
        loop["dt"] = dt_next
        if self._callbacks:
            self._call_back()
        if time.perf_counter() - self.last_checkpoint > every:
            self.checkpoint()

    def _call_back(self):
        m = self.m
        for cb in self._callbacks:
            fn, kind, every, nxt = cb
            if kind == "steps":
                due = m.nstep % every == 0
            elif kind == "t":
                due = _due(m.t, nxt)
                if due:
                    cb[3] = _next(nxt, every, m.t)
            else:
                now = time.perf_counter()
                due = now >= nxt
                if due:
                    cb[3] = now + every
            if due:
                fn(self)

    def _clock(self, t, h, t_end):
        """The time after a step ``h`` from ``t``: :meth:`TimeStep.advance_clock`, its
        compensation carried in ``loop["t_comp"]`` (checkpointed)."""
        t_next, self.loop["t_comp"] = self.dt.advance_clock(t, h, t_end, self.loop["t_comp"])
        return t_next

    def _log_header(self, resumed):
        case, m, r = self.case, self.m, self.case.run
        log.info("fpd_fv %s: method=%s scheme=%s L=%d N=%d phi=%.4f F=%g t_end=%g%s",
                 __version__, case.method, case.scheme, case.system.L, len(self.radius),
                 self.counts["phi"], case.drive.F, r.t_end, " (resumed)" if resumed else "")
        log.info("shape factors of the probe: Omega=%.6f Omega'=%.6f  F_eff=%.6f",
                 m.Omega0, m.Omega0p, m.F_eff)
        log.info("%s", self.dt.describe())

    # -- summary -----------------------------------------------------------------
    def summary(self):
        """The numbers of summary.json for the run so far: the drag by the one rule of
        :mod:`fpd_fv.analysis.drag`, the method's entries, the quality flags."""
        if self.out is None:
            self._open()
        if not self._closed:
            self.loop["wall"] = self.wall_before + (time.perf_counter() - self.wall0)
        case, m, loop = self.case, self.m, self.loop
        r = case.run
        keys = ("t", "dt", "x", "fluid_fx", "fluid_fy", "solid_fx", "solid_fy", "drive_fx",
                "hosts_x", "ring_dx", "ring_n")
        arr = self.out.probe_arrays(keys)
        # one rule for C_D, its error, stuck and converged (analysis.drag), shared
        # with analyze, collect and fit
        d = case.drive
        ratio = m.Omega0p / m.Omega0
        drag, entries = probe_summary(arr, m.F_eff, case.a_probe, case.system.L,
                                      transient=r.transient, stuck_travel=r.stuck_travel,
                                      V=d.V_steady or None, ratio=ratio,
                                      **run_window(r), rest_factor=m.rest_frame_factor,
                                      steady=d.has_steady_part)
        ok = entries["C_D"] is not None  # None too for a drive with no steady part
        if d.velocity and d.V_steady:  # F_eff / V with the force measured: F_mean / V
            hydro = (drag.F_mean / d.V_steady, drag.F_err / d.V_steady)
        elif d.velocity:  # an oscillating velocity without a steady part
            hydro = (None, None)
        else:
            hydro = ((d.F / drag.V_mean, drag.C_D_err / ratio) if ok else (None, None))
        summary = {
            "method": case.method, "scheme": case.scheme, "version": __version__,
            "L": case.system.L, "phi": self.counts["phi"], "phi_requested": case.system.phi,
            "N": int(len(self.radius)), "N_A": self.counts["N_A"], "N_B": self.counts["N_B"],
            "drive_mode": d.mode, "F": d.F, "F_eff": m.F_eff, "a_probe": case.a_probe,
            "Omega_probe": m.Omega0, "Omega2_probe": m.Omega0p,
            "steps": m.nstep, "t_end": m.t, "dt_min": loop["dt_min"], "dt_max": loop["dt_max"],
            **entries,
            "C_D_hydro": hydro[0], "C_D_hydro_err": hydro[1],
            "solver_steps": self.kinds, "wall_seconds": loop["wall"],
            "threads": threads_info()["threads"],
        }
        if d.velocity:
            summary.update(V=d.V_steady, transverse=d.transverse)
        summary.update(oscillatory_entries(self.out, d, ratio, r.transient))
        summary.update(m.summary_entries(entries["C_D"], self.kinds))
        C1 = summary.get("C_D1")
        summary["C_D_ratio_err"] = drag.C_D_err / C1 if (ok and C1) else None
        summary["quality_flags"] = quality_flags(summary)
        for why in summary["quality_flags"].values():
            log.warning("quality: %s", why)
        if d.velocity and d.V_steady:
            log.info("F_mean = %.6g +- %.2g at V = %g", drag.F_mean, drag.F_err,
                     d.V_steady)
        log.info("C_D = %s +- %s over t in [%.1f, %.1f], drift %.2e, wall %.1f s",
                 drag.C_D, drag.C_D_err, drag.t_start, drag.t_end, drag.drift, loop["wall"])
        return summary


