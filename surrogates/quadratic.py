"""Polynomial response surface (linear, two-factor interaction, quadratic, reduced) with ANOVA.

The model is fitted in coded units, x = (X - center) / half_range, as DOE software does:
only then are the partial sums of squares of the main effects those it prints.  Coefficients
are reported in coded and in actual units.
"""
from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from surrogates.anova import AnovaResult, anova, replicate_groups
from surrogates.coding import code, infer_coding
from surrogates.terms import contains, model_matrix, model_terms, term_name, to_actual_units

MODEL_CHOICES = ("linear", "2fi", "quadratic", "reduced")


def aliased_terms(m: np.ndarray, names: list[str]) -> list[str]:
    """Names of the columns of ``m`` (intercept first) that add nothing to the rank of those before."""
    bad, rank = [], 0
    norms = np.linalg.norm(m, axis=0)
    m = m / np.where(norms > 0, norms, 1.0)  # rank is scale-free; tolerance is not
    for j in range(m.shape[1]):
        r = np.linalg.matrix_rank(m[:, : j + 1])
        if r == rank:
            bad.append((["Intercept"] + names)[j])
        rank = r
    return bad


class ResponseSurface(RegressorMixin, BaseEstimator):
    """Least-squares polynomial in coded factors, one fit per response column.

    Parameters
    ----------
    model : {"linear", "2fi", "quadratic", "reduced"}
        "reduced" starts from the full quadratic and removes, one at a time, the term with
        the largest p-value above ``alpha_out`` (keeping hierarchy if ``hierarchy``).
    coding : sequence of (center, half_range) per factor, in the factor's units, or None
        None infers it from the training runs (:func:`surrogates.coding.infer_coding`).
    alpha_out : float
        p-value above which backward elimination removes a term.
    hierarchy : bool
        Keep a term while a higher-order term containing it remains (A while A:B or A^2 stays).

    Attributes
    ----------
    center_, half_range_ : ndarray (n_features,)
    terms_ : list of exponent tuples (candidate terms, without intercept)
    term_names_ : list of str, e.g. "A", "A:B", "A^2"
    support_ : ndarray of bool (n_outputs, n_terms): terms kept in each response's model
    coef_ : ndarray (n_terms,) or (n_outputs, n_terms), coded units, 0 where not kept
    intercept_ : float or ndarray (n_outputs,)
    anova_ : list of :class:`surrogates.anova.AnovaResult`, one per response
    """

    def __init__(self, model="quadratic", coding=None, alpha_out=0.1, hierarchy=True):
        self.model = model
        self.coding = coding
        self.alpha_out = alpha_out
        self.hierarchy = hierarchy

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True  # one fit per response column
        return tags

    def _names(self):
        names = getattr(self, "feature_names_in_", None)
        if names is None:
            return [f"x{i}" for i in range(self.n_features_in_)]
        return [str(n) for n in names]

    def fit(self, X, y):
        """Fit on actual-unit factors ``X`` (n_runs, n_factors) and responses ``y``."""
        if self.model not in MODEL_CHOICES:
            raise ValueError(f"model={self.model!r}; choose one of {', '.join(MODEL_CHOICES)}")
        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, dtype=float)
        y2 = y.reshape(len(y), -1)
        n, k = X.shape
        base = "quadratic" if self.model == "reduced" else self.model
        n_coef = len(model_terms(base, k)) + 1
        if n < n_coef:  # checked first: a 1-run table is also "constant"
            raise ValueError(f"n_samples = {n} runs are fewer than the {n_coef} "
                             f"coefficients of the {base} model")
        if self.coding is None:
            center, half = np.array([infer_coding(X[:, i]) for i in range(k)]).T
        else:
            coding = np.asarray(self.coding, dtype=float).reshape(-1, 2)
            if len(coding) != k:
                raise ValueError(f"coding has {len(coding)} factors, X has {k}")
            center, half = coding[:, 0], coding[:, 1]
        if np.any(half <= 0):
            i = int(np.argmin(half))
            raise ValueError(f"factor {self._names()[i]} is constant (zero half range): it "
                             "cannot be a factor of the model")
        self.center_, self.half_range_ = center, half
        self.terms_ = model_terms(base, k)
        self.term_names_ = [term_name(t, self._names()) for t in self.terms_]
        xc = code(X, center, half)
        m = model_matrix(xc, self.terms_)
        bad = aliased_terms(m, self.term_names_)
        if bad:
            raise ValueError(f"terms {', '.join(bad)} are aliased with earlier terms in this "
                             f"design: the {base} model cannot be fitted")
        groups = replicate_groups(xc)
        n_out = y2.shape[1]
        support = np.ones((n_out, len(self.terms_)), dtype=bool)
        coef = np.zeros((n_out, len(self.terms_)))
        intercept = np.zeros(n_out)
        self.anova_ = []
        for r in range(n_out):
            keep = self._select(m, y2[:, r], groups) if self.model == "reduced" \
                else list(range(len(self.terms_)))
            support[r] = False
            support[r, keep] = True
            cols = [0] + [j + 1 for j in keep]
            sub = m[:, cols]
            norms = np.linalg.norm(sub, axis=0)
            beta, *_ = np.linalg.lstsq(sub / norms, y2[:, r], rcond=None)
            beta = beta / norms
            intercept[r] = beta[0]
            coef[r, keep] = beta[1:]
            self.anova_.append(anova(m[:, cols], y2[:, r],
                                     [self.term_names_[j] for j in keep], groups))
        self.support_ = support
        self._multi = y.ndim == 2
        self.coef_ = coef if self._multi else coef[0]
        self.intercept_ = intercept if self._multi else float(intercept[0])
        return self

    def _select(self, m, y, groups) -> list[int]:
        """Backward elimination on p (largest p above alpha_out goes first)."""
        keep = list(range(len(self.terms_)))
        while keep:
            cols = [0] + [j + 1 for j in keep]
            if len(y) - len(cols) < 1:
                break
            res = anova(m[:, cols], y, [self.term_names_[j] for j in keep], groups)
            pvals = res.table["p"]
            candidates = []
            for j in keep:
                if self.hierarchy and any(contains(self.terms_[o], self.terms_[j])
                                          for o in keep):
                    continue
                candidates.append((pvals[self.term_names_[j]], j))
            if not candidates:
                break
            p_max, j_max = max(candidates)
            if not p_max > self.alpha_out:
                break
            keep.remove(j_max)
        return keep

    def predict(self, X):
        """Predicted responses at actual-unit factors ``X``."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=float)
        m = model_matrix(code(X, self.center_, self.half_range_), self.terms_, intercept=False)
        coef = np.atleast_2d(self.coef_)
        out = m @ coef.T + np.atleast_1d(self.intercept_)
        return out if self._multi else out[:, 0]

    def coefficients(self, output: int = 0, units: str = "coded") -> dict[str, float]:
        """Coefficients of one response by term name ("Intercept" first).

        ``units="coded"``: per unit of coded factor; ``units="actual"``: per unit of the
        factor's own unit (the polynomial re-expanded; it may gain lower-order terms).
        """
        check_is_fitted(self)
        coef = np.atleast_2d(self.coef_)[output]
        icpt = np.atleast_1d(self.intercept_)[output]
        kept = {t: float(c) for t, c, s in zip(self.terms_, coef, self.support_[output]) if s}
        if units == "coded":
            return {"Intercept": float(icpt),
                    **{term_name(t, self._names()): c for t, c in kept.items()}}
        if units != "actual":
            raise ValueError("units must be 'coded' or 'actual'")
        actual = to_actual_units(icpt, kept, self.center_, self.half_range_)
        zero = (0,) * self.n_features_in_
        order = [zero] + list(self.terms_) + sorted(set(actual) - set(self.terms_) - {zero})
        return {term_name(t, self._names()): float(actual[t]) for t in order if t in actual}

    def anova_table(self, output: int = 0) -> AnovaResult:
        """The ANOVA of one response (see :func:`surrogates.anova.anova`)."""
        check_is_fitted(self)
        return self.anova_[output]
