"""FFT pressure projection on the periodic MAC grid.

The discrete Laplacian ``div_faces_to_center . grad_center_to_faces`` is diagonal in
the lattice Fourier basis with eigenvalues

    lambda(kx, ky) = -4 sin^2(pi kx / L) - 4 sin^2(pi ky / L),

so dividing by them inverts the *discrete* operator exactly and the projected velocity
is divergence-free to round-off (not merely to truncation error).

Incremental pressure correction: the predictor carries ``-grad p^n``; the projection
solves ``(dt/rho) lap phi = div u*``, sets ``u = u* - (dt/rho) grad phi`` and
``p^{n+1} = p^n + phi``.  At a steady state ``phi = 0``, so the steady solution has no
splitting error.
"""
from __future__ import annotations

import numpy as np
import scipy.fft as sfft

from .operators import div_faces_to_center, sub_grad_center_to_faces
from .threads import fft_workers


class Projector:
    """Projection onto discretely divergence-free face fields. Eigenvalues built once.

    ``workers``: threads of the FFTs (None: Numba's thread count at the call,
    :func:`fpd_fv.threads.fft_workers`)."""

    def __init__(self, L: int, workers: int | None = None):
        self.L = L
        self.workers = workers
        k = np.arange(L)
        ky = np.arange(L // 2 + 1)
        lam = -4.0 * np.sin(np.pi * k / L)[:, None] ** 2 - 4.0 * np.sin(np.pi * ky / L)[None, :] ** 2
        lam[0, 0] = 1.0  # the mean of phi is arbitrary; set to zero below
        self.inv_lam = 1.0 / lam
        self.inv_lam[0, 0] = 0.0
        self.div = np.empty((L, L))

    def solve_poisson(self, rhs: np.ndarray) -> np.ndarray:
        """phi with ``lap phi = rhs`` (zero mean; rhs must have zero mean)."""
        h = sfft.rfft2(rhs, workers=fft_workers(self.workers))
        h *= self.inv_lam
        return sfft.irfft2(h, s=rhs.shape, workers=fft_workers(self.workers))

    def project(self, u: np.ndarray, v: np.ndarray, dt_over_rho: float) -> np.ndarray:
        """Project (u, v) in place; return the pressure increment phi (centres)."""
        div_faces_to_center(u, v, self.div)
        phi = self.solve_poisson(self.div)
        phi *= 1.0 / dt_over_rho
        sub_grad_center_to_faces(phi, dt_over_rho, u, v)
        return phi
