"""``calibrate analyze``: response surface, ANOVA, effects and GP of the responses in a CSV."""
from __future__ import annotations

import json

from calibrate.analysis import analyze_table, format_report, read_runs, parse_coding, write_plots
from calibrate.errors import UserError


def _names(text: str, option: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise UserError(f"{option}: give at least one column name")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise UserError(f"{option}: column '{dup[0]}' is given twice")
    return names


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "analyze", help="fit response surfaces (ANOVA) and Gaussian processes to a CSV of runs",
        description="Fit a polynomial response surface in coded units to each response and "
                    "print its ANOVA (type III sums of squares, lack of fit, pure error), fit "
                    "statistics, coefficients and, for two-level designs, the effects.")
    p.add_argument("data", metavar="DATA.csv", help="one row per run: factor and response columns")
    p.add_argument("--factors", required=True, help="factor columns, comma separated: A,B,F")
    p.add_argument("--response", action="append", required=True, metavar="NAME",
                   help="response column (repeat for several)")
    p.add_argument("--model", default="auto",
                   choices=["auto", "linear", "2fi", "quadratic", "reduced"],
                   help="auto (default): quadratic if every factor has 3+ levels, else linear; "
                        "reduced: backward elimination from the quadratic on p > 0.1")
    p.add_argument("--surrogate", default="quadratic", choices=["quadratic", "gp"],
                   help="gp adds a Gaussian process and both surrogates' leave-one-out errors")
    p.add_argument("--coding", action="append", metavar="NAME=CENTER:HALF_RANGE",
                   help="override the coding of a factor (its units)")
    p.add_argument("--seed", type=int, default=0, help="seed of the GP optimizer restarts")
    p.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    p.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR")
    p.set_defaults(func=run)


def run(args) -> int:
    factors = _names(args.factors, "--factors")
    responses = _names(",".join(args.response), "--response")
    data = read_runs(args.data, factors, responses)
    coding = parse_coding(args.coding, factors)
    results, rsm = analyze_table(data, factors, responses, args.model, coding, args.surrogate,
                                 where=f"file {args.data}: ", seed=args.seed)
    plots = write_plots(results, rsm, data, factors, responses, args.plots) if args.plots else []
    if args.json:
        print(json.dumps(results, indent=1, allow_nan=False))
    else:
        print(format_report(results))
        for path in plots:
            print(f"figure: {path}")
    return 0
