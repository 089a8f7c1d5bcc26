"""`calibrate run` end to end on the cheap drop test: every stage, resume without repeating
a run, SIGKILL mid-stage then resume to the same results, a Dask cluster giving the same
results as local processes."""
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml

from calibrate.cli import main
from calibrate.pipeline import run_study
from calibrate.store import ResultStore
from calibrate.study import load_study

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "studies" / "drop_restitution.yaml"


def full_study(path: Path, output: Path, **changes) -> Path:
    """The example drop study with every stage: PB screening on three parameters, steepest
    ascent toward the lab restitution, CCD on the path's ranges, NSGA-II, verification."""
    doc = yaml.safe_load(EXAMPLE.read_text())
    doc["output"] = str(output)
    doc["parameters"].append({"name": "mur_sw", "symbol": "C", "maps_to": "rolling_friction_seed_wall",
                              "unit": "-", "low": 0.1, "high": 0.3})
    doc.pop("fixed", None)
    doc["stages"] = {
        "screening": {"runs": 12, "factors": ["e_sw", "mu_sw", "mur_sw"], "alpha": 0.05},
        "steepest_ascent": {"factors": "significant", "direction": "screening", "steps": 4,
                            "key_step": 0.5, "response": "restitution", "sense": "toward_target"},
        "response_surface": {"design": "ccd", "factors": "significant", "alpha": "rotatable",
                             "center": 3, "ranges": "steepest_ascent"},
        "surrogate": {"kind": "quadratic", "model": "full"},
        "optimization": {"objectives": [{"response": "restitution", "kind": "relative_error"}],
                         "population": 40, "generations": 40, "seed": 3, "compromise": "minimax"},
        "verification": {"replicates": 3, "alpha": 0.05, "test": "welch"},
    }
    doc.update(changes)
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def warm():
    from dem.labtests.drop import DropTest
    DropTest().run({}, seed=0)


def _summary(out):
    ch = out.optimization.chosen
    v = out.verification[0].table
    return ({f: round(float(ch[f]), 12) for f in out.rsm_factors},
            {r: round(float(v.loc[r, "mean"]), 12) for r in v.index})


