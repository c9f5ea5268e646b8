"""The FFT preconditioner of the viscous CG (the exact inverse of the constant-viscosity
operator) and the fused CG kernels that use it (docs/physics.md §7.5)."""
from __future__ import annotations

import logging

import numpy as np
from numba import njit, prange

from . import threads  # noqa: F401 - chooses the threading layer first
from .threads import fft_workers
from .viscous_kernels import _apply, _apply_row_dot

log = logging.getLogger("fpd_fv")

#: precisions of the FFT preconditioner (:class:`SpectralPreconditioner`)
FFT_PRECISIONS = ("single", "double")
#: the smallest lattice whose two velocity components are transformed on two threads at
#: once (one ``scipy.fft`` call each, side by side) when two or more threads are asked
#: for; below it each transform runs on one worker, because a second one costs more
#: than it saves (docs/performance.md, "Threads", round 3)
SPLIT_MIN_L = 384
#: the largest condition number 1 + 16 eta0/alpha of the FFT preconditioner applied
#: in float32 (eps32 x 1e5 = 6e-3 of its smallest eigenvalue; see
#: :meth:`SpectralPreconditioner.set`)
SINGLE_KAPPA_MAX = 1e5

@njit(cache=True, parallel=True)
def _spectral_apply(ru, rv, dx, dy, inv_a, c, out_u, out_v):
    """In Fourier space: z = (r - eta0 c conj(d) (d . r)) / a, component-wise over k.

    ``dx, dy`` are the symbols d of the face-to-centre divergence (not spacings),
    ``inv_a`` = 1/(alpha +
    eta0 |d|^2) (the transverse eigenvalue) and ``c`` = eta0 / (alpha + 2 eta0 |d|^2)
    (the longitudinal part): the exact inverse of ``alpha - D[eta0]``.
    """
    m, k = ru.shape
    for i in prange(m):
        for j in range(k):
            s = dx[i, j] * ru[i, j] + dy[i, j] * rv[i, j]
            w = c[i, j] * s
            out_u[i, j] = (ru[i, j] - dx[i, j].conjugate() * w) * inv_a[i, j]
            out_v[i, j] = (rv[i, j] - dy[i, j].conjugate() * w) * inv_a[i, j]


