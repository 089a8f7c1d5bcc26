"""NSGA-II on surrogates (calibrate.optimize): Study A's target curve, textbook fronts,
compromise rules with known answers, constraints, GP standard deviations, repeatability."""
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pymoo.indicators.igd import IGD
from pymoo.problems import get_problem

from calibrate.analysis import read_runs
from calibrate.errors import UserError
from calibrate.objectives import (Constraint, Objective, SurrogateObjectives, fit_surrogate,
                                  maximize, minimize, relative_error, target)
from calibrate.optimize import choose_compromise, optimize, write_plots
from surrogates.gp import GaussianProcessSurrogate
from surrogates.quadratic import ResponseSurface

DATA = Path(__file__).resolve().parents[2] / "studies" / "data"


@pytest.fixture(scope="module")
def angle_model():
    data = read_runs(DATA / "studyA_bbd_angle.csv", ["A", "B", "F"], ["angle"])
    return fit_surrogate(data, ["A", "B", "F"], ["angle"])


def _study_a(model, **kw):
    kw = {"population": 100, "generations": 300, "seed": 1, "tolerance": 1e-3, **kw}
    return optimize(model, ["A", "B", "F"], ["angle"], [target("angle", 24.92)],
                    {"A": (0.2, 0.25), "B": (0.35, 0.4)}, fixed={"F": 5e6}, **kw)


def test_study_a_target_met_along_the_whole_curve(angle_model):
    """SPEC: the target 24.92 deg is met along a curve from about (0.200, 0.3926) to
    (0.245, 0.3543) (it reaches B = 0.35 near A = 0.249); the source's (0.207, 0.388)
    is one point of it."""
    r = _study_a(angle_model)
    P = r.pareto
    assert r.mode == "set" and len(P) >= 80
    assert np.abs(P["angle"] - 24.92).max() < 1e-3
    assert P["A"].between(0.2, 0.25).all() and P["B"].between(0.35, 0.4).all()
    assert (P["F"] == 5e6).all()
    # the predictions in the table are the model's at those points
    assert np.allclose(P["angle"], angle_model.predict(P[["A", "B", "F"]])[:, 0])
    assert np.allclose(P["objective:angle"], relative_error(P["angle"], 24.92))
    # spans the curve: both ends, no hole wider than 0.006 in A
    a = np.sort(P["A"].to_numpy())
    assert a[0] < 0.2015 and a[-1] > 0.245 and np.diff(a).max() < 0.006
    end = P.loc[P["A"].idxmin()]
    assert end["B"] == pytest.approx(0.3926, abs=1.5e-3)
    assert np.hypot(P["A"] - 0.245, P["B"] - 0.3543).min() < 3e-3
    assert np.hypot(P["A"] - 0.207, P["B"] - 0.388).min() < 2e-3
    # one objective: every rule but knee picks the closest match
    assert r.chosen["objective:angle"] == P["objective:angle"].min()
    j = r.to_json()
    assert j["objectives"] == ["angle"] and len(j["pareto"]) == len(P)
    assert j["chosen"]["rule"] == "minimax"
    assert set(j["minima"]["angle"]) == {"A", "B", "F", "objective:angle"}


def test_study_a_unreachable_target_gives_the_nearest_set(angle_model):
    r = optimize(angle_model, ["A", "B", "F"], ["angle"], [target("angle", 40.0)],
                 {"A": (0.2, 0.25), "B": (0.35, 0.4)}, fixed={"F": 5e6}, population=40, generations=60,
                 seed=0, tolerance=1e-3)
    assert any("not met within" in w for w in r.warnings)
    top = angle_model.predict(pd.DataFrame([[0.25, 0.4, 5e6]], columns=list("ABF")))[0, 0]
    assert top < 30  # the model's largest angle in the box is at its corner
    assert np.all(r.pareto["angle"] > top - 2e-3)


def test_seeded_runs_repeat_and_seeds_differ(angle_model):
    a = _study_a(angle_model, population=30, generations=40, seed=5)
    b = _study_a(angle_model, population=30, generations=40, seed=5)
    c = _study_a(angle_model, population=30, generations=40, seed=6)
    pd.testing.assert_frame_equal(a.pareto, b.pareto)
    assert not (len(a.pareto) == len(c.pareto) and np.allclose(a.pareto, c.pareto))


