"""Gaussian-process surrogate: scikit-learn's regressor with an anisotropic Matern kernel.

Inputs are scaled to [0, 1] over the training range and outputs normalised, so that the
kernel's length scales (dimensionless, fraction of each factor's range) and its white-noise
level (fraction of the response variance) have the same meaning for every study.
"""
from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel
from sklearn.utils.validation import check_is_fitted, validate_data


class GaussianProcessSurrogate(RegressorMixin, BaseEstimator):
    """One Gaussian process per response column.

    Parameters
    ----------
    nu : float
        Matern smoothness (1.5 or 2.5 are the usual choices).
    n_restarts_optimizer : int
        Extra optimizer starts for the kernel hyperparameters (seeded by ``random_state``).
    noise_level : float
        Initial white-noise variance, as a fraction of the normalised response variance.
    random_state : int
        Seed of the optimizer restarts: the fit is reproducible.

    Attributes
    ----------
    x_min_, x_scale_ : ndarray (n_features,): input scaling, actual units
    gps_ : list of fitted ``GaussianProcessRegressor``, one per response
    kernels_ : list of the fitted kernels
    """

    def __init__(self, nu=2.5, n_restarts_optimizer=5, noise_level=1e-2, random_state=0):
        self.nu = nu
        self.n_restarts_optimizer = n_restarts_optimizer
        self.noise_level = noise_level
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True  # one fit per response column
        return tags

    def _scale(self, X):
        return (X - self.x_min_) / self.x_scale_

    def fit(self, X, y):
        """Fit on actual-unit factors ``X`` (n_runs, n_factors) and responses ``y``."""
        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, dtype=float)
        y2 = y.reshape(len(y), -1)
        self.x_min_ = X.min(axis=0)
        span = X.max(axis=0) - self.x_min_
        self.x_scale_ = np.where(span > 0, span, 1.0)  # a constant column stays at 0
        xs = self._scale(X)
        k = X.shape[1]
        self.gps_ = []
        for r in range(y2.shape[1]):
            kernel = (ConstantKernel(1.0, (1e-3, 1e3))
                      * Matern(length_scale=np.full(k, 0.5), length_scale_bounds=(1e-2, 1e2),
                               nu=self.nu)
                      + WhiteKernel(self.noise_level, (1e-10, 1.0)))
            gp = GaussianProcessRegressor(kernel=kernel, normalize_y=True,
                                          n_restarts_optimizer=self.n_restarts_optimizer,
                                          random_state=self.random_state)
            self.gps_.append(gp.fit(xs, y2[:, r]))
        self.kernels_ = [gp.kernel_ for gp in self.gps_]
        self._multi = y.ndim == 2
        return self

    def predict(self, X, return_std=False):
        """Mean prediction (response units) and, if ``return_std``, its standard deviation."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=float)
        xs = self._scale(X)
        means, stds = [], []
        for gp in self.gps_:
            mu, sd = gp.predict(xs, return_std=True)
            means.append(mu)
            stds.append(sd)
        mean, std = np.column_stack(means), np.column_stack(stds)
        if not self._multi:
            mean, std = mean[:, 0], std[:, 0]
        return (mean, std) if return_std else mean

    def length_scales(self, output: int = 0) -> np.ndarray:
        """Fitted Matern length scales of one response, as fractions of each factor's range."""
        check_is_fitted(self)
        return np.atleast_1d(self.kernels_[output].k1.k2.length_scale)
