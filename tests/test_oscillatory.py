"""The oscillating drive ([drive] mode = "oscillatory") and its response, the complex
drag C*(omega) (fpd_fv.analysis.oscillatory, docs/physics.md §5.14)."""
import math

import numpy as np
import pytest

import fpd_fv
from fpd_fv.analysis.oscillatory import complex_drag
from fpd_fv.config import Case, CaseError
from fpd_fv.timestep import TimeStep


def rd_lone(omega, F1=0.1, periods=8, relax=40.0):
    """An RD lone probe (L = 64, species A) under F1 sin(omega t), long enough for the
    start to relax (``relax`` M/zeta) and for ``periods`` whole periods after the 30 %
    transient."""
    probe = Case.from_dict({"method": "rd", "system": {"L": 64}})
    sim = fpd_fv.Simulation(probe)
    zeta, M = sim.method.zeta_A, sim.method.mass[0]
    sim.close()
    T = 2 * math.pi / omega
    t_end = max(periods * T, relax * M / zeta) / 0.7 + T
    case = Case.from_dict({"method": "rd", "system": {"L": 64},
                           "drive": {"mode": "oscillatory", "F1": F1, "omega": omega},
                           "run": {"t_end": t_end}})
    sim = fpd_fv.Simulation(case).run()
    return sim.close(), zeta, M


@pytest.mark.parametrize("omega_tau", [0.01, 0.1, 1.0, 10.0, 100.0])
def test_rd_lone_probe_is_a_mass_behind_a_friction(omega_tau):
    """C* = zeta + i omega M for the implemented equation of motion
    M dV/dt = -zeta V + (Omega'/Omega) F(t), to 0.5 % over omega M/zeta = 0.01 ... 100
    (the integrator is exact for a force linear over a step; at 32 steps a period the
    sine's curvature costs about (omega dt)^2/12 = 0.3 %)."""
    probe = Case.from_dict({"method": "rd", "system": {"L": 64}})
    sim = fpd_fv.Simulation(probe)
    zeta, M = sim.method.zeta_A, sim.method.mass[0]
    sim.close()
    s, _, _ = rd_lone(omega_tau * zeta / M)
    w = s["omega"]
    exact = zeta + 1j * w * M
    got = s["C_D_real"] + 1j * s["C_D_imag"]
    assert s["n_periods"] >= 8
    assert abs(got - exact) / abs(exact) < 5e-3, (got, exact)
    assert s["phase_lag"] == pytest.approx(math.atan2(w * M, zeta), abs=5e-3)
    assert s["harmonic_2"] < 1e-3 and s["harmonic_3"] < 1e-3  # a linear response


def test_linear_response_does_not_depend_on_the_amplitude():
    """Halving F1 leaves C* of the (linear) RD probe unchanged to round-off."""
    probe = Case.from_dict({"method": "rd", "system": {"L": 64}})
    sim = fpd_fv.Simulation(probe)
    omega = sim.method.zeta_A / sim.method.mass[0]  # omega M/zeta = 1
    sim.close()
    a, _, _ = rd_lone(omega, F1=0.1)
    b, _, _ = rd_lone(omega, F1=0.05)
    for k in ("C_D_real", "C_D_imag"):
        assert a[k] == pytest.approx(b[k], rel=1e-9)


def test_the_lock_in_on_an_exact_signal():
    """complex_drag of a known signal on an irregular grid: C*, the phase and the 2nd
    harmonic to 1e-6, the mean velocity not leaking into the first harmonic."""
    w = 0.3
    rng = np.random.default_rng(1)
    t = np.sort(np.concatenate([np.linspace(0, 200, 4001), rng.uniform(0, 200, 500)]))
    C = 2.0 + 1.5j
    F = 0.1 + 0.4 * np.sin(w * t)
    Vh = -0.4j / C
    V = 0.05 + np.real(Vh * np.exp(1j * w * t)) + 0.1 * abs(Vh) * np.sin(2 * w * t)
    r = complex_drag(t, V, F, w, 1.0)
    assert r["n_periods"] == 6
    assert r["C_D_real"] == pytest.approx(2.0, abs=1e-5)
    assert r["C_D_imag"] == pytest.approx(1.5, abs=1e-5)
    assert r["phase_lag"] == pytest.approx(math.atan2(1.5, 2.0), abs=1e-6)
    assert r["harmonic_2"] == pytest.approx(0.1, abs=1e-5) and r["harmonic_3"] < 1e-4
    assert complex_drag(t, V, F, 0.01, 1.0)["C_D_real"] is None  # under two periods