def test_every_stage_then_resume_repeats_nothing(tmp_path, warm):
    study = load_study(full_study(tmp_path / "s.yaml", tmp_path / "out", runner={"workers": 2}))
    out = run_study(study, progress="quiet")
    # screening found the restitution, the path bracketed the lab value, the CCD ran on it
    eff = out.analysis["screening"]["restitution"]["effects"]
    assert "e_sw" in out.significant and max(eff, key=lambda f: abs(eff[f]["effect"])) == "e_sw"
    lo, hi = out.rsm_ranges["e_sw"]
    assert lo <= 0.46 <= hi                          # the path's steps bracket the target
    k = len(out.significant)
    assert len(out.tables["response_surface"]) == 2 ** k + 2 * k + 3      # CCD, 3 centre runs
    chosen, verified = _summary(out)
    assert abs(out.verification[0].table.loc["restitution", "mean"] - 0.46) < 0.01
    assert bool(out.verification[0].table.loc["restitution", "passed"])
    html = (tmp_path / "out" / "report.html").read_text()
    for title in ("Screening", "Steepest ascent", "Response surface", "Optimization (NSGA-II)",
                  "Verification", "Time per stage"):
        assert f">{title}</h2>" in html
    assert html.count("data:image/png;base64,") >= 4
    # the verdict first: before the contents, with the chosen point and the response rows
    assert html.index("id='verdict'") < html.index("<ol>") < html.index(">Screening</h2>")
    assert "Calibrated and verified" in html[:html.index("<ol>")]
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summ["verified"] is True and summ["verdict"].startswith("Calibrated and verified")
    (row,) = summ["verification"]
    assert row["response"] == "restitution" and row["pass"] is True and row["n"] == 3
    assert set(row) >= {"dem_mean", "dem_sd", "n", "lab_mean", "lab_sd", "lab_n", "p",
                        "relative_error_pct", "pass"}
    assert summ["chosen"]["e_sw"]["value"] == pytest.approx(chosen["e_sw"], abs=1e-9)
    assert summ["runs"]["response_surface"] == 2 ** k + 2 * k + 3
    assert summ["runs"]["screening"] == 12 and summ["seconds"]["verification"] > 0
    assert summ["invocations"] == 1 and summ["seconds_all_invocations"] == summ["seconds"]
    assert summ["reachable"] == {"restitution": True, "all": True}
    # one relative error: the minimax compares the objective's own value
    assert summ["compromise"] == {"rule": "minimax", "compared": "values"}
    from dem._numba_setup import kernel_source_hash
    assert summ["build"]["dem_kernels"] == kernel_source_hash()
    cal = yaml.safe_load((tmp_path / "out" / "calibrated.yaml").read_text())
    assert cal["fixed"]["restitution_seed_wall"] == pytest.approx(chosen["e_sw"], rel=1e-5)
    # the same command again: nothing is re-run, the results are the same
    with ResultStore(tmp_path / "out", mode="r") as store:
        before = {st: sorted(store.completed(st)) for st in store.stages()}
        mtimes = {p: p.stat().st_mtime_ns for p in (tmp_path / "out" / "runs").rglob("*.h5")}
    again = run_study(study, progress="quiet")
    assert _summary(again) == (chosen, verified)
    with ResultStore(tmp_path / "out", mode="r") as store:
        assert {st: sorted(store.completed(st)) for st in store.stages()} == before
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "out" / "runs").rglob("*.h5")} == mtimes
    # the resumed invocation's summary and report say what both invocations took: each stage
    # adds this invocation's seconds to what the store's ledger held
    summ2 = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summ2["invocations"] == 2
    for st in ("screening", "steepest_ascent", "response_surface", "surrogate", "optimization",
               "verification"):
        assert summ2["seconds_all_invocations"][st] == pytest.approx(
            summ["seconds"][st] + summ2["seconds"][st], abs=2e-3)
        assert summ2["seconds_all_invocations"][st] > summ2["seconds"][st]
    assert "wall s, all invocations" in (tmp_path / "out" / "report.md").read_text()
    # the report can be rebuilt alone
    html = (tmp_path / "out" / "report.html").read_text()
    (tmp_path / "out" / "report.html").unlink()
    assert main(["report", str(tmp_path / "out")]) == 0
    assert (tmp_path / "out" / "report.html").read_text() == html


