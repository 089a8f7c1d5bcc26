"""Surrogate models of DEM responses (response surfaces with ANOVA, Gaussian processes).

Knows nothing of the DEM; scikit-learn estimators over factor tables.
"""

from surrogates.gp import GaussianProcessSurrogate
from surrogates.quadratic import ResponseSurface

__all__ = ["GaussianProcessSurrogate", "ResponseSurface"]