def test_the_time_step_resolves_the_period():
    """The dt policy caps dt at period/32 (adaptive); a fixed dt beyond it is refused
    with one line naming the key; the bad drive keys are refused."""
    c = Case.from_dict({"drive": {"mode": "oscillatory", "F1": 0.1, "omega": 1.0}})
    assert TimeStep.of(c).dt_max == pytest.approx(2 * math.pi / 32)
    assert TimeStep.of(c).dt_init <= TimeStep.of(c).dt_max
    with pytest.raises(CaseError, match=r"\[run\] dt = 0.5: must be <= 2 pi/\(omega 32\)"):
        Case.from_dict({"method": {"scheme": "implicit"}, "run": {"dt": 0.5},
                        "drive": {"mode": "oscillatory", "F1": 0.1, "omega": 1.0}})
    for d, match in ((({"mode": "oscillatory", "F1": 0.1}), "needs omega"),
                     (({"mode": "oscillatory", "omega": 1.0}), "needs F1"),
                     (({"omega": 1.0}), r"\[drive\] omega = 1.0: needs mode"),
                     (({"mode": "oscillatory", "F1": 0.0, "omega": 1.0}), r"\[drive\] F1 = 0"),
                     (({"mode": "oscillatory", "F1": 0.1, "omega": -1.0}), r"\[drive\] omega")):
        with pytest.raises(CaseError, match=match):
            Case.from_dict({"drive": d})
    steady = Case.from_dict({"drive": {"F": 0.5}})
    assert steady.drive.force(123.0) == 0.5 and steady.drive.period is None


def test_a_resumed_oscillatory_run_keeps_its_phase(tmp_path):
    """Run in two pieces (the second from the checkpoint the first left) equals one run
    bit for bit: the drive's phase is the loop's clock, which the checkpoint carries
    (a fixed dt, stopped after a number of steps, so that the stop does not change the
    steps; dt = 0.1 is not exact in binary)."""
    for method, amp in (("rd", {"F1": 0.1}), ("fpd", {"F1": 0.1}), ("rd", {"V1": 1e-3}),
                        ("fpd", {"V1": 1e-3})):
        case = Case.from_dict({"method": method, "system": {"L": 64 if method == "rd" else 32},
                               "drive": {"mode": "oscillatory", **amp, "omega": 0.05},
                               "run": {"t_end": 1000.0, "dt": 0.1 if method == "rd" else 0.5},
                               "output": {"particles_every": 0.0, "fields_every": 0.0}})
        method = f"{method}-{next(iter(amp))}"
        one = fpd_fv.Simulation(case, output=tmp_path / f"{method}1").run().close()
        with fpd_fv.Simulation(case, output=tmp_path / f"{method}2") as sim:
            sim.run(steps=4000 if method.startswith("rd") else 800)
        two = fpd_fv.Simulation(case, output=tmp_path / f"{method}2").run().close()
        for k in ("C_D_real", "C_D_imag", "harmonic_2", "steps"):
            assert one[k] == two[k], (method, k)
        import xarray as xr

        with xr.open_dataset(tmp_path / f"{method}1" / "probe.nc") as a, \
                xr.open_dataset(tmp_path / f"{method}2" / "probe.nc") as b:
            for v in ("t", "x", "vx", "drive_fx"):
                assert np.array_equal(a[v].values, b[v].values), (method, v)


def test_fpd_lone_probe_at_low_frequency_is_the_steady_drag():
    """FPD's lone probe (L = 32) at a period of 2000 (77 viscous times L^2/(4 pi^2)):
    C' within 1 % of the steady C_D^(1) at the same force (measured: 117.096 against
    117.101), C'' > 0 (the inertia of the probe and of the fluid it sets moving;
    C''/omega = 1223 at periods 500-8000, constant to 0.2 %: a mass), harmonics below
    1e-5 (the lone probe's response is linear at F1 = 0.1)."""
    steady = fpd_fv.Simulation(Case.from_dict({"system": {"L": 32}, "drive": {"F": 0.1},
                                               "run": {"t_end": 1500.0}})).run().close()
    w = 2 * math.pi / 2000.0
    s = fpd_fv.Simulation(Case.from_dict(
        {"system": {"L": 32}, "drive": {"mode": "oscillatory", "F1": 0.1, "omega": w},
         "run": {"t_end": 4 * 2000.0 / 0.7 + 2000.0}})).run().close()
    assert s["C_D_real"] == pytest.approx(steady["C_D"], rel=1e-2)
    assert s["C_D_imag"] > 0 and s["C_D_imag"] / w == pytest.approx(1223, rel=0.01)
    assert s["harmonic_2"] < 1e-5


