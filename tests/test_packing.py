"""Species counts at a requested Φ, radii arrays, and the reproducible dense start."""

import math

import numpy as np
import pytest

from fpd_fv.packing import random_packing
from fpd_fv.particles import (A_RADIUS, B_RADIUS, KIND_A, KIND_B, area_fraction,
                              choose_counts, make_radii)


def exhaustive_best(L, phi, a_A, a_B, probe):
    """Smallest |Φ − phi| over every (N_A, N_B) with |N_A − N_B| ≤ 1 holding the probe."""
    best = math.inf
    n_max = int(phi * L * L / (math.pi * (a_A ** 2 + a_B ** 2))) + 5
    for n_a in range(n_max + 2):
        for n_b in (n_a - 1, n_a, n_a + 1):
            if n_b < 0 or (n_a if probe == "A" else n_b) < 1:
                continue
            best = min(best, abs(math.pi * (n_a * a_A ** 2 + n_b * a_B ** 2) / L ** 2 - phi))
    return best


@pytest.mark.parametrize("L", [32.0, 64.0, 100.0, 256.0, 1024.0])
@pytest.mark.parametrize("phi", [0.0, 0.01, 0.3, 0.55, 0.7, 0.75, 0.8])
@pytest.mark.parametrize("probe", ["A", "B"])
def test_choose_counts_is_closest(L, phi, probe):
    n_a, n_b, phi_r = choose_counts(L, phi, A_RADIUS, B_RADIUS, probe=probe)
    assert n_a - n_b in (-1, 0, 1)
    assert (n_a if probe == "A" else n_b) >= 1
    assert phi_r == pytest.approx(math.pi * (n_a * A_RADIUS ** 2 + n_b * B_RADIUS ** 2) / L ** 2,
                                  rel=1e-14)
    assert abs(phi_r - phi) <= exhaustive_best(L, phi, A_RADIUS, B_RADIUS, probe) + 1e-15


def test_choose_counts_probe_only_and_errors():
    n_a, n_b, phi_r = choose_counts(64.0, 0.0)
    assert (n_a, n_b) == (1, 0) and phi_r == pytest.approx(math.pi * A_RADIUS ** 2 / 64 ** 2)
    assert choose_counts(64.0, 0.0, probe="B")[:2] == (0, 1)
    with pytest.raises(ValueError):
        choose_counts(64.0, 1.2)
    with pytest.raises(ValueError):
        choose_counts(64.0, 0.5, probe="C")


def test_make_radii():
    radius, species = make_radii(5, 4, "A", A_RADIUS, B_RADIUS)
    assert radius.dtype == np.float64 and species.dtype == np.int8
    assert radius[0] == A_RADIUS and species[0] == KIND_A
    assert (species == KIND_A).sum() == 5 and (species == KIND_B).sum() == 4
    np.testing.assert_array_equal(radius, np.where(species == KIND_A, A_RADIUS, B_RADIUS))
    radius, species = make_radii(3, 4, "B")
    assert species[0] == KIND_B and radius[0] == B_RADIUS
    with pytest.raises(ValueError):
        make_radii(0, 3, "A")


def max_overlap_bruteforce(pos, radius, L):
    d = pos[:, None] - pos[None]
    d -= L * np.floor(d / L + 0.5)
    R = np.hypot(d[..., 0], d[..., 1])
    sig = radius[:, None] + radius[None]
    ov = 1.0 - R / sig
    np.fill_diagonal(ov, -np.inf)
    return max(ov.max(), 0.0)


@pytest.fixture(scope="module")
def mixture_128():
    L = 128.0
    n_a, n_b, phi = choose_counts(L, 0.7)
    radius, _ = make_radii(n_a, n_b)
    return L, radius, phi


def test_packing_reaches_overlap_and_is_reproducible(mixture_128):
    L, radius, phi = mixture_128
    pos, info = random_packing(L, radius, seed=42, max_overlap=0.02, return_info=True)
    assert pos.shape == (radius.size, 2) and pos.dtype == np.float64
    assert np.all(pos >= 0.0) and np.all(pos < L)
    assert max_overlap_bruteforce(pos, radius, L) <= 0.02
    assert info.max_overlap == pytest.approx(max_overlap_bruteforce(pos, radius, L), rel=1e-12)
    assert info.phi == pytest.approx(area_fraction(radius, L)) == pytest.approx(phi)
    assert info.scales[-1] == 1.0 and info.scales[0] < 1.0
    assert info.iterations == sum(info.stage_iterations) > 0

    again = random_packing(L, radius, seed=42, max_overlap=0.02)
    assert again.tobytes() == pos.tobytes()
    other = random_packing(L, radius, seed=43, max_overlap=0.02)
    assert not np.array_equal(other, pos)


@pytest.mark.parametrize("phi,tol", [(0.8, 0.02), (0.7, 1e-3)])
def test_packing_dense_and_tight(phi, tol):
    L = 128.0
    radius, _ = make_radii(*choose_counts(L, phi)[:2])
    pos = random_packing(L, radius, seed=5, max_overlap=tol)
    assert max_overlap_bruteforce(pos, radius, L) <= tol
    assert np.all(pos >= 0.0) and np.all(pos < L)


def test_packing_single_particle():
    pos = random_packing(64.0, np.array([A_RADIUS]), seed=0)
    assert pos.shape == (1, 2) and np.all((pos >= 0) & (pos < 64.0))
