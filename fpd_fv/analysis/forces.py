"""Pair forces of a snapshot for force-chain pictures (docs/physics.md §2.2, §5.9), in numpy.

U(R) = epsilon (sigma_ij / R)^36, sigma_ij = a_i + a_j, cut at R = cutoff sigma_ij;
the force on i from j is F^ij = -dU/dR R^ij/R = 36 U / R^2 R^ij with
R^ij = R_i - R_j (minimum image): the law and the image of :mod:`fpd_fv.particles`.  Pairs come from a periodic k-d tree
(scipy.spatial.cKDTree with ``boxsize``), so this scales to large N without the
solver's cell list.
"""
from __future__ import annotations

import numpy as np

from ..particles import minimum_image, soft36

__all__ = ["pair_forces", "PairSet"]


class PairSet:
    """Interacting pairs of one configuration: i, j (M,), separation
    ``d = R_i - R_j`` (M, 2, minimum image), |F^ij| ``magnitude`` (M,) and the
    per-particle ``force`` (N, 2) and stress trace ``trace`` (N,) they imply."""

    def __init__(self, i, j, d, magnitude, force, trace):
        self.i, self.j, self.d = i, j, d
        self.magnitude, self.force, self.trace = magnitude, force, trace

    def __len__(self):
        return len(self.i)


def pair_forces(pos, radius, L, epsilon=1.0, cutoff=1.5) -> PairSet:
    """Pairs within ``cutoff sigma_ij`` of ``pos`` (N, 2) in a periodic box of side L."""
    from scipy.spatial import cKDTree

    pos = np.mod(np.asarray(pos, dtype=np.float64), L)
    pos[pos >= L] = 0.0
    radius = np.asarray(radius, dtype=np.float64)
    N = len(radius)
    rmax = cutoff * 2.0 * radius.max()
    tree = cKDTree(pos, boxsize=L)
    pairs = tree.query_pairs(min(rmax, 0.5 * L * (1 - 1e-12)), output_type="ndarray")
    i, j = (pairs[:, 0], pairs[:, 1]) if len(pairs) else (np.zeros(0, int), np.zeros(0, int))
    d = minimum_image(pos[i] - pos[j], L)
    r2 = np.einsum("ka,ka->k", d, d)
    sig = radius[i] + radius[j]
    keep = r2 < (cutoff * sig) ** 2
    i, j, d, r2, sig = i[keep], j[keep], d[keep], r2[keep], sig[keep]
    u, fr = soft36(r2, sig, epsilon)
    f = fr[:, None] * d
    force = np.zeros((N, 2))
    np.add.at(force, i, f)
    np.add.at(force, j, -f)
    tr = 0.5 * fr * r2
    trace = np.zeros(N)
    np.add.at(trace, i, tr)
    np.add.at(trace, j, tr)
    return PairSet(i, j, d, fr * np.sqrt(r2), force, trace)