def test_runs_the_lock_in_cannot_read_are_flagged_and_huge_ones_refused():
    """Records further apart than a sixteenth of a period (probe_every too large), or
    fewer than two whole periods, give no C* and the too_few_periods flag; a drive that
    would need more than 1e9 steps (32 a period) is refused up front."""
    base = {"method": "rd", "system": {"L": 64}, "run": {"t_end": 1000.0},
            "drive": {"mode": "oscillatory", "F1": 0.1, "omega": 0.05}}
    sparse = fpd_fv.Simulation({**base, "output": {"probe_every": 4}}).run().close()
    assert sparse["C_D_real"] is None and "too_few_periods" in sparse["quality_flags"]
    short = fpd_fv.Simulation({**base, "run": {"t_end": 150.0}}).run().close()
    assert short["n_periods"] < 2 and "too_few_periods" in short["quality_flags"]
    ok = fpd_fv.Simulation(base).run().close()
    assert ok["C_D_real"] is not None and "too_few_periods" not in ok["quality_flags"]
    with pytest.raises(CaseError, match=r"\[drive\] omega = 1000000.0: needs at least"):
        Case.from_dict({"drive": {"mode": "oscillatory", "F1": 0.1, "omega": 1e6}})


# -- the oscillating prescribed velocity V(t) = V0 + V1 sin(omega t) --------------------

def rd_lone_velocity(omega, V1=1e-3, V0=0.0, periods=8):
    """An RD lone probe (L = 64) held at V0 + V1 sin(omega t), for ``periods`` whole
    periods after the 30 % transient (no start to relax: the velocity is prescribed)."""
    T = 2 * math.pi / omega
    case = Case.from_dict({"method": "rd", "system": {"L": 64},
                           "drive": {"mode": "oscillatory", "V0": V0, "V1": V1,
                                     "omega": omega},
                           "run": {"t_end": periods * T / 0.7 + T}})
    return fpd_fv.Simulation(case).run().close()


@pytest.mark.parametrize("omega_tau", [0.01, 1.0, 100.0])
def test_rd_lone_probe_held_at_an_oscillating_velocity_is_a_mass_behind_a_friction(
        omega_tau):
    """The force that holds V1 sin(omega t) is M dV/dt + zeta V exactly at the record
    times (the hold force of the equation of motion), so C* = zeta + i omega M to the
    lock-in's trapezoidal error (1e-3 at 32 steps a period), and the force's
    harmonics vanish (a linear response)."""
    probe = Case.from_dict({"method": "rd", "system": {"L": 64}})
    sim = fpd_fv.Simulation(probe)
    zeta, M = sim.method.zeta_A, sim.method.mass[0]
    sim.close()
    s = rd_lone_velocity(omega_tau * zeta / M)
    w = s["omega"]
    exact = zeta + 1j * w * M
    got = s["C_D_real"] + 1j * s["C_D_imag"]
    assert s["n_periods"] >= 8 and s["V1"] == 1e-3 and s["V0"] == 0.0
    assert abs(got - exact) / abs(exact) < 5e-3, (got, exact)
    assert s["harmonic_2"] < 1e-3 and s["harmonic_3"] < 1e-3
    assert s["C_D_hydro"] is None  # no steady part: no steady F/V


def test_rd_oscillating_velocity_moves_the_probe_by_the_exact_integral(tmp_path):
    """The held probe's x is x0 + V0 t + (V1/omega)(1 - cos omega t) at every record
    (the step integrates the prescribed velocity exactly), its recorded vx is V(t), and
    a steady offset V0 > 0 gives the steady F/V of the offset."""
    import xarray as xr

    w = 0.05
    case = Case.from_dict({"method": "rd", "system": {"L": 64},
                           "drive": {"mode": "oscillatory", "V0": 2e-3, "V1": 1e-3,
                                     "omega": w},
                           "run": {"t_end": 2000.0}})
    s = fpd_fv.Simulation(case, output=tmp_path / "r").run().close()
    with xr.open_dataset(tmp_path / "r" / "probe.nc") as ds:
        t, x, vx = ds.t.values, ds.x.values, ds.vx.values
    exact = x[0] + 2e-3 * t + 1e-3 / w * (1 - np.cos(w * t))
    assert np.max(np.abs(x - exact)) < 1e-9
    assert np.max(np.abs(vx - (2e-3 + 1e-3 * np.sin(w * t)))) < 1e-15
    # the steady part: C_D = (Omega'/Omega) F_mean / V0 = zeta, up to the mean of the
    # oscillating force over a window of 11.2 periods (measured 0.2 %)
    zeta = fpd_fv.Simulation(Case.from_dict({"method": "rd", "system": {"L": 64}})).method.zeta_A
    assert s["V"] == 2e-3 and s["C_D"] == pytest.approx(zeta, rel=1e-2)


