"""A whole calibration from one study: screening, steepest ascent, response surface,
surrogates, NSGA-II, verification and the report (``calibrate run STUDY.yaml``).

Each stage with runs goes through :class:`calibrate.runner.Runner` into the study's
:class:`calibrate.store.ResultStore`, so an interrupted study resumes where it stopped; a
stage may read its responses from a CSV instead (``data:``).  What a stage passes on:

- screening -> the significant factors (p < alpha of the main-effects model on the
  Plackett-Burman runs; if none is significant, the two largest effects, said in the report)
  and the first-order coefficients (coded) for the steepest-ascent direction;
- steepest ascent -> the response-surface ranges: the two steps that bracket the target, or
  the best step and its neighbours;
- response surface -> the runs the surrogates are fitted to (quadratic with ANOVA, and a
  Gaussian process; the study's ``surrogate.kind`` is the one optimized);
- optimization -> the compromise point (and more Pareto points if asked) to verify;
- verification -> DEM replicates at those points, t-tests against the lab.

Each stage's execution and its part of the report live in its module of
:mod:`calibrate.stages`; this module runs the enabled stages in order and writes the report.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from calibrate.report import Section, Table, build_report, save_sections
from calibrate.stages import STAGES
from calibrate.stages.running import StageContext


@dataclass
class StudyOutcome:
    """What a study produced; ``timings`` stage -> wall seconds of this invocation;
    ``timings_all`` stage -> (wall seconds, invocations) over every invocation of a resumed
    study (the store's ledger)."""

    study: object
    tables: dict = field(default_factory=dict)          # stage -> DataFrame of ok runs
    failures: dict = field(default_factory=dict)        # stage -> [(label, reason)]
    significant: list = field(default_factory=list)
    rsm_ranges: dict = field(default_factory=dict)
    analysis: dict = field(default_factory=dict)        # response -> analyze_table result
    surrogates: dict = field(default_factory=dict)      # "quadratic" / "gp" -> fitted model
    optimization: object = None
    verification: object = None
    verified_points: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    timings_all: dict = field(default_factory=dict)
    report: tuple = ()
    notes: list = field(default_factory=list)
    reachability: dict = field(default_factory=dict)    # stage -> Reachability
    stopped: str | None = None                          # why the study stopped early
    warnings: list = field(default_factory=list)        # surrogate quality, bounds, ...
    builds: list = field(default_factory=list)          # distinct builds of the stored runs
    adaptive: object = None                             # AdaptiveResult of the adaptive stage
    verification_rounds: list = field(default_factory=list)   # refine: every point verified


class _Clock:
    """Times each stage; with a store, adds the stage's seconds to the store's ledger as well
    (a stage stopped by an exception or Ctrl-C too: the time was spent; a killed process's is
    lost)."""

    def __init__(self, outcome, store=None):
        self.outcome = outcome
        self.store = store

    def __call__(self, stage):
        clock = self

        class _Ctx:
            def __enter__(self):
                self.t0 = time.perf_counter()

            def __exit__(self, *exc):
                dt = time.perf_counter() - self.t0
                out = clock.outcome
                out.timings[stage] = out.timings.get(stage, 0.0) + dt
                if clock.store is not None:
                    out.timings_all[stage] = clock.store.add_stage_seconds(stage, dt)
        return _Ctx()


def run_study(study, *, workers=None, scheduler=None, client=None, progress: str = "bar",
              stream=None, fresh: bool = False) -> StudyOutcome:
    """Run (or resume) every enabled stage of ``study`` and write its report.

    workers / scheduler / client: where the runs go (default: the study's ``runner:``).
    progress: bar | quiet | json.  fresh: move the stored runs aside and start again.
    """
    from calibrate.progress import Progress
    from calibrate.runner import Runner
    from calibrate.store import ResultStore

    stream = stream if stream is not None else sys.stderr
    out = StudyOutcome(study=study)
    study.output.mkdir(parents=True, exist_ok=True)
    mark_report_stale(study.output)
    prog = Progress(progress, None if progress == "json" else stream)
    store = ResultStore(study.output)
    clock = _Clock(out, store)
    try:
        if fresh:
            for st in store.stages():
                store.discard_stage(st)
            store.prune_discarded(keep_last=1)
            store.clear_seconds()
        ref = study.labtest_ref() if study.runs_dem else None
        if client is not None:
            runner = Runner(client=client, retries=study.runner.retries,
                            threads_per_worker=study.runner.threads_per_worker)
        elif study.runs_dem:
            runner = Runner.from_study(study, workers=workers, scheduler=scheduler)
        else:
            runner = None
        if study.runs_dem:
            _say_if_compiling(study, prog)
        ctx = runner if runner is not None else _NullContext()
        with ctx:
            q = _quiet_fits()
            try:
                _pipeline(study, out, clock, runner, ref, store, prog)
            finally:
                q.__exit__(None, None, None)
        # the store stays open (and locked) for the report, whose seconds join its ledger
        with clock("report"):
            q = _quiet_fits()
            try:
                out.report = write_study_report(study, out)
            finally:
                q.__exit__(None, None, None)
    finally:
        store.close()
    from calibrate.summary import write_summary
    build = out.builds[0] if len(out.builds) == 1 else (out.builds or None)
    out.summary = write_summary(study, out, build)
    return out


STALE_MARK = "data-stale-report"


def mark_report_stale(outdir) -> None:
    """Mark the report of a previous run as stale while a new one is being made (a banner on
    top of report.html and report.md); the new report replaces both when it is written."""
    outdir = Path(outdir)
    when = time.strftime("%Y-%m-%d %H:%M:%S")
    h = outdir / "report.html"
    if h.is_file():
        text = h.read_text()
        if STALE_MARK not in text:
            banner = (f"<div {STALE_MARK}='1' style='background:#fdd;border:2px solid #c00;"
                      f"padding:.6em;margin:1em 0;font-weight:600'>STALE: a new run of this study "
                      f"started at {when}; this report is from the previous run and will be "
                      f"replaced when the new one ends.</div>")
            text = text.replace("<body>", "<body>" + banner, 1)
            tmp = h.with_suffix(".html.tmp")
            tmp.write_text(text)
            tmp.replace(h)
    m = outdir / "report.md"
    if m.is_file():
        text = m.read_text()
        if not text.startswith("> **STALE"):
            m.write_text(f"> **STALE**: a new run of this study started at {when}; this report "
                         f"is from the previous run.\n\n" + text)


COMPILE_NOTE = ("the DEM kernels of this build are not in the cache yet: the first run in each "
                "worker compiles them first (usually 2-4 minutes on 2 cores, during which the "
                "runs show no progress); later runs and studies load them in under a second")


def _say_if_compiling(study, prog) -> bool:
    """Say so when the lab test's kernels will be compiled (a cold cache): minutes of silence
    otherwise."""
    try:
        import dem

        cached = all(dem.ContactModel(rolling=study.labtest_settings(spec).get(
                         "rolling_model", "constant_torque")).compiled()
                     for spec in study.labtests if spec.name)
    except Exception:       # an unusual lab test or model: nothing to say, nothing broken
        return False
    if not cached:
        prog.message("calibrate: " + COMPILE_NOTE)
    return not cached


def _quiet_fits():
    """scikit-learn warns when a GP length scale reaches its bound (a response that does not
    depend on a factor): expected here, said in the report by the length scales."""
    import warnings

    from sklearn.exceptions import ConvergenceWarning
    ctx = warnings.catch_warnings()
    ctx.__enter__()
    warnings.simplefilter("ignore", ConvergenceWarning)
    return ctx


class _NullContext:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def _pipeline(study, out, clock, runner, ref, store, prog):
    """Every enabled stage in order, each timed; a study stopped early runs no later stage."""
    ctx = StageContext(study, out, runner, ref, store, prog)
    for name, module in STAGES.items():
        st = getattr(study.stages, name)
        if st is None or out.stopped is not None:
            continue
        with clock(name):
            module.run(ctx, st)


# ====================================================================== report
def _labtest_lines(study) -> list[str]:
    """The report's lines on the lab test(s): name, settings, fidelity as the study states it."""
    lines = []
    if len(study.labtests) > 1:
        lines.append(f"Lab tests: {', '.join(t.name for t in study.labtests)}; each run makes "
                     "them one after the other with the same parameters and seed.")
    for spec in study.labtests:
        lines.append(f"Lab test: {spec.name or 'none (all stages read data)'}; settings: "
                     + (", ".join(f"{k} = {v}" for k, v in spec.settings.items()) or "the test's defaults")
                     + "; fidelity: " + _fidelity_text(spec.fidelity) + ".")
        if spec.fidelity and set(spec.fidelity) != {"fidelity"}:
            of = f" of {spec.name}" if len(study.labtests) > 1 else ""
            lines.append(f"Fidelity settings{of} (stated by the study): "
                         + ", ".join(f"{k} = {v}" for k, v in spec.fidelity.items()))
    return lines


def write_study_report(study, out: StudyOutcome):
    """Save the report content of a study outcome and build report.html / report.md."""
    import tempfile

    S = study.stages
    sections = [_verdict_section(study, out)]
    par = pd.DataFrame([{"name": p.name, "symbol": p.symbol, "maps to": p.maps_to, "unit": p.unit,
                         "low": p.low, "high": p.high, "hold": p.hold} for p in study.parameters])
    meas = pd.DataFrame([{"response": m.response, "mean": m.mean, "sd": m.sd, "n": m.n}
                         for m in study.measurements.values()])
    paras = [study.description or "", f"Study file: {study.path}. Master seed {study.seed}.",
             *_labtest_lines(study),
             f"Stages run: {', '.join(S.enabled())}."]
    sections.append(Section("Study", paragraphs=[p for p in paras if p] + list(out.notes),
                            tables=[Table("Parameters", par), Table("Lab measurements", meas)]))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for name, module in STAGES.items():
            for table in getattr(module, "REPORT_TABLES", ()):
                sec = _runs_section(study, out, module, table)
                if sec is None:
                    continue
                if table == name and hasattr(module, "report"):
                    module.report(study, out, sec, out.tables[table], tmp)
                sections.append(sec)
        for module in STAGES.values():
            if hasattr(module, "report_section"):
                sec = module.report_section(study, out, tmp)
                if sec is not None:
                    sections.append(sec)
    t = pd.DataFrame(timing_rows(out))
    sections.append(Section("Time per stage", tables=[Table("Wall time", t)]))
    save_sections(study.output, f"Calibration report: {study.name}", sections)
    return build_report(study.output)


def _runs_section(study, out, module, table) -> Section | None:
    """The section of the successful (and failed) runs in ``out.tables[table]``; None if none ran."""
    df = out.tables.get(table)
    if df is None:
        return None
    cols = [c for c in df.columns if c in ("row", "replicate", "run_id")] + \
           [p.name for p in study.parameters if p.name in df.columns] + \
           [r for r in study.responses if r in df.columns]
    title = module.table_title(table, out) if hasattr(module, "table_title") else \
        table.replace("_", " ").capitalize()
    sec = Section(title, tables=[Table(f"{table} runs (successful)", df[cols])])
    fails = out.failures.get(table) or []
    if fails:
        sec.tables.append(Table("Failed runs (left out of every fit)",
                                pd.DataFrame(fails, columns=["run", "reason"])))
    return sec


def _fidelity_text(fidelity: dict) -> str:
    """The report's words for a study's ``fidelity``: none, a preset of the lab test (``full``
    is the source's device and seed), or settings of its own (listed below the line)."""
    if not fidelity:
        return "the lab test's defaults"
    if set(fidelity) == {"fidelity"}:
        name = fidelity["fidelity"]
        return "the lab test's full preset" if name == "full" else \
            f"the lab test's preset {name!r}, reduced (docs/labtests.md)"
    return "settings stated by the study (below)"


def _verdict_section(study, out) -> Section:
    """The report's first screen: calibrated or not, the chosen point, a row per response,
    what decided it and, when it failed, why and what to try next."""
    from calibrate.summary import chosen_parameters, next_steps, verdict
    from calibrate.verify import pass_rule

    ok, sentence = verdict(study, out)
    sec = Section("Verdict", paragraphs=[sentence],
                  style="pass" if ok else ("fail" if ok is False else "none"))
    chosen = chosen_parameters(study, out)
    if chosen:
        sec.tables.append(Table("Chosen parameters", pd.DataFrame(
            [{"parameter": n, "value": c["value"], "unit": c["unit"],
              "sets": c["maps_to"] or ""} for n, c in chosen.items()])))
    if out.verification:
        v = out.verification[0]
        rows = []
        for name, r in v.table.iterrows():
            rows.append({"response": name, "DEM mean": r["mean"], "DEM sd": r["sd"],
                         "n": int(r["n"]), "lab mean": r["lab_mean"], "lab sd": r["lab_sd"],
                         "lab n": None if pd.isna(r["lab_n"]) else int(r["lab_n"]),
                         "rel. error %": r["rel_error_pct"], "p": r["p"],
                         "TOST p": r["tost_p"], "verdict": r["verdict"]})
        sec.tables.append(Table("Verification: DEM re-runs with new seeds against the lab",
                                pd.DataFrame(rows)))
        sec.notes.append("What decides: " + pass_rule(v.tolerance_pct, v.alpha, v.test)
                              + f". The equivalence test (TOST, margin {v.tolerance_pct:g} %) "
                              "and the replicates' spread show whether a pass is clear or noisy.")
    from calibrate.summary import final_reachability
    reach = final_reachability(out)
    if reach is not None:
        sec.notes.append("Reachability (the surrogate over the search bounds): "
                         + reach.summary() + ".")
        sec.tables.append(Table("Targets against what the design produced", reach.table()))
    for w in list(out.warnings) + (list(reach.warnings) if reach is not None else []):
        sec.notes.append("Warning: " + w)
    for tip in next_steps(study, out):
        sec.notes.append("Next: " + tip)
    return sec


def _resumed(out: StudyOutcome) -> bool:
    return any(n > 1 for _, n in out.timings_all.values())


def timing_rows(out: StudyOutcome) -> list[dict]:
    """One row per stage: this invocation's wall seconds and, for a study resumed over several
    invocations, every invocation's (the store's ledgers), with a total row."""
    resumed = _resumed(out)
    rows = []
    for k, v in out.timings.items():
        row = {"stage": k, "wall s": round(v, 2)}
        if resumed:
            s, n = out.timings_all.get(k, (v, 1))
            row["wall s, all invocations"] = round(s, 2)
            row["invocations"] = n
        rows.append(row)
    total = {"stage": "total", "wall s": round(sum(out.timings.values()), 2)}
    if resumed:
        total["wall s, all invocations"] = round(sum(r["wall s, all invocations"] for r in rows), 2)
        total["invocations"] = max(r["invocations"] for r in rows)
    return rows + [total]


def format_timings(out: StudyOutcome) -> str:
    resumed = _resumed(out)
    head = "time per stage" + (" (this invocation; all invocations of the resumed study):"
                               if resumed else ":")
    lines = []
    for r in timing_rows(out):
        line = f"  {r['stage']:18s} {r['wall s']:8.1f} s"
        if resumed:
            line += f"   {r['wall s, all invocations']:8.1f} s in {r['invocations']}"
        lines.append(line)
    return head + "\n" + "\n".join(lines)
