"""Steepest ascent: a path of runs along the screening model's direction (or a given one).

Passes on the response-surface ranges: the two steps that bracket the target, or the best
step and its neighbours.
"""
from __future__ import annotations

from dataclasses import dataclass

from calibrate.errors import UserError
from calibrate.stages.reading import DataSource

KEYS = {"skip": "", "factors": "", "steps": "", "direction": "", "start": "", "key_step": "",
        "response": "", "sense": "", "replicates": "", "data": ""}
RUNS_LAB_TESTS = True
REPORT_TABLES = ("steepest_ascent",)         # its runs, a report section each
DESIGN_KEY = "steps"      # the key a path outside the physical ranges is reported under


def design_known_at_load(st) -> bool:
    """Whether the path is known when the study is read (a given direction, not the
    screening's): then it is checked against the physical ranges."""
    return isinstance(st.direction, dict)


@dataclass(frozen=True)
class SteepestAscentStage:
    """Path of steepest ascent: ``factors`` (or "significant"), ``steps`` points; direction
    "screening" (from the screening model, ``key_step`` coded units per step for the largest
    effect) or a mapping name -> step per run (units typed) from ``start`` (default centre)."""

    factors: tuple[str, ...] | str
    steps: int
    direction: str | dict
    start: dict | None
    key_step: float
    response: str
    sense: str
    replicates: int = 1
    data: DataSource | None = None
    name: str = "steepest_ascent"


Stage = SteepestAscentStage


def parse(ctx, raw) -> SteepestAscentStage | None:
    """``stages.steepest_ascent`` (None when skipped)."""
    rd, names, responses = ctx.rd, ctx.names, ctx.responses
    path, s, skip, reps = ctx.common("steepest_ascent", raw, KEYS)
    if skip:
        return None
    screening_on = "screening" in ctx.read
    if "factors" in s:
        factors = ctx.factor_list(f"{path}.factors", s["factors"], True)
    else:
        factors = "significant" if screening_on else tuple(names)
    if factors == "significant" and not screening_on:
        raise rd.error(f"{path}.factors", "'significant' needs the screening stage, which "
                       "is skipped", "a list of parameter names")
    direction = s.get("direction", "screening" if screening_on else None)
    dpath = f"{path}.direction"
    if direction is None:
        raise rd.error(path, "missing key 'direction' (no screening stage to take it from)",
                       "screening, or a mapping name -> step per run")
    if isinstance(direction, str):
        direction = rd.text(dpath, direction, ("screening",))
        if not screening_on:
            raise rd.error(dpath, "'screening' needs the screening stage, which is skipped",
                           "a mapping name -> step per run")
    else:
        d = rd.mapping(dpath, direction, {n: "" for n in names},
                       what="'screening' or a mapping name -> step per run")
        if not d:
            raise rd.error(dpath, "the mapping is empty", "name -> step per run")
        direction = {n: rd.number(f"{dpath}.{n}", v, unit=ctx.parameter(n).unit)
                     for n, v in d.items()}
        if all(v == 0 for v in direction.values()):
            raise rd.error(dpath, "every step is zero", "a non-zero step")
        if "factors" in s and (factors == "significant" or set(factors) != set(direction)):
            raise rd.error(dpath, "a given direction names its own factors: it must give a "
                           "step for each of stages.steepest_ascent.factors and no other "
                           "(or leave factors out)",
                           ", ".join(factors) if factors != "significant" else "leave factors out")
        factors = tuple(direction)
    start = None
    if "start" in s:
        if not isinstance(direction, dict):
            raise rd.error(f"{path}.start", "a start point goes with a given direction; a "
                           "screening direction starts at the design centre",
                           "leave start out")
        sm = rd.mapping(f"{path}.start", s["start"], {n: "" for n in direction})
        start = {n: rd.number(f"{path}.start.{n}", v) for n, v in sm.items()}
    steps = rd.integer(f"{path}.steps", s.get("steps", 5), 2, 100)
    key_step = rd.number(f"{path}.key_step", s.get("key_step", 1.0), 0.0, 10.0, True, False,
                         "coded")
    if "response" in s:
        response = rd.text(f"{path}.response", s["response"], list(responses))
    elif len(responses) == 1:
        response = responses[0]
    else:
        raise rd.error(path, "missing key 'response' (the study has several)",
                       ", ".join(responses))
    sense = rd.text(f"{path}.sense", s.get("sense", "toward_target"),
                    ("toward_target", "ascent", "descent"))
    if sense == "toward_target" and response not in ctx.measurements:
        raise rd.error(f"{path}.sense", f"toward_target needs a measurement of {response!r} "
                       "(key measurements)", "ascent, descent")
    data = ctx.data_source(f"{path}.data", s.get("data"))
    return SteepestAscentStage(factors, steps, direction, start, key_step, response, sense,
                               reps, data)


