"""The runner: local worker processes and a real Dask cluster give the same stored results
as running in this process; failed runs are recorded and left out; a worker killed mid-run
is survived; a runner SIGKILLed mid-stage resumes without repeating or losing a run.

Every run is the cheap free-drop test.  The Numba kernel is compiled (or loaded) once in this
process first, so that worker processes only load it from the on-disk cache.  "Slow" runs
use a 1e-4 Rayleigh-fraction contact step (about 0.3 s each): long enough to kill a process
while it is running one.
"""
import dataclasses
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from calibrate.progress import Progress
from calibrate.runner import Runner, check_responses, execute_run
from calibrate.store import ResultStore
from calibrate.study import expand_runs, load_study, run_key, stage_design

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "studies" / "drop_restitution.yaml"
SLOW_FRACTION = 1e-4


def write_study(path: Path, **changes) -> Path:
    doc = yaml.safe_load(EXAMPLE.read_text())
    for k, v in changes.items():
        doc[k] = v
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def warm():
    """Compile or load the drop test's kernel here, before any worker starts."""
    from dem.labtests.drop import DropTest

    DropTest().run({}, seed=0)


@pytest.fixture(scope="module")
def study(warm):
    return load_study(EXAMPLE)


@pytest.fixture(scope="module")
def specs(study):
    return expand_runs(study, "response_surface", stage_design(study, "response_surface"))


@pytest.fixture(scope="module")
def slow_study(tmp_path_factory, warm):
    return load_study(write_study(tmp_path_factory.mktemp("slow") / "slow.yaml",
                                  fidelity={"time_step_fraction": SLOW_FRACTION}))


@pytest.fixture(scope="module")
def slow_specs(slow_study):
    return expand_runs(slow_study, "response_surface", stage_design(slow_study, "response_surface"))


@pytest.fixture(scope="module")
def local():
    with Runner(workers=2) as r:
        yield r


@pytest.fixture(scope="module")
def local_store(tmp_path_factory, local, study, specs):
    """The example's response surface run on two local worker processes."""
    out = tmp_path_factory.mktemp("local")
    with ResultStore(out) as store:
        res = local.run(specs, study.labtest_ref(), store, master_seed=study.seed)
    assert res.ran == len(specs) == 13 and res.ok == 13 and res.failed == 0
    return out


@pytest.fixture(scope="module")
def slow_reference(tmp_path_factory, local, slow_study, slow_specs):
    """key -> responses of the slow runs, uninterrupted."""
    with ResultStore(tmp_path_factory.mktemp("slowref")) as store:
        res = local.run(slow_specs, slow_study.labtest_ref(), store, master_seed=slow_study.seed)
        table = res.table()
    assert res.ok == len(slow_specs)
    return dict(zip(table["key"], table["restitution"]))


def responses(outdir) -> dict:
    df = ResultStore(outdir, mode="r").table()
    return {k: (s, r, st) for k, s, r, st in zip(df["key"], df["seed"], df["restitution"], df["status"])}


class KillOnFirstResult(Progress):
    """A progress reporter that, when the first run has been stored, SIGKILLs one worker (the
    others are busy with the next runs)."""

    def __init__(self, runner):
        super().__init__("quiet")
        self.runner = runner
        self.killed = None

    def run_done(self, spec, outcome):
        super().run_done(spec, outcome)
        if self.killed is None:
            pids = self.runner.worker_pids()
            assert pids
            self.killed = pids[0]
            os.kill(self.killed, signal.SIGKILL)


# ------------------------------------------------------------------------------ local processes


def test_local_processes_match_this_process(local_store, study, specs):
    got = responses(local_store)
    ref = study.labtest_ref()
    for s in specs[:3] + specs[-2:]:
        here = execute_run(ref, s, threads=1)
        assert got[s.key] == (s.seed, here.responses["restitution"], "ok")
    store = ResultStore(local_store, mode="r")
    run = store.read("response_surface", specs[0].key)
    assert run.worker.split(":")[1] != str(os.getpid())        # it ran in a worker process
    assert run.snapshot["positions"].shape == (1, 3)


def test_resume_skips_stored_runs(local_store, local, study, specs):
    before = {p.name: p.stat().st_mtime_ns for p in (local_store / "runs" / "response_surface").glob("*.h5")}
    with ResultStore(local_store) as store:
        res = local.run(specs, study.labtest_ref(), store, master_seed=study.seed)
    assert (res.ran, res.skipped, res.ok) == (0, 13, 13)
    after = {p.name: p.stat().st_mtime_ns for p in (local_store / "runs" / "response_surface").glob("*.h5")}
    assert after == before