def test_sigkill_mid_stage_then_resume_gives_the_uninterrupted_results(tmp_path, warm):
    import psutil

    slow = {"time_step_fraction": 2e-4}        # about a second per run: time to kill
    ref_file = full_study(tmp_path / "ref.yaml", tmp_path / "ref", runner={"workers": 2}, fidelity=slow)
    doc = yaml.safe_load(ref_file.read_text())
    doc["stages"]["screening"] = {"skip": True}
    doc["stages"]["steepest_ascent"] = {"skip": True}
    doc["stages"]["response_surface"] = {"design": "ccd", "factors": ["e_sw", "mu_sw"],
                                         "alpha": "rotatable", "center": 3}
    ref_file.write_text(yaml.safe_dump(doc, sort_keys=False))
    doc["output"] = str(tmp_path / "killed")
    killed_file = tmp_path / "killed.yaml"
    killed_file.write_text(yaml.safe_dump(doc, sort_keys=False))

    p = subprocess.Popen([sys.executable, "-m", "calibrate.cli", "run", str(killed_file),
                          "--progress", "json"], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    kids = []
    try:
        runs = 0
        for line in p.stdout:
            ev = json.loads(line)
            kids = psutil.Process(p.pid).children(recursive=True) or kids
            runs += ev.get("event") == "run"
            if runs >= 3:
                break
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    gone, alive = psutil.wait_procs(kids, timeout=30)
    for k in alive:
        k.kill()
    stored = list((tmp_path / "killed" / "runs" / "response_surface").glob("*.h5"))
    assert 3 <= len(stored) < 11
    first = {f.name: f.stat().st_mtime_ns for f in stored}
    resumed = run_study(load_study(killed_file), progress="quiet")
    # no stored run was redone, none lost
    for f in (tmp_path / "killed" / "runs" / "response_surface").glob("*.h5"):
        if f.name in first:
            assert f.stat().st_mtime_ns == first[f.name]
    assert len(list((tmp_path / "killed" / "runs" / "response_surface").glob("*.h5"))) == 11
    reference = run_study(load_study(ref_file), progress="quiet")
    assert _summary(resumed) == _summary(reference)


def test_a_dask_cluster_gives_the_same_results_as_local_processes(tmp_path, warm):
    from dask.distributed import Client, LocalCluster

    local = run_study(load_study(full_study(tmp_path / "a.yaml", tmp_path / "local",
                                            runner={"workers": 2})), progress="quiet")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        dask = run_study(load_study(full_study(tmp_path / "b.yaml", tmp_path / "dask")),
                         client=client, progress="quiet")
    assert _summary(dask) == _summary(local)
    assert out_tables_equal(local, dask)


def out_tables_equal(a, b) -> bool:
    for stage in ("screening", "steepest_ascent", "response_surface", "verification"):
        ta, tb = a.tables[stage], b.tables[stage]
        if not ta["restitution"].round(12).tolist() == tb["restitution"].round(12).tolist():
            return False
    return True


def test_a_data_only_study_needs_no_dem(tmp_path):
    """Study A's published BBD table from CSV: surrogate, target matching, no lab test."""
    data = ROOT / "studies" / "data" / "studyA_bbd_angle.csv"
    doc = {
        "name": "Study A BBD from CSV", "seed": 1, "output": str(tmp_path / "out"),
        "measurements": {"angle": {"mean": 24.92, "sd": 0.5, "n": 5}},
        "labtest": {"responses": ["angle"]},
        "parameters": [{"name": "A", "low": 0.2, "high": 0.3, "unit": "-"},
                       {"name": "B", "low": 0.3, "high": 0.4, "unit": "-"},
                       {"name": "F", "low": 4e6, "high": 6e6, "unit": "Pa"}],
        "stages": {"response_surface": {"design": "bbd", "factors": ["A", "B", "F"], "center": 3,
                                        "data": str(data)},
                   "surrogate": {"kind": "quadratic", "model": "full"},
                   "optimization": {"objectives": [{"response": "angle", "kind": "relative_error"}],
                                    "population": 60, "generations": 60, "seed": 1,
                                    "bounds": {"A": [0.2, 0.25], "B": [0.35, 0.4], "F": 5e6}}},
    }
    f = tmp_path / "csv.yaml"
    f.write_text(yaml.safe_dump(doc, sort_keys=False))
    try:
        study = load_study(f)
    except Exception as e:          # the schema may require other keys: say which
        pytest.fail(f"data-only study rejected: {e}")
    out = run_study(study, progress="quiet")
    r2 = out.analysis["response_surface"]["angle"]["r2"]
    assert r2 == pytest.approx(0.9961, abs=1e-4)
    ch = out.optimization.chosen
    assert 0.2 <= ch["A"] <= 0.25 and 0.35 <= ch["B"] <= 0.4
    assert abs(float(ch["angle"]) - 24.92) < 1e-2


def _drop_study(tmp_path, **changes):
    doc = yaml.safe_load(EXAMPLE.read_text())
    doc["output"] = str(tmp_path / "out")
    doc["runner"] = {"workers": 1}
    doc["stages"]["optimization"].update(population=20, generations=20)
    doc["stages"]["verification"]["replicates"] = 3
    for k, v in changes.items():
        doc[k] = v
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def test_an_unreachable_target_stops_before_verification(tmp_path, warm, capsys):
    # restitution 0.80 lies above what e_sw 0.35..0.60 gives (about 0.35..0.60)
    path = _drop_study(tmp_path, measurements={"restitution": {"mean": 0.80, "sd": 0.02, "n": 10}})
    code = main(["run", str(path), "--progress", "quiet", "--out", str(tmp_path / "elsewhere")])
    text = capsys.readouterr().out
    assert code == 0
    assert not (tmp_path / "out").exists()               # --out: written elsewhere
    out = tmp_path / "elsewhere"
    summ = json.loads((out / "summary.json").read_text())
    assert summ["verified"] is False and summ["verification"] == []
    assert summ["reachable"] == {"restitution": False, "all": False}
    assert "stopped before verification" in summ["verdict"] and summ["stopped"]
    assert "verification" not in summ["runs"]
    assert any("e_sw = 0.6" in w and "upper bound" in w for w in summ["warnings"])
    assert "Not calibrated" in text and "stopped before verification" in text
    html = (out / "report.html").read_text()
    assert "Not calibrated" in html[:html.index("<ol>")] and "verdict fail" in html
    with ResultStore(out, mode="r") as store:
        assert "verification" not in store.stages()
    # the study may ask to go on: then it verifies (and fails, by the pass rule)
    doc = yaml.safe_load(path.read_text())
    doc["stages"]["optimization"]["on_unreachable"] = "continue"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    assert main(["run", str(path), "--progress", "quiet", "--out", str(out)]) == 0
    summ = json.loads((out / "summary.json").read_text())
    assert summ["verified"] is False and summ["verification"][0]["pass"] is False
    assert summ["verification"][0]["relative_error_pct"] > 3


@pytest.fixture(scope="module")
def drop_done(tmp_path_factory, warm):
    """The example drop study run once (1 worker); tests take copies of its output."""
    tmp = tmp_path_factory.mktemp("drop_done")
    path = _drop_study(tmp)
    run_study(load_study(path), progress="quiet")
    return tmp


def _copy_of(drop_done, tmp_path):
    import shutil

    shutil.copytree(drop_done / "out", tmp_path / "out")
    doc = yaml.safe_load((drop_done / "s.yaml").read_text())
    doc["output"] = str(tmp_path / "out")
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return load_study(path)


def test_fresh_keeps_one_set_of_discarded_runs_and_the_old_report_is_marked_stale(
        drop_done, tmp_path):
    from calibrate.pipeline import mark_report_stale

    study = _copy_of(drop_done, tmp_path)
    out = tmp_path / "out"
    assert "STALE" not in (out / "report.html").read_text()
    mark_report_stale(out)
    assert "STALE: a new run of this study started" in (out / "report.html").read_text()
    assert (out / "report.md").read_text().startswith("> **STALE**")
    # two earlier --fresh left their sets; the next --fresh keeps only its own
    discarded = out / "runs" / ".discarded"
    for stamp in ("20260101-000000-1", "20260102-000000-2"):
        (discarded / f"response_surface-{stamp}").mkdir(parents=True)
    run_study(study, progress="quiet", fresh=True)
    assert "STALE" not in (out / "report.html").read_text()    # the new report
    sets = {p.name.split("-", 1)[1] for p in discarded.iterdir()}
    assert len(sets) == 1 and not sets & {"20260101-000000-1", "20260102-000000-2"}
    assert {p.name.split("-", 1)[0] for p in discarded.iterdir()} == {"response_surface",
                                                                     "verification"}
    # the copied study ran once before; run afresh, its ledger of seconds starts again
    assert json.loads((out / "summary.json").read_text())["invocations"] == 1


def test_runs_of_different_builds_are_said_to_be_mixed(drop_done, tmp_path):
    import h5py

    study = _copy_of(drop_done, tmp_path)
    with ResultStore(tmp_path / "out", mode="r") as store:
        first = sorted(store.completed("response_surface").values())[0]
    with h5py.File(first, "a") as f:            # as if made by another kernel build
        v = json.loads(f.attrs["versions"])
        v["dem_kernels"] = "0123456789ab"
        f.attrs["versions"] = json.dumps(v)
    out = run_study(study, progress="quiet")
    assert any("different builds" in w and "dem_kernels" in w for w in out.warnings)
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert isinstance(summ["build"], list) and len(summ["build"]) == 2


def test_a_cold_kernel_cache_is_announced(tmp_path, warm, monkeypatch):
    import io

    import numba

    from calibrate.pipeline import COMPILE_NOTE, _say_if_compiling
    from calibrate.progress import Progress

    study = load_study(_drop_study(tmp_path))
    buf = io.StringIO()
    assert _say_if_compiling(study, Progress("bar", buf)) is False    # warm: nothing said
    assert buf.getvalue() == ""
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "empty"))
    assert _say_if_compiling(study, Progress("bar", buf)) is True
    assert COMPILE_NOTE in buf.getvalue() and "minutes" in buf.getvalue()


