"""The Numba parallel kernels: right answers, and the same bits for 1 and 2 threads."""
import math
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

import fpd_fv
from fpd_fv import threads
from fpd_fv.cli import main
from fpd_fv.config import Case
from fpd_fv.methods.fpd import FPD
from fpd_fv.profile import CUT, TABLE_ERROR, Profiles
from fpd_fv.simulation import initial_state, interactions_for
from fpd_fv.viscous import ViscousOperator, pcg_jacobi

two_threads = pytest.mark.skipif(threads.max_threads() < 2,
                                 reason="Numba allows one thread here (NUMBA_NUM_THREADS)")


@pytest.fixture
def restore_threads():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


def _contrast_field(L, seed=1):
    rng = np.random.default_rng(seed)
    return 1.0 + 49.0 * rng.random((L, L)), 1.0 + 49.0 * rng.random((L, L))


def _pcg(L, eta_c, eta_n, alpha, b, rtol):
    x = np.zeros_like(b)
    w = np.empty((5, b.size))
    it = pcg_jacobi(eta_c, eta_n, alpha, b, x, rtol, 20000, *w, np.empty((3, L)))
    return x, it


@two_threads
@pytest.mark.parametrize("L", [16, 48])
def test_parallel_jacobi_cg_solves_and_is_thread_count_independent(L, restore_threads):
    eta_c, eta_n = _contrast_field(L)
    alpha = 0.5
    A = ViscousOperator(L).update(eta_c, eta_n, alpha)
    b = np.random.default_rng(2).standard_normal(2 * L * L)
    out = {}
    for n in (1, 2):
        numba.set_num_threads(n)
        out[n] = _pcg(L, eta_c, eta_n, alpha, b, 1e-11)
    (x1, it1), (x2, it2) = out[1], out[2]
    assert it1 > 10 and it1 == it2
    assert np.array_equal(x1, x2)  # bit for bit
    assert np.linalg.norm(A @ x1 - b) <= 1.01e-11 * np.linalg.norm(b)


def _profile_reference(pos, radius, xi, L):
    """sum_i phi_i at centres and nodes by brute force over the whole lattice (tanh)."""
    g = np.arange(L, dtype=float)
    out = []
    for ox, oy in ((0.5, 0.5), (0.0, 0.0)):  # centres, nodes
        X, Y = np.meshgrid(g + ox, g + oy, indexing="ij")
        s = np.zeros((L, L))
        for (px, py), a in zip(pos, radius):
            dx = (X - px) - L * np.floor((X - px) / L + 0.5)
            dy = (Y - py) - L * np.floor((Y - py) / L + 0.5)
            d = np.hypot(dx, dy)
            s += np.where(d > a + CUT * xi, 0.0, 0.5 * (np.tanh((a - d) / xi) + 1.0))
        out.append(s)
    return out


@two_threads
@pytest.mark.parametrize("kind, tol", [("exact", 1e-13), ("table", 4 * TABLE_ERROR)])
def test_parallel_profiles_match_brute_force_and_are_thread_count_independent(
        kind, tol, restore_threads):
    L, xi = 64, 1.0
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, L, (12, 2))
    pos[0] = [0.3, 63.9]  # a patch across both periodic edges
    radius = np.where(np.arange(12) % 2 == 0, 8.96, 6.4)
    res = {}
    for n in (1, 2):
        numba.set_num_threads(n)
        pr = Profiles(L, radius, xi, 1.0, 50.0, kind=kind)
        pr.update(pos)
        u = np.sin(2 * math.pi * np.arange(L) / L)[:, None] * np.ones((1, L))
        vel = pr.average(u, 0.5 * u.T.copy(), np.empty((12, 2)))
        res[n] = (pr.sumphi_c.copy(), pr.sumphi_n.copy(), pr.phix.copy(), pr.omx.copy(),
                  vel)
    for a, b in zip(res[1], res[2]):
        assert np.array_equal(a, b)
    ref_c, ref_n = _profile_reference(pos, radius, xi, L)
    assert np.abs(res[1][0] - ref_c).max() < tol
    assert np.abs(res[1][1] - ref_n).max() < tol


