"""Particle species, counts at a requested area fraction, and radii arrays (docs/physics.md §2.1).

The suspension is a binary mixture of soft disks, species A (radius a_A = 8.96) and
species B (radius a_B = 6.4), radius ratio 1.4, with N_A ≈ N_B.  The area fraction is

    Φ = π (N_A a_A² + N_B a_B²) / L²                                  [physics.md §2.1]

The probe is one particle of its species (A by default) and has index 0 in every array.
Lengths are in lattice units (spacing Δ = 1).

The periodic minimum image and the soft-core pair law (docs/physics.md §2.2) are here once, in
NumPy (:func:`minimum_image`, :func:`soft36`): the twin that the analysis, the output
and the tests use.  The solver's Numba kernels of the same law (the cell-list pass,
the per-particle stress) live in :mod:`fpd_fv.neighbors`; the dense start in
:mod:`fpd_fv.packing`.
"""

from __future__ import annotations

import math

import numpy as np

A_RADIUS = 8.96
"""Radius of species A [lattice units]."""
B_RADIUS = 6.4
"""Radius of species B [lattice units]."""
KIND_A = 0
KIND_B = 1
KIND_NAMES = ("A", "B")


def minimum_image(d, L):
    """``d`` folded into [-L/2, L/2) (periodic minimum image), elementwise: separations
    [lattice units] in a periodic box of side ``L``."""
    d = np.asarray(d, dtype=np.float64)
    return d - L * np.floor(d / L + 0.5)


def soft36(r2, sigma, epsilon=1.0):
    """The soft-core pair law U(R) = epsilon (sigma/R)^36 (docs/physics.md §2.2) at squared distances
    ``r2`` [lattice units²] for contact distances ``sigma = a_i + a_j`` (arrays that
    broadcast): returns ``(U, f)`` with the force on i from j F^ij = f R^ij,
    f = -(dU/dR)/R = 36 U / R².  No cutoff: the caller keeps the pairs with
    R < cutoff sigma."""
    u = epsilon * (sigma * sigma / r2) ** 18
    return u, 36.0 * u / r2


def _species_index(probe) -> int:
    if isinstance(probe, str):
        key = probe.strip().upper()
        if key in KIND_NAMES:
            return KIND_NAMES.index(key)
    elif probe in (KIND_A, KIND_B):
        return int(probe)
    raise ValueError(f"probe species must be 'A' or 'B' (or 0/1), got {probe!r}")


def area_fraction(radius, L: float) -> float:
    """Φ = π Σ_i a_i² / L² for radii ``radius`` [N] in a periodic L×L box."""
    radius = np.asarray(radius, dtype=np.float64)
    return float(math.pi * np.sum(radius * radius) / (L * L))


def choose_counts(L: float, phi: float, a_A: float = A_RADIUS, a_B: float = B_RADIUS,
                  probe="A") -> tuple[int, int, float]:
    """Counts (N_A, N_B) whose area fraction is closest to ``phi``.

    Among all pairs with |N_A − N_B| ≤ 1 that contain at least one particle of the
    probe's species, pick the one minimising |Φ(N_A, N_B) − phi|; ties go to the
    smaller N, then the smaller Φ.  ``phi = 0`` therefore gives the probe alone (N = 1).

    Parameters
    ----------
    L : box side [lattice units].
    phi : requested area fraction, 0 ≤ phi < 1.
    a_A, a_B : species radii [lattice units].
    probe : species of the probe, 'A' (default) or 'B'.

    Returns
    -------
    (N_A, N_B, phi_realised)
    """
    if not (L > 0):
        raise ValueError(f"box side L must be positive, got {L!r}")
    if not (0.0 <= phi < 1.0):
        raise ValueError(f"area fraction phi must be in [0, 1), got {phi!r}")
    if not (a_A > 0 and a_B > 0):
        raise ValueError(f"radii must be positive, got a_A={a_A!r}, a_B={a_B!r}")
    p = _species_index(probe)
    area = L * L
    pair_phi = math.pi * (a_A * a_A + a_B * a_B) / area
    n_max = int(math.ceil(phi / pair_phi)) + 2

    best = None
    for n in range(n_max + 1):
        for n_a, n_b in ((n, n), (n + 1, n), (n, n + 1)):
            if (n_a, n_b)[p] < 1:
                continue
            phi_c = math.pi * (n_a * a_A * a_A + n_b * a_B * a_B) / area
            key = (abs(phi_c - phi), n_a + n_b, phi_c)
            if best is None or key < best[0]:
                best = (key, n_a, n_b, phi_c)
    _, n_a, n_b, phi_c = best
    return n_a, n_b, phi_c


def make_radii(N_A: int, N_B: int, probe="A", a_A: float = A_RADIUS,
               a_B: float = B_RADIUS):
    """Radii and species of the mixture with the probe at index 0.

    Order: the probe, then the other particles of the probe's species, then the other
    species.

    Returns
    -------
    radius : float64 [N], N = N_A + N_B [lattice units]
    species : int8 [N], 0 = A, 1 = B
    """
    N_A, N_B = int(N_A), int(N_B)
    if N_A < 0 or N_B < 0:
        raise ValueError(f"counts must be non-negative, got N_A={N_A}, N_B={N_B}")
    p = _species_index(probe)
    counts = (N_A, N_B)
    if counts[p] < 1:
        raise ValueError(f"the probe is a {KIND_NAMES[p]} particle but N_{KIND_NAMES[p]} = 0")
    radii = (float(a_A), float(a_B))
    other = 1 - p
    species = np.empty(N_A + N_B, dtype=np.int8)
    species[:counts[p]] = p
    species[counts[p]:] = other
    radius = np.where(species == KIND_A, radii[0], radii[1]).astype(np.float64)
    return radius, species
