"""Adaptive calibration (calibrate.adaptive): a GP-guided sequence on known functions."""
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from calibrate.adaptive import calibrate_adaptive, choose_again
from calibrate.errors import UserError
from calibrate.study import load_study

BOUNDS = {"X7": (0.1, 0.3), "X8": (0.01, 0.09)}
TARGETS = {"repose": (34.70, 0.49, 10), "accumulation": (29.05, 0.32, 10)}


def linear(noise=0.0):
    """Both targets met at X7 = 0.2, X8 = 0.05 only."""
    calls = []

    def simulate(p, seed):
        calls.append((dict(p), seed))
        rng = np.random.default_rng(seed)
        a, b = p["X7"] - 0.2, p["X8"] - 0.05
        return {"repose": 34.70 + 40 * a + 50 * b + noise * rng.standard_normal(),
                "accumulation": 29.05 + 10 * a + 120 * b + noise * rng.standard_normal()}
    simulate.calls = calls
    return simulate


def test_finds_the_optimum_and_stops_when_the_models_agree():
    sim = linear()
    res = calibrate_adaptive(sim, BOUNDS, TARGETS, max_runs=16, batch=2, seed=0)
    assert res.stopped == "converged" and res.n_runs < 16
    assert res.chosen["X7"] == pytest.approx(0.2, abs=0.01)
    assert res.chosen["X8"] == pytest.approx(0.05, abs=0.004)
    assert len(sim.calls) == res.n_runs == len(res.history)
    assert res.reachability.flags == {"repose": True, "accumulation": True, "all": True}
    r = res.rounds
    assert list(r.columns) == ["round", "runs", "best_predicted_error_pct", "half_width_pct",
                               "converged", "unreachable_margin"] and bool(r["converged"].iloc[-1])
    assert set(res.history.columns) == {"run", "round", "X7", "X8", "repose", "accumulation",
                                        "seed", "status"}
    assert (res.history["status"] == "ok").all()
    assert (res.history["round"] == 0).sum() == 6            # the space-filling start: 2 d + 2
    assert res.history["round"].max() >= 1                   # never stops on the start alone
    assert not bool(r["converged"].iloc[0])
    assert res.history["seed"].nunique() == res.n_runs       # a new seed per run


def test_never_more_than_max_runs_and_the_same_seed_gives_the_same_runs():
    a = calibrate_adaptive(linear(noise=1.0), BOUNDS, TARGETS, max_runs=8, batch=2, seed=3)
    b = calibrate_adaptive(linear(noise=1.0), BOUNDS, TARGETS, max_runs=8, batch=2, seed=3)
    assert a.n_runs <= 8 and a.stopped in ("max_runs", "converged")
    pd.testing.assert_frame_equal(a.history, b.history)
    assert a.chosen == b.chosen
    c = calibrate_adaptive(linear(noise=1.0), BOUNDS, TARGETS, max_runs=6, batch=2, seed=4)
    assert not c.history[["X7", "X8"]].equals(a.history[["X7", "X8"]].iloc[:6])


def test_choose_again_takes_more_runs_as_data():
    res = calibrate_adaptive(linear(), BOUNDS, TARGETS, max_runs=10, batch=2, seed=0)
    p = res.chosen
    # replicates at the compromise whose box angle comes out 3 deg above what the models say
    rep, acc = res.predicted["repose"][0], res.predicted["accumulation"][0]
    runs = pd.DataFrame([{**p, "repose": rep + 3.0 + 0.1 * k, "accumulation": acc}
                         for k in range(4)])
    again = choose_again(res, runs, seed=0)
    mu, _ = again.predict([[p["X7"], p["X8"]]])
    assert mu[0, 0] > rep + 1.5                     # the refit models see the runs
    assert again.chosen != res.chosen
    # the new compromise predicts the targets there, and the sequence is unchanged
    assert again.predicted["repose"][0] == pytest.approx(34.70, abs=0.35)
    pd.testing.assert_frame_equal(again.history, res.history)
    assert choose_again(res, runs, seed=0).chosen == again.chosen       # repeatable
    with pytest.raises(UserError, match="no column 'accumulation'"):
        choose_again(res, runs.drop(columns="accumulation"), seed=0)