def _chromium():
    import shutil
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


@pytest.mark.skipif(_chromium() is None, reason="needs Chromium (Debian package chromium)")
def test_the_report_opens_with_the_verdict_on_its_first_screen(drop_done):
    import re

    h = drop_done / "out" / "report.html"
    dom = subprocess.run([_chromium(), "--headless", "--no-sandbox", "--disable-gpu",
                          "--window-size=1280,800", "--virtual-time-budget=5000", "--dump-dom",
                          h.resolve().as_uri()], capture_output=True, text=True, timeout=120).stdout
    bottom = re.search(r'data-verdict-tables-bottom="(\d+)"', dom)
    height = re.search(r'data-viewport-height="(\d+)"', dom)
    assert bottom and height, dom[-2000:]
    # the verdict, the chosen point and the response rows all above the fold
    assert 0 < int(bottom.group(1)) <= int(height.group(1))
    first = dom[:dom.index("<ol>")]
    assert "Calibrated and verified" in first and "Chosen parameters" in first
    assert "restitution" in first and "TOST p" in first


ADAPTIVE = ROOT / "studies" / "drop_restitution_adaptive.yaml"


def _adaptive_drop_study(tmp_path, **changes):
    """The shipped adaptive drop study, writing into tmp_path/out, 1 worker, 10 runs at most."""
    doc = yaml.safe_load(ADAPTIVE.read_text())
    doc["output"] = str(tmp_path / "out")
    doc["runner"] = {"workers": 1}
    doc["stages"]["adaptive"]["max_runs"] = 10
    doc.update(changes)
    path = tmp_path / "a.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return load_study(path)


