"""The HDF5 results store: round trip, atomic writes (a writer SIGKILLed mid-write), the write
lock, resume checks against an edited study, and ``calibrate export``."""
import csv
import dataclasses
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from calibrate.cli import main as cli_main
from calibrate.errors import UserError
from calibrate.runner import execute_run
from calibrate.store import ResultStore, RunOutcome, StoreMismatch
from calibrate.study import expand_runs, load_study, plan_document, stage_design

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "studies" / "drop_restitution.yaml"


@pytest.fixture(scope="module")
def study():
    return load_study(EXAMPLE)


@pytest.fixture(scope="module")
def specs(study):
    return expand_runs(study, "response_surface", stage_design(study, "response_surface"))


@pytest.fixture(scope="module")
def outcomes(study, specs):
    """Real drop-test runs of the first four design points (in this process)."""
    ref = study.labtest_ref()
    return [execute_run(ref, s, threads=1) for s in specs[:4]]


def plan(study, specs):
    return plan_document(specs, study.labtest_ref(), study.seed)


def test_round_trip(tmp_path, study, specs, outcomes):
    with ResultStore(tmp_path / "out") as store:
        store.begin_stage("response_surface", plan(study, specs))
        for s, o in zip(specs[:4], outcomes):
            store.write(s, o)
        failed = RunOutcome(key=specs[4].key, status="failed", reason="diverged: test reason",
                            started=1.0, finished=2.0, worker="h:1")
        store.write(specs[4], failed)
    ro = ResultStore(tmp_path / "out", mode="r")
    assert set(ro.completed("response_surface")) == {s.key for s in specs[:5]}
    back = ro.read("response_surface", specs[1].key)
    o = outcomes[1]
    assert back.ok and back.responses == o.responses
    assert back.params == specs[1].params and back.factors == specs[1].factors
    assert (back.row, back.replicate, back.seed) == (1, 0, specs[1].seed)
    np.testing.assert_array_equal(back.snapshot["positions"], o.snapshot["positions"])
    assert back.info["steps"] == o.info["steps"]
    assert back.versions["seedcal"] and back.versions["dem_kernels"]
    bad = ro.read("response_surface", specs[4].key, arrays=False)
    assert (bad.status, bad.reason) == ("failed", "diverged: test reason")
    df = ro.table()
    assert list(df["row"]) == [1, 2, 3, 4, 5] and list(df["status"]) == ["ok"] * 4 + ["failed"]
    assert math.isnan(df["restitution"].iloc[4])              # failed: no response in fits
    assert df["si_seed_shear_modulus"].iloc[0] == pytest.approx(13.2e6)
    assert df["e_sw"].iloc[1] == specs[1].factors["e_sw"]


def test_images_and_curves_round_trip(tmp_path, study, specs):
    png = b"\x89PNG\r\n\x1a\n" + bytes(range(256))
    o = RunOutcome(key=specs[0].key, status="ok", responses={"restitution": 0.4},
                   images={"pile": png}, curves={"force": np.arange(6.0).reshape(3, 2)},
                   snapshot={"positions": np.random.default_rng(0).random((5000, 3))})
    with ResultStore(tmp_path) as store:
        store.write(specs[0], o)
        r = store.read("response_surface", specs[0].key)
    assert r.images["pile"] == png
    np.testing.assert_array_equal(r.curves["force"], o.curves["force"])
    np.testing.assert_array_equal(r.snapshot["positions"], o.snapshot["positions"])


WRITER = textwrap.dedent("""
    import sys, numpy as np
    from calibrate.store import ResultStore, RunOutcome
    from calibrate.study import load_study, stage_design, expand_runs
    s = load_study(sys.argv[2])
    specs = expand_runs(s, "response_surface", stage_design(s, "response_surface"))
    store = ResultStore(sys.argv[1])
    store.write(specs[0], RunOutcome(key=specs[0].key, status="ok", responses={"restitution": 0.5}))
    print("first stored", flush=True)
    big = np.random.default_rng(1).random((12_000_000, 3))     # gzip makes this slow to write
    store.write(specs[1], RunOutcome(key=specs[1].key, status="ok", responses={"restitution": 0.6},
                                     snapshot={"positions": big}))
    print("second stored", flush=True)
""")


def test_sigkill_during_a_write_leaves_the_store_intact(tmp_path, specs):
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-c", WRITER, str(out), str(EXAMPLE)],
                         stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert p.stdout.readline().strip() == "first stored"
        folder = out / "runs" / "response_surface"
        t0 = time.time()
        while not any(f.name.startswith(".") and ".tmp-" in f.name for f in folder.iterdir()):
            assert time.time() - t0 < 60 and p.poll() is None, "the second write never started"
            time.sleep(0.01)
        time.sleep(0.2)                                         # well inside the HDF5 write
        assert p.poll() is None
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    names = [f.name for f in folder.iterdir()]
    assert any(".tmp-" in n for n in names)                     # the half-written file ...
    assert sum(n.endswith(".h5") for n in names) == 1           # ... never got a run's name
    # the kill released the lock; a new writer opens cleanly and sweeps the leftover
    with ResultStore(out) as store:
        assert list(store.completed("response_surface")) == [specs[0].key]
        assert store.read("response_surface", specs[0].key).responses == {"restitution": 0.5}
        assert not [f for f in folder.iterdir() if ".tmp-" in f.name]