def test_a_resumed_sequence_repeats_no_run():
    full = calibrate_adaptive(linear(noise=1.0), BOUNDS, TARGETS, max_runs=9, batch=2, seed=1)
    part = full.history.iloc[:7]             # as if the study was killed after 7 runs
    sim = linear(noise=1.0)
    resumed = calibrate_adaptive(sim, BOUNDS, TARGETS, max_runs=9, batch=2, seed=1,
                                 history=part)
    assert len(sim.calls) == full.n_runs - 7
    pd.testing.assert_frame_equal(resumed.history, full.history)
    assert resumed.chosen == full.chosen


def test_an_unreachable_target_is_said():
    def sim(p, seed):
        return {"repose": 40 + 10 * p["X7"], "accumulation": 20 + 20 * p["X8"]}
    res = calibrate_adaptive(sim, BOUNDS, TARGETS, max_runs=8, batch=2, seed=0)
    assert res.stopped == "max_runs" and res.n_runs == 8
    assert res.reachability.flags["all"] is False
    assert any("repose" in w and "not reachable" in w for w in res.reachability.warnings)


def test_an_unreachable_target_ends_the_runs_once_the_bands_exclude_it():
    """stop_unreachable: the first round after which no point of the box has both targets
    within tolerance of the models' 95 % bands ends the sequence, before max_runs."""
    def sim(p, seed):
        return {"repose": 40 + 10 * p["X7"], "accumulation": 20 + 20 * p["X8"]}
    res = calibrate_adaptive(sim, BOUNDS, TARGETS, max_runs=12, batch=2, seed=0,
                             stop_unreachable=True)
    assert res.stopped == "unreachable" and res.n_runs == 8      # 6 to start, one round
    assert res.rounds["unreachable_margin"].iloc[-1] > 1.0
    assert res.reachability.flags["all"] is False


@pytest.mark.parametrize("noise, seed", [(0.0, 0), (1.0, 3), (1.0, 4)])
def test_reachable_targets_never_end_as_unreachable(noise, seed):
    res = calibrate_adaptive(linear(noise=noise), BOUNDS, TARGETS, max_runs=12, batch=2,
                             seed=seed, stop_unreachable=True)
    assert res.stopped in ("converged", "max_runs")
    assert (res.rounds["unreachable_margin"] <= 1.0).any()


def _replay_full_scale(record: str):
    """Study B's full-scale adaptive study as recorded in
    docs/validation/coated_cottonseed_repose/RECORD/runs.csv, fed back to the sequence as its
    history: the sequence must ask for exactly the runs the study made."""
    root = Path(__file__).resolve().parents[2]
    runs = pd.read_csv(root / "docs/validation/coated_cottonseed_repose" / record / "runs.csv")
    hist = pd.DataFrame({"run": runs["row"] - 1, "round": 0, "X7": runs["X7"], "X8": runs["X8"],
                         "repose_angle": runs["repose_angle"],
                         "accumulation_angle": runs["accumulation_angle"],
                         "seed": runs["seed"], "status": runs["status"]})
    study = load_study(root / "studies/coated_cottonseed_repose_adaptive.yaml")
    targets = {r: (m.mean, m.sd, m.n) for r, m in study.measurements.items()}

    def no_new_run(jobs):
        raise AssertionError(f"the replay asked for {len(jobs)} runs the study did not make")
    kw = dict(max_runs=14, batch=2, seed=study.stage_seed("adaptive") % 2 ** 32, initial=6,
              run_batch=no_new_run, history=hist)
    return calibrate_adaptive(None, BOUNDS, targets, stop_unreachable=True, **kw)


def test_the_full_scale_seed_box_study_ends_after_its_twelfth_run():
    """Replayed on the 14 runs of the full-scale study run without the rule (it went on to
    max_runs = 14; adaptive_without_stop/), the rule ends the sequence after the third round,
    12 runs."""
    res = _replay_full_scale("adaptive_without_stop")
    assert res.stopped == "unreachable" and res.n_runs == 12
    assert res.rounds["unreachable_margin"].round(2).tolist() == [1.31, 0.19, -0.67, 1.42]
    assert res.reachability.flags["all"] is False


def test_the_full_scale_seed_box_study_with_the_rule_replays_its_own_stop():
    """The full-scale study run with the rule (adaptive/: another machine's realisations of
    the same seeds) stopped after its first round, 8 runs; its runs fed back give the same
    stop and the margins its report prints."""
    res = _replay_full_scale("adaptive")
    assert res.stopped == "unreachable" and res.n_runs == 8
    assert res.rounds["unreachable_margin"].round(2).tolist() == [2.12, 2.95]
    assert res.reachability.flags["all"] is False