class SpectralPreconditioner:
    """Exact inverse of the constant-viscosity operator ``alpha I - D[eta0]`` by FFT.

    With a uniform viscosity the MAC stress divergence is ``eta0 (lap + grad div)``
    exactly, so in the lattice Fourier basis (divergence symbol ``d_x = e^{i theta_x}
    - 1``, gradient ``-conj(d)``) the operator is the 2 x 2 Hermitian matrix
    ``(alpha + eta0 |d|^2) I + eta0 conj(d) d^T``: eigenvalue ``alpha + eta0 |d|^2`` on
    transverse (divergence-free) modes and ``alpha + 2 eta0 |d|^2`` on longitudinal
    ones.  Its inverse is symmetric positive definite for alpha > 0, so it is a valid CG
    preconditioner for the variable-viscosity operator, whose spectrum it brackets:
    ``min(1, eta_min/eta0) <= x.A x / x.P x <= max(1, eta_max/eta0)``.

    Cost of one application: two real 2D FFTs and two inverse ones of L x L.

    ``precision="single"`` does the transforms and the symbol products in float32:
    P^-1 plus a perturbation of norm ~eps32 |P^-1|, still symmetric positive definite
    to that round-off while the condition number ``1 + 16 eta0/alpha`` stays below
    :data:`SINGLE_KAPPA_MAX` (beyond it the transforms are done in float64).  The CG
    that uses it, :func:`pcg_spectral_flexible`, takes the Polak-Ribiere form of
    beta, which tolerates a preconditioner symmetric only to round-off, and reaches
    the same tolerances as the float64 one.  ``"double"`` is the exact inverse.
    """

    def __init__(self, L: int, workers: int | None = None, precision: str = "double"):
        if precision not in FFT_PRECISIONS:
            raise ValueError(f"precision must be one of {FFT_PRECISIONS}, got {precision!r}")
        self.L = L
        self.workers = workers
        self.precision = precision
        tx = 2.0 * np.pi * np.arange(L) / L
        ty = 2.0 * np.pi * np.arange(L // 2 + 1) / L
        shape = (L, L // 2 + 1)
        self.div_symbol_x = np.ascontiguousarray(
            np.broadcast_to((np.exp(1j * tx) - 1.0)[:, None], shape))
        self.div_symbol_y = np.ascontiguousarray(
            np.broadcast_to((np.exp(1j * ty) - 1.0)[None, :], shape))
        self.d2 = (np.abs(self.div_symbol_x) ** 2 + np.abs(self.div_symbol_y) ** 2)
        self._key = None
        self._pool = None  # the helper thread of the split transforms (_helper)
        self._zh = np.empty((2, L, L // 2 + 1), complex)
        #: whether the current (alpha, eta0) runs in float32 (see :meth:`set`)
        self.single = False
        if precision == "single":
            self._dx32 = self.div_symbol_x.astype(np.complex64)
            self._dy32 = self.div_symbol_y.astype(np.complex64)
            self._zh32 = np.empty((2, L, L // 2 + 1), np.complex64)
            self._r32 = np.empty((2, L, L), np.float32)

    def set(self, alpha: float, eta0: float):
        """Use ``alpha I - D[eta0]`` (symbols rebuilt only when alpha or eta0 change)."""
        key = (float(alpha), float(eta0))
        if key != self._key:
            self.inv_a = 1.0 / (alpha + eta0 * self.d2)
            self.c = eta0 / (alpha + 2.0 * eta0 * self.d2)
            # float32 round-off perturbs P^-1 by ~eps32 |P^-1| = eps32 / alpha, which
            # stays far below its smallest eigenvalue 1/(alpha + 16 eta0) (so that
            # the perturbed preconditioner is still positive definite) while the
            # condition number 1 + 16 eta0/alpha is below SINGLE_KAPPA_MAX; beyond
            # (dt eta0/rho > ~6000) the transforms stay in float64
            self.single = (self.precision == "single"
                           and 1.0 + 16.0 * eta0 / alpha <= SINGLE_KAPPA_MAX)
            if self.single:
                self._inv_a32 = self.inv_a.astype(np.float32)
                self._c32 = self.c.astype(np.float32)
            self._key = key

    def apply(self, r: np.ndarray, out: np.ndarray) -> np.ndarray:
        """out = P^-1 r for flat r = [u, v] (2 L^2)."""
        z = out.reshape(2, self.L, self.L)
        for k, zk in enumerate(self._transform(r)):
            z[k] = zk
        return out

    def _split(self) -> bool:
        """Whether the two components are transformed side by side on two threads."""
        return self.L >= SPLIT_MIN_L and fft_workers(self.workers) >= 2

    def _transform(self, r):
        """P^-1 r as its two (L, L) components, in the working precision.

        The forward transforms, the symbol products and the inverse transforms follow
        each other; with two or more threads on a large lattice (:meth:`_split`) the
        u and v transforms run at once, one on this thread and one on a helper thread
        (``scipy.fft`` releases the GIL), each on one worker: each 1D transform is
        computed as in the batched (2, L, L) call, so the bits do not change.
        """
        import scipy.fft as sfft

        L = self.L
        if self.single:
            src = self._r32
            src[...] = r.reshape(2, L, L)
            zh = self._zh32
            symbols = (self._dx32, self._dy32, self._inv_a32, self._c32)
        else:
            src = r.reshape(2, L, L)
            zh = self._zh
            symbols = (self.div_symbol_x, self.div_symbol_y, self.inv_a, self.c)
        w = fft_workers(self.workers)
        if not self._split():
            rh = sfft.rfft2(src, workers=w)
            _spectral_apply(rh[0], rh[1], *symbols, zh[0], zh[1])
            return sfft.irfft2(zh, s=(L, L), workers=w, overwrite_x=True)
        half = max(1, w // 2)  # each component on half the threads
        pool = self._helper()
        later = pool.submit(sfft.rfft2, src[1], workers=half)
        try:
            ru = sfft.rfft2(src[0], workers=half)
        finally:  # never leave the helper writing into a buffer the next call reuses
            rv = later.result()
        _spectral_apply(ru, rv, *symbols, zh[0], zh[1])
        later = pool.submit(sfft.irfft2, zh[1], s=(L, L), workers=half, overwrite_x=True)
        try:
            zu = sfft.irfft2(zh[0], s=(L, L), workers=half, overwrite_x=True)
        finally:
            zv = later.result()
        return zu, zv

    def _helper(self):
        """This preconditioner's own helper thread (started on first use; it ends
        with the preconditioner), so that simulations in separate threads do not
        queue behind one another."""
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(1, thread_name_prefix="fpd_fv-fft")
        return self._pool

    def apply_dots(self, r, r_old, out):
        """out = P^-1 r (float64, flat) and return (r . out, r_old . out), fused."""
        zu, zv = self._transform(r)
        return _store_dots(zu.reshape(-1), zv.reshape(-1), r, r_old, out, 2 * self.L)


# The kernels of the flexible CG are parallel over the 2 L rows of length L of a flat
# face vector (Numba prange); each dot product is summed within a row, then over the
# rows in row order, so the result is the same bit for bit for any number of threads.

@njit(cache=True, parallel=True)
def _store_dots(zu, zv, r, r_old, out, m):
    """out = [zu, zv] (any float type, flat halves) and the dot products r . out,
    r_old . out, summed over the m = 2 L rows in row order."""
    w = out.size // m
    h = zu.size
    part = np.empty((2, m))
    for i in prange(m):
        s = 0.0
        so = 0.0
        for k in range(i * w, (i + 1) * w):
            zk = np.float64(zu[k]) if k < h else np.float64(zv[k - h])
            out[k] = zk
            s += r[k] * zk
            so += r_old[k] * zk
        part[0, i] = s
        part[1, i] = so
    s = 0.0
    so = 0.0
    for i in range(m):
        s += part[0, i]
        so += part[1, i]
    return s, so


@njit(cache=True, parallel=True)
def _apply_dot(eta_c, eta_n, alpha, x, out):
    """out = alpha x - D[eta] x (as :func:`_apply`) and return x . out, fused."""
    L = eta_c.shape[0]
    part = np.empty(L)
    for i in prange(L):
        part[i] = _apply_row_dot(eta_c, eta_n, alpha, x, out, i)
    s = 0.0
    for i in range(L):
        s += part[i]
    return s


@njit(cache=True, parallel=True)
def _cg_step_keep(x, r, r_old, p, q, a, m):
    """r_old = r; x += a p, r -= a q; returns r.r (one fused pass over m = 2 L rows)."""
    w = x.size // m
    part = np.empty(m)
    for i in prange(m):
        s = 0.0
        for k in range(i * w, (i + 1) * w):
            x[k] += a * p[k]
            rk = r[k]
            r_old[k] = rk
            rk -= a * q[k]
            r[k] = rk
            s += rk * rk
        part[i] = s
    s = 0.0
    for i in range(m):
        s += part[i]
    return s


@njit(cache=True)
def _cg_step(x, r, p, q, a):
    """x += a p, r -= a q; returns r.r (one fused pass)."""
    s = 0.0
    for k in range(x.size):
        x[k] += a * p[k]
        rk = r[k] - a * q[k]
        r[k] = rk
        s += rk * rk
    return s


@njit(cache=True, parallel=True)
def _cg_direction(p, z, beta):
    """p = z + beta p."""
    for k in prange(p.size):
        p[k] = z[k] + beta * p[k]


@njit(cache=True)
def _dot(a, b):
    s = 0.0
    for k in range(a.size):
        s += a[k] * b[k]
    return s


def pcg_spectral(eta_c, eta_n, alpha, b, x, rtol, maxiter, prec, work):
    """CG for ``(alpha - D[eta]) x = b`` preconditioned by a :class:`SpectralPreconditioner`.

    x holds the initial guess on entry and the solution on exit; ``work`` is (4, b.size).
    Stops when |r| <= rtol |b|; returns the number of iterations (-1 at maxiter).
    One iteration: one stencil pass (:func:`_apply`), one preconditioner application
    (4 real FFTs), two fused vector passes and one dot product.
    """
    r, z, p, q = work
    _apply(eta_c, eta_n, alpha, x, q)
    np.subtract(b, q, out=r)
    tol2 = rtol * rtol * _dot(b, b)
    rr = _dot(r, r)
    if rr <= tol2:
        return 0
    prec.apply(r, z)
    p[:] = z
    rz = _dot(r, z)
    it = 0
    while True:
        if it >= maxiter:
            return -1
        _apply(eta_c, eta_n, alpha, p, q)
        rr = _cg_step(x, r, p, q, rz / _dot(p, q))
        it += 1
        if rr <= tol2:
            return it
        prec.apply(r, z)
        rz_new = _dot(r, z)
        _cg_direction(p, z, rz_new / rz)
        rz = rz_new


def pcg_spectral_flexible(eta_c, eta_n, alpha, b, x, rtol, maxiter, prec, work):
    """:func:`pcg_spectral` in fused passes with the Polak-Ribiere beta
    ``(r_new - r_old) . z_new / (r_old . z_old)``, for a preconditioner that is
    symmetric only to its round-off (``SpectralPreconditioner(precision="single")``);
    with an exactly symmetric one it is the same iteration in exact arithmetic.

    ``work`` is (5, b.size).  One iteration: one fused stencil pass with its dot
    product, one fused update with r.r, one preconditioner application with both its
    dot products, one direction update.
    """
    r, z, p, q, r_old = work
    _apply(eta_c, eta_n, alpha, x, q)
    np.subtract(b, q, out=r)
    tol2 = rtol * rtol * _dot(b, b)
    rr = _dot(r, r)
    if rr <= tol2:
        return 0
    r_old.fill(0.0)
    rz, _ = prec.apply_dots(r, r_old, z)
    p[:] = z
    it = 0
    while True:
        if it >= maxiter:
            return -1
        pq = _apply_dot(eta_c, eta_n, alpha, p, q)
        rr = _cg_step_keep(x, r, r_old, p, q, rz / pq, 2 * eta_c.shape[0])
        it += 1
        if rr <= tol2:
            return it
        rz_new, rz_old = prec.apply_dots(r, r_old, z)
        _cg_direction(p, z, (rz_new - rz_old) / rz)
        rz = rz_new