def test_one_writer_at_a_time(tmp_path):
    a = ResultStore(tmp_path)
    with pytest.raises(UserError, match=rf"another process \(pid {os.getpid()}\) is writing"):
        ResultStore(tmp_path)
    ResultStore(tmp_path, mode="r")                             # readers are welcome
    a.close()
    ResultStore(tmp_path).close()
    with pytest.raises(UserError, match="not a results store"):
        ResultStore(tmp_path / "nothing", mode="r")


def test_resume_and_edited_study(tmp_path, study, specs, outcomes):
    out = tmp_path / "out"
    with ResultStore(out) as store:
        assert store.begin_stage("response_surface", plan(study, specs)) == {}
        for s, o in zip(specs[:3], outcomes):
            store.write(s, o)
    with ResultStore(out) as store:
        # the same plan: the three stored runs are found
        done = store.begin_stage("response_surface", plan(study, specs))
        assert set(done) == {s.key for s in specs[:3]}
        # a grown plan (a second replicate per point) keeps them
        more = expand_runs(study, "response_surface", stage_design(study, "response_surface"), replicates=2)
        assert set(store.begin_stage("response_surface", plan(study, more))) == set(done)
        # a changed parameter value: the stored rows are named with what changed
        edited = [dataclasses.replace(s, params={**s.params, "rolling_friction_seed_wall": 0.2},
                                      key="0" * 15 + str(i % 10)) for i, s in enumerate(specs)]
        with pytest.raises(StoreMismatch, match=r"row 1 replicate 1: params.rolling_friction_seed_wall: "
                                                r"0.21 -> 0.2"):
            store.begin_stage("response_surface", plan(study, edited))
        # a changed lab-test setting
        ref = study.labtest_ref()
        other = type(ref).of("drop", {**ref.settings, "drop_height_mm": 140}, ref.context)
        with pytest.raises(StoreMismatch, match=r"lab test settings.drop_height_mm: 150 -> 140"):
            store.begin_stage("response_surface", plan_document(specs, other, study.seed))
        with pytest.raises(StoreMismatch, match="master seed: 20240501 -> 7"):
            store.begin_stage("response_surface", plan_document(specs, ref, 7))
        # discarding the stage lets the edited study start afresh; the old runs are kept aside
        moved = store.discard_stage("response_surface")
        assert len(list(moved.glob("*.h5"))) == 3
        assert store.begin_stage("response_surface", plan(study, edited)) == {}


def test_a_changed_default_of_the_lab_test_is_not_mixed_with_stored_runs(tmp_path, study, specs,
                                                                        outcomes, monkeypatch):
    """A default the study does not give (the drop's spin_sd), changed in the code after the
    runs were stored: the plan's resolved settings catch it, and the message says how to keep
    the runs; a plan recorded without resolved settings (an older store) still resumes."""
    from dem.labtests.drop import DropTest

    out = tmp_path / "out"
    with ResultStore(out) as store:
        store.begin_stage("response_surface", plan(study, specs))
        for s, o in zip(specs[:2], outcomes):
            store.write(s, o)
    assert plan(study, specs)["labtest"]["effective_settings"]["spin_sd"] == 5.0
    assert "threads" not in plan(study, specs)["labtest"]["effective_settings"]
    monkeypatch.setitem(DropTest.SETTINGS, "spin_sd", DropTest.SETTINGS["spin_sd"].but(default=2.0))
    with ResultStore(out) as store:
        with pytest.raises(StoreMismatch, match=r"lab test effective_settings.spin_sd: 5.0 -> 2.0; "
                                                r"\(a setting the study does not give, whose "
                                                r"default in the lab test changed"):
            store.begin_stage("response_surface", plan(study, specs))
    # the older plan format: no resolved settings recorded, nothing to compare them with
    old = plan(study, specs)
    del old["labtest"]["effective_settings"]
    old_store = tmp_path / "old"
    with ResultStore(old_store) as store:
        store.begin_stage("response_surface", old)
        store.write(specs[0], outcomes[0])
    with ResultStore(old_store) as store:
        assert set(store.begin_stage("response_surface", plan(study, specs))) == {specs[0].key}


def test_export_command(tmp_path, study, specs, outcomes, capsys):
    out = tmp_path / "out"
    with ResultStore(out) as store:
        store.begin_stage("response_surface", plan(study, specs))
        for s, o in zip(specs[:4], outcomes):
            store.write(s, o)
    assert cli_main(["export", str(out)]) == 0
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert len(rows) == 4
    assert rows[2]["key"] == specs[2].key and rows[2]["status"] == "ok"
    assert float(rows[2]["restitution"]) == outcomes[2].responses["restitution"]
    assert float(rows[2]["e_sw"]) == specs[2].factors["e_sw"]
    assert float(rows[2]["si_restitution_seed_wall"]) == specs[2].params["restitution_seed_wall"]
    assert int(rows[2]["seed"]) == specs[2].seed
    capsys.readouterr()
    assert cli_main(["export", str(out), "--csv", "-", "--stage", "response_surface"]) == 0
    assert capsys.readouterr().out.count("\n") == 5
    assert cli_main(["export", str(out), "--stage", "screening"]) == 2
    assert "no stage 'screening' in the store; stages: response_surface" in capsys.readouterr().err
    assert cli_main(["export", str(tmp_path / "empty")]) == 2
    assert "not a results store" in capsys.readouterr().err
