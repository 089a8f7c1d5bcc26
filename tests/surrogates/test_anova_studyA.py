"""Regression against Study A's published Box-Behnken ANOVAs (SPEC, Study A)."""
import numpy as np
import pandas as pd
import pytest

from surrogates.quadratic import ResponseSurface
from tests.surrogates.studyA import load, matches_printed

# SPEC "Published ANOVA of the full quadratic" (angle): source -> (SS, F, p) as printed
ANGLE_PUBLISHED = {
    "Model": ("30.41", "140.69", None), "A": ("13.11", "545.83", None),
    "B": ("11.33", "471.77", None), "F": ("0.0968", "4.03", "0.1009"),
    "A:B": ("2.02", "83.97", "0.0003"), "A:F": ("0.0064", "0.2665", "0.6277"),
    "B:F": ("1.08", "45.04", "0.0011"), "A^2": ("0.0010", "0.0427", "0.8444"),
    "B^2": ("0.8389", "34.94", "0.0020"), "F^2": ("1.72", "71.80", "0.0004"),
    "Residual": ("0.1201", None, None), "Lack of Fit": ("0.0902", "2.01", "0.3489"),
    "Pure Error": ("0.0299", None, None), "Cor Total": ("30.53", None, None),
}
ANGLE_DF = {"Model": 9, "Residual": 5, "Lack of Fit": 3, "Pure Error": 2, "Cor Total": 14}


def fit(df, factors, response, **kw):
    return ResponseSurface(**kw).fit(df[factors], df[response])


def test_bbd_angle_anova_every_printed_digit():
    """SPEC: Box-Behnken angle ANOVA, every published entry, plus the recomputed R^2s."""
    res = fit(load("studyA_bbd_angle.csv"), ["A", "B", "F"], "angle").anova_[0]
    t = res.table
    for source, (ss, f, p) in ANGLE_PUBLISHED.items():
        assert matches_printed(t.loc[source, "sum_sq"], ss), source
        if f:
            assert matches_printed(t.loc[source, "F"], f), source
        if p:
            assert matches_printed(t.loc[source, "p"], p), source
        assert t.loc[source, "df"] == ANGLE_DF.get(source, 1)
    assert t.loc["Model", "p"] < 1e-4  # printed "< 0.0001"
    # SPEC "What Study A's tables give when recomputed": R^2 0.9961, adj 0.9890, pred 0.9505
    assert (round(res.r2, 4), round(res.r2_adj, 4), round(res.r2_pred, 4)) == \
        (0.9961, 0.9890, 0.9505)


def test_bbd_angle_published_optimum_and_actual_units():
    """SPEC: the fitted model gives 24.923 deg at (A 0.207, B 0.388, F 5e6); actual-unit
    coefficients reproduce the coded model."""
    df = load("studyA_bbd_angle.csv")
    rs = fit(df, ["A", "B", "F"], "angle")
    x = pd.DataFrame([[0.207, 0.388, 5e6]], columns=["A", "B", "F"])
    assert round(float(rs.predict(x)[0]), 3) == 24.923
    c = rs.coefficients(units="actual")
    A, B, F = df["A"], df["B"], df["F"]
    direct = (c["Intercept"] + c["A"] * A + c["B"] * B + c["F"] * F + c["A:B"] * A * B
              + c["A:F"] * A * F + c["B:F"] * B * F + c["A^2"] * A ** 2 + c["B^2"] * B ** 2
              + c["F^2"] * F ** 2)
    np.testing.assert_allclose(direct, rs.predict(df[["A", "B", "F"]]), rtol=1e-10)
    assert set(c) == set(rs.coefficients(units="coded"))


def test_uncentred_coding_changes_main_effect_ss():
    """SPEC: in actual, uncentred units the partial SS of A is 0.85, not 13.11."""
    df = load("studyA_bbd_angle.csv")
    # coding centre 0 and half range 1: the fit is in actual units
    rs = fit(df, ["A", "B", "F"], "angle", coding=[(0, 1), (0, 1), (0, 1)])
    assert round(rs.anova_[0].table.loc["A", "sum_sq"], 2) == 0.85


# SPEC crushing-force published ANOVA (linear and interaction terms, and the rest)
CRUSH_LINEAR = {"D": ("17.40", "13.90", "0.0136"), "E": ("62.16", "49.66", "0.0009"),
                "H": ("854.91", "682.93", None), "D:E": ("0.0625", None, None),
                "D:H": ("1.10", None, None), "E:H": ("0.49", None, None)}