@two_threads
@pytest.mark.parametrize("dt, kind", [(1.0, "jacobi"), (16.0, "fft")])
def test_dense_fpd_steps_are_bit_identical_for_1_and_2_threads(dt, kind, restore_threads):
    """dt = 1: the parallel Jacobi-CG; dt = 16: the FFT-CG (parallel stencils and
    reductions, FFTs on as many workers as threads) of the dense default."""
    c = Case.from_dict({"method": "fpd", "system": {"L": 64, "phi": 0.5, "seed": 4},
                        "drive": {"F": 0.5}})
    out = {}
    for n in (1, 2):
        numba.set_num_threads(n)
        pos, radius, _ = initial_state(c)
        m = FPD(c, pos, radius, interactions_for(c, radius))
        h = 1.0
        for _ in range(15):
            m.step(h)
            h = min(dt, 1.5 * h)
        assert m.fluid.solver.last_kind == kind
        out[n] = (m.pos.copy(), m.fluid.u.copy(), m.fluid.p.copy())
    for a, b in zip(out[1], out[2]):
        assert np.array_equal(a, b)
    assert np.abs(out[1][0] - initial_state(c)[0]).max() > 1e-3  # it moved


def test_threads_option_is_checked_and_logged(tmp_path, monkeypatch, capsys,
                                              restore_threads):
    d = tmp_path / "case"
    d.mkdir()
    (d / "case.toml").write_text('[system]\nL = 32\nphi = 0.0\n[run]\nt_end = 4.0\n')
    assert main([str(d), "--threads", "0"]) == 2
    assert "--threads" in capsys.readouterr().err
    assert not (d / "output").exists()
    monkeypatch.setenv(threads.ENV_THREADS, "two")
    assert main([str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "FPD_FV_THREADS='two'" in err[0] and "integer" in err[0]
    monkeypatch.delenv(threads.ENV_THREADS)
    assert main([str(d), "--threads", "1"]) == 0
    log = (d / "output" / "run.log").read_text()
    assert "threads: 1 (Numba threading layer" in log


def _clean_env():
    """The environment of a fresh process with no thread or wait-policy setting of its
    own, importing this checkout's fpd_fv."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "NUMBA_THREADING_LAYER",
                        "NUMBA_NUM_THREADS")}
    env["PYTHONPATH"] = str(Path(fpd_fv.__file__).resolve().parents[1])
    return env


def test_idle_threads_do_not_spin(tmp_path):
    # after a parallel kernel, the idle pool must not burn CPU (libgomp's default
    # bounded spin; it fails with OMP_WAIT_POLICY=ACTIVE, an unbounded spin)
    code = (
        "import os, time, numpy as np, numba\n"
        "from fpd_fv import threads\n"
        "from fpd_fv.viscous import pcg_jacobi\n"
        "n = threads.set_threads(2)\n"
        "L = 64; e = np.ones((L, L)); b = np.ones(2 * L * L); b[::7] = -3.0\n"
        "w = np.empty((5, b.size))\n"
        "pcg_jacobi(e, e, 1.0, b, np.zeros_like(b), 1e-8, 500, *w, np.empty((3, L)))\n"
        "t0 = time.process_time(); time.sleep(0.5); cpu = time.process_time() - t0\n"
        "print(n, numba.threading_layer(), cpu)\n")
    env = _clean_env()
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
    n, layer, cpu = r.stdout.split()
    assert layer == threads.DEFAULT_LAYER or n == "1"
    # CPU time, not wall time: a sleeping process with an idle pool uses next to none
    # however loaded the machine; a spinning pool burns its threads' share of the 0.5 s
    # (0.5 s a thread when it has the core).  Half the sleep leaves room for a loaded
    # machine and still tells spinning from waiting.
    assert float(cpu) < 0.25


@two_threads
@pytest.mark.parametrize("lattice, env, policy", [
    (1024, {}, "PASSIVE (set by fpd_fv)"), (64, {}, "default"),
    (1024, {"GOMP_SPINCOUNT": "5000"}, "GOMP_SPINCOUNT=5000")])
def test_large_lattices_with_two_threads_sleep_when_idle(tmp_path, lattice, env, policy):
    # two threads on a large lattice: idle OpenMP threads sleep at once (set before the
    # pool starts), so that they leave the core to the preconditioner's second FFT
    # thread; a small lattice keeps the bounded spin, and a policy the environment sets
    # is left alone.  Checked by what the pool does: tiny parallel regions separated by
    # 1 ms gaps burn (almost) no CPU in the gaps when the threads sleep.
    code = (
        "import os, time, numpy as np\n"
        "from fpd_fv import threads\n"
        "from fpd_fv.viscous_spectral import _cg_direction\n"
        f"n = threads.set_threads(2, lattice={lattice})\n"
        "p = np.ones(64); z = np.ones(64)\n"
        "_cg_direction(p, z, 0.5)\n"
        "w0, c0 = time.perf_counter(), time.process_time()\n"
        "for _ in range(300):\n"
        "    _cg_direction(p, z, 0.5); time.sleep(0.001)\n"
        "cpu = (time.process_time() - c0) / (time.perf_counter() - w0)\n"
        "print(n, threads.wait_policy(), cpu)\n")
    clean = {**_clean_env(), **env}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path, env=clean)
    assert r.returncode == 0, r.stderr
    head, cpu = r.stdout.strip().rsplit(maxsplit=1)  # "N POLICY (may hold spaces) CPU"
    n, got = head.split(maxsplit=1)
    assert n == "2" and got == policy
    if policy.startswith("PASSIVE"):
        # both threads asleep in the gaps: a spinning pool would burn up to one core
        # (1 s/s) on top of the regions themselves
        assert float(cpu) < 0.35


def test_default_thread_count_honours_the_environment_and_the_affinity_mask(monkeypatch):
    for name in (threads.ENV_THREADS, "OMP_NUM_THREADS", "NUMBA_NUM_THREADS"):
        monkeypatch.delenv(name, raising=False)
    assert threads.default_threads() == 1  # one thread unless asked
    cores = threads.available_cores()
    monkeypatch.setenv("NUMBA_NUM_THREADS", "2")
    assert threads.default_threads() == min(2, cores)
    monkeypatch.setenv("OMP_NUM_THREADS", "1,1")  # a nested list: its first entry
    assert threads.default_threads() == 1
    monkeypatch.setenv(threads.ENV_THREADS, "64")  # capped by the affinity mask
    assert threads.default_threads() == cores
    monkeypatch.setenv("OMP_NUM_THREADS", "x")
    monkeypatch.delenv(threads.ENV_THREADS)
    with pytest.raises(ValueError, match="OMP_NUM_THREADS"):
        threads.default_threads()


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs sched_setaffinity")
def test_a_one_core_affinity_mask_gives_one_thread(tmp_path):
    code = ("import os; os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})\n"
            "from fpd_fv import threads\n"
            "print(threads.set_threads(8))\n")
    env = dict(os.environ, PYTHONPATH=str(Path(fpd_fv.__file__).resolve().parents[1]))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120, cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "1"


@two_threads
@pytest.mark.parametrize("precision", ["single", "double"])
def test_split_transforms_equal_the_batched_ones_bit_for_bit(precision, monkeypatch,
                                                            restore_threads):
    """The preconditioner's u and v transforms side by side on two threads (from
    SPLIT_MIN_L; lowered here to a small lattice) give the batched call's bits, for
    P^-1 r and its fused dot products, with 1 and 2 threads."""
    from fpd_fv import viscous_spectral as vs

    L = 24
    rng = np.random.default_rng(5)
    r, r_old = rng.standard_normal(2 * L * L), rng.standard_normal(2 * L * L)
    P = vs.SpectralPreconditioner(L, precision=precision)
    P.set(0.3, 2.0)
    out = []
    for n, split_from in ((1, 10 ** 9), (2, 10 ** 9), (2, 16)):
        numba.set_num_threads(n)
        monkeypatch.setattr(vs, "SPLIT_MIN_L", split_from)
        assert P._split() == (n >= 2 and split_from <= L)
        z, z2 = np.empty_like(r), np.empty_like(r)
        dots = P.apply_dots(r, r_old, z)
        P.apply(r, z2)
        out.append((z, dots, z2))
    for z, dots, z2 in out[1:]:
        assert np.array_equal(z, out[0][0]) and dots == out[0][1]
        assert np.array_equal(z2, out[0][2])
    assert np.array_equal(out[0][0], out[0][2])
