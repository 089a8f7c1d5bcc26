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
  Gaussian process; the study's ``surrogate.kind`` is the one optimised);
- optimisation -> the compromise point (and more Pareto points if asked) to verify;
- verification -> DEM replicates at those points, t-tests against the lab.
"""
from __future__ import annotations

import io
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from calibrate.errors import UserError
from calibrate.report import Figure, Section, Table, build_report, figure_png, save_sections


@dataclass
class StudyOutcome:
    """What a study produced; ``timings`` stage -> wall seconds."""

    study: object
    tables: dict = field(default_factory=dict)          # stage -> DataFrame of ok runs
    failures: dict = field(default_factory=dict)        # stage -> [(label, reason)]
    significant: list = field(default_factory=list)
    rsm_ranges: dict = field(default_factory=dict)
    analysis: dict = field(default_factory=dict)        # response -> analyze_table result
    surrogates: dict = field(default_factory=dict)      # "quadratic" / "gp" -> fitted model
    optimisation: object = None
    verification: object = None
    verified_points: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    report: tuple = ()
    notes: list = field(default_factory=list)
    reachability: dict = field(default_factory=dict)    # stage -> Reachability
    stopped: str | None = None                          # why the study stopped early
    warnings: list = field(default_factory=list)        # surrogate quality, bounds, ...
    builds: list = field(default_factory=list)          # distinct builds of the stored runs
    adaptive: object = None                             # AdaptiveResult of the adaptive stage


def _png_file(path) -> bytes:
    return Path(path).read_bytes()


class _Clock:
    def __init__(self, outcome):
        self.outcome = outcome

    def __call__(self, stage):
        clock = self

        class _Ctx:
            def __enter__(self):
                self.t0 = time.perf_counter()

            def __exit__(self, *exc):
                clock.outcome.timings[stage] = clock.outcome.timings.get(stage, 0.0) + time.perf_counter() - self.t0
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
    clock = _Clock(out)
    study.output.mkdir(parents=True, exist_ok=True)
    mark_report_stale(study.output)
    prog = Progress(progress, None if progress == "json" else stream)
    store = ResultStore(study.output)
    try:
        if fresh:
            for st in store.stages():
                store.discard_stage(st)
            store.prune_discarded(keep_last=1)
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
    finally:
        store.close()
    with clock("report"):
        q = _quiet_fits()
        try:
            out.report = write_study_report(study, out)
        finally:
            q.__exit__(None, None, None)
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

        rolling = study.labtest_settings().get("rolling_model", "constant_torque")
        cached = dem.ContactModel(rolling=rolling).compiled()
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


def _stage_runs(study, stage, design, runner, ref, store, prog, out, replicates=None):
    """Run a stage's design (or read its data file); the ok rows as a DataFrame."""
    from calibrate.study import expand_runs, load_stage_data

    st = study.stage(stage)
    if st.data is not None:
        df = load_stage_data(study, stage)
        out.tables[stage] = df
        return df
    specs = expand_runs(study, stage, design, replicates=replicates)
    res = runner.run(specs, ref, store, master_seed=study.seed, on_failure=study.on_failure,
                     progress=prog)
    out.failures[stage] = res.failures()
    _check_builds(store, out, prog)
    if res.stopped:
        raise UserError(f"stage {stage} stopped: {res.stop_reason} (on_failure: stop); "
                        f"run the study again to resume")
    df = res.ok_table()
    if df.empty:
        raise UserError(f"stage {stage}: every run failed; first reason: "
                        f"{out.failures[stage][0][1] if out.failures[stage] else 'unknown'}")
    out.tables[stage] = df
    return df


def _check_builds(store, out, prog):
    """Warn once when the study's stored runs were made by different builds (kernel sources,
    compiler, CPU, threads): their numbers are not comparable to the bit."""
    from calibrate.store import build_of

    builds = {}
    for run in store.runs():
        b = build_of(run.versions or {})
        builds.setdefault(json.dumps(b, sort_keys=True), []).append(f"{run.stage} {run.row + 1}.{run.replicate + 1}")
    out.builds = [json.loads(k) for k in builds]
    if len(builds) > 1 and not getattr(out, "_warned_builds", False):
        out._warned_builds = True
        keys = [json.loads(k) for k in builds]
        differ = sorted({k for b in keys for k in b if len({json.dumps(x.get(k)) for x in keys}) > 1})
        msg = (f"the stored runs were made by {len(builds)} different builds (they differ in "
               f"{', '.join(differ)}): the same seed gives other numbers in each, so the fit "
               f"mixes them; run the study again with --fresh for runs of one build")
        out.warnings.append(msg)
        prog.message("calibrate: warning: " + msg)


def _target(study, response):
    m = study.measurements.get(response)
    return None if m is None else float(m.mean)


