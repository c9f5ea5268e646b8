"""MAC stencils (fpd_fv.operators): exact claims."""
import numpy as np
import pytest

from fpd_fv.operators import (advection_faces_to_faces, dissipation_faces_to_center,
                              stress_div_faces_to_faces)
from fpd_fv.poisson import Projector

from _fields import random_fields


def test_dissipation_is_the_energy_of_the_stress_operator():
    L = 12
    u, v, eta_c, eta_n = random_fields(L, 3)
    dx, dy = np.empty((L, L)), np.empty((L, L))
    stress_div_faces_to_faces(u, v, eta_c, eta_n, dx, dy)
    e = np.empty((L, L))
    dissipation_faces_to_center(u, v, eta_c, eta_n, e)
    assert e.min() >= 0
    assert e.sum() == pytest.approx(-(u * dx + v * dy).sum(), rel=1e-12)


def test_flux_form_stencils_sum_to_zero():
    L = 10
    u, v, eta_c, eta_n = random_fields(L, 4)
    out = np.empty((2, L, L))
    advection_faces_to_faces(u, v, out[0], out[1])
    scale = np.abs(out).max()
    assert abs(out[0].sum()) < 1e-13 * scale * L * L
    assert abs(out[1].sum()) < 1e-13 * scale * L * L
    stress_div_faces_to_faces(u, v, eta_c, eta_n, out[0], out[1])
    scale = np.abs(out).max()
    assert abs(out[0].sum()) < 1e-13 * scale * L * L
    assert abs(out[1].sum()) < 1e-13 * scale * L * L


def test_advection_conserves_kinetic_energy_of_divergence_free_field():
    # the central MAC divergence form is skew-symmetric for div v = 0
    L = 16
    u, v, _, _ = random_fields(L, 5)
    Projector(L).project(u, v, 1.0)
    nx, ny = np.empty((L, L)), np.empty((L, L))
    advection_faces_to_faces(u, v, nx, ny)
    power = (u * nx + v * ny).sum()
    assert abs(power) < 1e-12 * np.abs(nx).max() * np.abs(u).max() * L * L
