"""Navier-Stokes step: analytic solutions and fitted convergence slopes."""
import numpy as np
import pytest

from fpd_fv.fluid import Fluid
from fpd_fv.grid import Grid, Loc
from fpd_fv.viscous import ViscousSolver


def slope(Ls, errs):
    return np.polyfit(np.log(Ls), np.log(errs), 1)[0]


def taylor_green_error(L, dt, scheme, U=1e-2, nu=1.0):
    """Max error of u after one e-folding of a Taylor-Green vortex (k = 2 pi / L)."""
    g = Grid(L)
    k = 2 * np.pi / L
    Xu, Yu = g.mesh(Loc.XFACE)
    Xv, Yv = g.mesh(Loc.YFACE)
    fl = Fluid(L, rho=1.0, scheme=scheme, solver=ViscousSolver(L, rtol=1e-12))
    fl.u[:] = U * np.sin(k * Xu) * np.cos(k * Yu)
    fl.v[:] = -U * np.cos(k * Xv) * np.sin(k * Yv)
    eta = np.full((L, L), nu)
    zero = np.zeros((L, L))
    T = 1.0 / (2 * nu * k * k)
    n = int(round(T / dt))
    for _ in range(n):
        fl.step(T / n, eta, eta, zero, zero)
    exact = U * np.sin(k * Xu) * np.cos(k * Yu) * np.exp(-2 * nu * k * k * T)
    return np.abs(fl.u - exact).max() / (U * np.exp(-1.0))


@pytest.mark.parametrize("scheme,dt", [("implicit", 0.02), ("explicit", 0.02)])
def test_taylor_green_second_order(scheme, dt):
    Ls = [16, 32, 64]
    errs = [taylor_green_error(L, dt, scheme) for L in Ls]
    assert slope(Ls, errs) == pytest.approx(-2.0, abs=0.1), errs
    assert errs[-1] < 2e-3


def test_taylor_green_nonlinear_is_exact_solution():
    # large amplitude: advection and pressure must balance as in the continuum
    L = 32
    lin = taylor_green_error(L, 0.02, "implicit", U=1e-4)
    nonlin = taylor_green_error(L, 0.02, "implicit", U=0.5)
    assert nonlin < 1.5 * lin + 1e-3


def _mms(L, contrast=10.0):
    """Manufactured steady problem alpha w - div[eta (grad w + grad w^T)] = f, periodic."""
    k = 2 * np.pi / L
    alpha = 0.05

    def eta(x, y):  # smooth, min 1, max `contrast`
        return 1.0 + (contrast - 1.0) * 0.5 * (1 + np.sin(k * x + 0.3) * np.cos(k * y - 0.2))

    def uf(x, y):
        return np.sin(k * x) * np.cos(2 * k * y + 0.4) + 0.3 * np.cos(k * y)

    def vf(x, y):
        return np.cos(k * x - 0.7) * np.sin(k * y) + 0.2 * np.sin(2 * k * x)

    h = 1e-3 * L / (2 * np.pi)

    def d(fun, x, y, axis):  # 4th-order central difference, error ~ (k h)^4 ~ 1e-12
        e = (h, 0.0) if axis == 0 else (0.0, h)
        f = lambda s: fun(x + s * e[0], y + s * e[1])  # noqa: E731
        return (-f(2) + 8 * f(1) - 8 * f(-1) + f(-2)) / (12 * h)

    def txx(x, y):
        return 2 * eta(x, y) * d(uf, x, y, 0)

    def tyy(x, y):
        return 2 * eta(x, y) * d(vf, x, y, 1)

    def txy(x, y):
        return eta(x, y) * (d(uf, x, y, 1) + d(vf, x, y, 0))

    g = Grid(L)
    Xu, Yu = g.mesh(Loc.XFACE)
    Xv, Yv = g.mesh(Loc.YFACE)
    fx = alpha * uf(Xu, Yu) - (d(txx, Xu, Yu, 0) + d(txy, Xu, Yu, 1))
    fy = alpha * vf(Xv, Yv) - (d(txy, Xv, Yv, 0) + d(tyy, Xv, Yv, 1))
    Xc, Yc = g.mesh(Loc.CENTER)
    Xn, Yn = g.mesh(Loc.NODE)
    return alpha, eta(Xc, Yc), eta(Xn, Yn), fx, fy, uf(Xu, Yu), vf(Xv, Yv)


def test_manufactured_variable_viscosity_second_order():
    Ls, errs = [16, 32, 64], []
    for L in Ls:
        alpha, eta_c, eta_n, fx, fy, ue, ve = _mms(L)
        assert eta_c.max() / eta_c.min() >= 9.5
        s = ViscousSolver(L, kind="amg", rtol=1e-12, maxiter=400)
        r = np.concatenate([fx.ravel(), fy.ravel()])
        x = s.solve(eta_c, eta_n, 1.0, 1.0 / alpha, eta_c.max(), r)
        n = L * L
        err = max(np.abs(x[:n].reshape(L, L) - ue).max(), np.abs(x[n:].reshape(L, L) - ve).max())
        errs.append(err)
    assert slope(Ls, errs) == pytest.approx(-2.0, abs=0.1), errs


def advected_shear_wave_error(L, dt, peclet=3.0, A=1e-3, nu=1.0):
    """Uniform stream U0 along x carrying a decaying shear wave v = A sin(k (x - U0 t)).

    U0 = peclet * nu * k, so that the wave travels the same phase k U0 T = peclet
    during the decay time T = 1 / (nu k^2) at every L (otherwise the central
    scheme's O(k^2) phase error accumulates over a travel that grows with L).
    """
    g = Grid(L)
    k = 2 * np.pi / L
    U0 = peclet * nu * k
    Xv, _ = g.mesh(Loc.YFACE)
    fl = Fluid(L, rho=1.0, scheme="implicit", solver=ViscousSolver(L, rtol=1e-12))
    fl.u[:] = U0
    fl.v[:] = A * np.sin(k * Xv)
    eta = np.full((L, L), nu)
    zero = np.zeros((L, L))
    T = 1.0 / (nu * k * k)
    n = int(round(T / dt))
    for _ in range(n):
        fl.step(T / n, eta, eta, zero, zero)
    exact = A * np.sin(k * (Xv - U0 * T)) * np.exp(-nu * k * k * T)
    assert np.abs(fl.u - U0).max() < 1e-12  # the stream is untouched
    return np.abs(fl.v - exact).max() / (A * np.exp(-1.0))


def test_advection_of_shear_wave_second_order():
    # Galilean check of the advection term: phase speed and decay of a shear wave
    Ls = [16, 32, 64]
    errs = [advected_shear_wave_error(L, dt=0.01) for L in Ls]
    assert slope(Ls, errs) == pytest.approx(-2.0, abs=0.15), errs
