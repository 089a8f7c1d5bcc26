"""Seed volume formula of docs/sources.md and its inverse (axes scaled to a volume)."""
import numpy as np
import pytest

from dem.shapes import scale_axes_to_volume, seed_volume


def test_sphere_limit():
    assert seed_volume(2.0, 2.0, 2.0) == pytest.approx(np.pi * 8 / 6)


def test_study_a_mean_axes_hand_computed():
    # B = sqrt(5.00 * 4.57) = 4.78017; V = pi * 22.85 * 9.32^2 / (6 * (18.64 - 4.78017))
    hand = np.pi * 22.85 * 9.32**2 / (6 * (2 * 9.32 - np.sqrt(22.85)))
    v = seed_volume(9.32, 5.00, 4.57)
    assert v == pytest.approx(hand, rel=1e-12)
    assert v == pytest.approx(74.982, abs=1e-3)
    # near the published mean of the seed volumes, 75.13 mm^3, and below it
    assert 0 < 75.13 - v < 0.3


def test_si_units_scale_as_length_cubed():
    assert seed_volume(9.32e-3, 5.00e-3, 4.57e-3) == pytest.approx(seed_volume(9.32, 5.0, 4.57) * 1e-9)


def test_mean_of_volumes_exceeds_volume_of_means_study_b():
    """Study B: V(mean axes) = 58.96 mm^3 against a published mean volume of 59.15 mm^3.

    V curves upward along each axis (positive second derivatives), so with independent axes
    the mean of the volumes exceeds the volume of the mean axes; with independent normal axes
    of the published sd the second-order (delta-method) gap matches a Monte Carlo mean.
    (Correlated axes add cross terms; the gap can then have either sign.)
    """
    mean = np.array([9.04, 4.66, 4.06])
    sd = np.array([0.48, 0.28, 0.29])
    v0 = seed_volume(*mean)
    assert v0 == pytest.approx(58.961, abs=1e-3)
    h = 1e-3
    second = 0.0
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        d2 = (seed_volume(*(mean + e)) - 2 * v0 + seed_volume(*(mean - e))) / h**2
        second += 0.5 * d2 * sd[k] ** 2
    rng = np.random.default_rng(1)
    n = 400_000
    V = seed_volume(*(rng.normal(mean[k], sd[k], n) for k in range(3)))
    assert second > 0
    assert V.mean() - v0 == pytest.approx(second, abs=0.03)
    assert v0 < V.mean() < 59.15 + 0.2


def test_scale_axes_to_volume():
    L, W, T = scale_axes_to_volume(9.32, 5.00, 4.57, 75.13)
    assert seed_volume(L, W, T) == pytest.approx(75.13, rel=1e-12)
    assert W / L == pytest.approx(5.00 / 9.32) and T / L == pytest.approx(4.57 / 9.32)
    target = np.array([50.0, 75.0, 100.0])
    La, Wa, Ta = scale_axes_to_volume(9.32, 5.00, 4.57, target)
    np.testing.assert_allclose(seed_volume(La, Wa, Ta), target, rtol=1e-12)


@pytest.mark.parametrize("axes", [(-1.0, 5.0, 4.0), (9.0, 0.0, 4.0), (9.0, 5.0, np.nan)])
def test_bad_axes(axes):
    with pytest.raises(ValueError, match="must be finite and > 0"):
        seed_volume(*axes)
    with pytest.raises(ValueError):
        scale_axes_to_volume(*axes, 10.0)


def test_bad_target_volume():
    with pytest.raises(ValueError, match="target volume"):
        scale_axes_to_volume(9.0, 5.0, 4.0, -3.0)
