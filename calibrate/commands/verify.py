"""``calibrate verify``: replicate runs at a parameter point against the lab, by t-test."""
from __future__ import annotations

import json
import math

from calibrate.errors import UserError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "verify", help="compare replicate runs at a parameter point with the lab measurement "
                       "(t-test)",
        description="Compare replicate DEM runs at one parameter point with the physical "
                    "measurement by t-test: Welch's test against the lab mean, sd and number "
                    "of repeats, or a one-sample test against the lab mean.  The replicates "
                    "come from a CSV (one row per run, e.g. another DEM code's) or are run "
                    "here with a virtual lab test (--labtest) and new seeds.  A response "
                    "verifies when its mean is within --tolerance (default 3 %) of the lab "
                    "mean and the t-test does not reject; the equivalence test (TOST) and the "
                    "replicates' spread stand beside it.  Exit status 0 when every response "
                    "verifies, 1 when one does not.")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--replicates", metavar="FILE.csv",
                     help="replicate results, one row per run, a column per response")
    src.add_argument("--labtest", metavar="NAME", help="run this virtual lab test here")
    p.add_argument("--response", action="append", metavar="NAME",
                   help="response compared (repeat for several); default every --lab NAME")
    p.add_argument("--lab", action="append", required=True, metavar="NAME=MEAN[,SD,N]",
                   help="the physical measurement of a response (its units): mean, and for "
                        "Welch's test sd and number of repeats, e.g. repose=34.70,0.49,10")
    p.add_argument("--test", default="welch", choices=["welch", "one_sample", "one-sample"],
                   help="welch (default): against lab mean, sd and n; one_sample (as a "
                        "study's verification.test; one-sample is the same): against the lab "
                        "mean")
    p.add_argument("--alpha", type=float, default=0.05,
                   help="significance level (default 0.05): p > alpha passes the t-test")
    p.add_argument("--tolerance", type=float, default=3.0, metavar="PCT",
                   help="relative error (%%) within which a response verifies, and the "
                        "equivalence test's margin (default 3)")
    p.add_argument("--predicted", action="append", default=[], metavar="NAME=VALUE[,SD]",
                   help="the surrogate's prediction at the point, to compare the replicates "
                        "with it as well")
    p.add_argument("--fixed", "--set", dest="set", action="append", default=[],
                   metavar="PARAM=VALUE",
                   help="--labtest: a contact parameter of the point (SI units), as a study's "
                        "fixed: block")
    p.add_argument("--setting", action="append", default=[], metavar="KEY=VALUE",
                   help="--labtest: a setting of the lab test (its size, heights, ...)")
    p.add_argument("--n", type=int, default=5, help="--labtest: number of replicates (default 5)")
    p.add_argument("--seed", type=int, default=0,
                   help="--labtest: seed from which the replicate seeds are derived")
    p.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    p.set_defaults(func=run)


def _split(item: str, option: str, form: str) -> tuple[str, str]:
    name, sep, rest = item.partition("=")
    if not sep or not name.strip() or not rest.strip():
        raise UserError(f"{option} {item}: expected {form}")
    return name.strip(), rest.strip()


def _floats(text: str, option: str, item: str) -> list[float]:
    out = []
    for part in text.split(","):
        try:
            v = float(part)
        except ValueError:
            raise UserError(f"{option} {item}: {part.strip()!r} is not a number") from None
        if not math.isfinite(v):
            raise UserError(f"{option} {item}: {part.strip()!r} must be finite")
        out.append(v)
    return out


def parse_lab(items: list[str], test: str) -> dict:
    """``["repose=34.70,0.49,10"]`` -> {"repose": LabMeasurement(34.70, 0.49, 10)}."""
    from calibrate.verify import LabMeasurement

    out = {}
    for item in items:
        name, rest = _split(item, "--lab", "NAME=MEAN[,SD,N]")
        if name in out:
            raise UserError(f"--lab {item}: '{name}' is given twice")
        v = _floats(rest, "--lab", item)
        if len(v) == 1:
            if test == "welch":
                raise UserError(f"--lab {item}: Welch's test needs NAME=MEAN,SD,N (the lab's "
                                "sd and number of repeats); or use --test one_sample")
            out[name] = LabMeasurement(v[0])
        elif len(v) == 3:
            if v[1] < 0 or v[2] != int(v[2]) or v[2] < 2:
                raise UserError(f"--lab {item}: SD must be >= 0 and N a whole number >= 2")
            out[name] = LabMeasurement(v[0], v[1], int(v[2]))
        else:
            raise UserError(f"--lab {item}: expected NAME=MEAN or NAME=MEAN,SD,N")
        if out[name].mean == 0:
            raise UserError(f"--lab {item}: the lab mean must be nonzero (relative error)")
    return out