def _pipeline(study, out, clock, runner, ref, store, prog):
    from calibrate.analysis import analyze_table
    from calibrate.study import design_problems, stage_design

    S = study.stages
    responses = list(study.responses)
    names = [p.name for p in study.parameters]
    coefficients = None
    factors = None

    # ---------------------------------------------------------------- screening
    if S.screening is not None:
        with clock("screening"):
            design = None if S.screening.data is not None else stage_design(study, "screening")
            df = _stage_runs(study, "screening", design, runner, ref, store, prog, out)
            fs = [study.parameter(f).name for f in S.screening.factors]
            res, lin = analyze_table(df, fs, responses, model="linear", where="screening: ")
            out.analysis["screening"] = res
            sig = []
            for resp in responses:
                for f, e in res[resp].get("effects", {}).items():
                    if e["p"] is not None and e["p"] < S.screening.alpha and f not in sig:
                        sig.append(f)
            if not sig:
                first = res[responses[0]]["effects"]
                sig = sorted(first, key=lambda f: -abs(first[f]["effect"]))[:2]
                out.notes.append(f"screening: no factor significant at p < {S.screening.alpha}; "
                                 f"the two largest effects ({', '.join(sig)}) go on")
            out.significant = [f for f in fs if f in sig]
            factors = out.significant
            _reach(study, out, prog, "screening", _predictor(lin, fs), fs, responses,
                   study.factor_ranges(fs), {}, df)
            steer = S.steepest_ascent.response if S.steepest_ascent is not None else responses[0]
            coefficients = res[steer]["coefficients_coded"]

    # ---------------------------------------------------------------- steepest ascent
    ranges = None
    if S.steepest_ascent is not None:
        with clock("steepest_ascent"):
            sa = S.steepest_ascent
            design = None
            if sa.data is None:
                if isinstance(sa.direction, dict):
                    design = stage_design(study, "steepest_ascent")
                else:
                    fs = list(factors) if sa.factors == "significant" else [study.parameter(f).name for f in sa.factors]
                    coef = {f: float(coefficients.get(f, 0.0)) for f in fs} if coefficients else None
                    if coef is None:
                        raise UserError("steepest_ascent: the direction comes from screening, which did not run")
                    target = _target(study, sa.response)
                    if sa.sense == "ascent":
                        up = True
                    elif sa.sense == "descent":
                        up = False
                    else:
                        centre = res[sa.response]["coefficients_coded"].get("Intercept",
                                                                            res[sa.response]["mean"])
                        up = target is None or target > float(centre)
                    design = stage_design(study, "steepest_ascent", factors=fs,
                                          coefficients=coef, ascent=up)
                bad = design_problems(study, design)
                if bad:
                    raise UserError("steepest_ascent: the path leaves the physical range: " + "; ".join(bad))
            df = _stage_runs(study, "steepest_ascent", design, runner, ref, store, prog, out)
            ranges = _ranges_from_path(study, df, sa)
            out.rsm_ranges = ranges

    # ---------------------------------------------------------------- response surface
    if S.response_surface is not None:
        with clock("response_surface"):
            rs = S.response_surface
            fs = list(factors) if rs.factors == "significant" else [study.parameter(f).name for f in rs.factors]
            if rs.factors == "significant" and factors is None:
                raise UserError("response_surface: factors 'significant' need the screening stage")
            design = None
            if rs.data is None:
                kw = {"factors": fs}
                if rs.ranges == "steepest_ascent":
                    if not ranges:
                        raise UserError("response_surface: ranges come from the steepest ascent, which did not run")
                    kw["ranges"] = {f: ranges[f] for f in fs if f in ranges}
                if rs.design == "bbd" and len(fs) < 3:
                    raise UserError(f"response_surface: a Box-Behnken design needs 3 or more factors, "
                                    f"got {len(fs)} ({', '.join(fs)}); use design: ccd")
                design = stage_design(study, "response_surface", **kw)
                bad = design_problems(study, design)
                if bad:
                    raise UserError("response_surface: " + "; ".join(bad))
            df = _stage_runs(study, "response_surface", design, runner, ref, store, prog, out)
            out.tables["response_surface"] = df
            out.rsm_factors = fs

    # ---------------------------------------------------------------- adaptive
    if S.adaptive is not None:
        with clock("adaptive"):
            _adaptive(study, out, runner, ref, store, prog)

    # ---------------------------------------------------------------- surrogates
    if S.surrogate is not None:
        with clock("surrogate"):
            df = out.tables.get("response_surface")
            if df is None:
                raise UserError("surrogate: needs the response-surface runs (stage response_surface)")
            fs = out.rsm_factors
            resp = list(S.surrogate.responses) or responses
            model = "reduced" if S.surrogate.model == "reduced" else "quadratic"
            res, rsm = analyze_table(df, fs, resp, model=model, surrogate="gp",
                                     where="response surface: ", seed=study.stage_seed("surrogate") % (2 ** 31))
            out.analysis["response_surface"] = res
            out.surrogates["quadratic"] = rsm
            for r_ in resp:
                a = res[r_]
                out.warnings += [f"quadratic surrogate: {w}" for w in a.get("warnings", [])]
                if a.get("r2_pred") is not None and a["r2_pred"] < 0:
                    out.warnings.append(
                        f"quadratic surrogate: response '{r_}': predicted R^2 = "
                        f"{a['r2_pred']:.2f} < 0: it predicts a left-out run worse than the "
                        "mean of the others does (noise larger than the effects, or the "
                        "wrong model)")
            from calibrate.objectives import fit_surrogate
            out.surrogates["gp"] = fit_surrogate(df, fs, resp, surrogate="gp",
                                                 seed=study.stage_seed("surrogate") % (2 ** 31))
            out.surrogate_responses = resp

    # ---------------------------------------------------------------- optimisation
    if S.optimisation is not None:
        with clock("optimisation"):
            from calibrate import objectives as O
            from calibrate.optimize import optimize
            if not out.surrogates:
                raise UserError("optimisation: needs a fitted surrogate (stages response_surface and surrogate)")
            op = S.optimisation
            kind = S.surrogate.kind
            fs = out.rsm_factors
            resp = out.surrogate_responses
            objs = []
            for o in op.objectives:
                if o.kind == "relative_error":
                    t = o.target if o.target is not None else _target(study, o.response)
                    objs.append(O.target(o.response, t))
                elif o.kind == "minimize":
                    objs.append(O.minimize(o.response))
                else:
                    objs.append(O.maximize(o.response))
            box = {f: (float(df_min), float(df_max)) for f, df_min, df_max in
                   zip(fs, out.tables["response_surface"][fs].min(), out.tables["response_surface"][fs].max())}
            if op.bounds:
                box.update({study.parameter(k).name: tuple(map(float, v)) for k, v in op.bounds.items()})
            fixed = {f: lo for f, (lo, hi) in box.items() if lo == hi}
            box = {f: b for f, b in box.items() if f not in fixed}
            out.optimisation = optimize(out.surrogates[kind], fs, resp, objs, box, fixed=fixed,
                                        pop=op.population, gen=op.generations, seed=op.seed,
                                        choose=op.compromise, weights=op.weights)
            ch = out.optimisation.chosen
            out.verified_points = [{f: float(ch[f]) for f in fs}]
            so = out.optimisation.surrogate
            reach = _reach(study, out, prog, "response_surface", so.predict, fs, resp, box,
                           fixed, out.tables["response_surface"],
                           targets={o.response: o.target for o in objs if o.sense == "target"})
            out.warnings += _point_warnings(study, out, fs)
            if reach is not None and not reach.all and op.on_unreachable == "extend":
                reach = _extend(study, out, runner, ref, store, prog, reach, objs, fs, resp,
                                fixed, op, kind)
            if reach is not None and not reach.all and op.on_unreachable in ("stop", "extend"):
                _stop_unreachable(out, prog, reach, "surrogate", "optimisation")

    # ---------------------------------------------------------------- verification
    if S.verification is not None and out.stopped is None:
        with clock("verification"):
            from calibrate.verify import LabMeasurement, compare
            vs = S.verification
            pts = list(out.verified_points)
            if out.optimisation is not None and vs.points > 1:
                par = out.optimisation.pareto
                extra = np.linspace(0, len(par) - 1, vs.points + 1)[1:].round().astype(int)
                for i in extra[: vs.points - 1]:
                    pts.append({f: float(par.iloc[i][f]) for f in out.rsm_factors})
            design = None
            if vs.data is None:
                if vs.params is None and not pts:
                    raise UserError("verification: no point to verify (no optimisation stage and no verification.params)")
                design = stage_design(study, "verification", points=pts or None)
            df = _stage_runs(study, "verification", design, runner, ref, store, prog, out,
                             replicates=vs.replicates)
            resp = list(vs.responses) or responses
            lab = {r: LabMeasurement(m.mean, m.sd, m.n) for r, m in study.measurements.items() if r in resp}
            results = []
            rows = df["row"].unique() if "row" in df.columns else [0]
            for k, row in enumerate(sorted(rows)):
                sub = df[df["row"] == row] if "row" in df.columns else df
                values = {r: sub[r].to_numpy(dtype=float) for r in resp if r in lab}
                predicted = None
                if out.adaptive is not None and k == 0:
                    predicted = {r: v for r, v in out.adaptive.predicted.items() if r in values}
                elif out.surrogates and k < len(pts):
                    X = pd.DataFrame([{f: pts[k][f] for f in out.rsm_factors}])
                    predicted = {}
                    kind = S.surrogate.kind
                    model = out.surrogates[kind]
                    sresp = out.surrogate_responses
                    if kind == "gp":
                        mu, sd = model.predict(X, return_std=True)
                        mu, sd = np.atleast_2d(mu).reshape(1, -1), np.atleast_2d(sd).reshape(1, -1)
                        predicted = {r: (float(mu[0, j]), float(sd[0, j])) for j, r in enumerate(sresp) if r in values}
                    else:
                        mu = np.asarray(model.predict(X)).reshape(1, -1)
                        predicted = {r: float(mu[0, j]) for j, r in enumerate(sresp) if r in values}
                test = "one-sample" if vs.test == "one_sample" else "welch"
                results.append(compare(values, lab, alpha=vs.alpha, test=test, predicted=predicted,
                                       tolerance_pct=vs.tolerance_pct))
            out.verification = results


