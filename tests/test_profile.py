"""Smooth profiles (fpd_fv.profile): spreading and averaging share their weights exactly, the
profile matches its definition and the shape factors."""
import numpy as np
import pytest

from fpd_fv.profile import Profiles, shape_factors


def test_spreading_and_averaging_share_weights_exactly():
    L = 48
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, L, (5, 2))
    pos[0] = [0.2, L - 0.3]  # straddles both periodic edges
    radius = np.array([8.96, 6.4, 8.96, 6.4, 6.4])
    prof = Profiles(L, radius, 1.0, 1.0, 50.0)
    prof.update(pos)
    F = rng.standard_normal((5, 2))
    fx, fy = np.zeros((L, L)), np.zeros((L, L))
    prof.spread(F, fx, fy)
    assert fx.sum() == pytest.approx(F[:, 0].sum(), abs=1e-13)
    assert fy.sum() == pytest.approx(F[:, 1].sum(), abs=1e-13)
    # a uniform velocity is averaged to itself
    V = prof.average(np.full((L, L), 0.7), np.full((L, L), -0.2), np.zeros((5, 2)))
    assert np.allclose(V, [0.7, -0.2], rtol=0, atol=1e-14)
    # adjointness: the power of the spread forces equals sum_i F_i . V_i
    u, v = rng.standard_normal((2, L, L))
    V = prof.average(u, v, np.zeros((5, 2)))
    for k in range(5):
        fx[:], fy[:] = 0, 0
        one = np.zeros((5, 2))
        one[k] = F[k]
        prof.spread(one, fx, fy)
        assert (fx * u + fy * v).sum() == pytest.approx(F[k] @ V[k], rel=1e-12)


def test_profile_matches_its_definition_and_shape_factors():
    L = 40
    X = np.array([[13.37, 20.5]])
    prof = Profiles(L, np.array([8.96]), 1.0, 1.0, 50.0)
    prof.update(X)
    i = np.arange(L)
    xc, yc = np.meshgrid(i + 0.5, i + 0.5, indexing="ij")
    dx = (xc - X[0, 0] + L / 2) % L - L / 2  # minimum image
    dy = (yc - X[0, 1] + L / 2) % L - L / 2
    d = np.hypot(dx, dy)
    phi = 0.5 * (np.tanh(8.96 - d) + 1)
    phi[d > 8.96 + 8] = 0
    assert np.abs(prof.sumphi_c - phi).max() < 1e-15
    assert np.abs(prof.eta_c - (1 + 49 * phi)).max() < 1e-12
    om, om2 = shape_factors(8.96, 1.0)
    # the sum depends on the sub-lattice position only at the 2e-6 level
    assert prof.omx[0] == pytest.approx(om, rel=1e-5)
    # Sommerfeld expansion of the tanh (Fermi) profile: Omega = pi a^2 + pi^3 xi^2 / 12,
    # and Omega - Omega' ~ pi a xi for a >> xi
    assert om == pytest.approx(np.pi * 8.96 ** 2 + np.pi ** 3 / 12, rel=1e-6)
    assert (om - om2) / (np.pi * 8.96) == pytest.approx(1.0, abs=0.02)
