"""The implicit variable-viscosity momentum operator and its solver.

The semi-implicit step solves, for the velocity increment ``x = (du, dv)``,

    A x = r,   A = (rho/dt) I - D[eta],

where ``D[eta] w = div[ eta (grad w + grad w^T) ]`` is the MAC stress divergence of
:func:`fpd_fv.operators.stress_div_faces_to_faces` (eta at centres and nodes).  ``-D``
is symmetric positive semi-definite (it is ``S^T W S`` with S the strain-rate
stencils and W the positive viscosities), its null space on the periodic lattice is
the two uniform translations, so A is symmetric positive definite for dt > 0.

Unknowns are ordered ``[u.ravel(), v.ravel()]`` (C order, index ``i*L + j``).  The CSR
pattern (9 entries a row, columns sorted) is built once; each step only refills the
data array from eta, in a Numba kernel.

Solvers (:class:`ViscousSolver`), all CG on the symmetric positive definite A:

- preconditioned by the exact FFT inverse of the *constant*-viscosity operator
  ``(rho/dt) I - D[eta0]`` (:class:`SpectralPreconditioner`).  Since ``-D[eta]`` lies
  between ``eta_min`` and ``eta_max`` times ``-D[1]``, the preconditioned condition
  number is at most ``eta_max/eta_min`` for every dt: the iteration count barely grows
  with dt, which is what makes large time steps cheap;
- preconditioned by the diagonal (a fused, matrix-free Numba kernel; the cheapest
  iteration, but its count grows with ``dt eta_max/rho``);
- preconditioned by a pyamg smoothed-aggregation V-cycle whose hierarchy is built once
  and reused while eta has
changed by less than ``rebuild_eta_change * eta_p`` anywhere and the iteration count
stays below ``rebuild_iter_factor`` times the count right after the last build.  On
reuse only the level-0 matrix is swapped (symmetric Gauss-Seidel smoothers read it at
call time), which keeps the preconditioner symmetric (forward sweeps before,
backward sweeps after the coarse correction): pyamg's ``change_solve_matrix``
would rebuild a forward-sweep smoother and break CG.

The uniform (translation)
components of the solution are set exactly afterwards, since they are eigenvectors
of A with eigenvalue rho/dt; that keeps total momentum exact whatever the CG
tolerance.
"""
from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit, prange

from . import threads  # noqa: F401 - chooses the threading layer first

from .operators import stress_div_faces_to_faces, stress_div_row
from .threads import fft_workers

log = logging.getLogger("fpd_fv")

#: precisions of the FFT preconditioner (:class:`SpectralPreconditioner`)
FFT_PRECISIONS = ("single", "double")
#: the largest condition number 1 + 16 eta0/alpha of the FFT preconditioner applied
#: in float32 (eps32 x 1e5 = 6e-3 of its smallest eigenvalue; see
#: :meth:`SpectralPreconditioner.set`)
SINGLE_KAPPA_MAX = 1e5