class Terminal:
    """A text stream that says it is a terminal (the bar is drawn only on one)."""

    def __init__(self):
        self.text = ""

    def write(self, s):
        self.text += s

    def flush(self):
        pass

    def isatty(self):
        return True


def test_progress_bar_and_run_lines(tmp_path, local, study, specs):
    tty = Terminal()
    with ResultStore(tmp_path / "out") as store:
        local.run(specs[:4], study.labtest_ref(), store, master_seed=study.seed,
                  progress=Progress("bar", stream=tty))
        store.discard_stage("response_surface")
    t = tty.text
    assert "\r\x1b[2K" in t                                        # redrawn in place
    assert "response_surface [" in t and "0/4 done, 0 failed, 0 stored before, ETA ?" in t
    assert "4/4 done, 0 failed, 0 stored before, ETA 0:00" in t
    for row in (1, 2, 3, 4):
        assert f"response_surface row {row} rep 1 ok restitution=" in t
    last = t.split("\n")[-2]                                      # the bar is cleared first
    assert re.search(r"\r\x1b\[2Kresponse_surface: 4 ok, 0 failed \(4 run now, 0 stored before\) "
                     r"in \d:\d\d$", last)
    quiet = Terminal()
    with ResultStore(tmp_path / "out2") as store:
        local.run(specs[:2], study.labtest_ref(), store, master_seed=study.seed,
                  progress=Progress("quiet", stream=quiet))
    assert quiet.text.count("\n") == 1 and quiet.text.startswith("response_surface: 2 ok")


def test_response_checks():
    assert check_responses({"a": 1.0, "b": 2}, ("a",)) is None
    assert "missing" in check_responses({"b": 1.0}, ("a",))
    assert "nan" in check_responses({"a": float("nan")}, ("a",))
    assert "inf" in check_responses({"a": 1.0, "b": math.inf}, ("a",))
    # NaN is "not defined in this run", allowed in a response the study does not use
    assert check_responses({"a": 1.0, "b": math.nan}, ("a",)) is None
    assert "not a number" in check_responses({"a": "x"}, ("a",))
    assert "not a mapping" in check_responses(None, ("a",))


@dataclasses.dataclass(frozen=True)
class _FailingRef:
    """A lab-test recipe whose test ends its runs but says they are not data (as the seed
    box does when its funnel arched)."""

    def build(self):
        from dem.labtests.base import LabResult

        class Arched:
            def run(self, params, seed):
                return LabResult(responses={"restitution": 0.5}, info={"seeds_in_funnel": 151.0},
                                 failure="seed_box: 151 seeds held in the funnel at the end")
        return Arched()


def test_a_run_its_lab_test_calls_failed_is_recorded_as_failed(specs):
    out = execute_run(_FailingRef(), specs[0], threads=1)
    assert out.status == "failed" and out.reason == "seed_box: 151 seeds held in the funnel at the end"
    # what it measured stays with the record, to look at
    assert out.responses == {"restitution": 0.5} and out.info == {"seeds_in_funnel": 151.0}


def test_a_fit_short_of_runs_says_which_failed():
    from types import SimpleNamespace

    from calibrate.errors import UserError
    from calibrate.stages.running import StageContext

    out = SimpleNamespace(failures={"screening": [("k1", "seed_box: 151 seeds held"),
                                                  ("k2", "seed_box: 428 seeds held")],
                                    "response_surface": []})
    ctx = StageContext(None, out, None, None, None, None)

    def short():
        raise UserError("screening: 8 runs at 8 distinct points, but the linear model has 9 "
                        "coefficients")
    with pytest.raises(UserError, match=r"9 coefficients \(2 of stage screening's runs failed "
                                        r"and are left out; the first: seed_box: 151 seeds held\)"):
        ctx.fit_or_say_failures("screening", short)
    with pytest.raises(UserError, match=r"coefficients$"):
        ctx.fit_or_say_failures("response_surface", short)
    assert ctx.fit_or_say_failures("screening", lambda: 3) == 3


