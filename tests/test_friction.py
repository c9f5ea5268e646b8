"""The single-particle drag table (docs/physics.md §4.2, §6.1; fpd_fv.friction): lookup,
extrapolation with the Hasimoto-Sangani-Acrivos law, and the reference drag of a run."""
import copy

import pytest

from fpd_fv import friction as fr
from fpd_fv.calibration import calibration_case, entry_from_summary
from fpd_fv.profile import shape_factors

PROVENANCE_KEYS = {"fpd_fv", "commit", "scheme", "dt_policy", "t_end", "transient",
                   "steps", "date", "steady_drift"}


def fake_summary(L, probe="A", C_D=20.0):
    """A lone-particle FPD run_case summary, as the calibration runs write it."""
    case = calibration_case(L, probe)
    a = case.a_probe
    om, om2 = shape_factors(a, 1.0)
    F_eff = om2 / om * 0.5
    return {"method": "fpd", "scheme": "implicit", "version": "0.test", "L": L, "N": 1,
            "F": 0.5, "F_eff": F_eff, "a_probe": a, "steps": 123, "t_end": case.run.t_end,
            "dt_min": 0.05, "dt_max": 4.0, "C_D": C_D, "C_D_err": 0.01,
            "V_mean": F_eff / C_D, "steady_drift": 1e-4, "case": case.to_dict(),
            "date": "2026-01-01T00:00:00+00:00", "commit": "abc1234"}


def synthetic_table(a_h, Ls, radius=8.96, species="A", beta=0.0):
    om, om2 = shape_factors(radius, 1.0)
    entries = []
    for L in Ls:
        e = entry_from_summary(fake_summary(L, species))
        e["C_D1"] = fr.inertial_drag(L, a_h, beta) * om2 / om
        entries.append(e)
    return fr.merge({"entries": []}, entries)


def test_shipped_table_is_valid():
    table = fr.load_table()
    assert {(e["L"], e["species"]) for e in table["entries"]} >= {(64, "A"), (64, "B")}
    for e in table["entries"]:
        assert set(e["provenance"]) >= PROVENANCE_KEYS
        assert e["F"] == 0.5 and e["C_D1"] > 0 and 0 < e["C_D1_err"] < 0.01 * e["C_D1"]
        assert abs(e["provenance"]["steady_drift"]) < 0.01
        assert e["radius"] == (8.96 if e["species"] == "A" else 6.4)


def test_exact_lookup():
    table = synthetic_table(10.0, [64, 128])
    table["entries"][0]["C_D1"] = 17.25  # L = 64 (sorted by L within a radius)
    assert fr.friction(64, 8.96, table=table) == (17.25, "computed")
    shipped = fr.load_table()
    e = next(e for e in shipped["entries"] if e["L"] == 64 and e["species"] == "B")
    assert fr.friction(64, 6.4) == (e["C_D1"], "computed")


def test_inertial_law_solves_its_equation_and_reduces_to_stokes():
    import math

    a_h, beta, F = 10.3, 0.012, 0.5
    for L in (64, 256, 1024):
        C = fr.inertial_drag(L, a_h, beta, F)
        c = math.pi * a_h ** 2 / L ** 2
        D0 = math.log(L / a_h) - 1.3105 + c - 0.887 * c * c + 2.038 * c ** 3
        assert C * (D0 - math.log1p(beta * F * L / C)) == pytest.approx(4 * math.pi, rel=1e-12)
        assert C > fr.hasimoto_drag(L, a_h)  # inertia adds drag
    assert fr.inertial_drag(512, a_h, 0.0) == fr.hasimoto_drag(512, a_h)


@pytest.mark.parametrize("beta", [0.0, 0.0114])
def test_extrapolation_reproduces_the_law(beta):
    a_h = 10.3
    table = synthetic_table(a_h, [64, 128, 256], beta=beta)
    om, om2 = shape_factors(8.96, 1.0)
    for L in (96, 512, 1024):
        zeta, info = fr.friction(L, 8.96, table=table)
        assert zeta == pytest.approx(fr.inertial_drag(L, a_h, beta) * om2 / om, rel=1e-6)
        assert info.startswith("extrapolated (inertial law fitted to L = 64, 128, 256; "
                               "a_h = 10.3000")
    # one or two sizes fix a_h of the Stokes law only
    zeta, info = fr.friction(512, 8.96, table=synthetic_table(a_h, [128]))
    assert zeta == pytest.approx(fr.hasimoto_drag(512, a_h) * om2 / om, rel=1e-6)
    assert "Stokes law fitted to L = 128;" in info


