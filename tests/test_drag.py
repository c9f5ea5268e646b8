"""Single-particle drag against Hasimoto / Sangani-Acrivos (docs/physics.md §6.1)."""
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from fpd_fv.config import Case
from fpd_fv.simulation import run_case

LAMBDA = 1.3105


def hasimoto(L, a):
    """Drag per length / (eta U) of a square array of cylinders, radius a, period L."""
    c = math.pi * a * a / L ** 2
    return 4 * math.pi / (math.log(L / a) - LAMBDA + c - 0.887 * c ** 2 + 2.038 * c ** 3)


def stokes_drag(tmp_path, L, probe, F=5e-4, t_end=30000.0):
    """Steady Stokes drag of a lone probe: tiny F, huge dt (the steady Stokes limit)."""
    c = Case.from_dict({"method": "fpd", "system": {"L": L, "probe": probe},
                        "drive": {"F": F},
                        "run": {"t_end": t_end, "dt_init": 50.0, "dt_max": 2000.0,
                                "transient": 0.5, "stuck_travel": 0.0}})
    out = tmp_path / f"{L}{probe}{F}"
    out.mkdir()
    return run_case(c, out)


def fit_radius(Ls, C, a):
    """One effective hydrodynamic radius a_h fitted to C(L) (relative least squares)."""
    res = minimize_scalar(lambda ah: sum((hasimoto(L, ah) / c - 1) ** 2 for L, c in zip(Ls, C)),
                          bounds=(0.5 * a, 2.0 * a), method="bounded")
    return res.x


def check_hasimoto(tmp_path, Ls, probe):
    runs = [stokes_drag(tmp_path, L, probe) for L in Ls]
    a = runs[0]["a_probe"]
    # the law is for the total force exerted on the fluid, F, over the probe velocity;
    # physics.md §5.1's C_D = F_eff / V is this times Omega'/Omega (an L-independent factor)
    C = [r["C_D_hydro"] for r in runs]
    for r in runs:
        assert r["C_D"] == pytest.approx(r["C_D_hydro"] * r["Omega2_probe"] / r["Omega_probe"],
                                         rel=1e-12)
        assert abs(r["steady_drift"]) < 1e-3
    ah = fit_radius(Ls, C, a)
    dev = [hasimoto(L, ah) / c - 1 for L, c in zip(Ls, C)]
    assert max(abs(d) for d in dev) < 0.02, (ah / a, dev)
    # a diffuse, finitely viscous edge makes the particle look bigger, by ~1.5 xi
    assert 1.0 < ah / a < 1.35
    return ah, dev


@pytest.mark.parametrize("probe", ["A", "B"])
def test_single_particle_follows_hasimoto_law(tmp_path, probe):
    check_hasimoto(tmp_path, [64, 128], probe)


def test_stokes_regime_inertia_negligible(tmp_path):
    # the drag does not change when F (and with it the Reynolds number) grows 4x
    # from the F used for the Hasimoto checks: inertia is negligible there
    a = stokes_drag(tmp_path, 64, "A", F=5e-4)
    b = stokes_drag(tmp_path, 64, "A", F=2e-3)
    assert a["C_D"] == pytest.approx(b["C_D"], rel=1e-3)


def test_halving_default_dt_changes_drag_little(tmp_path):
    def run(**r):
        c = Case.from_dict({"method": "fpd", "system": {"L": 64}, "drive": {"F": 0.5},
                            "run": {"t_end": 1500.0, **r}})
        out = tmp_path / str(len(list(tmp_path.iterdir())))
        out.mkdir()
        return run_case(c, out)

    ref = run()
    half = run(dt_max=ref["dt_max"] / 2, max_disp=0.05)
    assert half["dt_max"] == pytest.approx(ref["dt_max"] / 2)
    assert half["C_D"] == pytest.approx(ref["C_D"], rel=0.005)


@pytest.mark.slow
@pytest.mark.parametrize("probe", ["A", "B"])
def test_single_particle_follows_hasimoto_law_to_L256(tmp_path, probe):
    check_hasimoto(tmp_path, [64, 128, 256], probe)


@pytest.mark.slow
def test_default_scheme_matches_explicit_steady_drag(tmp_path):
    def run(scheme):
        c = Case.from_dict({"method": {"name": "fpd", "scheme": scheme},
                            "system": {"L": 64}, "drive": {"F": 0.5}, "run": {"t_end": 1500.0}})
        out = tmp_path / scheme
        out.mkdir()
        return run_case(c, out)

    assert run("implicit")["C_D"] == pytest.approx(run("explicit")["C_D"], rel=0.01)


# Sangani & Acrivos (1982), square arrays of cylinders: F / (eta U) per length
SANGANI_ACRIVOS = {0.05: 15.56, 0.10: 24.83, 0.20: 51.53, 0.30: 102.9, 0.40: 217.9, 0.50: 532.6}


def sharp_limit_drag(tmp_path, c, L, eta_p):
    """Stokes drag F/V of one particle of area fraction c in a box L (radius from c)."""
    a = L * math.sqrt(c / math.pi)
    case = Case.from_dict({"method": "fpd", "system": {"L": L, "a_A": a},
                           "fluid": {"eta_p": eta_p}, "drive": {"F": 5e-4},
                           "run": {"t_end": max(12 * L * L / (4 * math.pi ** 2), 6e4), "dt_init": 50.0,
                                   "dt_max": 2000.0, "transient": 0.6, "stuck_travel": 0.0}})
    out = tmp_path / f"sharp_{c}_{L}"
    out.mkdir()
    s = run_case(case, out)
    assert abs(s["steady_drift"]) < 1e-3
    return a, s["C_D_hydro"]


@pytest.mark.slow
@pytest.mark.parametrize("c,Ls", [(0.05, (71, 143, 285)), (0.2, (36, 71, 143))])
def test_sharp_interface_limit_approaches_sangani_acrivos(tmp_path, c, Ls):
    # a / xi = 9, 18, 36 at the same area fraction (eta_p / eta_s = 50): the diffuse
    # particle tends to the rigid cylinder of the exact result, with an error of
    # first order in xi / a (the edge adds ~1.5 xi to the hydrodynamic radius).
    # Raising eta_p at fixed a moves the effective edge outwards (by ~xi/2 ln eta_p)
    # and so increases the error; the limit needs a / xi to grow faster than ln eta_p.
    errs = []
    for L in Ls:
        a, C = sharp_limit_drag(tmp_path, c, L, 50.0)
        errs.append(C / SANGANI_ACRIVOS[c] - 1)
    print("relative errors", c, errs)
    assert all(e > 0 for e in errs)  # the diffuse edge makes the particle look bigger
    assert errs[1] < 0.6 * errs[0] and errs[2] < 0.6 * errs[1]
    assert errs[2] < 0.12