def _adaptive(study, out, runner, ref, store, prog):
    """The adaptive stage: each round's runs go through the runner into the store.  A resumed
    study replays the sequence: every point it chooses again has the same key, so the store
    hands back the stored run instead of running it (only runs in flight are lost)."""
    from calibrate.adaptive import calibrate_adaptive
    from calibrate.study import RunSpec

    st = study.stages.adaptive
    bounds = {f: tuple((st.ranges or {}).get(f, study.parameter(f).range)) for f in st.factors}
    targets = {r: (m.mean, m.sd, m.n) for r, m in study.measurements.items()
               if r in study.responses}
    old = store.plan("adaptive") or {}
    specs = [RunSpec("adaptive", r["row"], r["replicate"], r["seed"], r["params"], {}, r["key"],
                     tuple(study.responses)) for r in old.get("runs", [])
             if old.get("master_seed") == study.seed]
    by_key = {sp.key: sp for sp in specs}

    def run_batch(jobs):
        wanted = []
        for p, seed in jobs:
            sp = _point_spec(study, "adaptive", len(specs), seed, p)
            if sp.key not in by_key:
                specs.append(sp)
                by_key[sp.key] = sp
            wanted.append(by_key[sp.key])
        res = runner.run(specs, ref, store, master_seed=study.seed, on_failure=study.on_failure,
                         progress=prog)
        out.failures["adaptive"] = res.failures()
        _check_builds(store, out, prog)
        results = []
        for sp in wanted:
            run = store.read("adaptive", sp.key, arrays=False)
            if run.status != "ok":
                raise UserError(f"stage adaptive: run {sp.row + 1} failed ({run.reason}); the "
                                "sequence cannot go on without it. Fix the cause and run the "
                                "study again (the stored runs are kept), or narrow the bounds")
            results.append(run.responses)
        return results

    res = calibrate_adaptive(None, bounds, targets, max_runs=st.max_runs, batch=st.batch,
                             seed=study.stage_seed("adaptive") % (2 ** 32),
                             initial=st.initial, tolerance_pct=st.tolerance_pct,
                             run_batch=run_batch)
    out.adaptive = res
    out.tables["adaptive"] = res.history
    out.rsm_factors = list(st.factors)
    out.verified_points = [dict(res.chosen)]
    prog.message(f"adaptive: {res.n_runs} runs ({res.stopped}); predicted compromise "
                 + ", ".join(f"{f} = {v:.4g}" for f, v in res.chosen.items()))
    reach = res.reachability
    out.reachability["adaptive"] = reach
    prog.message(f"adaptive: reachability: {reach.summary()}")
    for w in reach.warnings:
        prog.message(f"adaptive: warning: {w}")
    for f, v in res.chosen.items():
        lo, hi = bounds[f]
        if v <= lo + 1e-3 * (hi - lo) or v >= hi - 1e-3 * (hi - lo):
            out.warnings.append(f"the chosen {f} = {v:.4g} sits on a bound of the search "
                                f"({lo:.4g}..{hi:.4g}): the optimum may lie beyond it")
    if not reach.all and st.on_unreachable == "stop":
        _stop_unreachable(out, prog, reach, "Gaussian processes", "adaptive")


