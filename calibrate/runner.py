"""Run a stage's lab-test runs in parallel, store each as it finishes, survive lost workers.

Two engines, one interface (:class:`Runner`):

- local worker processes (default; ``workers=N``): a ``concurrent.futures``
  ProcessPoolExecutor with the *spawn* start method (Numba's threading layers and fork do not
  mix).  A worker that dies (killed, out of memory, a crash in compiled code) breaks the pool:
  the runner starts a new pool and resubmits the runs that were not finished; the runs that
  were executing when it broke count an attempt, and a run that has lost its worker more than
  ``retries`` times is recorded as failed.
- a Dask distributed cluster (``scheduler="tcp://host:8786"``, or a ``client``): each run is
  one task (``Client.submit``, ``retries=``); Dask itself moves a task whose worker was lost
  to another worker, and gives up with ``KilledWorker`` after the scheduler's
  ``allowed-failures``; such a run is recorded as failed.

Either way the parent process is the only writer of the :class:`~calibrate.store.ResultStore`:
each result is written (atomically) the moment it arrives, so killing the parent loses only
the runs in flight, and running the stage again skips every stored run.

A run is *failed* (stored with its reason, left out of every fit) when the lab test raises
(the reason names the exception), when the DEM diverges (``FloatingPointError``: a
non-finite position, or energy created by a contact), or when a response the study uses is
missing, not a number, NaN or infinite.  ``on_failure="stop"`` stops the stage at the first
failure (runs already executing are finished and stored); ``"continue"`` goes on.

A local worker exits by itself when the runner process is gone (it watches its parent), so a
SIGKILL of the runner leaves no orphans.  Workers take ``threads_per_worker`` Numba threads
(default: the CPU cores divided by the local workers, 1 on Dask); OpenMP threads spin while
they wait, so more threads than cores slow everything down.

Command line (one stage whose design the study fixes)::

    calibrate run STUDY.yaml --stage STAGE [--workers N | --scheduler ADDR] [--out DIR]
        [--progress bar|quiet|json]
"""
from __future__ import annotations

import math
import os
import time
import uuid
from concurrent.futures import FIRST_COMPLETED, CancelledError, wait
from dataclasses import dataclass, field

from calibrate.errors import UserError
from calibrate.store import RunOutcome, software_versions, worker_label

__all__ = ["Runner", "StageResult", "execute_run", "check_responses", "run_stage", "main"]

_LABTEST_CACHE: dict = {}


# ======================================================================================
# what a worker does


def check_responses(responses, required) -> str | None:
    """Why a lab test's responses cannot be used (None if they can): a required response
    missing or not finite, or any response that is infinite or not a number.  NaN is
    allowed in a response the study does not use: a lab test reports "not defined in this
    run" that way (the crush test's failure force when the seed never fails)."""
    if not isinstance(responses, dict):
        return f"the lab test returned {type(responses).__name__} responses, not a mapping"
    for name in required:
        if name not in responses:
            return f"response {name!r} missing (the lab test gave {', '.join(map(str, responses)) or 'none'})"
    for name, value in responses.items():
        try:
            x = float(value)
        except (TypeError, ValueError, OverflowError):
            return f"response {name!r} = {value!r} is not a number"
        if not math.isfinite(x) and (name in required or not math.isnan(x)):
            return f"response {name!r} is {x!r} (not finite)"
    return None


def _labtest(ref):
    obj = _LABTEST_CACHE.get(ref)
    if obj is None:
        obj = ref.build()
        _LABTEST_CACHE[ref] = obj
    return obj


def _set_threads(threads):
    if threads:
        # dem first: it sets Numba's threading-layer priority (OpenMP), which Numba reads once,
        # when it first starts its threads, and set_num_threads starts them; otherwise a
        # worker runs on Numba's default, TBB where it is installed, whose start of each
        # parallel loop costs a many-loop step dearly on a few cores (docs/engine.md)
        import dem  # noqa: F401
        import numba

        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))


