#!/usr/bin/env python
"""All performance figures of fpd_fv in one run (docs/performance.md explains them).

Figures, each a ratio measured side by side in this one process (absolute times on a
shared machine are noisy), each a median over repeats with its spread [min, max]:

1. FPD time to answer at L = 128, Phi = 0.5, F = 0.5: simulated time per wall second
   of the default scheme (SBDF2, rotational correction, adaptive dt to dt_max = 16), of
   the previous default (standard correction, dt_max = 1), and of the explicit
   published scheme (dt = 0.004), all through the real run loop with its
   output, from the same start; first the accuracy check (C_D with 8-block errors and
   the probe trajectory over the same simulated time: 20 with ``--quick``, 600 by
   default, ``--t-answer``), then interleaved repeats of all three from the developed
   state; the ratios.
2. FPD step cost at L = 64, 128, 256, 512 (Phi = 0.6) through the run loop, split into
   profile, coupling, operator update, solve (CG iterations, AMG rebuilds), projection,
   particles, stencils, output and Python overhead (the rest); each step divided by one
   FFT Poisson solve (forward rfft2, eigenvalue division, inverse) at that L.
3. RD particle-steps per second for N = 1e2 ... 1e5 at Phi = 0.7 against LAMMPS (PyPI
   ``lammps`` with ``mpich``) on the same system: r^-36 potential (pair style lepton),
   ``fix viscous`` friction, the probe force, the same dt, and the same neighbour
   settings (no skin, a rebuild every step), one core each; first a check that both
   give the same forces and the same trajectory from the same start.
4. Peak memory (RSS) of an FPD run at L = 512 and 1024 (Phi = 0.6), each in a fresh
   process.
5. Threads: a dense FPD step (Phi = 0.6) at L = 64, 128, 256 (and 512) with 1 and 2
   Numba threads, interleaved from the same start, per threading layer (OpenMP at
   libgomp's default bounded spin, OpenMP PASSIVE, OpenMP ACTIVE, Numba's workqueue),
   each in a fresh process, at the default dense dt: the speedup, the CPU an idle pool
   burns, and whether both thread counts give the same bits; "omp-default+load" is the
   default layer beside a competing process that keeps one core busy.
6. Dense FPD throughput (Phi = 0.65, F = 0.5) at L = 64, 128, 256 (quick: 64, 128):
   the current default against the previous one (sessions 11-14: exact profile,
   float64 FFT preconditioner) and the old one (standard correction, Jacobi-CG,
   dt_max = 1), side by side from the same developed state, and the one-core cost of
   1e6 simulated time units of each (scripts/bench_dense.py).
7. The cost of a prescribed probe velocity ([drive] mode = "velocity"): a dense FPD
   step (Phi = 0.65) at L = 64, 128, 256 (quick: 64, 128) with the probe's velocity
   held (free y, and y fixed) against the force-driven step, interleaved from the same
   developed state at dt = 16, and RD likewise at L = 256.

8. The machine's ceiling for two threads: a streaming triad (a = b + s c, Numba
   ``prange``) with 1 and 2 threads at a size that fits the last-level cache and at
   one that streams from memory, and the viscous CG solve alone (the shipped
   float32-preconditioned CG, 21 iterations on a random viscosity field with the dense
   contrast) at L = 512 and 1024, 1 and 2 threads interleaved; each in a fresh process
   set up as a run of that L sets it up (``threads.set_threads(2, lattice=L)``).  The
   median ratio and the best-against-best ratio (the fastest repeat of each: the
   least-contended state of a shared host), and the one-thread spread max/min.

Figures 1-4 run on one Numba thread (``--threads``), like the one-worker FFT unit and
serial LAMMPS they are measured against.

Run (about 5 minutes with ``--quick``; the full run about 25 minutes, most of it
figure 1's explicit run):

    python scripts/bench.py [--quick] [--json bench.json] [--only 1,2,3,4,5,6,7,8]

Times through the run loop's own hooks (``Simulation(timers=..., on_loop_start=...)``,
:class:`fpd_fv.timing.Timers`); reuses scripts/bench_particles.py (the RD benchmark and
its box sizes).
"""
from __future__ import annotations

import argparse
import ctypes
import json
import math
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_fluid  # noqa: E402  (Timed: accumulate wall time of a callable)
import bench_particles  # noqa: E402  (bench: the RD step; box_for: L holding N disks)

from fpd_fv.analysis.drag import steady_drag  # noqa: E402
from fpd_fv.config import Case  # noqa: E402
from fpd_fv.poisson import Projector  # noqa: E402
from fpd_fv.simulation import Simulation, StopFlag, single_threaded_blas  # noqa: E402
from fpd_fv.start import build_method  # noqa: E402
from fpd_fv.timestep import Stepper, TimeStep  # noqa: E402
from fpd_fv.timing import Timers  # noqa: E402


def _g(x, digits=5):
    return "n/a" if x is None else f"{x:.{digits}g}"


def spread(xs):
    """{"median", "min", "max", "n"} of a list of repeats."""
    xs = [float(x) for x in xs]
    return {"median": float(np.median(xs)), "min": min(xs), "max": max(xs), "n": len(xs)}


def fmt(s, f="{:.3g}"):
    """'median [min, max]'."""
    return f"{f.format(s['median'])} [{f.format(s['min'])}, {f.format(s['max'])}]"


def run_loop(case, outdir, timers=None, on_loop_start=None):
    """Run (or resume/extend) ``case`` in ``outdir`` with the real run loop; return the
    simulation (its method ``r.m`` holds the final state), the summary and the wall
    time.  ``timers``, ``on_loop_start``: the run loop's own hooks
    (:class:`fpd_fv.Simulation`)."""
    with StopFlag() as stop:
        r = Simulation(case, outdir, stop=stop, timers=timers, on_loop_start=on_loop_start)
        w0 = time.perf_counter()
        summary = r.run().close(write_summary=False)
        return r, summary, time.perf_counter() - w0


def probe_series(outdir):
    import xarray as xr

    with xr.open_dataset(Path(outdir) / "probe.nc") as ds:
        return ds["t"].values.astype(float), ds["x"].values.astype(float), ds["vx"].values


def fpd_case(L, phi, scheme="implicit", t_end=1.0, F=0.5, projection=None, **run):
    d = {"method": {"name": "fpd", "scheme": scheme},
         "system": {"L": L, "phi": phi, "seed": 1}, "drive": {"F": F},
         "run": {"t_end": t_end, **run}}
    if projection is not None:
        d["solver"] = {"projection": projection}
    return Case.from_dict(d)