def test_fpd_lone_probe_held_at_an_oscillating_velocity_matches_the_oscillating_force():
    """FPD's lone probe (L = 32) held at V1 sin(omega t), period 2000: the same complex
    drag as under the oscillating force (the test above: C' = C_D^(1), C''/omega = 1223)
    within 0.1 % (measured: 117.114 against 117.096, 3.8435 against 3.8431)."""
    w = 2 * math.pi / 2000.0
    f = fpd_fv.Simulation(Case.from_dict(
        {"system": {"L": 32}, "drive": {"mode": "oscillatory", "F1": 0.1, "omega": w},
         "run": {"t_end": 4 * 2000.0 / 0.7 + 2000.0}})).run().close()
    V1 = 0.1 / abs(f["C_D_real"] + 1j * f["C_D_imag"])  # the velocity the force gave
    v = fpd_fv.Simulation(Case.from_dict(
        {"system": {"L": 32}, "drive": {"mode": "oscillatory", "V1": V1, "omega": w},
         "run": {"t_end": 4 * 2000.0 / 0.7 + 2000.0}})).run().close()
    assert v["C_D_real"] == pytest.approx(f["C_D_real"], rel=1e-3)  # measured 1.6e-4
    assert v["C_D_imag"] == pytest.approx(f["C_D_imag"], rel=1e-3)  # measured 1.0e-4
    assert v["harmonic_2"] < 1e-4


def test_oscillating_velocity_keys_are_checked():
    """One line naming the key for every wrong combination; the resolved case
    round-trips; an oscillating force's fingerprint is unchanged by the new keys."""
    ok = Case.from_dict({"drive": {"mode": "oscillatory", "V1": 0.01, "omega": 0.1,
                                   "transverse": "fixed"}})
    assert ok.drive.velocity and ok.drive.oscillating_velocity and ok.drive.F == 0.0
    assert ok.drive.velocity_at(0.0) == 0.0 and ok.drive.V_steady == 0.0
    assert Case.from_dict(ok.to_dict()) == ok
    for d, match in (
            ({"mode": "oscillatory", "V1": 0.01}, r"needs omega"),
            ({"mode": "oscillatory", "V1": 0.01, "F1": 0.1, "omega": 0.1},
             r"\[drive\] F1 = 0.1, V1 = 0.01: give one of them"),
            ({"mode": "oscillatory", "V1": 0.01, "V": 0.02, "omega": 0.1},
             r"\[drive\] V = 0.02: must not be given"),
            ({"mode": "oscillatory", "V1": 0.01, "F": 0.2, "omega": 0.1},
             r"\[drive\] F = 0.2: must not be given with an oscillating velocity"),
            ({"mode": "oscillatory", "V0": 0.01, "F1": 0.1, "omega": 0.1},
             r"\[drive\] V0 = 0.01: needs V1"),
            ({"mode": "velocity", "V": 0.01, "V1": 0.01}, r"\[drive\] V1 = 0.01: needs mode"),
            ({"mode": "oscillatory", "V1": 0.0, "omega": 0.1}, r"\[drive\] V1 = 0"),
            ({"mode": "oscillatory", "V1": 0.01, "omega": 0.1, "V0": -1.0},
             r"\[drive\] V0 = -1")):
        with pytest.raises(CaseError, match=match):
            Case.from_dict({"drive": d})


def test_the_frequency_domain_operators_are_the_kernels():
    """The sparse divergence and gradient of fpd_fv.impedance equal the run's stencils,
    and G = -Div^T (the MAC pair)."""
    from fpd_fv.impedance import divergence_matrix, gradient_matrix
    from fpd_fv.operators import div_faces_to_center, grad_center_to_faces

    L = 12
    rng = np.random.default_rng(3)
    u, v, p = rng.random((L, L)), rng.random((L, L)), rng.random((L, L))
    out, gx, gy = np.empty((L, L)), np.empty((L, L)), np.empty((L, L))
    div_faces_to_center(u, v, out)
    grad_center_to_faces(p, gx, gy)
    D, G = divergence_matrix(L), gradient_matrix(L)
    assert np.allclose(D @ np.concatenate([u.ravel(), v.ravel()]), out.ravel(), atol=1e-14)
    assert np.array_equal(G @ p.ravel(), np.concatenate([gx.ravel(), gy.ravel()]))
    assert (G + D.T).count_nonzero() == 0


