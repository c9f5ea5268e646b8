"""The variable-viscosity operator and its solvers (fpd_fv.viscous): the matrix against the
stencil, AMG-preconditioned and fused Jacobi CG convergence, the translation modes, the
auto policy, and the warm start."""
import numpy as np
import pytest

from fpd_fv.operators import stress_div_faces_to_faces
from fpd_fv.viscous import ViscousOperator, ViscousSolver

from _fields import random_fields


@pytest.mark.parametrize("L", [6, 16])
def test_viscous_matrix_symmetric_positive_definite_and_matches_stencil(L):
    u, v, eta_c, eta_n = random_fields(L, 2)
    alpha = 0.3
    A = ViscousOperator(L).update(eta_c, eta_n, alpha)
    asym = abs(A - A.T).max()
    assert asym <= 1e-14 * abs(A).max()
    # matrix twin of the matrix-free stencil: A x = alpha x - D x
    dx, dy = np.empty((L, L)), np.empty((L, L))
    stress_div_faces_to_faces(u, v, eta_c, eta_n, dx, dy)
    x = np.concatenate([u.ravel(), v.ravel()])
    ref = alpha * x - np.concatenate([dx.ravel(), dy.ravel()])
    assert np.abs(A @ x - ref).max() < 1e-12 * np.abs(ref).max()
    # -D is positive semi-definite with exactly the two translations as null space:
    # the spectrum of A starts at alpha (twice), then strictly above it
    w = np.linalg.eigvalsh(A.toarray())
    assert w[0] == pytest.approx(alpha, rel=1e-10)
    assert w[1] == pytest.approx(alpha, rel=1e-10)
    assert w[2] > alpha * (1 + 1e-6)


# measured with the forward/backward Gauss-Seidel V-cycle: factor 0.24 and 16
# iterations to 1e-10 at dt = 1; 0.38 and 20 at dt = 8 (the stiffer system)
@pytest.mark.parametrize("dt,max_rho,max_its", [(1.0, 0.3, 18), (8.0, 0.42, 22)])
def test_amg_preconditioned_cg_converges_fast(dt, max_rho, max_its):
    # the viscosity field of a particle (contrast 50) at a large time step
    from fpd_fv.profile import Profiles

    L = 64
    prof = Profiles(L, np.array([8.96]), 1.0, 1.0, 50.0)
    prof.update(np.array([[30.3, 31.7]]))
    s = ViscousSolver(L, kind="amg", rtol=1e-10, maxiter=200, rebuild_eta_change=1.0)
    rng = np.random.default_rng(0)
    r = rng.standard_normal(2 * L * L)
    x = s.solve(prof.eta_c, prof.eta_n, 1.0, dt, 50.0, r)
    A = s.op.matrix
    assert np.linalg.norm(A @ x - r) < 1e-9 * np.linalg.norm(r)
    assert s.last_iters <= max_its
    rho, _ = average_convergence_factor(s.ml, A, r)
    assert rho < max_rho
    # the reused hierarchy on a moved particle still preconditions well, and CG sees
    # a symmetric preconditioner (it would stall otherwise)
    prof.update(np.array([[31.0, 31.7]]))
    x = s.solve(prof.eta_c, prof.eta_n, 1.0, dt, 50.0, r)
    assert s.n_builds == 1
    assert np.linalg.norm(s.op.matrix @ x - r) < 1e-9 * np.linalg.norm(r)
    assert s.last_iters <= max_its + 5


def test_solver_sets_translation_modes_exactly():
    L = 16
    _, _, eta_c, eta_n = random_fields(L, 6)
    r = np.random.default_rng(1).standard_normal(2 * L * L) + 3.0
    for kind in ("amg", "jacobi"):
        s = ViscousSolver(L, kind=kind, rtol=1e-3)
        x = s.solve(eta_c, eta_n, 1.0, 0.5, 50.0, r)
        n = L * L
        # mean(A x) = alpha mean(x) must equal mean(r) to round-off despite rtol=1e-3
        assert x[:n].mean() == pytest.approx(r[:n].mean() * 0.5, rel=1e-13)
        assert x[n:].mean() == pytest.approx(r[n:].mean() * 0.5, rel=1e-13)


@pytest.mark.parametrize("dt", [0.004, 4.0])
def test_fused_jacobi_cg_solves_and_its_iterations_do_not_grow_with_L(dt):
    from fpd_fv.profile import Profiles

    its = []
    for L in (64, 128):
        prof = Profiles(L, np.array([8.96]), 1.0, 1.0, 50.0)
        prof.update(np.array([[L / 2 + 0.3, L / 2 - 0.2]]))
        r = np.random.default_rng(4).standard_normal(2 * L * L)
        s = ViscousSolver(L, kind="jacobi", rtol=1e-10, maxiter=2000)
        x = s.solve(prof.eta_c, prof.eta_n, 1.0, dt, 50.0, r)
        A = ViscousOperator(L).update(prof.eta_c, prof.eta_n, 1.0 / dt)
        assert np.linalg.norm(A @ x - r) < 1e-9 * np.linalg.norm(r)
        its.append(s.last_iters)
    # rho/dt bounds the spectrum from below: the condition number, hence the count,
    # is set by dt and the viscosity contrast, not by the box size
    assert its[1] <= 1.15 * its[0], its


def test_auto_policy_uses_jacobi_at_small_and_fft_at_large_dt():
    # crossover measured on dense suspensions (docs/performance.md): Jacobi-CG's cheaper
    # iteration wins while dt eta_max / rho <= 100, FFT-CG's dt-independent count beyond
    s = ViscousSolver(128)
    assert s.choose(0.004, 1.0, 50.0, 1.0) == "jacobi"
    assert s.choose(1.0, 1.0, 50.0, 1.0) == "jacobi"
    assert s.choose(4.0, 1.0, 50.0, 1.0) == "fft"
    assert s.choose(2000.0, 1.0, 50.0, 1.0) == "fft"
    for kind in ("amg", "jacobi", "fft"):
        assert ViscousSolver(128, kind=kind).choose(4.0, 1.0, 50.0, 1.0) == kind


def test_warm_start_extrapolation_is_exact_for_quadratic_rates():
    """The initial guess is dt * g(t_new), g the quadratic through the last three
    solutions per unit time at their step ends: exact when g is quadratic in t, with
    unequal (adaptive) steps; with fewer than three, the last one rescaled."""
    sv = ViscousSolver(8, kind="jacobi")
    rng = np.random.default_rng(0)
    a, b, c = (rng.standard_normal(2 * 64) for _ in range(3))

    def g(t):
        return a + b * t + c * t * t

    r = np.zeros(2 * 64)
    assert np.array_equal(sv._warm_start(r, 0.5), r)
    t, dts = 0.0, [0.7, 1.1, 0.4]
    for k, h in enumerate(dts):
        t += h
        sv._finish(h * g(t), h, 1)
        if k == 0:
            np.testing.assert_allclose(sv._warm_start(r, 0.35), 0.35 / h * h * g(t))
    h = 0.9
    np.testing.assert_allclose(sv._warm_start(r, h), h * g(t + h), rtol=1e-12, atol=1e-12)


def average_convergence_factor(ml_solver, A, b):
    res = []
    x = ml_solver.solve(b, tol=1e-12, maxiter=8, residuals=res, accel="cg")
    res = np.asarray(res)
    return (res[-1] / res[0]) ** (1.0 / (len(res) - 1)), x
