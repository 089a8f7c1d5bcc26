"""Read a table of runs (CSV) and analyse its responses: response surface, ANOVA, effects,
Gaussian process; JSON-ready results and the text tables a DOE user expects.

Used by ``calibrate analyze``; every problem with the file is a :class:`UserError` naming the
file and the column.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pandas as pd

from calibrate.design_checks import check_levels, check_runs, design_warnings
from calibrate.errors import UserError
from surrogates.coding import code, infer_coding
from surrogates.quadratic import MODEL_CHOICES, ResponseSurface
from surrogates.screening import is_two_level, two_level_effects

ALPHA = 0.05  # significance level of the warnings and the marks


def read_runs(path: str | Path, factors: list[str], responses: list[str]) -> pd.DataFrame:
    """The factor and response columns of a CSV file, as floats (lines starting '#' skipped)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"file {path}: not found")
    with path.open(newline="") as fh:
        header = next((row for row in csv.reader(fh)
                       if row and not row[0].lstrip().startswith("#")), None)
    if not header:
        raise UserError(f"file {path}: no header line")
    header = [h.strip() for h in header]
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise UserError(f"file {path}, column '{dup[0]}': the name appears more than once "
                        "in the header")
    for kind, names in (("factor", factors), ("response", responses)):
        for name in names:
            if name not in header:
                raise UserError(f"file {path}, column '{name}': no such {kind} column; the "
                                f"file has {', '.join(header)}")
    both = set(factors) & set(responses)
    if both:
        raise UserError(f"column '{sorted(both)[0]}' is given both as a factor and a response")
    raw = pd.read_csv(path, comment="#", skipinitialspace=True, dtype=str,
                      keep_default_na=False)
    raw.columns = [c.strip() for c in raw.columns]
    out = {}
    for name in factors + responses:
        col = raw[name].str.strip()
        values = pd.to_numeric(col, errors="coerce")
        bad = values.isna() | ~np.isfinite(values)
        if bad.any():
            i = int(np.flatnonzero(bad.to_numpy())[0])
            cell = col.iloc[i]
            what = "is empty" if cell == "" else f"is {cell!r}, not a number"
            raise UserError(f"file {path}, column '{name}': data row {i + 1} {what}")
        out[name] = values.to_numpy(dtype=float)
    if len(raw) == 0:
        raise UserError(f"file {path}: no data rows")
    return pd.DataFrame(out)


def parse_coding(items: list[str] | None, factors: list[str]) -> dict[str, tuple[float, float]]:
    """``["A=0.25:0.05", ...]`` -> {"A": (center, half_range)}, factor units."""
    out = {}
    for item in items or []:
        try:
            name, rest = item.split("=", 1)
            c, h = (float(v) for v in rest.split(":"))
        except ValueError:
            raise UserError(f"--coding {item!r}: expected NAME=CENTER:HALF_RANGE") from None
        if name not in factors:
            raise UserError(f"--coding {item!r}: '{name}' is not one of --factors "
                            f"{','.join(factors)}")
        if not h > 0:
            raise UserError(f"--coding {item!r}: HALF_RANGE must be positive")
        out[name] = (c, h)
    return out


def _clean(v):
    """JSON-safe number: NaN and infinities become None."""
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    return v


def _table_dict(table: pd.DataFrame) -> dict:
    return {src: {k: int(row[k]) if k == "df" else _clean(row[k]) for k in table.columns}
            for src, row in table.iterrows()}


def choose_model(xc: np.ndarray, model: str) -> str:
    """``auto``: quadratic when every factor has 3 or more levels, else linear."""
    if model != "auto":
        return model
    levels = [len(np.unique(np.round(xc[:, j], 9))) for j in range(xc.shape[1])]
    return "quadratic" if min(levels) >= 3 else "linear"