def test_fpd_lone_probe_follows_the_unsteady_stokes_response_of_its_lattice():
    """The time-stepped oscillating velocity of FPD's lone probe (L = 32) against the
    frequency-domain solution of the same lattice equations (fpd_fv.impedance).  At
    omega = 0 the latter is the F -> 0 drag of the packaged table (L = 64, a table
    size).  At period 500 (C' = 117.29, C''/omega = 1222.6) the run at its default step
    (T/32) agrees within 0.2 %; at period 125 (C' = 119.99, C''/omega = 1210.9: the drag
    grows and the effective mass falls with omega, the unsteady flow's history) the run
    converges to it at second order in dt (measured errors of C' 4.0e-3, 7.3e-4,
    1.4e-4 and of C'' 1.1e-2, 3.2e-3, 8.7e-4 at dt = T/32, T/64, T/128)."""
    from fpd_fv.impedance import lone_probe_impedance

    big = {"system": {"L": 64}}
    stokes = fpd_fv.Simulation(Case.from_dict(big)).method.reference_drag_stokes()[0]
    assert lone_probe_impedance(big, 0.0).real == pytest.approx(stokes, rel=2e-3)

    def run(T, dt=None):
        w = 2 * math.pi / T
        s = fpd_fv.Simulation(Case.from_dict(
            {"system": {"L": 32}, "drive": {"mode": "oscillatory", "V1": 1e-3, "omega": w},
             "run": {"t_end": 6 * T / 0.7 + T, "dt": dt}})).run().close()
        return s["C_D_real"] + 1j * s["C_D_imag"], lone_probe_impedance({"system": {"L": 32}}, w)

    got, exact = run(500.0)
    assert got.real == pytest.approx(exact.real, rel=2e-3)
    assert got.imag == pytest.approx(exact.imag, rel=2e-3)
    errors = []
    for k in (64, 128):
        got, exact = run(125.0, 125.0 / k)
        errors.append((abs(got.real / exact.real - 1), abs(got.imag / exact.imag - 1)))
    (r1, i1), (r2, i2) = errors
    assert r2 < 3e-4 and i2 < 1.5e-3
    assert r1 / r2 > 3.0 and i1 / i2 > 3.0  # second order (measured 5.3 and 3.6)


def test_the_frequency_sweep_script_sizes_its_runs_for_whole_periods(tmp_path):
    """scripts/oscillatory_sweep.py: every point of the full sweep lasts at least
    T_MIN and holds PERIODS whole periods after the 30 % transient (so that the lock-in
    can read it), the omegas span four decades, and the crossover of C'' is found
    between the omegas where it changes sign (log-interpolated)."""
    import importlib.util
    from pathlib import Path

    from fpd_fv.config import tomllib

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("osc", root / "scripts" / "oscillatory_sweep.py")
    osc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(osc)
    assert max(osc.OMEGA_FULL) / min(osc.OMEGA_FULL) >= 1e4
    assert osc.main(["--plot-only", "--out", str(tmp_path / "s")]) == 0
    points = tomllib.loads((tmp_path / "s" / "sweep" / "sweep.toml").read_text())["points"]
    assert len(points) == 2 * 2 * 2 * 2 * len(osc.OMEGA_FULL)
    assert osc.main(["--plot-only", "--seeds", "3", "--first-seed", "2", "--L", "64",
                     "--out", str(tmp_path / "t")]) == 0
    more = tomllib.loads((tmp_path / "t" / "sweep" / "sweep.toml").read_text())["points"]
    assert sorted({p["seed"] for p in more}) == [2, 3] and len(more) == 2 * 40
    for p in points:
        T = 2 * math.pi / p["omega"]
        t_end = p["run.t_end"] if "run.t_end" in p else p["run"]["t_end"]
        assert t_end >= osc.T_MIN
        assert math.floor((1 - osc.TRANSIENT) * t_end / T) >= osc.PERIODS
    rows = [{"omega": w, "C_D_imag": c} for w, c in ((1e-3, -4.0), (1e-2, -1.0), (1e-1, 2.0))]
    assert osc.crossover(rows) == pytest.approx(10 ** (-2 + 1 / 3))
    assert osc.crossover(rows[:2]) is None
    # the figure's seed means: seed-to-seed error with two or more seeds, else the run's
    two = [{"C_D_real": 10.0, "C_D_real_err": 0.1}, {"C_D_real": 14.0, "C_D_real_err": 0.1}]
    assert osc.seed_mean(two, "C_D_real") == pytest.approx((12.0, 2.0))
    assert osc.seed_mean(two[:1], "C_D_real") == (10.0, 0.1)
    # the table the figure is drawn from reads back as written
    row = {k: None for k in osc.COLUMNS}
    row.update(method="fpd", L=64, phi=0.65, phi_requested=0.65, F1=0.02, omega=1e-4,
               seed=2, C_D_real=452.0, C_D_imag=-716.0)
    osc.merge_csv(tmp_path / "t.csv", [row])
    back = osc.read_csv(tmp_path / "t.csv")
    assert back[0]["L"] == 64 and back[0]["seed"] == 2 and back[0]["C_D_imag"] == -716.0
    assert back[0]["C1_real"] is None and back[0]["method"] == "fpd"


