"""Cell-list pair forces against the brute-force twin, −∇U, momentum and stress symmetry."""

import numpy as np
import pytest

from fpd_fv.neighbors import (CellList, pair_forces, pair_forces_bruteforce, pair_list)
from fpd_fv.particles import A_RADIUS, B_RADIUS

CUTOFF = 1.5
R_CUT_MAX = 2 * A_RADIUS * CUTOFF  # 26.88


def lattice_config(L, n, seed, jitter=0.12):
    """n×n jittered lattice filling the periodic box (pairs across every edge), random
    A/B species; neighbours sit around R/σ ≈ 1 so energies stay finite but overlaps occur."""
    rng = np.random.default_rng(seed)
    h = L / n
    g = (np.arange(n) + rng.uniform(-0.5, 0.5)) * h  # shift so some cross x = 0, L
    pos = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    pos = pos + rng.uniform(-jitter, jitter, pos.shape) * h
    radius = np.where(rng.random(n * n) < 0.5, A_RADIUS, B_RADIUS)
    return pos, radius


def assert_same(a, b, rtol=1e-12):
    scale = max(np.abs(b.force).max(), 1e-300)
    np.testing.assert_allclose(a.force, b.force, rtol=rtol, atol=rtol * scale)
    sscale = max(np.abs(b.stress).max(), 1e-300)
    np.testing.assert_allclose(a.stress, b.stress, rtol=rtol, atol=rtol * sscale)
    np.testing.assert_allclose(a.energy, b.energy, rtol=rtol)
    np.testing.assert_allclose(a.max_overlap, b.max_overlap, rtol=rtol)


# (L, lattice n): L=40 has 1 cell per side, L=60 has 2 (all-pairs fallback), L=90 has
# exactly 3 (smallest half-shell case), L=256 has 9.
CASES = [(40.0, 2), (40.0, 3), (60.0, 4), (90.0, 6), (256.0, 15)]