def test_the_adaptive_stage_verifies_resumes_and_reports(tmp_path, warm):
    study = _adaptive_drop_study(tmp_path)
    out = run_study(study, progress="quiet")
    res = out.adaptive
    assert 6 <= res.n_runs <= 10 and (res.history["round"] == 0).sum() == 6
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summ["verified"] is True and summ["runs"]["adaptive"] == res.n_runs
    assert summ["chosen"]["e_sw"]["value"] == pytest.approx(res.chosen["e_sw"])
    assert abs(summ["verification"][0]["dem_mean"] - 0.46) < 0.46 * 0.03
    html = (tmp_path / "out" / "report.html").read_text()
    assert ">Adaptive design (Gaussian processes choose the runs)</h2>" in html
    assert "Convergence" in html and "runs by round" in html
    # the same command again: nothing is re-run, the same sequence and point
    with ResultStore(tmp_path / "out", mode="r") as store:
        files = sorted(p.name for p in store.completed("adaptive").values())
    again = run_study(study, progress="quiet")
    assert again.adaptive.chosen == res.chosen
    with ResultStore(tmp_path / "out", mode="r") as store:
        assert sorted(p.name for p in store.completed("adaptive").values()) == files
    # a run lost (as if the study was killed while it ran): only that run is made again
    with ResultStore(tmp_path / "out", mode="r") as store:
        last = max(store.completed("adaptive").values(), key=lambda p: p.name)
        runs = store.runs("adaptive")
    lost = [r for r in runs if r.path == last][0]
    last.unlink()
    resumed = run_study(study, progress="quiet")
    pd.testing.assert_frame_equal(resumed.adaptive.history, res.history)
    assert resumed.failures["adaptive"] == []
    with ResultStore(tmp_path / "out", mode="r") as store:
        back = store.read("adaptive", lost.key, arrays=False)
    assert back.responses == lost.responses and back.finished > lost.finished


