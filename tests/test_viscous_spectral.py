"""The FFT (constant-viscosity) preconditioner and the CG it preconditions."""
import numpy as np
import pytest

from fpd_fv.profile import Profiles
from fpd_fv.viscous import (SpectralPreconditioner, ViscousOperator, ViscousSolver, _apply,
                            pcg_spectral)


def _dense_eta(L, seed=3, n=12):
    """Viscosity of ``n`` random disks of radius 6.4-8.96 (contrast 50), centres and nodes."""
    rng = np.random.default_rng(seed)
    radius = rng.choice([6.4, 8.96], n)
    prof = Profiles(L, radius, 1.0, 1.0, 50.0)
    prof.update(rng.uniform(0, L, (n, 2)))
    return prof.eta_c, prof.eta_n


@pytest.mark.parametrize("L,alpha,eta0", [(16, 1.0, 1.0), (32, 0.05, 7.0), (24, 1e-3, 50.0)])
def test_exact_inverse_of_the_constant_viscosity_operator(L, alpha, eta0):
    rng = np.random.default_rng(L)
    P = SpectralPreconditioner(L)
    P.set(alpha, eta0)
    x = rng.standard_normal(2 * L * L)
    Ax = np.empty_like(x)
    eta = np.full((L, L), eta0)
    _apply(eta, eta, alpha, x, Ax)
    z = np.empty_like(x)
    P.apply(Ax, z)
    assert np.abs(z - x).max() < 1e-11 * np.abs(x).max() * (1 + eta0 / alpha) ** 0.5


def test_preconditioner_is_symmetric_positive_definite():
    L = 20
    rng = np.random.default_rng(7)
    P = SpectralPreconditioner(L)
    P.set(0.125, 12.0)
    n = 2 * L * L
    # the dense matrix of P^-1, column by column
    M = np.empty((n, n))
    e = np.zeros(n)
    col = np.empty(n)
    for k in range(n):
        e[k] = 1.0
        M[:, k] = P.apply(e, col)
        e[k] = 0.0
    assert np.abs(M - M.T).max() < 1e-14 * np.abs(M).max()
    w = np.linalg.eigvalsh(0.5 * (M + M.T))
    # bounded by the inverse eigenvalues 1/alpha (uniform modes) and 1/(alpha + 16 eta0)
    assert w.min() > 0.99 / (0.125 + 2 * 12.0 * 8.0)
    assert w.max() == pytest.approx(1 / 0.125, rel=1e-12)
    x = rng.standard_normal(n)
    assert x @ M @ x > 0


@pytest.mark.parametrize("dt", [1.0, 16.0])
def test_fft_cg_matches_the_assembled_operator_and_jacobi_cg(dt):
    L = 64
    eta_c, eta_n = _dense_eta(L)
    r = np.random.default_rng(5).standard_normal(2 * L * L)
    sols, its = {}, {}
    for kind in ("fft", "jacobi"):
        s = ViscousSolver(L, kind=kind, rtol=1e-10, maxiter=3000)
        sols[kind] = s.solve(eta_c, eta_n, 1.0, dt, 50.0, r)
        its[kind] = s.last_iters
    A = ViscousOperator(L).update(eta_c, eta_n, 1.0 / dt)
    assert np.linalg.norm(A @ sols["fft"] - r) < 1e-9 * np.linalg.norm(r)
    assert np.abs(sols["fft"] - sols["jacobi"]).max() < 1e-7 * np.abs(sols["jacobi"]).max()
    # the spectral preconditioner removes the dt dependence that Jacobi suffers from
    assert its["fft"] < its["jacobi"] / (2 if dt == 1.0 else 5), its


def test_fft_cg_error_decays_within_the_spectral_equivalence_bound():
    # -D[eta] lies between eta_min and eta_max times -D[1], so with eta0 = sqrt(eta_min
    # eta_max) the preconditioned spectrum lies in [eta_min/eta0, eta_max/eta0]:
    # kappa <= eta_max/eta_min for every dt, and CG's A-norm error after k iterations is
    # at most 2 q^k with q = (sqrt(kappa) - 1)/(sqrt(kappa) + 1).  A wrong symbol or a
    # non-symmetric preconditioner breaks this bound.
    L = 48
    eta_c, eta_n = _dense_eta(L, seed=11, n=10)
    b = np.random.default_rng(2).standard_normal(2 * L * L)
    lo = min(eta_c.min(), eta_n.min())
    hi = max(eta_c.max(), eta_n.max())  # > 50 where the random disks overlap
    kappa = hi / lo
    q = (kappa ** 0.5 - 1) / (kappa ** 0.5 + 1)
    k = 15
    for dt in (1.0, 32.0, 1000.0):
        alpha = 1.0 / dt
        P = SpectralPreconditioner(L)
        P.set(alpha, float(np.sqrt(lo * hi)))
        work = np.empty((4, b.size))
        exact = np.zeros_like(b)
        assert pcg_spectral(eta_c, eta_n, alpha, b, exact, 1e-13, 2000, P, work) > 0
        x = np.zeros_like(b)
        assert pcg_spectral(eta_c, eta_n, alpha, b, x, 1e-30, k, P, work) == -1
        A = ViscousOperator(L).update(eta_c, eta_n, alpha)
        err = lambda e: float(e @ (A @ e)) ** 0.5  # noqa: E731
        ratio = err(x - exact) / err(exact)
        assert ratio < 2 * q ** k, (dt, ratio, 2 * q ** k)


def test_fft_cg_keeps_the_translation_modes_exact():
    L = 16
    eta_c, eta_n = _dense_eta(L, n=2)
    r = np.random.default_rng(1).standard_normal(2 * L * L) + 3.0
    s = ViscousSolver(L, kind="fft", rtol=1e-3)
    x = s.solve(eta_c, eta_n, 1.0, 0.5, 50.0, r)
    n = L * L
    assert x[:n].mean() == pytest.approx(r[:n].mean() * 0.5, rel=1e-13)
    assert x[n:].mean() == pytest.approx(r[n:].mean() * 0.5, rel=1e-13)
