"""Viscous and solvent dissipation densities of the MAC fields (docs/physics.md §5.7)."""
from __future__ import annotations

import numpy as np

__all__ = ["dissipation_fields"]


def dissipation_fields(u, v, eta_c, eta_n, sumphi_c, eta_s, eta_p):
    """(solvent, viscous) dissipation densities at cell centres.

    viscous: 1/2 eta Gamma:Gamma with the local eta (``operators.
    dissipation_faces_to_center``; its lattice sum is the power of the viscous
    stress).  solvent (docs/physics.md §5.7): 1/2 eta_s Gamma:Gamma in the fluid, i.e. the same
    stencil with eta replaced by eta_s (1 - sum phi) at centres and nodes (sum phi at
    nodes from eta_n = eta_s + (eta_p - eta_s) sum phi).
    """
    from ..operators import dissipation_faces_to_center

    u = np.ascontiguousarray(u, dtype=np.float64)
    v = np.ascontiguousarray(v, dtype=np.float64)
    visc = np.empty_like(u)
    dissipation_faces_to_center(u, v, np.ascontiguousarray(eta_c, dtype=np.float64),
                                np.ascontiguousarray(eta_n, dtype=np.float64), visc)
    if eta_p > eta_s:
        phin = (np.asarray(eta_n, dtype=np.float64) - eta_s) / (eta_p - eta_s)
    else:
        phin = np.zeros_like(u)
    wc = eta_s * np.clip(1.0 - np.asarray(sumphi_c, dtype=np.float64), 0.0, 1.0)
    wn = eta_s * np.clip(1.0 - phin, 0.0, 1.0)
    solv = np.empty_like(u)
    dissipation_faces_to_center(u, v, np.ascontiguousarray(wc), np.ascontiguousarray(wn),
                                solv)
    return solv, visc