def _parse_predicted(items: list[str]) -> dict:
    out = {}
    for item in items:
        name, rest = _split(item, "--predicted", "NAME=VALUE[,SD]")
        v = _floats(rest, "--predicted", item)
        if len(v) not in (1, 2):
            raise UserError(f"--predicted {item}: expected NAME=VALUE or NAME=VALUE,SD")
        out[name] = v[0] if len(v) == 1 else (v[0], v[1])
    return out


def _setting_value(text: str):
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def run(args) -> int:
    from calibrate.verify import compare, format_table, verify

    if not (0 < args.alpha < 1):
        raise UserError(f"--alpha {args.alpha:g}: give a number between 0 and 1")
    if not (math.isfinite(args.tolerance) and 0 < args.tolerance < 100):
        raise UserError(f"--tolerance {args.tolerance:g}: give a relative error in % between "
                        "0 and 100")
    args.test = args.test.replace("-", "_")     # the study's spelling, one_sample
    lab = parse_lab(args.lab, args.test)
    responses = args.response or list(lab)
    missing = [r for r in responses if r not in lab]
    if missing:
        raise UserError(f"--response {missing[0]}: no --lab {missing[0]}=MEAN,SD,N to compare "
                        "it with")
    lab = {r: lab[r] for r in responses}
    predicted = _parse_predicted(args.predicted)
    for name in predicted:
        if name not in lab:
            raise UserError(f"--predicted {name}: not a compared response ({', '.join(lab)})")
    if args.replicates:
        for option, given in (("--set", args.set), ("--setting", args.setting)):
            if given:
                raise UserError(f"{option} goes with --labtest, not --replicates")
        from calibrate.analysis import read_runs

        data = read_runs(args.replicates, [], responses)
        values = {r: data[r].to_numpy() for r in responses}
        result = compare(values, lab, alpha=args.alpha, test=args.test,
                         predicted=predicted or None, tolerance_pct=args.tolerance)
    else:
        if args.n < 2:
            raise UserError(f"--n {args.n}: a t-test needs 2 or more replicates")
        try:
            # written by another issue; imported here so that the rest works without it
            from calibrate.labtests import make_labtest
        except ModuleNotFoundError as exc:
            raise UserError(f"--labtest {args.labtest}: running lab tests needs the module "
                            f"{exc.name or 'calibrate.labtests'}, which is not installed; "
                            "verify replicate results from a CSV with --replicates") from None
        params = {}
        for item in args.set:
            name, rest = _split(item, "--set", "PARAM=VALUE")
            if name in params:
                raise UserError(f"--set {item}: '{name}' is given twice")
            v = _floats(rest, "--set", item)
            if len(v) != 1:
                raise UserError(f"--set {item}: expected one number")
            params[name] = v[0]
        settings = {}
        for item in args.setting:
            name, rest = _split(item, "--setting", "KEY=VALUE")
            settings[name] = _setting_value(rest)
        labtest = make_labtest(args.labtest, settings)
        accepted = getattr(labtest, "parameters", None)
        if accepted is not None:
            bad = [k for k in params if k not in accepted]
            if bad:
                raise UserError(f"--set {bad[0]}: lab test {args.labtest!r} takes "
                                f"{', '.join(sorted(accepted))}")
        from dem.errors import DemInputError

        try:
            result = verify(labtest, params, lab, replicates=args.n, seed=args.seed,
                            alpha=args.alpha, test=args.test, predicted=predicted or None,
                            tolerance_pct=args.tolerance)
        except DemInputError as exc:
            raise UserError(f"--labtest {args.labtest}: {exc}") from None
    if args.json:
        print(json.dumps(result.to_json(), indent=1, allow_nan=False))
    else:
        print(format_table(result))
    return 0 if result.passed else 1
