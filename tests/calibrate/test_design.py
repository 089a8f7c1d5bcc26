"""Designs against textbook tables, and the checks on designs."""
import numpy as np
import pandas as pd
import pytest

from calibrate import design as d
from calibrate.design_checks import check_levels, check_runs, design_warnings
from calibrate.errors import UserError

THREE = {"A": (0.2, 0.3), "B": (0.3, 0.4), "F": (4e6, 6e6)}


@pytest.mark.parametrize("runs", [12, 20, 24])
def test_plackett_burman_orthogonal_balanced_standard_form(runs):
    m = d.plackett_burman_matrix(runs)
    assert m.shape == (runs, runs - 1)
    np.testing.assert_array_equal(m.T @ m, runs * np.eye(runs - 1))
    np.testing.assert_array_equal(m[-1], -1)              # last run all low
    np.testing.assert_array_equal(m[1:-1, 1], m[:-2, 0])  # each column shifted down one run


def test_pb12_rows_are_study_a_runs():
    """SPEC Study A PB: the printed coded rows are the 12 standard rows in another order."""
    study = pd.read_csv("studies/data/studyA_pb_angle.csv", comment="#")
    lows = {"A": 0.19, "B": 0.23, "C": 0.13, "D": 7e8, "E": 5e8, "F": 3e6, "G": 2e6, "H": 0.4}
    coded = np.column_stack([np.where(np.isclose(study[f], lo), -1, 1) for f, lo in lows.items()])
    std = d.plackett_burman_matrix(12)[:, :8]
    assert sorted(map(tuple, coded)) == sorted(map(tuple, std.astype(int)))


def test_pb_design_frame_dummies_and_fixed():
    df = d.plackett_burman({"A": (0.19, 0.38), "B": (0.23, 0.46)}, 12, fixed={"rho": 1063.0})
    assert list(df.columns[:4]) == ["run_id", "A", "B", "rho"]
    assert [c for c in df.columns if c.startswith("dummy")] == \
        [f"dummy{i}_coded" for i in range(1, 10)]
    assert set(df["A"]) == {0.19, 0.38} and (df["rho"] == 1063.0).all()
    with pytest.raises(UserError, match="at most 11"):
        d.plackett_burman({f"X{i}": (0, 1) for i in range(12)}, 12)


def test_box_behnken_three_factors_textbook():
    df = d.box_behnken(THREE, center=3)
    xc = df[["A_coded", "B_coded", "F_coded"]].to_numpy()
    edges = xc[np.abs(xc).sum(axis=1) > 0]
    assert len(df) == 15 and len(edges) == 12
    assert np.all((np.abs(edges) == 1).sum(axis=1) == 2)   # edge mid-points: one factor at 0
    assert len({tuple(r) for r in edges}) == 12
    np.testing.assert_allclose(df["F"].unique().min(), 4e6)


def test_ccd_rotatable_two_factors_study_b():
    """SPEC Study B: rotatable CCD, alpha 1.4142, 5 centre points; X7 0.13..0.27 at +-1."""
    df = d.central_composite({"X7": (0.13, 0.27), "X8": (0.02, 0.08)}, "rotatable", 5)
    assert len(df) == 13
    assert round(df["X7_coded"].max(), 4) == 1.4142
    assert (df[["X7_coded", "X8_coded"]] == 0).all(axis=1).sum() == 5
    np.testing.assert_allclose(sorted(df["X7"].round(2).unique()), [0.1, 0.13, 0.2, 0.27, 0.3])
    np.testing.assert_array_equal(df["X7_coded"][:4], [-1, 1, -1, 1])  # Yates order


def test_ccd_face_inscribed_and_numeric_alpha():
    f = d.central_composite({"a": (0, 1), "b": (0, 1), "c": (0, 1)}, "face", 2)
    assert f["a"].min() == 0 and f["a"].max() == 1 and len(f) == 8 + 6 + 2
    i = d.central_composite({"a": (0, 1), "b": (0, 1)}, "inscribed", 1)
    assert i["a"].min() == 0 and i["a"].max() == 1               # axial points at LOW/HIGH
    np.testing.assert_allclose(np.abs(i["a_coded"][:4]), 1 / np.sqrt(2))
    n = d.central_composite({"a": (0, 1), "b": (0, 1)}, "1.2", 0)
    assert n["a_coded"].max() == pytest.approx(1.2)
    with pytest.raises(UserError, match="--alpha"):
        d.central_composite({"a": (0, 1), "b": (0, 1)}, "wide", 0)


