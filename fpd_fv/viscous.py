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

Solver policy (:class:`ViscousSolver`): CG preconditioned either by the diagonal
(a fused, matrix-free Numba kernel; cheapest wherever the condition number is
moderate, which covers every time step of a dragged-particle run) or by a pyamg
smoothed-aggregation V-cycle (for the nearly steady Stokes limit of very large dt) whose hierarchy is built once and reused while eta has
changed by less than ``rebuild_eta_change * eta_p`` anywhere and the iteration count
stays below ``rebuild_iter_factor`` times the count right after the last build.  On
reuse only the level-0 matrix is swapped (symmetric Gauss-Seidel smoothers read it at
call time), which keeps the preconditioner symmetric (forward sweeps before,
backward sweeps after the coarse correction): pyamg's ``change_solve_matrix``
would rebuild a forward-sweep smoother and break CG.  The uniform (translation)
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

log = logging.getLogger("fpd_fv")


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
    pu = p[:n].reshape(L, L)
    pv = p[n:].reshape(L, L)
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
            stress_div_row(pu, pv, eta_c, eta_n, i, qu, qv)
            s = 0.0
            for c in range(2):
                o = c * n + i * L
                for k in range(o, o + L):
                    qk = alpha * p[k] - q[k]
                    q[k] = qk
                    s += p[k] * qk
            part[0, i] = s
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
    kind : {"auto", "amg", "jacobi"}
        "auto" estimates the condition number of A,
        ``kappa = (rho/dt + 8 eta_max) / (rho/dt + eta_min (2 pi / L)^2)``, and uses the
        fused Numba Jacobi-CG when ``kappa <= jacobi_kappa``, AMG-CG otherwise.  Measured
        (one particle, eta_p = 50, rtol 1e-4, L = 64-256): Jacobi-CG is 2.4-12x faster for
        dt * eta_max / rho from 0.2 to 200 (kappa up to 1.6e3; its iteration count does
        not grow with L there), the two break even near kappa ~ 5e4 and AMG wins beyond
        (the steady Stokes limit of very large dt, kappa ~ 1e5: 114 ms against 161 ms at
        L = 128).
    rtol : float
        CG tolerance relative to ``|r|``.
    """

    def __init__(self, L, kind="auto", rtol=1e-4, maxiter=500, rebuild_eta_change=0.3,
                 rebuild_iter_factor=2.0, jacobi_kappa=5e4):
        self._op = None  # the CSR matrix, built on first use (AMG only)
        self.kind = kind
        self.rtol = rtol
        self.maxiter = maxiter
        self.rebuild_eta_change = rebuild_eta_change
        self.rebuild_iter_factor = rebuild_iter_factor
        self.jacobi_kappa = jacobi_kappa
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
        kappa = self.condition_estimate(dt, rho, eta_max, eta_min)
        return "jacobi" if kappa <= self.jacobi_kappa else "amg"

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