class ZDT1:
    """pymoo's ZDT1 as a two-response model (predict = its objectives f1, f2)."""

    def __init__(self, n_var=30):
        self.problem = get_problem("zdt1", n_var=n_var)

    def predict(self, X):
        return self.problem.evaluate(np.asarray(X, dtype=float), return_values_of=["F"])


def test_zdt1_front_reached():
    """ZDT1 (30 variables): IGD to the true front below 0.01 after 100 x 200."""
    m = ZDT1()
    names = [f"x{i}" for i in range(30)]
    r = optimize(m, names, ["f1", "f2"], [minimize("f1"), minimize("f2")],
                 {f: (0.0, 1.0) for f in names}, population=100, generations=200, seed=1)
    F = r.pareto[["f1", "f2"]].to_numpy()
    assert len(F) >= 90
    igd = IGD(m.problem.pareto_front())(F)
    assert igd < 0.01, igd
    assert F[:, 0].min() < 0.01 and F[:, 1].min() < 0.01  # the whole front, both ends


A_PT, B_PT = np.array([0.3, 0.2]), np.array([0.7, 0.9])


@pytest.fixture(scope="module")
def segment_model():
    """Quadratic surface fitted to f1 = |x - a|^2, f2 = |x - b|^2 on a 3^2 design: exact,
    and the Pareto set of (f1, f2) is the segment from a to b."""
    g = np.array([(x, y) for x in (0.0, 0.5, 1.0) for y in (0.0, 0.5, 1.0)])
    df = pd.DataFrame(g, columns=["x", "y"])
    df["f1"] = ((g - A_PT) ** 2).sum(axis=1)
    df["f2"] = ((g - B_PT) ** 2).sum(axis=1)
    return ResponseSurface().fit(df[["x", "y"]], df[["f1", "f2"]].to_numpy())


D2 = float(((B_PT - A_PT) ** 2).sum())
T = np.linspace(0, 1, 1001)
SEGMENT_FRONT = np.column_stack([T ** 2 * D2, (1 - T) ** 2 * D2])


def _segment_t(P):
    d = B_PT - A_PT
    rel = P[["x", "y"]].to_numpy() - A_PT
    t = rel @ d / (d @ d)
    off = np.linalg.norm(rel - np.outer(t, d), axis=1)
    return t, off


def test_quadratic_pareto_set_is_the_segment(segment_model):
    r = optimize(segment_model, ["x", "y"], ["f1", "f2"], [minimize("f1"), minimize("f2")],
                 {"x": (0.0, 1.0), "y": (0.0, 1.0)}, population=60, generations=150, seed=2)
    t, off = _segment_t(r.pareto)
    # the front within IGD 0.01 of the true one (objective units, D^2 = 0.65); in the unit
    # square the set lies along the segment: the objectives change only to second order
    # across it, so NSGA-II's points scatter a little off it (median 0.013, max 0.066 here)
    assert IGD(SEGMENT_FRONT)(r.pareto[["f1", "f2"]].to_numpy()) < 0.01
    assert np.median(off) < 0.02 and off.max() < 0.1
    assert t.min() < 0.02 and t.max() > 0.98 and np.diff(np.sort(t)).max() < 0.08
    # every rule is symmetric here: the midpoint
    tc, _ = _segment_t(r.pareto.iloc[[r.chosen_index]])
    assert tc[0] == pytest.approx(0.5, abs=0.03)
    mins = r.minima
    assert np.allclose(mins["f1"][["x", "y"]], A_PT, atol=0.02)
    assert np.allclose(mins["f2"][["x", "y"]], B_PT, atol=0.02)
    # the pseudo-weights rule leans to the heavier objective
    w = optimize(segment_model, ["x", "y"], ["f1", "f2"], [minimize("f1"), minimize("f2")],
                 {"x": (0.0, 1.0), "y": (0.0, 1.0)}, population=60, generations=150, seed=2,
                 compromise="weights", weights={"f1": 0.9, "f2": 0.1})
    tw, _ = _segment_t(w.pareto.iloc[[w.chosen_index]])
    assert tw[0] < 0.3


