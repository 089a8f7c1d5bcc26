"""Progress of the runs of a stage, for people (a live bar) and for scripts (JSON lines).

Modes:

- ``bar`` (default): on a terminal, a live line per stage on stderr, redrawn in place::

      response_surface [##########..........] 7/13 done, 1 failed, 2 stored before, ETA 0:04

  plus one line per finished run above it (``response_surface row 3 rep 1 ok
  restitution=0.4613 (0.04 s)``).  On a stream that is not a terminal the bar is not
  redrawn; the per-run lines and a closing summary are written as they come.
- ``quiet``: nothing but the closing line of each stage.
- ``json``: one JSON object per line and nothing else (stdout by default), with ``event`` one
  of ``stage_start`` (stage, total, stored, to_run), ``run`` (stage, key, row, replicate,
  seed, status, reason, responses, wall_seconds, attempts, done, failed, to_run),
  ``retry`` (stage, key, reason, attempt), ``stage_end`` (stage, ran, stored, ok, failed,
  stopped, wall_seconds) and ``message`` (text).

The ETA is the stage's elapsed time per finished run times the runs still to do (runs run
in parallel, so this already divides by the number of workers).
"""
from __future__ import annotations

import json
import math
import sys
import time

__all__ = ["Progress", "MODES"]

MODES = ("bar", "quiet", "json")


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def _fmt(v) -> str:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return str(v)
    return f"{x:.6g}"


class Progress:
    """Reports a stage's runs; ``mode`` bar | quiet | json; ``stream`` defaults to stderr
    (stdout for json)."""

    def __init__(self, mode: str = "bar", stream=None, width: int = 24):
        if mode not in MODES:
            raise ValueError(f"progress mode {mode!r}: use one of {', '.join(MODES)}")
        self.mode = mode
        self.stream = stream if stream is not None else (sys.stdout if mode == "json" else sys.stderr)
        self.width = width
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._bar_shown = False
        self.stage = None
        self.total = self.stored = self.to_run = self.done = self.failed = 0
        self.t0 = time.perf_counter()

    # ---------------------------------------------------------------- events
    def stage_start(self, stage: str, total: int, stored: int) -> None:
        self.stage = stage
        self.total, self.stored, self.to_run = total, stored, total - stored
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        if self.mode == "json":
            self._json(event="stage_start", stage=stage, total=total, stored=stored,
                       to_run=self.to_run)
        elif self.mode == "bar":
            if not self._tty:
                self._line(f"{stage}: {total} runs, {stored} stored before, {self.to_run} to run")
            self._draw()

    def run_done(self, spec, outcome) -> None:
        self.done += 1
        self.failed += 0 if outcome.status == "ok" else 1
        if self.mode == "json":
            self._json(event="run", stage=spec.stage, key=spec.key, row=spec.row,
                       replicate=spec.replicate, seed=spec.seed, status=outcome.status,
                       reason=outcome.reason, responses=_finite(outcome.responses),
                       wall_seconds=outcome.wall_seconds, attempts=outcome.attempts,
                       done=self.done, failed=self.failed, to_run=self.to_run)
        elif self.mode == "bar":
            if outcome.status == "ok":
                shown = [r for r in (spec.responses or outcome.responses) if r in outcome.responses]
                what = " ".join(f"{r}={_fmt(outcome.responses[r])}" for r in shown)
            else:
                what = f"FAILED: {outcome.reason}"
            retry = f", attempt {outcome.attempts}" if outcome.attempts > 1 else ""
            self._line(f"{spec.stage} row {spec.row + 1} rep {spec.replicate + 1} "
                       f"{outcome.status} {what} ({outcome.wall_seconds:.2f} s{retry})")
            self._draw()

    def retry(self, spec, reason: str, attempt: int) -> None:
        if self.mode == "json":
            self._json(event="retry", stage=spec.stage, key=spec.key, reason=reason,
                       attempt=attempt)
        elif self.mode == "bar":
            self._line(f"{spec.stage} row {spec.row + 1} rep {spec.replicate + 1}: {reason}; "
                       f"retrying (attempt {attempt})")
            self._draw()

    def stage_end(self, result) -> None:
        if self.mode == "json":
            self._json(event="stage_end", stage=result.stage, ran=result.ran, stored=result.skipped,
                       ok=result.ok, failed=result.failed, stopped=result.stopped,
                       stop_reason=result.stop_reason, wall_seconds=result.wall_seconds)
            return
        self._clear()
        text = (f"{result.stage}: {result.ok} ok, {result.failed} failed "
                f"({result.ran} run now, {result.skipped} stored before) in "
                f"{_clock(result.wall_seconds)}")
        if result.stopped:
            text += f"; stopped: {result.stop_reason}"
        print(text, file=self.stream, flush=True)

    def message(self, text: str) -> None:
        if self.mode == "json":
            self._json(event="message", text=text)
        elif self.mode == "bar":
            self._line(text)
            self._draw()

    # ---------------------------------------------------------------- drawing
    def eta(self) -> float:
        left = self.to_run - self.done
        if left <= 0:
            return 0.0
        if self.done == 0:
            return math.inf
        return (time.perf_counter() - self.t0) / self.done * left

    def bar_text(self) -> str:
        n = max(self.to_run, 1)
        filled = int(round(self.width * (self.done / n))) if self.to_run else self.width
        bar = "#" * filled + "." * (self.width - filled)
        return (f"{self.stage} [{bar}] {self.done}/{self.to_run} done, {self.failed} failed, "
                f"{self.stored} stored before, ETA {_clock(self.eta())}")

    def _draw(self):
        if self._tty:
            self.stream.write("\r\x1b[2K" + self.bar_text())
            self.stream.flush()
            self._bar_shown = True

    def _clear(self):
        if self._tty and self._bar_shown:
            self.stream.write("\r\x1b[2K")
            self.stream.flush()
            self._bar_shown = False

    def _line(self, text: str):
        self._clear()
        print(text, file=self.stream, flush=True)

    def _json(self, **event):
        print(json.dumps(event, default=str, allow_nan=False), file=self.stream, flush=True)


def _finite(d: dict) -> dict:
    out = {}
    for k, v in (d or {}).items():
        try:
            x = float(v)
        except (TypeError, ValueError):
            out[k] = str(v)
            continue
        out[k] = x if math.isfinite(x) else str(x)
    return out