# figure 1 runs: the default scheme as shipped (with hosts: rotational correction,
# automatic solver, dt_max = 16), the previous default (standard correction, dt_max =
# 1) and the explicit published scheme
FIG1_RUNS = (("implicit", "implicit", {}), ("implicit_dtmax1_std", "implicit",
                                            {"dt_max": 1.0, "projection": "standard"}),
             ("explicit", "explicit", {}))


# -- figure 1 ----------------------------------------------------------------------
def steady_rate(m, case, seconds, dt0):
    """Simulated time per wall second of ``m`` over at least ``seconds`` of steps (the
    run loop's dt rule, :class:`fpd_fv.timestep.TimeStep`, without an end time)."""
    st = Stepper(m, TimeStep.of(case), dt0)
    a = st.run(seconds=seconds)  # at least ``seconds`` and at least 3 steps
    b = st.run(steps=max(0, 3 - a.steps))
    return (a.sim + b.sim) / (a.wall + b.wall), st.dt


def fig1(t_answer, repeats, seconds, workdir, quick):
    L, phi, F = 128, 0.5, 0.5
    res = {"L": L, "phi": phi, "F": F, "t_sim": t_answer, "schemes": {}}
    runners, series = {}, {}
    for label, scheme, run in FIG1_RUNS:
        out = Path(workdir) / f"fig1_{label}"
        r, s, wall = run_loop(fpd_case(L, phi, scheme, t_answer, F, **run), out)
        t, x, _ = probe_series(out)
        d = steady_drag(t, x, r.m.F_eff, transient=0.3, a_probe=r.case.a_probe,
                        stuck_travel=0.0)
        runners[label], series[label] = r, (t, x)
        res["schemes"][label] = {
            "scheme": scheme, "run": run, "steps": int(s["steps"]), "wall_s_whole_run": wall,
            "sim_time_per_wall_s_whole_run": t_answer / wall,
            "C_D": d.C_D, "C_D_err": d.C_D_err, "summary_C_D": s["C_D"],
            "summary_C_D_err": s["C_D_err"], "stuck": s["stuck"], "N": s["N"],
            "travel_lattice": float(x[-1] - x[0])}
        print(f"  fig 1 {label}: {s['steps']} steps, {wall:.1f} s wall, "
              f"C_D = {_g(d.C_D)} +- {_g(d.C_D_err, 2)}", flush=True)
    ex = res["schemes"]["explicit"]
    te, xe = series["explicit"]
    travel = max(abs(ex["travel_lattice"]), 1e-300)
    for label, _, _ in FIG1_RUNS[:-1]:
        im = res["schemes"][label]
        t, x = series[label]
        # probe trajectory against the explicit one at this run's record times
        im["trajectory_max_dx_over_travel"] = float(np.max(np.abs(x - np.interp(t, te, xe)))
                                                    / travel)
        if im["C_D"] is None or ex["C_D"] is None:  # the probe has not moved yet
            continue
        im["C_D_rel_diff"] = (im["C_D"] - ex["C_D"]) / ex["C_D"]
        im["C_D_rel_err_combined"] = math.hypot(im["C_D_err"], ex["C_D_err"]) / ex["C_D"]
        im["accuracy_ok"] = abs(im["C_D_rel_diff"]) <= 0.02
    # interleaved repeats from the developed state of each run (no output)
    rates = {label: [] for label, _, _ in FIG1_RUNS}
    dts = {label: r.loop["dt"] for label, r in runners.items()}
    for _ in range(repeats):
        for label, _, _ in FIG1_RUNS:
            r = runners[label]
            rate, dts[label] = steady_rate(r.m, r.case, seconds, dts[label])
            rates[label].append(rate)
    res["sim_time_per_wall_s"] = {k: spread(v) for k, v in rates.items()}
    res["ratio"], res["ratio_whole_run"] = {}, {}
    for label, _, _ in FIG1_RUNS[:-1]:
        res["ratio"][label] = spread([a / b for a, b in zip(rates[label], rates["explicit"])])
        res["ratio_whole_run"][label] = (res["schemes"][label]["sim_time_per_wall_s_whole_run"]
                                         / ex["sim_time_per_wall_s_whole_run"])
    res["dt_developed"] = {k: min(v, runners[k].case.run.dt_max) for k, v in dts.items()
                           if k != "explicit"}
    res["mode"] = "quick: trajectory agreement" if quick else "full: C_D with error bars"
    return res


# -- figure 2 ----------------------------------------------------------------------
SPLIT = ("profile", "coupling", "operator", "solve", "projection", "particles", "stencils",
         "output", "python")


def step_timers(r):
    """Timers on the public callables of the method a Simulation drives (its profiles,
    solver, projection, pair forces and fluid step), wrapped on the instances: the
    run loop itself times "loop", "step" and "output" (:class:`fpd_fv.timing.Timers`).
    ``stencils`` is the fluid step without its solve and projection; the probe's
    fluid force falls into ``python``."""
    timers, m = r.timers, r.m
    if m.interactions is not None:
        m.interactions.compute = timers.wrap(m.interactions.compute, "particles")
    m.prof.update = timers.wrap(m.prof.update, "profile")
    m.prof.spread = timers.wrap(m.prof.spread, "coupling")
    m.prof.average = timers.wrap(m.prof.average, "coupling")
    m.solver.op.update = timers.wrap(m.solver.op.update, "operator")
    m.solver.solve = timers.wrap(m.solver.solve, "solve+operator")
    m.fluid.proj.project = timers.wrap(m.fluid.proj.project, "projection")
    m.fluid.step = timers.wrap(m.fluid.step, "fluid")


def start_of_chunk(counters):
    """``on_loop_start``: wrap the method's pieces, drop what the resume itself cost
    (profiles rebuilt on load) and note the counters where the timed chunk starts."""
    def hook(r):
        step_timers(r)
        r.timers.clear()
        sv = r.m.solver
        counters.update(steps=r.m.nstep, iters=sv.total_iters, solves=sv.n_solves,
                        builds=sv.n_builds)
    return hook


def fft_unit_ms(L, reps=30):
    """Median milliseconds of one FFT Poisson solve (rfft2, * 1/lambda, irfft2)."""
    proj = Projector(L)
    rhs = np.random.default_rng(0).standard_normal((L, L))
    rhs -= rhs.mean()
    proj.solve_poisson(rhs)
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        proj.solve_poisson(rhs)
        ts.append(time.perf_counter() - t)
    return 1e3 * float(np.median(ts))