def analyze_table(data: pd.DataFrame, factors: list[str], responses: list[str],
                  model: str = "auto", coding: dict | None = None, surrogate: str = "quadratic",
                  where: str = "", seed: int = 0) -> tuple[dict, ResponseSurface]:
    """Analyse each response of ``data``: (JSON-ready dict keyed by response, fitted surface).

    ``where`` prefixes messages (e.g. ``"file runs.csv: "``).  ``surrogate="gp"`` adds a
    Gaussian process and both surrogates' leave-one-out errors.
    """
    if model not in ("auto",) + MODEL_CHOICES:
        raise UserError(f"--model {model}: choose auto, {', '.join(MODEL_CHOICES)}")
    coding = dict(coding or {})
    x = data[factors].to_numpy(dtype=float)
    for j, name in enumerate(factors):
        if name not in coding:
            c, h = infer_coding(x[:, j])
            if h == 0:
                raise UserError(f"{where}column '{name}' is constant ({c:g} in every run): it "
                                "cannot be a factor; drop it from --factors")
            coding[name] = (c, h)
    center = np.array([coding[f][0] for f in factors])
    half = np.array([coding[f][1] for f in factors])
    xc = code(x, center, half)
    model = choose_model(xc, model)
    check_levels(xc, factors, model, where)
    check_runs(xc, factors, model, where)
    warnings = design_warnings(xc, factors)
    rsm = ResponseSurface(model=model, coding=list(zip(center, half)))
    rsm.fit(data[factors], data[responses].to_numpy())
    results = {}
    for r, resp in enumerate(responses):
        res = rsm.anova_[r]
        table = res.table
        # the design check already says when there are no replicates
        w = list(warnings) + [n for n in res.notes
                              if not n.startswith(("no replicated", "replicated design points"))]
        p_model = table.loc["Model", "p"]
        if np.isfinite(p_model) and p_model > ALPHA:
            w.append(f"response '{resp}': the model is not significant (p = {p_model:.4f})")
        terms = [t for t in table.index if t not in
                 ("Model", "Residual", "Lack of Fit", "Pure Error", "Cor Total")]
        if terms and not (table.loc[terms, "p"] < ALPHA).any():
            w.append(f"response '{resp}': no term is significant at p < {ALPHA}; if the "
                     "design promised effects, check that each response sits in the row of "
                     "its run")
        if "Lack of Fit" in table.index and table.loc["Lack of Fit", "p"] < ALPHA:
            w.append(f"response '{resp}': lack of fit is significant "
                     f"(p = {table.loc['Lack of Fit', 'p']:.4f})")
        out = {
            "model": model, "n_runs": int(len(data)),
            "coding": {f: {"center": float(c), "half_range": float(h)}
                       for f, c, h in zip(factors, center, half)},
            "coefficients": {k: _clean(v) for k, v in rsm.coefficients(r, "actual").items()},
            "coefficients_coded": {k: _clean(v) for k, v in rsm.coefficients(r, "coded").items()},
            "anova": _table_dict(table),
            "r2": _clean(res.r2), "r2_adj": _clean(res.r2_adj), "r2_pred": _clean(res.r2_pred),
            "adeq_precision": _clean(res.adeq_precision), "cv_pct": _clean(res.cv_pct),
            "std_dev": _clean(res.std_dev), "mean": _clean(res.mean),
            "press": _clean(res.press),
        }
        if is_two_level(xc):
            eff = two_level_effects(xc, data[resp].to_numpy(), factors)
            out["effects"] = {f: {"effect": _clean(row.effect), "sum_sq": _clean(row.sum_sq),
                                  "contribution_pct": _clean(row.contribution_pct),
                                  "p": _clean(table.loc[f, "p"]) if f in table.index else None}
                              for f, row in eff.iterrows()}
        out["warnings"] = w
        results[resp] = out
    if surrogate == "gp":
        _add_gp(results, data, factors, responses, rsm, seed)
    elif surrogate != "quadratic":
        raise UserError(f"--surrogate {surrogate}: choose quadratic or gp")
    return results, rsm


def _add_gp(results, data, factors, responses, rsm, seed):
    from surrogates.gp import GaussianProcessSurrogate
    from surrogates.validation import loo_errors

    X = data[factors]
    for resp in responses:
        y = data[resp].to_numpy()
        gp = GaussianProcessSurrogate(random_state=seed).fit(X, y)
        ls = gp.length_scales()
        results[resp]["gp"] = {
            "kernel": str(gp.kernels_[0]),
            "length_scales": {f: float(v) for f, v in zip(factors, ls)},
        }
        rs = ResponseSurface(model=rsm.model, coding=rsm.coding)
        results[resp]["loo"] = {
            "quadratic": loo_errors(rs, X, y),
            # each left-out fit re-optimizes its kernel from one start (no restarts): the
            # full fit's restarts guard against a poor optimum, LOO only needs honest refits
            "gp": loo_errors(GaussianProcessSurrogate(n_restarts_optimizer=0,
                                                      random_state=seed), X, y),
        }


def _num(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    if v == 0:
        return "0"
    return f"{v:.4f}" if 1e-3 <= abs(v) < 1e4 else f"{v:.4e}"


def _pval(p) -> str:
    if p is None:
        return ""
    return "< 0.0001" if p < 1e-4 else f"{p:.4f}"


def _mark(p) -> str:
    if p is None:
        return ""
    return "***" if p < 0.001 else "**" if p < 0.01 else "*" if p < ALPHA else \
        "." if p < 0.1 else ""


def _aligned(header: list[str], rows: list[list[str]]) -> list[str]:
    widths = [max(len(r[i]) for r in [header] + rows) for i in range(len(header))]
    def line(r):
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                         for i, (c, w) in enumerate(zip(r, widths))).rstrip()
    return [line(header), line(["-" * w for w in widths])] + [line(r) for r in rows]


