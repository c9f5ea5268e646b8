"""Temporal accuracy of the implicit step with variable viscosity: a manufactured
unsteady Stokes flow and the order of its error in dt, for both pressure corrections.

(The rotational correction's gain is a property of near-rigid particles in a fluid, not
of a smooth viscosity: here it shrinks the error by 1.2-1.6x only; on a dense
suspension it is 10-40x, which tests/test_fpd_dt.py checks.)"""
import numpy as np
import pytest

from fpd_fv.fluid import PROJECTIONS, Fluid
from fpd_fv.grid import Grid, Loc
from fpd_fv.operators import grad_center_to_faces, stress_div_faces_to_faces
from fpd_fv.viscous import ViscousSolver

L = 32
K = 2 * np.pi / L
CONTRAST = 50.0


def _eta():
    """Smooth static viscosity from 1 to CONTRAST (centres, nodes)."""
    g = Grid(L)

    def eta(x, y):
        s = 0.5 * (1 + np.sin(K * x + 0.3) * np.cos(K * y - 0.2))
        return 1.0 + (CONTRAST - 1.0) * s ** 2

    return eta(*g.mesh(Loc.CENTER)), eta(*g.mesh(Loc.NODE))


def _exact(t):
    """Discretely divergence-free velocity from a node stream function, a centre
    pressure, both smooth in t (period 200), and their time derivatives."""
    g = Grid(L)
    Xn, Yn = g.mesh(Loc.NODE)
    Xc, Yc = g.mesh(Loc.CENTER)
    a, da = 1 + 0.5 * np.sin(t / 30.0), 0.5 / 30.0 * np.cos(t / 30.0)
    b, db = np.cos(t / 45.0), -np.sin(t / 45.0) / 45.0
    psi0 = np.sin(K * Xn) * np.cos(2 * K * Yn + 0.4)
    psi1 = np.cos(K * Xn - 0.7) * np.sin(K * Yn)
    p0 = 1e-2 * np.cos(K * Xc + 0.1) * np.sin(K * Yc)

    def vel(psi):  # u on x-faces = d_y psi, v on y-faces = -d_x psi
        return np.roll(psi, -1, 1) - psi, -(np.roll(psi, -1, 0) - psi)

    u0, v0 = vel(psi0)
    u1, v1 = vel(psi1)
    return (a * u0 + b * u1, a * v0 + b * v1, (a + b) * p0,
            da * u0 + db * u1, da * v0 + db * v1, (da + db) * p0)


def _forcing(t, eta_c, eta_n):
    """f = rho dv/dt - D[eta] v + grad p of the exact fields (rho = 1), on the faces."""
    u, v, p, du, dv, _ = _exact(t)
    sx, sy = np.empty((L, L)), np.empty((L, L))
    gx, gy = np.empty((L, L)), np.empty((L, L))
    stress_div_faces_to_faces(u, v, eta_c, eta_n, sx, sy)
    grad_center_to_faces(p, gx, gy)
    return du - sx + gx, dv - sy + gy


def _error(n, projection, T=60.0):
    eta_c, eta_n = _eta()
    fl = Fluid(L, rho=1.0, scheme="implicit", advect=False,
               solver=ViscousSolver(L, kind="fft", rtol=1e-12, maxiter=2000),
               rotational=PROJECTIONS[projection])
    fl.u[:], fl.v[:], fl.p[:] = _exact(0.0)[:3]
    dt = T / n
    for k in range(n):
        fx, fy = _forcing(k * dt, eta_c, eta_n)
        fl.step(dt, eta_c, eta_n, fx, fy)
    u, v = _exact(T)[:2]
    return max(np.abs(fl.u - u).max(), np.abs(fl.v - v).max()) / np.abs(u).max()


@pytest.mark.parametrize("projection", ["standard", "rotational"])
def test_variable_viscosity_unsteady_stokes_is_second_order_in_dt(projection):
    ns = [8, 16, 32, 64]  # dt = 7.5 ... 0.94: dt eta_max / rho from 47 to 375
    errs = [_error(n, projection) for n in ns]
    slope = np.polyfit(np.log(ns), np.log(errs), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.15), errs