def fig2_L(L, phi, t_warm, steps, repeats, workdir):
    out = Path(workdir) / f"fig2_L{L}"
    r, _, _ = run_loop(fpd_case(L, phi, "implicit", t_warm), out)
    dt = r.loop["dt"]
    t_end, rows = t_warm, []
    for _ in range(repeats):
        fft_before = fft_unit_ms(L)
        timers, c0 = Timers(), {}
        t_end += steps * dt
        r, _, _ = run_loop(fpd_case(L, phi, "implicit", t_end), out, timers,
                           start_of_chunk(c0))
        fft = 0.5 * (fft_before + fft_unit_ms(L))
        m, sv = r.m, r.m.solver
        n = max(int(m.nstep - c0["steps"]), 1)
        ms = {k: 1e3 * v / n for k, v in timers.seconds.items()}
        ms["solve"] = ms.pop("solve+operator", 0.0) - ms.get("operator", 0.0)
        ms["stencils"] = ms.pop("fluid", 0.0) - ms["solve"] - ms.get("operator", 0.0) \
            - ms.get("projection", 0.0)
        ms.pop("step", None)
        loop = ms.pop("loop")
        ms["python"] = loop - sum(ms.get(k, 0.0) for k in SPLIT if k != "python")
        rows.append({"steps": n, "step_ms": loop, "split_ms": ms, "fft_ms": fft,
                     "step_over_fft": loop / fft, "dt": r.loop["dt"],
                     "cg_iters": (sv.total_iters - c0["iters"]) / max(sv.n_solves - c0["solves"], 1),
                     "rebuilds": int(sv.n_builds - c0["builds"]), "kinds": dict(r.kinds)})
        dt = r.loop["dt"]
    res = {"L": L, "phi": phi, "N": int(r.m.N), "repeats": rows,
           "step_ms": spread([x["step_ms"] for x in rows]),
           "fft_ms": spread([x["fft_ms"] for x in rows]),
           "step_over_fft": spread([x["step_over_fft"] for x in rows]),
           "cg_iters": spread([x["cg_iters"] for x in rows]),
           "rebuilds": sum(x["rebuilds"] for x in rows), "steps": sum(x["steps"] for x in rows),
           "split_ms": {k: spread([x["split_ms"].get(k, 0.0) for x in rows]) for k in SPLIT}}
    res["python_share"] = spread([x["split_ms"]["python"] / x["step_ms"] for x in rows])
    return res


def fig2(Ls, phi, t_warm, steps, repeats, workdir):
    res = []
    for L in Ls:
        res.append(fig2_L(L, phi, t_warm, steps, repeats, workdir))
        x = res[-1]
        print(f"  fig 2 L = {L}: {fmt(x['step_ms'])} ms/step, {fmt(x['step_over_fft'])} FFTs",
              flush=True)
    return res


# -- figure 3 ----------------------------------------------------------------------
def load_lammps():
    """The lammps module, or the reason it cannot run.  The PyPI wheel links
    libmpi.so.12, which the PyPI ``mpich`` wheel puts in <prefix>/lib, off the
    default library path: load it first, globally."""
    lib = Path(sys.prefix) / "lib" / "libmpi.so.12"
    try:
        if lib.exists():
            ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
        import lammps
        lammps.lammps(cmdargs=["-screen", "none", "-log", "none", "-nocite"]).close()
        return lammps
    except Exception as exc:  # noqa: BLE001 - any failure is reported, not raised
        return f"{type(exc).__name__}: {exc}"


class LammpsRD:
    """The RD system of ``m`` (fpd_fv.methods.rd.RD) in LAMMPS, units lj, 2d.

    fpd_fv's equation  M_s dV/dt = -zeta_s V + r_s F^p + r_0 F e_x  (r = Omega'/Omega)
    divided by r_s is Newton's law with mass M_s/r_s, friction zeta_s/r_s
    (``fix viscous``) and the bare pair force and probe force F (``fix addforce``).
    Positions are wrapped by LAMMPS; ``positions()`` unwraps them with image flags.
    ``skin = 0`` and ``every 1 check no``: a neighbour list rebuilt every step from
    bins, as fpd_fv's cell list (the same neighbour settings).
    """

    def __init__(self, lammps, m, eps, cutoff, dt, skin=0.0, pair="lepton"):
        sp, L = m._sp, float(m.L)
        radii = {0: None, 1: None}
        for s in (0, 1):
            sel = m.radius[sp == s]
            radii[s] = float(sel[0]) if sel.size else float(m.radius[0])
        lmp = lammps.lammps(cmdargs=["-screen", "none", "-log", "none", "-nocite"])
        self.lmp, self.N, self.L = lmp, m.N, L
        eps, cutoff, dt, skin = float(eps), float(cutoff), float(dt), float(skin)
        rc = {(i, j): cutoff * (radii[i] + radii[j]) for i in (0, 1) for j in (0, 1)}
        cmds = ["units lj", "dimension 2", "boundary p p p", "atom_style atomic",
                "atom_modify map array", f"region box block 0 {L!r} 0 {L!r} -0.5 0.5",
                "create_box 2 box"]
        lmp.commands_list(cmds)
        x = np.zeros((m.N, 3))
        x[:, :2] = np.mod(m.pos, L)
        lmp.create_atoms(m.N, list(range(1, m.N + 1)), [int(s) + 1 for s in sp],
                         x.ravel().tolist())
        ratio, mass, zeta = (m._ratio.tolist(), m._mass.tolist(), m._zeta.tolist())
        cmds = [f"mass {s + 1} {mass[s] / ratio[s]!r}" for s in (0, 1)]
        if pair == "lepton":
            cmds.append(f"pair_style lepton {max(rc.values())!r}")
            for (i, j), c in rc.items():
                if i <= j:
                    sig = radii[i] + radii[j]
                    cmds.append(f'pair_coeff {i + 1} {j + 1} "{eps!r}*({sig!r}/r)^36" {c!r}')
        else:
            raise ValueError(pair)
        g0 = zeta[0] / ratio[0]
        cmds += [f"neighbor {skin!r} bin",
                 "neigh_modify every 1 delay 0 check " + ("no" if skin == 0 else "yes"),
                 "velocity all set 0.0 0.0 0.0",
                 "fix nve all nve",
                 f"fix fric all viscous {g0!r} scale 2 {(zeta[1] / ratio[1]) / g0!r}",
                 "group probe id 1",
                 f"fix pull probe addforce {float(m.F)!r} 0.0 0.0",
                 "fix 2d all enforce2d", f"timestep {dt!r}", "thermo 0",
                 "run 0 post no"]
        lmp.commands_list(cmds)

    def forces(self):
        return np.ctypeslib.as_array(self.lmp.gather_atoms("f", 1, 3)).reshape(-1, 3)[:, :2].copy()

    def positions(self):
        x = np.ctypeslib.as_array(self.lmp.gather_atoms("x", 1, 3)).reshape(-1, 3)[:, :2]
        im = np.ctypeslib.as_array(self.lmp.gather_atoms("image", 0, 3)).reshape(-1, 3)[:, :2]
        return x + self.L * im

    def run(self, n, pre=True):
        t = time.perf_counter()
        self.lmp.command(f"run {int(n)} pre {'yes' if pre else 'no'} post no")
        return time.perf_counter() - t

    def close(self):
        self.lmp.close()