def test_a_parallel_runner_replaces_the_loop():
    sim = linear()
    batches = []

    def run_batch(jobs):
        batches.append(len(jobs))
        return [sim(p, s) for p, s in jobs]
    res = calibrate_adaptive(None, BOUNDS, TARGETS, max_runs=10, batch=2, seed=0,
                             run_batch=run_batch)
    assert batches[0] == 6 and all(b <= 2 for b in batches[1:]) and sum(batches) == res.n_runs


def failing_above(x7_limit):
    """linear(), but every run at X7 > x7_limit fails (returns None), as a seed box whose
    funnel arches at high friction; the targets' point (0.2, 0.05) lies in the part that runs."""
    sim = linear()

    def simulate(p, seed):
        out = sim(p, seed)
        return None if p["X7"] > x7_limit else out
    simulate.calls = sim.calls
    return simulate


def test_failed_runs_are_left_out_and_their_region_avoided():
    sim = failing_above(0.24)
    res = calibrate_adaptive(sim, BOUNDS, TARGETS, max_runs=16, batch=2, seed=0)
    H = res.history
    failed = H[H["status"] == "failed"]
    assert len(failed) >= 1 and (failed["X7"] > 0.24).all()
    assert failed[["repose", "accumulation"]].isna().all().all()
    assert (H.loc[H["status"] == "ok", "X7"] <= 0.24).all()
    assert len(sim.calls) == res.n_runs == len(H) <= 16
    # every run chosen after a failure is nearer to a run that is data than to a failed one
    for k in range(len(H)):
        prior = H.iloc[:k]
        if H.iloc[k]["round"] == 0 or not (prior["status"] == "failed").any():
            continue
        u = ((H.iloc[k][["X7", "X8"]] - [0.1, 0.01]) / [0.2, 0.08]).to_numpy(float)
        U = ((prior[["X7", "X8"]] - [0.1, 0.01]) / [0.2, 0.08]).to_numpy(float)
        d = ((U - u) ** 2).sum(1)
        ok = (prior["status"] == "ok").to_numpy()
        assert d[ok].min() <= d[~ok].min()
    assert res.chosen["X7"] == pytest.approx(0.2, abs=0.015)
    assert res.chosen["X8"] == pytest.approx(0.05, abs=0.006)


def test_a_resumed_sequence_replays_its_failed_runs():
    full = calibrate_adaptive(failing_above(0.24), BOUNDS, TARGETS, max_runs=10, batch=2,
                              seed=0)
    assert (full.history["status"] == "failed").any()
    sim = failing_above(0.24)
    resumed = calibrate_adaptive(sim, BOUNDS, TARGETS, max_runs=10, batch=2, seed=0,
                                 history=full.history.iloc[:8])
    assert len(sim.calls) == full.n_runs - 8
    pd.testing.assert_frame_equal(resumed.history, full.history)


def test_too_few_runs_that_are_data_is_said():
    with pytest.raises(UserError, match=r"of the 6 runs failed .*at least factors \+ 1 = 3"):
        calibrate_adaptive(failing_above(0.11), BOUNDS, TARGETS, max_runs=10, batch=2, seed=0)


def test_bad_input():
    with pytest.raises(UserError, match="bounds of 'X7'"):
        calibrate_adaptive(linear(), {"X7": (0.3, 0.1)}, TARGETS)
    with pytest.raises(UserError, match="max_runs"):
        calibrate_adaptive(linear(), BOUNDS, TARGETS, max_runs=2)
    with pytest.raises(UserError, match="nonzero"):
        calibrate_adaptive(linear(), BOUNDS, {"repose": 0.0})
    with pytest.raises(UserError, match="compromise 'median': give one of expected, mean"):
        calibrate_adaptive(linear(), BOUNDS, TARGETS, compromise="median")

    def bad(p, s):
        return {"repose": 1.0}
    with pytest.raises(UserError, match="no response 'accumulation'"):
        calibrate_adaptive(bad, BOUNDS, TARGETS)


