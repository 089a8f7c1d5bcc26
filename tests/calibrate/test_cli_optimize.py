"""``calibrate optimize`` end to end: the JSON layout, plots, defaults, and bad input."""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calibrate.cli import main

DATA = Path(__file__).resolve().parents[2] / "studies" / "data"
ANGLE = DATA / "studyA_bbd_angle.csv"
STUDY_A = ["--factors", "A,B,F", "--response", "angle", "--target", "angle=24.92",
           "--bounds", "A=0.2:0.25", "--bounds", "B=0.35:0.4", "--fixed", "F=5e6"]


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_study_a_json_layout_and_plots(capsys, tmp_path):
    code, out, err = run(["optimize", ANGLE, *STUDY_A, "--tolerance", "1e-3", "--pop", "60",
                          "--gen", "120", "--seed", "1", "--json", "--plots", tmp_path], capsys)
    assert code == 0, err
    j = json.loads(out)  # one JSON object and nothing else
    assert set(j) == {"objectives", "pareto", "chosen", "minima", "reachable", "reachability",
                      "warnings"}
    assert j["reachable"] == {"angle": True, "all": True}
    assert j["objectives"] == ["angle"]
    keys = {"A", "B", "F", "angle", "objective:angle"}
    assert all(set(p) == keys for p in j["pareto"]) and len(j["pareto"]) >= 40
    assert all(abs(p["angle"] - 24.92) < 1e-3 and 0.2 <= p["A"] <= 0.25
               and 0.35 <= p["B"] <= 0.4 and p["F"] == 5e6 for p in j["pareto"])
    assert set(j["chosen"]) == keys | {"rule", "compared", "unit"}
    assert j["chosen"]["rule"] == "minimax" and j["chosen"]["compared"] == "values"
    assert set(j["minima"]) == {"angle"}
    assert set(j["minima"]["angle"]) == {"A", "B", "F", "objective:angle"}
    a = [p["A"] for p in j["pareto"]]
    assert min(a) < 0.205 and max(a) > 0.24  # the whole curve, not a point
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == ["angle_objective_A_B.png", "pareto_front.png"]
    assert all((tmp_path / p).read_bytes()[:4] == b"\x89PNG" for p in pngs)
    # seeded: the same command gives the same JSON
    code, out2, _ = run(["optimize", ANGLE, *STUDY_A, "--tolerance", "1e-3", "--pop", "60",
                         "--gen", "120", "--seed", "1", "--json"], capsys)
    assert out2 == out


def test_study_a_text_output(capsys):
    code, out, err = run(["optimize", ANGLE, *STUDY_A, "--pop", "20", "--gen", "20"], capsys)
    assert code == 0, err
    assert "NSGA-II on the quadratic surrogate: population 20, 20 generations" in out
    assert "fixed: F = 5e+06" in out and "chosen (minimax): A = " in out
    assert "tolerance 0.002492" in out  # default: 0.01 % of the target


def _two_response_csv(tmp_path):
    """A rotatable CCD on X7, X8 (SPEC Study B's levels) with two known smooth responses."""
    x7 = {-2: 0.1, -1: 0.13, 0: 0.2, 1: 0.27, 2: 0.3}  # coded -1.4142 (here -2) .. +1.4142
    x8 = {-2: 0.01, -1: 0.02, 0: 0.05, 1: 0.08, 2: 0.09}
    c = [(-1, -1), (1, -1), (-1, 1), (1, 1), (-2, 0), (2, 0), (0, -2), (0, 2)] + [(0, 0)] * 5
    df = pd.DataFrame({"X7": [x7[a] for a, _ in c], "X8": [x8[b] for _, b in c]})
    df["repose"] = 34.5 - 150 * (df.X7 - 0.24) ** 2 - 1500 * (df.X8 - 0.06) ** 2
    df["accumulation"] = 24 + 15 * df.X7 + 50 * df.X8 + 2 * np.sin(20 * df.X8)
    path = tmp_path / "ccd.csv"
    df.round(6).to_csv(path, index=False)
    return path, df