@njit(cache=True)
def _fill_rows(eta_c, eta_n, alpha, indices, data, write_indices):
    """Write the 9 (column, value) pairs of each row, sorted by column."""
    L = eta_c.shape[0]
    n = L * L
    cols = np.empty(9, np.int64)
    vals = np.empty(9, np.float64)
    for i in range(L):
        ip = i + 1 if i + 1 < L else 0
        im = i - 1 if i > 0 else L - 1
        for j in range(L):
            jp = j + 1 if j + 1 < L else 0
            jm = j - 1 if j > 0 else L - 1
            for comp in range(2):
                if comp == 0:  # u row at x-face (i, j+1/2)
                    r = i * L + j
                    cr, cl = eta_c[i, j], eta_c[im, j]
                    nt, nb = eta_n[i, jp], eta_n[i, j]
                    cols[0] = r; vals[0] = alpha + 2.0 * (cr + cl) + nt + nb
                    cols[1] = ip * L + j; vals[1] = -2.0 * cr
                    cols[2] = im * L + j; vals[2] = -2.0 * cl
                    cols[3] = i * L + jp; vals[3] = -nt
                    cols[4] = i * L + jm; vals[4] = -nb
                    cols[5] = n + i * L + jp; vals[5] = -nt
                    cols[6] = n + im * L + jp; vals[6] = nt
                    cols[7] = n + i * L + j; vals[7] = nb
                    cols[8] = n + im * L + j; vals[8] = -nb
                else:  # v row at y-face (i+1/2, j)
                    r = n + i * L + j
                    ct, cb = eta_c[i, j], eta_c[i, jm]
                    nr, nl = eta_n[ip, j], eta_n[i, j]
                    cols[0] = r; vals[0] = alpha + 2.0 * (ct + cb) + nr + nl
                    cols[1] = n + ip * L + j; vals[1] = -nr
                    cols[2] = n + im * L + j; vals[2] = -nl
                    cols[3] = n + i * L + jp; vals[3] = -2.0 * ct
                    cols[4] = n + i * L + jm; vals[4] = -2.0 * cb
                    cols[5] = ip * L + j; vals[5] = -nr
                    cols[6] = ip * L + jm; vals[6] = nr
                    cols[7] = i * L + j; vals[7] = nl
                    cols[8] = i * L + jm; vals[8] = -nl
                # insertion sort by column (9 entries, all distinct for L >= 3)
                for a in range(1, 9):
                    c = cols[a]
                    w = vals[a]
                    b = a - 1
                    while b >= 0 and cols[b] > c:
                        cols[b + 1] = cols[b]
                        vals[b + 1] = vals[b]
                        b -= 1
                    cols[b + 1] = c
                    vals[b + 1] = w
                base = 9 * r
                for a in range(9):
                    data[base + a] = vals[a]
                    if write_indices:
                        indices[base + a] = cols[a]


@njit(cache=True)
def _apply(eta_c, eta_n, alpha, x, out):
    """out = alpha x - D[eta] x for flat x = [u, v] (matrix-free twin of the CSR rows)."""
    L = eta_c.shape[0]
    n = L * L
    u = x[:n].reshape(L, L)
    v = x[n:].reshape(L, L)
    ox = out[:n].reshape(L, L)
    oy = out[n:].reshape(L, L)
    stress_div_faces_to_faces(u, v, eta_c, eta_n, ox, oy)
    for k in range(2 * n):
        out[k] = alpha * x[k] - out[k]


@njit(cache=True)
def _diagonal_row(eta_c, eta_n, alpha, i, out):
    """Row i (u and v entries) of the diagonal of A into flat ``out``."""
    L = eta_c.shape[0]
    n = L * L
    ip = i + 1 if i + 1 < L else 0
    im = i - 1 if i > 0 else L - 1
    for j in range(L):
        jp = j + 1 if j + 1 < L else 0
        jm = j - 1 if j > 0 else L - 1
        out[i * L + j] = alpha + 2.0 * (eta_c[i, j] + eta_c[im, j]) + eta_n[i, jp] + eta_n[i, j]
        out[n + i * L + j] = alpha + eta_n[ip, j] + eta_n[i, j] + 2.0 * (eta_c[i, j] + eta_c[i, jm])


@njit(cache=True)
def _diagonal(eta_c, eta_n, alpha, out):
    for i in range(eta_c.shape[0]):
        _diagonal_row(eta_c, eta_n, alpha, i, out)


