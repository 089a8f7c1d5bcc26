"""``calibrate design`` and ``calibrate analyze`` end to end, and their answers to bad input."""
import json
from pathlib import Path

import pandas as pd
import pytest

from calibrate.cli import main

DATA = Path(__file__).resolve().parents[2] / "studies" / "data"


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_analyze_bbd_angle_json(capsys):
    """SPEC Box-Behnken angle: the JSON carries the published ANOVA, coded and actual units."""
    code, out, err = run(["analyze", DATA / "studyA_bbd_angle.csv", "--factors", "A,B,F",
                          "--response", "angle", "--json"], capsys)
    assert code == 0, err
    r = json.loads(out)["angle"]  # one JSON object and nothing else
    assert r["model"] == "quadratic" and r["n_runs"] == 15
    assert r["coding"]["F"] == {"center": 5e6, "half_range": 1e6}
    assert list(r["anova"]) == ["Model", "A", "B", "F", "A:B", "A:F", "B:F", "A^2", "B^2",
                                "F^2", "Residual", "Lack of Fit", "Pure Error", "Cor Total"]
    assert round(r["anova"]["A:B"]["F"], 2) == 83.97 and r["anova"]["Model"]["df"] == 9
    assert round(r["coefficients_coded"]["A:B"], 4) == -0.71
    assert round(r["coefficients"]["A:B"], 6) == -284.0  # -0.71 / (0.05 * 0.05)
    assert set(r["coefficients"]) == set(r["coefficients_coded"])
    assert round(r["r2_pred"], 4) == 0.9505 and "effects" not in r
    assert r["adeq_precision"] > 4 and 0 < r["cv_pct"] < 1


def test_analyze_text_table_and_plots(capsys, tmp_path):
    code, out, _ = run(["analyze", DATA / "studyA_bbd_angle.csv", "--factors", "A,B,F",
                        "--response", "angle", "--plots", tmp_path], capsys)
    assert code == 0
    assert "Lack of Fit" in out and "< 0.0001  ***" in out and "Predicted R^2" in out
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == ["angle_contour_A_B.png", "angle_contour_A_F.png", "angle_contour_B_F.png",
                    "angle_predicted_vs_observed.png"]
    assert all((tmp_path / p).read_bytes()[:4] == b"\x89PNG" for p in pngs)


def test_analyze_pb_printed_warns_and_repaired_finds_a_b_f(capsys, tmp_path):
    """SPEC Study A PB: as printed no factor is significant (a warning says so); re-paired,
    A, B, F are (p 0.0098, 0.0011, 0.0109), with effects and a Pareto chart."""
    args = ["--factors", "A,B,C,D,E,F,G,H", "--response", "angle", "--json"]
    _, out, _ = run(["analyze", DATA / "studyA_pb_angle.csv", *args], capsys)
    printed = json.loads(out)["angle"]
    assert printed["model"] == "linear"
    assert any("no term is significant" in w for w in printed["warnings"])
    _, out, _ = run(["analyze", DATA / "studyA_pb_angle_repaired.csv", *args,
                     "--plots", tmp_path], capsys)
    rep = json.loads(out)["angle"]
    assert [round(rep["effects"][f]["p"], 4) for f in "ABF"] == [0.0098, 0.0011, 0.0109]
    assert round(rep["effects"]["B"]["effect"], 2) == 5.17
    assert not any("no term is significant" in w for w in rep["warnings"])
    assert any("partially aliased" in w for w in rep["warnings"])
    assert (tmp_path / "angle_effects_pareto.png").is_file()


def test_analyze_gp_reports_loo_side_by_side(capsys):
    code, out, _ = run(["analyze", DATA / "studyA_bbd_angle.csv", "--factors", "A,B,F",
                        "--response", "angle", "--surrogate", "gp", "--json"], capsys)
    r = json.loads(out)["angle"]
    assert set(r["loo"]) == {"quadratic", "gp"} and r["loo"]["gp"]["rmse"] > 0
    assert set(r["gp"]["length_scales"]) == {"A", "B", "F"}


def test_analyze_coding_override_and_two_responses(capsys, tmp_path):
    df = pd.read_csv(DATA / "studyA_bbd_angle.csv", comment="#")
    df["twice"] = 2 * df["angle"]
    df.to_csv(tmp_path / "two.csv", index=False)
    code, out, _ = run(["analyze", tmp_path / "two.csv", "--factors", "A,B,F", "--response",
                        "angle", "--response", "twice", "--coding", "A=0:1", "--json"], capsys)
    r = json.loads(out)
    assert set(r) == {"angle", "twice"}
    assert r["angle"]["coding"]["A"] == {"center": 0.0, "half_range": 1.0}
    assert round(r["angle"]["anova"]["A"]["sum_sq"], 4) != 13.1072  # uncentred A
    assert r["twice"]["anova"]["Model"]["F"] == pytest.approx(r["angle"]["anova"]["Model"]["F"])