@pytest.mark.parametrize("surrogate", ["quadratic", "gp"])
def test_two_targets_default_bounds(capsys, tmp_path, surrogate):
    path, df = _two_response_csv(tmp_path)
    code, out, err = run(["optimize", path, "--factors", "X7,X8", "--response", "repose",
                          "--response", "accumulation", "--target", "repose=34.70",
                          "--target", "accumulation=29.05", "--surrogate", surrogate,
                          "--population", "40", "--generations", "60", "--compromise", "utopia",
                          "--json"], capsys)
    assert code == 0, err
    j = json.loads(out)
    assert j["objectives"] == ["repose", "accumulation"] and j["chosen"]["rule"] == "utopia"
    P = pd.DataFrame(j["pareto"])
    # bounds default to the data's range: 0.1..0.3 and 0.01..0.09
    assert P["X7"].between(0.1 - 1e-9, 0.3 + 1e-9).all()
    assert P["X8"].between(0.01 - 1e-9, 0.09 + 1e-9).all()
    sd_cols = {"sd:repose", "sd:accumulation"}
    assert (sd_cols <= set(P.columns)) == (surrogate == "gp")
    assert np.allclose(P["objective:repose"], (P["repose"] - 34.70).abs() / 34.70 * 100)
    # a front: no point better in both objectives than another
    E = P[["objective:repose", "objective:accumulation"]].to_numpy()
    dominated = [(np.all(E <= e, axis=1) & np.any(E < e, axis=1)).any() for e in E]
    assert not any(dominated)
    assert set(j["minima"]) == {"repose", "accumulation"}
    assert j["minima"]["repose"]["objective:repose"] == pytest.approx(E[:, 0].min())


def test_minimax_compares_values_only_in_one_unit(capsys, tmp_path):
    """Two minimised angles in conflict along X7 (X8 lowest for both): r1 = 26 + 40 X7,
    r2 = 115 + 10 X8 - 300 X7 on X7 in [0.1, 0.3].  In degrees the larger is smallest where
    they are equal, X7 = 89 / 340 = 0.2618; normalised over the front, at its middle,
    X7 = 0.2.  The JSON says which was compared."""
    path, df = _two_response_csv(tmp_path)
    df["r1"] = 26 + 40 * df.X7
    df["r2"] = 115 + 10 * df.X8 - 300 * df.X7
    df.round(6).to_csv(path, index=False)
    base = ["optimize", path, "--factors", "X7,X8", "--response", "r1", "--response", "r2",
            "--minimize", "r1", "--minimize", "r2", "--population", "60",
            "--generations", "80", "--json"]
    code, out, err = run(base + ["--unit", "r1=deg", "--unit", "r2=deg"], capsys)
    assert code == 0, err
    j = json.loads(out)
    c, P = j["chosen"], pd.DataFrame(j["pareto"])
    assert c["compared"] == "values" and c["unit"] == "deg"
    assert max(c["r1"], c["r2"]) == pytest.approx(P[["r1", "r2"]].max(axis=1).min())
    assert c["X7"] == pytest.approx(89 / 340, abs=0.02)
    code, out, err = run(base, capsys)  # no units: not known to be comparable
    assert code == 0, err
    c = json.loads(out)["chosen"]
    assert c["compared"] == "normalised" and c["unit"] is None
    assert c["X7"] == pytest.approx(0.2, abs=0.02)
    code, out, err = run(base + ["--unit", "r1=deg", "--unit", "r2=mm"], capsys)
    assert json.loads(out)["chosen"]["compared"] == "normalised"
    code, out, err = run(base + ["--unit", "angle=deg"], capsys)
    assert code == 2 and "--unit angle=deg: 'angle' is not a --response" in err


def test_bounds_within_5_percent_allowed_with_a_warning(capsys):
    code, out, err = run(["optimize", ANGLE, "--factors", "A,B,F", "--response", "angle",
                          "--minimize", "angle", "--bounds", "A=0.196:0.3", "--pop", "10",
                          "--gen", "5", "--json"], capsys)
    assert code == 0 and "beyond the data" in err and json.loads(out)["objectives"] == ["angle"]
    code, out, err = run(["optimize", ANGLE, "--factors", "A,B,F", "--response", "angle",
                          "--minimize", "angle", "--bounds", "A=0.1:0.3", "--pop", "10",
                          "--gen", "5", "--allow-extrapolation", "--json"], capsys)
    assert code == 0 and "extrapolates" in err
    assert min(p["A"] for p in json.loads(out)["pareto"]) >= 0.1