def test_constraint_cuts_the_front(segment_model):
    bound = 0.25 * ((B_PT - A_PT) ** 2).sum()  # f1 <= bound: t <= 0.5
    r = optimize(segment_model, ["x", "y"], ["f1", "f2"], [minimize("f1"), minimize("f2")],
                 {"x": (0.0, 1.0), "y": (0.0, 1.0)}, constraints=[Constraint.parse(f"f1<={bound}")],
                 population=60, generations=150, seed=2)
    t, off = _segment_t(r.pareto)
    assert (r.pareto["f1"] <= bound + 1e-12).all()
    assert np.median(off) < 0.02 and off.max() < 0.1
    assert t.max() == pytest.approx(0.5, abs=0.03) and t.min() < 0.02
    cut = SEGMENT_FRONT[T <= 0.5]
    assert IGD(cut)(r.pareto[["f1", "f2"]].to_numpy()) < 0.01
    with pytest.raises(UserError, match="no point in the bounds meets the constraints"):
        optimize(segment_model, ["x", "y"], ["f1", "f2"], [minimize("f1"), minimize("f2")],
                 {"x": (0.0, 1.0), "y": (0.0, 1.0)}, constraints=[Constraint("f1", "<=", -1.0)],
                 population=20, generations=10, seed=2)


def test_one_objective_minimum_set_and_maximize(segment_model):
    """Minimising f1 alone: the optimum is the point a; every point of the set lies in the
    disc |x - a|^2 <= tolerance around it."""
    r = optimize(segment_model, ["x", "y"], ["f1", "f2"], [minimize("f1")],
                 {"x": (0.0, 1.0), "y": (0.0, 1.0)}, population=40, generations=80, seed=0, tolerance=1e-3)
    d = np.linalg.norm(r.pareto[["x", "y"]].to_numpy() - A_PT, axis=1)
    assert r.best < 1e-6 and d.max() <= np.sqrt(1e-3 + 1e-6) and len(r.pareto) >= 30
    assert (r.pareto["f1"] <= r.best + 1e-3).all()
    assert np.linalg.norm(r.chosen[["x", "y"]].to_numpy(float) - A_PT) < 0.005
    # maximising f2 on the box: the corner farthest from b, (0, 0)
    m = optimize(segment_model, ["x", "y"], ["f1", "f2"], [maximize("f2")],
                 {"x": (0.0, 1.0), "y": (0.0, 1.0)}, population=40, generations=80, seed=0, tolerance=1e-3)
    assert np.allclose(m.chosen[["x", "y"]].to_numpy(float), [0.0, 0.0], atol=1e-3)
    assert m.minima["f2"]["objective:f2"] == m.pareto["f2"].max()


def test_compromise_rules_on_a_known_front():
    """Front f2 = 1 - sqrt(f1): normalised minimax at f1 = ((sqrt 5 - 1) / 2)^2, utopia at
    s^2 with 2 s^3 + s - 1 = 0, knee (farthest from f1 + f2 = 1) at f1 = 1/4."""
    f1 = np.linspace(0, 1, 20001)
    F = np.column_stack([f1, 1 - np.sqrt(f1)])
    assert f1[choose_compromise(F, "minimax")] == pytest.approx(((5 ** 0.5 - 1) / 2) ** 2,
                                                                abs=2e-4)
    s = np.roots([2, 0, 1, -1])
    s = float(s[np.isreal(s)].real[0])
    assert f1[choose_compromise(F, "utopia")] == pytest.approx(s * s, abs=2e-4)
    assert f1[choose_compromise(F, "knee")] == pytest.approx(0.25, abs=2e-4)
    # raw minimax (both relative errors, %) differs once f2 is ten times larger
    F10 = F * [1, 10]
    # raw minimax: f1 = 10 (1 - sqrt f1), sqrt f1 = (-10 + sqrt 140) / 2
    raw = f1[choose_compromise(F10, "minimax", raw_minimax=True)]
    assert raw == pytest.approx(((-10 + 140 ** 0.5) / 2) ** 2, abs=2e-4)
    assert f1[choose_compromise(F10, "minimax")] == pytest.approx(f1[choose_compromise(F, "minimax")])
    with pytest.raises(UserError, match="knee rule needs two"):
        choose_compromise(F[:, :1], "knee")
    with pytest.raises(UserError, match="weights: give 2 numbers"):
        choose_compromise(F, "weights", [1.0])
    with pytest.raises(UserError, match="choose minimax"):
        choose_compromise(F, "best")


