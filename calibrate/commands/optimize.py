"""``calibrate optimize``: NSGA-II on a surrogate of a CSV of runs: Pareto set, compromise."""
from __future__ import annotations

import json
import math
import sys


from calibrate.analysis import _aligned, _num, read_runs
from calibrate.commands.analyze import _names
from calibrate.errors import UserError

EXTRAPOLATION = 0.05  # bounds may reach this fraction of a factor's data range beyond it


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "optimize", help="NSGA-II on a fitted surrogate: Pareto-optimal parameters and a "
                         "compromise",
        description="Fit a surrogate (quadratic response surface or Gaussian process) to the "
                    "runs in DATA.csv and search the factor bounds with NSGA-II.  Each "
                    "objective is named after its response: the relative error to a target "
                    "(|y - t| / |t| * 100 %) or the response minimised or maximised.  With "
                    "several objectives the result is the Pareto set and one compromise; with "
                    "one, the whole set of factor combinations that meet it within "
                    "--tolerance.")
    p.add_argument("data", metavar="DATA.csv", help="one row per run: factor and response columns")
    p.add_argument("--factors", required=True, help="factor columns of the model, comma "
                                                    "separated: X7,X8")
    p.add_argument("--response", action="append", required=True, metavar="NAME",
                   help="response column modelled (repeat for several)")
    p.add_argument("--target", action="append", default=[], metavar="NAME=VALUE",
                   help="objective: relative error of NAME to the measured VALUE (its units)")
    p.add_argument("--minimize", action="append", default=[], metavar="NAME",
                   help="objective: NAME minimised as it is")
    p.add_argument("--maximize", action="append", default=[], metavar="NAME",
                   help="objective: NAME maximised as it is")
    p.add_argument("--constraint", action="append", default=[], metavar="NAME<=VALUE",
                   help="keep a predicted response within a bound: NAME<=VALUE or NAME>=VALUE")
    p.add_argument("--bounds", action="append", default=[], metavar="NAME=LOW:HIGH",
                   help="search range of a factor (its units); default the range of the "
                        "factor in DATA.csv")
    p.add_argument("--fixed", action="append", default=[], metavar="NAME=VALUE",
                   help="hold a factor at VALUE (its units)")
    p.add_argument("--allow-extrapolation", action="store_true",
                   help="let --bounds and --fixed reach more than 5 %% of a factor's range "
                        "beyond the data")
    p.add_argument("--surrogate", default="quadratic", choices=["quadratic", "gp"],
                   help="quadratic response surface (default) or Gaussian process (adds the "
                        "predictive sd of each Pareto point)")
    p.add_argument("--model", default="full", choices=["full", "quadratic", "reduced"],
                   help="response-surface model, as a study's surrogate.model: full (the full "
                        "quadratic; 'quadratic' is the same) or reduced (quadratic surrogate "
                        "only)")
    p.add_argument("--population", "--pop", dest="pop", type=int, default=200,
                   help="NSGA-II population (default 200), as a study's population")
    p.add_argument("--generations", "--gen", dest="gen", type=int, default=600,
                   help="NSGA-II generations (default 600), as a study's generations")
    p.add_argument("--seed", type=int, default=0, help="seed of NSGA-II and the GP fit")
    p.add_argument("--compromise", "--choose", dest="choose",
                   choices=["minimax", "utopia", "knee", "weights"], default=None,
                   help="compromise rule: minimax (default; of the objectives' own values "
                        "when they share a unit: relative errors in %%, or responses minimised "
                        "in one --unit; else of the normalised objectives), utopia (closest "
                        "after normalisation), knee, weights (with --weights)")
    p.add_argument("--unit", action="append", default=[], metavar="NAME=UNIT",
                   help="unit of a minimised or maximised response (repeat per response): "
                        "responses in one unit are compared as they are by --compromise "
                        "minimax")
    p.add_argument("--weights", metavar="NAME=W,NAME=W",
                   help="weights of the objectives for --compromise weights (pymoo pseudo-weights)")
    p.add_argument("--tolerance", action="append", default=[], metavar="NAME=T",
                   help="tolerance of a target, response units (repeat per target): the "
                        "reachability report says whether the surrogate meets each target "
                        "within it somewhere in the bounds (default 1 %% of the target).  A "
                        "plain VALUE with one objective: also keep every point within VALUE of "
                        "the target or optimum (default 0.01 %% of the target)")
    p.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    p.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR")
    p.set_defaults(func=run)


