"""Particle factories: non-overlapping random placement, seeding, truncated normal radii,
lattices."""
import math

import numpy as np
import pytest

import dem
from dem import factory


def gaps(pos, rad):
    """Surface gap of every pair i < j (all pairs, brute force)."""
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2) - rad[:, None] - rad[None]
    return d[np.triu_indices(len(pos), 1)]


def test_random_in_box_non_overlapping_and_inside():
    lo, hi = np.array([-0.01, 0.0, 0.005]), np.array([0.01, 0.015, 0.03])
    rad = factory.normal_radii(300, 1.0e-3, 0.2e-3, seed=1)
    pos = factory.random_in_box(300, rad, lo, hi, seed=7, gap=1e-5)
    assert pos.shape == (300, 3)
    assert gaps(pos, rad).min() >= 1e-5 - 1e-15
    assert np.all(pos - rad[:, None] >= lo - 1e-15) and np.all(pos + rad[:, None] <= hi + 1e-15)
    # uniform placement spreads over the box (not all in one corner)
    assert np.all(pos.max(axis=0) - pos.min(axis=0) > 0.8 * (hi - lo - 2 * rad.max()))


def test_random_in_cylinder_non_overlapping_and_inside():
    c, Rc, z0, z1 = (0.002, -0.003), 0.01, 0.0, 0.02
    pos = factory.random_in_cylinder(200, 1.2e-3, c, Rc, z0, z1, seed=3)
    rad = np.full(200, 1.2e-3)
    assert gaps(pos, rad).min() >= 0.0
    rho = np.hypot(pos[:, 0] - c[0], pos[:, 1] - c[1])
    assert np.all(rho <= Rc - 1.2e-3 + 1e-15)
    assert np.all((pos[:, 2] >= z0 + 1.2e-3) & (pos[:, 2] <= z1 - 1.2e-3))
    assert rho.max() > 0.8 * (Rc - 1.2e-3)        # reaches out towards the wall


def test_seeds():
    a = factory.random_in_box(50, 1e-3, (0, 0, 0), (0.02, 0.02, 0.02), seed=11)
    b = factory.random_in_box(50, 1e-3, (0, 0, 0), (0.02, 0.02, 0.02), seed=11)
    c = factory.random_in_box(50, 1e-3, (0, 0, 0), (0.02, 0.02, 0.02), seed=12)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-3
    d = factory.random_in_cylinder(50, 1e-3, (0, 0), 0.01, 0, 0.02, seed=11)
    e = factory.random_in_cylinder(50, 1e-3, (0, 0), 0.01, 0, 0.02, seed=11)
    f = factory.random_in_cylinder(50, 1e-3, (0, 0), 0.01, 0, 0.02, seed=5)
    np.testing.assert_array_equal(d, e)
    assert np.abs(d - f).max() > 1e-3


def test_too_many_spheres_is_an_input_error():
    # 1000 spheres of 1 mm radius: 4.2e-6 m^3 of solid in an 8e-6 m^3 box -- above the
    # random-sequential-addition jamming fraction (~0.38), impossible
    with pytest.raises(dem.DemInputError, match="only"):
        factory.random_in_box(1000, 1e-3, (0, 0, 0), (0.02, 0.02, 0.02), seed=0, max_attempts=200)
    with pytest.raises(dem.DemInputError):
        factory.random_in_cylinder(500, 1e-3, (0, 0), 0.005, 0, 0.02, seed=0, max_attempts=200)
    with pytest.raises(dem.DemInputError):   # a sphere larger than the box
        factory.random_in_box(1, 0.02, (0, 0, 0), (0.01, 0.01, 0.01), seed=0)
    with pytest.raises(dem.DemInputError):
        factory.random_in_box(3, 1e-3, (0, 0, 0), (0.01, -0.01, 0.01), seed=0)


def test_normal_radii_truncated_and_seeded():
    mean, sd = 2e-3, 0.4e-3
    r = factory.normal_radii(20000, mean, sd, seed=4, clip=1.0)
    assert np.all(np.abs(r - mean) <= 1.0 * sd)
    # a normal truncated at +-1 sd has sd * sqrt(1 - 2 phi(1) / (2 Phi(1) - 1)) = 0.5396 sd
    phi1 = math.exp(-0.5) / math.sqrt(2 * math.pi)
    trunc = math.sqrt(1 - 2 * phi1 / math.erf(1 / math.sqrt(2)))
    assert r.std() == pytest.approx(trunc * sd, rel=0.03)
    assert r.mean() == pytest.approx(mean, abs=3 * sd / math.sqrt(len(r)))
    np.testing.assert_array_equal(r, factory.normal_radii(20000, mean, sd, seed=4, clip=1.0))
    assert not np.array_equal(r, factory.normal_radii(20000, mean, sd, seed=5, clip=1.0))
    # clip 3: nearly the full normal, and nothing beyond 3 sd
    r3 = factory.normal_radii(20000, mean, sd / 2, seed=4)
    assert np.all(np.abs(r3 - mean) <= 3 * sd / 2)
    assert r3.std() == pytest.approx(0.9866 * sd / 2, rel=0.03)
    with pytest.raises(dem.DemInputError):
        factory.normal_radii(10, 1e-3, 0.5e-3, seed=0, clip=3.0)   # mean - 3 sd < 0
    with pytest.raises(dem.DemInputError):
        factory.normal_radii(0, 1e-3, 1e-4, seed=0)


def test_lattice_in_box():
    pts = factory.lattice_in_box((0, 0, 0), (0.01, 0.01, 0.01), 0.0025)
    assert pts.shape == (64, 3)      # 4 points per axis: 1.25, 3.75, 6.25, 8.75 mm
    np.testing.assert_allclose(np.unique(pts[:, 0]), [0.00125, 0.00375, 0.00625, 0.00875])
    # filled layer by layer from the bottom
    assert np.all(np.diff(pts[:, 2]) >= 0)
    np.testing.assert_allclose(pts[:16, 2], 0.00125)
    first = factory.lattice_in_box((0, 0, 0), (0.01, 0.01, 0.01), 0.0025, n=20)
    np.testing.assert_array_equal(first, pts[:20])
    # non-commensurate box: margin of spacing/2 to every face, spacing between neighbours
    lo, hi, s = np.array([0.0, -0.01, 0.002]), np.array([0.01, 0.013, 0.0071]), 0.003
    q = factory.lattice_in_box(lo, hi, s)
    assert np.all(q >= lo + s / 2 - 1e-12) and np.all(q <= hi - s / 2 + 1e-12)
    assert len(q) == 3 * 7 * 1
    assert gaps(q, np.full(len(q), s / 2)).min() == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(dem.DemInputError):
        factory.lattice_in_box((0, 0, 0), (0.01, 0.01, 0.01), 0.0025, n=65)
    with pytest.raises(dem.DemInputError):
        factory.lattice_in_box((0, 0, 0), (0.01, 0.01, 0.01), 0.0)
