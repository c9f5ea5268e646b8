"""Reproducible dense random starts at a given area fraction (docs/physics.md §2.3).

Random placement at Φ ≈ 0.7 overlaps badly and the r^-36 potential would then explode,
so the start is built by growing the disks while minimising their overlaps.

Protocol of :func:`random_packing`
----------------------------------
1. Place all N centres uniformly at random in [0, L)², drawn as
   ``numpy.random.default_rng(seed).uniform(0, L, size=(N, 2))`` (nothing else is drawn).
2. Scale all radii by s, a_i → s a_i, with s chosen so the scaled area fraction is
   Φ_0 = min(Φ, 0.2) (dilute); Φ = π Σ a_i² / L² is the target.
3. For stages k = 0 … K (K = ``n_stages``), with the area fraction growing linearly,
   Φ_k = Φ_0 + (Φ − Φ_0) k / K, i.e. s_k = (Φ_k / Φ)^½ and s_K = 1: minimise the harmonic
   overlap energy

       E = Σ_{pairs, R < σ} ½ (s σ_ij − R)²,       σ_ij = a_i + a_j,

   with FIRE (Bitzek et al., PRL 97, 170201 (2006); unit masses, semi-implicit Euler,
   Δt_0 = 0.1, Δt_max = 1, N_min = 5, f_inc = 1.1, f_dec = 0.5, α_0 = 0.1, f_α = 0.99),
   starting from the previous stage's positions, until the largest overlap
   max_ij (1 − R_ij / (s σ_ij)) ≤ ``max_overlap``.  Forces come from the same Numba cell
   list as the pair potential (:func:`fpd_fv.neighbors.pair_kernel`, ``HARMONIC``).
4. Return the stage-K positions wrapped into [0, L).  Failing to reach ``max_overlap`` at
   s = 1 within ``max_iter`` FIRE steps raises RuntimeError (Φ too close to jamming,
   Φ_J ≈ 0.84 for this mixture).

Everything after the draw is serial deterministic arithmetic, so the same seed, radii and
L give a bitwise identical result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .neighbors import (HARMONIC, _OFFSETS, CellList, build_cells, pair_kernel,
                        wrap_positions)
from .particles import area_fraction

PHI_START = 0.2
"""Area fraction of the first (dilute) stage."""

_DT0 = 0.1
_DT_MAX = 1.0
_DT_MIN = 1e-4
_N_MIN = 5
_F_INC = 1.1
_F_DEC = 0.5
_ALPHA0 = 0.1
_F_ALPHA = 0.99


@dataclass(frozen=True)
class PackingInfo:
    """Diagnostics of :func:`random_packing`."""

    phi: float
    """Area fraction of the returned packing."""
    max_overlap: float
    """Largest overlap max(0, 1 − R_ij/σ_ij) at s = 1."""
    energy: float
    """Harmonic overlap energy Σ ½ (σ_ij − R)² at s = 1 [length²]."""
    iterations: int
    """FIRE steps, all stages together."""
    stage_iterations: tuple
    """FIRE steps per stage."""
    scales: tuple
    """Radius scale factor s of each stage (the last is 1)."""


@njit(cache=True)
def _forces(pos, radius, L, nc, cell_of, cell_start, cursor, order, offsets, force, diag,
            no_stress, no_i, no_f):
    build_cells(pos, L, nc, cell_of, cell_start, cursor, order)
    energy, _ = pair_kernel(HARMONIC, pos, radius, L, 1.0, 1.0, nc, cell_start, order,
                            offsets, force, no_stress, False, no_i, no_i, no_f, diag)
    return energy


@njit(cache=True)
def fire_relax(pos, radius, L, nc, cell_of, cell_start, cursor, order, offsets, tol,
               max_iter, vel, force, diag):
    """FIRE minimisation of the harmonic overlap energy, in place on ``pos`` [N, 2].

    Stops when the largest overlap diag[0] ≤ tol or after max_iter steps.  vel, force
    [N, 2] are scratch.  Returns (steps taken, harmonic energy).
    """
    n = pos.shape[0]
    no_stress = np.zeros((0, 2, 2))
    no_i = np.zeros(0, dtype=np.int64)
    no_f = np.zeros((0, 2))
    energy = _forces(pos, radius, L, nc, cell_of, cell_start, cursor, order, offsets,
                     force, diag, no_stress, no_i, no_f)
    if diag[0] <= tol:
        return 0, energy
    for i in range(n):
        vel[i, 0] = 0.0
        vel[i, 1] = 0.0
    dt = _DT0
    alpha = _ALPHA0
    n_pos = 0
    for it in range(1, max_iter + 1):
        power = 0.0
        for i in range(n):
            power += force[i, 0] * vel[i, 0] + force[i, 1] * vel[i, 1]
        if power > 0.0:
            n_pos += 1
            if n_pos > _N_MIN:
                dt = min(dt * _F_INC, _DT_MAX)
                alpha *= _F_ALPHA
        else:
            # Uphill: step half back, stop, and restart cautiously.
            n_pos = 0
            dt = max(dt * _F_DEC, _DT_MIN)
            alpha = _ALPHA0
            for i in range(n):
                pos[i, 0] -= 0.5 * dt * vel[i, 0]
                pos[i, 1] -= 0.5 * dt * vel[i, 1]
                vel[i, 0] = 0.0
                vel[i, 1] = 0.0
        vv = 0.0
        ff = 0.0
        for i in range(n):
            vel[i, 0] += dt * force[i, 0]
            vel[i, 1] += dt * force[i, 1]
            vv += vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1]
            ff += force[i, 0] * force[i, 0] + force[i, 1] * force[i, 1]
        mix = alpha * np.sqrt(vv / ff) if ff > 0.0 else 0.0
        for i in range(n):
            vel[i, 0] = (1.0 - alpha) * vel[i, 0] + mix * force[i, 0]
            vel[i, 1] = (1.0 - alpha) * vel[i, 1] + mix * force[i, 1]
            pos[i, 0] += dt * vel[i, 0]
            pos[i, 1] += dt * vel[i, 1]
        wrap_positions(pos, L)
        energy = _forces(pos, radius, L, nc, cell_of, cell_start, cursor, order, offsets,
                         force, diag, no_stress, no_i, no_f)
        if diag[0] <= tol:
            return it, energy
    return max_iter, energy


def random_packing(L, radius, seed, max_overlap=0.02, *, n_stages=8, max_iter=200_000,
                   return_info=False):
    """Random overlap-free-ish packing of disks ``radius`` [N] in the periodic L×L box.

    Parameters
    ----------
    L : box side [lattice units].
    radius : float64 [N], particle radii [lattice units] (e.g. from
        :func:`fpd_fv.particles.make_radii`); Φ = π Σ a_i² / L².
    seed : seed of ``numpy.random.default_rng``.
    max_overlap : required largest overlap 1 − R_ij/σ_ij at the end.
    n_stages : growth stages after the dilute one (see the module docstring).
    max_iter : FIRE steps allowed per stage.
    return_info : also return a :class:`PackingInfo`.

    Returns
    -------
    pos : float64 [N, 2] in [0, L); and PackingInfo if ``return_info``.
    """
    L = float(L)
    radius = np.ascontiguousarray(radius, dtype=np.float64)
    if radius.ndim != 1 or radius.size == 0 or np.any(radius <= 0):
        raise ValueError("radius must be a non-empty 1-D array of positive radii")
    if not (max_overlap > 0):
        raise ValueError(f"max_overlap must be positive, got {max_overlap!r}")
    if int(n_stages) < 0:
        raise ValueError(f"n_stages must be ≥ 0, got {n_stages!r}")
    n = radius.size
    phi = area_fraction(radius, L)
    if phi >= 0.9:
        raise ValueError(f"area fraction {phi:.3f} is beyond disk jamming; cannot pack")

    rng = np.random.default_rng(seed)
    pos = np.ascontiguousarray(rng.uniform(0.0, L, size=(n, 2)))

    phi0 = min(phi, PHI_START)
    k = int(n_stages)
    phis = [phi0 + (phi - phi0) * i / k for i in range(k + 1)] if k > 0 else [phi]
    scales = [float(np.sqrt(p / phi)) if phi > 0 else 1.0 for p in phis]
    scales[-1] = 1.0

    vel = np.zeros((n, 2))
    force = np.zeros((n, 2))
    diag = np.zeros(1)
    stage_iters = []
    energy = 0.0
    for s in scales:
        rad_s = s * radius
        cl = CellList(L, 2.0 * float(rad_s.max()))
        cl._prepare(pos, rad_s, 1.0)  # allocates the work arrays
        it, energy = fire_relax(pos, rad_s, L, cl.nc_cells, cl._cell_of, cl._cell_start,
                                cl._cursor, cl._order, _OFFSETS, float(max_overlap),
                                int(max_iter), vel, force, diag)
        stage_iters.append(int(it))
        if diag[0] > max_overlap and s == 1.0:
            raise RuntimeError(
                f"packing at phi={phi:.4f} (L={L:g}, N={n}, seed={seed}) did not reach "
                f"max overlap {max_overlap} in {max_iter} FIRE steps (reached {diag[0]:.4g})")
    wrap_positions(pos, L)
    if not return_info:
        return pos
    info = PackingInfo(phi=phi, max_overlap=float(diag[0]), energy=float(energy),
                       iterations=int(sum(stage_iters)), stage_iterations=tuple(stage_iters),
                       scales=tuple(scales))
    return pos, info