@njit(cache=True, parallel=True)
def pcg_jacobi(eta_c, eta_n, alpha, b, x, rtol, maxiter, r, z, p, q, dinv, part):
    """Diagonally preconditioned CG for ``(alpha - D[eta]) x = b``, all in one kernel.

    x holds the initial guess on entry and the solution on exit; r, z, p, q, dinv are
    work arrays of the size of b, ``part`` one of shape (3, L).  Stops when
    |r| <= rtol |b|; returns the number of iterations (-1 if maxiter was reached).
    Matrix-free: one stencil pass a matrix-vector product, no matrix read from memory.

    Parallel over lattice rows (Numba ``prange``; three parallel regions an
    iteration).  Every row writes only its own entries, and every dot product is
    summed row by row into ``part`` and then over the rows in a fixed order, so the
    result is bit-for-bit the same for any number of threads.
    """
    L = eta_c.shape[0]
    n = L * L
    qu = q[:n].reshape(L, L)
    qv = q[n:].reshape(L, L)
    xu = x[:n].reshape(L, L)
    xv = x[n:].reshape(L, L)
    # r = b - A x, z = M^-1 r, p = z, and the three starting dot products
    for i in prange(L):
        _diagonal_row(eta_c, eta_n, alpha, i, dinv)
        stress_div_row(xu, xv, eta_c, eta_n, i, qu, qv)
        sb = 0.0
        sr = 0.0
        sz = 0.0
        for c in range(2):
            o = c * n + i * L
            for k in range(o, o + L):
                dinv[k] = 1.0 / dinv[k]
                rk = b[k] - (alpha * x[k] - q[k])
                r[k] = rk
                zk = dinv[k] * rk
                z[k] = zk
                p[k] = zk
                sb += b[k] * b[k]
                sr += rk * rk
                sz += rk * zk
        part[0, i] = sb
        part[1, i] = sr
        part[2, i] = sz
    bb = 0.0
    rr = 0.0
    rz = 0.0
    for i in range(L):
        bb += part[0, i]
        rr += part[1, i]
        rz += part[2, i]
    tol2 = rtol * rtol * bb
    it = 0
    while rr > tol2:
        if it >= maxiter:
            return -1
        # q = A p and p.q
        for i in prange(L):
            part[0, i] = _apply_row_dot(eta_c, eta_n, alpha, p, q, i)
        pq = 0.0
        for i in range(L):
            pq += part[0, i]
        a = rz / pq
        # x += a p, r -= a q, z = M^-1 r and the new r.r, r.z
        for i in prange(L):
            sr = 0.0
            sz = 0.0
            for c in range(2):
                o = c * n + i * L
                for k in range(o, o + L):
                    x[k] += a * p[k]
                    rk = r[k] - a * q[k]
                    r[k] = rk
                    zk = dinv[k] * rk
                    z[k] = zk
                    sr += rk * rk
                    sz += rk * zk
            part[1, i] = sr
            part[2, i] = sz
        rr = 0.0
        rz_new = 0.0
        for i in range(L):
            rr += part[1, i]
            rz_new += part[2, i]
        beta = rz_new / rz
        rz = rz_new
        for i in prange(L):
            for c in range(2):
                o = c * n + i * L
                for k in range(o, o + L):
                    p[k] = z[k] + beta * p[k]
        it += 1
    return it


@njit(cache=True)
def _spectral_apply(ru, rv, dx, dy, inv_a, c, out_u, out_v):
    """In Fourier space: z = (r - eta0 c conj(d) (d . r)) / a, component-wise over k.

    ``dx, dy`` are the symbols d of the face-to-centre divergence (not spacings),
    ``inv_a`` = 1/(alpha +
    eta0 |d|^2) (the transverse eigenvalue) and ``c`` = eta0 / (alpha + 2 eta0 |d|^2)
    (the longitudinal part): the exact inverse of ``alpha - D[eta0]``.
    """
    m, k = ru.shape
    for i in range(m):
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
        import scipy.fft as sfft

        out.reshape(2, self.L, self.L)[...] = self._transform(r)
        return out

    def _transform(self, r):
        """P^-1 r as a (2, L, L) array of the working precision."""
        import scipy.fft as sfft

        L = self.L
        if self.single:
            self._r32[...] = r.reshape(2, L, L)
            rh = sfft.rfft2(self._r32, workers=fft_workers(self.workers))
            zh = self._zh32
            _spectral_apply(rh[0], rh[1], self._dx32, self._dy32, self._inv_a32, self._c32,
                            zh[0], zh[1])
        else:
            rh = sfft.rfft2(r.reshape(2, L, L), workers=fft_workers(self.workers))
            zh = self._zh
            _spectral_apply(rh[0], rh[1], self.div_symbol_x, self.div_symbol_y, self.inv_a,
                            self.c, zh[0], zh[1])
        return sfft.irfft2(zh, s=(L, L), workers=fft_workers(self.workers), overwrite_x=True)

    def apply_dots(self, r, r_old, out):
        """out = P^-1 r (float64, flat) and return (r . out, r_old . out), fused."""
        return _store_dots(self._transform(r).reshape(-1), r, r_old, out, 2 * self.L)


