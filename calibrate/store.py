"""The results store of a study: one HDF5 file per finished run, each written atomically.

Layout under the study's output folder ``OUTDIR``::

    OUTDIR/store.json                         format version, when created, by what software
    OUTDIR/.lock                              held (flock) by the one process writing the store
    OUTDIR/runs/<stage>/plan.json             the stage's plan: lab-test recipe, master seed,
                                              every planned run (row, replicate, seed, key, SI
                                              parameters)
    OUTDIR/runs/<stage>/<row>_<rep>_<key>.h5  one finished run, ok or failed

Why it survives SIGKILL at any moment.  A run is first written completely to a temporary
file in the same folder (``.<name>.tmp-<pid>``), flushed, fsync'ed and closed; only then is it
renamed to its final name with ``os.replace``, which POSIX makes atomic within one file
system: a reader sees either no ``.h5`` for the run or the complete file, never part of one.
The folder is fsync'ed after the rename, so the entry also survives a power cut.  There is no
separate index to fall out of step with the files: the folder listing *is* the index (the
file name carries the run key), and HDF5's own structures are never open for writing on a
file that is already complete.  A process killed mid-write leaves a temporary file behind;
the next writer (which holds the lock, so no other writer can be using it) deletes it.
``plan.json`` and ``store.json`` are written the same way (temporary file, fsync, replace).

Resuming.  A run's identity is its key (hash of stage, SI parameters, replicate and seed;
:func:`calibrate.study.run_key`).  :meth:`ResultStore.begin_stage` compares the stored plan
with the new one: the same lab-test recipe (the settings the study gives, and every setting
as the test resolved it from its presets and defaults, so that a default changed in the code
is noticed too) and master seed, and every stored run still in the plan, means the stored
runs are reused (a plan may grow: more replicates, more rows); anything else is a
:class:`StoreMismatch` that lists what changed (a setting, a parameter of a row, a seed), so
an edited study is never silently mixed with old results.

Per run the file holds: attributes key, stage, row, replicate, seed, status ("ok" or
"failed"), reason, attempts, worker, started/finished (Unix time, s), wall_seconds, software
versions (JSON); groups ``params`` (SI lab-test parameters), ``factors`` (design values, units
typed), ``responses``, ``info`` (attributes), ``snapshot`` and ``curves`` (arrays), ``images``
(PNG bytes as uint8 arrays).
"""
from __future__ import annotations

import json
import math
import os
import re
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from calibrate.errors import UserError

__all__ = ["ResultStore", "RunOutcome", "StoredRun", "StoreMismatch", "software_versions",
           "build_of", "BUILD_KEYS",
           "FORMAT"]

FORMAT = 1
_RUN_FILE = re.compile(r"^(\d+)_(\d+)_([0-9a-f]{16})\.h5$")
_TMP_FILE = re.compile(r"^\..*\.tmp-\d+$")


class StoreMismatch(UserError):
    """The stored runs of a stage do not belong to the study as it is now."""


@dataclass
class RunOutcome:
    """What running one :class:`~calibrate.study.RunSpec` gave.

    status "ok" or "failed" (reason says why: the exception, a non-finite response, a lost
    worker); responses as the lab test named them; snapshot, curves: arrays; images: PNG
    bytes; info: numbers; started, finished: Unix time (s); wall_seconds: time in the lab
    test (s); attempts: how many times it was started (a lost worker's run is retried);
    worker: host:pid that ran it; versions: software versions there.
    """

    key: str
    status: str
    reason: str = ""
    responses: dict = field(default_factory=dict)
    snapshot: dict = field(default_factory=dict)
    images: dict = field(default_factory=dict)
    curves: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    started: float = 0.0
    finished: float = 0.0
    wall_seconds: float = 0.0
    attempts: int = 1
    worker: str = ""
    versions: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


@dataclass
class StoredRun:
    """A run read back from the store (arrays only when asked for)."""

    stage: str
    row: int
    replicate: int
    seed: int
    key: str
    status: str
    reason: str
    params: dict
    factors: dict
    responses: dict
    info: dict
    attempts: int
    worker: str
    started: float
    finished: float
    wall_seconds: float
    versions: dict
    path: Path
    snapshot: dict = field(default_factory=dict)
    curves: dict = field(default_factory=dict)
    images: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


_VERSIONS: dict | None = None