CRUSH_REST = {"Model": ("974.12", "86.46", None), "D^2": ("19.39", "15.49", "0.0110"),
              "E^2": ("2.88", None, None), "H^2": ("15.77", "12.60", "0.0164"),
              "Residual": ("6.26", None, None), "Lack of Fit": ("5.51", "4.92", "0.1735"),
              "Pure Error": ("0.7467", None, None)}


def _matches(t, source, printed):
    ss, f, p = printed
    return (matches_printed(t.loc[source, "sum_sq"], ss)
            and (f is None or matches_printed(t.loc[source, "F"], f))
            and (p is None or matches_printed(t.loc[source, "p"], p)))


def test_bbd_crush_as_printed():
    """SPEC: the printed table gives the published linear and interaction SS (their SS do
    not depend on the centre runs) but not the squared terms or pure error: model SS 978.10,
    R^2 0.9939.  F and p of the linear terms differ because the residual differs."""
    res = fit(load("studyA_bbd_crush.csv"), ["D", "E", "H"], "force").anova_[0]
    t = res.table
    for source, (ss, _, _) in CRUSH_LINEAR.items():
        assert matches_printed(t.loc[source, "sum_sq"], ss), source
    for source in ("D^2", "H^2", "Pure Error", "Model"):
        assert not matches_printed(t.loc[source, "sum_sq"], CRUSH_REST[source][0]), source
    assert round(t.loc["Model", "sum_sq"], 2) == 978.10
    assert round(res.r2, 4) == 0.9939


def test_bbd_crush_corrected_centre_runs():
    """SPEC: centre runs 64.9 / 64.5 / 65.7 reproduce every published entry, R^2 0.9936,
    adjusted 0.9821, and the published optimum (1.25e9, 7.57e8, 0.727) predicts 71.12 N."""
    df = load("studyA_bbd_crush_corrected.csv")
    printed = load("studyA_bbd_crush.csv")
    assert (df.drop(index=[2, 3]) == printed.drop(index=[2, 3])).all().all()
    rs = fit(df, ["D", "E", "H"], "force")
    res = rs.anova_[0]
    for source, printed_row in {**CRUSH_LINEAR, **CRUSH_REST}.items():
        assert _matches(res.table, source, printed_row), source
    assert (round(res.r2, 4), round(res.r2_adj, 4)) == (0.9936, 0.9821)
    x = pd.DataFrame([[1.25e9, 7.57e8, 0.727]], columns=["D", "E", "H"])
    assert round(float(rs.predict(x)[0]), 2) == 71.12


def test_reduced_model_backward_elimination_keeps_hierarchy():
    """Reduced angle model: A^2 and A:F (p > 0.1) go; F stays (B:F and F^2 contain it)."""
    rs = fit(load("studyA_bbd_angle.csv"), ["A", "B", "F"], "angle", model="reduced")
    kept = [n for n, s in zip(rs.term_names_, rs.support_[0]) if s]
    assert kept == ["A", "B", "F", "A:B", "B:F", "B^2", "F^2"]
    assert (rs.anova_[0].table.loc[kept, "p"].drop("F") < 0.1).all()
    rs_flat = fit(load("studyA_bbd_angle.csv"), ["A", "B", "F"], "angle", model="reduced",
                  hierarchy=False)
    kept_flat = [n for n, s in zip(rs_flat.term_names_, rs_flat.support_[0]) if s]
    assert (rs_flat.anova_[0].table.loc[kept_flat, "p"] <= 0.1).all()
    assert "A^2" not in kept_flat and "A:F" not in kept_flat


def test_several_responses_fit_separately():
    df = load("studyA_bbd_angle.csv")
    df["angle2"] = 2.0 * df["angle"] + 1.0
    rs = ResponseSurface().fit(df[["A", "B", "F"]], df[["angle", "angle2"]])
    assert rs.coef_.shape == (2, 9)
    np.testing.assert_allclose(rs.coef_[1], 2.0 * rs.coef_[0])
    np.testing.assert_allclose(rs.anova_[1].table["F"], rs.anova_[0].table["F"])
    assert rs.predict(df[["A", "B", "F"]]).shape == (15, 2)


def test_two_level_design_refuses_quadratic():
    x = pd.DataFrame({"A": [-1, 1, -1, 1, -1, 1], "B": [-1, -1, 1, 1, -1, 1]})
    with pytest.raises(ValueError, match="A\\^2"):
        ResponseSurface().fit(x, np.arange(6.0))
