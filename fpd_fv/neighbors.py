"""Pair forces, energy and per-particle virial stress by a periodic cell list (docs/physics.md §2.2, §5.5).

Soft-core pair potential (docs/physics.md §2.2), purely repulsive, truncated and not shifted:

    U(R) = ε (σ_ij / R)^36   for R < c σ_ij,   0 otherwise,   σ_ij = a_i + a_j,

with cutoff factor c = 1.5 by default (U(1.5 σ) ≈ 4.6e-7 ε).  The force on i from j is

    F^ij = −∂U/∂R · R^ij / R = 36 U(R) R^ij / R²,

where R^ij = R_i − R_j is the minimum-image separation in the periodic L×L box.  The
per-particle virial stress (docs/physics.md §5.5) and its pressure-like trace are

    σ^i_αβ = ½ Σ_j F^ij_α R^ij_β,        σ^i_αα = ½ Σ_j F^ij · R^ij,

so each pair gives the same ½ F^ij ⊗ R^ij to both its particles (F^ji = −F^ij,
R^ji = −R^ij); σ^i is symmetric and in units of [ε] (force × length).

A second potential, ``"harmonic"``, is the overlap penalty used to build dense starts
(:mod:`fpd_fv.packing`): U = ½ (σ_ij − R)² for R < σ_ij (its ``cutoff`` is 1).

Only the minimum image of each pair is counted, also when the box is smaller than two
cutoffs (L < 2 c σ_ij); the brute-force twin follows the same convention.

Algorithm
---------
Particles are sorted into nc × nc square cells of side L/nc ≥ r_cut_max (the longest
cutoff, 2 a_max c) by a counting sort, and each pair is visited once: within a cell
(j after i in cell order) and with the four "forward" neighbour cells (+1,−1), (+1,0),
(+1,+1), (0,+1).  With nc < 3 these neighbour cells are not distinct (periodic images
of one another), so all particles go into a single cell and every pair i < j is visited.

Kernels (:func:`build_cells`, :func:`pair_kernel`, :func:`pair_kernel_sorted`) are pure
``@njit`` functions writing into arrays they are given; :class:`CellList` owns the work
arrays (the cell-sorted copy included) and is meant to be built once and reused every
step.  :func:`pair_forces_bruteforce` is the obvious O(N²) NumPy twin
the tests compare with; it takes the law and the minimum image from
:mod:`fpd_fv.particles`, the one NumPy spelling of both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .particles import minimum_image, soft36

SOFT36 = 0
HARMONIC = 1
_POTENTIALS = {"soft36": SOFT36, "harmonic": HARMONIC}

# Forward neighbour-cell offsets: together with their negatives and (0, 0) they cover the
# 3×3 block once, so each pair of cells is visited exactly once when nc ≥ 3.
_OFFSETS = np.array([[1, -1], [1, 0], [1, 1], [0, 1]], dtype=np.int64)

_EMPTY_I = np.zeros(0, dtype=np.int64)
_EMPTY_F = np.zeros((0, 2), dtype=np.float64)
_EMPTY_S = np.zeros((0, 2, 2), dtype=np.float64)


def _potential_kind(potential) -> int:
    try:
        return _POTENTIALS[potential]
    except KeyError:
        raise ValueError(f"unknown potential {potential!r}; choose one of "
                         f"{sorted(_POTENTIALS)}") from None


# ----------------------------------------------------------------------------- kernels

@njit(cache=True)
def wrap_positions(pos, L):
    """Wrap ``pos`` [N, 2] into [0, L) in place."""
    for i in range(pos.shape[0]):
        for a in range(2):
            x = pos[i, a] - L * np.floor(pos[i, a] / L)
            if x >= L:  # x a hair below 0 rounds to L
                x -= L
            pos[i, a] = x


@njit(cache=True)
def build_cells(pos, L, nc, cell_of, cell_start, cursor, order):
    """Counting sort of particles into nc × nc cells.

    pos [N, 2] (any real values; wrapped here), cell_of [N] (cell of each particle),
    cell_start [nc² + 1] (particles of cell c are order[cell_start[c]:cell_start[c+1]]),
    cursor [nc²] (scratch), order [N].  Within a cell, particles keep increasing index.
    """
    n = pos.shape[0]
    ncell = nc * nc
    for c in range(ncell + 1):
        cell_start[c] = 0
    for i in range(n):
        x = pos[i, 0] - L * np.floor(pos[i, 0] / L)
        y = pos[i, 1] - L * np.floor(pos[i, 1] / L)
        cx = int(x * nc / L)
        cy = int(y * nc / L)
        if cx >= nc:
            cx = nc - 1
        if cy >= nc:
            cy = nc - 1
        c = cx * nc + cy
        cell_of[i] = c
        cell_start[c + 1] += 1
    for c in range(ncell):
        cell_start[c + 1] += cell_start[c]
    for c in range(ncell):
        cursor[c] = cell_start[c]
    for i in range(n):
        c = cell_of[i]
        order[cursor[c]] = i
        cursor[c] += 1


@njit(cache=True)
def _pair_scalar(kind, r2, sig, eps):
    """(U, f) of one pair at squared distance r2 < (c σ)², with F^ij = f R^ij."""
    if kind == SOFT36:
        x = sig * sig / r2
        x2 = x * x
        x4 = x2 * x2
        x8 = x4 * x4
        x16 = x8 * x8
        u = eps * x16 * x2
        return u, 36.0 * u / r2
    if r2 == 0.0:  # coincident centres: no direction (measure zero at random)
        return 0.0, 0.0
    r = np.sqrt(r2)
    h = sig - r
    return 0.5 * h * h, h / r


@njit(cache=True)
def pair_kernel(kind, pos, radius, L, eps, cutoff, nc, cell_start, order, offsets,
                force, stress, want_stress, pair_i, pair_j, pair_f, diag):
    """One pass over interacting pairs.

    Inputs: kind (SOFT36 or HARMONIC), pos [N, 2], radius [N], box side L, ε, cutoff
    factor c, cells from :func:`build_cells` with nc = 1 (a single cell: all pairs i < j)
    or nc ≥ 3 (half shell of ``offsets`` [4, 2]); nc = 2 is refused.
    Outputs (overwritten): force [N, 2]; stress [N, 2, 2] if want_stress; the first
    len(pair_i) interacting pairs in pair_i, pair_j [M] (i < j) and pair_f [M, 2] (force
    on pair_i from pair_j); diag[0] = largest overlap max(0, 1 − R/σ).
    Returns (total potential energy, number of interacting pairs).
    """
    if nc == 2:
        raise ValueError("nc = 2 double counts periodic neighbours; build with nc = 1")
    n = pos.shape[0]
    for i in range(n):
        force[i, 0] = 0.0
        force[i, 1] = 0.0
    if want_stress:
        for i in range(n):
            for a in range(2):
                for b in range(2):
                    stress[i, a, b] = 0.0
    n_off = offsets.shape[0] if nc >= 3 else 0
    cap = pair_i.shape[0]
    max_ov = 0.0
    energy = 0.0
    npairs = 0
    for cx in range(nc):
        for cy in range(nc):
            c = cx * nc + cy
            c0 = cell_start[c]
            c1 = cell_start[c + 1]
            for k in range(n_off + 1):
                if k == 0:  # own cell, j after i
                    d = c
                else:
                    d = ((cx + offsets[k - 1, 0] + nc) % nc) * nc \
                        + (cy + offsets[k - 1, 1] + nc) % nc
                d0 = cell_start[d]
                d1 = cell_start[d + 1]
                for a in range(c0, c1):
                    i = order[a]
                    xi = pos[i, 0]
                    yi = pos[i, 1]
                    ri = radius[i]
                    for b in range(a + 1 if k == 0 else d0, d1):
                        j = order[b]
                        dx = xi - pos[j, 0]
                        dy = yi - pos[j, 1]
                        dx -= L * np.floor(dx / L + 0.5)
                        dy -= L * np.floor(dy / L + 0.5)
                        r2 = dx * dx + dy * dy
                        sig = ri + radius[j]
                        rc = cutoff * sig
                        if r2 >= rc * rc:
                            continue
                        u, fr = _pair_scalar(kind, r2, sig, eps)
                        energy += u
                        if r2 < sig * sig:
                            ov = 1.0 - np.sqrt(r2) / sig
                            if ov > max_ov:
                                max_ov = ov
                        fx = fr * dx
                        fy = fr * dy
                        force[i, 0] += fx
                        force[i, 1] += fy
                        force[j, 0] -= fx
                        force[j, 1] -= fy
                        if want_stress:
                            # ½ F^ij ⊗ R^ij goes to both i and j
                            sxx = 0.5 * fx * dx
                            sxy = 0.5 * fx * dy
                            syy = 0.5 * fy * dy
                            stress[i, 0, 0] += sxx
                            stress[i, 0, 1] += sxy
                            stress[i, 1, 0] += sxy
                            stress[i, 1, 1] += syy
                            stress[j, 0, 0] += sxx
                            stress[j, 0, 1] += sxy
                            stress[j, 1, 0] += sxy
                            stress[j, 1, 1] += syy
                        if npairs < cap:
                            if i < j:
                                pair_i[npairs] = i
                                pair_j[npairs] = j
                                pair_f[npairs, 0] = fx
                                pair_f[npairs, 1] = fy
                            else:
                                pair_i[npairs] = j
                                pair_j[npairs] = i
                                pair_f[npairs, 0] = -fx
                                pair_f[npairs, 1] = -fy
                        npairs += 1
    diag[0] = max_ov
    return energy, npairs


@njit(cache=True)
def pair_kernel_sorted(kind, pos, radius, L, eps, cutoff, nc, cell_start, order, offsets,
                       force, stress, want_stress, pair_i, pair_j, pair_f, diag,
                       ident, ps, rs, fs, ss):
    """:func:`pair_kernel` on a copy of the particles sorted by cell, for locality.

    The particles are gathered in cell order (``ps``, ``rs`` [N]; ``ident`` = 0..N-1),
    the pass runs over that copy (``fs``, ``ss``), and forces and stresses are scattered
    back.  The loop visits the same pairs in the same order and adds the same numbers
    in the same sequence, so the result equals :func:`pair_kernel`'s bit for bit; only
    the memory each pair touches is contiguous (cells hold a few particles each, and a
    cell's neighbours lie next to it), where indexing ``pos`` by particle number jumps
    through the whole array once N outgrows the caches.  Pairs are reported with the
    original indices, i < j.
    """
    n = pos.shape[0]
    for a in range(n):
        i = order[a]
        ps[a, 0] = pos[i, 0]
        ps[a, 1] = pos[i, 1]
        rs[a] = radius[i]
    energy, npairs = pair_kernel(kind, ps, rs, L, eps, cutoff, nc, cell_start, ident,
                                 offsets, fs, ss, want_stress, pair_i, pair_j, pair_f, diag)
    for a in range(n):
        i = order[a]
        force[i, 0] = fs[a, 0]
        force[i, 1] = fs[a, 1]
    if want_stress:
        for a in range(n):
            i = order[a]
            for p in range(2):
                for q in range(2):
                    stress[i, p, q] = ss[a, p, q]
    for k in range(min(npairs, pair_i.shape[0])):
        i = order[pair_i[k]]
        j = order[pair_j[k]]
        if i < j:
            pair_i[k] = i
            pair_j[k] = j
        else:
            pair_i[k] = j
            pair_j[k] = i
            pair_f[k, 0] = -pair_f[k, 0]
            pair_f[k, 1] = -pair_f[k, 1]
    return energy, npairs


# ----------------------------------------------------------------------------- results

@dataclass
class PairResult:
    """Forces [N, 2] [ε / length], total potential energy [ε], virial stress [N, 2, 2] [ε]."""

    force: np.ndarray
    energy: float
    stress: np.ndarray
    max_overlap: float = 0.0
    """Largest overlap max(0, 1 − R_ij/σ_ij) over interacting pairs."""

    @property
    def trace(self) -> np.ndarray:
        """Pressure-like trace σ^i_αα [N] (docs/physics.md §5.5)."""
        return self.stress[:, 0, 0] + self.stress[:, 1, 1]


@dataclass
class PairList:
    """Interacting pairs i < j [M], force on i from j [M, 2] and its magnitude [M].

    Sorted by (i, j).  For force-chain plots (docs/physics.md §5.9).
    """

    i: np.ndarray
    j: np.ndarray
    force: np.ndarray
    magnitude: np.ndarray

    def __len__(self) -> int:
        return int(self.i.shape[0])


# ----------------------------------------------------------------------------- cell list

class CellList:
    """Reusable periodic cell list for an L×L box and cutoffs up to ``r_cut_max``.

    Parameters
    ----------
    L : box side [lattice units].
    r_cut_max : longest interaction range [lattice units], 2 a_max c for the soft
        potential; cells have side L/nc ≥ r_cut_max.

    Build once, call :meth:`compute` every step.  Work arrays are (re)allocated only when
    N changes; ``reallocations`` counts that.
    """

    def __init__(self, L: float, r_cut_max: float):
        L = float(L)
        r_cut_max = float(r_cut_max)
        if not (L > 0 and r_cut_max > 0):
            raise ValueError(f"need L > 0 and r_cut_max > 0, got L={L}, r_cut_max={r_cut_max}")
        nc = max(int(np.floor(L / r_cut_max)), 1)
        while nc > 1 and L / nc < r_cut_max:  # guard against round-off in the floor
            nc -= 1
        self.L = L
        self.r_cut_max = r_cut_max
        self.nc = nc
        self.all_pairs = nc < 3
        self.nc_cells = 1 if self.all_pairs else nc  # cells per side actually built
        ncell = self.nc_cells ** 2
        self._cell_start = np.zeros(ncell + 1, dtype=np.int64)
        self._cursor = np.zeros(ncell, dtype=np.int64)
        self._n = -1
        self._order = _EMPTY_I
        self._cell_of = _EMPTY_I
        self._diag = np.zeros(1, dtype=np.float64)
        self.reallocations = 0
        self.last_max_overlap = 0.0

    def __repr__(self) -> str:
        mode = "all pairs" if self.all_pairs else f"{self.nc}x{self.nc} cells"
        return f"CellList(L={self.L}, r_cut_max={self.r_cut_max}, {mode})"

    def _prepare(self, pos, radius, cutoff):
        if pos.ndim != 2 or pos.shape[1] != 2 or pos.dtype != np.float64:
            raise ValueError(f"pos must be float64 [N, 2], got {pos.dtype} {pos.shape}")
        if radius.shape != (pos.shape[0],) or radius.dtype != np.float64:
            raise ValueError(f"radius must be float64 [N] with N = {pos.shape[0]}, "
                             f"got {radius.dtype} {radius.shape}")
        n = pos.shape[0]
        if not self.all_pairs and n > 0:
            r_cut = 2.0 * float(radius.max()) * cutoff
            if r_cut > self.r_cut_max * (1.0 + 1e-12):
                raise ValueError(f"interaction range 2 a_max c = {r_cut} exceeds the cell "
                                 f"list's r_cut_max = {self.r_cut_max}; build a new CellList")
        if n != self._n:
            self._order = np.empty(n, dtype=np.int64)
            self._cell_of = np.empty(n, dtype=np.int64)
            self._ident = np.arange(n, dtype=np.int64)
            self._ps = np.empty((n, 2))
            self._rs = np.empty(n)
            self._fs = np.empty((n, 2))
            self._ss = np.empty((n, 2, 2))
            self._n = n
            self.reallocations += 1
        build_cells(pos, self.L, self.nc_cells, self._cell_of, self._cell_start,
                    self._cursor, self._order)

    def _run(self, kind, pos, radius, epsilon, cutoff, force, stress, pair_i, pair_j, pair_f):
        want_stress = stress is not None
        energy, npairs = pair_kernel_sorted(
            kind, pos, radius, self.L, float(epsilon), float(cutoff), self.nc_cells,
            self._cell_start, self._order, _OFFSETS, force,
            stress if want_stress else _EMPTY_S, want_stress, pair_i, pair_j, pair_f,
            self._diag, self._ident, self._ps, self._rs, self._fs, self._ss)
        self.last_max_overlap = float(self._diag[0])
        return energy, npairs

    def compute(self, pos, radius, epsilon=1.0, cutoff=1.5, force=None, stress=None,
                potential="soft36") -> float:
        """Forces into ``force`` [N, 2] and, if given, virial stress into ``stress``
        [N, 2, 2]; returns the total potential energy [ε].

        ε = ``epsilon`` [energy], ``cutoff`` = c (range c σ_ij).  The largest overlap is
        left in ``last_max_overlap``.
        """
        kind = _potential_kind(potential)
        pos = np.ascontiguousarray(pos, dtype=np.float64)
        radius = np.ascontiguousarray(radius, dtype=np.float64)
        self._prepare(pos, radius, cutoff)
        if force is None:
            raise ValueError("give an output array force [N, 2]")
        if force.shape != pos.shape or force.dtype != np.float64:
            raise ValueError(f"force must be float64 {pos.shape}, got {force.dtype} {force.shape}")
        if stress is not None and (stress.shape != (pos.shape[0], 2, 2)
                                   or stress.dtype != np.float64):
            raise ValueError(f"stress must be float64 ({pos.shape[0]}, 2, 2)")
        energy, _ = self._run(kind, pos, radius, epsilon, cutoff, force, stress,
                              _EMPTY_I, _EMPTY_I, _EMPTY_F)
        return float(energy)

    def pairs(self, pos, radius, epsilon=1.0, cutoff=1.5, potential="soft36") -> PairList:
        """All interacting pairs (i < j), force on i from j and its magnitude."""
        kind = _potential_kind(potential)
        pos = np.ascontiguousarray(pos, dtype=np.float64)
        radius = np.ascontiguousarray(radius, dtype=np.float64)
        self._prepare(pos, radius, cutoff)
        n = pos.shape[0]
        force = np.empty((n, 2))
        cap = 8 * n + 16
        while True:
            pi = np.empty(cap, dtype=np.int64)
            pj = np.empty(cap, dtype=np.int64)
            pf = np.empty((cap, 2))
            _, npairs = self._run(kind, pos, radius, epsilon, cutoff, force, None, pi, pj, pf)
            if npairs <= cap:
                break
            cap = npairs
        pi, pj, pf = pi[:npairs], pj[:npairs], pf[:npairs]
        idx = np.lexsort((pj, pi))
        pi, pj, pf = pi[idx], pj[idx], pf[idx]
        return PairList(pi, pj, pf, np.hypot(pf[:, 0], pf[:, 1]))


# ----------------------------------------------------------------------------- functions

def _r_cut_max(radius, cutoff):
    radius = np.asarray(radius, dtype=np.float64)
    a_max = float(radius.max()) if radius.size else 1.0
    return 2.0 * a_max * float(cutoff)


def pair_forces(pos, radius, L, epsilon=1.0, cutoff=1.5, out: PairResult | None = None,
                potential="soft36") -> PairResult:
    """Forces, energy and virial stress by the cell list (see module docstring).

    pos [N, 2], radius [N] [lattice units], L box side, ε = ``epsilon``, cutoff factor c.
    ``out`` (a previous PairResult of the same N) is reused instead of allocating.
    In a time loop, build a :class:`CellList` once and call its ``compute`` instead.
    """
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    n = pos.shape[0]
    if out is None or out.force.shape != (n, 2):
        out = PairResult(np.empty((n, 2)), 0.0, np.empty((n, 2, 2)))
    cl = CellList(L, _r_cut_max(radius, cutoff))
    out.energy = cl.compute(pos, radius, epsilon, cutoff, out.force, out.stress, potential)
    out.max_overlap = cl.last_max_overlap
    return out


def pair_list(pos, radius, L, epsilon=1.0, cutoff=1.5, potential="soft36") -> PairList:
    """Interacting pairs (i < j, sorted), force on i from j [M, 2] and |F_ij| [M]."""
    return CellList(L, _r_cut_max(radius, cutoff)).pairs(pos, radius, epsilon, cutoff,
                                                          potential)


def pair_forces_bruteforce(pos, radius, L, epsilon=1.0, cutoff=1.5,
                           potential="soft36") -> PairResult:
    """O(N²) NumPy twin of :func:`pair_forces`: every pair, minimum image."""
    kind = _potential_kind(potential)
    pos = np.asarray(pos, dtype=np.float64)
    radius = np.asarray(radius, dtype=np.float64)
    n = pos.shape[0]
    d = minimum_image(pos[:, None, :] - pos[None, :, :], L)   # R^ij [N, N, 2]
    r2 = np.einsum("ija,ija->ij", d, d)
    sig = radius[:, None] + radius[None, :]
    off_diag = ~np.eye(n, dtype=bool)
    mask = off_diag & (r2 < (cutoff * sig) ** 2)
    r2_safe = np.where(off_diag, r2, 1.0)
    if kind == SOFT36:
        u, fr = soft36(r2_safe, sig, epsilon)                  # fr = −(dU/dR)/R
        u = np.where(mask, u, 0.0)
        fr = np.where(mask, fr, 0.0)
    else:
        mask &= r2 > 0
        r = np.sqrt(np.where(mask, r2, 1.0))
        u = np.where(mask, 0.5 * (sig - r) ** 2, 0.0)
        fr = np.where(mask, (sig - r) / r, 0.0)
    force = np.einsum("ij,ija->ia", fr, d)
    stress = 0.5 * np.einsum("ij,ija,ijb->iab", fr, d, d)
    overlap = np.where(mask & (r2 < sig ** 2), 1.0 - np.sqrt(r2_safe) / sig, 0.0)
    max_ov = float(overlap.max()) if n > 1 else 0.0
    return PairResult(force, float(0.5 * u.sum()), stress, max(max_ov, 0.0))


class PairForces:
    """The particle interactions a dynamics method calls every step.

    Wraps one :class:`CellList` for fixed radii; ``compute(pos, force)`` fills the pair
    forces F_i^p [N, 2] and keeps the energy and the per-particle virial stress
    sigma^i (docs/physics.md §5.5) of that configuration in ``energy`` and ``stress``.

    The stress costs 40-50 % of a pair pass and only output records need it: with
    ``want_stress`` False, ``compute`` skips it and keeps the positions, and reading
    ``stress`` then computes it for them (one extra pass).  The run loop sets
    ``want_stress`` ahead of the steps whose records read the stress, so the extra
    pass is rare; the values are the same either way (the forces too, bit for bit).
    """

    def __init__(self, L, radius, epsilon=1.0, cutoff=1.5):
        self.radius = np.ascontiguousarray(radius, dtype=np.float64)
        self.epsilon = float(epsilon)
        self.cutoff = float(cutoff)
        self.cells = CellList(L, _r_cut_max(self.radius, self.cutoff))
        self._stress = np.zeros((self.radius.size, 2, 2))
        self._stale_pos = None  # positions of a compute that skipped the stress
        self.want_stress = True
        self.energy = 0.0
        self.lazy_passes = 0

    def compute(self, pos, force):
        if self.want_stress:
            self.energy = self.cells.compute(pos, self.radius, self.epsilon, self.cutoff,
                                             force, self._stress)
            self._stale_pos = None
        else:
            self.energy = self.cells.compute(pos, self.radius, self.epsilon, self.cutoff,
                                             force, None)
            if self._stale_pos is None:
                self._stale_pos = np.array(pos, dtype=np.float64)
            else:
                self._stale_pos[:] = pos
        return force

    @property
    def stress(self) -> np.ndarray:
        """Per-particle virial stress [N, 2, 2] of the last computed configuration."""
        if self._stale_pos is not None:
            self.cells.compute(self._stale_pos, self.radius, self.epsilon, self.cutoff,
                               np.empty_like(self._stale_pos), self._stress)
            self._stale_pos = None
            self.lazy_passes += 1
        return self._stress

    @property
    def max_overlap(self):
        return self.cells.last_max_overlap