def format_report(results: dict) -> str:
    """The tables of every response: ANOVA, fit statistics, coefficients, effects, LOO."""
    out = []
    for resp, r in results.items():
        out.append(f"Response {resp}: {r['model']} model, {r['n_runs']} runs, "
                   "fitted in coded units")
        out.append("ANOVA (partial sums of squares, type III)")
        rows = []
        for src, a in r["anova"].items():
            rows.append([src, _num(a["sum_sq"]), str(a["df"]), _num(a["mean_sq"]),
                         _num(a["F"]), _pval(a["p"]), _mark(a["p"])])
        out += _aligned(["Source", "Sum of Squares", "df", "Mean Square", "F-value",
                         "p-value", ""], rows)
        out.append("Signif. codes: *** p < 0.001, ** p < 0.01, * p < 0.05, . p < 0.1")
        out.append("")
        stats = [["Std. Dev.", _num(r["std_dev"]), "R^2", _num(r["r2"])],
                 ["Mean", _num(r["mean"]), "Adjusted R^2", _num(r["r2_adj"])],
                 ["C.V. %", _num(r["cv_pct"]), "Predicted R^2", _num(r["r2_pred"])],
                 ["PRESS", _num(r["press"]), "Adeq Precision", _num(r["adeq_precision"])]]
        out += ["  ".join([s[0].ljust(10), s[1].rjust(10), "   ", s[2].ljust(15), s[3].rjust(8)])
                for s in stats]
        out.append("")
        coded, actual = r["coefficients_coded"], r["coefficients"]
        rows = [[k, _num(coded.get(k)), _num(actual.get(k))]
                for k in list(coded) + [k for k in actual if k not in coded]]
        out += _aligned(["Term", "Coefficient (coded)", "Coefficient (actual units)"], rows)
        out.append("coding: " + ", ".join(f"{f} = {c['center']:g} +- {c['half_range']:g}"
                                          for f, c in r["coding"].items()))
        if "effects" in r:
            out.append("")
            rows = [[f, _num(e["effect"]), _num(e["sum_sq"]), f"{e['contribution_pct']:.2f}",
                     _pval(e["p"]), _mark(e["p"])] for f, e in r["effects"].items()]
            out += _aligned(["Factor", "Effect", "Sum of Squares", "Contribution %",
                             "p-value", ""], rows)
        if "loo" in r:
            out.append("")
            rows = [[name, _num(e["rmse"]), _num(e["max_abs"])] for name, e in r["loo"].items()]
            out += _aligned(["Leave-one-out", "RMSE", "max |error|"], rows)
            out.append(f"GP kernel: {r['gp']['kernel']}")
        for w in r["warnings"]:
            out.append(f"warning: {w}")
        out.append("")
    return "\n".join(out)


def write_plots(results: dict, rsm: ResponseSurface, data: pd.DataFrame,
                factors: list[str], responses: list[str], directory: str | Path,
                chosen: dict | None = None, targets: dict | None = None) -> list[Path]:
    """Predicted-vs-observed, 2-factor contour slices (with the design runs, and the
    ``chosen`` point and ``targets`` response -> value when given) and (two-level) effects
    Pareto PNGs."""
    from surrogates.plots import contour_slices, effects_pareto, predicted_vs_observed

    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--plots {directory}: cannot create the folder ({exc.strerror})") from None
    pred = rsm.predict(data[factors]).reshape(len(data), -1)
    paths = []
    for k, resp in enumerate(responses):
        paths.append(predicted_vs_observed(data[resp], pred[:, k],
                                           directory / f"{resp}_predicted_vs_observed.png",
                                           f"{resp} ({results[resp]['model']} model)"))
        if "effects" in results[resp]:
            eff = pd.DataFrame(results[resp]["effects"]).T.astype(float)
            resid = results[resp]["anova"]["Residual"]
            critical = None
            if resid["df"] > 0 and resid["mean_sq"]:
                # |effect| significant at p = 0.05: t(0.975, df_E) * 2 sqrt(MSE / N)
                from scipy import stats
                critical = float(stats.t.ppf(1 - ALPHA / 2, resid["df"])
                                 * 2 * np.sqrt(resid["mean_sq"] / results[resp]["n_runs"]))
            paths.append(effects_pareto(eff, directory / f"{resp}_effects_pareto.png",
                                        f"{resp}: effects", critical))
        if len(factors) >= 2 and results[resp]["model"] != "linear":  # planes say nothing
            def predict(x, k=k):
                frame = pd.DataFrame(x, columns=factors)
                return rsm.predict(frame).reshape(len(x), -1)[:, k]
            paths += contour_slices(
                predict, rsm.center_, rsm.half_range_, factors, directory / f"{resp}_contour",
                resp, points=data[factors].to_numpy(dtype=float),
                chosen=None if chosen is None else [float(chosen[f]) for f in factors],
                target=None if not targets else targets.get(resp))
    return paths