def _number(text: str, option: str, item: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise UserError(f"{option} {item}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise UserError(f"{option} {item}: {text!r} must be finite")
    return v


def _pairs(items: list[str], option: str, form: str) -> list[tuple[str, str]]:
    out = []
    for item in items:
        name, sep, rest = item.partition("=")
        if not sep or not name.strip() or not rest.strip():
            raise UserError(f"{option} {item}: expected {form}")
        out.append((name.strip(), rest.strip()))
    return out


def _once(names: list[tuple[str, str]], seen: dict[str, str]):
    """Raise when a factor or response is named a second time (by any option)."""
    for name, option in names:
        if name in seen:
            where = option if seen[name] == option else f"{seen[name]} and {option}"
            raise UserError(f"{option}: '{name}' is named twice ({where}); name it once")
        seen[name] = option


def _allowed(lo: float, hi: float) -> tuple[float, float]:
    span = hi - lo
    return lo - EXTRAPOLATION * span, hi + EXTRAPOLATION * span


def _header(path) -> list[str]:
    import pandas as pd

    return [str(c).strip() for c in pd.read_csv(path, comment="#", nrows=0,
                                                skipinitialspace=True).columns]


def parse_problem(args, data, factors, responses):
    """Objectives, constraints, bounds, fixed values and weights from the options."""
    from calibrate.objectives import Constraint, Objective

    objectives, seen = [], {}
    named = ([(n, "--target") for n, _ in _pairs(args.target, "--target", "NAME=VALUE")]
             + [(n, "--minimize") for n in args.minimize]
             + [(n, "--maximize") for n in args.maximize])
    for name, option in named:
        if name not in responses:
            header = _header(args.data)
            if name in header:
                raise UserError(f"{option} {name}: '{name}' is not a --response (given: "
                                f"{', '.join(responses)}); add --response {name}")
            raise UserError(f"{option} {name}: the data have no response '{name}'; file "
                            f"{args.data} has {', '.join(header)}")
    _once(named, seen)
    for name, value in _pairs(args.target, "--target", "NAME=VALUE"):
        v = _number(value, "--target", f"{name}={value}")
        if v == 0:
            raise UserError(f"--target {name}={value}: a relative error needs a nonzero "
                            f"target; use --minimize {name} for a response that should be 0")
        objectives.append(Objective(name, "target", v))
    objectives += [Objective(n, "minimize") for n in args.minimize]
    objectives += [Objective(n, "maximize") for n in args.maximize]
    if not objectives:
        raise UserError("no objective: give --target NAME=VALUE, --minimize NAME or "
                        "--maximize NAME for at least one --response")
    constraints = []
    for item in args.constraint:
        try:
            c = Constraint.parse(item)
        except ValueError as exc:
            raise UserError(f"--constraint {item}: {exc}") from None
        if c.response not in responses:
            raise UserError(f"--constraint {item}: '{c.response}' is not a --response "
                            f"({', '.join(responses)})")
        constraints.append(c)

    ranges = {f: (float(data[f].min()), float(data[f].max())) for f in factors}
    fseen: dict[str, str] = {}
    bounds, fixed = {}, {}
    for option, items in (("--bounds", args.bounds), ("--fixed", args.fixed)):
        form = "NAME=LOW:HIGH" if option == "--bounds" else "NAME=VALUE"
        for name, rest in _pairs(items, option, form):
            item = f"{name}={rest}"
            if name not in factors:
                raise UserError(f"{option} {item}: '{name}' is not one of --factors "
                                f"{','.join(factors)}")
            _once([(name, option)], fseen)
            lo_d, hi_d = ranges[name]
            a_lo, a_hi = _allowed(lo_d, hi_d)
            if option == "--bounds":
                parts = rest.split(":")
                if len(parts) != 2:
                    raise UserError(f"--bounds {item}: expected NAME=LOW:HIGH")
                lo, hi = (_number(v, option, item) for v in parts)
                if not lo < hi:
                    raise UserError(f"--bounds {item}: LOW must be below HIGH")
                if not args.allow_extrapolation and (lo < a_lo or hi > a_hi):
                    raise UserError(
                        f"--bounds {item}: reaches more than 5 % beyond the data range of "
                        f"'{name}' ({lo_d:g}..{hi_d:g}); allowed {a_lo:g}..{a_hi:g}, or pass "
                        "--allow-extrapolation")
                bounds[name] = (lo, hi)
            else:
                v = _number(rest, option, item)
                if not args.allow_extrapolation and not (a_lo <= v <= a_hi):
                    raise UserError(
                        f"--fixed {item}: lies more than 5 % beyond the data range of "
                        f"'{name}' ({lo_d:g}..{hi_d:g}); allowed {a_lo:g}..{a_hi:g}, or pass "
                        "--allow-extrapolation")
                fixed[name] = v
    free = [f for f in factors if f not in fixed]
    if not free:
        raise UserError("--fixed: every factor is fixed; leave at least one free")
    for f in free:
        bounds.setdefault(f, ranges[f])
    weights = None
    if args.weights is not None:
        weights = {}
        names = [o.name for o in objectives]
        for name, value in _pairs(args.weights.split(","), "--weights", "NAME=W,NAME=W"):
            if name not in names:
                raise UserError(f"--weights {args.weights}: '{name}' is not an objective "
                                f"({', '.join(names)})")
            if name in weights:
                raise UserError(f"--weights {args.weights}: '{name}' is named twice")
            w = _number(value, "--weights", args.weights)
            if w < 0:
                raise UserError(f"--weights {args.weights}: weights must be >= 0")
            weights[name] = w
        if not sum(weights.values()) > 0:
            raise UserError(f"--weights {args.weights}: at least one weight must be > 0")
    choose = args.choose or ("weights" if weights is not None else "minimax")
    if choose == "weights" and weights is None:
        raise UserError("--compromise weights: give --weights NAME=W,NAME=W")
    if weights is not None and choose != "weights":
        raise UserError(f"--weights goes with --compromise weights, not --compromise {choose}")
    if choose == "knee" and len(objectives) == 1:
        raise UserError("--compromise knee: needs two or more objectives; with one objective "
                        "minimax, utopia and weights pick its best point")
    set_tolerance, reach_tol = _tolerances(args.tolerance, objectives)
    return (objectives, constraints, bounds, fixed, weights, choose, ranges, set_tolerance,
            reach_tol)


def _units(items: list[str], responses: list[str]) -> dict[str, str]:
    """``--unit NAME=UNIT``: the unit of a modelled response."""
    out: dict[str, str] = {}
    for name, unit in _pairs(items, "--unit", "NAME=UNIT"):
        if name not in responses:
            raise UserError(f"--unit {name}={unit}: '{name}' is not a --response "
                            f"({', '.join(responses)})")
        if name in out:
            raise UserError(f"--unit: '{name}' is given twice")
        out[name] = unit
    return out


def _tolerances(items: list[str], objectives) -> tuple[float | None, dict[str, float]]:
    """``--tolerance``: a plain VALUE (one objective: the set's width, and the target's
    reachability tolerance) and NAME=T per target (reachability)."""
    targets = {o.response: o for o in objectives if o.sense == "target"}
    set_tol, reach = None, {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            v = _number(item, "--tolerance", item)
            if len(objectives) > 1:
                raise UserError(f"--tolerance {item}: a plain VALUE goes with one objective (the "
                                "set that meets it); with several give NAME=T per target")
            if set_tol is not None:
                raise UserError(f"--tolerance {item}: a plain VALUE is given twice")
            if not v > 0:
                raise UserError(f"--tolerance {item}: give a number > 0 (response units)")
            set_tol = v
            if objectives[0].sense == "target":
                reach.setdefault(objectives[0].response, v)
            continue
        name = name.strip()
        if name not in targets:
            raise UserError(f"--tolerance {item}: '{name}' is not a --target "
                            f"({', '.join(targets) or 'none given'})")
        v = _number(value.strip(), "--tolerance", item)
        if not v > 0:
            raise UserError(f"--tolerance {item}: give a number > 0 (response units)")
        reach[name] = v
    return set_tol, reach


def run(args) -> int:
    from calibrate.objectives import fit_surrogate
    from calibrate.optimize import optimize, write_plots

    factors = _names(args.factors, "--factors")
    responses = _names(",".join(args.response), "--response")
    if args.pop < 4:
        raise UserError(f"--population {args.pop}: give 4 or more")
    if args.gen < 1:
        raise UserError(f"--generations {args.gen}: give 1 or more")
    data = read_runs(args.data, factors, responses)
    (objectives, constraints, bounds, fixed, weights, choose, ranges, set_tol,
     reach_tol) = parse_problem(args, data, factors, responses)
    rsm_model = "quadratic" if args.model == "full" else args.model
    model = fit_surrogate(data, factors, responses, args.surrogate, rsm_model, args.seed,
                          where=f"file {args.data}: ")
    result = optimize(model, factors, responses, objectives, bounds, fixed, constraints,
                      population=args.pop, generations=args.gen, seed=args.seed, compromise=choose,
                      weights=weights, tolerance=set_tol, units=_units(args.unit, responses))
    reach = _reachability(model, factors, responses, objectives, bounds, fixed, reach_tol,
                          data, args.seed)
    warnings = list(result.warnings) + (list(reach.warnings) if reach is not None else [])
    for f in factors:
        lo_d, hi_d = ranges[f]
        lo, hi = bounds.get(f, (fixed.get(f),) * 2)
        if lo < lo_d or hi > hi_d:
            warnings.append(f"factor '{f}': the search reaches beyond the data "
                            f"({lo_d:g}..{hi_d:g}): the surrogate extrapolates there")
    plots = write_plots(result, args.plots) if args.plots else []
    for w in warnings:
        print(f"calibrate optimize: warning: {w}", file=sys.stderr)
    if args.json:
        j = result.to_json()
        if reach is not None:
            j["reachable"] = reach.flags
            j["reachability"] = reach.to_json()
        j["warnings"] = warnings
        print(json.dumps(j, indent=1, allow_nan=False))
        return 0
    print(format_result(result, args.surrogate))
    if reach is not None:
        print(format_reachability(reach))
    for path in plots:
        print(f"figure: {path}")
    return 0


def _reachability(model, factors, responses, objectives, bounds, fixed, tolerances, data,
                  seed):
    """The reachability report of the target objectives (None when there is none)."""
    from calibrate.objectives import SurrogateObjectives
    from calibrate.reachability import assess, default_tolerance

    targets = {o.response: o.target for o in objectives if o.sense == "target"}
    if not targets:
        return None
    so = SurrogateObjectives(model, factors, responses, objectives)
    tol = {r: tolerances.get(r, default_tolerance(t)) for r, t in targets.items()}
    return assess(so.predict, factors, bounds, targets, tol, fixed=fixed, responses=responses,
                  data=data, seed=seed)


def format_reachability(reach) -> str:
    """The reachability report as text: a sentence, one row per target."""
    t = reach.table()
    header = ["target of", "value", "tolerance", "runs min", "runs max", "surrogate min",
              "surrogate max", "closest", "reachable"]
    rows = [[str(r["response"]), _num(r["target"]), _num(r["tolerance"]), _num(r["design min"]),
             _num(r["design max"]), _num(r["surrogate min"]), _num(r["surrogate max"]),
             _num(r["closest prediction"]), r["reachable"]] for _, r in t.iterrows()]
    lines = ["", "reachability: " + reach.summary()]
    lines += _aligned(header, rows)
    if len(reach.targets) > 1:
        lines.append("all targets at one point: " + ("yes" if reach.all else "NO") + " ("
                     + ", ".join(f"{f} = {_num(v)}" for f, v in reach.joint_point.items()) + ")")
    return "\n".join(lines)


def format_result(result, surrogate: str = "quadratic") -> str:
    """The Pareto set (or tolerance set), the compromise and each objective's best, as text."""
    lines = [f"NSGA-II on the {surrogate} surrogate: population {result.pop}, {result.gen} "
             f"generations, seed {result.seed}; {result.n_eval} evaluations in "
             f"{result.seconds:.1f} s"]
    lines.append("free factors: " + ", ".join(f"{f} in [{lo:g}, {hi:g}]"
                                              for f, (lo, hi) in result.bounds.items()))
    if result.fixed:
        lines.append("fixed: " + ", ".join(f"{f} = {v:g}" for f, v in result.fixed.items()))
    for c in result.constraints:
        lines.append(f"constraint: {c}")
    lines.append("objectives: " + "; ".join(o.describe() for o in result.objectives))
    P = result.pareto
    if result.mode == "set":
        o = result.objectives[0]
        tol = result.tolerance
        if o.sense == "target":
            what = (f"|{o.response} - {o.target:g}| <= {result.best + tol:.4g} (tolerance "
                    f"{tol:.4g}; best {result.best:.3g})")
        elif o.sense == "minimize":
            what = f"{o.response} <= {result.best + tol:.6g} (minimum {result.best:.6g} + {tol:.4g})"
        else:
            what = f"{o.response} >= {-result.best - tol:.6g} (maximum {-result.best:.6g} - {tol:.4g})"
        lines.append(f"{len(P)} points with {what}:")
    else:
        lines.append(f"Pareto set: {len(P)} points")
    cols = list(P.columns)
    rows = [[_num(v) for v in r] for r in P.to_numpy()]
    lines += _aligned(cols, rows)
    ch = result.chosen
    lines.append("")
    lines.append(f"chosen ({result.compromise_text()}): " + ", ".join(f"{c} = {_num(ch[c])}" for c in cols))
    for resp, r in result.minima.items():
        lines.append(f"best {resp}: " + ", ".join(
            f"{c} = {_num(r[c])}" for c in result.factors + [f"objective:{resp}"]))
    return "\n".join(lines)
