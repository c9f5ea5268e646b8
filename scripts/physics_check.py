#!/usr/bin/env python
"""Physics check of the many-particle methods (docs/physics.md §6.5): C_D / C_D^(1) against
the area fraction for FPD and RD at L = 64, F = 0.5.

Each point is an ordinary case directory under WORKDIR (default ``physics_check/``),
run through the command line's code path, so interrupted points resume from their
checkpoints.  A point is extended (``[run] t_end`` raised, the run resumed) until the
probe has travelled at least ``--travel`` box lengths in the averaging window (after
the discarded start transient), or is stuck.  Expect FPD to rise much more steeply
than RD as phi grows (docs/physics.md §6.5).  Runtime: RD seconds a point, FPD minutes
(longest near jamming).  Run:

    python scripts/physics_check.py [--phi 0.3 0.5 ...] [--methods fpd rd] [--workdir DIR]
"""
from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from fpd_fv.cli import main as fpd_main

CASE = """# physics check point: {method}, phi = {phi}, L = {L}, F = {F}
method = "{method}"
[system]
L = {L}
phi = {phi}
seed = {seed}
[drive]
F = {F}
[run]
t_end = {t_end}
[output]
fields_every = 0.0
particles_every = 50.0
"""


def run_point(workdir, method, phi, L, F, seed, travel, t0, max_factor=20.0, t_max=3e5):
    d = Path(workdir) / f"{method}_phi{phi:g}_L{L}_F{F:g}_s{seed}"
    d.mkdir(parents=True, exist_ok=True)
    toml = d / "case.toml"
    if not toml.exists():
        toml.write_text(CASE.format(method=method, phi=phi, L=L, F=F, seed=seed, t_end=t0))
    for _ in range(8):
        rc = fpd_main([str(d)])
        summary_path = d / "output" / "summary.json"
        if rc != 0 and not summary_path.exists():
            return {"method": method, "phi": phi, "error": f"exit {rc}"}
        s = json.loads(summary_path.read_text())
        t_end = float(re.search(r"t_end = ([0-9.e+]+)", toml.read_text()).group(1))
        # a probe that looks stuck early may still be caught in the start transient:
        # it is reported stuck only when it still is at t_max
        if s["probe_travel"] >= travel and not s["stuck"] or t_end >= t_max:
            return s
        grow = 4.0 if s["stuck"] else min(max_factor, 1.15 * travel / max(s["probe_travel"], 1e-9))
        grow = min(grow, t_max / t_end)
        toml.write_text(re.sub(r"t_end = [0-9.e+]+", f"t_end = {t_end * grow:.1f}",
                               toml.read_text()))
    return s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--phi", type=float, nargs="+", default=[0.3, 0.5, 0.6, 0.65, 0.7])
    ap.add_argument("--methods", nargs="+", default=["rd", "fpd"])
    ap.add_argument("--L", type=int, default=64)
    ap.add_argument("--F", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--travel", type=float, default=2.0, help="box lengths in the window")
    ap.add_argument("--t0", type=float, default=3000.0, help="first t_end of each point")
    ap.add_argument("--t-max", type=float, default=3e5, help="longest t_end of a point")
    ap.add_argument("--workdir", default="physics_check")
    a = ap.parse_args(argv)
    rows = []
    for method in a.methods:
        for phi in a.phi:
            s = run_point(a.workdir, method, phi, a.L, a.F, a.seed, a.travel, a.t0,
                          t_max=a.t_max)
            rows.append(s)
            print(json.dumps({k: s.get(k) for k in ("method", "phi", "phi_requested", "N",
                                                    "C_D", "C_D_err", "C_D1", "C_D_ratio",
                                                    "probe_travel", "stuck", "steps",
                                                    "t_end", "wall_seconds",
                                                    "fluid_force_x_mean",
                                                    "solid_force_x_mean", "error")}),
                  flush=True)
    out = Path(a.workdir) / "physics_check.json"
    out.write_text(json.dumps(rows, indent=1, default=str))
    print(f"{'method':>6} {'phi':>6} {'N':>4} {'C_D':>10} {'err':>8} {'C_D/C_D1':>9} "
          f"{'travel/L':>8} {'steps':>7} {'wall s':>7}")
    for s in rows:
        if "error" in s:
            print(f"{s['method']:>6} {s['phi']:>6} failed: {s['error']}")
            continue
        cd = "stuck" if s["stuck"] else f"{s['C_D']:.4g}"
        err = "" if s["stuck"] else f"{s['C_D_err']:.2g}"
        ratio = "" if s["stuck"] or s.get("C_D_ratio") is None else f"{s['C_D_ratio']:.3g}"
        print(f"{s['method']:>6} {s['phi']:>6.3f} {s['N']:>4} {cd:>10} {err:>8} {ratio:>9} "
              f"{s['probe_travel']:>8.2f} {s['steps']:>7} {s['wall_seconds']:>7.0f}")


if __name__ == "__main__":
    main()
