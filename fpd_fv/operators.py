"""Numba stencils on the periodic MAC grid (see :mod:`fpd_fv.grid` for the diagram).

Every kernel is a pure ``@njit(cache=True)`` function over ``(L, L)`` float64 arrays
that writes into the output arrays it is given and allocates nothing.  The stencils of
the fluid step are parallel over lattice rows (Numba ``prange``): each row writes only
its own entries and none sums, so the result is the same bit for bit for any number
of threads.  Names say
where the input lives and where the result lands.  All differences are the
second-order central ones of the MAC scheme, in flux (conservative) form, so that
sums over the periodic lattice telescope: the domain sum of every divergence,
gradient and stress divergence is zero to round-off, which is what keeps the total
momentum exactly zero.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from . import threads  # noqa: F401 - chooses the threading layer first


@njit(cache=True, parallel=True)
def div_faces_to_center(u, v, out):
    """out[i,j] = (u[i+1,j] - u[i,j]) + (v[i,j+1] - v[i,j]): discrete divergence."""
    L = u.shape[0]
    for i in prange(L):
        ip = i + 1 if i + 1 < L else 0
        for j in range(L):
            jp = j + 1 if j + 1 < L else 0
            out[i, j] = (u[ip, j] - u[i, j]) + (v[i, jp] - v[i, j])


@njit(cache=True, parallel=True)
def grad_center_to_faces(p, outx, outy):
    """Gradient of a centre field onto x-faces (outx) and y-faces (outy)."""
    L = p.shape[0]
    for i in prange(L):
        im = i - 1 if i > 0 else L - 1
        for j in range(L):
            jm = j - 1 if j > 0 else L - 1
            outx[i, j] = p[i, j] - p[im, j]
            outy[i, j] = p[i, j] - p[i, jm]


@njit(cache=True, parallel=True)
def sub_grad_center_to_faces(p, scale, u, v):
    """u -= scale * d_x p (x-faces), v -= scale * d_y p (y-faces), in place."""
    L = p.shape[0]
    for i in prange(L):
        im = i - 1 if i > 0 else L - 1
        for j in range(L):
            jm = j - 1 if j > 0 else L - 1
            u[i, j] -= scale * (p[i, j] - p[im, j])
            v[i, j] -= scale * (p[i, j] - p[i, jm])


@njit(cache=True)
def stress_div_row(u, v, eta_c, eta_n, i, outx, outy):
    """Row ``i`` of :func:`stress_div_faces_to_faces` (x-faces (i, j+1/2) and y-faces
    (i+1/2, j) for every j).  Reads rows i-1, i, i+1 and writes row i only, so rows
    can be computed in parallel."""
    L = u.shape[0]
    ip = i + 1 if i + 1 < L else 0
    im = i - 1 if i > 0 else L - 1
    for j in range(L):
        jp = j + 1 if j + 1 < L else 0
        jm = j - 1 if j > 0 else L - 1
        # x-face (i, j+1/2)
        txx_r = 2.0 * eta_c[i, j] * (u[ip, j] - u[i, j])
        txx_l = 2.0 * eta_c[im, j] * (u[i, j] - u[im, j])
        txy_t = eta_n[i, jp] * ((u[i, jp] - u[i, j]) + (v[i, jp] - v[im, jp]))
        txy_b = eta_n[i, j] * ((u[i, j] - u[i, jm]) + (v[i, j] - v[im, j]))
        outx[i, j] = (txx_r - txx_l) + (txy_t - txy_b)
        # y-face (i+1/2, j)
        tyy_t = 2.0 * eta_c[i, j] * (v[i, jp] - v[i, j])
        tyy_b = 2.0 * eta_c[i, jm] * (v[i, j] - v[i, jm])
        txy_r = eta_n[ip, j] * ((u[ip, j] - u[ip, jm]) + (v[ip, j] - v[i, j]))
        txy_l = eta_n[i, j] * ((u[i, j] - u[i, jm]) + (v[i, j] - v[im, j]))
        outy[i, j] = (txy_r - txy_l) + (tyy_t - tyy_b)


@njit(cache=True, parallel=True)
def stress_div_faces_to_faces(u, v, eta_c, eta_n, outx, outy):
    """Divergence of the viscous stress eta (grad v + grad v^T), onto the faces.

    tau_xx = 2 eta_c d_x u and tau_yy = 2 eta_c d_y v live at centres,
    tau_xy = eta_n (d_y u + d_x v) at nodes; then
    outx = d_x tau_xx + d_y tau_xy  (x-faces),  outy = d_x tau_xy + d_y tau_yy (y-faces).
    This is the matrix-free twin of :class:`fpd_fv.viscous.ViscousOperator`.
    """
    for i in prange(u.shape[0]):
        stress_div_row(u, v, eta_c, eta_n, i, outx, outy)


@njit(cache=True, parallel=True)
def advection_faces_to_faces(u, v, outx, outy):
    """Conservative advection div(v v) of the face velocities, onto the faces.

    outx = d_x(u u) + d_y(v u) at x-faces, outy = d_x(u v) + d_y(v v) at y-faces, with
    u u and v v formed at centres and u v at nodes from two-point averages (the
    energy-conserving central MAC form).  The domain sums of outx and outy vanish.
    """
    L = u.shape[0]
    for i in prange(L):
        ip = i + 1 if i + 1 < L else 0
        im = i - 1 if i > 0 else L - 1
        for j in range(L):
            jp = j + 1 if j + 1 < L else 0
            jm = j - 1 if j > 0 else L - 1
            # x-face (i, j+1/2): centres (i+1/2) and (i-1/2); nodes (i, j+1) and (i, j)
            uc_r = 0.5 * (u[i, j] + u[ip, j])
            uc_l = 0.5 * (u[im, j] + u[i, j])
            un_t = 0.5 * (u[i, j] + u[i, jp])
            vn_t = 0.5 * (v[im, jp] + v[i, jp])
            un_b = 0.5 * (u[i, jm] + u[i, j])
            vn_b = 0.5 * (v[im, j] + v[i, j])
            outx[i, j] = (uc_r * uc_r - uc_l * uc_l) + (un_t * vn_t - un_b * vn_b)
            # y-face (i+1/2, j): centres (j+1/2) and (j-1/2); nodes (i+1, j) and (i, j)
            vc_t = 0.5 * (v[i, j] + v[i, jp])
            vc_b = 0.5 * (v[i, jm] + v[i, j])
            un_r = 0.5 * (u[ip, jm] + u[ip, j])
            vn_r = 0.5 * (v[i, j] + v[ip, j])
            un_l = 0.5 * (u[i, jm] + u[i, j])
            vn_l = 0.5 * (v[im, j] + v[i, j])
            outy[i, j] = (un_r * vn_r - un_l * vn_l) + (vc_t * vc_t - vc_b * vc_b)


@njit(cache=True)
def vorticity_faces_to_node(u, v, out):
    """omega = d_x v - d_y u at nodes."""
    L = u.shape[0]
    for i in range(L):
        im = i - 1 if i > 0 else L - 1
        for j in range(L):
            jm = j - 1 if j > 0 else L - 1
            out[i, j] = (v[i, j] - v[im, j]) - (u[i, j] - u[i, jm])


@njit(cache=True)
def dissipation_faces_to_center(u, v, eta_c, eta_n, out):
    """Viscous dissipation density 1/2 eta Gamma_ab Gamma_ab at centres.

    Gamma = grad v + grad v^T.  The diagonal part uses eta_c at the centre, the shear
    part averages eta_n Gamma_xy^2 over the four corner nodes, so the lattice sum
    equals u . (-D u) for the discrete stress operator D (energy identity).
    """
    L = u.shape[0]
    for i in range(L):
        ip = i + 1 if i + 1 < L else 0
        for j in range(L):
            jp = j + 1 if j + 1 < L else 0
            exx = u[ip, j] - u[i, j]
            eyy = v[i, jp] - v[i, j]
            s = 0.0
            for (a, b) in ((i, j), (ip, j), (i, jp), (ip, jp)):
                am = a - 1 if a > 0 else L - 1
                bm = b - 1 if b > 0 else L - 1
                g = (u[a, b] - u[a, bm]) + (v[a, b] - v[am, b])
                s += eta_n[a, b] * g * g
            out[i, j] = 2.0 * eta_c[i, j] * (exx * exx + eyy * eyy) + 0.25 * s