def test_failed_runs_are_recorded_and_left_out(tmp_path, local, warm):
    """Rows of a design whose seed density makes the contact step too coarse fail (the
    contact is under-resolved, or the integration creates energy); a run
    with a restitution above 1 makes the lab test raise.  Both are stored as failed with
    their reasons, the stage goes on, and the table for fits leaves them out."""
    f = write_study(tmp_path / "div.yaml",
                    parameters=[{"name": "e_sw", "maps_to": "restitution_seed_wall", "low": 0.4, "high": 0.5},
                                {"name": "rho", "maps_to": "seed_density", "unit": "kg/m^3",
                                 "low": 1000, "high": 1.0e6}],
                    fidelity={"time_step_fraction": 0.2})
    doc = yaml.safe_load(f.read_text())
    doc["stages"]["response_surface"] = {"design": "ccd", "factors": ["e_sw", "rho"], "alpha": "face",
                                         "center": 1}
    f.write_text(yaml.safe_dump(doc))
    s = load_study(f)
    specs = expand_runs(s, "response_surface", stage_design(s, "response_surface"))
    bad = dataclasses.replace(specs[0], params={**specs[0].params, "restitution_seed_wall": 1.5})
    bad = dataclasses.replace(bad, key=run_key(bad.stage, bad.params, bad.replicate, bad.seed))
    specs = specs + [bad]
    with ResultStore(tmp_path / "out") as store:
        res = local.run(specs, s.labtest_ref(), store, master_seed=s.seed)
    table = res.table()
    assert len(table) == len(specs) and not res.stopped
    rho = table["rho"]
    diverged = table[table["reason"].str.startswith("diverged")]
    # the dense rows (rho 5e5 and 1e6 kg/m^3): 7 steps across the contact, not the 13 at 1000
    assert set(diverged["key"]) == set(table.loc[rho > 4e5, "key"]) and len(diverged) == 6
    assert (table.loc[(rho < 2000) & (table["key"] != bad.key), "status"] == "ok").all()
    raised = table[table["key"] == bad.key].iloc[0]
    assert raised["status"] == "failed" and raised["reason"].startswith("DemInputError")
    assert "restitution" in raised["reason"]
    ok = res.ok_table()
    assert len(ok) == len(specs) - len(diverged) - 1 and (ok["status"] == "ok").all()
    assert ok["restitution"].notna().all()
    assert sorted(k for k, _ in res.failures()) == sorted(list(diverged["key"]) + [bad.key])

    # on_failure = stop: the stage ends at the first failure, what ran is kept
    with ResultStore(tmp_path / "stop") as store:
        first_bad = next(i for i, sp in enumerate(specs) if sp.params["seed_density"] > 4e5)
        order = [specs[first_bad]] + [sp for i, sp in enumerate(specs) if i != first_bad]
        res = local.run(order, s.labtest_ref(), store, master_seed=s.seed, on_failure="stop")
    assert res.stopped and "failed: diverged" in res.stop_reason
    assert res.missing > 0 and res.ran == len(res.table())


def test_worker_killed_mid_run_is_retried(tmp_path, slow_study, slow_specs, slow_reference):
    with Runner(workers=2, retries=2) as runner, ResultStore(tmp_path / "out") as store:
        killer = KillOnFirstResult(runner)
        res = runner.run(slow_specs, slow_study.labtest_ref(), store, master_seed=slow_study.seed,
                         progress=killer)
        table = res.table()
        pids_after = runner.worker_pids()
    assert killer.killed is not None and killer.killed not in pids_after    # a new pool
    assert res.ok == len(slow_specs) and res.failed == 0
    assert (table["attempts"] > 1).any()                         # the lost runs ran again
    assert dict(zip(table["key"], table["restitution"])) == slow_reference


# ------------------------------------------------------------------------------ Dask


@pytest.fixture(scope="module")
def cluster(warm):
    """A real Dask cluster: scheduler and two worker processes (each under a nanny) on the
    loopback interface."""
    from dask.distributed import LocalCluster

    c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                     dashboard_address=None, silence_logs=50)
    yield c
    c.close()


def test_dask_gives_the_same_results_as_local_processes(tmp_path, cluster, study, specs, local_store):
    assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
    with Runner(scheduler=cluster.scheduler_address) as runner, ResultStore(tmp_path / "out") as store:
        pids = runner.worker_pids()
        res = runner.run(specs, study.labtest_ref(), store, master_seed=study.seed)
    assert res.ok == len(specs)
    assert os.getpid() not in pids and len(pids) == 2
    assert responses(tmp_path / "out") == responses(local_store)
    workers = set(res.table()["worker"].str.split(":").str[1].astype(int))
    assert workers <= set(pids)                                  # computed on the cluster