def _ccd_two_responses():
    """Rotatable CCD on X7, X8 (SPEC Study B levels) with two known smooth responses."""
    lv7 = {-2: 0.1, -1: 0.13, 0: 0.2, 1: 0.27, 2: 0.3}  # coded -1.4142 (here -2) .. +1.4142
    lv8 = {-2: 0.01, -1: 0.02, 0: 0.05, 1: 0.08, 2: 0.09}
    c = [(-1, -1), (1, -1), (-1, 1), (1, 1), (-2, 0), (2, 0), (0, -2), (0, 2)] + [(0, 0)] * 5
    x7 = np.array([lv7[a] for a, _ in c])
    x8 = np.array([lv8[b] for _, b in c])
    df = pd.DataFrame({"X7": x7, "X8": x8})
    df["repose"] = 34.5 - 150 * (x7 - 0.24) ** 2 - 1500 * (x8 - 0.06) ** 2
    df["accumulation"] = 24 + 15 * x7 + 50 * x8 + 2 * np.sin(20 * x8)
    return df


def test_gp_surrogate_reports_sd_at_pareto_points(tmp_path):
    df = _ccd_two_responses()
    gp = GaussianProcessSurrogate(random_state=0).fit(df[["X7", "X8"]],
                                                      df[["repose", "accumulation"]].to_numpy())
    r = optimize(gp, ["X7", "X8"], ["repose", "accumulation"],
                 [target("repose", 34.70), target("accumulation", 29.05)],
                 {"X7": (0.1, 0.3), "X8": (0.01, 0.09)}, population=40, generations=60, seed=3)
    P = r.pareto
    assert {"sd:repose", "sd:accumulation"} <= set(P.columns) and r.has_std
    mean, sd = gp.predict(P[["X7", "X8"]], return_std=True)
    assert np.allclose(P[["repose", "accumulation"]], mean)
    assert np.allclose(P[["sd:repose", "sd:accumulation"]], sd) and (sd > 0).all()
    j = r.to_json()
    assert "sd:repose" in j["pareto"][0] and "sd:repose" in j["chosen"]
    # two relative errors: minimax on the raw values = the smallest worst error
    E = P[["objective:repose", "objective:accumulation"]].to_numpy()
    assert r.chosen_index == int(np.argmin(E.max(axis=1)))
    paths = write_plots(r, tmp_path)
    assert sorted(p.name for p in paths) == ["accumulation_objective_X7_X8.png",
                                             "pareto_front.png", "repose_objective_X7_X8.png"]
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in paths)


def test_objectives_and_bad_arguments(angle_model):
    assert Objective("y", "maximize").minimised([2.0])[0] == -2.0
    assert target("y", -4.0).value([-3.0])[0] == pytest.approx(25.0)
    with pytest.raises(ValueError, match="target 0"):
        target("y", 0.0)
    with pytest.raises(ValueError, match="two objectives"):
        SurrogateObjectives(angle_model, list("ABF"), ["angle"],
                            [target("angle", 24.0), minimize("angle")])
    with pytest.raises(ValueError, match="NAME<=VALUE"):
        Constraint.parse("angle=3")
    base = dict(factors=["A", "B", "F"], responses=["angle"], objectives=[target("angle", 24.92)])
    for bounds, fixed, msg in [
        ({"A": (0.25, 0.2), "B": (0.35, 0.4)}, {"F": 5e6}, "LOW 0.25 must be below HIGH"),
        ({"A": (0.2, 0.25), "B": (0.35, 0.4), "F": (4e6, 6e6)}, {"F": 5e6}, "named twice"),
        ({"A": (0.2, 0.25)}, {"F": 5e6}, "'B' has neither bounds nor a fixed value"),
        ({"A": (0.2, 0.25), "B": (0.35, 0.4), "G": (0, 1)}, {"F": 5e6}, "'G' is not a factor"),
    ]:
        with pytest.raises(UserError, match=msg):
            optimize(angle_model, bounds=bounds, fixed=fixed, population=10, generations=2, **base)
    with pytest.raises(UserError, match="knee rule"):
        optimize(angle_model, bounds={"A": (0.2, 0.25), "B": (0.35, 0.4)}, fixed={"F": 5e6},
                 compromise="knee", population=10, generations=2, **base)
