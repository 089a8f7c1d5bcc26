"""Verification: DEM re-runs with new seeds at the chosen point(s) (the compromise, more
Pareto points, the adaptive stage's compromise, or given ``params``), t-tests against the lab."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibrate.errors import UserError
from calibrate.stages.reading import DataSource

KEYS = {"skip": "", "replicates": "", "alpha": "", "test": "", "points": "", "params": "",
        "responses": "", "data": "", "tolerance_pct": "", "refine": ""}
RUNS_LAB_TESTS = True
REPORT_TABLES = ("verification",)         # its runs, a report section each


def responses(study, st) -> tuple[str, ...]:
    """The responses its runs measure: those it compares with the lab."""
    return st.responses


def data_factors(study, st, columns) -> list[str]:
    """The parameter columns of its data file: every study parameter the file has (the
    point may be given in any of them)."""
    return [p.name for p in study.parameters if p.name in columns]


@dataclass(frozen=True)
class VerificationStage:
    """DEM re-runs at the chosen point(s): ``replicates`` (new seeds), t-test ``test``
    (welch | one_sample) at ``alpha``; ``points`` Pareto points; ``params`` a given point."""

    replicates: int
    alpha: float
    test: str
    points: int
    params: dict | None
    responses: tuple[str, ...]
    data: DataSource | None = None
    tolerance_pct: float = 3.0
    refine: int = 0
    name: str = "verification"


Stage = VerificationStage


def parse(ctx, raw) -> VerificationStage | None:
    """``stages.verification`` (None when skipped)."""
    rd, measurements = ctx.rd, ctx.measurements
    path, s, skip, _ = ctx.common("verification", raw, KEYS)
    if skip:
        return None
    reps = rd.integer(f"{path}.replicates", s.get("replicates", 5), 2, 1000)
    alpha = rd.number(f"{path}.alpha", s.get("alpha", 0.05), 0.0, 1.0, True, True)
    test = rd.text(f"{path}.test", s.get("test", "welch"), ("welch", "one_sample"))
    points = rd.integer(f"{path}.points", s.get("points", 1), 1, 100)
    params = None
    if "params" in s:
        pm = rd.mapping(f"{path}.params", s["params"], {n: "" for n in ctx.names})
        params = {}
        for n, v in pm.items():
            params[n] = rd.number(f"{path}.params.{n}", v, unit=ctx.parameter(n).unit)
    elif "optimization" not in ctx.read and "adaptive" not in ctx.read:
        raise rd.error(path, "nothing to verify: the optimization stage is skipped and no "
                       "params are given", "params: {name: value}, or an optimization "
                       "or adaptive stage")
    resp = rd.name_list(f"{path}.responses", s["responses"], ctx.responses, "responses") \
        if "responses" in s else tuple(r for r in ctx.responses if r in measurements)
    for i, r in enumerate(resp):
        if r not in measurements:
            raise rd.error(f"{path}.responses[{i}]", f"no measurement of {r!r} to compare "
                           "with (key measurements)", ", ".join(measurements) or "none")
    if not resp:
        raise rd.error(path, "no response has a measurement to verify against",
                       "a measurements entry")
    data = ctx.data_source(f"{path}.data", s.get("data"))
    tol = rd.number(f"{path}.tolerance_pct", s.get("tolerance_pct", 3.0), 0.0, 100.0,
                    True, True)
    refine = rd.integer(f"{path}.refine", s.get("refine", 0), 0, 10)
    if refine:
        why = ("a given point (params)" if params is not None else
               "a data file" if data is not None else
               "more than one point" if points > 1 else
               "no optimization or adaptive stage"
               if "optimization" not in ctx.read and "adaptive" not in ctx.read else None)
        if why is not None:
            raise rd.error(f"{path}.refine", f"refine chooses the point again from the "
                           f"design's runs and the verification runs; here it has {why}",
                           "refine: 0, or one point from the optimization or adaptive stage")
    return VerificationStage(reps, alpha, test, points, params, resp, data, tol, refine)


def design(study, st, given):
    """One row per point: the study's ``params``, else ``given.points``; the other
    parameters held."""
    import pandas as pd

    pts = [st.params] if st.params is not None else given.points
    if not pts:
        raise UserError(f"stage {given.stage}: pass points=[{{name: value}}, ...] (the chosen "
                        "parameters)")
    names = [p.name for p in study.parameters]
    rows = []
    for pt in pts:
        pt = {study.parameter(k).name: float(v) for k, v in pt.items()}
        rows.append({n: pt.get(n, study.parameter(n).hold) for n in names})
    df = pd.DataFrame(rows)
    df.insert(0, "run_id", np.arange(1, len(df) + 1))
    return df


def describe(study, st) -> str:
    pt = "the given point" if st.params else (
        "the adaptive stage's compromise" if study.stages.adaptive is not None
        else f"{st.points} Pareto point(s)")
    text = f"{st.replicates} replicates at {pt}, {st.test} t-test at alpha {st.alpha:g}"
    if st.refine:
        text += (f"; if it does not verify, up to {st.refine} more point(s) chosen again with "
                 "the verification runs as data, each verified by new replicates")
        if study.stages.adaptive is not None:
            text += " (the adaptive stage's Gaussian processes fitted again to its runs and them)"
    return text


def planned_runs(study, st) -> int | str:
    return st.replicates * (1 if st.params else st.points)


def run(ctx, vs) -> None:
    """Re-run the chosen points with new seeds and compare each with the lab."""
    from calibrate.study import stage_design
    from calibrate.verify import LabMeasurement, compare

    study, out = ctx.study, ctx.out
    pts = list(out.verified_points)
    if out.optimization is not None and vs.points > 1:
        par = out.optimization.pareto
        extra = np.linspace(0, len(par) - 1, vs.points + 1)[1:].round().astype(int)
        for i in extra[: vs.points - 1]:
            pts.append({f: float(par.iloc[i][f]) for f in out.rsm_factors})
    design_table = None
    if vs.data is None:
        if vs.params is None and not pts:
            raise UserError("verification: no point to verify (no optimization stage and no verification.params)")
        design_table = stage_design(study, "verification", points=pts or None)
    df = ctx.stage_runs("verification", design_table, replicates=vs.replicates)
    resp = list(vs.responses) or list(study.responses)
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
            predicted = _surrogate_prediction(study, out, pts[k], values)
        results.append(compare(values, lab, alpha=vs.alpha, test=vs.test, predicted=predicted,
                               tolerance_pct=vs.tolerance_pct))
    if vs.refine and not results[0].passed:
        results[0] = _refine(ctx, vs, lab, resp, df, pts[0], results[0])
    out.verification = results


def _refine(ctx, vs, lab, resp, first_runs, first_point, first):
    """``refine``: a failed verification's runs are data at its point.  They join the
    response-surface runs, the surrogates are fitted again, NSGA-II chooses again, and new
    replicates (new seeds) verify there; at most ``refine`` times, until one verifies.  After
    the adaptive stage they join its runs instead, and its Gaussian processes, fitted again,
    choose their compromise again (:func:`calibrate.adaptive.choose_again`).  Each round's
    t-test is on its own runs only; the report and ``summary.json`` list every round (a point
    that verifies after k failed ones was looked for k + 1 times)."""
    import pandas as pd

    from calibrate.verify import compare

    study, out = ctx.study, ctx.out
    rounds = [{"stage": "verification", "point": dict(first_point), "result": first,
               "runs": first_runs}]
    adaptive = out.adaptive is not None
    data = [first_runs] if adaptive else [out.tables["response_surface"], first_runs]
    result, point = first, first_point
    choose = _choose_again_adaptive if adaptive else _choose_again_nsga
    verified = [r for r in resp if r in lab]
    for k in range(1, vs.refine + 1):
        table = pd.concat(data, ignore_index=True)
        point, predicted, n_data = choose(ctx, table, k, verified)
        stage = f"verification_refine_{k}"
        ctx.prog.message(f"verification: refine {k} of {vs.refine}: the {n_data} runs so far "
                         f"choose {', '.join(f'{f} = {v:.4g}' for f, v in point.items())}; {vs.replicates} new replicates there")
        runs = ctx.run_points(stage, [point] * vs.replicates)
        values = {r: runs[r].to_numpy(dtype=float) for r in verified}
        result = compare(values, lab, alpha=vs.alpha, test=vs.test, predicted=predicted,
                         tolerance_pct=vs.tolerance_pct)
        rounds.append({"stage": stage, "point": point, "result": result, "runs": runs})
        data.append(runs)
        if result.passed:
            break
    out.verification_rounds = rounds
    out.verified_points = [point] + list(out.verified_points[1:])
    return result


def _choose_again_nsga(ctx, table, k, verified) -> tuple[dict, dict, int]:
    """The surrogates fitted again to ``table`` (the response-surface runs and the
    verification runs so far), NSGA-II's compromise on them (they replace the first fit's in
    ``out``: the report's search is the last round's); (point, what the surrogate predicts
    there for the ``verified`` responses, the runs the choice saw)."""
    from calibrate.optimize import optimize
    from calibrate.stages.optimization import objectives_of, response_units, search_box
    from calibrate.stages.surrogate import fit_gp, fit_quadratic

    study, out = ctx.study, ctx.out
    op, su = study.stages.optimization, study.stages.surrogate
    fs, sresp = out.rsm_factors, out.surrogate_responses
    _, quad = ctx.fit_or_say_failures("response_surface", lambda: fit_quadratic(
        study, su, table, fs, sresp, f"verification refine {k}: "))
    out.surrogates = {"quadratic": quad, "gp": fit_gp(study, table, fs, sresp)}
    box, fixed = search_box(study, out, op)
    out.optimization = optimize(out.surrogates[su.kind], fs, sresp, objectives_of(study, op),
                                box, fixed=fixed, population=op.population,
                                generations=op.generations, seed=op.seed,
                                compromise=op.compromise, weights=op.weights,
                                units=response_units(study))
    point = {f: float(out.optimization.chosen[f]) for f in fs}
    return point, _surrogate_prediction(study, out, point, verified), len(table)


def _choose_again_adaptive(ctx, table, k, verified) -> tuple[dict, dict, int]:
    """The adaptive stage's compromise chosen again with the verification runs so far as data
    beside its own runs; (point, response -> (mean, sd) predicted there for the ``verified``
    responses, the runs the choice saw).  ``out.adaptive`` stays the stage's sequence (its
    report section is the sequence's)."""
    from calibrate.adaptive import choose_again

    study, out = ctx.study, ctx.out
    again = choose_again(out.adaptive, table, study.stage_seed("adaptive") % (2 ** 32))
    predicted = {r: v for r, v in again.predicted.items() if r in verified}
    return dict(again.chosen), predicted, int((again.history["status"] == "ok").sum()) + len(table)