def _point_spec(study, stage, row, seed, point):
    """The run spec of one point (parameter name -> value, units typed; the others held)."""
    from calibrate.study import RunSpec, run_key

    values = {p.name: p.hold for p in study.parameters}
    values.update({k: float(v) for k, v in point.items()})
    params = study.lab_params(values)
    return RunSpec(stage, row, 0, seed, params, values, run_key(stage, params, 0, seed),
                   tuple(study.responses))


def _point_specs(study, stage, points):
    """Run specs of given points, seeds derived from the master seed."""
    from calibrate.study import derive_seed

    return [_point_spec(study, stage, i, derive_seed(study.seed, stage, i, 0), pt)
            for i, pt in enumerate(points)]


def _run_points(study, stage, points, runner, ref, store, prog, out):
    specs = _point_specs(study, stage, points)
    res = runner.run(specs, ref, store, master_seed=study.seed, on_failure=study.on_failure,
                     progress=prog)
    out.failures[stage] = res.failures()
    _check_builds(store, out, prog)
    df = res.ok_table()
    if df.empty:
        raise UserError(f"stage {stage}: every run failed")
    out.tables[stage] = df
    return df


def _extend(study, out, runner, ref, store, prog, reach, objs, fs, resp, fixed, op, kind):
    """on_unreachable: extend.  From the point best for all targets at once, a path down the
    gradient of the surrogate's worst scaled error (max |y_i - t_i| / tol_i) in coded units,
    within the study's limits; a rotatable central composite around the path's best run; the
    quadratic (and GP) refitted there, NSGA-II over it and the reachability judged again."""
    from calibrate.analysis import analyze_table
    from calibrate.design import ccd_alpha, central_composite
    from calibrate.objectives import fit_surrogate
    from calibrate.optimize import optimize
    from calibrate.reachability import default_tolerance

    ex = op.extend
    free = [f for f in fs if f not in fixed]
    rsm = out.surrogates["quadratic"]
    centre = dict(zip(fs, map(float, rsm.center_)))
    half = dict(zip(fs, map(float, rsm.half_range_)))
    limits = {f: tuple(ex["limits"].get(f, study.parameter(f).range)) for f in free}
    targets = {o.response: o.target for o in objs if o.sense == "target"}
    tol = {r: default_tolerance(t, getattr(study.measurements.get(r), "sd", None))
           for r, t in targets.items()}
    so = out.optimisation.surrogate
    ridx = [so.responses.index(r) for r in targets]
    tv = np.array(list(targets.values()))
    tl = np.array([tol[r] for r in targets])

    def full(u):                       # coded free coordinates -> actual, all factors
        x = {f: fixed.get(f, centre[f]) for f in fs}
        for f, v in zip(free, u):
            x[f] = centre[f] + v * half[f]
        return np.array([[x[f] for f in fs]])

    def score(u):
        y = so.predict(full(u))[0]
        return float(np.max(np.abs(y[ridx] - tv) / tl))

    u0 = np.array([(reach.joint_point[f] - centre[f]) / half[f] for f in free])
    eps = 1e-3
    grad = np.array([(score(u0 + eps * e) - score(u0 - eps * e)) / (2 * eps)
                     for e in np.eye(len(free))])
    if not np.linalg.norm(grad) > 0:
        out.notes.append("extension: the surrogate's worst error is flat at the best point; "
                         "no direction to extend in")
        return reach
    d = -grad / np.linalg.norm(grad)
    path = []
    for k in range(1, ex["steps"] + 1):
        u = u0 + k * ex["step"] * d
        pt = {f: float(np.clip(centre[f] + v * half[f], *limits[f])) for f, v in zip(free, u)}
        if not path or any(abs(pt[f] - path[-1][f]) > 1e-12 for f in free):
            path.append(pt)
    prog.message("extension: a path of " + str(len(path)) + " runs toward the targets from "
                 + ", ".join(f"{f} = {reach.joint_point[f]:.4g}" for f in free))
    dp = _run_points(study, "extend_path", [{**fixed, **p} for p in path], runner, ref, store,
                     prog, out)
    obs = np.max(np.abs(dp[list(targets)].to_numpy(float) - tv) / tl, axis=1)
    best = dp.iloc[int(np.argmin(obs))]
    alpha = ccd_alpha(len(free), "rotatable") if len(free) >= 2 else 1.0
    ranges = {}
    for f in free:
        lo, hi = limits[f]
        h = min(half[f], (hi - lo) / (2 * alpha))
        c = float(np.clip(float(best[f]), lo + alpha * h, hi - alpha * h))
        ranges[f] = (c - h, c + h)
    if len(free) < 2:
        raise UserError("optimisation.on_unreachable: extend needs two or more free factors "
                        "(a central composite)")
    design = central_composite(ranges, alpha="rotatable", center=ex["center"])
    pts = [{**fixed, **{f: float(r[f]) for f in free}} for _, r in design.iterrows()]
    df = _run_points(study, "extend_surface", pts, runner, ref, store, prog, out)
    out.tables["response_surface_first"] = out.tables["response_surface"]
    out.reachability["response_surface_first"] = reach
    out.tables["response_surface"] = df
    model = "reduced" if study.stages.surrogate.model == "reduced" else "quadratic"
    res, rsm_new = analyze_table(df, free, resp, model=model, surrogate="gp",
                                 where="extension: ", seed=study.stage_seed("surrogate") % (2 ** 31))
    out.analysis["response_surface"] = res
    out.surrogates["quadratic"] = rsm_new
    out.surrogates["gp"] = fit_surrogate(df, free, resp, surrogate="gp",
                                         seed=study.stage_seed("surrogate") % (2 ** 31))
    out.rsm_factors = free
    box = {f: (ranges[f][0] - (alpha - 1) * (ranges[f][1] - ranges[f][0]) / 2,
               ranges[f][1] + (alpha - 1) * (ranges[f][1] - ranges[f][0]) / 2) for f in free}
    out.optimisation = optimize(out.surrogates[kind], free, resp, objs, box,
                                pop=op.population, gen=op.generations, seed=op.seed,
                                choose=op.compromise, weights=op.weights)
    ch = out.optimisation.chosen
    out.verified_points = [{f: float(ch[f]) for f in free}]
    out.notes.append("extension: the targets were out of reach of the first response surface; "
                     f"a path of {len(dp)} runs and a central composite of {len(df)} runs "
                     "around its best run ("
                     + ", ".join(f"{f} {a:.4g}..{b:.4g}" for f, (a, b) in ranges.items())
                     + ") gave the surface the optimum comes from")
    new = _reach(study, out, prog, "response_surface", out.optimisation.surrogate.predict, free,
                 resp, box, {}, df, targets=targets)
    out.warnings = [w for w in out.warnings if not w.startswith("the chosen ")]
    out.warnings += _point_warnings(study, out, free)
    return new