@pytest.mark.parametrize("L,n", CASES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cell_list_matches_bruteforce(L, n, seed):
    pos, radius = lattice_config(L, n, seed)
    fast = pair_forces(pos, radius, L)
    slow = pair_forces_bruteforce(pos, radius, L)
    assert slow.energy > 0 and np.abs(slow.force).max() > 0
    assert_same(fast, slow)


@pytest.mark.parametrize("L,n", CASES)
def test_harmonic_matches_bruteforce(L, n):
    pos, radius = lattice_config(L, n, 7, jitter=0.2)
    fast = pair_forces(pos, radius, L, cutoff=1.0, potential="harmonic")
    slow = pair_forces_bruteforce(pos, radius, L, cutoff=1.0, potential="harmonic")
    assert slow.max_overlap > 0
    assert_same(fast, slow)


def test_cell_modes():
    assert CellList(40.0, R_CUT_MAX).all_pairs
    assert CellList(60.0, R_CUT_MAX).nc == 2
    cl = CellList(90.0, R_CUT_MAX)
    assert cl.nc == 3 and not cl.all_pairs and 90.0 / cl.nc >= R_CUT_MAX
    assert CellList(256.0, R_CUT_MAX).nc == 9


def test_periodic_images_and_translation_invariance():
    L = 256.0
    pos, radius = lattice_config(L, 15, 3)
    ref = pair_forces(pos, radius, L)
    rng = np.random.default_rng(11)
    shifted = pos + rng.integers(-2, 3, pos.shape) * L  # same particles, other images
    assert_same(pair_forces(shifted, radius, L), ref)
    moved = (pos + np.array([123.4, -77.7])) % L        # rigid translation
    assert_same(pair_forces(moved, radius, L), ref, rtol=1e-9)


def test_reused_cell_list_and_out():
    L = 256.0
    cl = CellList(L, R_CUT_MAX)
    force = np.empty((225, 2))
    stress = np.empty((225, 2, 2))
    for seed in range(3):
        pos, radius = lattice_config(L, 15, seed)
        energy = cl.compute(pos, radius, 1.0, CUTOFF, force, stress)
        slow = pair_forces_bruteforce(pos, radius, L)
        np.testing.assert_allclose(energy, slow.energy, rtol=1e-12)
        np.testing.assert_allclose(force, slow.force, rtol=1e-12,
                                   atol=1e-12 * np.abs(slow.force).max())
    assert cl.reallocations == 1
    out = pair_forces(pos, radius, L)
    assert pair_forces(pos, radius, L, out=out) is out


def test_rejects_range_beyond_cells():
    cl = CellList(256.0, 2 * B_RADIUS * CUTOFF)
    pos, radius = lattice_config(256.0, 15, 0)
    with pytest.raises(ValueError, match="r_cut_max"):
        cl.compute(pos, radius, 1.0, CUTOFF, np.empty_like(pos))


@pytest.mark.parametrize("L,n,seed", [(90.0, 6, 4), (256.0, 15, 5), (40.0, 3, 6)])
def test_force_is_minus_energy_gradient(L, n, seed):
    pos, radius = lattice_config(L, n, seed, jitter=0.06)
    res = pair_forces(pos, radius, L)
    # Precondition: no pair within the finite-difference step of the (unshifted) cutoff.
    d = pos[:, None] - pos[None]
    d -= L * np.floor(d / L + 0.5)
    R = np.hypot(d[..., 0], d[..., 1])
    sig = radius[:, None] + radius[None]
    off = ~np.eye(len(radius), dtype=bool)
    assert np.abs(R - CUTOFF * sig)[off].min() > 1e-4
    h = 1e-6
    rng = np.random.default_rng(seed)
    for i in rng.choice(len(radius), size=6, replace=False):
        for a in range(2):
            p = pos.copy()
            p[i, a] += h
            e_plus = pair_forces(p, radius, L).energy
            p[i, a] -= 2 * h
            e_minus = pair_forces(p, radius, L).energy
            grad = (e_plus - e_minus) / (2 * h)
            scale = max(abs(res.force[i, a]), 1e-3 * np.abs(res.force).max())
            assert abs(-grad - res.force[i, a]) <= 1e-6 * scale + 1e-7


@pytest.mark.parametrize("L,n", CASES)
def test_momentum_and_stress_symmetry(L, n):
    pos, radius = lattice_config(L, n, 8)
    res = pair_forces(pos, radius, L)
    net = res.force.sum(axis=0)
    assert np.all(np.abs(net) <= 1e-13 * np.abs(res.force).sum())
    np.testing.assert_array_equal(res.stress[:, 0, 1], res.stress[:, 1, 0])
    # Trace: Σ_i σ^i_αα = Σ_pairs F^ij · R^ij > 0 for a repulsive potential.
    assert np.all(res.trace >= 0) and res.trace.sum() > 0
    np.testing.assert_allclose(res.trace, res.stress[:, 0, 0] + res.stress[:, 1, 1])


@pytest.mark.parametrize("L,n", [(40.0, 3), (90.0, 6), (256.0, 15)])
def test_pair_list(L, n):
    pos, radius = lattice_config(L, n, 9)
    pairs = pair_list(pos, radius, L)
    slow = pair_forces_bruteforce(pos, radius, L)
    assert np.all(pairs.i < pairs.j)
    order = np.lexsort((pairs.j, pairs.i))
    np.testing.assert_array_equal(order, np.arange(len(pairs)))
    force = np.zeros_like(pos)
    np.add.at(force, pairs.i, pairs.force)
    np.add.at(force, pairs.j, -pairs.force)
    np.testing.assert_allclose(force, slow.force, rtol=1e-12,
                               atol=1e-12 * np.abs(slow.force).max())
    np.testing.assert_allclose(pairs.magnitude, np.hypot(*pairs.force.T))
    d = pos[:, None] - pos[None]
    d -= L * np.floor(d / L + 0.5)
    sig = radius[:, None] + radius[None]
    inside = np.triu(np.einsum("ija,ija->ij", d, d) < (CUTOFF * sig) ** 2, k=1)
    assert len(pairs) == inside.sum()


def test_single_particle_and_no_contacts():
    res = pair_forces(np.array([[3.0, 4.0]]), np.array([A_RADIUS]), 64.0)
    assert res.energy == 0 and np.all(res.force == 0) and np.all(res.stress == 0)
    far = np.array([[10.0, 10.0], [60.0, 60.0]])
    res = pair_forces(far, np.array([A_RADIUS, B_RADIUS]), 128.0)
    assert res.energy == 0 and np.all(res.force == 0)


def test_pair_list_grows_its_buffer():
    # A long cutoff gives ~20 pairs per particle, beyond the first guess of 8 N.
    L, cutoff = 256.0, 4.0
    pos, radius = lattice_config(L, 15, 10)
    pairs = pair_list(pos, radius, L, cutoff=cutoff)
    assert len(pairs) > 8 * len(radius) + 16
    slow = pair_forces_bruteforce(pos, radius, L, cutoff=cutoff)
    force = np.zeros_like(pos)
    np.add.at(force, pairs.i, pairs.force)
    np.add.at(force, pairs.j, -pairs.force)
    np.testing.assert_allclose(force, slow.force, rtol=1e-12,
                               atol=1e-12 * np.abs(slow.force).max())


@pytest.mark.parametrize("L,n", [(40.0, 3), (90.0, 6), (256.0, 15), (600.0, 36)])
def test_cell_sorted_pass_equals_the_unsorted_kernel_bit_for_bit(L, n):
    # CellList runs the pass on a copy sorted by cell (locality at large N); it visits
    # the same pairs in the same order, so forces, stresses, energy and pairs must
    # equal the plain kernel's exactly, not just within round-off
    from fpd_fv.neighbors import _EMPTY_F, _EMPTY_I, _OFFSETS, SOFT36, pair_kernel

    pos, radius = lattice_config(L, n, seed=3)
    rng = np.random.default_rng(0)
    pos = pos[rng.permutation(len(pos))]  # particle order unrelated to space
    cl = CellList(L, R_CUT_MAX)
    f1, s1 = np.empty_like(pos), np.empty((len(pos), 2, 2))
    e1 = cl.compute(pos, radius, force=f1, stress=s1)
    f0, s0, diag = np.empty_like(pos), np.empty((len(pos), 2, 2)), np.zeros(1)
    e0, _ = pair_kernel(SOFT36, pos, radius, L, 1.0, CUTOFF, cl.nc_cells, cl._cell_start,
                        cl._order, _OFFSETS, f0, s0, True, _EMPTY_I, _EMPTY_I, _EMPTY_F,
                        diag)
    assert np.array_equal(f1, f0) and np.array_equal(s1, s0) and e1 == e0
    assert cl.last_max_overlap == diag[0] > 0
    pl = cl.pairs(pos, radius)
    assert np.all(pl.i < pl.j) and len(pl) > len(pos)
    # the pair forces add up to each particle's force (force on i from j, j on i)
    acc = np.zeros_like(pos)
    np.add.at(acc, pl.i, pl.force)
    np.add.at(acc, pl.j, -pl.force)
    np.testing.assert_allclose(acc, f0, rtol=1e-12, atol=1e-12 * np.abs(f0).max())
