"""Optimization: NSGA-II on the surrogates for the study's objectives, within the response
surface's box (or given bounds); the compromise point (and more Pareto points if asked) goes
on to verification.  When the surrogate cannot reach the targets together inside the box,
``on_unreachable`` stops the study, goes on, or extends the design toward the targets."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibrate.errors import UserError
from calibrate.stages.reading import MAX_SEED

KEYS = {"skip": "", "objectives": "", "population": "", "generations": "", "seed": "",
        "compromise": "", "weights": "", "bounds": "", "allow_extrapolation": "",
        "on_unreachable": "", "extend": ""}
RUNS_LAB_TESTS = False


@dataclass(frozen=True)
class Objective:
    """relative_error |y - target| / |target| * 100 % (target default: the measurement mean),
    or a response to minimize / maximize as it is."""

    response: str
    kind: str
    target: float | None = None


@dataclass(frozen=True)
class OptimizationStage:
    """NSGA-II on the surrogates: objectives, population, generations, seed, the compromise
    rule (minimax | utopia | knee | weights), bounds name -> (low, high) in units typed."""

    objectives: tuple[Objective, ...]
    population: int
    generations: int
    seed: int
    compromise: str
    weights: dict | None
    bounds: dict | None
    allow_extrapolation: bool = False
    on_unreachable: str = "stop"
    extend: dict | None = None      # on_unreachable: extend -> limits, steps, step, center
    name: str = "optimization"


Stage = OptimizationStage



def response_units(study) -> dict[str, str]:
    """Response -> unit, from the measurements' units and the lab test's ``response_units``
    (the minimax compromise compares minimised responses as they are when they share one)."""
    units = {}
    from calibrate.labtests import labtest_class

    for spec in study.labtests:
        if spec.name:
            units.update(getattr(labtest_class(spec.name), "response_units", None) or {})
    units.update({r: m.unit for r, m in study.measurements.items() if m.unit})
    return units

def parse(ctx, raw) -> OptimizationStage | None:
    """``stages.optimization`` (None when skipped)."""
    from calibrate.study import derive_seed

    rd = ctx.rd
    path, s, skip, _ = ctx.common("optimization", raw, KEYS)
    if skip:
        return None
    if "surrogate" not in ctx.read:
        raise rd.error(path, "the optimization runs on the surrogates, and the surrogate "
                       "stage is skipped", "skip: true, or a surrogate stage")
    objs = _objectives(ctx, path, s)
    pop = rd.integer(f"{path}.population", s.get("population", 200), 4, 100000)
    gen = rd.integer(f"{path}.generations", s.get("generations", 600), 1, 1000000)
    oseed = rd.integer(f"{path}.seed", s["seed"], 0, MAX_SEED) if "seed" in s \
        else derive_seed(ctx.seed, "optimization", 0, 0)
    compromise = rd.text(f"{path}.compromise", s.get("compromise", "minimax"),
                         ("minimax", "utopia", "knee", "weights"))
    weights = None
    if compromise == "weights":
        if "weights" not in s:
            raise rd.error(path, "missing key 'weights' (compromise: weights needs a weight "
                           "per objective)", "weights: {response: weight >= 0}")
        wm = rd.mapping(f"{path}.weights", s.get("weights"), {o.response: "" for o in objs},
                        required=tuple(o.response for o in objs))
        weights = {k: rd.number(f"{path}.weights.{k}", v, 0.0) for k, v in wm.items()}
        if not any(weights.values()):
            raise rd.error(f"{path}.weights", "every weight is zero", "a positive weight")
    elif "weights" in s:
        raise rd.error(f"{path}.weights", "weights go with compromise: weights",
                       "leave weights out, or compromise: weights")
    bounds = ctx.ranges_map(f"{path}.bounds", s["bounds"], allow_point=True) \
        if "bounds" in s else None
    allow = rd.boolean(f"{path}.allow_extrapolation", s["allow_extrapolation"]) \
        if "allow_extrapolation" in s else False
    on_unreach = rd.text(f"{path}.on_unreachable", s.get("on_unreachable", "stop"),
                         ("stop", "continue", "extend"))
    extend = None
    if on_unreach == "extend":
        if "extend" not in s:
            raise rd.error(path, "on_unreachable: extend needs the limits the extension "
                           "may reach (key extend)", "extend: {limits: {name: [low, "
                           "high]}, steps: 4, step: 1.0, center: 3}")
        em = rd.mapping(f"{path}.extend", s["extend"],
                        {"limits": "", "steps": "", "step": "", "center": ""},
                        required=("limits",))
        extend = {"limits": ctx.ranges_map(f"{path}.extend.limits", em["limits"]),
                  "steps": rd.integer(f"{path}.extend.steps", em.get("steps", 4), 1, 20),
                  "step": rd.number(f"{path}.extend.step", em.get("step", 1.0), 0.0, 5.0,
                                    True),
                  "center": rd.integer(f"{path}.extend.center", em.get("center", 3), 1, 20)}
    elif "extend" in s:
        raise rd.error(f"{path}.extend", "extend goes with on_unreachable: extend",
                       "leave extend out, or on_unreachable: extend")
    return OptimizationStage(tuple(objs), pop, gen, oseed, compromise, weights, bounds, allow,
                             on_unreach, extend)


def _objectives(ctx, path, s) -> list[Objective]:
    """``stages.optimization.objectives``: one per response the surrogate models."""
    rd = ctx.rd
    objs_raw = rd.sequence(f"{path}.objectives", s.get("objectives"), "a list of objectives")
    if not objs_raw:
        raise rd.error(f"{path}.objectives", "the list is empty", "at least one objective")
    objs = []
    for i, o in enumerate(objs_raw):
        opath = f"{path}.objectives[{i}]"
        om = rd.mapping(opath, o, {"response": "", "kind": "", "target": ""},
                        required=("response",))
        resp = rd.text(f"{opath}.response", om["response"], list(ctx.read["surrogate"].responses))
        kind = rd.text(f"{opath}.kind", om.get("kind", "relative_error"),
                       ("relative_error", "minimize", "maximize"))
        target = None
        if kind == "relative_error":
            if "target" in om:
                target = rd.number(f"{opath}.target", om["target"])
            elif resp in ctx.measurements:
                target = ctx.measurements[resp].mean
            else:
                raise rd.error(opath, f"missing key 'target' (no measurement of {resp!r})",
                               "a number, or a measurements entry")
            if target == 0:
                raise rd.error(f"{opath}.target", "a relative error needs a target other "
                               "than 0", "a non-zero number")
        elif "target" in om:
            raise rd.error(f"{opath}.target", f"a {kind} objective has no target",
                           "leave target out, or kind: relative_error")
        if any(x.response == resp for x in objs):
            raise rd.error(f"{opath}.response", f"{resp!r} has an objective already",
                           "one objective per response")
        objs.append(Objective(resp, kind, target))
    return objs


def describe(study, st) -> str:
    objs = ", ".join(f"{o.kind} {o.response}"
                     + (f" (target {o.target:g})" if o.target is not None else "")
                     for o in st.objectives)
    return (f"NSGA-II population {st.population}, {st.generations} generations, seed {st.seed}; "
            f"{objs}; compromise {st.compromise}")


def run(ctx, op) -> None:
    """NSGA-II on the surrogate of ``surrogate.kind``; the reachability of the targets, and
    what ``on_unreachable`` says when they are out of reach."""
    from calibrate.optimize import optimize

    study, out = ctx.study, ctx.out
    if not out.surrogates:
        raise UserError("optimization: needs a fitted surrogate (stages response_surface and surrogate)")
    kind = study.stages.surrogate.kind
    fs = out.rsm_factors
    resp = out.surrogate_responses
    objs = objectives_of(study, op)
    box, fixed = search_box(study, out, op)
    out.optimization = optimize(out.surrogates[kind], fs, resp, objs, box, fixed=fixed,
                                population=op.population, generations=op.generations, seed=op.seed,
                                compromise=op.compromise, weights=op.weights,
                                units=response_units(study))
    ch = out.optimization.chosen
    out.verified_points = [{f: float(ch[f]) for f in fs}]
    so = out.optimization.surrogate
    reach = ctx.reach("response_surface", so.predict, fs, resp, box, fixed,
                      out.tables["response_surface"],
                      targets={o.response: o.target for o in objs if o.sense == "target"})
    out.warnings += _point_warnings(out, fs)
    if reach is not None and not reach.all and op.on_unreachable == "extend":
        reach = _extend(ctx, reach, objs, fs, resp, fixed, op, kind)
    if reach is not None and not reach.all and op.on_unreachable in ("stop", "extend"):
        ctx.stop_unreachable(reach, "surrogate", "optimization")


def objectives_of(study, op) -> list:
    """The stage's objectives as :mod:`calibrate.objectives` builds them (a relative error's
    target: the one given, else the lab mean)."""
    from calibrate import objectives as O
    from calibrate.stages.running import target

    objs = []
    for o in op.objectives:
        if o.kind == "relative_error":
            t = o.target if o.target is not None else target(study, o.response)
            objs.append(O.target(o.response, t))
        elif o.kind == "minimize":
            objs.append(O.minimize(o.response))
        else:
            objs.append(O.maximize(o.response))
    return objs


def search_box(study, out, op) -> tuple[dict, dict]:
    """(box, fixed) of the search: the response-surface runs' ranges of its factors, or the
    stage's ``bounds``; a bound of one value holds its factor there."""
    fs = out.rsm_factors
    df = out.tables["response_surface"]
    box = {f: (float(lo), float(hi)) for f, lo, hi in zip(fs, df[fs].min(), df[fs].max())}
    if op.bounds:
        box.update({study.parameter(k).name: tuple(map(float, v)) for k, v in op.bounds.items()})
    fixed = {f: lo for f, (lo, hi) in box.items() if lo == hi}
    return {f: b for f, b in box.items() if f not in fixed}, fixed