def execute_run(ref, spec, threads: int | None = None) -> RunOutcome:
    """Run one :class:`~calibrate.study.RunSpec` with the lab test ``ref`` describes (built
    once per process) and return its :class:`~calibrate.store.RunOutcome`; never raises
    for a problem of the run itself (that is a failed outcome)."""
    import numpy as np

    started = time.time()
    t0 = time.perf_counter()
    base = dict(key=spec.key, started=started, worker=worker_label())
    try:
        _set_threads(threads)
        versions = software_versions()
        test = _labtest(ref)
        result = test.run(dict(spec.params), int(spec.seed))
    except FloatingPointError as exc:
        return RunOutcome(status="failed", reason=f"diverged: {exc}", finished=time.time(),
                          wall_seconds=time.perf_counter() - t0, versions=_versions_or_empty(), **base)
    except Exception as exc:
        return RunOutcome(status="failed", reason=f"{type(exc).__name__}: {exc}",
                          finished=time.time(), wall_seconds=time.perf_counter() - t0,
                          versions=_versions_or_empty(), **base)
    wall = time.perf_counter() - t0
    responses = getattr(result, "responses", None)
    problem = (str(getattr(result, "failure", "") or "")
               or check_responses(responses, spec.responses))
    out = RunOutcome(status="ok" if problem is None else "failed", reason=problem or "",
                     finished=time.time(), wall_seconds=wall, versions=versions, **base)
    if isinstance(responses, dict):
        clean = {}
        for k, v in responses.items():
            try:
                clean[str(k)] = float(v)
            except (TypeError, ValueError, OverflowError):
                clean[str(k)] = str(v)
        out.responses = clean
    for attr in ("snapshot", "curves"):
        arrays = getattr(result, attr, None) or {}
        if isinstance(arrays, dict):
            setattr(out, attr, {str(k): np.asarray(v) for k, v in arrays.items()})
    images = getattr(result, "images", None) or {}
    if isinstance(images, dict):
        out.images = {str(k): bytes(v) for k, v in images.items()}
    info = getattr(result, "info", None) or {}
    if isinstance(info, dict):
        out.info = {str(k): (float(v) if isinstance(v, (int, float, np.number)) else str(v))
                    for k, v in info.items()}
    return out


def _versions_or_empty() -> dict:
    try:
        return software_versions()
    except Exception:
        return {}


def _worker_init(threads, parent_pid):
    _set_threads(threads)
    _watch_parent(parent_pid)


def _watch_parent(parent_pid: int, every: float = 0.5):
    """Exit this worker when the process that started it is gone (SIGKILL of the runner
    leaves no orphans computing runs nobody will store)."""
    import threading

    def watch():
        while True:
            time.sleep(every)
            if os.getppid() != parent_pid:
                os._exit(3)

    threading.Thread(target=watch, name="seedcal-parent-watch", daemon=True).start()


def _lost(spec, reason: str, attempts: int) -> RunOutcome:
    now = time.time()
    return RunOutcome(key=spec.key, status="failed", reason=reason, started=now, finished=now,
                      attempts=attempts, worker="")


# ======================================================================================
# the stage result


@dataclass
class StageResult:
    """How a stage went: the planned specs, the outcomes of the runs made now (key ->
    RunOutcome), how many were stored before, failed, and whether it stopped early."""

    stage: str
    specs: list
    store: object
    outcomes: dict = field(default_factory=dict)
    skipped: int = 0
    wall_seconds: float = 0.0
    stopped: bool = False
    stop_reason: str | None = None

    @property
    def ran(self) -> int:
        return len(self.outcomes)

    @property
    def failed(self) -> int:
        """Failed runs of the plan, stored now or before."""
        return int((self.table()["status"] != "ok").sum())

    @property
    def ok(self) -> int:
        return int((self.table()["status"] == "ok").sum())

    @property
    def missing(self) -> int:
        """Planned runs that have no stored result (a stage stopped early)."""
        return len(self.specs) - len(self.table())

    def table(self):
        """Stored rows of this stage's planned runs (see ResultStore.table), in plan order."""
        n = len(self.store.completed(self.stage))
        if getattr(self, "_cache", None) is not None and self._cache[0] == n:
            return self._cache[1].copy()
        df = self._table()
        self._cache = (n, df)
        return df.copy()

    def _table(self):
        df = self.store.table(self.stage)
        order = {s.key: i for i, s in enumerate(self.specs)}
        df = df[df["key"].isin(order)].copy()
        df["_order"] = df["key"].map(order)
        return df.sort_values("_order").drop(columns="_order").reset_index(drop=True)

    def ok_table(self):
        """Only the successful runs: what fits may use."""
        df = self.table()
        return df[df["status"] == "ok"].reset_index(drop=True)

    def failures(self) -> list[tuple[str, str]]:
        df = self.table()
        bad = df[df["status"] != "ok"]
        return list(zip(bad["key"], bad["reason"]))


# ======================================================================================
# the runner