def _stop_unreachable(out, prog, reach, models: str, stage: str) -> None:
    out.stopped = (f"the targets cannot be reached together inside the bounds by the {models} "
                   f"({reach.summary()}); verification not run. Widen the parameter ranges, add "
                   "a parameter that moves the missing response, or change the device; set "
                   f"stages.{stage}.on_unreachable: continue to verify anyway")
    prog.message("calibrate: stopped before verification: " + out.stopped)


def _predictor(model, fs):
    """``predict(X)`` of actual-unit arrays for a model fitted on named columns."""
    def predict(X):
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return np.asarray(model.predict(pd.DataFrame(X, columns=fs)), dtype=float).reshape(len(X), -1)
    return predict


def _reach(study, out, prog, stage, predict, factors, responses, box, fixed, data, targets=None):
    """Reachability of the study's targets by a stage's model; said at once and kept."""
    from calibrate.reachability import assess, default_tolerance

    if targets is None:
        targets = {r: m.mean for r, m in study.measurements.items() if r in responses}
    targets = {r: t for r, t in targets.items() if r in responses and t is not None}
    if not targets:
        return None
    tol = {r: default_tolerance(t, getattr(study.measurements.get(r), "sd", None))
           for r, t in targets.items()}
    free_box = {f: b for f, b in box.items() if f not in fixed}
    reach = assess(predict, list(factors), free_box, targets, tol, fixed=fixed,
                   responses=list(responses), data=data, seed=study.stage_seed(stage) % (2 ** 31))
    out.reachability[stage] = reach
    prog.message(f"{stage}: reachability: {reach.summary()}")
    for w in reach.warnings:
        prog.message(f"{stage}: warning: {w}")
    return reach