def _point_warnings(out, fs) -> list[str]:
    """The chosen point outside the design's ranges or on a bound of the search."""
    msgs = []
    df = out.tables.get("response_surface")
    ch = out.optimization.chosen
    for f in fs:
        x = float(ch[f])
        lo, hi = float(df[f].min()), float(df[f].max())
        if x < lo - 1e-12 * max(1.0, abs(lo)) or x > hi + 1e-12 * max(1.0, abs(hi)):
            msgs.append(f"the chosen {f} = {x:.4g} lies outside the design's range "
                        f"{lo:.4g}..{hi:.4g}: the surrogate extrapolates there")
        b = out.optimization.bounds.get(f)
        if b is not None:
            span = b[1] - b[0]
            if x <= b[0] + 1e-3 * span or x >= b[1] - 1e-3 * span:
                msgs.append(f"the chosen {f} = {x:.4g} sits on a bound of the search "
                            f"({b[0]:.4g}..{b[1]:.4g}): the optimum may lie beyond it")
    return msgs


def _extend(ctx, reach, objs, fs, resp, fixed, op, kind):
    """on_unreachable: extend.  From the point best for all targets at once, a path down the
    gradient of the surrogate's worst scaled error (max |y_i - t_i| / tol_i) in coded units,
    within the study's limits; a rotatable central composite around the path's best run; the
    quadratic (and GP) refitted there, NSGA-II over it and the reachability judged again."""
    from calibrate.analysis import analyze_table
    from calibrate.design import ccd_alpha, central_composite
    from calibrate.objectives import fit_surrogate
    from calibrate.optimize import optimize
    from calibrate.reachability import default_tolerance

    study, out = ctx.study, ctx.out
    ex = op.extend
    free = [f for f in fs if f not in fixed]
    rsm = out.surrogates["quadratic"]
    centre = dict(zip(fs, map(float, rsm.center_)))
    half = dict(zip(fs, map(float, rsm.half_range_)))
    limits = {f: tuple(ex["limits"].get(f, study.parameter(f).range)) for f in free}
    targets = {o.response: o.target for o in objs if o.sense == "target"}
    tol = {r: default_tolerance(t, getattr(study.measurements.get(r), "sd", None))
           for r, t in targets.items()}
    so = out.optimization.surrogate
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
    ctx.prog.message("extension: a path of " + str(len(path)) + " runs toward the targets from "
                 + ", ".join(f"{f} = {reach.joint_point[f]:.4g}" for f in free))
    dp = ctx.run_points("extend_path", [{**fixed, **p} for p in path])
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
        raise UserError("optimization.on_unreachable: extend needs two or more free factors "
                        "(a central composite)")
    design = central_composite(ranges, alpha="rotatable", center=ex["center"])
    pts = [{**fixed, **{f: float(r[f]) for f in free}} for _, r in design.iterrows()]
    df = ctx.run_points("extend_surface", pts)
    out.tables["response_surface_first"] = out.tables["response_surface"]
    out.reachability["response_surface_first"] = reach
    out.tables["response_surface"] = df
    model = "reduced" if study.stages.surrogate.model == "reduced" else "quadratic"
    res, rsm_new = ctx.fit_or_say_failures("extend_surface", lambda: analyze_table(
        df, free, resp, model=model, surrogate="gp", where="extension: ",
        seed=study.stage_seed("surrogate") % (2 ** 31)))
    out.analysis["response_surface"] = res
    out.surrogates["quadratic"] = rsm_new
    out.surrogates["gp"] = fit_surrogate(df, free, resp, surrogate="gp",
                                         seed=study.stage_seed("surrogate") % (2 ** 31))
    out.rsm_factors = free
    box = {f: (ranges[f][0] - (alpha - 1) * (ranges[f][1] - ranges[f][0]) / 2,
               ranges[f][1] + (alpha - 1) * (ranges[f][1] - ranges[f][0]) / 2) for f in free}
    out.optimization = optimize(out.surrogates[kind], free, resp, objs, box,
                                population=op.population, generations=op.generations, seed=op.seed,
                                compromise=op.compromise, weights=op.weights,
                                units=response_units(study))
    ch = out.optimization.chosen
    out.verified_points = [{f: float(ch[f]) for f in free}]
    out.notes.append("extension: the targets were out of reach of the first response surface; "
                     f"a path of {len(dp)} runs and a central composite of {len(df)} runs "
                     "around its best run ("
                     + ", ".join(f"{f} {a:.4g}..{b:.4g}" for f, (a, b) in ranges.items())
                     + ") gave the surface the optimum comes from")
    new = ctx.reach("response_surface", out.optimization.surrogate.predict, free, resp, box, {},
                    df, targets=targets)
    out.warnings = [w for w in out.warnings if not w.startswith("the chosen ")]
    out.warnings += _point_warnings(out, free)
    return new