def test_analyze_gives_the_complex_drag_of_the_run(tmp_path):
    """``fpd_fv analyze`` rereads probe.nc and gives the run's C* and harmonics (same
    lock-in, same transient), for an oscillating force and an oscillating velocity."""
    from fpd_fv.analysis import analyze

    for amp in ({"F1": 0.1}, {"V1": 1e-3, "V0": 5e-4}):
        case = Case.from_dict({"method": "rd", "system": {"L": 64},
                               "drive": {"mode": "oscillatory", **amp, "omega": 0.05},
                               "run": {"t_end": 1500.0}})
        d = tmp_path / next(iter(amp))
        s = fpd_fv.Simulation(case, output=d).run().close()
        a = analyze(d, figures=False)
        for k in ("C_D_real", "C_D_imag", "harmonic_2", "n_periods", "omega"):
            assert a[k] == pytest.approx(s[k], rel=1e-12), (amp, k)
        if "V0" in amp:
            assert a["C_D"] == pytest.approx(s["C_D"], rel=1e-12)


def test_a_drive_without_steady_part_has_no_steady_drag():
    """An oscillating force with F0 = 0 (or velocity with V0 = 0) has no steady drag:
    C_D, stuck and the state are None (not 'stuck' from a probe that does not drift),
    while the complex drag is measured; with an offset the steady entries are there."""
    base = {"method": "rd", "system": {"L": 64}, "run": {"t_end": 1000.0}}
    for drive in ({"mode": "oscillatory", "F1": 0.1, "omega": 0.05},
                  {"mode": "oscillatory", "V1": 1e-3, "omega": 0.05}):
        s = fpd_fv.Simulation({**base, "drive": drive}).run().close()
        assert s["C_D"] is None and s["stuck"] is None and s["state"] is None, drive
        assert s["C_D_ratio"] is None and s["C_D_real"] > 0
    s = fpd_fv.Simulation({**base, "drive": {"mode": "oscillatory", "F0": 0.2, "F1": 0.1,
                                             "omega": 0.05}}).run().close()
    assert s["C_D"] is not None and s["stuck"] is False


@pytest.mark.parametrize("method, L", [("rd", 64), ("fpd", 32)])
def test_a_steady_offset_alone_reproduces_the_constant_force_run_exactly(method, L):
    """The oscillatory code path with F1 = 0 (a drive the case file refuses, built here
    past the checks) and the offset F0 = F steps exactly as the constant force F: the
    same positions and velocities bit for bit after 300 steps of a packing."""
    import dataclasses

    from fpd_fv.start import build_method
    from fpd_fv.timestep import Stepper

    const = Case.from_dict({"method": method, "system": {"L": L, "phi": 0.5},
                            "drive": {"F": 0.3}})
    osc = dataclasses.replace(const, drive=dataclasses.replace(
        const.drive, mode="oscillatory", F0=0.3, F1=0.0, omega=0.01))
    assert osc.drive.oscillatory and osc.drive.force(123.4) == 0.3
    out = []
    for case in (const, osc):
        m, _, _ = build_method(case)
        Stepper(m, TimeStep.fixed_step(0.5)).run(steps=300)
        out.append((m.pos.copy(), m.vel.copy(), m.t))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
    assert out[0][2] == out[1][2]
