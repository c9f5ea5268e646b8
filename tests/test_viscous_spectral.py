"""The FFT (constant-viscosity) preconditioner and the CG it preconditions."""
import numpy as np
import pytest

from fpd_fv.profile import Profiles
from fpd_fv.viscous import (SINGLE_KAPPA_MAX, SpectralPreconditioner, ViscousOperator, ViscousSolver, _apply,
                            pcg_spectral, pcg_spectral_flexible)

#: float32 transforms: the relative round-off of the preconditioner's output (measured
#: 5e-7 at L = 256; an FFT of size L^2 errs by ~eps32 log2(L^2))
SINGLE = 2e-6


def _dense_eta(L, seed=3, n=12):
    """Viscosity of ``n`` random disks of radius 6.4-8.96 (contrast 50), centres and nodes."""
    rng = np.random.default_rng(seed)
    radius = rng.choice([6.4, 8.96], n)
    prof = Profiles(L, radius, 1.0, 1.0, 50.0)
    prof.update(rng.uniform(0, L, (n, 2)))
    return prof.eta_c, prof.eta_n


@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("L,alpha,eta0", [(16, 1.0, 1.0), (32, 0.05, 7.0), (24, 1e-3, 50.0)])
def test_exact_inverse_of_the_constant_viscosity_operator(L, alpha, eta0, precision):
    rng = np.random.default_rng(L)
    P = SpectralPreconditioner(L, precision=precision)
    P.set(alpha, eta0)
    x = rng.standard_normal(2 * L * L)
    Ax = np.empty_like(x)
    eta = np.full((L, L), eta0)
    _apply(eta, eta, alpha, x, Ax)
    z = np.empty_like(x)
    P.apply(Ax, z)
    assert P.single == (precision == "single" and 1 + 16 * eta0 / alpha <= SINGLE_KAPPA_MAX)
    if not P.single:  # float64 (single falls back to it above SINGLE_KAPPA_MAX)
        tol = 1e-11 * (1 + eta0 / alpha) ** 0.5
    else:  # float32 round-off amplified by at most the condition number
        tol = 6e-8 * (1 + 16 * eta0 / alpha)
    assert np.abs(z - x).max() < tol * np.abs(x).max()


@pytest.mark.parametrize("precision", ["double", "single"])
def test_preconditioner_is_symmetric_positive_definite(precision):
    L = 20
    rng = np.random.default_rng(7)
    P = SpectralPreconditioner(L, precision=precision)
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
    tol = 1e-14 if precision == "double" else SINGLE
    assert np.abs(M - M.T).max() < tol * np.abs(M).max()
    if precision == "single":  # not symmetric to the last bit: its round-off is there
        assert np.abs(M - M.T).max() > 1e-10 * np.abs(M).max()
    w = np.linalg.eigvalsh(0.5 * (M + M.T))
    # bounded by the inverse eigenvalues 1/alpha (uniform modes) and 1/(alpha + 16 eta0)
    assert w.min() > 0.99 / (0.125 + 2 * 12.0 * 8.0)
    assert w.max() == pytest.approx(1 / 0.125, rel=1e-12 if precision == "double" else SINGLE)
    x = rng.standard_normal(n)
    assert x @ M @ x > 0


@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("dt", [1.0, 16.0])
def test_fft_cg_matches_the_assembled_operator_and_jacobi_cg(dt, precision):
    L = 64
    eta_c, eta_n = _dense_eta(L)
    r = np.random.default_rng(5).standard_normal(2 * L * L)
    sols, its = {}, {}
    for kind in ("fft", "jacobi"):
        s = ViscousSolver(L, kind=kind, rtol=1e-10, maxiter=3000, fft_precision=precision)
        sols[kind] = s.solve(eta_c, eta_n, 1.0, dt, 50.0, r)
        its[kind] = s.last_iters
    A = ViscousOperator(L).update(eta_c, eta_n, 1.0 / dt)
    assert np.linalg.norm(A @ sols["fft"] - r) < 1e-9 * np.linalg.norm(r)
    assert np.abs(sols["fft"] - sols["jacobi"]).max() < 1e-7 * np.abs(sols["jacobi"]).max()
    # the spectral preconditioner removes the dt dependence that Jacobi suffers from
    assert its["fft"] < its["jacobi"] / (2 if dt == 1.0 else 5), its


def _single(L):
    return SpectralPreconditioner(L, precision="single")


@pytest.mark.parametrize("cg, prec", [(pcg_spectral, SpectralPreconditioner),
                                      (pcg_spectral_flexible, _single)],
                         ids=["double", "single-flexible"])
def test_fft_cg_error_decays_within_the_spectral_equivalence_bound(cg, prec):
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
        work5 = np.empty((5, b.size))
        exact = np.zeros_like(b)
        assert pcg_spectral(eta_c, eta_n, alpha, b, exact, 1e-13, 2000, P, work) > 0
        x = np.zeros_like(b)
        Pk = prec(L)
        Pk.set(alpha, float(np.sqrt(lo * hi)))
        work5 = work5[:4] if cg is pcg_spectral else work5
        assert cg(eta_c, eta_n, alpha, b, x, 1e-30, k, Pk, work5) == -1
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


def test_flexible_single_precision_cg_reaches_tight_tolerances():
    """The float32 preconditioner does not limit the attainable accuracy: the
    flexible CG converges to |r| <= 1e-11 |b| (the true residual of the assembled
    operator), in about as many iterations as the float64 one."""
    L = 64
    eta_c, eta_n = _dense_eta(L, seed=4, n=14)
    b = np.random.default_rng(9).standard_normal(2 * L * L)
    alpha = 1.0 / 16.0
    A = ViscousOperator(L).update(eta_c, eta_n, alpha)
    eta0 = float(np.sqrt(min(eta_c.min(), eta_n.min()) * max(eta_c.max(), eta_n.max())))
    its = {}
    for name, cg, P, nw in (("double", pcg_spectral, SpectralPreconditioner(L), 4),
                            ("single", pcg_spectral_flexible, _single(L), 5)):
        P.set(alpha, eta0)
        x = np.zeros_like(b)
        its[name] = cg(eta_c, eta_n, alpha, b, x, 1e-11, 500, P, np.empty((nw, b.size)))
        assert its[name] > 0
        assert np.linalg.norm(A @ x - b) < 2e-11 * np.linalg.norm(b), name
    assert its["single"] <= its["double"] + 2, its


def test_fft_precision_is_checked():
    with pytest.raises(ValueError, match="precision"):
        SpectralPreconditioner(16, precision="half")
    with pytest.raises(ValueError, match="fft_precision"):
        ViscousSolver(16, fft_precision="half")
