"""Smooth particle profiles on the MAC grid: viscosity, force spreading, velocity average.

Profile of particle i (docs/physics.md §3.1, Tanaka & Araki 2000)::

    phi_i(r) = 1/2 [ tanh((a_i - |r - R_i|) / xi) + 1 ]      (minimum-image distance)

sampled at every location it is needed: centres and nodes for the viscosity
``eta = eta_s + (eta_p - eta_s) sum_i phi_i``, x-faces and y-faces for the coupling.
phi is truncated (set to 0) beyond ``|r - R_i| > a_i + CUT * xi`` where it is below
1.2e-7; each particle keeps a square patch of its face samples.

Two samplers (``Profiles(kind=...)``), the same function to 1e-12:

- ``"table"`` (default): phi = s(z), s(z) = 1/(1 + exp(-2 z)), z = (a_i - d)/xi, read
  from one universal table of s on z in [-CUT, Z_SAT] (spacing h = 1/TABLE_DENSITY)
  by cubic Hermite interpolation (exact values and slopes at the nodes); the error
  bound h^4 max|d^4 s/dz^4| / 384 = 1.239e-12 at h = 1/256 (max|d^4 s/dz^4| =
  16 x 0.12768) is what the table attains (tests/test_profile.py).  Beyond Z_SAT = 18.5,
  exp(-2 z) < 2^-53 and s = 1.0 exactly in double precision, as for the exact
  sampler.  Cost: one square root and a cubic a sample instead of an exp.
- ``"exact"``: the exp at every sample (the previous default, kept as the slow twin
  and for comparisons).

Force spreading and velocity averaging use the same face weights, so that

    sum_faces f_x = F_x exactly     and     V_x = sum phi^x u / sum phi^x,

with ``Omega^x_i = sum_{x-faces} phi_i`` (and likewise for y).  The spread force seen
back by the particle is ``(Omega'^x_i / Omega^x_i) F_x`` with ``Omega' = sum phi^2``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from . import threads  # noqa: F401 - chooses the threading layer first

#: profile truncation radius beyond the particle radius, in units of xi
CUT = 8.0
#: z = (a - d)/xi above which 1/(1 + exp(-2 z)) rounds to 1.0 (exp(-37) < 2^-53)
Z_SAT = 18.5
#: nodes of the profile table per unit of z
TABLE_DENSITY = 256
#: the table's largest error |phi_table - phi| (the Hermite bound, attained)
TABLE_ERROR = 1.239e-12
#: the samplers of :class:`Profiles`
KINDS = ("table", "exact")


def patch_size(a_max: float, xi: float, L: int) -> int:
    """Side of the square patch holding every face sample of one particle."""
    R = a_max + CUT * xi
    return min(2 * int(math.ceil(R)) + 3, L)


@njit(cache=True)
def _phi(dx, dy, a, xi, rcut):
    # 1/2 [tanh(z) + 1] = 1 / (1 + exp(-2 z)), z = (a - d)/xi: one exp instead of a
    # tanh (28 % cheaper; the two agree to 2e-16)
    d = math.sqrt(dx * dx + dy * dy)
    if d > rcut:
        return 0.0
    return 1.0 / (1.0 + math.exp(-2.0 * (a - d) / xi))


@njit(cache=True)
def _minimg(d, L):
    return d - L * math.floor(d / L + 0.5)


def profile_table(density: int = TABLE_DENSITY) -> np.ndarray:
    """Cubic Hermite coefficients (n, 4) of s(z) = 1/(1 + exp(-2 z)) on z in
    [-CUT, Z_SAT], n intervals of width 1/density: on interval k, with
    t = (z - z_k) density in [0, 1), s = c0 + t (c1 + t (c2 + t c3))."""
    n = int(round((Z_SAT + CUT) * density))
    z = -CUT + np.arange(n + 1) / density
    f = 1.0 / (1.0 + np.exp(-2.0 * z))
    g = 2.0 * f * (1.0 - f) / density  # ds/dt, t the coordinate within one interval
    f0, f1, g0, g1 = f[:-1], f[1:], g[:-1], g[1:]
    c = np.empty((n, 4))
    c[:, 0] = f0
    c[:, 1] = g0
    c[:, 2] = 3.0 * (f1 - f0) - 2.0 * g0 - g1
    c[:, 3] = 2.0 * (f0 - f1) + g0 + g1
    return c


#: the module's table (built once at import: 6784 intervals, 212 kB)
TABLE = profile_table()


@njit(cache=True)
def _phi_table(d, a, inv_xi, rcut, tab, density):
    """phi at distance d from the table (0 beyond rcut, 1 at saturation)."""
    if d > rcut:
        return 0.0
    z = (a - d) * inv_xi
    if z >= Z_SAT:
        return 1.0
    x = (z + CUT) * density
    k = int(x)
    if k < 0:  # d = rcut to round-off
        k = 0
    t = x - k
    return tab[k, 0] + t * (tab[k, 1] + t * (tab[k, 2] + t * tab[k, 3]))


@njit(cache=True, parallel=True)
def build_profile_table(pos, radius, xi, L, P, sumphi_c, sumphi_n, phix, phiy, phic, phin,
                        origin, omx, omy, om2x, om2y, tab, density):
    """:func:`build_profile` with the tabulated sampler (same arguments, plus the
    table ``tab`` (n, 4) of :func:`profile_table` and its ``density``).

    The minimum-image offsets of the patch's rows and columns are computed once per
    particle (2 P each, not 4 P^2), and lattice indices wrap by one subtraction, not
    an integer division.  Same order of every sum as :func:`build_profile`.
    """
    N = pos.shape[0]
    h = P // 2 - 1 if P < L else 0
    inv_xi = 1.0 / xi
    for k in prange(N):
        X = pos[k, 0]
        Y = pos[k, 1]
        a = radius[k]
        rcut = a + CUT * xi
        rcut2 = rcut * rcut
        i0 = int(math.floor(X)) - h
        j0 = int(math.floor(Y)) - h
        if P >= L:
            i0 = 0
            j0 = 0
        origin[k, 0] = i0 % L
        origin[k, 1] = j0 % L
        dyf2 = np.empty(P)
        dyc2 = np.empty(P)
        for bb in range(P):
            dyf = _minimg(j0 + bb - Y, L)
            dyc = _minimg(j0 + bb + 0.5 - Y, L)
            dyf2[bb] = dyf * dyf
            dyc2[bb] = dyc * dyc
        sx = 0.0
        sy = 0.0
        s2x = 0.0
        s2y = 0.0
        for aa in range(P):
            dxf = _minimg(i0 + aa - X, L)          # x-face, node: x = gi
            dxc = _minimg(i0 + aa + 0.5 - X, L)    # centre, y-face: x = gi + 1/2
            dxf2 = dxf * dxf
            dxc2 = dxc * dxc
            # the samples of this row and column lie beyond rcut when the nearer of
            # the two x and y offsets does: all four are zero, no square root
            room = rcut2 - min(dxf2, dxc2)
            for bb in range(P):
                if min(dyf2[bb], dyc2[bb]) > room:
                    phix[k, aa, bb] = 0.0
                    phiy[k, aa, bb] = 0.0
                    phic[k, aa, bb] = 0.0
                    phin[k, aa, bb] = 0.0
                    continue
                px = _phi_table(math.sqrt(dxf2 + dyc2[bb]), a, inv_xi, rcut, tab, density)
                py = _phi_table(math.sqrt(dxc2 + dyf2[bb]), a, inv_xi, rcut, tab, density)
                phix[k, aa, bb] = px
                phiy[k, aa, bb] = py
                phic[k, aa, bb] = _phi_table(math.sqrt(dxc2 + dyc2[bb]), a, inv_xi, rcut,
                                             tab, density)
                phin[k, aa, bb] = _phi_table(math.sqrt(dxf2 + dyf2[bb]), a, inv_xi, rcut,
                                             tab, density)
                sx += px
                sy += py
                s2x += px * px
                s2y += py * py
        omx[k] = sx
        omy[k] = sy
        om2x[k] = s2x
        om2y[k] = s2y
    _accumulate(phic, phin, origin, sumphi_c, sumphi_n)


@njit(cache=True)
def _scatter(pa, pb, origin, ca, cb, outa, outb):
    """outa += ca[k] pa[k], outb += cb[k] pb[k] for every particle k's patch placed at
    its origin on the periodic lattice, serially in particle order (the same bits for
    any number of threads)."""
    N, P, _ = pa.shape
    L = outa.shape[0]
    for k in range(N):
        i0 = origin[k, 0]
        j0 = origin[k, 1]
        a = ca[k]
        b = cb[k]
        for aa in range(P):
            wi = i0 + aa
            if wi >= L:  # origin in [0, L) and P <= L: one wrap at most
                wi -= L
            for bb in range(P):
                wj = j0 + bb
                if wj >= L:
                    wj -= L
                outa[wi, wj] += a * pa[k, aa, bb]
                outb[wi, wj] += b * pb[k, aa, bb]


@njit(cache=True)
def _accumulate(phic, phin, origin, sumphi_c, sumphi_n):
    """sum_phi = sum over particles of their patches (1 x a sample is exact)."""
    sumphi_c[:, :] = 0.0
    sumphi_n[:, :] = 0.0
    one = np.ones(phic.shape[0])
    _scatter(phic, phin, origin, one, one, sumphi_c, sumphi_n)


@njit(cache=True, parallel=True)
def build_profile(pos, radius, xi, L, P, sumphi_c, sumphi_n, phix, phiy, phic, phin,
                  origin, omx, omy, om2x, om2y):
    """Sample every profile; fill sum phi at centres/nodes and the face patches.

    pos (N, 2), radius (N,), P patch side; outputs sumphi_c, sumphi_n (L, L);
    phix, phiy (N, P, P) face samples and phic, phin (N, P, P) the centre and node
    samples; origin (N, 2) int lattice index of patch [0, 0]; omx, omy, om2x, om2y (N,)
    face sums of phi and phi^2.

    The samples are computed in parallel over particles (each writes only its own
    patch); the patches are then added onto the lattice serially in particle order,
    so the sums are the same bit for bit for any number of threads.
    """
    N = pos.shape[0]
    h = P // 2 - 1 if P < L else 0
    for k in prange(N):
        X = pos[k, 0]
        Y = pos[k, 1]
        a = radius[k]
        rcut = a + CUT * xi
        i0 = int(math.floor(X)) - h
        j0 = int(math.floor(Y)) - h
        if P >= L:
            i0 = 0
            j0 = 0
        origin[k, 0] = i0 % L
        origin[k, 1] = j0 % L
        sx = 0.0
        sy = 0.0
        s2x = 0.0
        s2y = 0.0
        for aa in range(P):
            gi = i0 + aa
            dxf = _minimg(gi - X, L)          # x-face, node: x = gi
            dxc = _minimg(gi + 0.5 - X, L)    # centre, y-face: x = gi + 1/2
            for bb in range(P):
                gj = j0 + bb
                dyf = _minimg(gj - Y, L)
                dyc = _minimg(gj + 0.5 - Y, L)
                px = _phi(dxf, dyc, a, xi, rcut)
                py = _phi(dxc, dyf, a, xi, rcut)
                phix[k, aa, bb] = px
                phiy[k, aa, bb] = py
                phic[k, aa, bb] = _phi(dxc, dyc, a, xi, rcut)
                phin[k, aa, bb] = _phi(dxf, dyf, a, xi, rcut)
                sx += px
                sy += py
                s2x += px * px
                s2y += py * py
        omx[k] = sx
        omy[k] = sy
        om2x[k] = s2x
        om2y[k] = s2y
    _accumulate(phic, phin, origin, sumphi_c, sumphi_n)


@njit(cache=True)
def spread_forces(force, phix, phiy, origin, omx, omy, fx, fy):
    """fx += sum_k F_k,x phi^x_k / Omega^x_k (x-faces); likewise fy. Sums are exact."""
    _scatter(phix, phiy, origin, force[:, 0] / omx, force[:, 1] / omy, fx, fy)


@njit(cache=True, parallel=True)
def average_faces(u, v, phix, phiy, origin, omx, omy, out):
    """out[k] = (sum phi^x u / Omega^x, sum phi^y v / Omega^y): the particle velocities
    (parallel over particles; each sum in a fixed order)."""
    N, P, _ = phix.shape
    L = u.shape[0]
    for k in prange(N):
        sx = 0.0
        sy = 0.0
        i0 = origin[k, 0]
        j0 = origin[k, 1]
        for aa in range(P):
            wi = i0 + aa
            if wi >= L:
                wi -= L
            for bb in range(P):
                wj = j0 + bb
                if wj >= L:
                    wj -= L
                sx += phix[k, aa, bb] * u[wi, wj]
                sy += phiy[k, aa, bb] * v[wi, wj]
        out[k, 0] = sx / omx[k]
        out[k, 1] = sy / omy[k]


def shape_factors(a: float, xi: float, n_offsets: int = 8) -> tuple[float, float]:
    """Omega = sum phi and Omega' = sum phi^2 on the unit lattice for radius ``a``.

    Averaged over ``n_offsets**2`` sub-lattice positions of the centre, which removes
    the (small) dependence on where the particle sits in its cell; these are the
    values used for the mass rho*Omega and the factor Omega'/Omega in F_eff, identical
    in FPD and RD.
    """
    R = a + CUT * xi
    n = int(math.ceil(R)) + 2
    g = np.arange(-n, n + 1, dtype=np.float64) + 0.5
    om = om2 = 0.0
    for ox in (np.arange(n_offsets) + 0.5) / n_offsets:
        for oy in (np.arange(n_offsets) + 0.5) / n_offsets:
            d = np.hypot(g[:, None] - ox, g[None, :] - oy)
            phi = np.where(d > R, 0.0, 0.5 * (np.tanh((a - d) / xi) + 1.0))
            om += phi.sum()
            om2 += (phi * phi).sum()
    m = n_offsets * n_offsets
    return om / m, om2 / m


class Profiles:
    """Work arrays and derived fields for N particles on an L x L lattice."""

    def __init__(self, L, radius, xi, eta_s, eta_p, kind="table"):
        if kind not in KINDS:
            raise ValueError(f"profile kind must be one of {KINDS}, got {kind!r}")
        self.kind = kind
        self.L = L
        self.radius = np.ascontiguousarray(radius, dtype=np.float64)
        self.xi = float(xi)
        self.eta_s = float(eta_s)
        self.eta_p = float(eta_p)
        N = self.radius.size
        self.P = patch_size(float(self.radius.max()), xi, L)
        P = self.P
        self.sumphi_c = np.zeros((L, L))
        self.sumphi_n = np.zeros((L, L))
        self.eta_c = np.zeros((L, L))
        self.eta_n = np.zeros((L, L))
        self.phix = np.zeros((N, P, P))
        self.phiy = np.zeros((N, P, P))
        self.phic = np.zeros((N, P, P))
        self.phin = np.zeros((N, P, P))
        self.origin = np.zeros((N, 2), dtype=np.int64)
        self.omx = np.zeros(N)
        self.omy = np.zeros(N)
        self.om2x = np.zeros(N)
        self.om2y = np.zeros(N)

    def update(self, pos):
        """Resample every profile at positions ``pos`` (N, 2) and rebuild eta."""
        args = (pos, self.radius, self.xi, self.L, self.P, self.sumphi_c, self.sumphi_n,
                self.phix, self.phiy, self.phic, self.phin, self.origin, self.omx,
                self.omy, self.om2x, self.om2y)
        if self.kind == "table":
            build_profile_table(*args, TABLE, float(TABLE_DENSITY))
        else:
            build_profile(*args)
        d = self.eta_p - self.eta_s
        np.multiply(self.sumphi_c, d, out=self.eta_c)
        self.eta_c += self.eta_s
        np.multiply(self.sumphi_n, d, out=self.eta_n)
        self.eta_n += self.eta_s

    def spread(self, force, fx, fy):
        spread_forces(force, self.phix, self.phiy, self.origin, self.omx, self.omy, fx, fy)

    def average(self, u, v, out):
        average_faces(u, v, self.phix, self.phiy, self.origin, self.omx, self.omy, out)
        return out