def test_factorials_full_and_fractional():
    full = d.factorial({"A": (0, 1), "B": (0, 1), "C": (0, 1)})
    np.testing.assert_array_equal(full["A_coded"], [-1, 1] * 4)
    np.testing.assert_array_equal(full["C_coded"], [-1] * 4 + [1] * 4)
    half = d.factorial({"A": (0, 1), "B": (0, 1), "C": (0, 1), "D": (0, 1)}, {"D": "A*B*C"})
    xc = half[[c for c in half if c.endswith("_coded")]].to_numpy()
    np.testing.assert_array_equal(xc[:, 3], xc[:, 0] * xc[:, 1] * xc[:, 2])
    # resolution IV: main effects clear of two-factor interactions, but AB = CD
    assert not any("aliased" in w for w in design_warnings(xc, list("ABCD")))
    # 2^4 + one centre run: 17 distinct points for 15 quadratic coefficients, yet the squares
    # are all one column
    xc4 = np.vstack([d.yates_full_factorial(4), np.zeros(4)])
    with pytest.raises(UserError, match="B\\^2, C\\^2, D\\^2 are aliased"):
        check_runs(xc4, list("ABCD"), "quadratic")
    res3 = d.factorial({"A": (0, 1), "B": (0, 1), "C": (0, 1)}, {"C": "AB"})
    xc3 = res3[["A_coded", "B_coded", "C_coded"]].to_numpy()
    assert any("fully aliased" in w and "C = A:B" in w for w in design_warnings(xc3, list("ABC")))
    with pytest.raises(UserError, match="'E'"):
        d.factorial({"A": (0, 1), "B": (0, 1)}, {"B": "A*E"})


def test_lhs_and_sobol_seeded_inside_bounds():
    a = d.latin_hypercube(THREE, 10, seed=3)
    assert a.equals(d.latin_hypercube(THREE, 10, seed=3))
    assert not a.equals(d.latin_hypercube(THREE, 10, seed=4))
    u = (a["A_coded"] + 1) / 2
    assert sorted(np.floor(u * 10).astype(int)) == list(range(10))  # one run per stratum
    s = d.sobol(THREE, 16, seed=1)
    assert s["F"].between(4e6, 6e6).all() and len(s) == 16


def test_steepest_paths():
    """SPEC Study A steepest ascent: (0.1, 0.2, 2e6) stepped by (0.1, 0.1, 2e6), 5 runs."""
    p = d.steepest_path({"A": 0.1, "B": 0.2, "F": 2e6}, {"A": 0.1, "B": 0.1, "F": 2e6}, 5)
    np.testing.assert_allclose(p[["A", "B", "F"]].iloc[-1], [0.5, 0.6, 1e7])
    m = d.steepest_from_model({"A": 2.0, "B": -1.0}, {"A": (0, 2), "B": (10, 20)}, 3)
    np.testing.assert_allclose(m["A_coded"], [0, 1, 2])
    np.testing.assert_allclose(m["B_coded"], [0, -0.5, -1])
    np.testing.assert_allclose(m["B"], [15, 12.5, 10])


def test_randomize_keeps_standard_order():
    df = d.box_behnken(THREE, 3)
    r = d.randomize(df, seed=1)
    assert list(r["run_id"]) == list(range(1, 16))
    assert sorted(r["std_order"]) == list(range(1, 16))
    back = r.sort_values("std_order")
    np.testing.assert_array_equal(back["A"], df["A"])
    assert r.equals(d.randomize(df, seed=1))


def test_checks_name_columns():
    xc = np.array([[-1, -1], [1, -1], [1, 1], [1, 1], [-1, 1.0]])
    w = design_warnings(xc, ["A", "B"])
    assert any("column 'A' is unbalanced" in x for x in w)
    assert any("'A' and 'B' are not orthogonal" in x for x in w)
    assert not any("replicated" in x for x in w)  # run 3 and 4 are replicates
    with pytest.raises(UserError, match="column 'B' has only 2 distinct levels"):
        check_levels(np.array([[-1, -1], [0, 1], [1, 1.0]]), ["A", "B"], "quadratic")
    with pytest.raises(UserError, match="5 runs .* 10 coefficients"):
        check_runs(np.random.default_rng(0).uniform(-1, 1, (5, 3)), list("ABF"), "quadratic")
    pb = d.plackett_burman_matrix(12)[:, :8]
    w = design_warnings(pb, list("ABCDEFGH"))
    assert any("partially aliased" in x and "0.33" in x for x in w)
    assert not any("orthogonal" in x or "unbalanced" in x for x in w)