def test_dask_survives_a_killed_worker(tmp_path, cluster, slow_study, slow_specs, slow_reference):
    with Runner(scheduler=cluster.scheduler_address, retries=1) as runner, \
            ResultStore(tmp_path / "out") as store:
        killer = KillOnFirstResult(runner)
        res = runner.run(slow_specs, slow_study.labtest_ref(), store, master_seed=slow_study.seed,
                         progress=killer)
        table = res.table()
        deadline = time.time() + 60
        while len(runner.worker_pids()) < 2 and time.time() < deadline:   # the nanny restarts it
            time.sleep(0.2)
        pids_after = runner.worker_pids()
    assert killer.killed is not None and killer.killed not in pids_after
    assert res.ok == len(slow_specs) and res.failed == 0
    assert dict(zip(table["key"], table["restitution"])) == slow_reference


# ------------------------------------------------------------------------------ SIGKILL of the runner


def _start(study_file, out):
    return subprocess.Popen(
        [sys.executable, "-m", "calibrate.cli", "run", str(study_file), "--stage",
         "response_surface", "--out", str(out), "--workers", "2", "--progress", "json"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _children(pid):
    import psutil

    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def test_sigkill_mid_stage_then_resume(tmp_path, slow_study, slow_specs, slow_reference):
    import psutil

    out = tmp_path / "out"
    p = _start(slow_study.path, out)
    kids = []
    try:
        events = []
        for line in p.stdout:
            ev = json.loads(line)
            events.append(ev)
            kids = _children(p.pid) or kids
            if sum(e["event"] == "run" for e in events) >= 3:
                break
        assert events[0] == {"event": "stage_start", "stage": "response_surface", "total": 13,
                             "stored": 0, "to_run": 13}
        kids = _children(p.pid) or kids
        os.kill(p.pid, signal.SIGKILL)                            # mid-stage: runs in flight
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    # orphaned workers notice that their parent is gone and exit
    gone, alive = psutil.wait_procs(kids, timeout=30)
    for k in alive:                                               # (not expected; never leak)
        k.kill()
    assert not alive
    folder = out / "runs" / "response_surface"
    stored = {f.name: (f.stat().st_ino, f.stat().st_mtime_ns) for f in folder.glob("*.h5")}
    assert 3 <= len(stored) < 13

    # the store opens cleanly, and the interrupted runs are not in it
    with ResultStore(out) as store:
        assert len(store.completed("response_surface")) == len(stored)
        for run in store.runs("response_surface"):
            assert run.ok and slow_reference[run.key] == run.responses["restitution"]

    # run it again: only the missing runs run, none twice, none lost
    p = _start(slow_study.path, out)
    outs, errs = p.communicate(timeout=300)
    assert p.returncode == 0, errs
    events = [json.loads(line) for line in outs.splitlines()]
    assert events[0]["stored"] == len(stored) and events[0]["to_run"] == 13 - len(stored)
    ran = [e["key"] for e in events if e["event"] == "run"]
    assert len(ran) == len(set(ran)) == 13 - len(stored)
    after = {f.name: (f.stat().st_ino, f.stat().st_mtime_ns) for f in folder.glob("*.h5")}
    assert {k: after[k] for k in stored} == stored                # stored runs untouched
    assert not [f for f in folder.iterdir() if ".tmp-" in f.name]
    table = ResultStore(out, mode="r").table()
    assert len(table) == 13 and (table["status"] == "ok").all()
    assert dict(zip(table["key"], table["restitution"])) == slow_reference
    assert set(table["seed"]) == {s.seed for s in slow_specs}


def test_a_worker_that_sets_its_threads_first_still_runs_on_openmp():
    """A worker process sets its thread count before it imports dem; Numba picks its threading
    layer once, when it first starts threads, so the runner must let dem set the layer's
    priority first (OpenMP; on TBB a two-thread run of a small lab test took ten times as
    long).  In a fresh process, as a worker is."""
    code = (
        "import importlib, sys\n"
        "import calibrate.runner as r\n"
        "r._set_threads(2)\n"
        "import numba\n"
        "try:\n"
        "    importlib.import_module('numba.np.ufunc.omppool')\n"
        "except ImportError:\n"
        "    print('no OpenMP layer here'); sys.exit(0)\n"
        "print(numba.threading_layer())\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_THREADING_LAYER"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    last = out.stdout.strip().splitlines()[-1]
    if last == "no OpenMP layer here":
        pytest.skip(last)
    assert last == "omp"
