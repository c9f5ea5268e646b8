"""A run's developed state stepped over one window under other solver settings.

What it shows: from the newest checkpoint of a run (``CASE_DIR/output/checkpoint.npz``),
the probe's displacement and its displacement relative to the ring of hosts around it
(physics.md 5.13) over the same window ``[t_ckpt, t_ckpt + T]``, for the case's own
settings and for tighter ones (a smaller CG tolerance, the double-precision FFT
preconditioner, a smaller dt_max).  One developed state and one window: the
difference between settings is the scheme's, not the chaos of two separate runs.  Use
it when a run behaves unlike its neighbours (another box size, another Phi) to tell
a numerical effect from a physical one.

Settings (``--settings``; each a comma-separated list of ``section.key=value``
changes to the case, or one of the names below):

- ``case``: the case as it ran;
- ``rtol<r>``: ``solver.rtol = r`` (e.g. ``rtol1e-5``);
- ``double``: ``solver.fft_precision = "double"``;
- ``dt<d>``: ``run.dt_max = d`` (e.g. ``dt16``);
- ``tight``: rtol 1e-6, the double-precision preconditioner and dt_max = 16 together.

Usage::

    python scripts/solver_window.py CASE_DIR --T 10000 --settings case rtol1e-5 tight \\
        [--out FILE.csv]

The run's own files are only read (the checkpoint is copied into memory).  Cost: the
window at each setting; at L = 512 and dt_max = 64 about 0.25 s a step.
Output: one CSV row per setting (appended to ``--out``) and a Markdown table on stdout.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

from fpd_fv import checkpoint
from fpd_fv.config import Case
from fpd_fv.errors import CheckpointError
from fpd_fv.hosts import HostMotion
from fpd_fv.simulation import single_threaded_blas
from fpd_fv.start import build_method
from fpd_fv.threads import set_threads
from fpd_fv.timestep import Stepper, TimeStep

NAMED = {"case": {},
         "double": {"solver.fft_precision": "double"},
         "tight": {"solver.rtol": 1e-6, "solver.fft_precision": "double", "run.dt_max": 16.0}}


def changes_of(name: str) -> dict:
    """The case changes of a setting name (see the module docstring)."""
    if name in NAMED:
        return dict(NAMED[name])
    if name.startswith("rtol"):
        return {"solver.rtol": float(name[4:])}
    if name.startswith("dt") and name[2:].replace(".", "", 1).isdigit():
        return {"run.dt_max": float(name[2:])}
    out = {}
    for item in name.split(","):
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"solver_window: setting {name!r}: not a name "
                             f"({', '.join(NAMED)}, rtol<r>, dt<d>) nor key=value pairs")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def read_checkpoint(case_dir: Path, case: Case) -> tuple[dict, dict]:
    """(method state, loop state) of the run's newest usable checkpoint, validated
    against its own case.toml as a resume is (:func:`fpd_fv.checkpoint.load`, with
    its fall-back to the previous generation)."""
    try:
        _, st = checkpoint.load(case_dir / "output", case)
    except CheckpointError as exc:
        raise SystemExit(f"solver_window: {case_dir}: {exc}") from None
    m = {k[2:]: np.asarray(v) for k, v in st.items() if k.startswith("m.")}
    loop = {k[5:]: np.asarray(v) for k, v in st.items() if k.startswith("loop.")}
    return m, loop


def window(case: Case, state: dict, loop: dict, T: float) -> dict:
    """Step the case from ``state`` over T; the probe's and the ring's displacement."""
    m = build_method(case)[0]
    m.load_state_dict({k: v.copy() for k, v in state.items()})
    policy = TimeStep.of(case)
    dt0 = float(loop.get("dt", policy.dt_max))
    st = Stepper(m, policy, min(dt0, policy.dt_max))
    hosts = HostMotion(case.system.L, m.radius)
    t0, x0 = m.t, float(m.pos[0, 0])
    steps = iters = 0
    w0 = time.perf_counter()
    while m.t < (t0 + T) * (1 - 1e-12):
        hosts.before(m.pos)
        r = st.run(until=t0 + T, steps=1)
        hosts.after(m.pos)
        steps += r.steps
        iters += r.iters
    wall = time.perf_counter() - w0
    dx = float(m.pos[0, 0]) - x0
    return {"t0": t0, "T": T, "dx": dx, "ring_dx": hosts.ring_dx, "rel_dx": dx - hosts.ring_dx,
            "V": dx / T, "V_rel": (dx - hosts.ring_dx) / T, "steps": steps,
            "iters": round(iters / max(steps, 1), 2), "wall_s": round(wall, 1)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case_dir", type=Path, help="a run's case directory (case.toml, output/)")
    ap.add_argument("--T", type=float, required=True, help="window length [tau]")
    ap.add_argument("--settings", nargs="+", default=["case", "tight"])
    ap.add_argument("--out", type=Path, default=None, help="CSV file (appended to)")
    a = ap.parse_args(argv)
    set_threads(1)
    base = Case.from_toml(a.case_dir)
    state, loop = read_checkpoint(a.case_dir, base)
    rows = []
    with single_threaded_blas():
        for name in a.settings:
            case = base.replace(changes_of(name))
            r = {"case": a.case_dir.name, "L": base.system.L, "phi": base.system.phi,
                 "seed": base.system.seed, "setting": name,
                 "rtol": case.solver.rtol, "fft_precision": case.solver.fft_precision,
                 "dt_max": case.run.dt_max, **window(case, state, loop, a.T)}
            rows.append(r)
            print(f"  {name:10s} dx={r['dx']:.6f} rel_dx={r['rel_dx']:.6f} steps={r['steps']} "
                  f"iters={r['iters']} wall={r['wall_s']} s", file=sys.stderr, flush=True)
            if a.out is not None:
                exists = a.out.exists()
                with open(a.out, "a", newline="") as fh:
                    w = csv.DictWriter(fh, fieldnames=list(r))
                    if not exists:
                        w.writeheader()
                    w.writerow(r)
    ref = rows[0]
    print("| setting | rtol | FFT | dt_max | probe dx | relative dx | vs first | steps | CG its "
          "| wall s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        rel = r["rel_dx"] / ref["rel_dx"] - 1.0 if ref["rel_dx"] else float("nan")
        print(f"| {r['setting']} | {r['rtol']:g} | {r['fft_precision']} | {r['dt_max']:g} | "
              f"{r['dx']:.5f} | {r['rel_dx']:.5f} | {100 * rel:+.2f} % | {r['steps']} | "
              f"{r['iters']} | {r['wall_s']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
