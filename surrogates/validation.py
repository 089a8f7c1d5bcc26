"""Leave-one-out cross-validation of surrogates, side by side."""
from __future__ import annotations

import numpy as np
import pandas as pd
from sklearn.base import clone
from sklearn.model_selection import LeaveOneOut, cross_val_predict


def loo_predictions(estimator, X, y) -> np.ndarray:
    """Each run predicted by the estimator fitted on all the other runs."""
    return cross_val_predict(clone(estimator), X, y, cv=LeaveOneOut())


def loo_errors(estimator, X, y) -> dict[str, float]:
    """Leave-one-out RMSE and largest absolute error (response units) of a single response."""
    y = np.asarray(y, dtype=float)
    err = loo_predictions(estimator, X, y) - y
    return {"rmse": float(np.sqrt(np.mean(err ** 2))), "max_abs": float(np.max(np.abs(err)))}


def compare_loo(estimators: dict, X, y) -> pd.DataFrame:
    """LOO RMSE and max error of several named estimators on one response (rows = names)."""
    return pd.DataFrame({name: loo_errors(est, X, y) for name, est in estimators.items()}).T
