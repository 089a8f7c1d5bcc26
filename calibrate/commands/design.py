"""``calibrate design``: write an experimental design (CSV) with actual and coded columns."""
from __future__ import annotations

import sys

from calibrate import design as designs
from calibrate.design_checks import design_warnings
from calibrate.errors import UserError

KINDS = ("pb", "factorial", "bbd", "ccd", "lhs", "sobol", "steepest")


def _pairs(items, option: str, ranged: bool) -> dict:
    """``NAME=LOW:HIGH`` (ranged) or ``NAME=VALUE`` items -> dict, in the given order."""
    out = {}
    for item in items or []:
        try:
            name, rest = item.split("=", 1)
            name = name.strip()
            value = tuple(float(v) for v in rest.split(":")) if ranged else float(rest)
            if ranged and len(value) != 2:
                raise ValueError
        except ValueError:
            form = "NAME=LOW:HIGH" if ranged else "NAME=VALUE"
            raise UserError(f"{option} {item!r}: expected {form} with numbers") from None
        if not name or name in out:
            raise UserError(f"{option} {item!r}: factor name empty or given twice")
        out[name] = value
    return out


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "design", help="write a design: Plackett-Burman, factorial, Box-Behnken, CCD, LHS, "
                       "Sobol, steepest-ascent path",
        description="Write a design as CSV: run_id, one column per factor in its units and "
                    "one <factor>_coded column (-1/+1 at LOW/HIGH).")
    p.add_argument("kind", choices=KINDS)
    p.add_argument("--factor", action="append", metavar="NAME=LOW:HIGH",
                   help="a factor and its range (steepest: NAME=START:STOP)")
    p.add_argument("--fixed", action="append", metavar="NAME=VALUE",
                   help="a factor held constant in every run")
    p.add_argument("--center", type=int, default=None,
                   help="centre runs (bbd default 3, ccd default 5)")
    p.add_argument("--alpha", default="rotatable",
                   help="ccd axial distance: rotatable, face, inscribed or a number")
    p.add_argument("--runs", type=int, default=None,
                   help="runs: pb 12/20/24 (default 12); lhs, sobol, steepest (default 5)")
    p.add_argument("--generator", action="append", metavar="NAME=PRODUCT",
                   help="factorial: a generated factor, e.g. D=A*B*C (fractional factorial)")
    p.add_argument("--seed", type=int, default=0, help="seed of lhs/sobol and --randomize")
    p.add_argument("--randomize", action="store_true",
                   help="shuffle the run order (seeded); std_order keeps the standard order")
    p.add_argument("-o", "--out", "--output", dest="output", metavar="design.csv", help="write here instead of stdout")
    p.set_defaults(func=run)


def make_design(args):
    factors = _pairs(args.factor, "--factor", ranged=True)
    fixed = _pairs(args.fixed, "--fixed", ranged=False)
    clash = set(factors) & set(fixed)
    if clash:
        raise UserError(f"factor '{sorted(clash)[0]}' is given both as --factor and --fixed")
    if args.runs is not None and args.runs < 1:
        raise UserError(f"--runs {args.runs}: must be at least 1")
    if args.center is not None and args.center < 0:
        raise UserError(f"--center {args.center}: must be 0 or more")
    kind = args.kind
    if kind == "pb":
        return designs.plackett_burman(factors, args.runs or 12, fixed)
    if kind == "factorial":
        gens = dict(g.split("=", 1) for g in (args.generator or []) if "=" in g)
        if len(gens) != len(args.generator or []):
            raise UserError("--generator: expected NAME=PRODUCT, e.g. D=A*B*C")
        return designs.factorial(factors, gens, fixed)
    if kind == "bbd":
        return designs.box_behnken(factors, 3 if args.center is None else args.center, fixed)
    if kind == "ccd":
        return designs.central_composite(factors, args.alpha,
                                         5 if args.center is None else args.center, fixed)
    if kind in ("lhs", "sobol"):
        if args.runs is None:
            raise UserError(f"design {kind}: give --runs N")
        if kind == "sobol" and args.runs & (args.runs - 1):
            print(f"calibrate design: warning: --runs {args.runs} is not a power of 2; a Sobol "
                  "sample loses its balance", file=sys.stderr)
        gen = designs.latin_hypercube if kind == "lhs" else designs.sobol
        return gen(factors, args.runs, args.seed, fixed)
    # steepest: evenly spaced from START to STOP of each factor
    runs = args.runs or 5
    if runs < 2:
        raise UserError("design steepest: --runs must be at least 2")
    if not factors:
        raise UserError("design steepest: give --factor NAME=START:STOP")
    start = {n: a for n, (a, b) in factors.items()}
    step = {n: (b - a) / (runs - 1) for n, (a, b) in factors.items()}
    return designs.steepest_path(start, step, runs, fixed)


def run(args) -> int:
    df = make_design(args)
    if args.kind not in ("steepest",):
        names = [c[:-6] for c in df.columns if c.endswith("_coded")]
        for w in design_warnings(df[[f"{n}_coded" for n in names]].to_numpy(), names):
            if args.kind in ("lhs", "sobol") and "replicated" in w:
                continue  # space-filling samples never replicate
            print(f"calibrate design: warning: {w}", file=sys.stderr)
    if args.randomize:
        df = designs.randomize(df, args.seed)
    text = df.to_csv(index=False)  # shortest exact repr: the file reads back bit for bit
    if args.output:
        try:
            with open(args.output, "w", newline="") as fh:
                fh.write(text)
        except OSError as exc:
            raise UserError(f"-o {args.output}: cannot write ({exc.strerror})") from None
    else:
        sys.stdout.write(text)
    return 0