def report_section(study, out, tmp):
    """The optimization's section: the run, the chosen compromise, the Pareto set, its plots."""
    if out.optimization is None:
        return None
    import pandas as pd

    from calibrate.optimize import write_plots as op_plots
    from calibrate.report import Figure, Section, Table

    r = out.optimization
    rounds = out.verification_rounds
    again = ([f"The search below is the last of {len(rounds)}: verification.refine chose again "
              f"from the response-surface runs and the runs of the {len(rounds) - 1} point(s) "
              "that did not verify (the verification section lists them)."]
             if len(rounds) > 1 else [])
    sec = Section("Optimization (NSGA-II)", paragraphs=[
        f"Population {r.pop}, generations {r.gen}, seed {r.seed}, {r.n_eval} evaluations "
        f"in {r.seconds:.1f} s; compromise {r.compromise_text()}; surrogate {study.stages.surrogate.kind}."]
        + again + list(r.warnings))
    ch = r.chosen
    sec.tables.append(Table("Chosen compromise", pd.DataFrame([ch]).reset_index(drop=True)))
    sec.tables.append(Table("Pareto set (every 10th point)", r.pareto.iloc[::10].reset_index(drop=True)))
    for p in op_plots(r, tmp / "opt"):
        sec.figures.append(Figure(f"opt_{p.stem}", p.stem.replace("_", " "), p.read_bytes()))
    return sec