def rd_method(N, dt):
    """The RD method of bench_particles' box for N (same case, same start)."""
    L = bench_particles.box_for(N)
    case = Case.from_dict({"method": "rd", "system": {"L": L, "phi": bench_particles.PHI},
                           "run": {"t_end": 1e9}})
    return case, build_method(case)[0]


def fig3_check(lammps, N, dt, steps):
    """Same forces at the start and the same trajectory over ``steps`` steps."""
    case, m = rd_method(N, dt)
    p = case.potential
    lm = LammpsRD(lammps, m, p.epsilon, p.cutoff, dt)
    f_ref = m.pair_force.copy()
    f_ref[0, 0] += m.F  # the probe force, as fix addforce adds it (bare, see LammpsRD)
    f_l = lm.forces()
    f_rel = float(np.max(np.abs(f_l - f_ref)) / np.max(np.abs(f_ref)))
    x0 = m.pos.copy()
    Stepper(m, TimeStep.fixed_step(dt)).run(steps=steps)
    lm.run(steps)
    xl = lm.positions()
    lm.close()
    # the integrators differ at O(dt^2) (exponential Verlet against velocity Verlet with
    # fix viscous at the half-step velocity): fpd_fv at dt/2 gives the scale
    _, m2 = rd_method(N, dt)
    Stepper(m2, TimeStep.fixed_step(dt / 2)).run(steps=2 * steps)
    lm2 = LammpsRD(lammps, m2.__class__(case, x0, m2.radius, m2.interactions), p.epsilon,
                   p.cutoff, dt / 2)
    lm2.run(2 * steps)
    dx_l2 = float(np.max(np.linalg.norm(lm2.positions() - m2.pos, axis=1)))
    lm2.close()
    disp = float(np.sqrt(np.mean(np.sum((m.pos - x0) ** 2, axis=1))))
    dx = float(np.max(np.linalg.norm(xl - m.pos, axis=1)))
    dx_half = float(np.max(np.linalg.norm(m2.pos - m.pos, axis=1)))
    return {"N": int(m.N), "L": int(m.L), "dt": dt, "steps": steps, "t": dt * steps,
            "force_max_rel_diff": f_rel, "rms_displacement": disp,
            "probe_displacement": float(m.pos[0, 0] - x0[0, 0]),
            "max_dx_lammps": dx, "max_dx_fpd_fv_dt_half": dx_half,
            "max_dx_lammps_at_dt_half": dx_l2}


def fig3(lammps, Ns, dt, seconds, repeats):
    rows = []
    for N in Ns:
        case, m = rd_method(N, dt)
        lm = LammpsRD(lammps, m, case.potential.epsilon, case.potential.cutoff, dt) \
            if not isinstance(lammps, str) else None
        ours, theirs = [], []
        n_l = None
        if lm is not None:
            w = lm.run(5)  # set up, first neighbour list
            n_l = max(5, int(seconds / max(w / 5, 1e-7)))
        for _ in range(repeats):
            b = bench_particles.bench(N, dt, seconds)
            ours.append(b["particle_steps_per_s"])
            if lm is not None:
                w = lm.run(n_l, pre=False)
                theirs.append(m.N * n_l / w)
                n_l = max(5, int(n_l * seconds / w))
        row = {"N": int(m.N), "L": int(m.L), "fpd_fv": spread(ours)}
        if lm is not None:
            lm.close()
            row["lammps"] = spread(theirs)
            row["ratio"] = spread([a / b for a, b in zip(ours, theirs)])
        rows.append(row)
        print(f"  fig 3 N = {row['N']}: fpd_fv {fmt(row['fpd_fv'])}"
              + (f", LAMMPS {fmt(row['lammps'])}, ratio {fmt(row['ratio'])}" if lm else ""),
              flush=True)
    N = np.array([r["N"] for r in rows], float)
    T = np.array([1.0 / r["fpd_fv"]["median"] * r["N"] for r in rows])
    big = N >= 1000
    out = {"rows": rows, "dt": dt, "phi": bench_particles.PHI,
           "exponent_N_ge_1000": float(np.polyfit(np.log(N[big]), np.log(T[big]), 1)[0])
           if big.sum() >= 2 else None}
    if lm is not None:
        TL = np.array([1.0 / r["lammps"]["median"] * r["N"] for r in rows])
        out["lammps_exponent_N_ge_1000"] = float(np.polyfit(np.log(N[big]), np.log(TL[big]), 1)[0]) \
            if big.sum() >= 2 else None
    return out


# -- figure 4 ----------------------------------------------------------------------
def memory_worker(L, phi, outdir):
    """In a fresh process: RSS after imports, then peak RSS of a short FPD run."""
    base = _vm_kib("VmHWM")
    case = fpd_case(L, phi, "implicit", t_end=0.2)  # dt_init 0.05: four steps
    with single_threaded_blas():
        r, s, wall = run_loop(case, outdir)
    print(json.dumps({"L": L, "phi": phi, "N": s["N"], "steps": s["steps"],
                      "rss_after_imports_MiB": base / 1024,
                      "peak_rss_MiB": _vm_kib("VmHWM") / 1024, "wall_s": wall}))


