"""Plackett-Burman effects of Study A (SPEC, Study A: PB table, published effects)."""
import numpy as np
import pytest

from surrogates.coding import code, infer_coding
from surrogates.quadratic import ResponseSurface
from surrogates.screening import two_level_effects
from tests.surrogates.studyA import load

FACTORS = list("ABCDEFGH")
PUBLISHED_EFFECTS = [2.41, 5.17, 0.05, 0.22, 1.30, -2.32, -0.19, 1.22]
PUBLISHED_CONTRIBUTION = [13.92, 64.12, 0.01, 0.11, 4.05, 12.86, 0.09, 3.56]
REPAIR = [3, 4, 1, 6, 8, 9, 10, 5, 11, 7, 12, 2]  # SPEC: row i takes printed run REPAIR[i]


def effects_of(df):
    x = df[FACTORS].to_numpy()
    c, h = np.array([infer_coding(x[:, j]) for j in range(8)]).T
    return two_level_effects(code(x, c, h), df["angle"].to_numpy(), FACTORS)


def test_printed_table_does_not_give_published_effects():
    """SPEC: the table as printed gives none of the published effects, no factor significant."""
    df = load("studyA_pb_angle.csv")
    eff = effects_of(df)
    assert not np.any(np.isclose(eff["effect"].round(2), PUBLISHED_EFFECTS, atol=0.005)
                      & (np.abs(PUBLISHED_EFFECTS) > 0.1))
    p = ResponseSurface(model="linear").fit(df[FACTORS], df["angle"]).anova_[0].table["p"]
    assert (p[FACTORS] > 0.05).all()


def test_repaired_table_gives_published_effects_and_p():
    """SPEC: the re-pairing reproduces all eight effects; residual 1.5050 (3 df);
    p = 0.0098, 0.0011, 0.0109 for A, B, F."""
    printed = load("studyA_pb_angle.csv")
    df = printed.copy()
    df["angle"] = printed["angle"].to_numpy()[np.array(REPAIR) - 1]
    np.testing.assert_array_equal(df["angle"], load("studyA_pb_angle_repaired.csv")["angle"])
    eff = effects_of(df)
    # to the printed digit (D = 0.2150 and F = -2.3150 exactly: printed 0.22 and -2.32)
    np.testing.assert_allclose(eff["effect"], PUBLISHED_EFFECTS, atol=0.005 + 1e-9)
    # contributions: the source's total SS is about 125.0, the printed responses give
    # 124.885, so every contribution is a little higher here (at most 0.05 points)
    np.testing.assert_allclose(eff["contribution_pct"], PUBLISHED_CONTRIBUTION, atol=0.06)
    t = ResponseSurface(model="linear").fit(df[FACTORS], df["angle"]).anova_[0].table
    assert round(t.loc["Residual", "sum_sq"], 4) == 1.5050 and t.loc["Residual", "df"] == 3
    assert [round(t.loc[f, "p"], 4) for f in "ABF"] == [0.0098, 0.0011, 0.0109]
    assert (t.loc[["C", "D", "E", "G", "H"], "p"] > 0.05).all()
    # effect = 2 * coded coefficient; SS = N effect^2 / 4 = the partial SS of the ANOVA
    np.testing.assert_allclose(eff["sum_sq"], t.loc[FACTORS, "sum_sq"], rtol=1e-10)


def test_unbalanced_column_after_failed_rows_keeps_contribution_in_range():
    """Study A's repaired table with four rows left out (as a screening with failed runs):
    each column's sum of squares is the split's between-level sum of squares, so it is at
    most the corrected total and equals a one-factor ANOVA's; (x . y)^2 / N would count the
    grand mean in (here above 100 % for the most unbalanced column)."""
    df = load("studyA_pb_angle_repaired.csv").drop(index=[0, 6, 7, 10]).reset_index(drop=True)
    x = df[FACTORS].to_numpy()
    c, h = np.array([infer_coding(load("studyA_pb_angle_repaired.csv")[f].to_numpy())
                     for f in FACTORS]).T
    xc = code(x, c, h)
    y = df["angle"].to_numpy()
    assert any(abs(xc[:, j].sum()) >= 2 for j in range(8))      # some column unbalanced
    eff = two_level_effects(xc, y, FACTORS)
    sst = ((y - y.mean()) ** 2).sum()
    for j, f in enumerate(FACTORS):
        hi, lo = y[xc[:, j] > 0], y[xc[:, j] < 0]
        between = len(hi) * (hi.mean() - y.mean()) ** 2 + len(lo) * (lo.mean() - y.mean()) ** 2
        np.testing.assert_allclose(eff.loc[f, "sum_sq"], between, rtol=1e-12)
        assert 0.0 <= eff.loc[f, "contribution_pct"] <= 100.0
        np.testing.assert_allclose(eff.loc[f, "contribution_pct"], 100 * between / sst)


def test_one_level_column_is_refused():
    xc = np.array([[1.0, -1.0], [1.0, 1.0], [1.0, -1.0]])
    with pytest.raises(ValueError, match="'A' has runs at one level only"):
        two_level_effects(xc, np.array([1.0, 2.0, 3.0]), ["A", "B"])
