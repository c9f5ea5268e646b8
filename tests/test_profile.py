"""Smooth profiles (fpd_fv.profile): spreading and averaging share their weights exactly, the
profile matches its definition and the shape factors."""
import numpy as np
import pytest

from fpd_fv.profile import (CUT, TABLE, TABLE_DENSITY, TABLE_ERROR, Z_SAT, Profiles,
                             profile_table, shape_factors)


@pytest.mark.parametrize("kind", ["table", "exact"])
def test_spreading_and_averaging_share_weights_exactly(kind):
    L = 48
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, L, (5, 2))
    pos[0] = [0.2, L - 0.3]  # straddles both periodic edges
    radius = np.array([8.96, 6.4, 8.96, 6.4, 6.4])
    prof = Profiles(L, radius, 1.0, 1.0, 50.0, kind=kind)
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


@pytest.mark.parametrize("kind, tol", [("exact", 1e-15), ("table", TABLE_ERROR)])
def test_profile_matches_its_definition_and_shape_factors(kind, tol):
    L = 40
    X = np.array([[13.37, 20.5]])
    prof = Profiles(L, np.array([8.96]), 1.0, 1.0, 50.0, kind=kind)
    prof.update(X)
    i = np.arange(L)
    xc, yc = np.meshgrid(i + 0.5, i + 0.5, indexing="ij")
    dx = (xc - X[0, 0] + L / 2) % L - L / 2  # minimum image
    dy = (yc - X[0, 1] + L / 2) % L - L / 2
    d = np.hypot(dx, dy)
    phi = 0.5 * (np.tanh(8.96 - d) + 1)
    phi[d > 8.96 + 8] = 0
    assert np.abs(prof.sumphi_c - phi).max() <= tol
    assert np.abs(prof.eta_c - (1 + 49 * phi)).max() < 49 * tol + 1e-13
    om, om2 = shape_factors(8.96, 1.0)
    # the sum depends on the sub-lattice position only at the 2e-6 level
    assert prof.omx[0] == pytest.approx(om, rel=1e-5)
    # Sommerfeld expansion of the tanh (Fermi) profile: Omega = pi a^2 + pi^3 xi^2 / 12,
    # and Omega - Omega' ~ pi a xi for a >> xi
    assert om == pytest.approx(np.pi * 8.96 ** 2 + np.pi ** 3 / 12, rel=1e-6)
    assert (om - om2) / (np.pi * 8.96) == pytest.approx(1.0, abs=0.02)


def test_table_error_is_the_hermite_bound_and_saturation_is_exact():
    """The cubic Hermite table of s(z) = 1/(1 + exp(-2 z)) errs by at most
    h^4 max|d^4 s/dz^4| / 384 (attained, so TABLE_ERROR is that number) and converges
    at fourth order in the spacing h."""
    z = np.linspace(-CUT, Z_SAT, 1_000_003)

    def err(tab, density):
        x = (z + CUT) * density
        k = np.minimum(x.astype(np.int64), tab.shape[0] - 1)
        t = x - k
        c = tab[k]
        f = c[:, 0] + t * (c[:, 1] + t * (c[:, 2] + t * c[:, 3]))
        return np.abs(f - 1.0 / (1.0 + np.exp(-2.0 * z))).max()

    e = err(TABLE, TABLE_DENSITY)
    assert 0.9 * TABLE_ERROR < e <= TABLE_ERROR
    e32, e64 = err(profile_table(32), 32), err(profile_table(64), 64)
    assert np.log2(e32 / e64) == pytest.approx(4.0, abs=0.1)
    # at the saturation the exact sampler rounds to 1.0 as well
    assert 1.0 / (1.0 + np.exp(-2.0 * Z_SAT)) == 1.0


@pytest.mark.parametrize("L, n", [(48, 6), (128, 40)])
def test_table_sampler_matches_the_exact_one_everywhere(L, n):
    """Both samplers over random positions (periodic edges included), both radii and
    a patch as large as the box (L = 48): every sample within TABLE_ERROR, the face
    sums within P^2 TABLE_ERROR, the patch origins identical."""
    rng = np.random.default_rng(L)
    pos = rng.uniform(0, L, (n, 2))
    pos[0] = [0.0, L - 1e-9]
    radius = np.where(rng.random(n) < 0.5, 8.96, 6.4)
    a = Profiles(L, radius, 1.0, 1.0, 50.0, kind="exact")
    b = Profiles(L, radius, 1.0, 1.0, 50.0, kind="table")
    a.update(pos)
    b.update(pos)
    assert np.array_equal(a.origin, b.origin)
    for name in ("phix", "phiy", "phic", "phin"):
        assert np.abs(getattr(a, name) - getattr(b, name)).max() <= TABLE_ERROR, name
    for name in ("sumphi_c", "sumphi_n"):  # at most a few particles overlap a site
        assert np.abs(getattr(a, name) - getattr(b, name)).max() <= 4 * TABLE_ERROR, name
    P2 = a.P * a.P
    for name in ("omx", "omy", "om2x", "om2y"):
        assert np.abs(getattr(a, name) - getattr(b, name)).max() <= P2 * TABLE_ERROR, name
    # samples beyond the truncation radius are exactly zero in both
    assert np.array_equal(a.phix == 0.0, b.phix == 0.0)
    assert np.array_equal(a.phin == 0.0, b.phin == 0.0)


def test_profile_kind_is_checked():
    with pytest.raises(ValueError, match="profile kind"):
        Profiles(32, np.array([6.4]), 1.0, 1.0, 50.0, kind="fast")
