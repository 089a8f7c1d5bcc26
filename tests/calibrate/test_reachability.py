"""Reachability of the targets, on CSV data whose answer is known by construction.

A rotatable CCD on X7 (0.1..0.3) and X8 (0.01..0.09) with exact quadratic responses (the
full quadratic fits them exactly, so the surrogate's range is the function's):

- ``a = 30 + 50 X7``: 35..45 over the box, at its maximum on the upper bound of X7;
- ``b = 20 + 100 X8``: 21..29, independent of X7;
- ``c = 30 + 50 X7 + 0.001 X8``: as ``a`` (to 1e-4): wherever ``a`` meets a target, ``c``
  is that value too.
"""
import json

import numpy as np
import pandas as pd
import pytest

from calibrate.cli import main
from calibrate.reachability import assess, default_tolerance


def _ccd(tmp_path):
    x7 = {-2: 0.1, -1: 0.129289, 0: 0.2, 1: 0.270711, 2: 0.3}
    x8 = {-2: 0.01, -1: 0.021716, 0: 0.05, 1: 0.078284, 2: 0.09}
    c = [(-1, -1), (1, -1), (-1, 1), (1, 1), (-2, 0), (2, 0), (0, -2), (0, 2)] + [(0, 0)] * 3
    df = pd.DataFrame({"X7": [x7[a] for a, _ in c], "X8": [x8[b] for _, b in c]})
    df["a"] = 30 + 50 * df.X7
    df["b"] = 20 + 100 * df.X8
    df["c"] = 30 + 50 * df.X7 + 0.001 * df.X8
    path = tmp_path / "ccd.csv"
    df.to_csv(path, index=False)
    return path, df


def _optimize(path, capsys, *extra, gen=10):
    code = main(["optimize", str(path), "--factors", "X7,X8", "--pop", "20", "--gen", str(gen),
                 "--json", *map(str, extra)])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out), err


def test_a_target_outside_the_response_range_is_unreachable(tmp_path, capsys):
    path, _ = _ccd(tmp_path)
    j, err = _optimize(path, capsys, "--response", "a", "--response", "b",
                       "--target", "a=48", "--target", "b=25")
    assert j["reachable"] == {"a": False, "b": True, "all": False}
    (w,) = [w for w in j["warnings"] if w.startswith("a:")]
    assert "target 48" in w and "35 to 45" in w          # the design's range beside it
    assert "X7 = 0.3 (upper bound)" in w                  # what limits it
    assert "warning: a: target 48" in err
    r = j["reachability"]["targets"]["a"]
    assert r["best_prediction"] == pytest.approx(45.0, abs=1e-6)
    assert r["tolerance"] == pytest.approx(0.48)          # default 1 % of the target


def test_a_reachable_pair_is_reachable_together(tmp_path, capsys):
    path, _ = _ccd(tmp_path)
    j, _ = _optimize(path, capsys, "--response", "a", "--response", "b",
                     "--target", "a=40", "--target", "b=25")
    assert j["reachable"] == {"a": True, "b": True, "all": True}
    p = j["reachability"]["joint"]["point"]
    assert p["X7"] == pytest.approx(0.2, abs=0.005) and p["X8"] == pytest.approx(0.05, abs=0.005)
    assert not [w for w in j["warnings"] if "reachable" in w]


def test_two_targets_each_reachable_alone_but_not_together(tmp_path, capsys):
    path, _ = _ccd(tmp_path)
    j, _ = _optimize(path, capsys, "--response", "a", "--response", "c",
                     "--target", "a=40", "--target", "c=36",
                     "--tolerance", "a=0.2", "--tolerance", "c=0.2")
    assert j["reachable"] == {"a": True, "c": True, "all": False}
    text = " ".join(j["warnings"])
    assert "each reachable alone but not together" in text
    assert "cannot follow" in text
    assert j["reachability"]["targets"]["a"]["tolerance"] == 0.2


def test_the_tolerance_decides(tmp_path, capsys):
    path, _ = _ccd(tmp_path)
    # 45.3 is 0.3 beyond the box's 45: unreachable within 0.2, reachable within 0.5
    j, _ = _optimize(path, capsys, "--response", "a", "--target", "a=45.3", "--tolerance", "a=0.2",
                     gen=80)
    assert j["reachable"] == {"a": False, "all": False}
    j, _ = _optimize(path, capsys, "--response", "a", "--target", "a=45.3", "--tolerance", "a=0.5",
                     gen=80)
    assert j["reachable"] == {"a": True, "all": True}


def test_bad_tolerance_names_the_option(tmp_path, capsys):
    path, _ = _ccd(tmp_path)
    code = main(["optimize", str(path), "--factors", "X7,X8", "--response", "a",
                 "--target", "a=40", "--tolerance", "b=1"])
    _, err = capsys.readouterr()
    assert code != 0 and "--tolerance b=1" in err and "not a --target" in err
    code = main(["optimize", str(path), "--factors", "X7,X8", "--response", "a",
                 "--target", "a=40", "--tolerance", "a=-1"])
    _, err = capsys.readouterr()
    assert code != 0 and "> 0" in err


def test_assess_on_a_plain_function():
    def predict(X):
        X = np.atleast_2d(X)
        return np.column_stack([X[:, 0] ** 2, X[:, 0] + X[:, 1]])

    r = assess(predict, ["u", "v"], {"u": (0, 1), "v": (0, 1)}, {"p": 0.25, "q": 2.5},
               {"p": 0.01, "q": 0.01}, responses=["p", "q"])
    assert r.flags == {"p": True, "q": False, "all": False}
    assert r.targets["q"].on_bounds == ["u = 1 (upper bound)", "v = 1 (upper bound)"]
    assert r.targets["p"].best_point["u"] == pytest.approx(0.5, abs=1e-3)
    # a fixed factor takes no part in the search
    r = assess(predict, ["u", "v"], {"u": (0, 1)}, {"q": 1.8}, {"q": 0.01}, fixed={"v": 0.5},
               responses=["p", "q"])
    assert r.flags == {"q": False, "all": False} and list(r.bounds) == ["u"]


def test_default_tolerance():
    assert default_tolerance(34.7, 0.49) == 0.49
    assert default_tolerance(34.7, None) == pytest.approx(0.347)
    assert default_tolerance(-20.0, 0.0) == pytest.approx(0.2)
