"""Quality flags of a finished run: what makes its C_D less than trustworthy.

:func:`quality_flags` reads a run's summary (the dict of summary.json) and returns
``{flag: one line}`` for each of (docs/physics.md §5.1, §4.2):

``steady_drift``
    |V(second half) / V(first half) - 1| of the averaging window above
    :data:`MAX_DRIFT`: the probe was not in a steady state; run longer.
``short_travel``
    a moving probe among hosts covered less than :data:`MIN_TRAVEL_L` box lengths in
    the window; the average needs several (a lone probe in its steady flow needs no
    travel: it has no packing to sample).
``error_lower_bound``
    with hosts, the window is shorter than 50 integrated autocorrelation times
    tau_int h (100 V_corr_time)
    (``error_reliable`` false): C_D_err underestimates the error (a lone athermal probe
    has no fluctuations to sample: its steady state is judged by ``steady_drift``).
``few_packings``
    a single run of a method whose spec measured it (``MethodSpec.few_packings``: RD
    at L <= 128 and Phi >= 0.5):
    its few hosts keep long-lived arrangements, and the seed-to-seed scatter measured
    there is 2-4 times a run's own error (docs/results_notebook.md, "Single runs at L = 64
    understate their error"): quote the mean of at least :data:`SEEDS` seeds.
``too_few_records``
    the run ended with fewer probe records than a drag needs (a run shorter than a few
    steps, or ``probe_every`` larger than the run): no C_D; run longer.
``too_few_periods``
    an oscillatory drive whose window after the transient holds fewer than two whole
    periods, or fewer than 16 probe records a period: no complex drag; run longer.
``extrapolated_friction``
    the single-particle drag C_D^(1) (the RD friction, or the C_D/C_D^(1) reference)
    came from the Hasimoto-Sangani-Acrivos extrapolation with a fit residual above
    :data:`MAX_FIT_RESIDUAL` percent, or for a box smaller than every computed size
    (whatever the residual: the dilute-array law fails there), not from a computed
    table entry.

The run loop stores them in summary.json (``quality_flags``) and the command line
prints them as warnings at the end of the run.  Imports nothing of the package but
the methods' light specs.
"""
from __future__ import annotations

import math
import re

__all__ = ["quality_flags", "MAX_DRIFT", "MIN_TRAVEL_L", "MAX_FIT_RESIDUAL", "SEEDS",
           "BELOW_COMPUTED"]

MAX_DRIFT = 0.1
MIN_TRAVEL_L = 1.0
MAX_FIT_RESIDUAL = 2.0  # percent
#: seeds the docs recommend for dense work at L <= 128 (docs/results_notebook.md)
SEEDS = 3

def _few_packings(method):
    """(L_max, phi_min) of the method's few_packings flag, or None."""
    from .methods import find_spec

    spec = find_spec(method)
    return None if spec is None else spec.few_packings


#: what a drag source line says when it was extrapolated to a box smaller than every
#: computed size (:func:`fpd_fv.friction.friction` writes it): there the dilute-array
#: law fails, and the flag ``extrapolated_friction`` is raised whatever the residual
BELOW_COMPUTED = "below the smallest computed size"

_RESIDUAL = re.compile(r"residual\s+([0-9.eE+-]+)\s*%")


def _num(v):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _sources(summary):
    src = summary.get("C_D1_source")
    if isinstance(src, str):
        yield "C_D1", src
    zs = summary.get("zeta_source")
    if isinstance(zs, dict):
        for sp, s in sorted(zs.items()):
            if isinstance(s, str):
                yield f"zeta_{sp}", s


def quality_flags(summary: dict) -> dict:
    """``{flag: why}`` for a run's summary (empty: nothing to warn about)."""
    flags = {}
    rule = summary.get("transient_rule")
    if isinstance(rule, str) and rule.startswith("too few probe records"):
        flags["too_few_records"] = (f"{rule}: no C_D; raise [run] t_end (or lower "
                                    f"[output] probe_every)")
    if flags:  # nothing was averaged: the other flags would only repeat it
        return flags
    stuck = bool(summary.get("stuck"))
    drift = _num(summary.get("steady_drift"))
    if not stuck and drift is not None and abs(drift) > MAX_DRIFT:
        what = ("drive force" if summary.get("V") is not None else "probe velocity")
        flags["steady_drift"] = (f"the {what} changed by {100 * drift:+.0f} % between "
                                 f"the halves of the averaging window (limit "
                                 f"{100 * MAX_DRIFT:.0f} %): not steady, raise [run] t_end")
    travel = _num(summary.get("probe_travel"))
    hosts = (_num(summary.get("N")) or 1) > 1
    if not stuck and hosts and travel is not None and travel < MIN_TRAVEL_L:
        flags["short_travel"] = (f"the probe travelled {travel:.2g} L in the averaging "
                                 f"window; a trustworthy average needs several L (at "
                                 f"least {MIN_TRAVEL_L:g}): raise [run] t_end")
    if hosts and summary.get("C_D") is not None and summary.get("error_reliable") is False:
        flags["error_lower_bound"] = ("the averaging window is shorter than 50 integrated "
                                      "autocorrelation times (100 V_corr_time): C_D_err "
                                      "is a lower bound; raise [run] t_end or average "
                                      "seeds")
    L, phi = _num(summary.get("L")), _num(summary.get("phi"))
    if summary.get("drive_mode") == "oscillatory" and summary.get("C_D_real") is None:
        flags["too_few_periods"] = ("no complex drag: the window after the transient "
                                    "holds fewer than 2 whole periods of the drive, or "
                                    "fewer than 16 records a period; raise [run] t_end "
                                    "or lower [output] probe_every")
    few = _few_packings(summary.get("method"))
    if (few is not None and summary.get("C_D") is not None
            and L is not None and phi is not None and L <= few[0] and phi >= few[1]):
        flags["few_packings"] = (f"a single {str(summary['method']).upper()} run at "
                                 f"L = {L:g}, phi = {phi:.2f} "
                                 f"understates the seed-to-seed scatter (2-4 times its "
                                 f"error measured at L = 64): quote the mean of at "
                                 f"least {SEEDS} seeds")
    for what, src in _sources(summary):
        if not src.startswith("extrapolated"):
            continue
        m = _RESIDUAL.search(src)
        res = _num(m.group(1)) if m else None
        if res is None or res > MAX_FIT_RESIDUAL or BELOW_COMPUTED in src:
            flags.setdefault("extrapolated_friction", []).append(
                f"{what} {src}")
    if "extrapolated_friction" in flags:
        flags["extrapolated_friction"] = ("single-particle drag taken from an "
                                          "extrapolation with a large fit residual or "
                                          "below the computed sizes: "
                                          + "; ".join(flags["extrapolated_friction"])
                                          + " (run `fpd_fv calibrate` at this L)")
    return flags