def _point_warnings(study, out, fs) -> list[str]:
    """The chosen point outside the design's ranges or on a bound of the search."""
    msgs = []
    df = out.tables.get("response_surface")
    ch = out.optimisation.chosen
    for f in fs:
        x = float(ch[f])
        lo, hi = float(df[f].min()), float(df[f].max())
        if x < lo - 1e-12 * max(1.0, abs(lo)) or x > hi + 1e-12 * max(1.0, abs(hi)):
            msgs.append(f"the chosen {f} = {x:.4g} lies outside the design's range "
                        f"{lo:.4g}..{hi:.4g}: the surrogate extrapolates there")
        b = out.optimisation.bounds.get(f)
        if b is not None:
            span = b[1] - b[0]
            if x <= b[0] + 1e-3 * span or x >= b[1] - 1e-3 * span:
                msgs.append(f"the chosen {f} = {x:.4g} sits on a bound of the search "
                            f"({b[0]:.4g}..{b[1]:.4g}): the optimum may lie beyond it")
    return msgs


def _ranges_from_path(study, df, sa):
    """Response-surface ranges from the path: the two steps whose mean responses bracket the
    target, else the best step and its neighbours."""
    resp = sa.response
    fs = [study.parameter(f).name for f in (sa.direction if isinstance(sa.direction, dict) else
                                            (sa.factors if sa.factors != "significant" else []))]
    key = "row" if "row" in df.columns else "run_id"
    g = df.groupby(key)
    steps = g.first().sort_index()
    y = g[resp].mean().sort_index().to_numpy()
    varying = [c for c in study.factor_ranges() if c in steps.columns and steps[c].nunique() > 1]
    fs = fs or varying
    target = _target(study, resp)
    k = None
    if target is not None and sa.sense == "toward_target":
        for i in range(len(y) - 1):
            if (y[i] - target) * (y[i + 1] - target) <= 0:
                k = (i, i + 1)
                break
        if k is None:
            b = int(np.argmin(np.abs(y - target)))
            k = (max(b - 1, 0), min(b + 1, len(y) - 1))
    else:
        b = int(np.argmax(y) if sa.sense != "descent" else np.argmin(y))
        k = (max(b - 1, 0), min(b + 1, len(y) - 1))
    out = {}
    for f in varying:
        a, c = float(steps[f].iloc[k[0]]), float(steps[f].iloc[k[1]])
        out[f] = (min(a, c), max(a, c))
    return out


# ====================================================================== report
def _fig(plot) -> bytes:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig = plt.figure(figsize=(5.2, 4.0))
    plot(fig)
    return figure_png(fig)