def _bad(tmp_path, text):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    return p


BASE = "A,B,F,angle\n" + "".join(
    f"{a},{b},{f},{y}\n" for a, b, f, y in
    pd.read_csv(DATA / "studyA_bbd_angle.csv", comment="#")[["A", "B", "F", "angle"]]
    .itertuples(index=False))


@pytest.mark.parametrize("text, factors, message", [
    (BASE.replace("A,B,F,angle", "A,B,G,angle"), "A,B,F", "column 'F': no such factor column"),
    (BASE.replace("0.3,0.4,5000000.0", "0.3,abc,5000000.0"), "A,B,F",
     "column 'B': data row 2 is 'abc', not a number"),
    (BASE.replace("0.3,0.4,5000000.0,26.34", "0.3,0.4,5000000.0,"), "A,B,F",
     "column 'angle': data row 2 is empty"),
    ("A,B,F,angle\n" + "".join(BASE.splitlines(True)[1:6]), "A,B,F",
     "5 runs at 4 distinct points, but the quadratic model in A, B, F has 10 coefficients"),
    ("A,B,F,C,angle\n" + "".join(l.rstrip() .rsplit(",", 1)[0] + ",7," + l.rsplit(",", 1)[1]
                                 for l in BASE.splitlines(True)[1:]),
     "A,B,C", "column 'C' is constant (7 in every run)"),
    (BASE.replace("A,B,F,angle", "A,B,B,angle"), "A,B", "column 'B': the name appears more"),
])
def test_bad_input_one_line_naming_the_column(capsys, tmp_path, text, factors, message):
    code, out, err = run(["analyze", _bad(tmp_path, text), "--factors", factors,
                          "--response", "angle", "--json"], capsys)
    assert code == 2 and out == ""
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_missing_file_and_two_level_quadratic(capsys, tmp_path):
    code, _, err = run(["analyze", tmp_path / "none.csv", "--factors", "A", "--response", "y"],
                       capsys)
    assert code == 2 and "not found" in err
    code, _, err = run(["analyze", DATA / "studyA_pb_angle.csv", "--factors", "A,B",
                        "--response", "angle", "--model", "quadratic"], capsys)
    assert code == 2 and "column 'A' has only 2 distinct levels" in err


def test_design_commands_write_csv(capsys, tmp_path):
    out_csv = tmp_path / "bbd.csv"
    code, _, _ = run(["design", "bbd", "--factor", "A=0.2:0.3", "--factor", "B=0.3:0.4",
                      "--factor", "F=4e6:6e6", "--center", "3", "-o", out_csv], capsys)
    df = pd.read_csv(out_csv)
    assert code == 0 and len(df) == 15 and "F_coded" in df and df["F"].max() == 6e6
    code, out, err = run(["design", "ccd", "--factor", "X7=0.13:0.27", "--factor",
                          "X8=0.02:0.08", "--alpha", "rotatable", "--center", "5"], capsys)
    ccd = pd.read_csv(__import__("io").StringIO(out))
    assert len(ccd) == 13 and round(ccd["X7_coded"].max(), 4) == 1.4142
    code, out, err = run(["design", "pb", "--factor", "A=0.19:0.38", "--factor", "B=0.23:0.46",
                          "--runs", "12", "--randomize", "--seed", "4"], capsys)
    pb = pd.read_csv(__import__("io").StringIO(out))
    assert "std_order" in pb and "dummy9_coded" in pb and "partially aliased" in err
    code, out, _ = run(["design", "steepest", "--factor", "A=0.1:0.5", "--factor", "B=0.2:0.6",
                        "--factor", "F=2e6:1e7", "--runs", "5"], capsys)
    st = pd.read_csv(__import__("io").StringIO(out))
    assert list(st["F"]) == [2e6, 4e6, 6e6, 8e6, 1e7]  # SPEC Study A steepest ascent
    code, _, err = run(["design", "lhs", "--factor", "A=1:0", "--runs", "5"], capsys)
    assert code == 2 and "factor 'A'" in err


def test_design_then_analyze_round_trip(capsys, tmp_path):
    """A CCD written by `design`, responses filled in, read back by `analyze`: the 5-level
    coding rule recovers the design's own +-1 (factorial) levels."""
    path = tmp_path / "ccd.csv"
    run(["design", "ccd", "--factor", "x=10:20", "--factor", "y=0:1", "-o", path], capsys)
    df = pd.read_csv(path)
    df["r"] = 3 + 2 * df["x_coded"] - df["y_coded"] ** 2 + 0.01 * df.index % 3
    df.to_csv(path, index=False)
    code, out, _ = run(["analyze", path, "--factors", "x,y", "--response", "r", "--json"],
                       capsys)
    r = json.loads(out)["r"]
    assert r["coding"]["x"] == pytest.approx({"center": 15.0, "half_range": 5.0})
    assert r["coefficients_coded"]["x"] == pytest.approx(2.0, abs=0.02)