def test_the_adaptive_stage_in_a_study_file():
    from pathlib import Path

    import yaml

    from calibrate.study import StudyError, loads_study

    path = Path(__file__).resolve().parents[2] / "studies" / "drop_restitution_adaptive.yaml"
    doc = yaml.safe_load(path.read_text())
    study = loads_study(yaml.safe_dump(doc), path)
    st = study.stages.adaptive
    assert (st.initial, st.batch, st.max_runs, st.factors) == (6, 2, 12, ("e_sw", "mu_sw"))
    assert study.stages.enabled() == ["adaptive", "verification"]
    doc["stages"]["response_surface"] = {"design": "ccd", "factors": ["e_sw", "mu_sw"]}
    with pytest.raises(StudyError, match="replaces stage response_surface"):
        loads_study(yaml.safe_dump(doc), path)
    del doc["stages"]["response_surface"]
    doc["stages"]["adaptive"]["max_runs"] = 2
    with pytest.raises(StudyError, match="stages.adaptive.max_runs"):
        loads_study(yaml.safe_dump(doc), path)
    doc["stages"]["adaptive"]["max_runs"] = 12
    assert st.compromise == "expected"
    doc["stages"]["adaptive"]["compromise"] = "mean"
    assert loads_study(yaml.safe_dump(doc), path).stages.adaptive.compromise == "mean"
    doc["stages"]["adaptive"]["compromise"] = "means"
    with pytest.raises(StudyError, match=r"stages.adaptive.compromise.*'means' is not allowed"
                       r".*did you mean 'mean'"):
        loads_study(yaml.safe_dump(doc), path)


def _level_set_runs(n_near=14, n_far=3, noise=0.3, seed=5):
    """y = 10 + 5 x0 + noise: the target 12.5 is met on the whole line x0 = 0.5; most runs
    lie at x1 < 0.3, a few at x1 > 0.7."""
    rng = np.random.default_rng(seed)
    U = np.vstack([np.column_stack([rng.uniform(0, 1, n_near), rng.uniform(0, 0.3, n_near)]),
                   np.column_stack([rng.uniform(0, 1, n_far), rng.uniform(0.7, 1, n_far)])])
    y = 10 + 5 * U[:, 0] + noise * rng.standard_normal(len(U))
    return pd.DataFrame({"a": U[:, 0], "b": U[:, 1], "y": y, "status": "ok"})


def test_the_white_noise_is_taken_out_of_the_mean_response_sd():
    from calibrate.adaptive import _fit, _Models

    H = _level_set_runs(n_near=30, n_far=10, noise=0.5)
    U = H[["a", "b"]].to_numpy()
    gp = _fit(U, H["y"].to_numpy(), 0)
    assert gp.noise_var_ == pytest.approx(0.25, rel=0.6)        # the noise put in: sd 0.5
    m = _Models([gp], np.array([12.5]), np.zeros((4, 1)))
    mu, sd = m.mean_sd(U[:5])
    mu_l, sd_l = m.mean_sd(U[:5], latent=True)
    assert np.array_equal(mu, mu_l)
    assert np.allclose(sd_l ** 2, sd ** 2 - gp.noise_var_)
    assert np.all(sd_l < 0.5 * sd)          # where the runs are, the mean is known well


@pytest.mark.parametrize("seed", [5, 6, 7])
def test_the_expected_compromise_chooses_where_the_runs_pin_the_target_down(seed):
    """Every point of the line x0 = 0.5 meets the target on the models' means; the expected
    worst error prefers the part the runs cover, and so the models' uncertainty there is
    smaller than at the compromise of the means, which need not look at it."""
    from calibrate.adaptive import _candidates, _compromise, _draws

    H = _level_set_runs(seed=seed)
    lo, hi, t = np.zeros(2), np.ones(2), np.array([12.5])
    rng_design, z = _draws(0, 1)
    cands = _candidates(2, rng_design)
    chosen = {}
    for comp in ("expected", "mean"):
        _, _, _, models, _, u = _compromise(H, ["a", "b"], lo, hi, ["y"], t, z, 0, cands, comp)
        mu, sd = models.mean_sd(u[None, :], latent=True)
        chosen[comp] = (u, float(mu[0, 0]), float(sd[0, 0]), models)
    u, mu, sd, models = chosen["expected"]
    assert abs(mu - 12.5) / 12.5 < 0.01
    assert u[1] < 0.5                                   # among the runs, not beyond them
    assert sd <= chosen["mean"][2] + 1e-12
    # what each minimises: the expected one has the smaller expected error, the other the
    # smaller error of the means
    um = chosen["mean"][0]
    assert models.expected_f(u[None])[0] <= models.expected_f(um[None])[0] + 1e-12
    assert models.f(um[None])[0] <= models.f(u[None])[0] + 1e-12