def write_study_report(study, out: StudyOutcome):
    """Save the report content of a study outcome and build report.html / report.md."""
    import tempfile

    from calibrate.analysis import format_report
    S = study.stages
    sections = [_verdict_section(study, out)]
    par = pd.DataFrame([{"name": p.name, "symbol": p.symbol, "maps to": p.maps_to, "unit": p.unit,
                         "low": p.low, "high": p.high, "hold": p.hold} for p in study.parameters])
    meas = pd.DataFrame([{"response": m.response, "mean": m.mean, "sd": m.sd, "n": m.n}
                         for m in study.measurements.values()])
    paras = [study.description or "", f"Study file: {study.path}. Master seed {study.seed}.",
             f"Lab test: {study.labtest.name or 'none (all stages read data)'}; settings: "
             + (", ".join(f"{k} = {v}" for k, v in study.labtest.settings.items()) or "the test's defaults")
             + "; fidelity: " + ("reduced (below)" if study.fidelity else "full") + ".",
             f"Stages run: {', '.join(S.enabled())}."]
    if study.fidelity:
        paras.append("Reduced fidelity (stated by the study): " + ", ".join(f"{k} = {v}" for k, v in study.fidelity.items())
                     if isinstance(study.fidelity, dict) else str(study.fidelity))
    sections.append(Section("Study", paragraphs=[p for p in paras if p] + list(out.notes),
                            tables=[Table("Parameters", par), Table("Lab measurements", meas)]))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for stage in ("screening", "steepest_ascent", "response_surface_first", "extend_path",
                      "response_surface", "verification"):
            df = out.tables.get(stage)
            if df is None:
                continue
            cols = [c for c in df.columns if c in ("row", "replicate", "run_id")] + \
                   [p.name for p in study.parameters if p.name in df.columns] + \
                   [r for r in study.responses if r in df.columns]
            titles = {"response_surface_first": "Response surface before the extension",
                      "extend_path": "Extension path (toward the targets)"}
            if stage == "response_surface" and "response_surface_first" in out.tables:
                titles["response_surface"] = "Response surface (after the extension)"
            sec = Section(titles.get(stage, stage.replace("_", " ").capitalize()),
                          tables=[Table(f"{stage} runs (successful)", df[cols])])
            fails = out.failures.get(stage) or []
            if fails:
                sec.tables.append(Table("Failed runs (left out of every fit)",
                                        pd.DataFrame(fails, columns=["run", "reason"])))
            if stage == "screening" and "screening" in out.analysis:
                res = out.analysis["screening"]
                sec.paragraphs.append("Significant factors: " + (", ".join(out.significant) or "none"))
                from calibrate.analysis import write_plots as ap
                fs = [study.parameter(f).name for f in S.screening.factors]
                for resp in study.responses:
                    eff = res[resp].get("effects")
                    if eff:
                        sec.tables.append(Table(f"Effects on {resp}", pd.DataFrame(eff).T.reset_index().rename(columns={"index": "factor"})))
                from calibrate.analysis import analyze_table
                _, rsm = analyze_table(df, fs, list(study.responses), model="linear")
                for p in ap(res, rsm, df, fs, list(study.responses), tmp / "screen"):
                    if "effects_pareto" in p.name:
                        sec.figures.append(Figure(f"screening_{p.stem}", f"Pareto chart of effects ({p.stem.split('_')[0]})", _png_file(p)))
            if stage == "steepest_ascent" and out.rsm_ranges:
                sec.paragraphs.append("Response-surface ranges from the path: " + ", ".join(
                    f"{f} {a:g} to {b:g}" for f, (a, b) in out.rsm_ranges.items()))
            if stage == "response_surface" and "response_surface" in out.analysis:
                res = out.analysis["response_surface"]
                sec.blocks.append(format_report(res))
                from calibrate.analysis import write_plots as ap
                fs = out.rsm_factors
                resp = out.surrogate_responses
                chosen = out.verified_points[0] if out.verified_points else None
                targets = {r: m.mean for r, m in study.measurements.items()}
                for p in ap(res, out.surrogates["quadratic"], df, fs, resp, tmp / "rsm",
                            chosen=chosen, targets=targets):
                    if "contour" in p.name:
                        r_name = next((r for r in resp if p.stem.startswith(f"{r}_contour")), p.stem)
                        sec.figures.append(Figure(
                            f"rsm_{p.stem}", f"Quadratic response surface of {r_name}: the design "
                            "runs (dots), the chosen point (star) and the lab value (red line)",
                            _png_file(p)))
                    elif "predicted_vs_observed" in p.name:
                        sec.figures.append(Figure(f"rsm_{p.stem}", f"Quadratic: predicted vs observed ({p.stem.split('_')[0]})", _png_file(p)))
                sec.figures += _gp_figures(out, df, fs, resp)
            if stage == "verification" and out.verification:
                for k, v in enumerate(out.verification):
                    pt = out.verified_points[k] if k < len(out.verified_points) else {}
                    sec.tables.append(Table(f"Verification at {', '.join(f'{a} = {b:.4g}' for a, b in pt.items()) or 'the given point'}",
                                            v.table.reset_index() if v.table.index.name else v.table))
                sec.figures += _pile_images(study, out)
            sections.append(sec)
        if out.adaptive is not None:
            sections.append(_adaptive_section(study, out))
        if out.optimisation is not None:
            from calibrate.optimize import write_plots as op_plots
            r = out.optimisation
            sec = Section("Optimisation (NSGA-II)", paragraphs=[
                f"Population {r.pop}, generations {r.gen}, seed {r.seed}, {r.n_eval} evaluations "
                f"in {r.seconds:.1f} s; compromise rule {r.rule}; surrogate {S.surrogate.kind}."] + list(r.warnings))
            ch = r.chosen
            sec.tables.append(Table("Chosen compromise", pd.DataFrame([ch]).reset_index(drop=True)))
            sec.tables.append(Table("Pareto set (every 10th point)", r.pareto.iloc[::10].reset_index(drop=True)))
            for p in op_plots(r, tmp / "opt"):
                sec.figures.append(Figure(f"opt_{p.stem}", p.stem.replace("_", " "), _png_file(p)))
            sections.append(sec)
    t = pd.DataFrame([{"stage": k, "wall s": round(v, 2)} for k, v in out.timings.items()])
    sections.append(Section("Time per stage", tables=[Table("Wall time", t)]))
    save_sections(study.output, f"Calibration report: {study.name}", sections)
    return build_report(study.output)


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