def software_versions() -> dict:
    """Versions of the software that runs the lab tests (cached per process)."""
    global _VERSIONS
    if _VERSIONS is None:
        import platform

        import h5py
        import numba

        from calibrate import __version__
        from dem._numba_setup import kernel_source_hash

        import hashlib

        import llvmlite
        import llvmlite.binding as ll

        try:
            cpu = ll.get_host_cpu_name()
            features = hashlib.sha1(ll.get_host_cpu_features().flatten().encode()).hexdigest()[:10]
        except Exception:     # an llvmlite without the host query: unknown, said as such
            cpu, features = "unknown", "unknown"
        _VERSIONS = {"seedcal": __version__, "dem_kernels": kernel_source_hash(),
                     "numpy": np.__version__, "numba": numba.__version__,
                     "llvmlite": llvmlite.__version__, "cpu": cpu, "cpu_features": features,
                     "h5py": h5py.__version__, "python": platform.python_version()}
    out = dict(_VERSIONS)
    try:
        import numba

        out["threads"] = int(numba.get_num_threads())
    except Exception:
        pass
    return out


# what a run's numbers depend on: the same values give the same bits for the same seed
BUILD_KEYS = ("dem_kernels", "numba", "llvmlite", "numpy", "cpu", "cpu_features", "threads")


def build_of(versions: dict) -> dict:
    """The part of a run's recorded versions that its numbers depend on (:data:`BUILD_KEYS`)."""
    return {k: versions.get(k) for k in BUILD_KEYS}


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _scalar(v):
    if isinstance(v, (bytes, np.bytes_)):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _attrs(group) -> dict:
    return {k: _scalar(v) for k, v in group.attrs.items()}


def _diff(old, new, path="", out=None, limit=8) -> list[str]:
    """Differences between two JSON-like values, as 'path: old -> new'."""
    out = [] if out is None else out
    if len(out) >= limit:
        return out
    if isinstance(old, dict) and isinstance(new, dict):
        for k in sorted(set(old) | set(new), key=str):
            p = f"{path}.{k}" if path else str(k)
            if k not in old:
                out.append(f"{p}: added ({new[k]!r})")
            elif k not in new:
                out.append(f"{p}: removed (was {old[k]!r})")
            else:
                _diff(old[k], new[k], p, out, limit)
            if len(out) >= limit:
                break
    elif old != new:
        out.append(f"{path}: {old!r} -> {new!r}")
    return out


