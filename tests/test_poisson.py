"""The FFT projection (fpd_fv.poisson): discretely divergence-free to round-off."""
import numpy as np
import pytest

from fpd_fv.operators import div_faces_to_center
from fpd_fv.poisson import Projector

from _fields import random_fields


@pytest.mark.parametrize("L", [8, 33])
def test_projection_divergence_free_to_roundoff(L):
    u, v, _, _ = random_fields(L, 1)
    proj = Projector(L)
    phi = proj.project(u, v, 0.7)
    div = np.empty((L, L))
    div_faces_to_center(u, v, div)
    assert np.abs(div).max() < 1e-13 * np.abs(u).max()
    assert np.isfinite(phi).all()
    # projecting twice changes nothing (a projection is idempotent)
    u2, v2 = u.copy(), v.copy()
    proj.project(u2, v2, 0.7)
    assert np.abs(u2 - u).max() < 1e-13