def _surrogate_prediction(study, out, point, values) -> dict:
    """What the optimized surrogate predicts at ``point`` for the verified responses (the
    GP with its sd)."""
    import pandas as pd

    X = pd.DataFrame([{f: point[f] for f in out.rsm_factors}])
    kind = study.stages.surrogate.kind
    model = out.surrogates[kind]
    sresp = out.surrogate_responses
    if kind == "gp":
        mu, sd = model.predict(X, return_std=True)
        mu, sd = np.atleast_2d(mu).reshape(1, -1), np.atleast_2d(sd).reshape(1, -1)
        return {r: (float(mu[0, j]), float(sd[0, j])) for j, r in enumerate(sresp) if r in values}
    mu = np.asarray(model.predict(X)).reshape(1, -1)
    return {r: float(mu[0, j]) for j, r in enumerate(sresp) if r in values}


def report(study, out, sec, df, tmp) -> None:
    """The verification section: a table per verified point, the images the runs saved."""
    if not out.verification:
        return
    from calibrate.report import Table

    rounds = out.verification_rounds
    if rounds:
        last = "verified" if rounds[-1]["result"].passed else "did not verify either"
        how = ("the adaptive stage's runs, its Gaussian processes were fitted again and chose "
               "their compromise again" if out.adaptive is not None else
               "the response-surface runs, the surrogates were fitted again and NSGA-II chose again")
        sec.paragraphs.append(
            f"Refine: the first point did not verify; its runs joined {how}, {len(rounds) - 1} "
            f"time(s); the last point {last}.  Each t-test is on its own point's new replicates; "
            f"{len(rounds)} points were verified in turn.")
        for i, r in enumerate(rounds[:-1], start=1):
            v = r["result"]
            sec.tables.append(Table(
                f"Verification, point {i} of {len(rounds)} (did not verify), at "
                + ", ".join(f"{a} = {b:.4g}" for a, b in r["point"].items()),
                v.table.reset_index() if v.table.index.name else v.table))
    for k, v in enumerate(out.verification):
        pt = out.verified_points[k] if k < len(out.verified_points) else {}
        sec.tables.append(Table(f"Verification at {', '.join(f'{a} = {b:.4g}' for a, b in pt.items()) or 'the given point'}",
                                v.table.reset_index() if v.table.index.name else v.table))
    sec.figures += _pile_images(study)


def _pile_images(study):
    """The images the lab test saved in the verification runs (piles with fitted lines)."""
    from calibrate.report import Figure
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