BASE = ["--factors", "A,B,F", "--response", "angle"]


@pytest.mark.parametrize("args, message", [
    (BASE + ["--target", "force=71.1"], "--target force: the data have no response 'force'"),
    (["--factors", "A,B,F", "--response", "force", "--target", "force=71.1"],
     "column 'force': no such response column"),
    (BASE + ["--minimize", "run"], "'run' is not a --response (given: angle); add --response run"),
    (BASE + ["--target", "angle=24.92", "--bounds", "A=0.1:0.25"],
     "--bounds A=0.1:0.25: reaches more than 5 % beyond the data range of 'A' (0.2..0.3); "
     "allowed 0.195..0.305"),
    (BASE + ["--target", "angle=24.92", "--bounds", "F=4e6:7e6"],
     "allowed 3.9e+06..6.1e+06, or pass --allow-extrapolation"),
    (BASE + ["--target", "angle=24.92", "--fixed", "F=8e6"],
     "--fixed F=8e6: lies more than 5 % beyond the data range of 'F'"),
    (["--factors", "A,B,A", "--response", "angle", "--target", "angle=24.92"],
     "--factors: column 'A' is given twice"),
    (BASE + ["--target", "angle=24.92", "--bounds", "A=0.2:0.25", "--bounds", "A=0.2:0.3"],
     "--bounds: 'A' is named twice"),
    (BASE + ["--target", "angle=24.92", "--bounds", "F=4e6:6e6", "--fixed", "F=5e6"],
     "--fixed: 'F' is named twice (--bounds and --fixed)"),
    (BASE + ["--target", "angle=24.92", "--bounds", "A=0.25:0.2"],
     "--bounds A=0.25:0.2: LOW must be below HIGH"),
    (BASE + ["--target", "angle=24.92", "--bounds", "A=0.25:0.25"], "LOW must be below HIGH"),
    (BASE + ["--target", "angle=24.92", "--bounds", "A=0.2"], "expected NAME=LOW:HIGH"),
    (BASE + ["--target", "angle=24.92", "--bounds", "G=0:1"], "'G' is not one of --factors A,B,F"),
    (BASE + ["--target", "angle=abc"], "--target angle=abc: 'abc' is not a number"),
    (BASE + ["--target", "angle=0"], "a relative error needs a nonzero target"),
    (BASE + ["--target", "angle=24.92", "--minimize", "angle"],
     "--minimize: 'angle' is named twice (--target and --minimize)"),
    (BASE, "no objective: give --target NAME=VALUE"),
    (BASE + ["--target", "angle=24.92", "--choose", "knee"], "--compromise knee: needs two or more"),
    (BASE + ["--target", "angle=24.92", "--weights", "force=1"], "'force' is not an objective"),
    (BASE + ["--target", "angle=24.92", "--choose", "utopia", "--weights", "angle=1"],
     "--weights goes with --compromise weights"),
    (BASE + ["--target", "angle=24.92", "--fixed", "A=0.25", "--fixed", "B=0.35",
             "--fixed", "F=5e6"], "every factor is fixed"),
    (BASE + ["--target", "angle=24.92", "--tolerance", "-1"], "--tolerance -1: give a number > 0"),
    (BASE + ["--target", "angle=24.92", "--pop", "2"], "--population 2: give 4 or more"),
    (BASE + ["--target", "angle=24.92", "--constraint", "angle<3", "--pop", "10"],
     "expected NAME<=VALUE or NAME>=VALUE"),
    (BASE + ["--target", "angle=24.92", "--constraint", "angle<=3", "--pop", "10", "--gen", "5"],
     "no point in the bounds meets the constraints (angle <= 3)"),
])
def test_bad_input_one_clear_line(capsys, args, message):
    code, out, err = run(["optimize", ANGLE, *args], capsys)
    assert code == 2 and out == ""
    assert message in err and "Traceback" not in err and err.count("\n") == 1, err