def test_the_adaptive_stage_ends_its_runs_early_when_the_target_is_out_of_reach(tmp_path, warm):
    """A lab restitution of 0.80, above what e_sw gives: after the first round the models'
    bands exclude it everywhere, so the stage ends (8 runs of at most 10) and the study stops
    before verification, saying why."""
    study = _adaptive_drop_study(
        tmp_path, measurements={"restitution": {"mean": 0.80, "sd": 0.02, "n": 10}})
    out = run_study(study, progress="quiet")
    assert out.adaptive.stopped == "unreachable" and out.adaptive.n_runs == 8
    assert out.stopped and out.verification is None
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summ["reachable"]["all"] is False and "stopped before verification" in summ["verdict"]
    assert "out of reach: at no point of the box" in (tmp_path / "out" / "report.html").read_text()


def test_the_adaptive_stage_goes_on_past_a_failed_run(tmp_path, warm):
    """A run the store holds as failed (as a seed box whose funnel arched) is left out of the
    models; the sequence goes on and the report's table says which run failed."""
    import numpy as np

    from calibrate.store import RunOutcome
    from calibrate.study import RunSpec

    study = _adaptive_drop_study(tmp_path)
    first = run_study(study, progress="quiet")
    with ResultStore(tmp_path / "out") as store:
        run0 = [r for r in store.runs("adaptive") if r.row == 0][0]
        spec = RunSpec("adaptive", run0.row, run0.replicate, run0.seed, run0.params,
                       run0.factors, run0.key, tuple(study.responses))
        store.write(spec, RunOutcome(key=run0.key, status="failed",
                                     reason="funnel arched (written by the test)",
                                     responses=dict(run0.responses)))
        store.discard_stage("verification")      # its point was chosen with run 1 as data
    out = run_study(study, progress="quiet")
    H = out.adaptive.history
    assert H.loc[0, "status"] == "failed" and np.isnan(H.loc[0, "restitution"])
    assert (H["status"].iloc[1:] == "ok").all() and len(H) <= 10
    assert H.loc[0, "e_sw"] == pytest.approx(first.adaptive.history.loc[0, "e_sw"])
    assert [k for k, _ in out.failures["adaptive"]] == [run0.key]
    assert out.stopped is None and out.verification       # it went on to verify
    html = (tmp_path / "out" / "report.html").read_text()
    assert "funnel arched (written by the test)" in html   # the failed-runs table


def test_extend_walks_to_an_unreachable_target_and_verifies_there(tmp_path, warm):
    # restitution 0.80 lies beyond e_sw 0.35..0.60; the study lets the extension reach 0.95
    path = _drop_study(tmp_path, measurements={"restitution": {"mean": 0.80, "sd": 0.02, "n": 10}})
    doc = yaml.safe_load(path.read_text())
    doc["stages"]["optimization"]["on_unreachable"] = "extend"
    doc["stages"]["optimization"]["extend"] = {"limits": {"e_sw": [0.3, 0.95]}, "steps": 4}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    out = run_study(load_study(path), progress="quiet")
    first = out.reachability["response_surface_first"]
    assert first.flags["restitution"] is False
    assert out.reachability["response_surface"].flags == {"restitution": True, "all": True}
    assert len(out.tables["extend_path"]) >= 2 and len(out.tables["response_surface"]) == 4 + 4 + 3
    assert out.tables["response_surface"]["e_sw"].max() > 0.7
    assert out.stopped is None and out.verification[0].passed
    assert out.verification[0].table.loc["restitution", "mean"] == pytest.approx(0.80, rel=0.03)
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summ["verified"] is True and summ["runs"]["extend_path"] == len(out.tables["extend_path"])
    assert summ["chosen"]["e_sw"]["value"] > 0.7
    html = (tmp_path / "out" / "report.html").read_text()
    assert ">Extension path (toward the targets)</h2>" in html
    assert ">Response surface before the extension</h2>" in html
    # limits that do not reach far enough: extended once, still out of reach, stopped
    doc["output"] = str(tmp_path / "out2")
    doc["stages"]["optimization"]["extend"] = {"limits": {"e_sw": [0.3, 0.7]}}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    out = run_study(load_study(path), progress="quiet")
    assert out.stopped and out.verification is None
    assert out.reachability["response_surface"].flags["restitution"] is False
