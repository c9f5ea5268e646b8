"""Dense FPD throughput: the current default against the previous one, side by side.

What it shows: simulated time per wall second of dense FPD (Φ = 0.65, F = 0.5, probe A)
at L = 64, 128, 256 with

- ``old``: the previous default (standard incremental pressure correction, Jacobi-CG,
  dt_max = 1);
- ``new``: the current default (rotational correction, automatic solver, which is
  FFT-preconditioned CG at these steps, dt_max = ``config.DENSE_FPD_DT_MAX``);

both from the same developed state (the new default run from the random start to
``--t-dev``), both through the run loop's adaptive dt rule (growth 1.1 from dt = 1,
cfl 0.5, max_disp 0.1), on one thread with one-worker FFTs.  After a warm-up (compile,
and the ramp of dt to dt_max), interleaved repeats (old, new, old, new, ...) of at least
``--seconds`` of steps each; the figure is the median [min, max] of the per-repeat
ratios new/old, and the one-core cost of 1e6 simulated time units of each.

Usage::

    python scripts/bench_dense.py [--L 64 128 256] [--repeats 5] [--seconds 3]
    python scripts/bench_dense.py --solvers [--L 64 128 256] [--steps 20]

``--solvers``: ms per step and CG iterations of each viscous solver (Jacobi, FFT, AMG)
at dt = 1, 4, 16 from one developed state: where each solver wins.

Cost: about 2 min at the defaults (L = 256 dominates).  Prints a Markdown table and
writes ``bench_dense.json``.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from fpd_fv import config
from fpd_fv.config import Case
from fpd_fv.methods import get_method
from fpd_fv.simulation import initial_state, interactions_for, single_threaded_blas
from fpd_fv.threads import set_threads
from fpd_fv.timestep import TimeStep
SCHEMES = {
    "old": ({"method": {"solver": "jacobi"}, "solver": {"projection": "standard"},
             "run": {"dt_max": 1.0}}),
    "new": {},
}


def build(L, phi, scheme, seed=1):
    d = {"system": {"L": L, "phi": phi, "seed": seed}, "drive": {"F": 0.5}}
    for k, v in SCHEMES[scheme].items():
        d[k] = dict(v)
    case = Case.from_dict(d)
    pos, radius, _ = initial_state(case)
    return case, get_method("fpd")(case, pos, radius, interactions_for(case, radius))


class Stepper:
    """A model and its adaptive dt (the run loop's rule) across calls."""

    def __init__(self, case, m, dt):
        self.m, self.policy, self.dt = m, TimeStep.of(case), dt

    def run(self, seconds=None, steps=None):
        """Step for at least ``seconds`` of wall time (or ``steps``); return (sim, wall)."""
        m = self.m
        t0, s0, n = time.perf_counter(), m.t, 0
        while True:
            h, self.dt = self.policy.choose(self.dt, m, m.t)
            m.step(h)
            n += 1
            wall = time.perf_counter() - t0
            if (steps is not None and n >= steps) or (seconds is not None and wall >= seconds):
                return m.t - s0, wall


def bench(L, phi, t_dev, repeats, seconds):
    case_new, dev = build(L, phi, "new")
    s = Stepper(case_new, dev, 0.05)
    while dev.t < t_dev:
        s.run(steps=1)
    state = {k: np.array(v, copy=True) for k, v in dev.state_dict().items()}
    steppers = {}
    for name in SCHEMES:
        case, m = build(L, phi, name)
        m.load_state_dict({k: v.copy() for k, v in state.items()})
        st = Stepper(case, m, 1.0)
        st.run(steps=40)  # compile, ramp dt to dt_max, fill the solver's warm start
        steppers[name] = st
    rate = {k: [] for k in SCHEMES}
    for _ in range(repeats):
        for name, st in steppers.items():
            sim, wall = st.run(seconds=seconds)
            rate[name].append(sim / wall)
    ratio = np.array(rate["new"]) / np.array(rate["old"])
    out = {"L": L, "phi": phi, "N": dev.N, "t_dev": t_dev,
           "dt_max": {k: st.policy.dt_max for k, st in steppers.items()}}
    for name in SCHEMES:
        r = np.array(rate[name])
        out[name] = {"sim_per_wall": float(np.median(r)), "min": float(r.min()),
                     "max": float(r.max()),
                     "core_hours_1e6": float(1e6 / np.median(r) / 3600.0)}
    out["ratio"] = {"median": float(np.median(ratio)), "min": float(ratio.min()),
                    "max": float(ratio.max())}
    return out


def solvers(L, phi, t_dev, steps, dts=(1.0, 4.0, 16.0), kinds=("jacobi", "fft", "amg")):
    """ms per dense step and CG iterations of each viscous solver at fixed dt, from the
    same developed state (rotational correction); after a ramp to dt and ``steps`` // 2
    untimed steps (warm starts, AMG's first build)."""
    case_new, dev = build(L, phi, "new")
    s = Stepper(case_new, dev, 0.05)
    while dev.t < t_dev:
        s.run(steps=1)
    state = {k: np.array(v, copy=True) for k, v in dev.state_dict().items()}
    rows = []
    for dt in dts:
        for kind in kinds:
            d = {"system": {"L": L, "phi": phi, "seed": 1}, "method": {"solver": kind}}
            case = Case.from_dict(d)
            pos, radius, _ = initial_state(case)
            m = get_method("fpd")(case, pos, radius, interactions_for(case, radius))
            m.load_state_dict({k: v.copy() for k, v in state.items()})
            h = 1.0
            while h < dt:
                h = min(dt, 1.1 * h)
                m.step(h)
            for _ in range(steps // 2):
                m.step(dt)
            it, t0 = 0, time.perf_counter()
            for _ in range(steps):
                it += m.step(dt).solver_iters
            ms = 1e3 * (time.perf_counter() - t0) / steps
            rows.append({"L": L, "dt": dt, "solver": kind, "ms_per_step": round(ms, 2),
                         "iters": round(it / steps, 1)})
            print(json.dumps(rows[-1]), flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--L", type=int, nargs="+", default=[64, 128, 256])
    ap.add_argument("--phi", type=float, default=0.65)
    ap.add_argument("--t-dev", type=float, default=2000.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--json", default="bench_dense.json")
    ap.add_argument("--solvers", action="store_true",
                    help="instead: ms per step of each viscous solver at dt = 1, 4, 16")
    ap.add_argument("--steps", type=int, default=20, help="timed steps (--solvers)")
    a = ap.parse_args(argv)
    set_threads(1)
    res = []
    if a.solvers:
        with single_threaded_blas():
            for L in a.L:
                res += solvers(L, a.phi, a.t_dev, a.steps)
        print("| L | dt | solver | ms/step | CG its |\n|---|---|---|---|---|")
        for r in res:
            print(f"| {r['L']} | {r['dt']:g} | {r['solver']} | {r['ms_per_step']} | "
                  f"{r['iters']} |")
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=1)
        return
    with single_threaded_blas():
        for L in a.L:
            res.append(bench(L, a.phi, a.t_dev, a.repeats, a.seconds))
            print(json.dumps(res[-1]), flush=True)
    print(f"\nDense FPD, Φ = {a.phi}, F = 0.5, one core (new dt_max = "
          f"{config.DENSE_FPD_DT_MAX:g}); median [min, max] of {a.repeats} repeats\n")
    print("| L | N | old: sim t / wall s | new: sim t / wall s | new/old | "
          "old: core-h per 1e6 | new: core-h per 1e6 |")
    print("|---|---|---|---|---|---|---|")
    for r in res:
        o, n, q = r["old"], r["new"], r["ratio"]
        print(f"| {r['L']} | {r['N']} | {o['sim_per_wall']:.3g} | {n['sim_per_wall']:.3g} | "
              f"{q['median']:.1f} [{q['min']:.1f}, {q['max']:.1f}] | "
              f"{o['core_hours_1e6']:.2f} | {n['core_hours_1e6']:.2f} |")
    with open(a.json, "w") as fh:
        json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