# The kernels of the flexible CG are parallel over the 2 L rows of length L of a flat
# face vector (Numba prange); each dot product is summed within a row, then over the
# rows in row order, so the result is the same bit for bit for any number of threads.

@njit(cache=True, parallel=True)
def _store_dots(z, r, r_old, out, m):
    """out = z (any float type, flat) and the dot products r . out, r_old . out, summed
    over the m = 2 L rows."""
    w = out.size // m
    part = np.empty((2, m))
    for i in prange(m):
        s = 0.0
        so = 0.0
        for k in range(i * w, (i + 1) * w):
            zk = np.float64(z[k])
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


@njit(cache=True)
def _apply_row_dot(eta_c, eta_n, alpha, x, out, i):
    """Row i (its u and v entries) of out = alpha x - D[eta] x, and that row's part
    of x . out; rows are independent (each writes only its own entries)."""
    L = eta_c.shape[0]
    n = L * L
    stress_div_row(x[:n].reshape(L, L), x[n:].reshape(L, L), eta_c, eta_n, i,
                   out[:n].reshape(L, L), out[n:].reshape(L, L))
    s = 0.0
    for c in range(2):
        o0 = c * n + i * L
        for k in range(o0, o0 + L):
            o = alpha * x[k] - out[k]
            out[k] = o
            s += x[k] * o
    return s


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


class ViscousOperator:
    """CSR matrix ``A = alpha I - D[eta]`` on a fixed pattern, refilled in place.

    Parameters
    ----------
    L : int
        Lattice size (>= 4).
    """

    def __init__(self, L: int):
        if L < 4:
            raise ValueError("ViscousOperator needs L >= 4")
        self.L = L
        n = 2 * L * L
        self.n = n
        self.indptr = np.arange(0, 9 * n + 1, 9, dtype=np.int64)
        self.indices = np.empty(9 * n, dtype=np.int64)
        self.data = np.empty(9 * n)
        one = np.ones((L, L))
        _fill_rows(one, one, 1.0, self.indices, self.data, True)
        self.indices = self.indices.astype(np.int32)
        self.indptr = self.indptr.astype(np.int32)
        self.matrix = sp.csr_matrix((self.data, self.indices, self.indptr), shape=(n, n))
        self.matrix.has_sorted_indices = True
        self.alpha = None

    def update(self, eta_c: np.ndarray, eta_n: np.ndarray, alpha: float) -> sp.csr_matrix:
        """Refill A for viscosities ``eta_c``, ``eta_n`` (L, L) and ``alpha = rho/dt``."""
        _fill_rows(eta_c, eta_n, float(alpha), self.indices, self.matrix.data, False)
        self.alpha = float(alpha)
        return self.matrix


