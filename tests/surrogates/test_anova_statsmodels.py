"""ANOVA cross-checked against statsmodels (type III on the same coded model) on random data."""
import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from statsmodels.stats.anova import anova_lm

from surrogates.anova import anova
from surrogates.quadratic import ResponseSurface
from surrogates.terms import model_matrix, model_terms


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_partial_ss_f_p_r2_match_statsmodels(seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, size=(25, 3))
    y = 2 + x[:, 0] - 0.5 * x[:, 1] * x[:, 2] + 0.3 * x[:, 2] ** 2 + rng.normal(0, 0.2, 25)
    df = pd.DataFrame(x, columns=["a", "b", "c"]).assign(y=y)
    ols = smf.ols("y ~ a + b + c + a:b + a:c + b:c + I(a**2) + I(b**2) + I(c**2)", df).fit()
    ref = anova_lm(ols, typ=3)
    # coding centre 0 / half range 1: our coded x is the data itself
    rs = ResponseSurface(coding=[(0, 1)] * 3).fit(df[["a", "b", "c"]], y)
    t = rs.anova_[0].table
    ours = ["a", "b", "c", "a:b", "a:c", "b:c", "a^2", "b^2", "c^2"]
    theirs = ["a", "b", "c", "a:b", "a:c", "b:c", "I(a ** 2)", "I(b ** 2)", "I(c ** 2)"]
    for o, s in zip(ours, theirs):
        np.testing.assert_allclose(t.loc[o, "sum_sq"], ref.loc[s, "sum_sq"], rtol=1e-9)
        np.testing.assert_allclose(t.loc[o, "F"], ref.loc[s, "F"], rtol=1e-9)
        np.testing.assert_allclose(t.loc[o, "p"], ref.loc[s, "PR(>F)"], rtol=1e-7)
    np.testing.assert_allclose(t.loc["Residual", "sum_sq"], ols.ssr, rtol=1e-10)
    np.testing.assert_allclose(t.loc["Model", "F"], ols.fvalue, rtol=1e-9)
    np.testing.assert_allclose(t.loc["Model", "p"], ols.f_pvalue, rtol=1e-6)
    res = rs.anova_[0]
    np.testing.assert_allclose([res.r2, res.r2_adj], [ols.rsquared, ols.rsquared_adj])
    np.testing.assert_allclose(rs.coefficients()["a:b"], ols.params["a:b"], rtol=1e-9)


def test_press_and_pure_error_against_brute_force():
    """PRESS by refitting without each run; pure error by hand from replicated points."""
    rng = np.random.default_rng(5)
    x = np.repeat(rng.uniform(-1, 1, size=(8, 2)), [2, 1, 1, 3, 1, 1, 1, 2], axis=0)
    y = 1 + x[:, 0] + x[:, 1] ** 2 + rng.normal(0, 0.1, len(x))
    terms = model_terms("quadratic", 2)
    m = model_matrix(x, terms)
    groups = np.repeat(np.arange(8), [2, 1, 1, 3, 1, 1, 1, 2])
    res = anova(m, y, ["a", "b", "a:b", "a^2", "b^2"], groups)
    press = 0.0
    for i in range(len(y)):
        keep = np.arange(len(y)) != i
        beta, *_ = np.linalg.lstsq(m[keep], y[keep], rcond=None)
        press += (y[i] - m[i] @ beta) ** 2
    np.testing.assert_allclose(res.press, press, rtol=1e-9)
    pe = sum(((y[groups == g] - y[groups == g].mean()) ** 2).sum() for g in range(8))
    np.testing.assert_allclose(res.table.loc["Pure Error", "sum_sq"], pe, rtol=1e-10)
    assert res.table.loc["Pure Error", "df"] == len(y) - 8
    assert res.table.loc["Lack of Fit", "df"] == 8 - 6


def test_identical_replicates_have_no_lack_of_fit_test():
    """A deterministic simulator repeats its centre point to the digit: the pure error is 0
    and the lack-of-fit F would be infinite for any misfit, so no test is made and a note
    says why; the residual row is unchanged."""
    rng = np.random.default_rng(6)
    x = np.repeat(rng.uniform(-1, 1, size=(8, 2)), [3, 1, 1, 1, 1, 1, 1, 1], axis=0)
    y = 1 + x[:, 0] + x[:, 1] ** 2 + 0.3 * np.sin(3 * x[:, 0])  # misfit, no noise
    terms = model_terms("quadratic", 2)
    groups = np.repeat(np.arange(8), [3, 1, 1, 1, 1, 1, 1, 1])
    res = anova(model_matrix(x, terms), y, ["a", "b", "a:b", "a^2", "b^2"], groups)
    assert "Lack of Fit" not in res.table.index and "Pure Error" not in res.table.index
    assert any("identical" in n for n in res.notes)
    assert res.table.loc["Residual", "df"] == len(y) - 6