def _adaptive_section(study, out) -> Section:
    """The adaptive stage's rounds: the runs on the parameter plane, the models' predicted
    responses with the targets, and the convergence of the predicted error."""
    res = out.adaptive
    fs = list(res.bounds)
    sec = Section("Adaptive design (Gaussian processes choose the runs)", paragraphs=[
        f"{res.n_runs} DEM runs in {int(res.history['round'].max()) + 1} rounds "
        f"({int((res.history['round'] == 0).sum())} space-filling, then up to "
        f"{study.stages.adaptive.batch} a round); stopped: "
        + ("the models' compromise met every target within "
           f"{study.stages.adaptive.tolerance_pct:g} % with a small enough uncertainty"
           if res.stopped == "converged" else f"at max_runs = {study.stages.adaptive.max_runs}")
        + ". Predicted compromise: " + ", ".join(f"{f} = {v:.4g}" for f, v in res.chosen.items())
        + "; predicted there: " + ", ".join(f"{r} {m:.4g} +/- {sd:.2g}"
                                            for r, (m, sd) in res.predicted.items()) + "."])
    cols = ["run", "round"] + fs + list(res.targets) + ["seed"]
    sec.tables.append(Table("Runs of the adaptive design", res.history[cols]))
    sec.tables.append(Table("Rounds: the best predicted worst relative error and its 95 % "
                            "half-width", res.rounds))
    H = res.history

    def convergence(fig):
        ax = fig.add_subplot(111)
        R = res.rounds
        ax.errorbar(R["runs"], R["best_predicted_error_pct"], yerr=R["half_width_pct"], fmt="o-",
                    capsize=3, label="best predicted worst relative error (95 % half-width)")
        ax.axhline(study.stages.adaptive.tolerance_pct, color="red", ls="--", lw=1,
                   label=f"tolerance {study.stages.adaptive.tolerance_pct:g} %")
        ax.set_xlabel("DEM runs")
        ax.set_ylabel("relative error (%)")
        ax.legend(fontsize=8)
    sec.figures.append(Figure("adaptive_convergence", "Convergence: the models' best predicted "
                              "worst relative error against the runs made", _fig(convergence)))
    if len(fs) >= 2:
        fi, fj = fs[0], fs[1]
        lo, hi = np.array([res.bounds[f][0] for f in fs]), np.array([res.bounds[f][1] for f in fs])
        gi, gj = np.linspace(lo[0], hi[0], 61), np.linspace(lo[1], hi[1], 61)
        xi, xj = np.meshgrid(gi, gj)
        X = np.tile([res.chosen[f] for f in fs], (xi.size, 1))
        X[:, 0], X[:, 1] = xi.ravel(), xj.ravel()
        mu, _ = res.predict(X)
        for k, r in enumerate(res.targets):
            z = mu[:, k].reshape(xi.shape)
            t = res.targets[r][0]

            def plane(fig, z=z, t=t, r=r):
                ax = fig.add_subplot(111)
                cs = ax.contourf(xi, xj, z, levels=15, cmap="viridis")
                fig.colorbar(cs, ax=ax, label=f"predicted {r}")
                if z.min() <= t <= z.max():
                    ax.contour(xi, xj, z, levels=[t], colors="red", linewidths=1.5)
                    ax.plot([], [], "r-", label=f"lab {t:g}")
                ax.scatter(H[fi], H[fj], c=H["round"], cmap="autumn", edgecolors="k", s=30,
                           zorder=3, label="runs (colour: round)")
                ax.scatter([res.chosen[fi]], [res.chosen[fj]], marker="*", s=220, c="white",
                           edgecolors="k", zorder=4, label="predicted compromise")
                ax.set_xlabel(fi)
                ax.set_ylabel(fj)
                ax.legend(loc="upper left", fontsize=7, framealpha=0.85)
            sec.figures.append(Figure(f"adaptive_{r}", f"Gaussian process of {r} over {fi} and "
                                      f"{fj}: the runs by round, the lab value (red) and the "
                                      "predicted compromise (star)", _fig(plane)))
    return sec


def _gp_figures(out, df, fs, resp):
    """GP leave-one-out predicted vs observed (in-sample a GP interpolates: says nothing)."""
    from surrogates.gp import GaussianProcessSurrogate
    figs = []
    X = df[fs].to_numpy(dtype=float)
    for j, r in enumerate(resp):
        y = df[r].to_numpy(dtype=float)
        pred = np.empty_like(y)
        for i in range(len(y)):
            keep = np.arange(len(y)) != i
            gp = GaussianProcessSurrogate(n_restarts_optimizer=0, random_state=0).fit(X[keep], y[keep])
            pred[i] = float(np.ravel(gp.predict(X[i:i + 1]))[0])

        def plot(fig, y=y, pred=pred, r=r):
            ax = fig.add_subplot(111)
            ax.plot(y, pred, "o")
            lo, hi = min(y.min(), pred.min()), max(y.max(), pred.max())
            ax.plot([lo, hi], [lo, hi], "k--", lw=1)
            ax.set_xlabel(f"observed {r}")
            ax.set_ylabel(f"GP leave-one-out prediction of {r}")
        figs.append(Figure(f"gp_{r}_loo", f"Gaussian process: leave-one-out predicted vs observed ({r})", _fig(plot)))
    return figs


def _pile_images(study, out):
    """The images the lab test saved in the verification runs (piles with fitted lines)."""
    from calibrate.store import ResultStore
    figs = []
    try:
        store = ResultStore(study.output, mode="r")
    except Exception:       # a data-only verification has no store entries
        return figs
    try:
        done = store.completed("verification")
        for key in list(done)[:6]:
            run = store.read("verification", key, arrays=True)
            for name, png in (run.images or {}).items():
                data = png if isinstance(png, (bytes, bytearray)) else bytes(np.asarray(png, dtype=np.uint8))
                figs.append(Figure(f"pile_{run.row}_{run.replicate}_{name}",
                                   f"verification row {run.row + 1} replicate {run.replicate + 1}: {name}", data))
    finally:
        store.close()
    return figs


def format_timings(out: StudyOutcome) -> str:
    total = sum(out.timings.values())
    lines = [f"  {k:18s} {v:8.1f} s" for k, v in out.timings.items()]
    return "time per stage:\n" + "\n".join(lines) + f"\n  {'total':18s} {total:8.1f} s"