class ViscousSolver:
    """Solve ``A x = r`` for the velocity increment; see the module docstring.

    Parameters
    ----------
    L : int
    kind : {"auto", "fft", "jacobi", "amg"}
        "fft": CG preconditioned by the exact FFT inverse of the constant-viscosity
        operator (:class:`SpectralPreconditioner`, reference viscosity ``eta0``); its
        condition number is at most eta_max/eta_min whatever dt, so its iteration count
        grows slowly with dt (7 at dt = 1, 8-10 at dt = 16-32 on dense suspensions
        against 18 and 78 for Jacobi-CG at dt = 1 and 16; 10-22 at dt = 64 and
        rtol = 1e-3 for L = 128-512, where the warm start is poorer).  "jacobi": the fused
        matrix-free Numba CG with the diagonal preconditioner (cheapest per iteration,
        its count grows with dt eta_max/rho).  "amg": scipy CG with a reused pyamg
        smoothed-aggregation V-cycle.  "auto": Jacobi while
        ``dt eta_max / rho <= fft_above``, FFT-CG beyond (measured crossover, see
        docs/performance.md).
    rtol : float
        CG tolerance relative to ``|r|``.
    fft_precision : {"single", "double"}
        Precision of the FFT preconditioner's transforms (see
        :class:`SpectralPreconditioner`); "single" runs the fused flexible CG
        (:func:`pcg_spectral_flexible`), "double" the exact inverse in
        :func:`pcg_spectral` (the previous default).
    """

    def __init__(self, L, kind="auto", rtol=1e-4, maxiter=500, rebuild_eta_change=0.3,
                 rebuild_iter_factor=2.0, fft_above=100.0, eta0=None, fft_precision="single"):
        if fft_precision not in FFT_PRECISIONS:
            raise ValueError(f"fft_precision must be one of {FFT_PRECISIONS}, "
                             f"got {fft_precision!r}")
        self.fft_precision = fft_precision
        self._op = None  # the CSR matrix, built on first use (AMG only)
        self.kind = kind
        self.rtol = rtol
        self.maxiter = maxiter
        self.rebuild_eta_change = rebuild_eta_change
        self.rebuild_iter_factor = rebuild_iter_factor
        self.fft_above = fft_above
        self.L = L
        self.ml = None
        self._eta_c_built = None
        self._eta_n_built = None
        self._alpha_built = None
        self._iters_after_build = None
        self.n_builds = 0
        self.n_solves = 0
        self.total_iters = 0
        self.last_iters = 0
        self.last_kind = None
        self._force_rebuild = False
        # the last solutions, newest first, with their dt: (_x_prev, _dt_prev),
        # (_x_prev2, _dt_prev2), (_x_prev3, _dt_prev3)
        for k in ("", "2", "3"):
            setattr(self, "_x_prev" + k, None)
            setattr(self, "_dt_prev" + k, None)
        self._work = None
        self._prec = None
        #: reference viscosity of the FFT preconditioner (None: sqrt(eta_min eta_max),
        #: which centres the preconditioned spectrum on 1)
        self.eta0 = eta0

    @property
    def op(self):
        """The assembled operator (18 L^2 stored entries), only needed by AMG-CG."""
        if self._op is None:
            self._op = ViscousOperator(self.L)
        return self._op

    # -- policy ---------------------------------------------------------------
    def condition_estimate(self, dt, rho, eta_max, eta_min):
        alpha = rho / dt
        return (alpha + 8.0 * eta_max) / (alpha + eta_min * (2.0 * np.pi / self.L) ** 2)

    def choose(self, dt, rho, eta_max, eta_min):
        if self.kind != "auto":
            return self.kind
        return "jacobi" if dt * eta_max / rho <= self.fft_above else "fft"

    def _needs_rebuild(self, eta_c, eta_n, alpha, eta_p):
        if self.ml is None or self._force_rebuild:
            return "first build" if self.ml is None else "iteration count"
        if not np.isclose(alpha, self._alpha_built, rtol=0.25):
            return "dt changed"
        tol = self.rebuild_eta_change * eta_p
        if (np.max(np.abs(eta_c - self._eta_c_built)) > tol
                or np.max(np.abs(eta_n - self._eta_n_built)) > tol):
            return "eta changed"
        return None

    def _build(self, A, eta_c, eta_n, alpha, reason):
        import pyamg

        B = np.zeros((A.shape[0], 2))
        half = A.shape[0] // 2
        B[:half, 0] = 1.0
        B[half:, 1] = 1.0
        # forward Gauss-Seidel before and backward after the coarse correction: the
        # V-cycle is then a symmetric operator (the post-smoother is the adjoint of
        # the pre-smoother) at half the cost of symmetric sweeps on both sides
        # pyamg estimates spectral radii from a random start vector of numpy's global
        # generator: seed it for the build (and restore it) so that a hierarchy
        # rebuilt after a resume is bit-identical to the one it replaces
        rng_state = np.random.get_state()
        np.random.seed(20001338)
        pre = ("gauss_seidel", {"sweep": "forward", "iterations": 1})
        post = ("gauss_seidel", {"sweep": "backward", "iterations": 1})
        self.ml = pyamg.smoothed_aggregation_solver(
            A.copy(), B=B, symmetry="symmetric", strength="symmetric",
            presmoother=pre, postsmoother=post, max_coarse=200)
        np.random.set_state(rng_state)
        self._eta_c_built = eta_c.copy()
        self._eta_n_built = eta_n.copy()
        self._alpha_built = alpha
        self._iters_after_build = None
        self._force_rebuild = False
        self.n_builds += 1
        log.debug("AMG hierarchy built (%s): %d levels", reason, len(self.ml.levels))

    def _warm_start(self, r, dt):
        """The initial guess: the last three solutions per unit time, extrapolated to
        this step by the quadratic through them (nodes at their step ends, so
        adaptive steps are handled), times dt; with fewer than three, the last one
        rescaled to this dt.

        Measured (L = 128, Phi = 0.6, dt = 1, 60 developed steps): 19.6 Jacobi-CG
        iterations a step against 47.7 for the rescaled last solution, and the state
        8x closer to a tight-tolerance (rtol 1e-9) run (max position error 7.2e-7
        against 5.7e-6).  A linear extrapolation needs 17.6 iterations but doubles the
        error (1.3e-5), so it is not used.
        """
        x1, d1 = self._x_prev, self._dt_prev
        if x1 is None or x1.shape != r.shape:
            return np.zeros_like(r)
        x2, d2, x3, d3 = self._x_prev2, self._dt_prev2, self._x_prev3, self._dt_prev3
        if x3 is None or x3.shape != r.shape:
            return x1 * (dt / d1)
        # g_j = x_j / dt_j at nodes s = 0, -d1, -d1 - d2; Lagrange weights at s = dt
        s0, s1, s2 = 0.0, -d1, -d1 - d2
        w0 = (dt - s1) * (dt - s2) / ((s0 - s1) * (s0 - s2))
        w1 = (dt - s0) * (dt - s2) / ((s1 - s0) * (s1 - s2))
        w2 = (dt - s0) * (dt - s1) / ((s2 - s0) * (s2 - s1))
        return (dt * w0 / d1) * x1 + (dt * w1 / d2) * x2 + (dt * w2 / d3) * x3

    def _fix_translations(self, x, r, alpha):
        # exact translation modes: mean(A x) = alpha mean(x) since D sums to zero
        half = r.size // 2
        x[:half] += r[:half].mean() / alpha - x[:half].mean()
        x[half:] += r[half:].mean() / alpha - x[half:].mean()

    def _finish(self, x, dt, it):
        self._x_prev3, self._dt_prev3 = self._x_prev2, self._dt_prev2
        self._x_prev2, self._dt_prev2 = self._x_prev, self._dt_prev
        self._x_prev, self._dt_prev = x, dt
        self.n_solves += 1
        self.total_iters += it
        self.last_iters = it
        return x

    def _solve_jacobi(self, eta_c, eta_n, alpha, dt, r):
        if self._work is None or self._work.shape[1] != r.size:
            self._work = np.empty((5, r.size))
            self._part = np.empty((3, eta_c.shape[0]))
        x = self._warm_start(r, dt)
        w = self._work
        it = pcg_jacobi(eta_c, eta_n, alpha, r, x, self.rtol, self.maxiter, w[0], w[1], w[2],
                        w[3], w[4], self._part)
        if it < 0:
            it = self.maxiter
            res = np.linalg.norm(w[0]) / max(np.linalg.norm(r), 1e-300)
            log.warning("viscous Jacobi-CG stopped after %d iterations, |res|/|r| = %.2e",
                        it, res)
        self._fix_translations(x, r, alpha)
        return self._finish(x, dt, it)

    def _solve_fft(self, eta_c, eta_n, alpha, dt, r):
        if self._prec is None:
            self._prec = SpectralPreconditioner(eta_c.shape[0], precision=self.fft_precision)
            self._work_fft = np.empty((5 if self.fft_precision == "single" else 4, r.size))
        eta0 = self.eta0
        if eta0 is None:
            eta0 = float(np.sqrt(max(eta_c.max(), eta_n.max()) * min(eta_c.min(), eta_n.min())))
        self._prec.set(alpha, eta0)
        x = self._warm_start(r, dt)
        cg = pcg_spectral_flexible if self.fft_precision == "single" else pcg_spectral
        it = cg(eta_c, eta_n, alpha, r, x, self.rtol, self.maxiter, self._prec, self._work_fft)
        if it < 0:
            it = self.maxiter
            log.warning("viscous FFT-CG stopped after %d iterations", it)
        self._fix_translations(x, r, alpha)
        return self._finish(x, dt, it)

    # -- checkpoint -----------------------------------------------------------
    _SCALARS = ("_alpha_built", "_iters_after_build", "_force_rebuild", "_dt_prev",
                "_dt_prev2", "_dt_prev3",
                "n_builds", "n_solves", "total_iters", "last_iters")
    _ARRAYS = ("_eta_c_built", "_eta_n_built", "_x_prev", "_x_prev2", "_x_prev3")

    def state_dict(self):
        """Everything a resumed run needs to repeat this solver's choices exactly.

        The hierarchy itself is not stored: it is rebuilt on load from the viscosity
        and time step it was built for, which gives the same hierarchy (pyamg's setup
        is deterministic), hence bit-identical iterates after a resume.
        """
        d = {k: getattr(self, k) for k in self._SCALARS if getattr(self, k) is not None}
        for k in self._ARRAYS:
            if getattr(self, k) is not None:
                d[k] = getattr(self, k)
        return d

    def load_state_dict(self, d):
        for k in self._SCALARS + self._ARRAYS:
            v = d.get(k)
            if v is not None and np.ndim(v) == 0:
                v = v.item()
            setattr(self, k, v)
        self._force_rebuild = bool(self._force_rebuild)
        self.ml = None
        if self._eta_c_built is not None:
            A = self.op.update(self._eta_c_built, self._eta_n_built, self._alpha_built)
            n_builds, iters = self.n_builds, self._iters_after_build
            self._build(A, self._eta_c_built, self._eta_n_built, self._alpha_built, "resume")
            self.n_builds, self._iters_after_build = n_builds, iters
            self._force_rebuild = bool(d.get("_force_rebuild", False))

    # -- solve ----------------------------------------------------------------
    def solve(self, eta_c, eta_n, rho, dt, eta_p, r):
        """Return x solving ``(rho/dt - D[eta]) x = r`` (r, x: flat arrays of 2 L^2)."""
        alpha = rho / dt
        kind = self.choose(dt, rho, max(eta_c.max(), eta_n.max()), min(eta_c.min(), eta_n.min()))
        self.last_kind = kind
        if kind == "jacobi":
            return self._solve_jacobi(eta_c, eta_n, alpha, dt, r)
        if kind == "fft":
            return self._solve_fft(eta_c, eta_n, alpha, dt, r)
        A = self.op.update(eta_c, eta_n, alpha)
        reason = self._needs_rebuild(eta_c, eta_n, alpha, eta_p)
        if reason:
            self._build(A, eta_c, eta_n, alpha, reason)
        else:
            self.ml.levels[0].A = A
        M = self.ml.aspreconditioner(cycle="V")
        count = [0]

        def cb(_):
            count[0] += 1

        x, info = spla.cg(A, r, x0=self._warm_start(r, dt), rtol=self.rtol, atol=0.0,
                          maxiter=self.maxiter, M=M, callback=cb)
        it = count[0]
        if info != 0:
            res = np.linalg.norm(r - A @ x) / max(np.linalg.norm(r), 1e-300)
            log.warning("viscous AMG-CG stopped after %d iterations, |res|/|r| = %.2e", it, res)
            self._force_rebuild = True
        self._fix_translations(x, r, alpha)
        if self._iters_after_build is None:
            self._iters_after_build = max(it, 1)
        elif it > self.rebuild_iter_factor * self._iters_after_build:
            self._force_rebuild = True
        return self._finish(x, dt, it)
