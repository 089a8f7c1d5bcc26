"""Gaussian-process surrogate: interpolation of a smooth function, LOO error, growing std."""
import numpy as np
from scipy.stats import qmc

from surrogates.gp import GaussianProcessSurrogate
from surrogates.quadratic import ResponseSurface
from surrogates.validation import compare_loo, loo_errors


def smooth(x):
    return np.sin(3 * x[:, 0]) + 0.5 * np.cos(2 * x[:, 1])


def test_interpolates_known_function_with_small_loo_error():
    x = qmc.Sobol(2, seed=1).random(32)
    y = smooth(x)
    gp = GaussianProcessSurrogate(n_restarts_optimizer=2).fit(x, y)
    xt = qmc.Sobol(2, seed=7).random(64)
    assert np.max(np.abs(gp.predict(xt) - smooth(xt))) < 0.05
    loo = loo_errors(GaussianProcessSurrogate(n_restarts_optimizer=0), x, y)
    assert loo["rmse"] < 0.05 * np.ptp(y)
    table = compare_loo({"quadratic": ResponseSurface(), "gp": GaussianProcessSurrogate(
        n_restarts_optimizer=0)}, x, y)
    # sin(3x) is not quadratic over [0, 1]: the GP must do better than the response surface
    assert table.loc["gp", "rmse"] < table.loc["quadratic", "rmse"]


def test_std_grows_away_from_data_and_is_seeded():
    x = qmc.Sobol(2, seed=2).random(16) * 0.5  # data in [0, 0.5]^2
    y = smooth(x)
    gp = GaussianProcessSurrogate().fit(x, y)
    pts = np.array([[0.25, 0.25], [0.7, 0.7], [1.2, 1.2], [2.0, 2.0]])
    _, sd = gp.predict(pts, return_std=True)
    assert np.all(np.diff(sd) > 0)
    _, sd_data = gp.predict(x, return_std=True)
    assert sd_data.max() < sd[-1] / 5
    again = GaussianProcessSurrogate().fit(x, y)
    np.testing.assert_allclose(again.predict(pts), gp.predict(pts))


def test_several_responses_get_own_kernels():
    x = qmc.Sobol(2, seed=3).random(16)
    y = np.column_stack([smooth(x), 10 * x[:, 0]])
    gp = GaussianProcessSurrogate(n_restarts_optimizer=0).fit(x, y)
    mean, sd = gp.predict(x, return_std=True)
    assert mean.shape == sd.shape == (16, 2)
    assert len(gp.kernels_) == 2
    np.testing.assert_allclose(mean[:, 1], y[:, 1], atol=1e-2)