class ResultStore:
    """The store under ``outdir``.  mode "a" (default): create if needed and take the write
    lock (one writing process per store); mode "r": read an existing store, no lock."""

    def __init__(self, outdir, mode: str = "a"):
        if mode not in ("a", "r"):
            raise ValueError(f"mode {mode!r}: use 'a' or 'r'")
        self.root = Path(outdir)
        self.mode = mode
        self._lock_fd = None
        meta = self.root / "store.json"
        if mode == "r":
            if not meta.is_file():
                raise UserError(f"folder {self.root}: not a results store (no store.json); a "
                                "study's output folder holds one after its first run")
        else:
            try:
                (self.root / "runs").mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise UserError(f"folder {self.root}: cannot create the results store ({exc})") from None
            self._lock()
            if not meta.is_file():
                _atomic_write_text(meta, json.dumps(
                    {"format": FORMAT, "created": time.time(), "software": software_versions()},
                    indent=1))
            self._remove_stale_temporaries()
        try:
            info = json.loads(meta.read_text())
        except (OSError, ValueError) as exc:
            raise UserError(f"file {meta}: unreadable store description ({exc})") from None
        if not isinstance(info, dict) or info.get("format") != FORMAT:
            found = info.get("format") if isinstance(info, dict) else info
            raise UserError(f"file {meta}: store format {found!r} is not {FORMAT}, the format "
                            "this version reads")
        self.info = info

    # ---------------------------------------------------------------- lifetime
    def _lock(self):
        import fcntl

        path = self.root / ".lock"
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            try:
                other = os.read(fd, 64).decode(errors="replace").strip()
            except OSError:
                other = "?"
            os.close(fd)
            raise UserError(f"folder {self.root}: another process (pid {other or '?'}) is writing "
                            "this results store; wait for it, or use another output folder") from None
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._lock_fd = fd

    def close(self):
        """Release the write lock (the files are complete at all times)."""
        if self._lock_fd is not None:
            import fcntl

            try:
                fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            finally:
                os.close(self._lock_fd)
                self._lock_fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    def _remove_stale_temporaries(self):
        runs = self.root / "runs"
        for folder in [self.root, runs] + [p for p in runs.iterdir() if p.is_dir()]:
            for p in folder.iterdir():
                if _TMP_FILE.match(p.name):
                    try:
                        p.unlink()
                    except OSError:
                        pass

    def _require_writer(self):
        if self.mode != "a" or self._lock_fd is None:
            raise UserError(f"results store {self.root} is open read-only (or closed)")

    # ---------------------------------------------------------------- stages and plans
    def stage_dir(self, stage: str) -> Path:
        if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", stage):
            raise UserError(f"stage name {stage!r}: letters, digits and _ only")
        return self.root / "runs" / stage

    def stages(self) -> list[str]:
        """Stages that have a plan or runs in the store, in study order where known."""
        from calibrate.study import STAGE_ORDER

        runs = self.root / "runs"
        names = [p.name for p in runs.iterdir() if p.is_dir() and not p.name.startswith(".")] \
            if runs.is_dir() else []
        order = {s: i for i, s in enumerate(STAGE_ORDER)}
        return sorted(names, key=lambda s: (order.get(s, len(order)), s))

    def plan(self, stage: str) -> dict | None:
        path = self.stage_dir(stage) / "plan.json"
        if not path.is_file():
            return None
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise UserError(f"file {path}: unreadable stage plan ({exc})") from None

    def begin_stage(self, stage: str, plan: dict) -> dict[str, Path]:
        """Check the stored runs of ``stage`` against ``plan`` (see
        :func:`calibrate.study.plan_document`), record the plan, and return the completed
        runs of the plan (key -> file).  :class:`StoreMismatch` if stored runs do not belong
        to this plan."""
        self._require_writer()
        folder = self.stage_dir(stage)
        folder.mkdir(parents=True, exist_ok=True)
        stored = self.completed(stage)
        old = self.plan(stage)
        planned = {r["key"]: r for r in plan["runs"]}
        problems: list[str] = []
        if old is not None:
            was, now = old.get("labtest"), plan.get("labtest")
            if isinstance(was, dict) and isinstance(now, dict) and "effective_settings" not in was:
                # a plan recorded before the resolved settings were: compare what it holds
                now = {k: v for k, v in now.items() if k != "effective_settings"}
            changed = _diff(was, now)
            problems += [f"lab test {d}" for d in changed]
            if (any(d.startswith("effective_settings.") for d in changed)
                    and not any(d.startswith("settings.") for d in changed)):
                problems.append("(a setting the study does not give, whose default in the lab "
                                "test changed since these runs were made: to keep them, give "
                                "the old value under labtest: settings:)")
            if old.get("master_seed") != plan.get("master_seed"):
                problems.append(f"master seed: {old.get('master_seed')} -> {plan.get('master_seed')}")
        foreign = sorted((k for k in stored if k not in planned), key=lambda k: stored[k].name)
        if foreign:
            by_slot = {(r["row"], r["replicate"]): r for r in plan["runs"]}
            old_runs = {r["key"]: r for r in (old or {}).get("runs", [])}
            for k in foreign[:4]:
                was = old_runs.get(k)
                if was is None:
                    problems.append(f"stored run {stored[k].name} is not in the plan")
                    continue
                now = by_slot.get((was["row"], was["replicate"]))
                label = f"row {was['row'] + 1} replicate {was['replicate'] + 1}"
                if now is None:
                    problems.append(f"{label}: no longer planned")
                    continue
                diffs = _diff(was.get("params"), now.get("params"), "params", limit=3)
                if was.get("seed") != now.get("seed"):
                    diffs.append(f"seed: {was.get('seed')} -> {now.get('seed')}")
                problems.append(f"{label}: " + ("; ".join(diffs) or "key changed"))
            if len(foreign) > 4:
                problems.append(f"... {len(foreign) - 4} more stored runs not in the plan")
        if problems:
            raise StoreMismatch(
                f"folder {self.root}: the stored runs of stage {stage} were made with a different "
                f"study ({len(stored)} stored, {len(foreign)} of them no longer planned): "
                + "; ".join(problems)
                + f". Use another output folder, or discard the stage's runs ({folder})")
        _atomic_write_text(folder / "plan.json", json.dumps(plan, indent=None, sort_keys=True))
        return {k: p for k, p in stored.items() if k in planned}

    def _seconds_ledger(self) -> dict:
        path = self.root / "seconds.json"
        if not path.is_file():
            return {}
        try:
            doc = json.loads(path.read_text())
            return {str(k): (float(v[0]), int(v[1])) for k, v in doc.items()}
        except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError) as exc:
            raise UserError(f"file {path}: unreadable ledger of the stages' wall seconds ({exc}); "
                            "delete it to start the count again") from None

    def _write_seconds_ledger(self, doc: dict) -> None:
        _atomic_write_text(self.root / "seconds.json",
                           json.dumps({k: [s, n] for k, (s, n) in doc.items()}, indent=1))

    def add_stage_seconds(self, stage: str, seconds: float) -> tuple[float, int]:
        """Add one invocation's wall seconds of ``stage`` to the store's ledger
        (``seconds.json``), so that a study resumed over several invocations can say what all
        of them took; returns the stage's (seconds, invocations) so far.  Discarding a stage's
        runs drops its entry; ``--fresh`` the ledger."""
        self._require_writer()
        doc = self._seconds_ledger()
        total, count = doc.get(stage, (0.0, 0))
        doc[stage] = (total + float(seconds), count + 1)
        self._write_seconds_ledger(doc)
        return doc[stage]

    def clear_seconds(self) -> None:
        """Start the ledger of wall seconds again (a study run afresh)."""
        self._require_writer()
        (self.root / "seconds.json").unlink(missing_ok=True)

    def discard_stage(self, stage: str) -> Path | None:
        """Move a stage's runs aside (to runs/.discarded/<stage>-<time>); returns where."""
        self._require_writer()
        folder = self.stage_dir(stage)
        if not folder.exists():
            return None
        dest = self.root / "runs" / ".discarded" / f"{stage}-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(folder, dest)
        _fsync_dir(folder.parent)
        doc = self._seconds_ledger()
        if doc.pop(stage, None) is not None:
            self._write_seconds_ledger(doc)
        return dest

    def prune_discarded(self, keep_last: int = 1) -> list[Path]:
        """Delete all but the ``keep_last`` newest sets of discarded runs (one set: the stages
        moved aside by one ``--fresh``, grouped by the time stamp and process in their names)."""
        import shutil

        self._require_writer()
        root = self.root / "runs" / ".discarded"
        if not root.is_dir():
            return []
        sets: dict[str, list[Path]] = {}
        for p in root.iterdir():
            m = re.match(r"^.+-(\d{8}-\d{6})-(\d+)$", p.name)
            # ordered by the time stamp in the name (a moved folder keeps its old mtime)
            key = (m.group(1), int(m.group(2))) if m else ("", p.name)
            sets.setdefault(key, []).append(p)
        order = sorted(sets)
        removed = []
        for k in order[:max(0, len(order) - keep_last)]:
            for p in sets[k]:
                shutil.rmtree(p, ignore_errors=True)
                removed.append(p)
        return removed

    # ---------------------------------------------------------------- writing
    def write(self, spec, outcome: RunOutcome) -> Path:
        """Store one finished run atomically (see the module docstring); returns its file."""
        import h5py

        self._require_writer()
        if outcome.key != spec.key:
            raise ValueError(f"outcome of run {outcome.key} given for spec {spec.key}")
        folder = self.stage_dir(spec.stage)
        folder.mkdir(parents=True, exist_ok=True)
        final = folder / f"{spec.row:04d}_{spec.replicate:02d}_{spec.key}.h5"
        tmp = folder / f".{final.name}.tmp-{os.getpid()}"
        with h5py.File(tmp, "w") as f:
            a = f.attrs
            a["format"] = FORMAT
            a["key"] = spec.key
            a["stage"] = spec.stage
            a["row"] = int(spec.row)
            a["replicate"] = int(spec.replicate)
            a["seed"] = np.int64(spec.seed)
            a["status"] = outcome.status
            a["reason"] = outcome.reason or ""
            a["attempts"] = int(outcome.attempts)
            a["worker"] = outcome.worker or ""
            a["started"] = float(outcome.started)
            a["finished"] = float(outcome.finished)
            a["wall_seconds"] = float(outcome.wall_seconds)
            a["versions"] = json.dumps(outcome.versions or {}, sort_keys=True)
            a["required_responses"] = json.dumps(list(spec.responses))
            for gname, values in (("params", spec.params), ("factors", spec.factors),
                                  ("responses", outcome.responses), ("info", outcome.info)):
                g = f.create_group(gname)
                for k, v in (values or {}).items():
                    try:
                        g.attrs[str(k)] = float(v)
                    except (TypeError, ValueError):
                        g.attrs[str(k)] = str(v)
            for gname, arrays in (("snapshot", outcome.snapshot), ("curves", outcome.curves)):
                g = f.create_group(gname)
                for k, arr in (arrays or {}).items():
                    arr = np.asarray(arr)
                    big = arr.size > 4096 and arr.dtype.kind in "fiub"
                    g.create_dataset(str(k), data=arr, compression="gzip" if big else None,
                                     compression_opts=4 if big else None)
            g = f.create_group("images")
            for k, png in (outcome.images or {}).items():
                g.create_dataset(str(k), data=np.frombuffer(bytes(png), dtype=np.uint8))
            f.flush()
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, final)
        _fsync_dir(folder)
        return final

    # ---------------------------------------------------------------- reading
    def completed(self, stage: str) -> dict[str, Path]:
        """Finished runs of a stage (ok or failed): key -> file."""
        folder = self.stage_dir(stage)
        if not folder.is_dir():
            return {}
        out = {}
        for p in folder.iterdir():
            m = _RUN_FILE.match(p.name)
            if m:
                out[m.group(3)] = p
        return out

    def read(self, stage: str, key: str, arrays: bool = True) -> StoredRun:
        path = self.completed(stage).get(key)
        if path is None:
            raise UserError(f"results store {self.root}: no run {key} in stage {stage}")
        return self._read_file(path, arrays)

    def _read_file(self, path: Path, arrays: bool) -> StoredRun:
        import h5py

        try:
            with h5py.File(path, "r") as f:
                a = _attrs(f)
                run = StoredRun(
                    stage=a["stage"], row=int(a["row"]), replicate=int(a["replicate"]),
                    seed=int(a["seed"]), key=a["key"], status=a["status"], reason=a["reason"],
                    params=_attrs(f["params"]), factors=_attrs(f["factors"]),
                    responses=_attrs(f["responses"]), info=_attrs(f["info"]),
                    attempts=int(a["attempts"]), worker=a["worker"], started=float(a["started"]),
                    finished=float(a["finished"]), wall_seconds=float(a["wall_seconds"]),
                    versions=json.loads(a["versions"]), path=path)
                if arrays:
                    run.snapshot = {k: f["snapshot"][k][()] for k in f["snapshot"]}
                    run.curves = {k: f["curves"][k][()] for k in f["curves"]}
                    run.images = {k: f["images"][k][()].tobytes() for k in f["images"]}
        except (OSError, KeyError, ValueError) as exc:
            raise UserError(f"file {path}: not a readable run record ({exc})") from None
        return run

    def runs(self, stage: str | None = None, arrays: bool = False) -> list[StoredRun]:
        """Stored runs (of one stage or all), ordered by stage, row, replicate."""
        stages = [stage] if stage is not None else self.stages()
        out = []
        for s in stages:
            files = sorted(self.completed(s).values(), key=lambda p: p.name)
            out += [self._read_file(p, arrays) for p in files]
        return out

    def table(self, stage: str | None = None):
        """One row per stored run: stage, row, replicate, key, seed, status, reason, design
        values (units typed), responses, ``si_<param>`` lab-test parameters (SI), attempts,
        wall_seconds, started, finished, worker, software.  Rows in stage, row, replicate
        order; failed runs have empty responses."""
        import pandas as pd

        rows, fcols, rcols, pcols = [], [], [], []
        for r in self.runs(stage):
            for src, cols in ((r.factors, fcols), (r.responses, rcols), (r.params, pcols)):
                for k in src:
                    if k not in cols:
                        cols.append(k)
            rows.append(r)
        recs = []
        for r in rows:
            rec = {"stage": r.stage, "row": r.row + 1, "replicate": r.replicate + 1, "key": r.key,
                   "seed": r.seed, "status": r.status, "reason": r.reason}
            rec.update({k: r.factors.get(k, math.nan) for k in fcols})
            rec.update({k: (r.responses.get(k, math.nan) if r.ok else math.nan) for k in rcols})
            rec.update({f"si_{k}": r.params.get(k, math.nan) for k in pcols})
            rec.update({"attempts": r.attempts, "wall_seconds": r.wall_seconds,
                        "started": r.started, "finished": r.finished, "worker": r.worker,
                        "software": r.versions.get("seedcal", "")})
            recs.append(rec)
        cols = (["stage", "row", "replicate", "key", "seed", "status", "reason"] + fcols + rcols
                + [f"si_{k}" for k in pcols]
                + ["attempts", "wall_seconds", "started", "finished", "worker", "software"])
        return pd.DataFrame(recs, columns=cols)

    def export_csv(self, path, stage: str | None = None) -> int:
        """Write :meth:`table` as CSV to ``path`` ("-" for stdout); returns the row count."""
        import sys

        df = self.table(stage)
        if str(path) == "-":
            df.to_csv(sys.stdout, index=False)
        else:
            path = Path(path)
            tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
            try:
                df.to_csv(tmp, index=False)
                os.replace(tmp, path)
            except OSError as exc:
                raise UserError(f"file {path}: cannot write ({exc})") from None
        return len(df)


def worker_label() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"
