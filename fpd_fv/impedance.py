"""The lone FPD probe's complex drag C*(omega) from the frequency-domain equations
(docs/physics.md §5.14): the unsteady-Stokes response of the probe's own lattice model,
without time stepping.

At small amplitude the FPD step (docs/physics.md §3) is a linear system about the fluid
at rest: the probe's viscosity field eta = eta_s + (eta_p - eta_s) phi does not change
(its translation leaves the drag alone), advection is of second order, and what is left
is the lattice's unsteady Stokes problem::

    i omega rho u^ - D[eta] u^ + G p^ = F^ (w - 1/L^2) e_x,      Div u^ = 0,
    V^ = w . u^,                  C* = (Omega'_0/Omega_0) F^ / V^,

with D[eta] the MAC stress divergence (:class:`fpd_fv.viscous.ViscousOperator`), G and
Div the gradient and divergence of :mod:`fpd_fv.operators`, w = phi^x_0/Omega^x_0 on
the x-faces (the probe's spreading weights, which are also its velocity average) and
the uniform counter force -F/L^2 of the method.  Solved directly (scipy's sparse LU) at
each omega, the pressure held at zero in one cell (its gauge; one divergence row, which
the others imply, left out) and, at omega = 0, the uniform flow the equations leave
free taken out (the method's total momentum is zero).

What it is for: the time-stepped oscillating drive of a lone probe must reach it as
dt -> 0 (tests/test_oscillatory.py), its omega -> 0 limit is the steady C_D^(1), and it
is the single-particle reference C*^(1)(omega) of a dense packing's frequency sweep.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["lone_probe_impedance", "divergence_matrix", "gradient_matrix"]


def _index(L):
    return np.arange(L * L).reshape(L, L)


def divergence_matrix(L: int) -> sp.csr_matrix:
    """Div as a (L^2, 2 L^2) matrix on the flat [u, v] of the faces, the same as
    :func:`fpd_fv.operators.div_faces_to_center`: (u[i+1,j] - u[i,j]) + (v[i,j+1] -
    v[i,j])."""
    c = _index(L)
    n = L * L
    ip = np.roll(c, -1, axis=0)  # entry (i, j) holds the index of (i + 1, j)
    jp = np.roll(c, -1, axis=1)
    rows = np.concatenate([c.ravel()] * 4)
    cols = np.concatenate([ip.ravel(), c.ravel(), n + jp.ravel(), n + c.ravel()])
    vals = np.concatenate([np.ones(n), -np.ones(n), np.ones(n), -np.ones(n)])
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, 2 * n))


def gradient_matrix(L: int) -> sp.csr_matrix:
    """G as a (2 L^2, L^2) matrix, the same as
    :func:`fpd_fv.operators.grad_center_to_faces`: p[i,j] - p[i-1,j] on the x-faces,
    p[i,j] - p[i,j-1] on the y-faces (G = -Div^T)."""
    c = _index(L)
    n = L * L
    im = np.roll(c, 1, axis=0)  # entry (i, j) holds the index of (i - 1, j)
    jm = np.roll(c, 1, axis=1)
    rows = np.concatenate([c.ravel(), c.ravel(), n + c.ravel(), n + c.ravel()])
    cols = np.concatenate([c.ravel(), im.ravel(), c.ravel(), jm.ravel()])
    vals = np.concatenate([np.ones(n), -np.ones(n), np.ones(n), -np.ones(n)])
    return sp.csr_matrix((vals, (rows, cols)), shape=(2 * n, n))


def lone_probe_impedance(case, omega) -> np.ndarray:
    """C*(omega) of the lone probe of ``case`` (an FPD case; its [system] phi and
    packing are ignored: the probe alone, at the origin of the method's start), for
    each omega [1/tau] > 0 of ``omega`` (a number or an array); complex, convention
    e^{i omega t}: C' the drag, C'' > 0 the inertia of the probe and of the fluid it
    moves.  omega = 0 gives the steady drag of the same lattice model."""
    from .config import Case
    from .start import build_method
    from .viscous import ViscousOperator

    if isinstance(case, dict):
        case = Case.from_dict(case)
    d = case.to_dict()
    d["system"]["phi"] = 0.0
    d["drive"] = {"mode": "force", "F": 0.1}
    lone = Case.from_dict(d)
    m, _, _ = build_method(lone)
    if not hasattr(m, "prof"):
        raise ValueError(f"lone_probe_impedance: method {lone.method!r} has no fluid")
    L = lone.system.L
    n = L * L
    prof = m.prof
    fx, fy = np.zeros((L, L)), np.zeros((L, L))
    prof.spread(np.array([[1.0, 0.0]] + [[0.0, 0.0]] * (m.N - 1)), fx, fy)
    w = np.concatenate([fx.ravel(), fy.ravel()])  # phi^x_0 / Omega^x_0 on the x-faces
    f = w.copy()
    f[:n] -= 1.0 / n  # the counter force
    visc = ViscousOperator(L).update(prof.eta_c, prof.eta_n, 0.0).tocsr().astype(complex)
    G = gradient_matrix(L).astype(complex)[:, 1:]  # p = 0 at the first cell (its gauge)
    Dv = divergence_matrix(L).astype(complex)[1:]  # the divergences sum to zero: one less
    ratio = m.Omega0p / m.Omega0
    out = []
    for om in np.atleast_1d(np.asarray(omega, dtype=float)):
        if not om >= 0.0:
            raise ValueError(f"omega = {om!r}: must be >= 0")
        A = visc + 1j * om * m.rho * sp.identity(2 * n, dtype=complex, format="csr")
        # at omega = 0 a uniform flow is free (and the momentum rows sum to zero): the
        # first u and v faces are held at 0 and the mean is taken out after the solve
        keep = (np.arange(2 * n) if om > 0.0
                else np.setdiff1d(np.arange(2 * n), [0, n]))
        K = sp.bmat([[A[keep][:, keep], G[keep]], [Dv[:, keep], None]], format="csc")
        x = spla.spsolve(K, np.concatenate([f[keep], np.zeros(n - 1)]).astype(complex))
        u = np.zeros(2 * n, dtype=complex)
        u[keep] = x[:keep.size]
        if om == 0.0:  # the method keeps the total momentum at zero
            u[:n] -= u[:n].mean()
            u[n:] -= u[n:].mean()
        out.append(ratio / (w @ u))
    out = np.array(out)
    return out if np.ndim(omega) else out[0]
