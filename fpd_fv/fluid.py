"""Incompressible variable-viscosity Navier-Stokes step on the periodic MAC grid.

    rho (d_t v + v.grad v) = -grad p + div[eta (grad v + grad v^T)] + f,   div v = 0

One step, given the face force density f and the viscosity eta (centres, nodes):

    r   = -rho div(v v)^n + D[eta] v^n - grad p^n + f               (momentum residual)
    dv  = (rho/dt - D[eta])^{-1} r      "implicit": backward-Euler stress, explicit rest
    dv  = (dt/rho) r                     "explicit": forward Euler (published scheme)
    v*  = v^n + dv;  (dt/rho) lap phi = div v*;  v^{n+1} = v* - (dt/rho) grad phi
    p^{n+1} = p^n + phi                  (incremental pressure correction)

At a steady state r = 0, so dv = 0 and phi = 0 whatever dt or the solver tolerance:
the steady solution carries no splitting or iteration error.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .operators import advection_faces_to_faces, grad_center_to_faces, stress_div_faces_to_faces
from .poisson import Projector
from .viscous import ViscousSolver

SCHEMES = ("implicit", "explicit")


@njit(cache=True)
def _residual(nx, ny, dx, dy, gx, gy, fx, fy, rho, out):
    """out = [-rho n + D v - grad p + f] flattened as [x-faces, y-faces]."""
    L = nx.shape[0]
    n = L * L
    for i in range(L):
        for j in range(L):
            out[i * L + j] = -rho * nx[i, j] + dx[i, j] - gx[i, j] + fx[i, j]
            out[n + i * L + j] = -rho * ny[i, j] + dy[i, j] - gy[i, j] + fy[i, j]


@njit(cache=True)
def _add_increment(u, v, dvel, scale):
    L = u.shape[0]
    n = L * L
    for i in range(L):
        for j in range(L):
            u[i, j] += scale * dvel[i * L + j]
            v[i, j] += scale * dvel[n + i * L + j]


class Fluid:
    """Velocity (u on x-faces, v on y-faces), pressure (centres) and the step.

    Parameters
    ----------
    L : int, lattice size
    rho : fluid density
    scheme : "implicit" or "explicit"
    solver : ViscousSolver or None (built with defaults when None)
    advect : include the advection term (False gives the unsteady Stokes equation)
    """

    def __init__(self, L, rho=1.0, scheme="implicit", solver=None, advect=True):
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {scheme!r}")
        self.L, self.rho, self.scheme, self.advect = L, float(rho), scheme, advect
        shape = (L, L)
        self.u, self.v, self.p = np.zeros(shape), np.zeros(shape), np.zeros(shape)
        self.nx, self.ny = np.zeros(shape), np.zeros(shape)
        self.dx, self.dy = np.zeros(shape), np.zeros(shape)  # D[eta] v: the stress that acted
        self.gx, self.gy = np.zeros(shape), np.zeros(shape)  # grad p^{n+1}
        self.r = np.zeros(2 * L * L)
        self.proj = Projector(L)
        self.solver = solver if solver is not None else ViscousSolver(L)
        self.last_iters = 0
        self.last_kind = scheme

    def momentum(self):
        """Total momentum (rho sum u, rho sum v) over the faces."""
        return self.rho * self.u.sum(), self.rho * self.v.sum()

    def max_speed(self):
        return max(np.abs(self.u).max(), np.abs(self.v).max())

    def step(self, dt, eta_c, eta_n, fx, fy, eta_p=None):
        """Advance (u, v, p) by dt under force density (fx, fy) and viscosity eta.

        After the call ``self.dx, self.dy`` hold the stress divergence that acted in
        the step (at v* for the implicit scheme, v^n for the explicit one) and
        ``self.gx, self.gy`` the gradient of p^{n+1}.
        """
        u, v, rho = self.u, self.v, self.rho
        if self.advect:
            advection_faces_to_faces(u, v, self.nx, self.ny)
        stress_div_faces_to_faces(u, v, eta_c, eta_n, self.dx, self.dy)
        grad_center_to_faces(self.p, self.gx, self.gy)
        _residual(self.nx, self.ny, self.dx, self.dy, self.gx, self.gy, fx, fy, rho, self.r)
        if self.scheme == "implicit":
            ep = float(eta_p) if eta_p is not None else float(max(eta_c.max(), eta_n.max()))
            dvel = self.solver.solve(eta_c, eta_n, rho, dt, ep, self.r)
            _add_increment(u, v, dvel, 1.0)
            stress_div_faces_to_faces(u, v, eta_c, eta_n, self.dx, self.dy)
            self.last_iters, self.last_kind = self.solver.last_iters, self.solver.last_kind
        else:
            _add_increment(u, v, self.r, dt / rho)
            self.last_iters, self.last_kind = 0, "explicit"
        phi = self.proj.project(u, v, dt / rho)
        self.p += phi
        grad_center_to_faces(self.p, self.gx, self.gy)