class Runner:
    """Runs lists of run specs on local processes (``workers``) or a Dask cluster
    (``scheduler`` address or a ready ``client``).  Use as a context manager, or call
    :meth:`close`; one runner serves several stages (the pool or client is kept)."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None,
                 retries: int = 2, threads_per_worker: int | None = None, client=None):
        if workers is not None and (scheduler is not None or client is not None):
            raise UserError("runner: give workers (local processes) or a Dask scheduler, not both")
        if workers is not None and int(workers) < 1:
            raise UserError(f"runner: workers = {workers} must be >= 1")
        if int(retries) < 0:
            raise UserError(f"runner: retries = {retries} must be >= 0")
        self.scheduler = scheduler
        self.client = client
        self._own_client = False
        self.dask = scheduler is not None or client is not None
        self.workers = None if self.dask else int(workers or os.cpu_count() or 1)
        self.retries = int(retries)
        if threads_per_worker is None:
            threads_per_worker = 1 if self.dask else max(1, (os.cpu_count() or 1) // self.workers)
        self.threads = int(threads_per_worker)
        self._pool = None

    @classmethod
    def from_study(cls, study, workers=None, scheduler=None) -> "Runner":
        """The runner a study asks for (``runner:``); arguments override it."""
        r = study.runner
        if workers is None and scheduler is None:
            workers, scheduler = r.workers, r.scheduler
        return cls(workers=workers, scheduler=scheduler, retries=r.retries,
                   threads_per_worker=r.threads_per_worker)

    def describe(self) -> str:
        if self.dask:
            return f"Dask cluster at {self.scheduler or getattr(self.client, 'scheduler', '?')}"
        return f"{self.workers} local worker process(es), {self.threads} thread(s) each"

    # ---------------------------------------------------------------- lifetime
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._own_client and self.client is not None:
            self.client.close()
            self.client = None
            self._own_client = False

    def _local_pool(self):
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(max_workers=self.workers,
                                             mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_worker_init,
                                             initargs=(self.threads, os.getpid()))
        return self._pool

    def _dask_client(self):
        if self.client is None:
            try:
                from dask.distributed import Client
            except ImportError:   # pragma: no cover - a dependency
                raise UserError("the Dask runner needs dask[distributed]: "
                                "pip install 'dask[distributed]'") from None
            try:
                self.client = Client(self.scheduler, timeout="20s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise UserError(f"runner: cannot reach the Dask scheduler at {self.scheduler} "
                                f"({type(exc).__name__}: {exc})") from None
            self._own_client = True
        return self.client

    def worker_pids(self) -> list[int]:
        """Process ids of the workers now (local pool or Dask workers on this host)."""
        if self.dask:
            return sorted(self._dask_client().run(os.getpid).values())
        pool = self._pool
        return sorted(pool._processes) if pool is not None and pool._processes else []

    # ---------------------------------------------------------------- running
    def run(self, specs, labtest_ref, store, *, master_seed: int, on_failure: str = "continue",
            progress=None) -> StageResult:
        """Run the specs of one stage that the store does not hold yet; store each result as
        it arrives.  ``master_seed`` goes into the stage plan the store checks on resume."""
        from calibrate.progress import Progress
        from calibrate.study import plan_document

        if on_failure not in ("continue", "stop"):
            raise UserError(f"on_failure {on_failure!r}: use continue or stop")
        specs = list(specs)
        stages = {s.stage for s in specs}
        if len(stages) > 1:
            raise UserError(f"one stage at a time: the specs belong to {sorted(stages)}")
        if not specs:
            raise UserError("no runs to make")
        keys = [s.key for s in specs]
        if len(set(keys)) != len(keys):
            raise UserError("two specs share a key (the same stage, parameters, replicate and seed)")
        stage = specs[0].stage
        progress = progress or Progress("quiet")
        t0 = time.perf_counter()
        done = store.begin_stage(stage, plan_document(specs, labtest_ref, master_seed))
        todo = [s for s in specs if s.key not in done]
        result = StageResult(stage, specs, store, skipped=len(specs) - len(todo))
        progress.stage_start(stage, len(specs), result.skipped)

        def finished(spec, outcome) -> bool:
            store.write(spec, outcome)
            result.outcomes[spec.key] = outcome
            progress.run_done(spec, outcome)
            if outcome.status != "ok" and on_failure == "stop" and not result.stopped:
                result.stopped = True
                result.stop_reason = f"{spec.label()} failed: {outcome.reason}"
            return result.stopped

        if todo:
            if self.dask:
                self._run_dask(todo, labtest_ref, finished, progress)
            else:
                self._run_local(todo, labtest_ref, finished, progress)
        result.wall_seconds = time.perf_counter() - t0
        progress.stage_end(result)
        return result

    def _run_local(self, todo, ref, finished, progress):
        from concurrent.futures.process import BrokenProcessPool

        pending = {s.key: s for s in todo}
        order = [s.key for s in todo]
        attempts = {k: 1 for k in pending}
        stop = False
        while pending and not stop:
            pool = self._local_pool()
            futures = {}
            try:
                for k in order:
                    if k in pending:
                        futures[pool.submit(execute_run, ref, pending[k], self.threads)] = pending[k]
            except BrokenProcessPool:
                pass           # broke while submitting: handled below like a break while running
            running: set[str] = set()
            broken = False
            while futures:
                done, _ = wait(list(futures), timeout=0.25, return_when=FIRST_COMPLETED)
                for f in done:
                    spec = futures.pop(f)
                    try:
                        outcome = f.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    except CancelledError:
                        continue
                    except Exception as exc:   # the spec or result could not cross the pipe
                        outcome = _lost(spec, f"runner error: {type(exc).__name__}: {exc}", 1)
                    outcome.attempts = attempts[spec.key]
                    del pending[spec.key]
                    if finished(spec, outcome) and not stop:
                        stop = True
                        for g in futures:
                            g.cancel()
                if broken:
                    # the pool is lost: every unfinished future fails with BrokenProcessPool;
                    # one that finished just before keeps its result
                    for f, spec in list(futures.items()):
                        try:
                            outcome = f.result(timeout=60)
                        except Exception:
                            continue
                        outcome.attempts = attempts[spec.key]
                        del pending[spec.key]
                        if finished(spec, outcome):
                            stop = True
                    futures.clear()
                    break
                running = {futures[f].key for f in futures if f.running()} or running
            if broken or (pending and not stop):
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
                suspects = [k for k in order if k in pending and (k in running or not running)]
                for k in suspects:
                    attempts[k] += 1
                    spec = pending[k]
                    if attempts[k] > self.retries + 1:
                        del pending[k]
                        if finished(spec, _lost(spec, f"worker lost {attempts[k] - 1} times (process "
                                                      f"died while running it)", attempts[k] - 1)):
                            stop = True
                    else:
                        progress.retry(spec, "worker process lost", attempts[k])

    def _run_dask(self, todo, ref, finished, progress):
        from dask.distributed import as_completed

        client = self._dask_client()
        tag = uuid.uuid4().hex[:8]
        fmap = {}
        for spec in todo:
            fut = client.submit(execute_run, ref, spec, self.threads, key=f"seedcal-{spec.key}-{tag}",
                                pure=False, retries=self.retries)
            fmap[fut.key] = (fut, spec)
        ac = as_completed([f for f, _ in fmap.values()])
        remaining = set(fmap)
        for fut in ac:
            _, spec = fmap[fut.key]
            remaining.discard(fut.key)
            try:
                outcome = fut.result()
            except Exception as exc:
                name = type(exc).__name__
                if name == "KilledWorker":
                    reason = f"worker lost: Dask gave up on the run ({exc})"
                else:
                    reason = f"runner error: {name}: {exc}"
                outcome = _lost(spec, reason, 1)
            if finished(spec, outcome):
                rest = [fmap[k][0] for k in remaining]
                client.cancel(rest)
                break


def run_stage(study, stage: str, design=None, *, runner: Runner | None = None, store=None,
              progress=None, **design_args) -> StageResult:
    """Plan and run one stage of ``study``: its design (given, or built by
    :func:`calibrate.study.stage_design` with ``design_args``), the runs, the store (default
    the study's output folder)."""
    from calibrate.store import ResultStore
    from calibrate.study import expand_runs, stage_design

    if design is None:
        design = stage_design(study, stage, **design_args)
    specs = expand_runs(study, stage, design)
    own_store = store is None
    store = store or ResultStore(study.output)
    own_runner = runner is None
    runner = runner or Runner.from_study(study)
    try:
        return runner.run(specs, study.labtest_ref(), store, master_seed=study.seed,
                          on_failure=study.on_failure, progress=progress)
    finally:
        if own_runner:
            runner.close()
        if own_store:
            store.close()


# ======================================================================================
# command line


def run_one_stage(study, stage: str, workers=None, scheduler=None, progress="bar") -> int:
    """The runs of one design stage of `study` into its store (``calibrate run --stage``);
    0 when the stage ran to its end, 1 when it stopped early."""
    from calibrate.progress import Progress
    from calibrate.store import ResultStore
    from calibrate.stages import STAGES
    from calibrate.study import DESIGN_STAGES

    fixed = [s for s in DESIGN_STAGES if not getattr(STAGES[s], "CHOOSES_ITS_RUNS", False)]
    if stage not in fixed:
        raise UserError(f"--stage {stage}: must be one of {', '.join(fixed)} (the adaptive stage "
                        "chooses its runs as it goes: run it with calibrate run)")
    with ResultStore(study.output) as store, \
            Runner.from_study(study, workers=workers, scheduler=scheduler) as runner:
        res = run_stage(study, stage, runner=runner, store=store, progress=Progress(progress))
    return 1 if res.stopped else 0