def design(study, st, given):
    """The path: along a given direction from ``start`` (default the centre), or along the
    screening model's ``given.coefficients`` (``given.ascent`` to climb)."""
    from calibrate import design as D

    if isinstance(st.direction, dict):
        fs = tuple(st.direction)
        start = {n: (st.start or {}).get(n, 0.5 * sum(study.parameter(n).range)) for n in fs}
        return D.steepest_path(start, dict(st.direction), st.steps, fixed=given.held(fs))
    fs = given.resolve_factors(st.factors)
    if given.coefficients is None or given.ascent is None:
        raise UserError(f"stage {given.stage}: the direction comes from screening; pass "
                        "coefficients={name: coded coefficient} and ascent=True/False")
    df = D.steepest_from_model({n: float(given.coefficients[n]) for n in fs},
                               study.factor_ranges(fs), st.steps, key_step=st.key_step,
                               ascent=bool(given.ascent))
    for n, v in given.held(fs).items():
        df[n] = v
    return df


def describe(study, st) -> str:
    fs = st.factors if isinstance(st.factors, str) else ", ".join(st.factors)
    d = "from screening" if st.direction == "screening" else \
        ", ".join(f"{k} {v:+g}/step" for k, v in st.direction.items())
    return f"{st.steps} steps on {fs}, direction {d}, {st.sense} on {st.response}"


def planned_runs(study, st) -> int | str:
    return st.steps * st.replicates


def run(ctx, sa) -> None:
    """Run the path (climbing toward the target from the screening model's centre) and set
    the response-surface ranges from it."""
    from calibrate.stages.running import target
    from calibrate.study import design_problems, stage_design

    study, out = ctx.study, ctx.out
    design_table = None
    if sa.data is None:
        if isinstance(sa.direction, dict):
            design_table = stage_design(study, "steepest_ascent")
        else:
            screening = out.analysis.get("screening")
            coefficients = screening[sa.response]["coefficients_coded"] if screening else None
            fs = list(out.significant) if sa.factors == "significant" else [study.parameter(f).name for f in sa.factors]
            coef = {f: float(coefficients.get(f, 0.0)) for f in fs} if coefficients else None
            if coef is None:
                raise UserError("steepest_ascent: the direction comes from screening, which did not run")
            goal = target(study, sa.response)
            if sa.sense == "ascent":
                up = True
            elif sa.sense == "descent":
                up = False
            else:
                centre = screening[sa.response]["coefficients_coded"].get("Intercept",
                                                                         screening[sa.response]["mean"])
                up = goal is None or goal > float(centre)
            design_table = stage_design(study, "steepest_ascent", factors=fs,
                                        coefficients=coef, ascent=up)
        bad = design_problems(study, design_table)
        if bad and not isinstance(sa.direction, dict):
            design_table, bad = _cut_at_physical_range(ctx, design_table)
        if bad:
            raise UserError("steepest_ascent: the path leaves the physical range: " + "; ".join(bad))
    df = ctx.stage_runs("steepest_ascent", design_table)
    out.rsm_ranges = ranges_from_path(study, df, sa)


def _cut_at_physical_range(ctx, design_table):
    """A path from the screening model ends at its last step inside every parameter's
    physical range (a friction below 0 is no step toward anything): the steps before it
    are run, as DOE practice stops a path at the edge of the feasible region.  Returns the
    path and what is still wrong (a path of fewer than two steps cannot bracket a target)."""
    from calibrate.study import design_problems

    n = len(design_table)
    cut = next(i for i in range(n) if design_problems(ctx.study, design_table.iloc[[i]]))
    why = design_problems(ctx.study, design_table.iloc[[cut]])[0].replace("design row 1", f"step {cut + 1}")
    if cut < 2:
        return design_table, design_problems(ctx.study, design_table)
    ctx.out.notes.append(f"steepest ascent: the path stops after {cut} of {n} steps: {why}")
    ctx.prog.message(f"steepest_ascent: the path stops after {cut} of {n} steps ({why})")
    return design_table.iloc[:cut].reset_index(drop=True), []


def ranges_from_path(study, df, sa):
    """Response-surface ranges from the path: the two steps whose mean responses bracket the
    target, else the best step and its neighbours."""
    import numpy as np

    from calibrate.stages.running import target

    resp = sa.response
    key = "row" if "row" in df.columns else "run_id"
    g = df.groupby(key)
    steps = g.first().sort_index()
    y = g[resp].mean().sort_index().to_numpy()
    varying = [c for c in study.factor_ranges() if c in steps.columns and steps[c].nunique() > 1]
    goal = target(study, resp)
    k = None
    if goal is not None and sa.sense == "toward_target":
        for i in range(len(y) - 1):
            if (y[i] - goal) * (y[i + 1] - goal) <= 0:
                k = (i, i + 1)
                break
        if k is None:
            b = int(np.argmin(np.abs(y - goal)))
            k = (max(b - 1, 0), min(b + 1, len(y) - 1))
    else:
        b = int(np.argmax(y) if sa.sense != "descent" else np.argmin(y))
        k = (max(b - 1, 0), min(b + 1, len(y) - 1))
    out = {}
    for f in varying:
        a, c = float(steps[f].iloc[k[0]]), float(steps[f].iloc[k[1]])
        out[f] = (min(a, c), max(a, c))
    return out


def report(study, out, sec, df, tmp) -> None:
    """The steepest-ascent section: the ranges the path gave the response surface."""
    if out.rsm_ranges:
        sec.paragraphs.append("Response-surface ranges from the path: " + ", ".join(
            f"{f} {a:g} to {b:g}" for f, (a, b) in out.rsm_ranges.items()))