def test_shipped_table_extrapolates_with_the_inertial_law():
    """The computed C_D^(1)(L) at F = 0.5 bend away from the Stokes law (inertia).  The
    inertial law fitted to L = 64, 128, 256 predicted the later computed L = 512 value
    within the 6 % that docs/physics.md §4.2 gave as the uncertainty of that
    extrapolation (measured: -3.3 % A, -2.3 % B), where the Stokes law fitted to the same
    sizes is 17 % low; fitted to all four sizes the inertial law stays within 2 % of
    each, and it is what L = 1024 is extrapolated with."""
    table = fr.load_table()
    for radius in (8.96, 6.4):
        om, om2 = shape_factors(radius, 1.0)
        mine = sorted((e for e in table["entries"] if e["radius"] == radius),
                      key=lambda e: e["L"])
        Ls = [e["L"] for e in mine]
        assert Ls == [64, 128, 256, 512]
        C = [e["C_D1"] * om / om2 for e in mine]
        # out of sample: fit the first three sizes, predict the fourth
        a3, b3 = fr.fit_inertial_law(Ls[:3], C[:3], radius)
        a_s = fr.fit_hydrodynamic_radius(Ls[:3], C[:3], radius)
        assert abs(fr.inertial_drag(512, a3, b3) / C[3] - 1) < 0.06
        assert fr.hasimoto_drag(512, a_s) / C[3] - 1 < -0.12
        # all four sizes: the law the table extrapolates with
        a_h, beta = fr.fit_inertial_law(Ls, C, radius)
        inertial = max(abs(fr.inertial_drag(x, a_h, beta) / c - 1) for x, c in zip(Ls, C))
        assert inertial < 0.02 and beta > 0
        assert fr.friction(512, radius) == (mine[-1]["C_D1"], "computed")
        zeta, info = fr.friction(1024, radius)
        assert zeta == pytest.approx(fr.inertial_drag(1024, a_h, beta) * om2 / om, rel=1e-9)
        assert zeta < mine[-1]["C_D1"]
        assert "inertial law" in info and "64, 128, 256, 512" in info and "residual" in info


def test_lookup_refuses_other_radius_or_fluid():
    table = synthetic_table(10.0, [64])
    with pytest.raises(LookupError, match="radius 7"):
        fr.friction(64, 7.0, table=table)
    with pytest.raises(LookupError, match="eta_p=20"):
        fr.friction(64, 8.96, table=table, eta_p=20.0)


def test_fpd_summary_reference_for_unknown_radius():
    """An FPD run's C_D1 is the table value for its probe, or None (with the reason)
    where the table has nothing for its radius; its summary entries carry both."""
    from fpd_fv.methods.fpd import FPD

    case = calibration_case(64, "A")
    table = fr.DragTable()
    C1 = fr.friction(64, 8.96)[0]
    assert table.probe_drag(case) == (C1, "computed")
    f = FPD(case, [[32.0, 32.0]], [8.96], table=table).summary_entries(40.0, {})
    assert {k: f[k] for k in ("C_D1", "C_D1_source", "C_D_ratio")} == \
        {"C_D1": C1, "C_D1_source": "computed", "C_D_ratio": 40.0 / C1}
    d = copy.deepcopy(case.to_dict())
    d["system"]["a_A"] = 7.5
    other = type(case).from_dict(d)
    f = FPD(other, [[32.0, 32.0]], [7.5], table=table).summary_entries(40.0, {})
    assert f["C_D1"] is None and f["C_D_ratio"] is None
    assert f["C_D1_source"].startswith("unavailable: no single-particle calibration")


# ------------------------------------------------------------------ Stokes limit

