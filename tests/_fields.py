"""Shared test helper: random face velocities and viscosity fields on an L x L lattice."""
import numpy as np


def random_fields(L, seed, contrast=50.0):
    """(u, v, eta_c, eta_n): standard-normal velocities, viscosities uniform in [1, contrast]."""
    rng = np.random.default_rng(seed)
    u, v = rng.standard_normal((2, L, L))
    eta_c = 1.0 + (contrast - 1.0) * rng.random((L, L))
    eta_n = 1.0 + (contrast - 1.0) * rng.random((L, L))
    return u, v, eta_c, eta_n