def _vm_kib(key):
    """VmHWM (peak RSS) or VmRSS of this process [KiB] from /proc (Linux).  Not
    getrusage's ru_maxrss, which keeps the parent's peak across fork + exec."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith(key + ":"):
                    return float(line.split()[1])
    except OSError:
        pass
    return float(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def fig4(Ls, phi, workdir):
    rows = []
    for L in Ls:
        cmd = [sys.executable, __file__, "--memory-worker", str(L), "--phi", str(phi),
               "--workdir", str(Path(workdir) / f"fig4_L{L}")]
        p = subprocess.run(cmd, capture_output=True, text=True, check=True)
        rows.append(json.loads(p.stdout.strip().splitlines()[-1]))
        print(f"  fig 4 L = {L}: peak RSS {rows[-1]['peak_rss_MiB']:.0f} MiB", flush=True)
    return rows


# -- figure 5 ----------------------------------------------------------------------
#: the threading layers compared: the default (OpenMP at libgomp's own wait policy:
#: a bounded spin, then sleep), OpenMP with idle threads sleeping at once (PASSIVE)
#: or spinning for ever (ACTIVE), and Numba's built-in workqueue
LAYERS = (("omp-default", {"NUMBA_THREADING_LAYER": "omp"}),
          # the default layer beside a competing process that keeps one core busy
          ("omp-default+load", {"NUMBA_THREADING_LAYER": "omp"}),
          ("omp-passive", {"NUMBA_THREADING_LAYER": "omp", "OMP_WAIT_POLICY": "PASSIVE"}),
          # a spin of 10 000 iterations (tens of microseconds) before sleeping
          ("omp-spin-1e4", {"NUMBA_THREADING_LAYER": "omp", "GOMP_SPINCOUNT": "10000"}),
          ("omp-active", {"NUMBA_THREADING_LAYER": "omp", "OMP_WAIT_POLICY": "ACTIVE"}),
          ("workqueue", {"NUMBA_THREADING_LAYER": "workqueue"}))


def threads_worker(L, phi, steps, repeats):
    """In a fresh process (its threading layer set by the environment): dense FPD
    steps with 1 and 2 threads, interleaved, from the same start; the CPU time an idle
    pool burns; and whether both thread counts gave the same bits."""
    import numba

    from fpd_fv import threads
    from fpd_fv.methods.fpd import FPD
    from fpd_fv.simulation import initial_state, interactions_for

    threads.set_threads(2, lattice=L)  # as a run of this L sets it up
    case = fpd_case(L, phi)
    pos, radius, _ = initial_state(case)
    runs = {n: FPD(case, pos.copy(), radius, interactions_for(case, radius)) for n in (1, 2)}
    dt = case.run.dt_max  # the dense default
    ramp = TimeStep(None, 0.05 * 1.1, dt, math.inf, math.inf, 1.1)
    for n, m in runs.items():  # compile, leave the overlapping start behind, ramp dt
        numba.set_num_threads(n)
        Stepper(m, ramp).run(steps=80)
    ms = {1: [], 2: []}
    split = {n: {"solve": [], "profile": []} for n in (1, 2)}
    for _ in range(repeats):
        for n, m in runs.items():
            numba.set_num_threads(n)
            tab = {}
            solve, update = m.solver.solve, m.prof.update
            m.solver.solve = bench_fluid.Timed(tab, "solve", solve)
            m.prof.update = bench_fluid.Timed(tab, "profile", update)
            r = Stepper(m, TimeStep.fixed_step(dt)).run(steps=steps)
            ms[n].append(1e3 * r.wall / steps)
            m.solver.solve, m.prof.update = solve, update
            for k in split[n]:
                split[n][k].append(1e3 * tab.get(k, 0.0) / steps)
    numba.set_num_threads(2)
    t0 = time.process_time()
    time.sleep(0.5)
    idle_cpu = time.process_time() - t0
    same = all(np.array_equal(a, b) for a, b in
               ((runs[1].pos, runs[2].pos), (runs[1].fluid.u, runs[2].fluid.u),
                (runs[1].fluid.p, runs[2].fluid.p)))
    speedup = [a / b for a, b in zip(ms[1], ms[2])]
    return {"L": L, "N": int(runs[1].N), "layer": numba.threading_layer(), "dt": dt,
            "ms_1": spread(ms[1]), "ms_2": spread(ms[2]), "speedup": spread(speedup),
            "split_ms": {n: {k: spread(v) for k, v in split[n].items()} for n in (1, 2)},
            "cg_iters": runs[1].solver.total_iters / max(runs[1].solver.n_solves, 1),
            "idle_cpu_s_per_s": idle_cpu / 0.5, "bit_identical": bool(same),
            "wait_policy": threads.wait_policy()}


def fig5(Ls, phi, steps, repeats, layers=None):
    import os

    rows = []
    for name, env in LAYERS:
        if layers and name not in layers:
            continue
        for L in Ls:
            e = {k: v for k, v in os.environ.items()
                 if k not in ("NUMBA_THREADING_LAYER", "OMP_WAIT_POLICY", "GOMP_SPINCOUNT",
                              "NUMBA_NUM_THREADS")}
            e.update(env)
            cmd = [sys.executable, __file__, "--threads-worker", str(L), "--phi", str(phi),
                   "--steps", str(steps), "--repeats", str(repeats)]
            hog = None
            if name.endswith("+load"):  # one busy process: the machine's other core
                hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
            try:
                p = subprocess.run(cmd, capture_output=True, text=True, env=e)
            finally:
                if hog is not None:
                    hog.kill()
                    hog.wait()
            if p.returncode != 0:
                rows.append({"layer_setting": name, "L": L,
                             "error": (p.stderr.strip().splitlines() or ["?"])[-1]})
                print(f"  fig 5 {name} L = {L}: failed: {rows[-1]['error']}", flush=True)
                continue
            x = json.loads(p.stdout.strip().splitlines()[-1])
            x["layer_setting"] = name
            rows.append(x)
            print(f"  fig 5 {name} L = {L}: 1 thread {fmt(x['ms_1'])} ms, 2 threads "
                  f"{fmt(x['ms_2'])} ms, speedup {fmt(x['speedup'])}, idle CPU "
                  f"{x['idle_cpu_s_per_s']:.2f} s/s, same bits {x['bit_identical']}",
                  flush=True)
    return rows


# -- figure 6 ----------------------------------------------------------------------
def fig6(Ls, repeats, seconds):
    """Dense FPD (phi = 0.65): the current default against the previous one, side by
    side from the same developed state (scripts/bench_dense.py)."""
    import bench_dense

    rows = []
    for L in Ls:
        rows.append(bench_dense.bench(L, 0.65, 2000.0, repeats, seconds))
        x = rows[-1]
        q = x["ratio_previous"]
        print(f"  fig 6 L = {L}: old {x['old']['sim_per_wall']:.3g}, previous "
              f"{x['previous']['sim_per_wall']:.3g}, new {x['new']['sim_per_wall']:.3g} sim t "
              f"/ wall s, new/previous {q['median']:.2f} [{q['min']:.2f}, {q['max']:.2f}]",
              flush=True)
    return rows


# -- figure 7 ----------------------------------------------------------------------
def fig7(Ls, repeats, steps):
    """Step cost with the probe velocity held (free and fixed y) over the force-driven
    step, from one developed force-mode state, interleaved."""
    from fpd_fv.config import Case
    from fpd_fv.methods import get_method
    from fpd_fv.simulation import interactions_for

    rows = []
    for method, L in [("fpd", L) for L in Ls] + [("rd", max(Ls))]:
        sys_ = {"L": L, "phi": 0.65, "seed": 1}
        force = Case.from_dict({"method": method, "system": sys_})
        m, rad, _ = build_method(force)
        pos = m.pos.copy()
        dt = 16.0 if method == "fpd" else 1.0
        Stepper(m, TimeStep.fixed_step(dt)).run(steps=40)
        state = {k: np.array(v) for k, v in m.state_dict().items()}
        V = max(float(m.vel[0, 0]), 1e-4)
        runs = {"force": m}
        for tr in ("free", "fixed"):
            c = Case.from_dict({"method": method, "system": sys_,
                                "drive": {"mode": "velocity", "V": V, "transverse": tr}})
            runs[f"velocity-{tr}"] = get_method(method)(c, pos, rad,
                                                        interactions_for(c, rad))
        times = {k: [] for k in runs}
        for _ in range(repeats):
            for k, r in runs.items():
                r.load_state_dict(dict(state))
                a = Stepper(r, TimeStep.fixed_step(dt)).run(steps=steps)
                times[k].append(a.wall / steps * 1e3)
        row = {"method": method, "L": L, "N": len(rad), "dt": dt, "V": V,
               "ms": {k: spread(v) for k, v in times.items()},
               "ratio": {k: spread([a / b for a, b in zip(times[k], times["force"])])
                         for k in runs if k != "force"}}
        rows.append(row)
        print(f"  fig 7 {method} L = {L}: force {row['ms']['force']['median']:.3g} ms, "
              + ", ".join(f"{k} x{q['median']:.2f}" for k, q in row["ratio"].items()),
              flush=True)
    return rows


# -- figure 8 ----------------------------------------------------------------------
@numba.njit(parallel=True, cache=True)
def _triad(a, b, c, s):
    """a = b + s c: the streaming kernel of a bandwidth measurement."""
    for i in numba.prange(a.size):
        a[i] = b[i] + s * c[i]


def ceiling_worker(L, repeats):
    """In a fresh process: the triad's bandwidth (GB/s) with 1 and 2 threads at a
    cache-resident and a memory-streaming size, and the viscous CG solve alone at
    lattice L with 1 and 2 threads, interleaved."""
    from fpd_fv import threads
    from fpd_fv.viscous_spectral import SpectralPreconditioner, pcg_spectral_flexible

    threads.set_threads(2, lattice=L)  # as a run of this L sets it up
    tri = {}
    for name, n in (("cache", 2 * 256 * 256), ("memory", 8_000_000)):
        a, b, c = np.zeros(n), np.ones(n), np.ones(n)
        gbs = {1: [], 2: []}
        for th in (1, 2):
            numba.set_num_threads(th)
            _triad(a, b, c, 0.5)
        for _ in range(4 * repeats):
            for th in (1, 2):
                numba.set_num_threads(th)
                t0 = time.perf_counter()
                for _ in range(10):
                    _triad(a, b, c, 0.5)
                gbs[th].append(3 * 8 * n * 10 / (time.perf_counter() - t0) / 1e9)
        tri[name] = {"MB": 3 * 8 * n / 1e6, "GBs_1": spread(gbs[1]), "GBs_2": spread(gbs[2]),
                     "ratio": spread([y / x for x, y in zip(gbs[1], gbs[2])]),
                     "best_ratio": max(gbs[2]) / max(gbs[1])}
    out = {"L": L, "wait_policy": threads.wait_policy(), "layer": numba.threading_layer(),
           "triad": tri}
    rng = np.random.default_rng(1)
    eta_c = 1.0 + 49.0 * rng.random((L, L))  # the dense contrast eta_p/eta_s = 50
    eta_n = 1.0 + 49.0 * rng.random((L, L))
    alpha, n2 = 1.0 / 64.0, 2 * L * L  # rho/dt at the dense dt
    b = rng.standard_normal(n2)
    prec = SpectralPreconditioner(L, precision="single")
    prec.set(alpha, 7.0)
    work = np.empty((5, n2))

    def solve():
        x = np.zeros(n2)
        t0 = time.perf_counter()
        pcg_spectral_flexible(eta_c, eta_n, alpha, b, x, 1e-30, 21, prec, work)
        return 1e3 * (time.perf_counter() - t0)

    ms = {1: [], 2: []}
    for th in (1, 2):
        numba.set_num_threads(th)
        solve()
    for _ in range(3 * repeats):
        for th in (1, 2):
            numba.set_num_threads(th)
            ms[th].append(solve())
    out["cg"] = {"iterations": 21, "MB_vectors": 6 * 8 * n2 / 1e6,
                 "ms_1": spread(ms[1]), "ms_2": spread(ms[2]),
                 "ratio": spread([x / y for x, y in zip(ms[1], ms[2])]),
                 "best_ratio": min(ms[1]) / min(ms[2]),
                 "spread_1": max(ms[1]) / min(ms[1])}
    return out


def fig8(Ls, repeats):
    rows = []
    for L in Ls:
        cmd = [sys.executable, __file__, "--ceiling-worker", str(L), "--repeats", str(repeats)]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            rows.append({"L": L, "error": (p.stderr.strip().splitlines() or ["?"])[-1]})
            print(f"  fig 8 L = {L}: failed: {rows[-1]['error']}", flush=True)
            continue
        x = json.loads(p.stdout.strip().splitlines()[-1])
        rows.append(x)
        t, c = x["triad"], x["cg"]
        print(f"  fig 8 L = {L}: triad 2/1 threads cache {fmt(t['cache']['ratio'])}, memory "
              f"{fmt(t['memory']['ratio'])}; CG 1 thread {fmt(c['ms_1'])} ms, 2 threads "
              f"{fmt(c['ms_2'])} ms, speedup {fmt(c['ratio'])}, best/best "
              f"{c['best_ratio']:.2f}, 1-thread max/min {c['spread_1']:.2f}", flush=True)
    return rows


# -- report ------------------------------------------------------------------------
def print_report(R):
    if "fig1" in R:
        f = R["fig1"]
        print(f"\n1. FPD time to answer, L = {f['L']}, Phi = {f['phi']}, F = {f['F']}, "
              f"t_sim = {f['t_sim']:g} ({f['mode']})")
        for k, s in f["schemes"].items():
            print(f"   {k:16s} steps {s['steps']:7d}  C_D = {_g(s['C_D'])} +- {_g(s['C_D_err'], 2)}"
                  + (f" ({100 * s['C_D_rel_diff']:+.2f} % of explicit, combined error "
                     f"{100 * s['C_D_rel_err_combined']:.2f} %)" if "C_D_rel_diff" in s else "")
                  + (f" trajectory max |dx|/travel {s['trajectory_max_dx_over_travel']:.2e}"
                     if "trajectory_max_dx_over_travel" in s else ""))
            print(f"   {'':16s} t/s whole run {s['sim_time_per_wall_s_whole_run']:.3g}, "
                  f"developed {fmt(f['sim_time_per_wall_s'][k])}"
                  + (f"; ratio to explicit {fmt(f['ratio'][k])}, whole run "
                     f"{f['ratio_whole_run'][k]:.3g}" if k in f["ratio"] else ""))
    if "fig2" in R:
        print("\n2. FPD step at Phi = 0.6, ms per step (median [min, max] over repeats)")
        print(f"{'L':>5} {'N':>5} {'ms/step':>20} " + " ".join(f"{k:>9}" for k in SPLIT)
              + f" {'CG its':>7} {'rebuilds':>8} {'FFT ms':>8} {'step/FFT':>18} {'python':>7}")
        for x in R["fig2"]:
            s = x["split_ms"]
            print(f"{x['L']:>5} {x['N']:>5} {fmt(x['step_ms']):>20} "
                  + " ".join(f"{s[k]['median']:>9.3f}" for k in SPLIT)
                  + f" {x['cg_iters']['median']:>7.1f} {x['rebuilds']:>3d}/{x['steps']:<4d}"
                  f" {x['fft_ms']['median']:>8.3f} {fmt(x['step_over_fft']):>18}"
                  f" {100 * x['python_share']['median']:>6.1f}%")
    if "fig3" in R:
        f = R["fig3"]
        c = f.get("check")
        print(f"\n3. RD particle-steps per second, Phi = {f['phi']}, dt = {f['dt']}, one core each")
        if isinstance(f.get("lammps"), str):
            print(f"   LAMMPS not run: {f['lammps']}")
        if c:
            print(f"   check (N = {c['N']}, {c['steps']} steps): forces max rel diff "
                  f"{c['force_max_rel_diff']:.1e}; positions max |dx| LAMMPS {c['max_dx_lammps']:.2e}"
                  f" (at dt/2: {c['max_dx_lammps_at_dt_half']:.2e}), fpd_fv dt against dt/2 "
                  f"{c['max_dx_fpd_fv_dt_half']:.2e} (rms displacement "
                  f"{c['rms_displacement']:.3g}, probe {c['probe_displacement']:.3g})")
        print(f"{'N':>7} {'L':>5} {'fpd_fv':>32} {'LAMMPS':>32} {'ratio':>22}")
        for r in f["rows"]:
            print(f"{r['N']:>7} {r['L']:>5} {fmt(r['fpd_fv']):>32} "
                  + (f"{fmt(r['lammps']):>32} {fmt(r['ratio']):>22}" if "lammps" in r else ""))
        print(f"   time per step ~ N^b for N >= 1000: fpd_fv b = {f['exponent_N_ge_1000']:.3f}"
              + (f", LAMMPS b = {f['lammps_exponent_N_ge_1000']:.3f}"
                 if f.get("lammps_exponent_N_ge_1000") is not None else ""))
    if "fig5" in R:
        print("\n5. Threads: dense FPD step (Phi = 0.6) with 1 and 2 threads, per "
              "threading layer")
        print(f"{'layer':>12} {'L':>5} {'1 thread ms':>22} {'2 threads ms':>22} "
              f"{'speedup':>20} {'idle CPU':>9} {'same bits':>9}")
        for x in R["fig5"]:
            if "error" in x:
                print(f"{x['layer_setting']:>12} {x['L']:>5}  failed: {x['error']}")
                continue
            print(f"{x['layer_setting']:>12} {x['L']:>5} {fmt(x['ms_1']):>22} "
                  f"{fmt(x['ms_2']):>22} {fmt(x['speedup']):>20} "
                  f"{x['idle_cpu_s_per_s']:>9.2f} {str(x['bit_identical']):>9}")
    if "fig6" in R:
        print("\nFigure 6: dense FPD (phi = 0.65, F = 0.5), the old default (standard "
              "correction, Jacobi-CG, dt_max = 1) and the previous one (exact profile, "
              "float64 FFT preconditioner) against the current one, one core")
        print("| L | N | old sim t/s | previous sim t/s | new sim t/s | new/previous | new/old "
              "| previous core-h per 1e6 tau | new core-h per 1e6 tau |")
        print("|---|---|---|---|---|---|---|---|---|")
        for x in R["fig6"]:
            o, p_, n = x["old"], x["previous"], x["new"]
            qp, qo = x["ratio_previous"], x["ratio_old"]
            print(f"| {x['L']} | {x['N']} | {o['sim_per_wall']:.3g} | "
                  f"{p_['sim_per_wall']:.3g} | {n['sim_per_wall']:.3g} "
                  f"| {qp['median']:.2f} [{qp['min']:.2f}, {qp['max']:.2f}] "
                  f"| {qo['median']:.1f} [{qo['min']:.1f}, {qo['max']:.1f}] | "
                  f"{p_['core_hours_1e6']:.2f} | {n['core_hours_1e6']:.2f} |")
    if "fig7" in R:
        print("\nFigure 7: prescribed probe velocity, step cost over the force-driven "
              "step (Phi = 0.65, same developed state)")
        print("| method | L | N | dt | force ms/step | velocity (free y) / force "
              "| velocity (fixed y) / force |")
        print("|---|---|---|---|---|---|---|")
        for x in R["fig7"]:
            q = x["ratio"]
            print(f"| {x['method']} | {x['L']} | {x['N']} | {x['dt']:g} | "
                  f"{fmt(x['ms']['force'])} | {fmt(q['velocity-free'])} | "
                  f"{fmt(q['velocity-fixed'])} |")
    if "fig8" in R:
        print("\n8. The ceiling for two threads: triad bandwidth (GB/s) and the viscous CG "
              "alone (21 iterations), 1 and 2 threads interleaved")
        print("| L | triad cache 1T | 2T/1T | triad memory 1T | 2T/1T | CG 1T ms | CG 2T ms "
              "| speedup | best/best | 1T max/min |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for x in R["fig8"]:
            if "error" in x:
                print(f"| {x['L']} | failed: {x['error']} |")
                continue
            t, c = x["triad"], x["cg"]
            print(f"| {x['L']} | {fmt(t['cache']['GBs_1'])} | {fmt(t['cache']['ratio'])} | "
                  f"{fmt(t['memory']['GBs_1'])} | {fmt(t['memory']['ratio'])} | "
                  f"{fmt(c['ms_1'])} | {fmt(c['ms_2'])} | {fmt(c['ratio'])} | "
                  f"{c['best_ratio']:.2f} | {c['spread_1']:.2f} |")
    if "fig4" in R:
        print("\n4. Peak RSS of an FPD run (fresh process, Phi = 0.6)")
        for x in R["fig4"]:
            print(f"   L = {x['L']:5d} N = {x['N']:5d}: peak {x['peak_rss_MiB']:.0f} MiB "
                  f"(after imports {x['rss_after_imports_MiB']:.0f} MiB)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs, fewer repeats")
    ap.add_argument("--json", default="bench.json", help="results file (default bench.json)")
    ap.add_argument("--only", default="1,2,3,4,5,6,7,8", help="figures to run, e.g. 1,3")
    ap.add_argument("--repeats", type=int, default=None, help="repeats per figure (3 / 5)")
    ap.add_argument("--t-answer", type=float, default=None,
                    help="simulated time of figure 1 (quick 20, full 600)")
    ap.add_argument("--workdir", default=None, help="where run outputs go (a temp dir)")
    ap.add_argument("--threads", type=int, default=1,
                    help="Numba threads of figures 1-4 (default 1: one core per code, "
                         "as the FFT unit and LAMMPS; figure 5 compares 1 and 2)")
    ap.add_argument("--memory-worker", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--phi", type=float, default=0.6, help=argparse.SUPPRESS)
    ap.add_argument("--threads-worker", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--ceiling-worker", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--fig5-L", type=int, nargs="+", default=None,
                    help="figure 5's box sizes (default 64 128 256 512; quick: to 256)")
    ap.add_argument("--layers", nargs="+", default=None, choices=[n for n, _ in LAYERS],
                    help="figure 5's threading layers (default: all)")
    ap.add_argument("--steps", type=int, default=10, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.memory_worker is not None:
        return memory_worker(a.memory_worker, a.phi, a.workdir)
    if a.threads_worker is not None:
        with single_threaded_blas():
            print(json.dumps(threads_worker(a.threads_worker, a.phi, a.steps,
                                            a.repeats or 3), default=float))
        return None
    if a.ceiling_worker is not None:
        with single_threaded_blas():
            print(json.dumps(ceiling_worker(a.ceiling_worker, a.repeats or 5), default=float))
        return None
    only = {int(x) for x in a.only.split(",")}
    from fpd_fv import threads

    threads.set_threads(a.threads)
    reps = a.repeats or (3 if a.quick else 5)
    tmp = tempfile.TemporaryDirectory(prefix="fpd_bench_") if a.workdir is None else None
    work = Path(a.workdir or tmp.name)
    R = {"quick": a.quick, "repeats": reps, "threads": {"numba": _numba_threads(),
                                                        "blas": 1, "fft_workers": 1}}
    with single_threaded_blas():
        if 1 in only:
            t_ans = a.t_answer or (20.0 if a.quick else 600.0)
            R["fig1"] = fig1(t_ans, reps, 1.0 if a.quick else 3.0, work, a.quick)
        if 2 in only:
            Ls = [64, 128, 256, 512]
            R["fig2"] = fig2(Ls, 0.6, 20.0 if a.quick else 100.0, 20 if a.quick else 60,
                             reps, work)
        if 3 in only:
            lammps = load_lammps()
            Ns = [100, 1000, 10000] + ([] if a.quick else [100000])
            if not a.quick:
                Ns = [100, 300, 1000, 3000, 10000, 30000, 100000]
            f3 = {}
            if not isinstance(lammps, str):
                f3["check"] = fig3_check(lammps, 1000, 0.1, 200)
            f3.update(fig3(lammps, Ns, 0.1, 0.5 if a.quick else 2.0, reps))
            if isinstance(lammps, str):
                f3["lammps"] = lammps
            R["fig3"] = f3
    if 4 in only:
        R["fig4"] = fig4([512, 1024], 0.6, work)
    if 6 in only:
        with single_threaded_blas():
            R["fig6"] = fig6([64, 128] if a.quick else [64, 128, 256], reps,
                             1.0 if a.quick else 3.0)
    if 7 in only:
        with single_threaded_blas():
            R["fig7"] = fig7([64, 128] if a.quick else [64, 128, 256], reps,
                             10 if a.quick else 30)
    if 8 in only:
        R["fig8"] = fig8(a.fig5_L or [512, 1024], reps)
    if 5 in only:
        Ls = a.fig5_L or [64, 128, 256] + ([] if a.quick else [512])
        R["fig5"] = fig5(Ls, 0.6, 5 if a.quick else 10, reps, a.layers)
    print_report(R)
    with open(a.json, "w", encoding="utf-8") as f:
        json.dump(R, f, indent=2, default=float)
    print(f"\nwrote {a.json}")
    if tmp is not None:
        tmp.cleanup()
    return R


def _numba_threads():
    import numba

    from fpd_fv import threads

    return {"num_threads": numba.get_num_threads(), **threads.info()}


if __name__ == "__main__":
    main()