def test_stokes_limit_uses_the_measured_value_and_the_hasimoto_law_elsewhere():
    from fpd_fv.friction import friction, load_stokes_table, stokes_drag

    entries = load_stokes_table()["entries"]
    assert {e["L"] for e in entries} >= {64, 128, 256, 512}
    assert all(e["Re_L"] < 0.1 for e in entries)  # Stokes flow
    v, src = stokes_drag(128, 8.96)
    assert src.startswith("computed") and v == [e for e in entries if e["L"] == 128][0]["C_D1"]
    # inertia raises the F = 0.5 drag more the larger the box
    r = [stokes_drag(L, 8.96)[0] / friction(L, 8.96)[0] for L in (64, 128, 256, 512)]
    assert all(a > b for a, b in zip(r, r[1:])) and 0.98 < r[0] <= 1.0 and r[3] < 0.9
    v1024, src = stokes_drag(1024, 8.96)
    assert src.startswith("extrapolated (Stokes law") and v1024 < stokes_drag(512, 8.96)[0]


def test_measured_stokes_drag_follows_hasimoto():
    """physics.md 6.1: in Stokes flow the lone particle's drag follows the Hasimoto /
    Sangani-Acrivos law with one effective radius per radius; the F -> 0 values at
    L = 64-512 do to 0.1 % (the F = 0.5 values miss it by 3-8 %: inertia)."""
    from fpd_fv.friction import (fit_hydrodynamic_radius, hasimoto_drag,
                                 load_stokes_table)
    from fpd_fv.profile import shape_factors

    for sp, a in (("A", 8.96), ("B", 6.4)):
        om, om2 = shape_factors(a, 1.0)
        es = sorted((e for e in load_stokes_table()["entries"] if e["species"] == sp),
                    key=lambda e: e["L"])
        Ls = [e["L"] for e in es]
        C = [e["C_D1"] * om / om2 for e in es]
        assert len(Ls) >= 4
        a_h = fit_hydrodynamic_radius(Ls, C, a)
        assert a < a_h < a + 2.0  # the diffuse edge adds about one interface width
        for L, c in zip(Ls, C):
            assert abs(hasimoto_drag(L, a_h) / c - 1) < 0.0015, (sp, L)


def test_stokes_limit_without_entries_falls_back_to_the_inertial_ratio():
    from fpd_fv.friction import friction, stokes_drag

    v, src = stokes_drag(256, 8.96, stokes_table={"entries": []})
    assert "inertial law's F -> 0" in src and v < friction(256, 8.96)[0]
    from fpd_fv.friction import load_table

    one = {"entries": [e for e in load_table()["entries"]
                       if e["L"] == 64 and e["species"] == "A"]}
    v, src = stokes_drag(64, 8.96, table=one, stokes_table={"entries": []})
    assert src.startswith("the F = 0.5 value") and v == friction(64, 8.96, table=one)[0]


def test_a_box_below_the_computed_sizes_is_flagged_whatever_the_residual():
    """Below the smallest computed size the dilute-array law fails (at L = 32 the
    hydrodynamic disk covers 0.34 of the box): the lone probe's own FPD run measures
    117.1 there (tests/test_oscillatory.py) where the table's law gives about 89.
    The source line says so and the quality flag fires although the fit residual is
    small; above the computed sizes (L = 1024) neither happens."""
    from fpd_fv import quality

    assert quality.BELOW_COMPUTED is fr.BELOW_COMPUTED  # one phrase, written and read
    for lookup in (fr.friction, fr.stokes_drag):
        zeta, src = lookup(32, 8.96)
        assert src.startswith("extrapolated") and fr.BELOW_COMPUTED + " L = 64" in src
        assert zeta < 100.0  # the law's value, 0.76 of the lone probe's measured 117.1
        run = {"stuck": False, "steady_drift": 0.02, "probe_travel": 2.5, "N": 40}
        flags = quality.quality_flags(dict(run, C_D1_source=src))
        assert "extrapolated_friction" in flags and "below" in flags["extrapolated_friction"]
        _, src = lookup(1024, 8.96)
        assert fr.BELOW_COMPUTED not in src
        assert quality.quality_flags(dict(run, C_D1_source=src)) == {}
