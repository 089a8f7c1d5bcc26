"""scikit-learn estimator conformance of the surrogates (parametrize_with_checks).

Some checks fit random tables with fewer runs than a two-factor-interaction or full
quadratic model has coefficients (e.g. 10 runs of 10 features); the response surface
rightly refuses them with a ValueError, so those checks are declared expected failures for
those models only.  The linear model and the Gaussian process pass every check.
"""
from sklearn.utils.estimator_checks import parametrize_with_checks

from surrogates.gp import GaussianProcessSurrogate
from surrogates.quadratic import ResponseSurface

TOO_FEW_RUNS = "random table with fewer runs than model coefficients: refused by design"
UNDERSIZED = {
    "2fi": ["check_regressor_multioutput", "check_regressors_no_decision_function",
            "check_regressors_int"],
    "quadratic": ["check_regressor_multioutput", "check_regressors_no_decision_function",
                  "check_regressors_int", "check_estimators_dtypes", "check_dtype_object"],
}


def _expected_failures(estimator):
    names = UNDERSIZED.get(getattr(estimator, "model", None), [])
    return {name: TOO_FEW_RUNS for name in names}


@parametrize_with_checks([
    ResponseSurface(model="linear"),
    ResponseSurface(model="2fi"),
    ResponseSurface(model="quadratic"),
    GaussianProcessSurrogate(n_restarts_optimizer=0),
], expected_failed_checks=_expected_failures)
def test_sklearn_conformance(estimator, check):
    check(estimator)
